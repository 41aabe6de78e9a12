//! The learner's side of the control path as a state machine without I/O (sans-IO, as quinn-proto):
//! the connection handshake, the credit grants, the lockstep boundary, the heartbeat and the stop.
//! `process.rs` turns iceoryx2 events into [`Event`]s and performs the [`Action`]s that come back;
//! `launch`'s inproc runner uses the same [`Credits`], so both transports stop at the same boundary.
//!
//! **Credits** ([`Credits`]): `credit[i]` is the total number of steps actor i may have sent; the
//! learner counts `consumed[i]`, the steps it has consumed from actor i (the actor's own running
//! count, from the batch headers). A (re)started actor counts from zero. Two rules ([`CreditRule`]):
//! - *window*: `credit[i] = consumed[i] + max_ahead` for every connected actor;
//! - *lockstep*: all actors together get exactly the steps up to the next update boundary
//!   ([`steps_to_boundary`]), granted to one actor in turn (the `(steps / update_every)`-th connected
//!   actor, modulo their number), and nothing more until those steps are consumed. With one actor this
//!   is the serial loop of reference §2.5.
//!
//! **Machine** ([`LearnerProtocol`]). States: *serving* (the flags below) and *ended* ([`LearnerExit`]).
//! Events and what they return:
//! - [`Event::Hello`]: queued, nothing returned. HELLOs are handled at the next [`Event::Drained`],
//!   after every batch received so far is consumed, so the batches of a respawned actor's predecessor
//!   are counted before the slot's count is reset to zero.
//! - [`Event::Consumed`]: a batch was consumed. New weights → [`Action::PublishWeights`]; the last
//!   batch of the run → the stop ([`Action::SendControl`] with `stop = 1`, [`Action::SendStatus`]
//!   with `done`), and the machine ends with [`LearnerExit::Finished`].
//! - [`Event::Drained`]: queued HELLOs → [`Action::ConnectNewPorts`], the slots reset, new credits,
//!   [`Action::SendControl`], then [`Action::Ack`] (credits before the ACK: an actor that sees the
//!   ACK finds its fresh credits). Otherwise, if anything was consumed since the last control message:
//!   new credits and [`Action::SendControl`].
//! - [`Event::Tick`]: every [`STATUS_PERIOD`], [`Action::SendStatus`] (the heartbeat launch watches)
//!   and [`Action::RefreshConnections`] (late subscribers get the newest weights and control).
//! - [`Event::Interrupted`]: the stop, and the machine ends with [`LearnerExit::Interrupted`].
//!
//! Invariants the tests pin: no actor is ever granted more than `max_ahead` steps beyond what the
//! learner consumed from it (window), the unconsumed credit of all actors together never passes the
//! next update boundary (lockstep), no ACK is sent before the HELLO's actor has fresh credits, and no
//! batch sent before a HELLO is counted against the new actor.

use std::time::{Duration, Instant};

use ipc::{ControlV1, MAX_ACTORS};

/// How often the learner reports its status (its heartbeat).
pub const STATUS_PERIOD: Duration = Duration::from_millis(250);

/// How the learner process ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LearnerExit {
    /// The episode budget was spent.
    Finished,
    /// SIGINT or SIGTERM: a final checkpoint was written.
    Interrupted,
}

impl From<LearnerExit> for ipc::process::ProcessEnd {
    fn from(exit: LearnerExit) -> Self {
        match exit {
            LearnerExit::Finished => Self::Finished,
            LearnerExit::Interrupted => Self::Interrupted,
        }
    }
}

/// Steps from `steps` to the next update boundary (a multiple of `update_every`): `update_every`
/// when `steps` is on one.
pub fn steps_to_boundary(steps: u64, update_every: u64) -> u64 {
    update_every - steps % update_every
}

/// How credits are granted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CreditRule {
    /// Each actor may run `max_ahead` steps ahead of what the learner consumed from it.
    Window {
        /// Steps an actor may run ahead (`DeployConfig::max_ahead_steps`).
        max_ahead: u64,
    },
    /// All actors together up to the next update boundary, one actor at a time in turn.
    Lockstep {
        /// Steps between update rounds (`maddpg.update_every`, reference §2.5).
        update_every: u64,
    },
}

/// The credit book: who is connected, what was consumed from each, what each may have sent.
#[derive(Debug, Clone)]
pub struct Credits {
    rule: CreditRule,
    connected: [bool; MAX_ACTORS],
    consumed: [u64; MAX_ACTORS],
    credit: [u64; MAX_ACTORS],
}

