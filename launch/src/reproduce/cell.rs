//! One run of the grid, start to end: `intentions train` of its cell (or `train --resume` when it
//! was interrupted), `intentions evaluate` when no evaluator process evaluated it, then its
//! `summary.json`. Every step runs the real `intentions` binary as a child process, so a run here is
//! exactly the run a user would make by hand.

use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::Instant;

use analysis::readout::Readout;
use analysis::report::{ReadoutDigest, RunEvaluation, RunSummary};
use anyhow::{Context, Result, bail};
use common::config::{ConfigFile, Scheme, TransportKind};
use common::run_dir::RunDir;
use evaluator::process::EvaluatorTimes;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

use super::plan::{PlannedRun, RunStatus, status_of};
use crate::cli::{ReproduceArgs, Transport};
use crate::progress::Signals;

/// Where a run trains: its cores (the learner on the first, the actor and the evaluator on the last)
/// and the learner's threads (the results do not depend on either).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Placement {
    /// CPU cores, `--cores` of its `train`.
    pub cores: Vec<usize>,
    /// `--learner-threads` of its `train`.
    pub learner_threads: usize,
}

impl Placement {
    /// Everything of the run on one core.
    pub fn one(core: usize) -> Self {
        Self {
            cores: vec![core],
            learner_threads: 1,
        }
    }

    /// `--cores` of a child: `3` or `3,4`.
    fn cores_arg(&self) -> String {
        let cores: Vec<String> = self.cores.iter().map(usize::to_string).collect();
        cores.join(",")
    }
}

/// The child processes of `reproduce`, registered so that a stop reaches them.
#[derive(Debug)]
pub struct Children {
    /// SIGINT and SIGTERM at `reproduce`.
    pub signals: Signals,
    pids: Mutex<Vec<u32>>,
}

impl Children {
    /// No children yet; `signals` stop them.
    pub fn new(signals: Signals) -> Self {
        Self {
            signals,
            pids: Mutex::default(),
        }
    }

    /// Sends SIGTERM to every running child (they write a final checkpoint and exit).
    pub fn terminate_all(&self) {
        for &pid in self.pids.lock().unwrap().iter() {
            let _ = kill(Pid::from_raw(pid as i32), Signal::SIGTERM);
        }
    }

    /// No child is running.
    pub fn none_running(&self) -> bool {
        self.pids.lock().unwrap().is_empty()
    }

    /// Runs `intentions ARGS` to completion, registered for signal forwarding; stdout is returned.
    pub fn run(&self, args: &[String]) -> Result<String> {
        let exe = std::env::current_exe().context("cannot locate the intentions executable")?;
        let mut cmd = Command::new(exe);
        cmd.args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let proc = {
            // Under the lock signals are forwarded with: a child started after the forward would
            // never hear of the stop.
            let mut pids = self.pids.lock().unwrap();
            if self.signals.received().is_some() {
                bail!("stopped before `intentions {}` started", args.join(" "));
            }
            let proc = cmd.spawn().context("cannot start intentions")?;
            pids.push(proc.id());
            proc
        };
        let pid = proc.id();
        let out = proc.wait_with_output();
        self.pids.lock().unwrap().retain(|&p| p != pid);
        let out = out.context("cannot wait for intentions")?;
        if !out.status.success() {
            let err = String::from_utf8_lossy(&out.stderr);
            let tail: Vec<&str> = err.lines().rev().take(8).collect();
            bail!(
                "`intentions {}` failed ({}):\n{}",
                args.join(" "),
                out.status,
                tail.into_iter().rev().collect::<Vec<_>>().join("\n")
            );
        }
        Ok(String::from_utf8_lossy(&out.stdout).into_owned())
    }
}

/// What one grid cell did: its summary, and whether its training was resumed here.
#[derive(Debug)]
pub struct CellOutcome {
    /// The run's summary (also in its `summary.json`).
    pub summary: RunSummary,
    /// Its training continued from a checkpoint of an earlier invocation.
    pub resumed: bool,
}

