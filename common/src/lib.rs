//! Shared foundation of `intentions`: the paper-era simple_spread environment, the networks with their
//! forward and backward passes, Adam, seeded random streams, configuration and the checkpoint format.

pub mod env;
pub mod nn;
pub mod rng;
pub mod scenario;
