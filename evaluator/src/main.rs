//! `evaluator`: the evaluator process of a run. Started by `intentions train`; runnable alone for
//! debugging. Standalone evaluation of checkpoints is `intentions evaluate`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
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
    if let Some(core) = args.core
        && let Err(e) = common::fsutil::pin_to_core(core)
    {
        eprintln!("evaluator: error: {e}");
        return ExitCode::FAILURE;
    }
    let result = run(&args.run_dir);
    // the last process of a run whose launch was killed cleans the shared memory up
    common::ipc::remove_run_files_if_last(&args.run_dir);
    match result {
        Ok(EvaluatorExit::Finished) => ExitCode::SUCCESS,
        Ok(EvaluatorExit::Interrupted) => ExitCode::from(130),
        Err(e) => {
            eprintln!("evaluator: error: {e}");
            ExitCode::FAILURE
        }
    }
}
