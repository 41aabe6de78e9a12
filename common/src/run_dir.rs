//! The run directory (architecture.md): `config.toml`, `checkpoints/`, `metrics.csv`, `eval.csv`,
//! `resumes.csv`.

use std::path::{Path, PathBuf};

use crate::error::{CommonError, io_error};

/// Paths inside one run directory.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunDir {
    /// The run directory itself (`--run-dir`).
    pub root: PathBuf,
}

impl RunDir {
    /// The run directory at `root` (nothing is created).
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Self { root: root.into() }
    }

    /// `config.toml`: the run's [`crate::config::ConfigFile`].
    pub fn config(&self) -> PathBuf {
        self.root.join("config.toml")
    }

    /// `checkpoints/`: one `ckpt-NNNNNNNNN.bin` per saved episode mark.
    pub fn checkpoints(&self) -> PathBuf {
        self.root.join("checkpoints")
    }

    /// The checkpoint taken after `episodes` training episodes.
    pub fn checkpoint(&self, episodes: u64) -> PathBuf {
        self.checkpoints()
            .join(crate::checkpoint::Checkpoint::file_name(episodes))
    }

    /// The replay buffer saved with a checkpoint (at a stop, or beside every one with
    /// `--checkpoint-replay`), stamped with its episode count.
    pub fn replay(&self) -> PathBuf {
        self.checkpoints().join("replay.bin")
    }

    /// `metrics.csv`: one row per `train.metrics_every` episodes (the learning curve).
    pub fn metrics(&self) -> PathBuf {
        self.root.join("metrics.csv")
    }

    /// `eval.csv`: the evaluator's periodic deterministic evaluations.
    pub fn eval_csv(&self) -> PathBuf {
        self.root.join("eval.csv")
    }

    /// `readout.csv`: the readouts the evaluator fits during training, one row per mark, reader,
    /// target and step.
    pub fn readout_csv(&self) -> PathBuf {
        self.root.join("readout.csv")
    }

    /// `logs/`: the stdout and stderr of each process of the run.
    pub fn logs(&self) -> PathBuf {
        self.root.join("logs")
    }

    /// `eval-final.json`: the final evaluation (metrics, and the Sheldon grid when it ran).
    pub fn final_eval(&self) -> PathBuf {
        self.root.join("eval-final.json")
    }

    /// `summary.json`: what `intentions reproduce` records of a finished run (its evaluation and
    /// readout digest, its times).
    pub fn summary(&self) -> PathBuf {
        self.root.join("summary.json")
    }

    /// `readout.npz`: the final readouts of every reader, target, step and feature.
    pub fn readout(&self) -> PathBuf {
        self.root.join("readout.npz")
    }

    /// `probes.npz`: the final probes the readouts are fitted on.
    pub fn probes(&self) -> PathBuf {
        self.root.join("probes.npz")
    }

    /// One row per resume of the run ([`Resume`]).
    pub fn resumes(&self) -> PathBuf {
        self.root.join("resumes.csv")
    }

    /// Appends `resume` to resumes.csv (created with its header first).
    pub fn record_resume(&self, resume: &Resume) -> Result<(), CommonError> {
        use std::io::Write;
        let path = self.resumes();
        let new = !path.exists();
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|e| io_error(&path, e))?;
        let mut row = String::new();
        if new {
            row.push_str(RESUMES_HEADER);
            row.push('\n');
        }
        let reason = resume.reason.replace(['\n', '\r'], " ");
        row.push_str(&format!(
            "{},{},{reason}\n",
            resume.episodes,
            u8::from(resume.exact)
        ));
        file.write_all(row.as_bytes())
            .map_err(|e| io_error(&path, e))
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

/// The header of resumes.csv.
pub const RESUMES_HEADER: &str = "episodes,exact,reason";

/// One resume of a run: a row of `RUN/resumes.csv`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Resume {
    /// The episode count of the checkpoint the run resumed from.
    pub episodes: u64,
    /// The resumed run continues exactly as the uninterrupted one would have: the replay buffer was
    /// restored and every actor stopped at an episode boundary (a stop by SIGINT or SIGTERM of an
    /// inproc or lockstep run). Not after a crash (no replay saved with the newest checkpoint), nor
    /// when free-running actors stopped mid-episode.
    pub exact: bool,
    /// What was or was not restored, in words (the rest of the row, commas allowed).
    pub reason: String,
}

impl Resume {
    /// One line for people: `resumed from episode 40 exactly (…)` or `… not exactly: …`.
    pub fn describe(&self) -> String {
        let how = if self.exact { "exactly" } else { "not exactly" };
        format!(
            "resumed from episode {} {how}: {}",
            self.episodes, self.reason
        )
    }
}

/// The resumes of the run in `run_dir`, oldest first; none when it has no resumes.csv.
pub fn read_resumes(run_dir: &Path) -> Result<Vec<Resume>, CommonError> {
    let path = RunDir::new(run_dir).resumes();
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(io_error(&path, e)),
    };
    let bad = |line: usize, problem: &str| CommonError::BadFile {
        path: path.clone(),
        problem: format!("line {line}: {problem}"),
    };
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, header)) if header == RESUMES_HEADER => {}
        _ => return Err(bad(1, &format!("the header is not `{RESUMES_HEADER}`"))),
    }
    lines
        .filter(|(_, l)| !l.is_empty())
        .map(|(i, line)| {
            let mut fields = line.splitn(3, ',');
            let (Some(episodes), Some(exact), Some(reason)) =
                (fields.next(), fields.next(), fields.next())
            else {
                return Err(bad(i + 1, "expected episodes,exact,reason"));
            };
            Ok(Resume {
                episodes: episodes
                    .parse()
                    .map_err(|_| bad(i + 1, "episodes is not a count"))?,
                exact: match exact {
                    "1" => true,
                    "0" => false,
                    _ => return Err(bad(i + 1, "exact is neither 0 nor 1")),
                },
                reason: reason.to_owned(),
            })
        })
        .collect()
}

/// The default run directory of a scheme and seed: `runs/SCHEME-SEED`.
pub fn default_run_dir(scheme: &str, seed: u64) -> PathBuf {
    Path::new("runs").join(format!("{scheme}-{seed}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resumes_are_appended_and_read_back_and_a_foreign_file_is_refused_naming_it() {
        let root = std::env::temp_dir().join(format!("intentions-resumes-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        std::fs::create_dir_all(&root).unwrap();
        let dir = RunDir::new(&root);
        assert_eq!(read_resumes(&root).unwrap(), Vec::new());
        let rows = [
            Resume {
                episodes: 40,
                exact: true,
                reason: "replay and episode boundaries restored".into(),
            },
            Resume {
                episodes: 120,
                exact: false,
                reason: "no replay saved, the buffer refills".into(),
            },
        ];
        for r in &rows {
            dir.record_resume(r).unwrap();
        }
        assert_eq!(read_resumes(&root).unwrap(), rows);
        let text = std::fs::read_to_string(dir.resumes()).unwrap();
        assert!(text.starts_with("episodes,exact,reason\n40,1,"), "{text}");
        std::fs::write(dir.resumes(), "episodes,exact,reason\n40,yes,x\n").unwrap();
        let err = read_resumes(&root).unwrap_err().to_string();
        assert!(
            err.contains("resumes.csv") && err.contains("line 2"),
            "{err}"
        );
        std::fs::remove_dir_all(&root).unwrap();
    }
}
