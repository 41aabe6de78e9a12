//! `actor`: one actor process of a run. Started by `intentions train`; runnable alone for debugging.

use std::path::PathBuf;
use std::process::ExitCode;

use actor::process::{ActorArgs, ActorExit, run};
use clap::Parser;

/// An actor process of an `intentions` run: rollouts with the newest weights, transitions to the learner.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Run directory (its config.toml names the run id, through which the processes find each other).
    #[arg(long)]
    run_dir: PathBuf,
    /// This actor's id (0-based).
    #[arg(long, default_value_t = 0)]
    actor_id: u32,
    /// Times this actor slot was started before; a respawned actor gets a fresh random stream.
    #[arg(long, default_value_t = 0)]
    generation: u64,
    /// Continue the rollout streams saved in the newest checkpoint.
    #[arg(long)]
    resume: bool,
    /// Pin the process to this CPU core.
    #[arg(long)]
    core: Option<usize>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    if let Some(core) = args.core
        && let Err(e) = common::fsutil::pin_to_core(core)
    {
        eprintln!("actor {}: error: {e}", args.actor_id);
        return ExitCode::FAILURE;
    }
    let which = ActorArgs {
        actor_id: args.actor_id,
        generation: args.generation,
        resume: args.resume,
    };
    let result = run(&args.run_dir, which);
    // the last process of a run whose launch was killed cleans the shared memory up
    common::ipc::remove_run_files_if_last(&args.run_dir);
    match result {
        Ok(ActorExit::Stopped) => ExitCode::SUCCESS,
        Ok(ActorExit::Interrupted) => ExitCode::from(130),
        Err(e) => {
            eprintln!("actor {}: error: {e}", args.actor_id);
            ExitCode::FAILURE
        }
    }
}