impl Credits {
    /// No actor connected, no credit.
    pub fn new(rule: CreditRule) -> Self {
        Self {
            rule,
            connected: [false; MAX_ACTORS],
            consumed: [0; MAX_ACTORS],
            credit: [0; MAX_ACTORS],
        }
    }

    /// Connects `actor` (or reconnects a restarted one): it counts its steps from zero.
    pub fn connect(&mut self, actor: usize) {
        self.connected[actor] = true;
        self.consumed[actor] = 0;
        self.credit[actor] = 0;
    }

    /// The learner consumed a batch of `actor` whose running count is `actor_steps`.
    pub fn consumed(&mut self, actor: usize, actor_steps: u64) {
        self.consumed[actor] = self.consumed[actor].max(actor_steps);
    }

    /// Grants new credits by the rule, given the learner's step count `learner_steps`.
    pub fn grant(&mut self, learner_steps: u64) {
        let connected: Vec<usize> = (0..MAX_ACTORS).filter(|&i| self.connected[i]).collect();
        match self.rule {
            CreditRule::Window { max_ahead } => {
                for &i in &connected {
                    self.credit[i] = self.consumed[i] + max_ahead;
                }
            }
            CreditRule::Lockstep { update_every } => {
                let outstanding: u64 = connected.iter().map(|&i| self.outstanding(i)).sum();
                if outstanding > 0 || connected.is_empty() {
                    return;
                }
                let turn = (learner_steps / update_every) as usize % connected.len();
                let i = connected[turn];
                self.credit[i] = self.consumed[i] + steps_to_boundary(learner_steps, update_every);
            }
        }
    }

    /// Total steps `actor` may have sent.
    pub fn credit(&self, actor: usize) -> u64 {
        self.credit[actor]
    }

    /// Whether `actor` is connected.
    pub fn is_connected(&self, actor: usize) -> bool {
        self.connected[actor]
    }

    /// Granted steps of `actor` the learner has not consumed yet.
    pub fn outstanding(&self, actor: usize) -> u64 {
        self.credit[actor].saturating_sub(self.consumed[actor])
    }

    /// How many steps an actor that has sent `sent` may send now.
    pub fn allowance(&self, actor: usize, sent: u64) -> u64 {
        self.credit[actor].saturating_sub(sent)
    }
}

/// Where the learner is, as the control path needs it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LearnerProgress {
    /// Steps the learner has consumed (all actors).
    pub steps: u64,
    /// The newest weights version.
    pub weights_version: u64,
}

/// What happened to the learner process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// Actor `actor` said HELLO: its publisher exists.
    Hello {
        /// The actor's id (the event id minus [`event::HELLO`](ipc::event::HELLO)).
        actor: usize,
    },
    /// A batch of `actor` was consumed; `actor_steps` is the actor's running count, `progress` the
    /// learner's after the batch, `finished` whether it spent the episode budget.
    Consumed {
        /// The actor that sent the batch.
        actor: usize,
        /// Steps the actor has sent in total, this batch included (its header's `actor_steps`).
        actor_steps: u64,
        /// The learner's counters after the batch.
        progress: LearnerProgress,
        /// The batch spent the episode budget.
        finished: bool,
    },
    /// Every batch received so far is consumed.
    Drained,
    /// Time passed.
    Tick {
        /// The current time.
        now: Instant,
    },
    /// SIGINT or SIGTERM (the final checkpoint is written).
    Interrupted,
}

/// What the learner process should do, in the order returned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Publish the newest weights.
    PublishWeights,
    /// Connect the publishers and subscribers that appeared (the HELLOs' actors).
    ConnectNewPorts,
    /// Send this control message and notify CONTROL.
    SendControl(ControlV1),
    /// Notify ACK: the HELLOs so far are connected.
    Ack,
    /// Send the status with this heartbeat and notify STATUS.
    SendStatus {
        /// The heartbeat, one more than the last status's.
        beat: u64,
        /// Training is finished and the final checkpoint is written.
        done: bool,
    },
    /// Let late subscribers of weights and control receive the newest values.
    RefreshConnections,
}

/// The learner's control path (see the module doc).
#[derive(Debug, Clone)]
pub struct LearnerProtocol {
    credits: Credits,
    progress: LearnerProgress,
    /// HELLOs not handled yet.
    hellos: Vec<usize>,
    /// Something was consumed since the last control message.
    dirty: bool,
    beat: u64,
    last_status: Option<Instant>,
    exit: Option<LearnerExit>,
}

