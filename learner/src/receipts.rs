//! What the learner received from each actor: per actor slot and per life of it (a respawned actor
//! is a new life and counts its steps from zero again), the steps received and the actor's own count
//! at its last batch. A difference between the two is a batch lost in transit; the learner prints the
//! tally when it ends, beside which each actor prints the steps it sent (`tests/tests/faults.rs`).

use std::fmt;

use ipc::TransitionBatchV1;

/// One life of one actor slot, as the learner saw it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LifeReceipt {
    /// Batches received.
    pub batches: u64,
    /// Steps received (records in those batches).
    pub steps: u64,
    /// The actor's step count at its last received batch: the steps it had sent by then.
    pub sent_by_last: u64,
}

impl LifeReceipt {
    /// Steps the actor had sent before its last received batch that never arrived.
    pub fn missing(&self) -> u64 {
        self.sent_by_last.saturating_sub(self.steps)
    }
}

/// Every actor slot's lives, in order.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Receipts {
    actors: Vec<Vec<LifeReceipt>>,
}

impl Receipts {
    /// Counts a batch. A batch whose steps start from zero opens a new life of its actor.
    pub fn add(&mut self, header: &TransitionBatchV1) {
        let actor = header.actor_id as usize;
        if self.actors.len() <= actor {
            self.actors.resize(actor + 1, Vec::new());
        }
        let lives = &mut self.actors[actor];
        let records = u64::from(header.records);
        if lives.is_empty() || header.actor_steps == records {
            lives.push(LifeReceipt::default());
        }
        let life = lives.last_mut().expect("a life was just opened");
        life.batches += 1;
        life.steps += records;
        life.sent_by_last = header.actor_steps;
    }

    /// The lives of actor slot `actor` (empty when nothing arrived from it).
    pub fn lives(&self, actor: usize) -> &[LifeReceipt] {
        self.actors.get(actor).map_or(&[], Vec::as_slice)
    }

    /// Steps missing in all lives of all actors.
    pub fn missing(&self) -> u64 {
        self.actors.iter().flatten().map(LifeReceipt::missing).sum()
    }
}

/// `received: actor 0 [life 0: 1200 steps in 12 batches, missing 0] …; missing 0` (one line).
impl fmt::Display for Receipts {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "received:")?;
        for (actor, lives) in self.actors.iter().enumerate() {
            let lives: Vec<String> = lives
                .iter()
                .enumerate()
                .map(|(i, l)| {
                    format!(
                        "life {i}: {} steps in {} batches, missing {}",
                        l.steps,
                        l.batches,
                        l.missing()
                    )
                })
                .collect();
            write!(f, " actor {actor} [{}];", lives.join(", "))?;
        }
        write!(f, " missing {}", self.missing())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn batch(actor: u32, records: u32, actor_steps: u64) -> TransitionBatchV1 {
        TransitionBatchV1 {
            actor_id: actor,
            records,
            actor_steps,
            ..TransitionBatchV1::default()
        }
    }

    #[test]
    fn a_respawned_actor_opens_a_new_life_and_a_lost_batch_shows_as_missing() {
        let mut r = Receipts::default();
        r.add(&batch(1, 50, 50));
        r.add(&batch(1, 50, 100));
        r.add(&batch(0, 25, 25));
        // actor 1 respawned: its steps start from zero again; then one batch of 30 is lost
        r.add(&batch(1, 20, 20));
        r.add(&batch(1, 30, 80));
        assert_eq!(
            r.lives(1),
            &[
                LifeReceipt {
                    batches: 2,
                    steps: 100,
                    sent_by_last: 100
                },
                LifeReceipt {
                    batches: 2,
                    steps: 50,
                    sent_by_last: 80
                },
            ]
        );
        assert_eq!(r.missing(), 30);
        assert_eq!(
            r.to_string(),
            "received: actor 0 [life 0: 25 steps in 1 batches, missing 0]; actor 1 [life 0: 100 steps in 2 batches, missing 0, life 1: 50 steps in 2 batches, missing 30]; missing 30"
        );
    }
}
