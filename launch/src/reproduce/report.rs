//! The grid's report: `OUT/report.md` with every table and figure beside the paper's numbers (or the
//! population's report), from the summaries of the finished runs; the output folder's `.gitignore`
//! and wall time.

use std::path::{Path, PathBuf};
use std::time::Instant;

use analysis::report::compare::write_comparison;
use analysis::report::{ReportMeta, RunSummary, write_report};
use anyhow::{Context, Result, bail};
use common::config::Scheme;

use super::plan::Plan;
use crate::cli::ReproduceArgs;
use crate::compare_command;

/// Writes the report of `summaries` (sorted into the plan's order) and returns its path; the
/// population's report plays its cross-play on `threads` threads.
pub fn write(
    args: &ReproduceArgs,
    plan: &Plan,
    mut summaries: Vec<RunSummary>,
    wall_seconds: f64,
    threads: usize,
) -> Result<PathBuf> {
    let rank = |r: &RunSummary| {
        let scheme = plan.schemes.iter().position(|s| *s == r.scheme);
        (scheme, r.seed)
    };
    summaries.sort_by_key(rank);
    let meta = ReportMeta {
        command: command_line(),
        wall_seconds,
        eval_episodes: args.eval_episodes,
    };
    let population: Vec<RunSummary> = summaries
        .iter()
        .filter(|r| r.scheme == Scheme::Population)
        .cloned()
        .collect();
    if population.is_empty() {
        // measured first, so that a failed or interrupted comparison leaves the last report whole
        let comparison = match &args.held_out {
            Some(reference) => Some(compare_command::measure_comparison(
                &compare_command::CompareInput {
                    out: &args.out,
                    reference,
                    population: args.population_grid.as_deref(),
                    change: change_of(args),
                    episodes: args.eval_episodes,
                    threads,
                },
            )?),
            None => None,
        };
        let report = write_report(&args.out, &summaries, &meta)?;
        if let Some((comparison, compare_meta)) = &comparison {
            write_comparison(&args.out, comparison, compare_meta)?;
        }
        return Ok(report);
    }
    // the population's report: its agents and the held-out grid's with partners never met
    let Some(held_out) = &args.held_out else {
        bail!(
            "the population runs are trained; --held-out DIR (a grid of the paper's schemes, e.g. results/paper) names the partners its report tests them with"
        );
    };
    crate::beyond_command::write_beyond(&crate::beyond_command::BeyondInput {
        out: &args.out,
        population: &population,
        held_out,
        episodes: args.eval_episodes,
        threads,
        command: meta.command.clone(),
    })
}

/// The change a grid's flags make to the paper's runs, in words, for its comparison's title.
fn change_of(args: &ReproduceArgs) -> String {
    let mut changes = Vec::new();
    if args.shuffle_every == crate::cli::EveryArg::Step {
        changes.push("per-step shuffle".to_owned());
    }
    if args.intention_weight != 0.0 {
        changes.push(format!(
            "the intention objective, w = {}",
            args.intention_weight
        ));
    }
    if changes.is_empty() {
        "the same flags (a retrained copy)".to_owned()
    } else {
        changes.join(" and ")
    }
}

/// Appends to the report the runs it lacks, with what their directories say of them.
pub fn name_missing(report: &Path, missing: &[String]) -> Result<()> {
    if missing.is_empty() {
        return Ok(());
    }
    let mut text = std::fs::read_to_string(report)
        .with_context(|| format!("cannot read {}", report.display()))?;
    text += &format!(
        "\n## Missing runs\n\nThis report covers the finished runs only. Missing ({}):\n\n",
        missing.len()
    );
    for m in missing {
        text += &format!("- {m}\n");
    }
    std::fs::write(report, text).with_context(|| format!("cannot write {}", report.display()))
}

/// The command as typed, for the report.
fn command_line() -> String {
    let mut words: Vec<String> = std::env::args().collect();
    if let Some(first) = words.first_mut() {
        *first = "intentions".into();
    }
    words.join(" ")
}

/// Wall time of the whole reproduction, accumulated over resumed invocations in `OUT/wall_seconds`.
pub fn add_wall(out: &Path, started: Instant) -> Result<f64> {
    let path = out.join("wall_seconds");
    let total = recorded_wall(out).unwrap_or(0.0) + started.elapsed().as_secs_f64();
    std::fs::write(&path, format!("{total:.1}\n"))
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(total)
}

