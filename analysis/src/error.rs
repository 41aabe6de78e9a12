//! Typed errors of the analysis's edges: npz archives, probe and readout files, figures, the report.

use std::path::PathBuf;

use crate::npz::NpzError;

/// A file the analysis could not read, write or draw.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    /// An npz archive could not be read or written.
    #[error(transparent)]
    Npz(#[from] NpzError),
    /// A probe or readout file whose arrays do not agree.
    #[error("{path}: {problem}")]
    BadProbes {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        problem: String,
    },
    /// A file or folder could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A figure could not be drawn.
    #[error("{path}: cannot draw the figure: {problem}")]
    Figure {
        /// The figure's file.
        path: PathBuf,
        /// What the plotting library said.
        problem: String,
    },
}
