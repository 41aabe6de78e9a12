//! The messages that cross shared memory: `#[repr(C)]` headers with a layout version in their type
//! name, the limits that size them, and the event ids.
#![allow(unsafe_code)] // the ZeroCopySend derive emits `unsafe impl`

use iceoryx2::prelude::*;

pub use common::checkpoint::RNG_STATE_BYTES;
pub use common::config::MAX_ACTORS;

/// Event ids.
pub mod event {
    /// Actor → learner: "my publisher exists, connect to it" (id = HELLO + actor id).
    pub const HELLO: usize = 1;
    /// Actor → learner: a batch was sent.
    pub const DATA: usize = 100;
    /// Learner → actors: the HELLOs so far are connected.
    pub const ACK: usize = 1;
    /// Learner → everyone: new control values or weights.
    pub const CONTROL: usize = 2;
    /// Learner → launch: new status.
    pub const STATUS: usize = 3;
}

/// Summary of the episodes a batch completed (sums; divide by `episodes`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct EpisodeSums {
    /// Episodes the batch ended (0: the other sums are 0 too).
    pub episodes: u64,
    /// Sum over those episodes of the mean over agents of each agent's summed episode reward.
    pub reward: f64,
    /// Episodes that ended with every landmark covered at the final step (reference §3.6), as f64.
    pub covered: f64,
    /// Sum over those episodes of the agent–agent collisions (each pair once, self excluded;
    /// reference §3.6).
    pub collisions: f64,
    /// Sum over those episodes of the per-episode mean over steps of the mean landmark-to-closest-agent
    /// distance (world units).
    pub min_dist: f64,
}

/// Header of a batch of transition records (layout in `common::transition`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("intentions::TransitionBatchV1")]
pub struct TransitionBatchV1 {
    /// Which actor sent the batch (0-based, below [`MAX_ACTORS`]).
    pub actor_id: u32,
    /// Records in the payload.
    pub records: u32,
    /// Floats per record (a check against a mismatched config).
    pub record_len: u32,
    /// Step within its episode of the first record (so record r ends an episode when
    /// `(first_episode_step + r + 1) % episode_len == 0`).
    pub first_episode_step: u32,
    /// The weights version the actor acted with.
    pub weights_version: u64,
    /// Steps this actor has sent in total, this batch included.
    pub actor_steps: u64,
    /// The episodes this batch ended.
    pub episodes: EpisodeSums,
    /// The actor's rollout random streams after this batch (bincode, fixed-width).
    pub rng_state: [u8; RNG_STATE_BYTES],
}

impl Default for TransitionBatchV1 {
    fn default() -> Self {
        Self {
            actor_id: 0,
            records: 0,
            record_len: 0,
            first_episode_step: 0,
            weights_version: 0,
            actor_steps: 0,
            episodes: EpisodeSums::default(),
            rng_state: [0; RNG_STATE_BYTES],
        }
    }
}

/// Header of the actor weights: all actors' parameters concatenated, agent after agent, each in the
/// layout of `nn` (W₁, b₁, W₂, b₂, W₃, b₃; each W column-major out × in).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("intentions::WeightsV1")]
pub struct WeightsV1 {
    /// Increases by one with every update round (0 = the initial networks).
    pub version: u64,
    /// Update rounds the learner has run when these weights were published.
    pub update_rounds: u64,
    /// Environment steps (transition records) the learner has stored when these weights were published.
    pub steps: u64,
    /// Training episodes the learner has consumed when these weights were published.
    pub episodes: u64,
    /// Floats of one acting network: the payload is `params_per_actor × n_acting` floats.
    pub params_per_actor: u64,
}

/// Credits and the stop flag.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("intentions::ControlV1")]
pub struct ControlV1 {
    /// `credit[i]`: total steps actor i may have sent.
    pub credit: [u64; MAX_ACTORS],
    /// Actor i's connection was acknowledged (`connected[i] == 1`).
    pub connected: [u32; MAX_ACTORS],
    /// The newest weights version.
    pub weights_version: u64,
    /// 1 = stop now.
    pub stop: u32,
    /// Padding to a multiple of 8 bytes (always 0).
    pub _pad: u32,
}

/// What the learner reports to launch (also its heartbeat).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("intentions::StatusV1")]
pub struct StatusV1 {
    /// Training episodes consumed so far.
    pub episodes: u64,
    /// The episode budget, `train.episodes` of the run's config.
    pub target_episodes: u64,
    /// Environment steps (transition records) the learner has stored.
    pub steps: u64,
    /// Update rounds run (reference §2.5).
    pub update_rounds: u64,
    /// The newest weights version published.
    pub weights_version: u64,
    /// Mean policy lag in weight versions per batch (how far behind the acting weights were).
    pub lag_mean: f64,
    /// Largest policy lag of a batch, in weight versions.
    pub lag_max: u64,
    /// Mean episode reward of the current metrics window (of the last written window while the current
    /// one is empty).
    pub recent_reward: f64,
    /// Increases with every status message.
    pub beat: u64,
    /// 1 = training is finished and the final checkpoint is written.
    pub done: u32,
    /// Padding to a multiple of 8 bytes (always 0).
    pub _pad: u32,
}
