//! The actor's work, independent of the transport: fill a batch of transition records with the
//! current policy snapshot, and take new weights between batches.

use common::policy::Policy;
use ipc::{EpisodeSums, TransitionBatchV1};
use nn::Mlp;

use crate::rollout::{EpisodeStats, Rollout};

/// One actor: a rollout, the policy snapshot it acts with, and its counters.
#[derive(Debug)]
pub struct ActorCore {
    /// Which actor this is (0-based; the `actor_id` of its batch headers).
    pub actor_id: u32,
    rollout: Rollout,
    /// The learning networks (the weights message's), then a population's frozen partners.
    policy: Policy,
    /// Networks the weights message replaces: the first of the policy's.
    learning: usize,
    weights_version: u64,
    steps: u64,
}

impl ActorCore {
    /// Actor `actor_id` acting with `actors` (every acting network, in trainer order) and the
    /// population's frozen `partners` after them (none for the other schemes) on `rollout`; weights
    /// version 0 until [`Self::set_weights`].
    pub fn new(actor_id: u32, rollout: Rollout, actors: Vec<Mlp>, partners: Vec<Mlp>) -> Self {
        let learning = actors.len();
        Self {
            actor_id,
            rollout,
            policy: Policy::new(actors.into_iter().chain(partners).collect()),
            learning,
            weights_version: 0,
            steps: 0,
        }
    }

    /// Steps this actor has taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The weights version it acts with (the [`WeightsV1::version`](ipc::WeightsV1) of the newest
    /// weights taken).
    pub fn weights_version(&self) -> u64 {
        self.weights_version
    }

    /// Floats per transition record.
    pub fn record_len(&self) -> usize {
        self.rollout.layout().len()
    }

    /// Replaces the acting weights: `params` holds every acting network's parameters, in trainer order
    /// (docs/schemes.md, "Weights").
    pub fn set_weights(&mut self, params: &[f32], version: u64) {
        let n = self.learning;
        let per = params.len() / n;
        assert_eq!(
            per * n,
            params.len(),
            "weights length is not a multiple of the network count"
        );
        for i in 0..n {
            self.policy.set_params(i, &params[i * per..(i + 1) * per]);
        }
        self.weights_version = version;
    }

    /// Takes `out.len() / record_len` steps, writing their records into `out` (a loaned shared-memory
    /// slice, or a buffer), and returns the batch header, with the rollout streams after the batch.
    pub fn produce(&mut self, out: &mut [f32]) -> TransitionBatchV1 {
        let len = self.record_len();
        assert!(out.len().is_multiple_of(len), "a whole number of records");
        let records = out.len() / len;
        let first_episode_step = self.rollout.episode_step() as u32;
        let mut sums = EpisodeSums::default();
        for chunk in out.chunks_exact_mut(len) {
            if let Some(stats) = self.rollout.step(&mut self.policy, chunk) {
                add(&mut sums, &stats);
            }
        }
        self.steps += records as u64;
        TransitionBatchV1 {
            actor_id: self.actor_id,
            records: records as u32,
            record_len: len as u32,
            first_episode_step,
            weights_version: self.weights_version,
            actor_steps: self.steps,
            episodes: sums,
            rng_state: self.rollout.rngs.to_bytes(),
        }
    }
}

fn add(sums: &mut EpisodeSums, s: &EpisodeStats) {
    sums.episodes += 1;
    sums.reward += s.mean_agent_reward;
    sums.covered += f64::from(u8::from(s.all_covered));
    sums.collisions += s.collisions;
    sums.min_dist += s.mean_min_dist;
}
