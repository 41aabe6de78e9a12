//! `intentions reproduce`: the paper's whole grid, on every core of the machine, on a Slurm cluster,
//! or by any other scheduler.
//!
//! For every scheme × seed, in `OUT/runs/SCHEME-SEED/`: `intentions train` with the system itself
//! (learner, one actor in lockstep and the evaluator, pinned to the run's cores), whose evaluator
//! process records probes and readouts during training and, at the end, the final evaluation, the
//! Sheldon grid, probes and readouts; then `summary.json`. With `--transport inproc` the run trains in
//! one process and `intentions evaluate … --sheldon --probe --readout` evaluates it. Every step runs the
//! real `intentions` binary as a child process, so a run here is exactly the run a user would make by
//! hand. Resumable: a run with `summary.json` is not redone, a run with its final evaluation is not
//! retrained, an interrupted run is resumed from its newest checkpoint (or restarted when it had
//! none). At the end, `OUT/report.md` with every table and figure beside the paper's numbers.
//!
//! The steps: validate the flags, read the [`plan::Plan`] (every run and its status), then one of
//! the local scheduler ([`local`]), `--plan` (plain commands), `--slurm` ([`slurm`]), `--cell` (one
//! run, as a cluster task) or `--report-only`; then the report ([`report`]).

pub mod cell;
pub mod local;
pub mod packing;
pub mod plan;
pub mod report;
pub mod slurm;
pub mod watch;

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};

use self::cell::{Children, Placement, run_cell};
use self::local::{LocalOutcome, Machine, run_local};
use self::packing::RunTimes;
use self::plan::{Cell, Plan, RunStatus};
use self::watch::GridWatch;
use crate::cli::ReproduceArgs;
use crate::progress::Signals;

/// Runs (or continues) the grid of `args` in the way its flags ask; exits 128 + signal when
/// interrupted (the same command continues it).
pub fn run(args: &ReproduceArgs) -> Result<ExitCode> {
    validate(args)?;
    let plan = Plan::read(args)?;
    if args.plan {
        print!("{}", slurm::plain_commands(args, &plan));
        return Ok(ExitCode::SUCCESS);
    }
    report::prepare_out(args, &plan)?;
    if let Some(options) = &args.slurm {
        return slurm::write_and_submit(args, &plan, options, &measured_times(args, &plan));
    }
    if args.report_only {
        return report_only(args, &plan);
    }
    if let Some(cell) = args.cell {
        return run_one(args, &plan, cell);
    }
    run_here(args, &plan)
}

/// The checks of the flags that clap cannot make, before anything is written.
fn validate(args: &ReproduceArgs) -> Result<()> {
    if args.seeds == 0 || args.jobs == Some(0) || args.episodes == 0 || args.eval_episodes == 0 {
        bail!("--seeds, --jobs, --episodes and --eval-episodes must be positive");
    }
    if args.first_seed == 0 || args.first_seed.checked_add(args.seeds).is_none() {
        bail!("--first-seed must be positive and leave room for --seeds seeds");
    }
    if args.schemes.is_empty() || args.cores.as_ref().is_some_and(Vec::is_empty) {
        bail!("--schemes and --cores need at least one value");
    }
    if !(args.progress_every.is_finite() && args.progress_every > 0.0) {
        bail!(
            "--progress-every must be a positive number of seconds, not {}",
            args.progress_every
        );
    }
    crate::train::intention(args.intention_weight)?;
    let n_cores = common::fsutil::online_cores();
    if let Some(&bad) = args.cores.iter().flatten().find(|&&c| c >= n_cores) {
        bail!(
            "--cores: this machine has cores 0..{}, not {bad}",
            n_cores - 1
        );
    }
    Ok(())
}

/// The per-run times the estimates start from: the committed grid's, replaced by this grid's own
/// finished runs where it has some.
fn measured_times(args: &ReproduceArgs, plan: &Plan) -> RunTimes {
    let own: Vec<(common::config::Scheme, f64)> = plan
        .runs
        .iter()
        .filter(|r| r.status == RunStatus::Finished)
        .filter_map(|r| {
            cell::read_summary(&r.dir)
                .ok()
                .map(|s| (r.cell.scheme, s.train_seconds + s.eval_seconds))
        })
        .collect();
    RunTimes::committed(args.episodes).with_measured(&own)
}

/// The machine of the local scheduler: `--cores` (default every online core), `--jobs` (default
/// one run per core).
fn machine(args: &ReproduceArgs) -> (Machine, &'static str) {
    let (cores, which) = match &args.cores {
        Some(cores) => (cores.clone(), "--cores"),
        None => (
            (0..common::fsutil::online_cores()).collect(),
            "every online core",
        ),
    };
    let machine = Machine {
        jobs: args.jobs.unwrap_or(cores.len()),
        widen: !args.one_core_per_run,
        cores,
    };
    (machine, which)
}

