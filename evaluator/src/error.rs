//! Typed errors of the evaluator's edges: the analysis files it writes, requests and configurations it
//! cannot run.

use std::path::PathBuf;

use analysis::AnalysisError;

/// Why an evaluation could not run or write its files.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// Probes, readouts or figures could not be read, written or drawn.
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
    /// A probe file that cannot serve the request.
    #[error("{path}: {problem}")]
    BadProbes {
        /// The probe file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// The Sheldon grid cannot be built for this environment.
    #[error(
        "the Sheldon grid needs as many landmarks as agents and at least 2 agents (this run has {agents} agents, {landmarks} landmarks)"
    )]
    SheldonShape {
        /// Agents of the run.
        agents: usize,
        /// Landmarks of the run.
        landmarks: usize,
    },
    /// The output folder could not be made.
    #[error("{path}: {source}")]
    Io {
        /// The folder.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A checkpoint, config or run-directory file could not be read or written.
    #[error(transparent)]
    Common(#[from] common::error::CommonError),
    /// Partners that cannot be seated.
    #[error(transparent)]
    Partners(#[from] common::partner::ResolveError),
    /// A request whose parts do not go together.
    #[error("{0}")]
    Request(String),
    /// A cross-play matrix that cannot be computed or written.
    #[error("crossplay: {0}")]
    Crossplay(String),
}
