//! The evaluator side of `intentions`: deterministic evaluation and the paper's metrics, the Sheldon
//! grid, probe recording, the softmax readout, and the figures.

pub mod evaluate;
pub mod npz;

pub use evaluate::{EvalConfig, EvalReport, evaluate};
