//! The analysis of `intentions`: what runs on recorded data, never on a live run. Probe sets and their
//! npz files, the softmax readout (the classifier and its fused mini-batch step), the Sheldon table, the figures, the
//! reproduction report and the episode viewer's page. It depends on `common` only; the evaluator process and `launch` use it.

pub mod classifier;
pub mod error;
pub mod figures;
pub mod intervention_subspace;
pub mod npz;
pub mod probes;
pub mod readout;
pub mod report;
pub mod sheldon_table;
pub mod softmax_minibatch;
pub mod stats;
pub mod viewer;

pub use error::AnalysisError;