impl LearnerProtocol {
    /// A learner at `progress` (resumed runs start past zero) with no actor connected.
    pub fn new(rule: CreditRule, progress: LearnerProgress) -> Self {
        Self {
            credits: Credits::new(rule),
            progress,
            hellos: Vec::new(),
            dirty: true,
            beat: 0,
            last_status: None,
            exit: None,
        }
    }

    /// The first actions: the initial weights, before any actor connects.
    pub fn start(&mut self) -> Vec<Action> {
        vec![Action::PublishWeights]
    }

    /// The credit book.
    pub fn credits(&self) -> &Credits {
        &self.credits
    }

    /// How the learner ended, once it has.
    pub fn exit(&self) -> Option<LearnerExit> {
        self.exit
    }

    /// Feeds one event; returns what to do, in order. Nothing after the end.
    pub fn on_event(&mut self, event: Event) -> Vec<Action> {
        if self.exit.is_some() {
            return Vec::new();
        }
        let mut actions = Vec::new();
        match event {
            Event::Hello { actor } => {
                if actor < MAX_ACTORS {
                    self.hellos.push(actor);
                }
            }
            Event::Consumed {
                actor,
                actor_steps,
                progress,
                finished,
            } => {
                self.credits.consumed(actor, actor_steps);
                self.dirty = true;
                if progress.weights_version != self.progress.weights_version {
                    // before anything else is consumed, so lockstep actors never act on stale weights
                    actions.push(Action::PublishWeights);
                }
                self.progress = progress;
                if finished {
                    self.stop(LearnerExit::Finished, &mut actions);
                }
            }
            Event::Drained => {
                if !self.hellos.is_empty() {
                    actions.push(Action::ConnectNewPorts);
                    for actor in std::mem::take(&mut self.hellos) {
                        self.credits.connect(actor);
                    }
                    self.credits.grant(self.progress.steps);
                    actions.push(Action::SendControl(self.control(false)));
                    actions.push(Action::Ack);
                    self.dirty = false;
                } else if self.dirty {
                    self.credits.grant(self.progress.steps);
                    actions.push(Action::SendControl(self.control(false)));
                    self.dirty = false;
                }
            }
            Event::Tick { now } => {
                if self
                    .last_status
                    .is_none_or(|last| now.duration_since(last) > STATUS_PERIOD)
                {
                    self.beat += 1;
                    actions.push(Action::SendStatus {
                        beat: self.beat,
                        done: false,
                    });
                    actions.push(Action::RefreshConnections);
                    self.last_status = Some(now);
                }
            }
            Event::Interrupted => self.stop(LearnerExit::Interrupted, &mut actions),
        }
        actions
    }

    fn stop(&mut self, exit: LearnerExit, actions: &mut Vec<Action>) {
        self.beat += 1;
        actions.push(Action::SendControl(self.control(true)));
        actions.push(Action::SendStatus {
            beat: self.beat,
            done: exit == LearnerExit::Finished,
        });
        self.exit = Some(exit);
    }

    fn control(&self, stop: bool) -> ControlV1 {
        let mut ctrl = ControlV1 {
            weights_version: self.progress.weights_version,
            stop: u32::from(stop),
            ..ControlV1::default()
        };
        for i in 0..MAX_ACTORS {
            ctrl.credit[i] = self.credits.credit(i);
            ctrl.connected[i] = u32::from(self.credits.is_connected(i));
        }
        ctrl
    }
}

#[cfg(test)]
mod tests {
    use std::collections::VecDeque;

    use super::*;

    const WINDOW: CreditRule = CreditRule::Window { max_ahead: 100 };
    const LOCKSTEP: CreditRule = CreditRule::Lockstep { update_every: 100 };

    fn at(steps: u64, weights_version: u64) -> LearnerProgress {
        LearnerProgress {
            steps,
            weights_version,
        }
    }

    fn consumed(actor: usize, actor_steps: u64, progress: LearnerProgress) -> Event {
        Event::Consumed {
            actor,
            actor_steps,
            progress,
            finished: false,
        }
    }

    fn sent_control(actions: &[Action]) -> Option<ControlV1> {
        actions.iter().rev().find_map(|a| match a {
            Action::SendControl(c) => Some(*c),
            _ => None,
        })
    }

