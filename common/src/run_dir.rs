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

    /// The lock file a training run holds while it trains here ([`RunDir::lock`]).
    pub fn lock_file(&self) -> PathBuf {
        self.root.join(".lock")
    }

    /// Claims the (existing) directory for one training run: an exclusive lock on `RUN_DIR/.lock`,
    /// held as long as the returned value lives (and by every process that inherits it). A second
    /// run in the same directory, new or resumed, is refused while the first still trains.
    pub fn lock(&self) -> Result<RunLock, CommonError> {
        let path = self.lock_file();
        let file = std::fs::File::options()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(|e| io_error(&path, e))?;
        match file.try_lock() {
            Ok(()) => Ok(RunLock { file }),
            Err(std::fs::TryLockError::WouldBlock) => Err(CommonError::BadFile {
                path: self.root.clone(),
                problem: "another intentions run is training in this run directory; wait for it to end or stop it first".into(),
            }),
            Err(std::fs::TryLockError::Error(e)) => Err(io_error(&path, e)),
        }
    }

    /// Creates the directory for a new run and claims it ([`RunDir::lock`]). An existing, non-empty
    /// one is an error unless `force`, in which case it is emptied first: nothing is replaced without
    /// being asked, and never while another run trains in it.
    pub fn create(&self, force: bool) -> Result<RunLock, CommonError> {
        let root = &self.root;
        if root.exists() && !root.is_dir() {
            if !force {
                return Err(self.occupied());
            }
            std::fs::remove_file(root).map_err(|e| io_error(root, e))?;
        }
        std::fs::create_dir_all(root).map_err(|e| io_error(root, e))?;
        let lock = self.lock()?;
        let lock_name = self.lock_file();
        let others: Vec<PathBuf> = std::fs::read_dir(root)
            .map_err(|e| io_error(root, e))?
            .map(|e| e.map(|e| e.path()).map_err(|e| io_error(root, e)))
            .collect::<Result<Vec<_>, _>>()?
            .into_iter()
            .filter(|p| *p != lock_name)
            .collect();
        if !others.is_empty() && !force {
            return Err(self.occupied());
        }
        for path in others {
            let removed = if path.is_dir() {
                std::fs::remove_dir_all(&path)
            } else {
                std::fs::remove_file(&path)
            };
            removed.map_err(|e| io_error(&path, e))?;
        }
        std::fs::create_dir_all(self.checkpoints()).map_err(|e| io_error(root, e))?;
        Ok(lock)
    }

    /// Removes the temporary files of atomic writes (`.NAME.tmp-PID`, `common::fsutil`) that a
    /// killed process left in the run directory and its checkpoints. Only for the holder of the
    /// run's lock: no other process writes here then. Returns the files removed.
    pub fn remove_partial_writes(&self) -> usize {
        let mut removed = 0;
        for dir in [self.root.clone(), self.checkpoints()] {
            let Ok(entries) = std::fs::read_dir(&dir) else {
                continue;
            };
            for entry in entries.flatten() {
                let name = entry.file_name().to_string_lossy().into_owned();
                if name.starts_with('.') && name.contains(".tmp-") && entry.path().is_file() {
                    removed += usize::from(std::fs::remove_file(entry.path()).is_ok());
                }
            }
        }
        removed
    }

    fn occupied(&self) -> CommonError {
        CommonError::BadFile {
            path: self.root.clone(),
            problem: "run directory already exists; pass --force to replace it, or choose another --run-dir".into(),
        }
    }
}

/// A training run's claim on its run directory; released when dropped (and when every process that
/// inherited the file has exited).
#[derive(Debug)]
pub struct RunLock {
    /// The locked `RUN_DIR/.lock`.
    pub file: std::fs::File,
}

/// The default run directory of a scheme and seed: `runs/SCHEME-SEED`.
pub fn default_run_dir(scheme: &str, seed: u64) -> PathBuf {
    Path::new("runs").join(format!("{scheme}-{seed}"))
}
