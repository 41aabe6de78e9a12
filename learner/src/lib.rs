//! The learner side of `intentions`: replay, the MADDPG update and its schedule, checkpoints.

pub mod learner;
pub mod maddpg;
pub mod replay;

pub use learner::{Learner, RoundStats};
