//! Typed errors at the edges of `common`: files, configs, checkpoints. None inside the math.

use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum CommonError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {problem}")]
    BadFile { path: PathBuf, problem: String },
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
}

/// An I/O error that names its file.
pub fn io_error(path: &Path, source: std::io::Error) -> CommonError {
    CommonError::Io {
        path: path.to_owned(),
        source,
    }
}
