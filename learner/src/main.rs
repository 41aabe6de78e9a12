//! `learner`: the learner process of a run. Started by `intentions train`; runnable alone for debugging.

use std::process::ExitCode;

use clap::Parser;
use ipc::process::{ProcessArgs, run_process};

/// The learner process of an `intentions` run: replay, MADDPG updates, weights broadcast.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    #[command(flatten)]
    process: ProcessArgs,
    /// Continue from the newest checkpoint of the run directory.
    #[arg(long)]
    resume: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    run_process("learner", &args.process, |run_dir| {
        learner::process::run(run_dir, args.resume)
    })
}
