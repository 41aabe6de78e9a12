//! The `intentions` command line: every subcommand as a function over the component libraries.

pub mod bench;
pub mod cli;
pub mod distributed;
pub mod inproc;
pub mod progress;
pub mod train;

use std::path::Path;
use std::process::ExitCode;

use actor::policy::Policy;
use anyhow::{Context, Result, bail};
use common::checkpoint::Checkpoint;
use common::scenario::Scenario;
use evaluator::{EvalConfig, evaluate};

use crate::cli::{Cli, Command, EvaluateArgs};

pub fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Replay { scenario } => replay(&scenario),
        Command::Train(args) => train::train(args),
        Command::Evaluate(args) => evaluate_command(args),
        Command::Bench(args) => bench::run(&args),
    }
}

fn replay(path: &Path) -> Result<ExitCode> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let scenario = Scenario::from_json(&text).with_context(|| format!("{}: invalid scenario", path.display()))?;
    let out = serde_json::to_string(&scenario.replay()).expect("a replay always serialises");
    println!("{out}");
    Ok(ExitCode::SUCCESS)
}

/// The checkpoint a path names: the file itself, or the newest in a run directory.
pub fn resolve_checkpoint(path: &Path) -> Result<Checkpoint> {
    let file = if path.is_dir() {
        match Checkpoint::latest_in(path)? {
            Some(p) => p,
            None => bail!("{}: no checkpoint in {}", path.display(), path.join("checkpoints").display()),
        }
    } else if path.exists() {
        path.to_owned()
    } else {
        bail!("{}: no such checkpoint file or run directory", path.display());
    };
    Ok(Checkpoint::load(&file)?)
}

fn evaluate_command(args: EvaluateArgs) -> Result<ExitCode> {
    if args.episodes == 0 {
        bail!("--episodes must be positive");
    }
    let checkpoint = resolve_checkpoint(&args.path)?;
    let mut policy = Policy::new(checkpoint.agents.iter().map(|a| a.actor.clone()).collect());
    let report = evaluate(
        &mut policy,
        &EvalConfig {
            env: checkpoint.config.env,
            episodes: args.episodes,
            episode_len: checkpoint.config.train.episode_len,
            seed: args.seed.unwrap_or(checkpoint.config.train.seed),
        },
    );
    if args.json {
        println!("{}", serde_json::to_string(&report).expect("a report always serialises"));
    } else {
        print!("{}", report.to_text());
    }
    Ok(ExitCode::SUCCESS)
}
