//! `evaluator`: the evaluator process of a run. Started by `intentions train`; runnable alone for
//! debugging. Standalone evaluation of checkpoints is `intentions evaluate`.

use std::process::ExitCode;

use clap::Parser;
use ipc::process::{ProcessArgs, run_process};

/// The evaluator process of an `intentions` run: periodic and final deterministic evaluations.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    #[command(flatten)]
    process: ProcessArgs,
}

fn main() -> ExitCode {
    let args = Args::parse();
    run_process("evaluator", &args.process, evaluator::process::run)
}
