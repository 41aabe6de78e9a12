//! Who acts in each env-agent slot under each training scheme (reference §3.1–3.4,
//! docs/schemes.md).
//!
//! A [`Seating`] names, for every slot i, the trainer whose actor drives env agent i and, for the
//! ensemble, the member k_i. Trainer ids are the learner's trainer list:
//!
//! ```text
//! vanilla   trainer[i] = i                      (n trainers)
//! shuffle   trainer[i] = σ(i), σ a permutation  (n trainers; σ = identity in the first episode)
//! shared    trainer[i] = 0                      (1 acting network)
//! ensemble  trainer[i] = i·K + k_i, k_i ~ U{0..K−1} independently per agent   (n·K trainers)
//! population  σ a permutation, e ~ U{0..E−1} per episode, L learners:
//!           trainer[σ(l)] = l for l < L (the learners);  trainer[j] = L + e·n + j otherwise
//!           (entry e's frozen agent j, network L + e·n + j of the acting policy)   (L trainers)
//! ```
//!
//! Draws come from the rollout's `Scheme` stream: Fisher–Yates of the identity for the shuffle, one
//! [`below`]`(K)` per agent (in agent order) for the ensemble; for the population the entry e first,
//! then Fisher–Yates of the identity for σ. Vanilla and shared never draw. A population's evaluation
//! seats learner i mod L in slot i (its learners alone, as shared seats its one network), no draws.

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::config::{MAX_AGENTS, RunConfig, Scheme, SharedUpdates, SwitchEvery};
use rng::{below, shuffle};

/// The trainer and ensemble member of every slot.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Seating {
    /// `trainer[i]`: the learner's trainer whose actor acts in slot i.
    pub trainer: Vec<usize>,
    /// `member[i]`: the ensemble member k_i of slot i (0 for the other schemes).
    pub member: Vec<usize>,
}

impl Seating {
    /// Floats of one seating in a transition record: trainer ids, then member ids.
    pub fn record_len(n_agents: usize) -> usize {
        2 * n_agents
    }

    /// Writes `[trainer (n) | member (n)]` as floats (exact: ids are small integers).
    pub fn write(&self, out: &mut [f32]) {
        let n = self.trainer.len();
        assert_eq!(out.len(), 2 * n, "seating block length");
        for i in 0..n {
            out[i] = self.trainer[i] as f32;
            out[n + i] = self.member[i] as f32;
        }
    }

    /// Reads a block written by [`Self::write`].
    pub fn read(block: &[f32]) -> Self {
        let n = block.len() / 2;
        Self {
            trainer: block[..n].iter().map(|&x| x as usize).collect(),
            member: block[n..2 * n].iter().map(|&x| x as usize).collect(),
        }
    }
}

/// How a scheme seats its trainers, during training or evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SeatingRule {
    /// The training scheme whose seating this is.
    pub scheme: Scheme,
    /// Agents (env-agent slots) to seat.
    pub n_agents: usize,
    /// K (ensemble only; 1 otherwise).
    pub ensemble_size: usize,
    /// When shuffle permutations or ensemble members are redrawn.
    pub every: SwitchEvery,
    /// Population: the learning agents L (1 otherwise).
    pub learners: usize,
    /// Population: the partner entries E drawn from in training (0 in evaluation: learners only).
    pub partners: usize,
}

impl SeatingRule {
    /// Trainer i on agent i, no draws.
    pub fn vanilla(n_agents: usize) -> Self {
        Self {
            scheme: Scheme::Vanilla,
            n_agents,
            ensemble_size: 1,
            every: SwitchEvery::Episode,
            learners: 1,
            partners: 0,
        }
    }

    /// The seating of one evaluation episode: [`Self::fixed`], then a draw (ensemble members; the
    /// evaluation rule never shuffles).
    pub fn episode(&self, rng: &mut impl Rng) -> Seating {
        let mut seating = self.fixed();
        self.draw(rng, &mut seating);
        seating
    }

