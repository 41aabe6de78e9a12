//! Typed errors at the edges of `common`: files, configs, checkpoints. None inside the math.

use std::path::{Path, PathBuf};

/// A failure of `common` at a file or configuration edge; every message names its file or field.
#[derive(Debug, thiserror::Error)]
pub enum CommonError {
    /// Reading, writing, listing or renaming `path` failed.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory the operation was on.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// `path` was read but its content is unusable: a foreign, truncated or corrupt checkpoint, a
    /// config that does not parse or validate, a malformed CSV or scenario.
    #[error("{path}: {problem}")]
    BadFile {
        /// The file at fault.
        path: PathBuf,
        /// What is wrong with it, in words.
        problem: String,
    },
    /// A configuration value no type can rule out is out of range: `"{field}: {problem}"`.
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
