//! The actor side of `intentions`: policies acting on observations, the scripted Sheldon partners,
//! and the rollout loop that turns environment steps into transition records.

pub mod policy;
pub mod rollout;
pub mod sheldon;
