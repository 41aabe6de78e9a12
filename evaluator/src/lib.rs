//! The evaluator side of `intentions`: deterministic evaluation and the paper's metrics, the Sheldon
//! grid, probe recording, the softmax readout, the figures, and the evaluator process.

pub mod classifier;
pub mod error;
pub mod evaluate;
pub mod figures;
pub mod kernel;
pub mod npz;
pub mod probes;
pub mod process;
pub mod readout;
pub mod report;
pub mod session;
pub mod sheldon;
pub mod stats;
pub mod training;

pub use error::EvalError;
pub use evaluate::{EvalConfig, EvalReport, evaluate};
