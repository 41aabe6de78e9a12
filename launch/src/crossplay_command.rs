//! `intentions crossplay RUN... --out DIR`: load the runs, refuse a DIR that already holds a matrix
//! (unless --force), compute the matrix (`evaluator::crossplay`) and write its files.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use common::checkpoint::Checkpoint;
use common::partner::SeatedRun;
use evaluator::crossplay::{CrossplayConfig, check_out, crossplay};
use indicatif::{ProgressBar, ProgressStyle};

use crate::cli::CrossplayArgs;

/// `intentions crossplay`: checks the flags and `--out` before loading anything, computes every
/// cell, writes the files and prints the summary (JSON with `--json`); an error for a zero
/// `--episodes`, `--threads` or `--lanes`, an occupied `--out` without `--force`, a run named
/// twice, or runs of different agent or landmark counts or observations.
pub fn run(args: &CrossplayArgs) -> Result<ExitCode> {
    for (flag, value) in [
        ("--episodes", args.episodes),
        ("--threads", args.threads as u64),
        ("--lanes", args.lanes as u64),
    ] {
        if value == 0 {
            bail!("{flag} must be positive");
        }
    }
    check_out(&args.out, args.force)?;
    let runs = load_runs(&args.runs)?;
    let config = CrossplayConfig {
        episodes: args.episodes,
        seed: args.seed,
        threads: args.threads,
        lanes: args.lanes,
    };
    let slots = runs[0].env.n_agents;
    let total = runs.len() * runs.len() * slots;
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(total as u64).with_style(
            ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {pos}/{len} cells, ETA {eta}",
            )
            .expect("a valid template"),
        )
    };
    let started = Instant::now();
    let matrix = crossplay(&runs, &config, &|done, _| bar.set_position(done as u64))?;
    bar.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    let files = matrix.write(&args.out)?;
    if args.json {
        let summary = serde_json::json!({
            "episodes": matrix.episodes,
            "seed": matrix.seed,
            "runs": matrix.runs,
            "all_covered": matrix.all_covered,
            "schemes": matrix.schemes,
            "seconds": seconds,
        });
        println!("{summary}");
    } else {
        print!("{}", matrix.to_text());
    }
    eprintln!(
        "{total} cells of {} episodes in {seconds:.1} s ({} threads)",
        args.episodes, args.threads
    );
    for file in files {
        eprintln!("wrote {}", file.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// The runs, each once, labelled by their run directory's name (the full path if two names clash).
fn load_runs(paths: &[PathBuf]) -> Result<Vec<SeatedRun>> {
    let mut files: Vec<PathBuf> = Vec::new();
    let mut runs = Vec::new();
    for path in paths {
        let file = Checkpoint::file_of(path)?;
        let canonical = file.canonicalize().unwrap_or(file);
        if let Some(i) = files.iter().position(|f| f == &canonical) {
            bail!(
                "{}: the same checkpoint as {} (each run once: the diagonal is its self-play)",
                path.display(),
                paths[i].display()
            );
        }
        let checkpoint =
            Checkpoint::load(&canonical).with_context(|| format!("run {}", path.display()))?;
        runs.push(SeatedRun::from_checkpoint(label(path), &checkpoint));
        files.push(canonical);
    }
    let mut labels: Vec<&str> = runs.iter().map(|r| r.label.as_str()).collect();
    labels.sort_unstable();
    if labels.windows(2).any(|w| w[0] == w[1]) {
        for (run, path) in runs.iter_mut().zip(paths) {
            run.label = path.display().to_string();
        }
    }
    Ok(runs)
}

/// `vanilla-1` for `results/paper/runs/vanilla-1` and `vanilla-1/ckpt-000050000` for one of its
/// checkpoint files.
fn label(path: &Path) -> String {
    let name = |p: &Path| {
        p.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| p.display().to_string())
    };
    if path.is_dir() {
        return name(path);
    }
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let folder = path.parent().filter(|p| !p.as_os_str().is_empty());
    match folder {
        Some(f) if f.file_name().is_some_and(|n| n == "checkpoints") => match f.parent() {
            Some(run) => format!("{}/{stem}", name(run)),
            None => stem,
        },
        Some(f) => format!("{}/{stem}", name(f)),
        None => stem,
    }
}
