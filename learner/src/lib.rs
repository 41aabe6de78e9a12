//! The learner side of `intentions`: replay, the MADDPG update and its schedule, the run's books
//! (metrics, checkpoints), and the learner process.

pub mod core;
pub mod maddpg;
pub mod metrics;
pub mod process;
pub mod protocol;
pub mod receipts;
pub mod replay;
pub mod update_schedule;

pub use update_schedule::{Learner, RoundStats};
