//! What the `main` of every process of a run does around its work: pin to the core it was given,
//! run, let the last process of the run remove the run's shared memory, and turn the outcome into
//! the exit code (0 finished, 130 interrupted by SIGINT/SIGTERM, 1 an error printed as
//! `NAME: error: …`, never a panic).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The flags every process of a run takes (flattened into each process's own arguments).
#[derive(Debug, Clone, clap::Args)]
pub struct ProcessArgs {
    /// Run directory (its config.toml names the run id, through which the processes find each other).
    #[arg(long)]
    pub run_dir: PathBuf,
    /// Pin the process to this CPU core.
    #[arg(long)]
    pub core: Option<usize>,
}

/// How a process's work ended, as its exit code says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProcessEnd {
    /// The run finished (or the learner said stop): exit 0.
    Finished,
    /// SIGINT or SIGTERM: exit 130.
    Interrupted,
}

/// Pins to `args.core` (if given), runs `work`, removes the run's iceoryx2 files if this is the run's
/// last process, and returns the exit code; `name` prefixes the error message.
pub fn run_process<X: Into<ProcessEnd>, E: std::fmt::Display>(
    name: &str,
    args: &ProcessArgs,
    work: impl FnOnce(&Path) -> Result<X, E>,
) -> ExitCode {
    let run_dir = args.run_dir.as_path();
    let result = match args.core.map(common::fsutil::pin_to_core) {
        Some(Err(e)) => Err(e.to_string()),
        _ => work(run_dir).map(Into::into).map_err(|e| e.to_string()),
    };
    // the last process of a run whose launch was killed cleans the shared memory up
    crate::remove_run_files_if_last(run_dir);
    match result {
        Ok(ProcessEnd::Finished) => ExitCode::SUCCESS,
        Ok(ProcessEnd::Interrupted) => ExitCode::from(130),
        Err(e) => {
            eprintln!("{name}: error: {e}");
            ExitCode::FAILURE
        }
    }
}
