//! The actor side of `intentions`: the rollout loop that turns environment steps into transition
//! records, and the actor process.

pub mod core;
pub mod process;
pub mod protocol;
pub mod rollout;
