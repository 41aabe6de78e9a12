//! The evaluator side of `intentions`: deterministic evaluation, the paper's metrics, and the
//! evaluator process.

pub mod evaluate;
pub mod process;

pub use evaluate::{EvalConfig, EvalReport, evaluate};
