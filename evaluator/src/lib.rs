//! The evaluator side of `intentions`: deterministic evaluation and the paper's metrics
//! (`evaluate`), what `intentions evaluate` does with them (`evaluate_command`), the Sheldon grid
//! (`sheldon_grid`), probe recording (`probe_recording`), evaluation with other partners
//! (`partner_evaluation`, batched in `batched_partner_evaluation`) and the cross-play matrix
//! (`crossplay`), the intervention on h1 (`intervention_edit`, `intervention_experiment`), the
//! episodes of the viewer (`view`), and the evaluator process (`process`, with what it records
//! during training in `training_recorder`). All of them play their episodes through the one loop of
//! `episode_loop`. What runs on the recorded data (readout, figures, report) is the `analysis` crate.

pub mod batched_partner_evaluation;
pub mod crossplay;
pub mod episode_loop;
pub mod error;
pub mod evaluate;
pub mod evaluate_command;
pub mod intervention_edit;
pub mod intervention_experiment;
pub mod partner_evaluation;
pub mod probe_recording;
pub mod process;
pub mod sheldon_grid;
pub mod training_recorder;
pub mod view;

pub use error::EvalError;
pub use evaluate::{EvalConfig, EvalReport, evaluate};
