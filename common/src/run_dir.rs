//! The run directory (architecture.md): `config.toml`, `checkpoints/`, `metrics.csv`, `eval.csv`.

use std::path::{Path, PathBuf};

use crate::error::{CommonError, io_error};

/// Paths inside one run directory.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunDir {
    pub root: PathBuf,
}

impl RunDir {
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Self { root: root.into() }
    }

    pub fn config(&self) -> PathBuf {
        self.root.join("config.toml")
    }

    pub fn checkpoints(&self) -> PathBuf {
        self.root.join("checkpoints")
    }

    pub fn checkpoint(&self, episodes: u64) -> PathBuf {
        self.checkpoints()
            .join(crate::checkpoint::Checkpoint::file_name(episodes))
    }

    /// The replay buffer saved beside the newest checkpoint (`--checkpoint-replay`).
    pub fn replay(&self) -> PathBuf {
        self.checkpoints().join("replay.bin")
    }

    pub fn metrics(&self) -> PathBuf {
        self.root.join("metrics.csv")
    }

    pub fn eval_csv(&self) -> PathBuf {
        self.root.join("eval.csv")
    }

    pub fn final_eval(&self) -> PathBuf {
        self.root.join("eval-final.json")
    }

    /// Creates the directory for a new run. An existing, non-empty one is an error unless `force`,
    /// in which case it is emptied first: nothing is replaced without being asked.
    pub fn create(&self, force: bool) -> Result<(), CommonError> {
        let root = &self.root;
        if root.exists() {
            let occupied = !root.is_dir()
                || std::fs::read_dir(root)
                    .map_err(|e| io_error(root, e))?
                    .next()
                    .is_some();
            if occupied && !force {
                return Err(CommonError::BadFile {
                    path: root.clone(),
                    problem: "run directory already exists; pass --force to replace it, or choose another --run-dir"
                        .into(),
                });
            }
            if occupied {
                let removed = if root.is_dir() {
                    std::fs::remove_dir_all(root)
                } else {
                    std::fs::remove_file(root)
                };
                removed.map_err(|e| io_error(root, e))?;
            }
        }
        std::fs::create_dir_all(self.checkpoints()).map_err(|e| io_error(root, e))
    }
}

/// The default run directory of a scheme and seed: `runs/SCHEME-SEED`.
pub fn default_run_dir(scheme: &str, seed: u64) -> PathBuf {
    Path::new("runs").join(format!("{scheme}-{seed}"))
}
