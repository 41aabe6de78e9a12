//! `evaluator`: the evaluator process of a run. Started by `intentions train`; runnable alone for
//! debugging. Standalone evaluation of checkpoints is `intentions evaluate`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use common::process::{ProcessEnd, run_process};
use evaluator::process::{EvaluatorExit, run};

/// The evaluator process of an `intentions` run: periodic and final deterministic evaluations.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Run directory (its config.toml names the run id, through which the processes find each other).
    #[arg(long)]
    run_dir: PathBuf,
    /// Pin the process to this CPU core.
    #[arg(long)]
    core: Option<usize>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    run_process("evaluator", &args.run_dir, args.core, || {
        run(&args.run_dir).map(|exit| match exit {
            EvaluatorExit::Finished => ProcessEnd::Finished,
            EvaluatorExit::Interrupted => ProcessEnd::Interrupted,
        })
    })
}
