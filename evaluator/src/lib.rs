//! The evaluator side of `intentions`: deterministic evaluation and the paper's metrics.

pub mod evaluate;

pub use evaluate::{EvalConfig, EvalReport, evaluate};
