//! The actor side of `intentions`: policies acting on observations, the scripted Sheldon partners,
//! the rollout loop that turns environment steps into transition records, and the actor process.

pub mod core;
pub mod policy;
pub mod process;
pub mod protocol;
pub mod rollout;
pub mod sheldon;