    /// A learner with `actors` connected (HELLO, then a drain).
    fn connected(rule: CreditRule, progress: LearnerProgress, actors: &[usize]) -> LearnerProtocol {
        let mut p = LearnerProtocol::new(rule, progress);
        for &actor in actors {
            p.on_event(Event::Hello { actor });
        }
        p.on_event(Event::Drained);
        p
    }

    #[test]
    fn the_next_boundary_is_a_whole_period_away_from_a_boundary_and_the_rest_of_it_otherwise() {
        assert_eq!(steps_to_boundary(0, 100), 100);
        assert_eq!(steps_to_boundary(200, 100), 100);
        assert_eq!(steps_to_boundary(260, 100), 40);
        assert_eq!(steps_to_boundary(299, 100), 1);
    }

    #[test]
    fn the_initial_weights_go_out_first_and_a_control_message_before_any_actor_connects() {
        let mut p = LearnerProtocol::new(WINDOW, at(0, 0));
        assert_eq!(p.start(), vec![Action::PublishWeights]);
        let ctrl = sent_control(&p.on_event(Event::Drained)).expect("a control message");
        assert_eq!(ctrl.connected, [0; MAX_ACTORS]);
        assert_eq!(ctrl.credit, [0; MAX_ACTORS]);
    }

    #[test]
    fn a_hello_is_acknowledged_after_the_connection_and_the_actors_fresh_credits() {
        let mut p = LearnerProtocol::new(WINDOW, at(0, 0));
        assert_eq!(p.on_event(Event::Hello { actor: 3 }), vec![]);
        let actions = p.on_event(Event::Drained);
        let mut ctrl = ControlV1::default();
        ctrl.connected[3] = 1;
        ctrl.credit[3] = 100;
        assert_eq!(
            actions,
            vec![
                Action::ConnectNewPorts,
                Action::SendControl(ctrl),
                Action::Ack
            ]
        );
    }

    #[test]
    fn a_hello_before_a_drain_is_handled_after_the_predecessors_last_batches_are_counted() {
        let mut p = connected(WINDOW, at(0, 0), &[0]);
        p.on_event(consumed(0, 100, at(100, 0)));
        p.on_event(Event::Drained);
        // actor 0 dies with a batch in flight; its successor says HELLO before the learner drains it
        assert_eq!(p.on_event(Event::Hello { actor: 0 }), vec![]);
        let actions = p.on_event(consumed(0, 180, at(180, 0)));
        assert!(!actions.contains(&Action::Ack), "no ACK before the drain");
        let ctrl = sent_control(&p.on_event(Event::Drained)).expect("control with the ACK");
        // the successor counts from zero: the predecessor's 180 steps are not held against it
        assert_eq!(ctrl.credit[0], 100);
        assert_eq!(p.credits().outstanding(0), 100);
    }

    #[test]
    fn an_actor_respawned_mid_round_in_lockstep_finishes_the_round_up_to_the_boundary() {
        let mut p = connected(LOCKSTEP, at(0, 0), &[0]);
        assert_eq!(p.credits().credit(0), 100);
        p.on_event(consumed(0, 60, at(60, 0)));
        p.on_event(Event::Drained);
        assert_eq!(
            p.credits().credit(0),
            100,
            "nothing more before the boundary"
        );
        // the actor dies after 60 of its 100 steps; its successor connects
        p.on_event(Event::Hello { actor: 0 });
        p.on_event(Event::Drained);
        assert_eq!(p.credits().credit(0), 40, "the 40 steps left in the round");
        let actions = p.on_event(consumed(0, 40, at(100, 1)));
        assert_eq!(actions, vec![Action::PublishWeights]);
        p.on_event(Event::Drained);
        assert_eq!(p.credits().credit(0), 140);
    }

    #[test]
    fn lockstep_with_three_actors_grants_one_actor_at_a_time_in_turn_exactly_to_each_boundary() {
        // resumed 50 steps before a boundary: the first grant finishes that round
        let mut p = connected(LOCKSTEP, at(250, 2), &[0, 1, 2]);
        let mut steps = 250;
        let mut sent = [0u64; 3];
        let mut turns = Vec::new();
        for _ in 0..7 {
            let holders: Vec<usize> = (0..3).filter(|&i| p.credits().outstanding(i) > 0).collect();
            assert_eq!(holders.len(), 1, "one actor holds the round's credit");
            let i = holders[0];
            assert_eq!(p.credits().outstanding(i), steps_to_boundary(steps, 100));
            turns.push(i);
            // the actor sends its credit in two batches; after the first nobody gets more
            let first = p.credits().allowance(i, sent[i]) / 2;
            for part in [first, p.credits().allowance(i, sent[i]) - first] {
                sent[i] += part;
                steps += part;
                p.on_event(consumed(i, sent[i], at(steps, steps / 100)));
                p.on_event(Event::Drained);
                let others: u64 = (0..3)
                    .filter(|&j| j != i)
                    .map(|j| p.credits().outstanding(j))
                    .sum();
                assert!(
                    steps % 100 == 0 || others == 0,
                    "no credit to others mid-round"
                );
            }
        }
        assert_eq!(turns, vec![2, 0, 1, 2, 0, 1, 2]);
        assert_eq!(steps, 900);
    }

