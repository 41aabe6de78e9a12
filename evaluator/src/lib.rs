//! The evaluator side of `intentions`: deterministic evaluation and the paper's metrics, the Sheldon
//! grid, probe recording, evaluation with other partners and the cross-play matrix, the intervention
//! on h1, the episodes of the viewer, and the evaluator process. What runs on the recorded data
//! (readout, figures, report) is the `analysis` crate.

pub mod batched;
pub mod crossplay;
pub mod edit;
pub mod episode_loop;
pub mod error;
pub mod evaluate;
pub mod intervene;
pub mod lineup;
pub mod probes;
pub mod process;
pub mod session;
pub mod sheldon;
pub mod training;
pub mod view;

pub use error::EvalError;
pub use evaluate::{EvalConfig, EvalReport, evaluate};
