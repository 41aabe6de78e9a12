//! What a training run reports when it ends, whichever transport ran it: the end of `train`, the
//! result of `inproc::train` and `distributed::train` (its own module so that neither runner depends
//! on the command that calls it).

use crate::progress::StopSignal;

/// How a training run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainSummary {
    /// Episodes trained, in total.
    pub episodes: u64,
    /// Environment steps, in total.
    pub steps: u64,
    /// Update rounds, in total.
    pub update_rounds: u64,
    /// Mean policy lag (weight versions between the acting policy and the learner's), over batches.
    pub lag_mean: f64,
    /// Largest policy lag.
    pub lag_max: u64,
    /// The signal that stopped the run early, if any.
    pub interrupted: Option<StopSignal>,
}