/// Brings `run` to its end on `placement`: trains or resumes it, evaluates it, writes its summary.
pub fn run_cell(
    children: &Children,
    args: &ReproduceArgs,
    run: &PlannedRun,
    placement: &Placement,
) -> Result<CellOutcome> {
    let status = status_of(&run.dir, args.episodes);
    if status == RunStatus::Finished {
        return Ok(CellOutcome {
            summary: read_summary(&run.dir)?,
            resumed: false,
        });
    }
    let resumed = matches!(status, RunStatus::Interrupted { .. });
    match status {
        RunStatus::Interrupted { .. } | RunStatus::NotStarted => {
            children.run(&train_args(args, run, placement))?;
        }
        RunStatus::Training => bail!(
            "another intentions process trains in {} now (it holds {}); wait for it to end",
            run.dir.root.display(),
            run.dir.lock_file().display()
        ),
        RunStatus::Trained | RunStatus::Finished => {}
    }
    let train_seconds = last_wall_seconds(&run.dir);
    let eval_started = Instant::now();
    let evaluation = match evaluator_evaluation(&run.dir) {
        Some(evaluation) => evaluation,
        // No evaluator process ran (inproc), or it did not finish: `intentions evaluate` does its
        // work, with the same code.
        None => {
            let json = children.run(&evaluate_args(args, &run.dir, placement))?;
            serde_json::from_str(&json).with_context(|| {
                format!("{}: unexpected evaluate output", run.dir.root.display())
            })?
        }
    };
    let summary = summarise(args, run, evaluation, train_seconds, eval_started)?;
    let text = serde_json::to_string_pretty(&summary).expect("a summary always serialises");
    common::fsutil::write_atomic(&run.dir.summary(), text.as_bytes())?;
    Ok(CellOutcome { summary, resumed })
}

/// The summary of a finished run, with its folder as found now (the results may have been moved
/// since it was written).
pub fn read_summary(dir: &RunDir) -> Result<RunSummary> {
    let path = dir.summary();
    let bytes = std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
    let summary: RunSummary = serde_json::from_slice(&bytes)
        .with_context(|| format!("{}: not a run summary", path.display()))?;
    Ok(RunSummary {
        run_dir: dir.root.clone(),
        ..summary
    })
}

/// The final evaluation the evaluator process wrote, when it wrote all of it.
fn evaluator_evaluation(dir: &RunDir) -> Option<RunEvaluation> {
    std::fs::read(dir.final_eval())
        .ok()
        .and_then(|b| serde_json::from_slice::<RunEvaluation>(&b).ok())
        .filter(|e| !e.sheldon.is_empty() && dir.readout().is_file())
}

/// The run's summary from its evaluation, readout and times.
fn summarise(
    args: &ReproduceArgs,
    run: &PlannedRun,
    evaluation: RunEvaluation,
    train_seconds: f64,
    eval_started: Instant,
) -> Result<RunSummary> {
    let dir = &run.dir;
    let inproc = ConfigFile::load(&dir.config())?.deploy.transport == TransportKind::Inproc;
    let readout = Readout::load(&dir.readout())?;
    if !args.keep_probes {
        let _ = std::fs::remove_file(dir.probes());
    }
    let times = EvaluatorTimes::read(&dir.root);
    Ok(RunSummary {
        scheme: run.cell.scheme,
        seed: run.cell.seed,
        episodes: args.episodes,
        train_seconds,
        eval_seconds: match &times {
            Some(t) => t.final_seconds,
            None => eval_started.elapsed().as_secs_f64(),
        },
        evaluator_training_seconds: times
            .map(|t| t.periodic_eval_seconds + t.training_readout_seconds),
        transport: if inproc { "inproc" } else { "iceoryx2" }.into(),
        evaluation,
        readout: ReadoutDigest::of(&readout),
        run_dir: dir.root.clone(),
    })
}

/// `intentions train …` of `run`: a resume when its directory has a checkpoint to continue from
/// (on this placement, not the one it had), else a new run replacing whatever the directory holds.
pub fn train_args(args: &ReproduceArgs, run: &PlannedRun, placement: &Placement) -> Vec<String> {
    let dir = run.dir.root.to_string_lossy().into_owned();
    let mut a = if matches!(
        status_of(&run.dir, args.episodes),
        RunStatus::Interrupted { .. }
    ) {
        strings(&["train", "--resume", &dir])
    } else {
        new_run_args(args, run, &dir)
    };
    a.extend(strings(&["--quiet", "--cores", &placement.cores_arg()]));
    if placement.learner_threads > 1 {
        a.extend(strings(&[
            "--learner-threads",
            &placement.learner_threads.to_string(),
        ]));
    }
    a
}

