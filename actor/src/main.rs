//! `actor`: one actor process of a run. Started by `intentions train`; runnable alone for debugging.

use std::process::ExitCode;

use actor::process::{ActorArgs, run};
use clap::Parser;
use ipc::process::{ProcessArgs, run_process};

/// An actor process of an `intentions` run: rollouts with the newest weights, transitions to the learner.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    #[command(flatten)]
    process: ProcessArgs,
    /// This actor's id (0-based).
    #[arg(long, default_value_t = 0)]
    actor_id: u32,
    /// Times this actor slot was started before; a respawned actor gets a fresh random stream.
    #[arg(long, default_value_t = 0)]
    generation: u64,
    /// Continue the rollout streams saved in the newest checkpoint.
    #[arg(long)]
    resume: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let which = ActorArgs {
        actor_id: args.actor_id,
        generation: args.generation,
        resume: args.resume,
    };
    let name = format!("actor {}", args.actor_id);
    run_process(&name, &args.process, |run_dir| run(run_dir, which))
}
