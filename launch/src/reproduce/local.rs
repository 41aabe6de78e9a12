//! The local scheduler: the plan's runs on the cores of the machine it runs on, phase by phase,
//! each run on the cores its packing gave it ([`super::packing`]), at most `--jobs` at a time. A
//! stop (SIGINT or SIGTERM) is forwarded to the running children, which write a final checkpoint;
//! queued runs are not started.

use std::sync::Mutex;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use analysis::report::RunSummary;

use super::cell::{CellOutcome, Children, Placement, run_cell};
use super::packing::{self, RunTimes};
use super::plan::{Phase, Plan, PlannedRun, RunStatus};
use super::watch::{GridWatch, Queued};
use crate::cli::ReproduceArgs;
use crate::progress::StopSignal;

/// Where the local grid may run.
#[derive(Debug, Clone)]
pub struct Machine {
    /// The cores (`--cores`, by default every online core).
    pub cores: Vec<usize>,
    /// Runs at a time (`--jobs`, by default one per core).
    pub jobs: usize,
    /// Runs may take two cores when that ends the grid earlier.
    pub widen: bool,
}

/// How the local grid ended.
#[derive(Debug)]
pub enum LocalOutcome {
    /// Every run finished: their summaries.
    Done(Vec<RunSummary>),
    /// Stopped by a signal; the running runs saved a final checkpoint.
    Interrupted(StopSignal),
    /// Some runs failed (each line names its run and why).
    Failed(Vec<String>),
}

/// What the runs of a phase share.
struct Shared<'a> {
    args: &'a ReproduceArgs,
    children: &'a Children,
    watch: &'a GridWatch,
    done: Mutex<Vec<RunSummary>>,
    failures: Mutex<Vec<String>>,
    total: usize,
    started: Instant,
}

/// Runs every run of `plan` on `machine`; a later phase starts once the earlier one succeeded.
pub fn run_local(
    args: &ReproduceArgs,
    plan: &Plan,
    machine: &Machine,
    children: &Children,
    watch: &GridWatch,
    times: &RunTimes,
) -> LocalOutcome {
    let shared = Shared {
        args,
        children,
        watch,
        done: Mutex::default(),
        failures: Mutex::default(),
        total: plan.runs.len(),
        started: Instant::now(),
    };
    for phase in [Phase::First, Phase::Population] {
        let runs = plan.phase(phase);
        if runs.is_empty() || !shared.failures.lock().unwrap().is_empty() {
            continue;
        }
        run_phase(&shared, machine, runs, times);
        if let Some(signal) = children.signals.received() {
            return LocalOutcome::Interrupted(signal);
        }
    }
    let failures = shared.failures.into_inner().unwrap();
    if failures.is_empty() {
        LocalOutcome::Done(shared.done.into_inner().unwrap())
    } else {
        LocalOutcome::Failed(failures)
    }
}

/// The runs of one phase with their cores: finished ones first (nothing to do), then the queue in
/// packing order.
fn run_phase(shared: &Shared<'_>, machine: &Machine, runs: Vec<PlannedRun>, times: &RunTimes) {
    let (finished, queue): (Vec<PlannedRun>, Vec<PlannedRun>) = runs
        .into_iter()
        .partition(|r| r.status == RunStatus::Finished);
    for run in &finished {
        report_outcome(
            shared,
            run,
            run_cell(shared.children, shared.args, run, &Placement::one(0)),
            1,
        );
    }
    let seconds: Vec<f64> = queue
        .iter()
        .map(|r| times.of(r.cell.scheme) * left_fraction(r, shared.args.episodes))
        .collect();
    let slots = slots(machine);
    let widen = machine.widen && machine.jobs >= machine.cores.len();
    let widths = packing::pack(&seconds, slots.len(), &[], widen).widths;
    shared.watch.set_queue(
        queue
            .iter()
            .zip(&seconds)
            .map(|(r, &s)| Queued {
                cell: r.cell,
                seconds: s,
            })
            .collect(),
    );
    dispatch(
        shared,
        machine.jobs,
        slots,
        queue.into_iter().zip(widths).collect(),
    );
}

/// The cores runs are placed on: every core once, or (more jobs than cores) core `k mod n` for job k.
fn slots(machine: &Machine) -> Vec<usize> {
    let n = machine.cores.len();
    (0..machine.jobs.max(n))
        .map(|k| machine.cores[k % n])
        .collect()
}

