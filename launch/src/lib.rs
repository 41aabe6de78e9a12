//! The `intentions` command line: every subcommand as a function over the component libraries.

pub mod bench;
pub mod beyond_command;
pub mod cli;
pub mod compare_command;
pub mod crossplay_command;
pub mod distributed;
pub mod fma_peak;
pub mod inproc;
pub mod progress;
pub mod reproduce;
pub mod summary;
pub mod supervisor;
pub mod train;
pub mod view_command;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Result, bail};
use common::checkpoint::Checkpoint;
use evaluator::evaluate_command::{self, InterveneRequest, Request, Source};
use mpe::scenario::Scenario;

use crate::cli::{Cli, Command, EvaluateArgs};

/// Runs the subcommand of `cli`; the exit code is 0, or 128 + the signal that stopped a run.
pub fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Replay { scenario } => replay(&scenario),
        Command::Train(args) => train::train(args),
        Command::Evaluate(args) => evaluate_command(args),
        Command::Bench(args) => bench::run(&args),
        Command::Reproduce(args) => reproduce::run(&args),
        Command::View(args) => view_command::run(&args),
        Command::Crossplay(args) => crossplay_command::run(&args),
    }
}

fn replay(path: &Path) -> Result<ExitCode> {
    let scenario = Scenario::load(path)?;
    let out = serde_json::to_string(&scenario.replay()).expect("a replay always serialises");
    println!("{out}");
    Ok(ExitCode::SUCCESS)
}

/// The checkpoint a path names: the file itself, or the newest in a run directory.
pub fn resolve_checkpoint(path: &Path) -> Result<Checkpoint> {
    Ok(Checkpoint::load(&Checkpoint::file_of(path)?)?)
}

/// The folder a run's files go to: the run directory itself, or the one holding `checkpoints/FILE`.
pub fn run_dir_of(path: &Path) -> PathBuf {
    if path.is_dir() {
        return path.to_owned();
    }
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    match parent.file_name() {
        Some(name) if name == "checkpoints" => parent.parent().unwrap_or(Path::new(".")).to_owned(),
        _ => parent.to_owned(),
    }
}

fn evaluate_command(args: EvaluateArgs) -> Result<ExitCode> {
    if args.episodes == 0 {
        bail!("--episodes must be positive");
    }
    if let Some(core) = args.core {
        common::fsutil::pin_to_core(core)?;
    }
    let is_npz = args.path.is_file() && args.path.extension().is_some_and(|e| e == "npz");
    let (source, seed) = if is_npz {
        if !args.readout {
            bail!(
                "{}: a probes file can only be read out: add --readout",
                args.path.display()
            );
        }
        (Source::Probes(args.path.clone()), args.seed.unwrap_or(1))
    } else {
        let checkpoint = resolve_checkpoint(&args.path)?;
        let seed = args.seed.unwrap_or(checkpoint.config.train.seed);
        let steps = checkpoint.config.train.episode_len;
        if args.intervene
            && let Some(bad) = args.intervene_onsets.iter().find(|&&t| t >= steps)
        {
            bail!(
                "--intervene-onsets: {bad} is not a step of the run's {steps}-step episodes (0..{steps})"
            );
        }
        (Source::Checkpoint(Box::new(checkpoint)), seed)
    };
    if args.intervene && (args.intervene_episodes == 0 || args.intervene_fit_episodes < 8) {
        bail!("--intervene-episodes must be positive and --intervene-fit-episodes at least 8");
    }
    if args.intervene && !(args.intervene_scale.is_finite() && args.intervene_scale > 0.0) {
        bail!(
            "--intervene-scale must be a positive number, not {}",
            args.intervene_scale
        );
    }
    if args.intervene && args.intervene_onsets.is_empty() {
        bail!("--intervene-onsets needs at least one step");
    }
    let request = Request {
        source,
        episodes: args.episodes,
        seed,
        sheldon: args.sheldon,
        probe: args.probe,
        readout: args.readout,
        intervene: args.intervene.then(|| InterveneRequest {
            fit_episodes: args.intervene_fit_episodes,
            episodes: args.intervene_episodes,
            onsets: args.intervene_onsets.clone(),
            scale: args.intervene_scale,
        }),
        partners: args.partners.clone().map(|p| p.0),
        out: args.out.clone().unwrap_or_else(|| run_dir_of(&args.path)),
    };
    let outcome = evaluate_command::run(&request)?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&outcome).expect("an outcome always serialises")
        );
    } else {
        print!("{}", outcome.to_text());
    }
    for file in outcome.files() {
        eprintln!("wrote {}", file.display());
    }
    Ok(ExitCode::SUCCESS)
}
