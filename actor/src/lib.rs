//! The actor side of `intentions`: policies acting on observations and the rollout loop that turns
//! environment steps into transition records.

pub mod policy;
pub mod rollout;
