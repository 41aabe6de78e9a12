//! `learner`: the learner process of a run. Started by `intentions train`; runnable alone for debugging.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use learner::process::{LearnerExit, run};

/// The learner process of an `intentions` run: replay, MADDPG updates, weights broadcast.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Run directory (its config.toml names the run id, through which the processes find each other).
    #[arg(long)]
    run_dir: PathBuf,
    /// Continue from the newest checkpoint of the run directory.
    #[arg(long)]
    resume: bool,
    /// Pin the process to this CPU core.
    #[arg(long)]
    core: Option<usize>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let result = args
        .core
        .map_or(Ok(()), common::fsutil::pin_to_core)
        .map_err(Into::into)
        .and_then(|()| run(&args.run_dir, args.resume));
    // the last process of a run whose launch was killed cleans the shared memory up
    common::ipc::remove_run_files_if_last(&args.run_dir);
    match result {
        Ok(LearnerExit::Finished) => ExitCode::SUCCESS,
        Ok(LearnerExit::Interrupted) => ExitCode::from(130),
        Err(e) => {
            eprintln!("learner: error: {e}");
            ExitCode::FAILURE
        }
    }
}
