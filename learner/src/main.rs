//! `learner`: the learner process of a run. Started by `intentions train`; runnable alone for debugging.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use common::process::{ProcessEnd, run_process};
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
    run_process("learner", &args.run_dir, args.core, || {
        run(&args.run_dir, args.resume).map(|exit| match exit {
            LearnerExit::Finished => ProcessEnd::Finished,
            LearnerExit::Interrupted => ProcessEnd::Interrupted,
        })
    })
}