/// The part of a run still to train (1 for a new run).
fn left_fraction(run: &PlannedRun, episodes: u64) -> f64 {
    match run.status {
        RunStatus::Interrupted { episodes: done } => {
            (episodes.saturating_sub(done) as f64 / episodes.max(1) as f64).max(0.05)
        }
        RunStatus::Trained => 0.05,
        _ => 1.0,
    }
}

/// Starts the queued runs in order as their cores free up, until all ended or a stop was forwarded
/// and the children have exited.
fn dispatch(
    shared: &Shared<'_>,
    jobs: usize,
    mut free: Vec<usize>,
    queue: Vec<(PlannedRun, usize)>,
) {
    let mut queue: std::collections::VecDeque<(PlannedRun, usize)> = queue.into();
    let (ended_tx, ended_rx) = mpsc::channel::<Vec<usize>>();
    let mut running = 0;
    let mut forwarded = false;
    std::thread::scope(|scope| {
        loop {
            while let Ok(cores) = ended_rx.try_recv() {
                free.extend(cores);
                running -= 1;
            }
            let stopping = shared.children.signals.received().is_some();
            if stopping && !forwarded {
                shared.children.terminate_all();
                forwarded = true;
            }
            if !stopping {
                start_fitting(
                    shared,
                    scope,
                    &mut queue,
                    &mut free,
                    &mut running,
                    jobs,
                    &ended_tx,
                );
            }
            if running == 0 && (queue.is_empty() || stopping) {
                break;
            }
            shared.watch.tick();
            std::thread::sleep(Duration::from_millis(100));
        }
    });
}

/// Starts the next queued runs while their cores are free and fewer than `jobs` run.
fn start_fitting<'s>(
    shared: &'s Shared<'_>,
    scope: &'s std::thread::Scope<'s, '_>,
    queue: &mut std::collections::VecDeque<(PlannedRun, usize)>,
    free: &mut Vec<usize>,
    running: &mut usize,
    jobs: usize,
    ended: &mpsc::Sender<Vec<usize>>,
) {
    while let Some((_, width)) = queue.front() {
        let width = *width;
        if *running >= jobs || free.len() < width {
            return;
        }
        let (run, _) = queue.pop_front().expect("a queued run");
        free.sort_unstable();
        let cores: Vec<usize> = free.drain(..width).collect();
        *running += 1;
        let ended = ended.clone();
        scope.spawn(move || {
            let placement = Placement {
                learner_threads: cores.len(),
                cores: cores.clone(),
            };
            shared.watch.started(run.cell, &run.dir, cores.len());
            let outcome = run_cell(shared.children, shared.args, &run, &placement);
            report_outcome(shared, &run, outcome, cores.len());
            let _ = ended.send(cores);
        });
    }
}

/// Records how a run ended and says so in one line.
fn report_outcome(
    shared: &Shared<'_>,
    run: &PlannedRun,
    outcome: anyhow::Result<CellOutcome>,
    cores: usize,
) {
    let cell = run.cell;
    match outcome {
        Ok(CellOutcome { summary, resumed }) => {
            let mut done = shared.done.lock().unwrap();
            done.push(summary.clone());
            let line = format!(
                "[{}/{}] {cell}{}{}: trained {:.0} s, evaluated {:.0} s; all covered {:.3}, with Sheldons {:.3}, readout others h1 {:.2} / obs {:.2} ({:.0} s since start)",
                done.len(),
                shared.total,
                if resumed { " (resumed)" } else { "" },
                if cores > 1 {
                    format!(" ({cores} cores)")
                } else {
                    String::new()
                },
                summary.train_seconds,
                summary.eval_seconds,
                summary.evaluation.all_covered,
                summary.evaluation.sheldon.iter().flatten().sum::<f64>() / 9.0,
                summary.readout.others[1],
                summary.readout.others[0],
                shared.started.elapsed().as_secs_f64()
            );
            drop(done);
            shared.watch.ended(cell, true, &line);
        }
        Err(e) => {
            let line = if shared.children.signals.received().is_none() {
                format!("{cell}: failed: {e:#}")
            } else {
                format!("{cell}: stopped; the same command resumes it")
            };
            shared.watch.ended(cell, false, &line);
            shared
                .failures
                .lock()
                .unwrap()
                .push(format!("{cell}: {e:#}"));
        }
    }
}
