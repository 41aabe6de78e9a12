//! Typed errors of the evaluator's edges: archives, probe files, configurations it cannot run.

use std::path::PathBuf;

use crate::npz::NpzError;

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Npz(#[from] NpzError),
    #[error("{path}: {problem}")]
    BadProbes { path: PathBuf, problem: String },
    #[error(
        "the Sheldon grid needs as many landmarks as agents and at least 2 agents (this run has {agents} agents, {landmarks} landmarks)"
    )]
    SheldonShape { agents: usize, landmarks: usize },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: cannot draw the figure: {problem}")]
    Figure { path: PathBuf, problem: String },
    #[error(transparent)]
    Common(#[from] common::error::CommonError),
}