    #[test]
    fn an_actor_connecting_mid_round_in_lockstep_gets_nothing_until_the_rounds_holder_is_done() {
        let mut p = connected(LOCKSTEP, at(200, 2), &[0, 1]);
        assert_eq!(p.credits().outstanding(0), 100, "round 2 is actor 0's");
        p.on_event(consumed(0, 50, at(250, 2)));
        p.on_event(Event::Hello { actor: 2 });
        p.on_event(Event::Drained);
        assert_eq!(p.credits().outstanding(0), 50);
        assert_eq!(p.credits().outstanding(2), 0);
        p.on_event(consumed(0, 100, at(300, 3)));
        p.on_event(Event::Drained);
        assert_eq!(
            p.credits().outstanding(0),
            100,
            "round 3 is the first of three: actor 0's"
        );
    }

    #[test]
    fn a_stop_during_the_handshake_ends_the_learner_without_an_ack() {
        let mut p = LearnerProtocol::new(WINDOW, at(0, 0));
        p.on_event(Event::Hello { actor: 1 });
        let actions = p.on_event(Event::Interrupted);
        assert_eq!(sent_control(&actions).map(|c| c.stop), Some(1));
        assert!(actions.contains(&Action::SendStatus {
            beat: 1,
            done: false
        }));
        assert_eq!(p.exit(), Some(LearnerExit::Interrupted));
        assert_eq!(p.on_event(Event::Drained), vec![], "no ACK after the stop");
    }

    #[test]
    fn the_last_batch_publishes_its_weights_then_the_stop_and_a_done_status() {
        let mut p = connected(WINDOW, at(0, 0), &[0]);
        let actions = p.on_event(Event::Consumed {
            actor: 0,
            actor_steps: 100,
            progress: at(100, 1),
            finished: true,
        });
        assert_eq!(actions.len(), 3);
        assert_eq!(actions[0], Action::PublishWeights);
        assert_eq!(
            sent_control(&actions).map(|c| (c.stop, c.weights_version)),
            Some((1, 1))
        );
        assert_eq!(
            actions[2],
            Action::SendStatus {
                beat: 1,
                done: true
            }
        );
        assert_eq!(p.exit(), Some(LearnerExit::Finished));
    }

    #[test]
    fn the_status_heartbeat_goes_out_once_per_period_with_a_new_beat() {
        let mut p = LearnerProtocol::new(WINDOW, at(0, 0));
        let t0 = Instant::now();
        let status = |actions: Vec<Action>| {
            actions.iter().find_map(|a| match a {
                Action::SendStatus { beat, .. } => Some(*beat),
                _ => None,
            })
        };
        assert_eq!(status(p.on_event(Event::Tick { now: t0 })), Some(1));
        assert_eq!(
            status(p.on_event(Event::Tick {
                now: t0 + STATUS_PERIOD / 2
            })),
            None
        );
        assert_eq!(
            status(p.on_event(Event::Tick {
                now: t0 + STATUS_PERIOD * 2
            })),
            Some(2)
        );
    }

    /// A tiny deterministic generator for the scripted runs (xorshift64).
    struct Script(u64);