/// The flags of a new run of `run`'s cell.
fn new_run_args(args: &ReproduceArgs, run: &PlannedRun, dir: &str) -> Vec<String> {
    let mut a = strings(&[
        "train",
        "--scheme",
        run.cell.scheme.name(),
        "--seed",
        &run.cell.seed.to_string(),
        "--episodes",
        &args.episodes.to_string(),
        "--final-eval-episodes",
        &args.eval_episodes.to_string(),
        "--probe-every",
        &args.probe_every.to_string(),
        "--probe-episodes",
        &args.probe_episodes.to_string(),
        "--run-dir",
        dir,
        "--force",
    ]);
    if !run.partners.is_empty() {
        let members: Vec<String> = run
            .partners
            .iter()
            .map(|p| p.to_string_lossy().into_owned())
            .collect();
        a.extend([
            "--population".to_owned(),
            members.join(","),
            "--population-learners".to_owned(),
            args.population_learners.to_string(),
        ]);
    }
    if run.cell.scheme == Scheme::Shuffle {
        let every = common::config::SwitchEvery::from(args.shuffle_every);
        a.extend(strings(&["--shuffle-every", every.name()]));
    }
    if args.intention_weight != 0.0 {
        a.extend(strings(&[
            "--intention-weight",
            &args.intention_weight.to_string(),
        ]));
    }
    a.extend(args.sizes.to_args());
    match args.transport {
        Transport::Inproc => a.extend(strings(&["--transport", "inproc"])),
        Transport::Iceoryx2 => {
            a.extend(strings(&[
                "--transport",
                "iceoryx2",
                "--actors",
                &args.actors.to_string(),
            ]));
            if !args.no_lockstep {
                a.push("--lockstep".into());
            }
        }
    }
    a
}

/// `intentions evaluate …`: the final evaluation, Sheldon grid, probes and readouts of a trained run.
fn evaluate_args(args: &ReproduceArgs, dir: &RunDir, placement: &Placement) -> Vec<String> {
    strings(&[
        "evaluate",
        &dir.root.to_string_lossy(),
        "--episodes",
        &args.eval_episodes.to_string(),
        "--sheldon",
        "--probe",
        "--readout",
        "--json",
        "--core",
        &placement.cores[0].to_string(),
    ])
}

/// The CPUs this process may run on (`Cpus_allowed_list` of /proc/self/status: what a cluster's
/// scheduler gave its task).
pub fn allowed_cores() -> Result<Vec<usize>> {
    let status =
        std::fs::read_to_string("/proc/self/status").context("cannot read /proc/self/status")?;
    let list = status
        .lines()
        .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
        .context("/proc/self/status has no Cpus_allowed_list")?;
    parse_cpu_list(list.trim())
}

/// `0-3,8,10-11` → [0, 1, 2, 3, 8, 10, 11].
fn parse_cpu_list(list: &str) -> Result<Vec<usize>> {
    let mut cores = Vec::new();
    for part in list.split(',').filter(|p| !p.is_empty()) {
        let bad = || anyhow::anyhow!("`{list}` is not a CPU list");
        let (a, b) = part.split_once('-').unwrap_or((part, part));
        let (a, b): (usize, usize) = (a.parse().map_err(|_| bad())?, b.parse().map_err(|_| bad())?);
        cores.extend(a..=b);
    }
    if cores.is_empty() {
        bail!("no CPU this process may run on");
    }
    Ok(cores)
}

fn strings(words: &[&str]) -> Vec<String> {
    words.iter().map(|s| s.to_string()).collect()
}

/// The training wall time a run's metrics.csv ends with (its own clock, since the last start).
fn last_wall_seconds(dir: &RunDir) -> f64 {
    std::fs::read_to_string(dir.metrics())
        .ok()
        .and_then(|t| {
            t.lines()
                .last()
                .and_then(|l| l.rsplit(',').next())
                .and_then(|v| v.parse().ok())
        })
        .unwrap_or(f64::NAN)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cpu_list_with_ranges_reads_as_its_cores() {
        assert_eq!(
            parse_cpu_list("0-3,8,10-11").unwrap(),
            [0, 1, 2, 3, 8, 10, 11]
        );
        assert_eq!(parse_cpu_list("5").unwrap(), [5]);
        assert!(parse_cpu_list("x").is_err());
        assert!(
            allowed_cores()
                .unwrap()
                .iter()
                .all(|&c| c < common::fsutil::online_cores())
        );
    }
}
