//! Who acts in each env-agent slot under each training scheme (reference spec §3.1–3.4, docs/schemes.md).
//!
//! A [`Seating`] names, for every slot i, the trainer whose actor drives env agent i and, for the
//! ensemble, the member k_i. Trainer ids are the learner's trainer list:
//!
//! ```text
//! vanilla   trainer[i] = i                      (n trainers)
//! shuffle   trainer[i] = σ(i), σ a permutation  (n trainers; σ = identity in the first episode)
//! shared    trainer[i] = 0                      (1 acting network)
//! ensemble  trainer[i] = i·K + k_i, k_i ~ U{0..K−1} independently per agent   (n·K trainers)
//! ```
//!
//! Draws come from the rollout's `Scheme` stream: Fisher–Yates of the identity for the shuffle, one
//! [`below`]`(K)` per agent (in agent order) for the ensemble. Vanilla and shared never draw.

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::config::{RunConfig, Scheme, SharedUpdates, SwitchEvery};
use crate::rng::{below, shuffle};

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
}

impl SeatingRule {
    /// Trainer i on agent i, no draws.
    pub fn vanilla(n_agents: usize) -> Self {
        Self {
            scheme: Scheme::Vanilla,
            n_agents,
            ensemble_size: 1,
            every: SwitchEvery::Episode,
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
            Scheme::Vanilla | Scheme::Shared => SwitchEvery::Episode,
        };
        Self {
            scheme: run.train.scheme,
            n_agents: run.env.n_agents,
            ensemble_size: ensemble_size(run),
            every,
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
        }
    }

    /// The seating of the very first step of a fresh rollout: identity for the episode shuffle (the
    /// reference shuffles after resets, not before the first episode), a draw for the step shuffle and
    /// the ensemble.
    pub fn first(&self, rng: &mut impl Rng) -> Seating {
        let mut seating = self.fixed();
        match (self.scheme, self.every) {
            (Scheme::Shuffle, SwitchEvery::Episode) => {}
            (Scheme::Shuffle | Scheme::Ensemble, _) => self.draw(rng, &mut seating),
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
            Scheme::Vanilla | Scheme::Shared => {}
        }
    }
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
    }
}

/// Actor networks that act (the weights message, the actors' and the evaluator's policies): one per
/// trainer, except shared, which has one network whatever the number of Adam states.
pub fn n_acting(run: &RunConfig) -> usize {
    match run.train.scheme {
        Scheme::Shared => 1,
        _ => n_trainers(run),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{Stream, stream};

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