    /// The rule of the training rollouts.
    pub fn training(run: &RunConfig) -> Self {
        let o = &run.scheme_options;
        let every = match run.train.scheme {
            Scheme::Shuffle => o.shuffle_every,
            Scheme::Ensemble => o.ensemble_every,
            Scheme::Vanilla | Scheme::Shared | Scheme::Population => SwitchEvery::Episode,
        };
        Self {
            scheme: run.train.scheme,
            n_agents: run.env.n_agents,
            ensemble_size: ensemble_size(run),
            every,
            learners: learners(run),
            partners: run.population.as_ref().map_or(0, |p| p.members.len()),
        }
    }

    /// The rule of evaluation, Sheldon runs and probes: no shuffle (trainer i on agent i, §3.2), and
    /// ensemble members drawn per episode whatever the training used (§3.4).
    pub fn evaluation(run: &RunConfig) -> Self {
        let scheme = if run.train.scheme == Scheme::Shuffle {
            Scheme::Vanilla
        } else {
            run.train.scheme
        };
        Self {
            scheme,
            n_agents: run.env.n_agents,
            ensemble_size: ensemble_size(run),
            every: SwitchEvery::Episode,
            learners: learners(run),
            partners: 0,
        }
    }

    /// Whether network `network` of the acting policy is a frozen partner (it acts with its mode, and
    /// its next action is recorded for the learners' targets).
    pub fn is_partner(&self, network: usize) -> bool {
        self.scheme == Scheme::Population && network >= self.learners
    }

    /// The seating of the very first step of a fresh rollout: identity for the episode shuffle (the
    /// reference shuffles after resets, not before the first episode), a draw for the step shuffle and
    /// the ensemble.
    pub fn first(&self, rng: &mut impl Rng) -> Seating {
        let mut seating = self.fixed();
        match (self.scheme, self.every) {
            (Scheme::Shuffle, SwitchEvery::Episode) => {}
            (Scheme::Shuffle | Scheme::Ensemble | Scheme::Population, _) => {
                self.draw(rng, &mut seating)
            }
            (Scheme::Vanilla | Scheme::Shared, _) => {}
        }
        seating
    }

    /// The seating without any draw: identity (shared: trainer 0 everywhere; ensemble: member 0).
    pub fn fixed(&self) -> Seating {
        let n = self.n_agents;
        let trainer = match self.scheme {
            Scheme::Vanilla | Scheme::Shuffle => (0..n).collect(),
            Scheme::Shared => vec![0; n],
            Scheme::Ensemble => (0..n).map(|i| i * self.ensemble_size).collect(),
            Scheme::Population => (0..n).map(|i| i % self.learners).collect(),
        };
        Seating {
            trainer,
            member: vec![0; n],
        }
    }

    /// Updates `seating` for the next step after a step that ended an episode (`terminal`) or not.
    pub fn after_step(&self, terminal: bool, rng: &mut impl Rng, seating: &mut Seating) {
        if terminal || self.every == SwitchEvery::Step {
            self.draw(rng, seating);
        }
    }

    /// A fresh draw: a uniform permutation (shuffle) or a member per agent (ensemble); no-op otherwise.
    pub fn draw(&self, rng: &mut impl Rng, seating: &mut Seating) {
        match self.scheme {
            Scheme::Shuffle => {
                for (i, t) in seating.trainer.iter_mut().enumerate() {
                    *t = i;
                }
                shuffle(rng, &mut seating.trainer);
            }
            Scheme::Ensemble => {
                for i in 0..self.n_agents {
                    let k = below(rng, self.ensemble_size);
                    seating.member[i] = k;
                    seating.trainer[i] = i * self.ensemble_size + k;
                }
            }
            Scheme::Population if self.partners > 0 => {
                let n = self.n_agents;
                let entry = below(rng, self.partners);
                let mut order = [0usize; MAX_AGENTS];
                let slots = &mut order[..n];
                for (i, s) in slots.iter_mut().enumerate() {
                    *s = i;
                }
                shuffle(rng, slots);
                for (j, t) in seating.trainer.iter_mut().enumerate() {
                    *t = self.learners + entry * n + j;
                }
                for (l, &slot) in slots.iter().take(self.learners).enumerate() {
                    seating.trainer[slot] = l;
                }
            }
            Scheme::Vanilla | Scheme::Shared | Scheme::Population => {}
        }
    }
}

