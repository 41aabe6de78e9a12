//! Shared foundation of `intentions`: the paper-era simple_spread environment, the networks with their
//! forward and backward passes, Adam, seeded random streams, the policies that act with the networks
//! and the scripted Sheldon partner, the run configuration, the transition layout and the checkpoint
//! format.

pub mod checkpoint;
pub mod config;
pub mod env;
pub mod error;
pub mod fault;
pub mod fsutil;
pub mod ipc;
pub mod mutate;
pub mod nn;
pub mod partner;
pub mod policy;
pub mod population;
pub mod process;
pub mod rng;
pub mod run_dir;
pub mod scenario;
pub mod seating;
pub mod sheldon_partner;
#[cfg(any(test, feature = "testing"))]
pub mod testing;
pub mod transition;
pub mod vec_env;
pub mod work_sharing;
