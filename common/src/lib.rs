//! What every process of a run shares: the run configuration, the checkpoint format, the run
//! directory, the transition layout, the seating of the training schemes, the policies that act with
//! the networks, the partner zoo and the population, and the files-written-whole helpers.
//!
//! The environment is the `mpe` crate, the networks `nn`, the random streams `rng` and the transport
//! `ipc` (docs/architecture.md).

pub mod checkpoint;
pub mod config;
pub mod error;
pub mod fault;
pub mod fsutil;
#[cfg(any(test, feature = "testing"))]
pub mod mutate;
pub mod partner;
pub mod policy;
pub mod population;
pub mod run_dir;
pub mod seating;
#[cfg(any(test, feature = "testing"))]
pub mod testing;
pub mod transition;
pub mod work_sharing;