    impl Script {
        fn below(&mut self, n: u64) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0 % n.max(1)
        }
    }

    /// A batch in flight: its actor, that actor's generation and running count, and its length.
    #[derive(Debug, Clone, Copy)]
    struct InFlight {
        actor: usize,
        generation: u64,
        actor_steps: u64,
        steps: u64,
        weights_version: u64,
    }

    /// Three actors that follow the real actor's rule (send at most `credit − sent`, read the control
    /// only after their ACK), die at random and are respawned, against the learner's machine; the
    /// learner consumes a random number of the batches in flight between drains. Checks, after every
    /// event, that no actor has more than `max_ahead` unconsumed steps (window) and that no batch crosses
    /// an update boundary or acts on old weights (lockstep).
    fn run_script(rule: CreditRule, seed: u64) {
        const N: usize = 3;
        let update_every = 100;
        let mut script = Script(seed);
        let mut p = LearnerProtocol::new(rule, at(0, 0));
        let mut steps = 0u64;
        let mut version = 0u64;
        let mut published = 0u64;
        let mut ctrl = ControlV1::default();
        let mut generation = [0u64; N];
        let mut acked = [false; N];
        let mut sent = [0u64; N];
        let mut consumed_now = [0u64; N];
        let mut queue: VecDeque<InFlight> = VecDeque::new();
        for actor in 0..N {
            p.on_event(Event::Hello { actor });
        }
        for _ in 0..2000 {
            let i = script.below(N as u64) as usize;
            match script.below(10) {
                0 => {
                    // actor i dies; its successor says HELLO (its predecessor's batches stay in flight)
                    generation[i] += 1;
                    acked[i] = false;
                    sent[i] = 0;
                    consumed_now[i] = 0;
                    p.on_event(Event::Hello { actor: i });
                }
                1..=5 if acked[i] => {
                    let allowed = ctrl.credit[i].saturating_sub(sent[i]);
                    if allowed > 0 {
                        let n = 1 + script.below(allowed);
                        sent[i] += n;
                        queue.push_back(InFlight {
                            actor: i,
                            generation: generation[i],
                            actor_steps: sent[i],
                            steps: n,
                            weights_version: published,
                        });
                    }
                }
                6.. => {
                    // A drain consumes what has arrived: some batches, and surely those of dead actors
                    // (sent before their successors' HELLOs).
                    let mut k = script.below(queue.len() as u64 + 1);
                    while k > 0 || queue.iter().any(|b| b.generation != generation[b.actor]) {
                        k = k.saturating_sub(1);
                        let b = queue.pop_front().expect("a batch in flight");
                        if let CreditRule::Lockstep { update_every } = rule {
                            assert!(
                                steps_to_boundary(steps, update_every) >= b.steps,
                                "a batch of {} steps crosses the boundary at {steps}",
                                b.steps
                            );
                            assert_eq!(b.weights_version, version, "acted on old weights");
                        }
                        steps += b.steps;
                        version = steps / update_every;
                        if b.generation == generation[b.actor] {
                            consumed_now[b.actor] = b.actor_steps;
                        }
                        let actions =
                            p.on_event(consumed(b.actor, b.actor_steps, at(steps, version)));
                        perform(actions, &mut ctrl, &mut acked, &mut published, version);
                    }
                    let actions = p.on_event(Event::Drained);
                    perform(actions, &mut ctrl, &mut acked, &mut published, version);
                }
                _ => {}
            }
            for j in 0..N {
                if let CreditRule::Window { max_ahead } = rule {
                    assert!(
                        sent[j] - consumed_now[j] <= max_ahead,
                        "actor {j} is {} steps ahead of the learner",
                        sent[j] - consumed_now[j]
                    );
                }
            }
            if let CreditRule::Lockstep { update_every } = rule {
                let unconsumed: u64 = (0..N)
                    .filter(|&j| acked[j])
                    .map(|j| ctrl.credit[j].saturating_sub(consumed_now[j]))
                    .sum();
                assert!(unconsumed <= steps_to_boundary(steps, update_every));
            }
        }
        assert!(
            steps > 10 * update_every,
            "the script made progress ({steps} steps)"
        );
    }

    /// What the scripted actors see of the learner's actions.
    fn perform(
        actions: Vec<Action>,
        ctrl: &mut ControlV1,
        acked: &mut [bool],
        published: &mut u64,
        version: u64,
    ) {
        for a in actions {
            match a {
                Action::SendControl(c) => *ctrl = c,
                Action::Ack => acked.iter_mut().for_each(|a| *a = true),
                Action::PublishWeights => *published = version,
                _ => {}
            }
        }
    }

    #[test]
    fn credits_never_let_any_actor_run_ahead_of_its_window_through_respawns() {
        for seed in 1..=20 {
            run_script(WINDOW, seed);
        }
    }

    #[test]
    fn in_lockstep_no_batch_crosses_an_update_boundary_or_acts_on_old_weights_through_respawns() {
        for seed in 1..=20 {
            run_script(LOCKSTEP, seed);
        }
    }
}
