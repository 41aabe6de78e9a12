//! The run directory (architecture.md): `config.toml`, `checkpoints/`, `metrics.csv`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

/// Paths inside one run directory.
#[derive(Debug, Clone)]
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

    pub fn metrics(&self) -> PathBuf {
        self.root.join("metrics.csv")
    }

    /// Creates the directory for a new run. An existing, non-empty one is an error unless `force`,
    /// in which case it is emptied first: nothing is replaced without being asked.
    pub fn create(&self, force: bool) -> Result<()> {
        let root = &self.root;
        if root.exists() {
            let occupied = !root.is_dir() || std::fs::read_dir(root)?.next().is_some();
            if occupied && !force {
                bail!(
                    "run directory {} already exists; pass --force to replace it, or choose another --run-dir",
                    root.display()
                );
            }
            if occupied {
                if root.is_dir() {
                    std::fs::remove_dir_all(root)
                } else {
                    std::fs::remove_file(root)
                }
                .with_context(|| format!("cannot remove {} for --force", root.display()))?;
            }
        }
        std::fs::create_dir_all(self.checkpoints())
            .with_context(|| format!("cannot create run directory {}", root.display()))?;
        Ok(())
    }
}

/// The default run directory of a scheme and seed: `runs/SCHEME-SEED`.
pub fn default_run_dir(scheme: &str, seed: u64) -> PathBuf {
    Path::new("runs").join(format!("{scheme}-{seed}"))
}