fn learners(run: &RunConfig) -> usize {
    run.population.as_ref().map_or(1, |p| p.learners)
}

fn ensemble_size(run: &RunConfig) -> usize {
    if run.train.scheme == Scheme::Ensemble {
        run.scheme_options.ensemble_size
    } else {
        1
    }
}

/// Trainers the learner keeps: n (vanilla, shuffle, shared-all: n Adam states on one set of
/// networks), 1 (shared-once), n·K (ensemble, trainer i·K + k = member k of agent i).
pub fn n_trainers(run: &RunConfig) -> usize {
    let n = run.env.n_agents;
    match run.train.scheme {
        Scheme::Vanilla | Scheme::Shuffle => n,
        Scheme::Shared => match run.scheme_options.shared_updates {
            SharedUpdates::Once => 1,
            SharedUpdates::All => n,
        },
        Scheme::Ensemble => n * run.scheme_options.ensemble_size,
        Scheme::Population => learners(run),
    }
}

/// Actor networks that act and learn (the weights message, the actors' and the evaluator's policies):
/// one per trainer, except shared, which has one network whatever the number of Adam states. The
/// population's frozen partners come after them in the actors' policies (`common::population`).
pub fn n_acting(run: &RunConfig) -> usize {
    match run.train.scheme {
        Scheme::Shared => 1,
        _ => n_trainers(run),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rng::{Stream, stream};

    fn run(scheme: Scheme) -> RunConfig {
        let mut run = RunConfig::default();
        run.train.scheme = scheme;
        run
    }

    #[test]
    fn the_episode_shuffle_starts_with_the_identity_and_then_draws_uniform_permutations() {
        let rule = SeatingRule::training(&run(Scheme::Shuffle));
        let mut rng = stream(1, Stream::Scheme, 0);
        let mut seating = rule.first(&mut rng);
        assert_eq!(seating.trainer, vec![0, 1, 2]);
        let mut counts = std::collections::HashMap::new();
        for step in 0..60_000 {
            let terminal = step % 25 == 24;
            rule.after_step(terminal, &mut rng, &mut seating);
            if terminal {
                let mut sorted = seating.trainer.clone();
                sorted.sort();
                assert_eq!(sorted, vec![0, 1, 2]);
                *counts.entry(seating.trainer.clone()).or_insert(0u32) += 1;
            }
        }
        assert_eq!(counts.len(), 6, "all 3! permutations occur");
        // 2400 draws, 400 expected per permutation; 5σ ≈ 91
        assert!(
            counts.values().all(|&c| (309..=491).contains(&c)),
            "{counts:?}"
        );
    }

    #[test]
    fn ensemble_members_are_drawn_per_agent_and_name_their_trainer() {
        let rule = SeatingRule::training(&run(Scheme::Ensemble));
        let mut rng = stream(2, Stream::Scheme, 0);
        let mut seating = rule.first(&mut rng);
        let mut seen = [[0u32; 3]; 3];
        for _ in 0..3000 {
            for i in 0..3 {
                assert_eq!(seating.trainer[i], 3 * i + seating.member[i]);
                seen[i][seating.member[i]] += 1;
            }
            rule.after_step(true, &mut rng, &mut seating);
        }
        assert!(
            seen.iter().flatten().all(|&c| (850..=1150).contains(&c)),
            "{seen:?}"
        );
        let again =
            SeatingRule::training(&run(Scheme::Ensemble)).first(&mut stream(2, Stream::Scheme, 0));
        assert_eq!(
            again,
            SeatingRule::training(&run(Scheme::Ensemble)).first(&mut stream(2, Stream::Scheme, 0))
        );
    }

    #[test]
    fn vanilla_and_shared_never_draw_and_evaluation_does_not_shuffle() {
        let mut rng = stream(3, Stream::Scheme, 0);
        let before = rng.clone();
        let vanilla = SeatingRule::training(&run(Scheme::Vanilla));
        let mut s = vanilla.first(&mut rng);
        vanilla.after_step(true, &mut rng, &mut s);
        assert_eq!(s.trainer, vec![0, 1, 2]);
        let shared = SeatingRule::training(&run(Scheme::Shared));
        let mut s = shared.first(&mut rng);
        shared.after_step(true, &mut rng, &mut s);
        assert_eq!(s.trainer, vec![0, 0, 0]);
        assert_eq!(rng, before, "no draws");
        let eval = SeatingRule::evaluation(&run(Scheme::Shuffle));
        let mut s = eval.first(&mut rng);
        eval.after_step(true, &mut rng, &mut s);
        assert_eq!(s.trainer, vec![0, 1, 2]);
    }

    fn population(learners: usize, entries: usize) -> RunConfig {
        let mut run = run(Scheme::Population);
        run.population = Some(crate::config::PopulationConfig {
            learners,
            members: (0..entries)
                .map(|e| crate::config::PopulationMember {
                    checkpoint: format!("/p/{e}.bin").into(),
                    fingerprint: e as u64,
                })
                .collect(),
        });
        run
    }

    #[test]
    fn the_population_seats_its_learners_in_uniform_slots_and_one_entry_in_the_others() {
        let n = 3;
        for learners in [1, 2] {
            let rule = SeatingRule::training(&population(learners, 4));
            let mut rng = stream(4, Stream::Scheme, 0);
            let mut seating = rule.first(&mut rng);
            let mut learner_slot = [[0u32; 3]; 2];
            let mut entries = [0u32; 4];
            for _ in 0..4800 {
                let mut entry = None;
                for (j, &t) in seating.trainer.iter().enumerate() {
                    if t < learners {
                        learner_slot[t][j] += 1;
                        assert!(!rule.is_partner(t));
                    } else {
                        assert!(rule.is_partner(t));
                        // entry e's agent j sits in slot j, one entry per episode
                        let (e, agent) = ((t - learners) / n, (t - learners) % n);
                        assert_eq!(agent, j);
                        assert!(entry.is_none_or(|x| x == e));
                        entry = Some(e);
                    }
                }
                let mut seated: Vec<usize> = seating
                    .trainer
                    .iter()
                    .filter(|&&t| t < learners)
                    .copied()
                    .collect();
                seated.sort();
                assert_eq!(
                    seated,
                    (0..learners).collect::<Vec<_>>(),
                    "every learner once"
                );
                entries[entry.unwrap()] += 1;
                for _ in 0..24 {
                    let before = seating.clone();
                    rule.after_step(false, &mut rng, &mut seating);
                    assert_eq!(seating, before, "constant through an episode");
                }
                rule.after_step(true, &mut rng, &mut seating);
            }
            // 1600 expected per slot, 1200 per entry; 5σ ≈ 165 and 150
            for counts in &learner_slot[..learners] {
                assert!(
                    counts.iter().all(|&c| (1435..=1765).contains(&c)),
                    "{counts:?}"
                );
            }
            assert!(
                entries.iter().all(|&c| (1050..=1350).contains(&c)),
                "{entries:?}"
            );
            // evaluation: the learners alone, no draws
            let eval = SeatingRule::evaluation(&population(learners, 4));
            let before = rng.clone();
            assert_eq!(
                eval.first(&mut rng).trainer,
                (0..n).map(|i| i % learners).collect::<Vec<_>>()
            );
            assert_eq!(rng, before);
        }
        assert_eq!(n_trainers(&population(2, 4)), 2);
        assert_eq!(n_acting(&population(1, 4)), 1);
    }

    #[test]
    fn a_seating_survives_its_record_block() {
        let s = Seating {
            trainer: vec![5, 0, 7],
            member: vec![2, 0, 1],
        };
        let mut block = vec![0.0; Seating::record_len(3)];
        s.write(&mut block);
        assert_eq!(Seating::read(&block), s);
    }

    #[test]
    fn trainer_counts_follow_the_scheme() {
        assert_eq!(n_trainers(&run(Scheme::Vanilla)), 3);
        assert_eq!(n_trainers(&run(Scheme::Shared)), 1);
        let mut all = run(Scheme::Shared);
        all.scheme_options.shared_updates = SharedUpdates::All;
        assert_eq!((n_trainers(&all), n_acting(&all)), (3, 1));
        assert_eq!(n_trainers(&run(Scheme::Ensemble)), 9);
    }
}