/// The local scheduler, its progress and the report.
fn run_here(args: &ReproduceArgs, plan: &Plan) -> Result<ExitCode> {
    let started = Instant::now();
    let (machine, which) = machine(args);
    let times = measured_times(args, plan);
    eprintln!("{}", first_line(args, plan, &machine, which, &times));
    let children = Children::new(Signals::install().context("cannot install the signal handlers")?);
    let watch = GridWatch::new(
        plan.runs.len(),
        args.episodes,
        machine.cores.len(),
        times.clone(),
        Duration::from_secs_f64(args.progress_every),
    );
    let outcome = run_local(args, plan, &machine, &children, &watch, &times);
    watch.finish();
    match outcome {
        LocalOutcome::Interrupted(signal) => {
            // the time spent so far counts towards the grid's wall time when it is continued
            report::add_wall(&args.out, started)?;
            eprintln!("reproduce: interrupted; run the same command again to continue");
            Ok(ExitCode::from(signal.exit_code()))
        }
        LocalOutcome::Failed(failures) => bail!(
            "{} of {} runs failed:\n{}",
            failures.len(),
            plan.runs.len(),
            failures.join("\n")
        ),
        LocalOutcome::Done(summaries) => {
            children
                .signals
                .end_at_once()
                .context("cannot install the signal handlers")?;
            let wall = report::add_wall(&args.out, started)?;
            let report = report::write(args, plan, summaries, wall, machine.jobs)?;
            eprintln!("reproduce: {}", report.display());
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// `reproduce: 20 runs (4 schemes × 5 seeds) on 2 cores (every online core), 2 at a time, …`.
fn first_line(
    args: &ReproduceArgs,
    plan: &Plan,
    machine: &Machine,
    which: &str,
    times: &RunTimes,
) -> String {
    let population = plan.phase(plan::Phase::Population).len();
    let left: Vec<f64> = plan.unfinished().map(|r| times.of(r.cell.scheme)).collect();
    let estimate = packing::pack(&left, machine.cores.len(), &[], machine.widen).makespan;
    format!(
        "reproduce: {} runs ({} schemes × {} seeds{}) on {} cores ({which}), {} at a time; {} to do, about {} from measured per-run times",
        plan.runs.len(),
        plan.schemes.len(),
        args.seeds,
        if population == 0 {
            String::new()
        } else {
            format!(
                ", then the population runs after their {} partner runs",
                args.population_seeds.len()
            )
        },
        machine.cores.len(),
        machine.jobs,
        left.len(),
        watch::duration(estimate)
    )
}

/// `--cell`: one run of the grid on the cores this process may run on (a cluster task's).
fn run_one(args: &ReproduceArgs, plan: &Plan, cell: Cell) -> Result<ExitCode> {
    let Some(run) = plan.run_of(cell) else {
        bail!("--cell {cell}: not a run of this grid (see --plan)");
    };
    let cores = match &args.cores {
        Some(cores) => cores.clone(),
        None => cell::allowed_cores().context("cannot read the cores this process may run on")?,
    };
    let placement = Placement {
        learner_threads: cores.len().min(2),
        cores,
    };
    eprintln!(
        "reproduce: {cell} ({}) in {} on cores {:?}",
        run.status.describe(),
        run.dir.root.display(),
        placement.cores
    );
    let children = Children::new(Signals::install().context("cannot install the signal handlers")?);
    match run_forwarding_stops(&children, || run_cell(&children, args, run, &placement)) {
        Ok(outcome) => {
            eprintln!(
                "reproduce: {cell} finished{}",
                if outcome.resumed { " (resumed)" } else { "" }
            );
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => match children.signals.received() {
            Some(signal) => {
                eprintln!(
                    "reproduce: {cell} stopped by a signal in {}; submitting the grid again resumes it",
                    run.dir.root.display()
                );
                Ok(ExitCode::from(signal.exit_code()))
            }
            None => Err(e.context(format!("{cell} failed in {}", run.dir.root.display()))),
        },
    }
}

/// Runs `work` while forwarding a stop (SIGINT or SIGTERM at this process) to the children once:
/// they write a final checkpoint and exit, and `work` returns.
fn run_forwarding_stops<T>(children: &Children, work: impl FnOnce() -> T) -> T {
    let finished = std::sync::atomic::AtomicBool::new(false);
    std::thread::scope(|scope| {
        scope.spawn(|| {
            while !finished.load(std::sync::atomic::Ordering::Relaxed) {
                if children.signals.received().is_some() {
                    children.terminate_all();
                    return;
                }
                std::thread::sleep(Duration::from_millis(100));
            }
        });
        let out = work();
        finished.store(true, std::sync::atomic::Ordering::Relaxed);
        out
    })
}

/// `--report-only`: the report of the finished runs; the missing ones are named (on stderr and at the
/// end of the report).
fn report_only(args: &ReproduceArgs, plan: &Plan) -> Result<ExitCode> {
    let mut summaries = Vec::new();
    let mut missing = Vec::new();
    for run in &plan.runs {
        match run.status {
            RunStatus::Finished => summaries.push(cell::read_summary(&run.dir)?),
            status => missing.push(format!(
                "{}: {}{}",
                run.cell,
                status.describe(),
                slurm::log_hint(args, run.cell)
            )),
        }
    }
    if summaries.is_empty() {
        bail!(
            "{}: no finished run of this grid yet (missing: {})",
            plan.runs_dir.display(),
            missing.join("; ")
        );
    }
    let wall = report::recorded_wall(&args.out).unwrap_or_else(|| span_of_runs(plan));
    let threads = args.jobs.unwrap_or(1);
    let path = report::write(args, plan, summaries, wall, threads)?;
    report::name_missing(&path, &missing)?;
    for m in &missing {
        eprintln!("reproduce: missing {m}");
    }
    eprintln!("reproduce: {}", path.display());
    Ok(ExitCode::SUCCESS)
}

/// The grid's wall time when no local scheduler recorded it (a cluster's): from the first run's
/// configuration to the last summary written.
fn span_of_runs(plan: &Plan) -> f64 {
    let mtime = |p: std::path::PathBuf| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    let finished: Vec<&plan::PlannedRun> = plan
        .runs
        .iter()
        .filter(|r| r.status == RunStatus::Finished)
        .collect();
    let first = finished.iter().filter_map(|r| mtime(r.dir.config())).min();
    let last = finished.iter().filter_map(|r| mtime(r.dir.summary())).max();
    match (first, last) {
        (Some(a), Some(b)) => b.duration_since(a).map_or(0.0, |d| d.as_secs_f64()),
        _ => 0.0,
    }
}
