//! One joint environment step as a flat `[f32]` record: what actors send and the learner stores.
//!
//! ```text
//! [ obs (n·obs_dim) | actions (n·5) | rewards (n) | next_obs (n·obs_dim) | done (n)
//!   | trainer (n) | member (n) | next_trainer (n) | next_member (n) ]
//! ```
//!
//! Agent i's part of each block is the i-th chunk, in env-agent order. `next_obs` is the true next
//! observation, also at the last step of an episode, and `done` is always 0 here (reference §2.5).
//!
//! The last four blocks are the training scheme's seating as floats (`common::seating`, exact small
//! integers): `trainer[i]` is the learner's trainer that acted in slot i at this step and `member[i]`
//! its ensemble member; `next_*` is the seating in force *after* the step, i.e. what the reference's
//! (shuffled) trainer list is when an update runs right after this step. For the episode shuffle the
//! two differ only at the last step of an episode (the list is reshuffled after the reset, before the
//! update). Vanilla records `trainer = next_trainer = 0..n`, `member = 0`.
//!
//! The population scheme's records end with one more block, `partner_next_action (n·5)`: for every
//! slot a frozen partner held, the action that partner takes at `next_obs` (its deterministic mode,
//! the a'_j of its slot in the learners' TD target, exactly); zeros in the learners' slots.
//!
//! With the intention objective (`RunConfig::intention`) the records end with `final_landmark (n)`:
//! for each env agent, the landmark it covers at the last step of the episode the record belongs to
//! (the readout's label: the one landmark within 0.1, [`NO_LANDMARK`] for none or several). Only the
//! last step's record knows it when it is written; the others carry [`LANDMARK_PENDING`] until the
//! learner's replay fills them in from that last record (`learner::replay`).

use std::ops::Range;

use crate::config::{RunConfig, Scheme};
use crate::seating::Seating;
use mpe::{ACTION_DIM, EnvConfig};

/// `final_landmark` of a record whose episode has not ended yet.
pub const LANDMARK_PENDING: f32 = -1.0;
/// `final_landmark` of an agent that covers no landmark, or several, at the end (unlabelled).
pub const NO_LANDMARK: f32 = -2.0;

/// Offsets of the blocks of a transition record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TransitionLayout {
    /// Agents n of the environment.
    pub n_agents: usize,
    /// Length of one agent's observation (reference §1.5: 18 with 3 agents and 3 landmarks).
    pub obs_dim: usize,
    /// The records carry the partners' next actions (the population scheme).
    pub partner_actions: bool,
    /// The records end with every agent's final landmark (the intention objective).
    pub final_landmarks: bool,
}

impl TransitionLayout {
    /// The layout of `env`'s records without the population block (every scheme but population).
    pub fn new(env: &EnvConfig) -> Self {
        Self {
            n_agents: env.n_agents,
            obs_dim: env.obs_dim(),
            partner_actions: false,
            final_landmarks: false,
        }
    }

    /// The layout of the records of `run` (with the partners' next actions for the population scheme,
    /// the final landmarks with the intention objective).
    pub fn for_run(run: &RunConfig) -> Self {
        Self {
            partner_actions: run.train.scheme == Scheme::Population,
            final_landmarks: run.intention.is_some(),
            ..Self::new(&run.env)
        }
    }

    /// Floats in one record.
    pub fn len(&self) -> usize {
        self.n_agents * (2 * self.obs_dim + ACTION_DIM + 2)
            + 2 * Seating::record_len(self.n_agents)
            + if self.partner_actions {
                self.n_agents * ACTION_DIM
            } else {
                0
            }
            + if self.final_landmarks {
                self.n_agents
            } else {
                0
            }
    }

    /// Whether a record has no floats (never, for a valid environment).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `obs (n·obs_dim)`: agent after agent, each its observation before the step.
    pub fn obs(&self) -> Range<usize> {
        0..self.n_agents * self.obs_dim
    }

    /// `actions (n·5)`: agent after agent, each the 5-vector it sent to the environment.
    pub fn actions(&self) -> Range<usize> {
        let start = self.obs().end;
        start..start + self.n_agents * ACTION_DIM
    }

    /// `rewards (n)`: each agent's reward for the step.
    pub fn rewards(&self) -> Range<usize> {
        let start = self.actions().end;
        start..start + self.n_agents
    }

    /// `next_obs (n·obs_dim)`: each agent's observation after the step (also at an episode's last step).
    pub fn next_obs(&self) -> Range<usize> {
        let start = self.rewards().end;
        start..start + self.n_agents * self.obs_dim
    }

    /// `done (n)`: always 0 (the environment never ends an episode, it is truncated; reference
    /// §2.5).
    pub fn done(&self) -> Range<usize> {
        let start = self.next_obs().end;
        start..start + self.n_agents
    }

    /// `[trainer (n) | member (n)]` of this step.
    pub fn seating(&self) -> Range<usize> {
        let start = self.done().end;
        start..start + Seating::record_len(self.n_agents)
    }

    /// `trainer (n)` of this step.
    pub fn trainer(&self) -> Range<usize> {
        let start = self.done().end;
        start..start + self.n_agents
    }

    /// `[next_trainer (n) | next_member (n)]`: the seating after this step.
    pub fn next_seating(&self) -> Range<usize> {
        let start = self.seating().end;
        start..start + Seating::record_len(self.n_agents)
    }

    /// `next_trainer (n)`.
    pub fn next_trainer(&self) -> Range<usize> {
        let start = self.seating().end;
        start..start + self.n_agents
    }

    /// `partner_next_action (n·5)` (population records only; empty otherwise).
    pub fn partner_next_actions(&self) -> Range<usize> {
        let start = self.next_seating().end;
        let len = if self.partner_actions {
            self.n_agents * ACTION_DIM
        } else {
            0
        };
        start..start + len
    }

    /// `final_landmark (n)` (with the intention objective only; empty otherwise).
    pub fn final_landmarks(&self) -> Range<usize> {
        let start = self.partner_next_actions().end;
        start..self.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_tile_the_record() {
        let l = TransitionLayout::new(&EnvConfig::default());
        assert_eq!(l.len(), 3 * (36 + 5 + 2) + 12);
        assert_eq!(l.seating().start, l.done().end);
        assert_eq!(l.next_seating().end, l.len());
        assert_eq!(l.trainer().end, l.seating().start + 3);
        assert_eq!(l.next_obs().len(), 54);
        assert!(l.partner_next_actions().is_empty());
        let mut run = RunConfig::default();
        run.train.scheme = Scheme::Population;
        let p = TransitionLayout::for_run(&run);
        assert_eq!(p.len(), l.len() + 15);
        assert_eq!(p.partner_next_actions(), l.len()..l.len() + 15);
        assert!(p.final_landmarks().is_empty());
        run.intention = Some(crate::config::IntentionConfig { weight: 1.0 });
        let i = TransitionLayout::for_run(&run);
        assert_eq!(i.len(), p.len() + 3);
        assert_eq!(i.partner_next_actions(), p.partner_next_actions());
        assert_eq!(i.final_landmarks(), p.len()..p.len() + 3);
    }
}
