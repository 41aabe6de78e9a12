//! Rust errors as Python exceptions: a file that cannot be read is an `OSError` (`FileNotFoundError`
//! when it is missing), a file whose content is unusable and every bad argument a `ValueError`; each
//! message names the file or the argument.

use common::error::CommonError;
use mpe::vec_env::LaneError;
use pyo3::PyErr;
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyValueError};

/// The exception for an error of `common`'s file edges.
pub fn common_error(e: CommonError) -> PyErr {
    match &e {
        CommonError::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(e.to_string())
        }
        CommonError::Io { .. } => PyOSError::new_err(e.to_string()),
        CommonError::BadFile { .. } | CommonError::InvalidConfig(_) => {
            PyValueError::new_err(e.to_string())
        }
    }
}

/// The exception for a bad action array or state.
pub fn lane_error(e: LaneError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A `ValueError` with `message`.
pub fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}