/// The wall time `OUT/wall_seconds` holds, if any.
pub fn recorded_wall(out: &Path) -> Option<f64> {
    std::fs::read_to_string(out.join("wall_seconds"))
        .ok()
        .and_then(|s| s.trim().parse().ok())
}

/// Creates `OUT/runs` and, once, `OUT/.gitignore`: what is meant to be committed is the report,
/// figures, CSV/JSON and each run's final checkpoint (what evaluate, crossplay and view read); not
/// the periodic checkpoints, replay buffers or probes.
pub fn prepare_out(args: &ReproduceArgs, plan: &Plan) -> Result<()> {
    std::fs::create_dir_all(&plan.runs_dir)
        .with_context(|| format!("cannot create {}", plan.runs_dir.display()))?;
    let ignore = args.out.join(".gitignore");
    if !ignore.exists() {
        let population = plan.schemes.contains(&Scheme::Population);
        let save_every = common::config::TrainConfig::default().save_every;
        std::fs::write(&ignore, ignore_file(args.episodes, population, save_every))
            .with_context(|| format!("cannot write {}", ignore.display()))?;
    }
    Ok(())
}

/// The `.gitignore` that `reproduce` writes into its output folder: everything of a run directory is
/// kept but its periodic checkpoints, its replay buffer, probes, logs and lock, and the Slurm task
/// logs. With a population, the vanilla runs also keep the checkpoints nearest 1/3 and 2/3 of their
/// training (saved every `save_every` episodes): the population's other partners.
pub fn ignore_file(episodes: u64, population: bool, save_every: u64) -> String {
    use common::checkpoint::Checkpoint;
    let mut text = format!(
        "runs/*/checkpoints/*\n!runs/*/checkpoints/{}\n",
        Checkpoint::file_name(episodes)
    );
    if population {
        for k in [1, 2] {
            let nearest = (k * episodes + save_every * 3 / 2) / (3 * save_every) * save_every;
            text += &format!(
                "!runs/vanilla-*/checkpoints/{}\n",
                Checkpoint::file_name(nearest)
            );
        }
    }
    text + "runs/*/probes.npz\nruns/*/logs/\nruns/*/.lock\nslurm/\n"
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Asks git itself which files of a grid folder it would leave out.
    #[test]
    fn the_grids_gitignore_keeps_the_final_checkpoint_and_leaves_out_the_rest() {
        let root = std::env::temp_dir().join(format!("intentions-ignore-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        for run in ["vanilla-1", "population-1"] {
            std::fs::create_dir_all(root.join("runs").join(run).join("checkpoints")).unwrap();
        }
        std::fs::create_dir_all(root.join("slurm")).unwrap();
        std::fs::write(root.join(".gitignore"), ignore_file(100_000, true, 1000)).unwrap();
        let files = [
            ("runs/vanilla-1/checkpoints/ckpt-000100000.bin", false),
            // the population's partners: a vanilla run's checkpoints at 1/3 and 2/3
            ("runs/vanilla-1/checkpoints/ckpt-000033000.bin", false),
            ("runs/vanilla-1/checkpoints/ckpt-000067000.bin", false),
            ("runs/vanilla-1/checkpoints/ckpt-000034000.bin", true),
            ("runs/population-1/checkpoints/ckpt-000033000.bin", true),
            ("runs/population-1/checkpoints/ckpt-000100000.bin", false),
            ("runs/vanilla-1/checkpoints/ckpt-000099000.bin", true),
            ("runs/vanilla-1/checkpoints/replay.bin", true),
            ("runs/vanilla-1/probes.npz", true),
            ("runs/vanilla-1/metrics.csv", false),
            ("runs/vanilla-1/readout.npz", false),
            ("slurm/vanilla-1.log", true),
        ];
        for (file, _) in files {
            std::fs::write(root.join(file), b"x").unwrap();
        }
        let git = |args: &[&str]| {
            std::process::Command::new("git")
                .args(args)
                .current_dir(&root)
                .output()
                .expect("git runs")
        };
        assert!(git(&["init", "-q"]).status.success());
        for (file, ignored) in files {
            let out = git(&["check-ignore", "-q", file]);
            assert_eq!(out.status.success(), ignored, "{file}");
        }
        std::fs::remove_dir_all(&root).unwrap();
    }
}
