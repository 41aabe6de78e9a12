//! `intentions reproduce`: the paper's whole grid, `--jobs` runs at a time, each pinned to one core.
//!
//! For every scheme × seed, in `OUT/runs/SCHEME-SEED/`: `intentions train` with the system itself
//! (learner, one actor in lockstep and the evaluator, all pinned to the worker's core), whose evaluator
//! process records probes and readouts during training and, at the end, the final evaluation, the
//! Sheldon grid, probes and readouts; then `summary.json`. With `--transport inproc` the run trains in
//! one process and `intentions evaluate … --sheldon --probe --readout` evaluates it. Every step runs the
//! real `intentions` binary as a child process, so a run here is exactly the run a user would make by
//! hand. Resumable: a run with `summary.json` is not redone, a run with its final evaluation is not
//! retrained, an interrupted run is resumed from its newest checkpoint on the worker's core (or
//! restarted when it had none). At the end, `OUT/report.md` with every table and figure beside the
//! paper's numbers.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::sync::Mutex;
use std::time::Instant;

use analysis::readout::Readout;
use analysis::report::{ReadoutDigest, ReportMeta, RunEvaluation, RunSummary, write_report};
use anyhow::{Context, Result, bail};
use common::checkpoint::Checkpoint;
use common::config::{ConfigFile, Scheme, TransportKind};
use evaluator::process::EvaluatorTimes;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

use crate::cli::{ReproduceArgs, SchemeArg, Transport};
use crate::progress::Signals;

/// One run of the grid.
#[derive(Debug, Clone)]
struct Job {
    scheme: String,
    seed: u64,
    dir: PathBuf,
    /// Flags of this run's `train` beyond the grid's (the population's partners).
    extra: Vec<String>,
}

/// What the workers share.
struct Shared<'a> {
    args: &'a ReproduceArgs,
    queue: Mutex<VecDeque<Job>>,
    done: Mutex<Vec<RunSummary>>,
    failures: Mutex<Vec<String>>,
    children: Mutex<Vec<u32>>,
    signals: Signals,
    total: usize,
    started: Instant,
}

fn scheme_name(s: SchemeArg) -> String {
    Scheme::from(s).name().to_owned()
}

/// Runs (or continues) the whole grid of `args` and writes its report; exits 128 + signal when
/// interrupted (the same command continues it).
pub fn run(args: &ReproduceArgs) -> Result<ExitCode> {
    if args.seeds == 0 || args.jobs == 0 || args.episodes == 0 || args.eval_episodes == 0 {
        bail!("--seeds, --jobs, --episodes and --eval-episodes must be positive");
    }
    if args.schemes.is_empty() || args.cores.is_empty() {
        bail!("--schemes and --cores need at least one value");
    }
    let n_cores = common::fsutil::online_cores();
    if let Some(&bad) = args.cores.iter().find(|&&c| c >= n_cores) {
        bail!(
            "--cores: this machine has cores 0..{}, not {bad}",
            n_cores - 1
        );
    }
    let runs = args.out.join("runs");
    std::fs::create_dir_all(&runs).with_context(|| format!("cannot create {}", runs.display()))?;
    // what is meant to be committed: the report, figures, CSV/JSON and each run's final checkpoint
    // (what evaluate, crossplay and view read); not the periodic checkpoints, replay buffers or probes
    let ignore = args.out.join(".gitignore");
    if !ignore.exists() {
        let population = args.schemes.contains(&SchemeArg::Population);
        let save_every = common::config::TrainConfig::default().save_every;
        std::fs::write(&ignore, ignore_file(args.episodes, population, save_every))
            .with_context(|| format!("cannot write {}", ignore.display()))?;
    }
    let mut schemes: Vec<String> = args.schemes.iter().map(|&s| scheme_name(s)).collect();
    schemes.dedup();
    let job = |scheme: &str, seed: u64, extra: Vec<String>| Job {
        dir: runs.join(format!("{scheme}-{seed}")),
        scheme: scheme.to_owned(),
        seed,
        extra,
    };
    let mut jobs: Vec<Job> = schemes
        .iter()
        .filter(|s| *s != "population")
        .flat_map(|s| (1..=args.seeds).map(move |seed| (s.clone(), seed)))
        .map(|(scheme, seed)| job(&scheme, seed, Vec::new()))
        .collect();
    // The population scheme trains in a second phase, against the vanilla runs of the first:
    // OUT/runs/vanilla-S for every --population-seeds S (trained here unless they exist).
    let mut population_jobs = Vec::new();
    if schemes.iter().any(|s| s == "population") {
        if args.population_seeds.is_empty() {
            bail!("--schemes population needs --population-seeds (the vanilla runs it plays with)");
        }
        let mut members = Vec::new();
        for &seed in &args.population_seeds {
            if !jobs.iter().any(|j| j.scheme == "vanilla" && j.seed == seed) {
                jobs.push(job("vanilla", seed, Vec::new()));
            }
            members.push(
                runs.join(format!("vanilla-{seed}"))
                    .to_string_lossy()
                    .into_owned(),
            );
        }
        let extra = vec![
            "--population".to_owned(),
            members.join(","),
            "--population-learners".to_owned(),
            args.population_learners.to_string(),
        ];
        population_jobs = (1..=args.seeds)
            .filter(|seed| !args.population_seeds.contains(seed))
            .map(|seed| job("population", seed, extra.clone()))
            .collect();
        if population_jobs.is_empty() {
            bail!("--seeds: every population seed is also a --population-seeds seed");
        }
    }
    // Longest first, so that the two cores finish together: an ensemble round updates 3·K trainers,
    // shared-once one, the others three.
    let cost = |scheme: &str| match scheme {
        "ensemble" => 3,
        "shared" => 0,
        _ => 1,
    };
    jobs.sort_by_key(|j| std::cmp::Reverse(cost(&j.scheme)));
    let phases = [jobs, population_jobs];
    let shared = Shared {
        args,
        total: phases.iter().map(Vec::len).sum(),
        queue: Mutex::default(),
        done: Mutex::default(),
        failures: Mutex::default(),
        children: Mutex::default(),
        signals: Signals::install().context("cannot install the signal handlers")?,
        started: Instant::now(),
    };
    eprintln!(
        "reproduce: {} runs ({} schemes × {} seeds{}), {} at a time",
        shared.total,
        schemes.len(),
        args.seeds,
        if phases[1].is_empty() {
            String::new()
        } else {
            format!(
                ", then the population runs after their {} partner runs",
                args.population_seeds.len()
            )
        },
        args.jobs
    );
    let mut through = 0;
    for phase in phases {
        if phase.is_empty() || !shared.failures.lock().unwrap().is_empty() {
            continue;
        }
        through += phase.len();
        *shared.queue.lock().unwrap() = phase.into();
        run_phase(&shared, through);
        if shared.signals.received().is_some() {
            break;
        }
    }
    if let Some(signal) = shared.signals.received() {
        // the time spent so far counts towards the grid's wall time when it is continued
        report_wall(&args.out, shared.started)?;
        eprintln!("reproduce: interrupted; run the same command again to continue");
        return Ok(ExitCode::from(signal.exit_code()));
    }
    let failures = shared.failures.into_inner().unwrap();
    if !failures.is_empty() {
        bail!(
            "{} of {} runs failed:\n{}",
            failures.len(),
            shared.total,
            failures.join("\n")
        );
    }
    let mut summaries = shared.done.into_inner().unwrap();
    summaries.sort_by(|a, b| {
        (schemes.iter().position(|s| *s == a.scheme.name()), a.seed)
            .cmp(&(schemes.iter().position(|s| *s == b.scheme.name()), b.seed))
    });
    let meta = ReportMeta {
        command: command_line(),
        wall_seconds: report_wall(&args.out, shared.started)?,
        eval_episodes: args.eval_episodes,
    };
    let population: Vec<RunSummary> = summaries
        .iter()
        .filter(|r| r.scheme == Scheme::Population)
        .cloned()
        .collect();
    let report = if population.is_empty() {
        write_report(&args.out, &summaries, &meta)?
    } else {
        // the population's report: its agents and the held-out grid's with partners never met
        let Some(held_out) = &args.held_out else {
            bail!(
                "the population runs are trained; --held-out DIR (a grid of the paper's schemes, e.g. results/paper) names the partners its report tests them with"
            );
        };
        crate::beyond::write_beyond(&crate::beyond::BeyondInput {
            out: &args.out,
            population: &population,
            held_out,
            episodes: args.eval_episodes,
            threads: args.jobs,
            command: meta.command.clone(),
        })?
    };
    eprintln!("reproduce: {}", report.display());
    Ok(ExitCode::SUCCESS)
}

/// Runs the queued jobs on `--jobs` workers until `through` jobs of the grid are done or failed, or
/// a stop was forwarded to the children and they have exited.
fn run_phase(shared: &Shared<'_>, through: usize) {
    let args = shared.args;
    let queued = shared.queue.lock().unwrap().len();
    std::thread::scope(|scope| {
        for w in 0..args.jobs.min(queued) {
            let core = args.cores[w % args.cores.len()];
            scope.spawn(move || worker(shared, core));
        }
        // Forward a stop to the children (they write a final checkpoint); queued runs are not
        // started (`child` checks the signal under the same lock), so the workers end once the
        // running children have saved and exited.
        let mut forwarded = false;
        while shared.done.lock().unwrap().len() + shared.failures.lock().unwrap().len() < through {
            if !forwarded && shared.signals.received().is_some() {
                for &pid in shared.children.lock().unwrap().iter() {
                    let _ = kill(Pid::from_raw(pid as i32), Signal::SIGTERM);
                }
                forwarded = true;
            }
            if forwarded && shared.children.lock().unwrap().is_empty() {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
    });
}

/// The command as typed, for the report.
/// The `.gitignore` that `reproduce` writes into its output folder: everything of a run directory is
/// kept but its periodic checkpoints, its replay buffer, probes, logs and lock.
/// With a population, the vanilla runs also keep the checkpoints nearest 1/3 and 2/3 of their
/// training (saved every `save_every` episodes): the population's other partners.
fn ignore_file(episodes: u64, population: bool, save_every: u64) -> String {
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
    text + "runs/*/probes.npz\nruns/*/logs/\nruns/*/.lock\n"
}

fn command_line() -> String {
    let mut words: Vec<String> = std::env::args().collect();
    if let Some(first) = words.first_mut() {
        *first = "intentions".into();
    }
    words.join(" ")
}

/// Wall time of the whole reproduction, accumulated over resumed invocations in `OUT/wall_seconds`.
fn report_wall(out: &Path, started: Instant) -> Result<f64> {
    let path = out.join("wall_seconds");
    let before: f64 = std::fs::read_to_string(&path)
        .ok()
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(0.0);
    let total = before + started.elapsed().as_secs_f64();
    std::fs::write(&path, format!("{total:.1}\n"))
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(total)
}

fn worker(shared: &Shared<'_>, core: usize) {
    loop {
        if shared.signals.received().is_some() {
            return;
        }
        let Some(job) = shared.queue.lock().unwrap().pop_front() else {
            return;
        };
        let started = Instant::now();
        match run_job(shared, &job, core) {
            Ok(JobOutcome { summary, resumed }) => {
                let mut done = shared.done.lock().unwrap();
                done.push(summary.clone());
                eprintln!(
                    "[{}/{}] {}-{}{}: trained {:.0} s, evaluated {:.0} s; all covered {:.3}, with Sheldons {:.3}, readout others h1 {:.2} / obs {:.2} ({:.0} s since start)",
                    done.len(),
                    shared.total,
                    job.scheme,
                    job.seed,
                    if resumed { " (resumed)" } else { "" },
                    summary.train_seconds,
                    summary.eval_seconds,
                    summary.evaluation.all_covered,
                    summary.evaluation.sheldon.iter().flatten().sum::<f64>() / 9.0,
                    summary.readout.others[1],
                    summary.readout.others[0],
                    shared.started.elapsed().as_secs_f64()
                );
            }
            Err(e) => {
                if shared.signals.received().is_none() {
                    eprintln!(
                        "{}-{}: failed after {:.0} s: {e:#}",
                        job.scheme,
                        job.seed,
                        started.elapsed().as_secs_f64()
                    );
                }
                shared
                    .failures
                    .lock()
                    .unwrap()
                    .push(format!("{}-{}: {e:#}", job.scheme, job.seed));
            }
        }
    }
}

/// Runs `intentions ARGS` to completion, registered for signal forwarding; stdout is returned.
fn child(shared: &Shared<'_>, args: &[String]) -> Result<String> {
    let exe = std::env::current_exe().context("cannot locate the intentions executable")?;
    let mut cmd = Command::new(exe);
    cmd.args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let proc = {
        // Under the lock the main thread forwards signals with: a child started after the forward
        // would never hear of the stop.
        let mut children = shared.children.lock().unwrap();
        if shared.signals.received().is_some() {
            bail!("stopped before `intentions {}` started", args.join(" "));
        }
        let proc = cmd.spawn().context("cannot start intentions")?;
        children.push(proc.id());
        proc
    };
    let pid = proc.id();
    let out = proc.wait_with_output();
    shared.children.lock().unwrap().retain(|&p| p != pid);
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

/// What one grid cell did: its summary, and whether its training was resumed here.
struct JobOutcome {
    summary: RunSummary,
    resumed: bool,
}

fn run_job(shared: &Shared<'_>, job: &Job, core: usize) -> Result<JobOutcome> {
    let args = shared.args;
    let summary_path = job.dir.join("summary.json");
    if let Some(summary) = std::fs::read(&summary_path)
        .ok()
        .and_then(|b| serde_json::from_slice::<RunSummary>(&b).ok())
        && summary.episodes == args.episodes
    {
        // the run's folder as found now (the results may have been moved since it was written)
        return Ok(JobOutcome {
            summary: RunSummary {
                run_dir: job.dir.clone(),
                ..summary
            },
            resumed: false,
        });
    }
    let dir = job.dir.to_string_lossy().into_owned();
    let core_arg = core.to_string();
    let final_ckpt = job
        .dir
        .join("checkpoints")
        .join(Checkpoint::file_name(args.episodes));
    let mut resumed = false;
    if !final_ckpt.is_file() {
        let resumable = job.dir.join("config.toml").exists()
            && Checkpoint::latest_in(&job.dir).ok().flatten().is_some();
        let train: Vec<String> = if resumable {
            // A resumed run is pinned to this worker's core, not to the one it had.
            resumed = true;
            strings(&["train", "--resume", &dir, "--quiet", "--cores", &core_arg])
        } else {
            let mut a = strings(&[
                "train",
                "--scheme",
                &job.scheme,
                "--seed",
                &job.seed.to_string(),
                "--episodes",
                &args.episodes.to_string(),
                "--final-eval-episodes",
                &args.eval_episodes.to_string(),
                "--probe-every",
                &args.probe_every.to_string(),
                "--probe-episodes",
                &args.probe_episodes.to_string(),
                "--run-dir",
                &dir,
                "--force",
                "--quiet",
                "--cores",
                &core_arg,
            ]);
            a.extend(job.extra.iter().cloned());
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
        };
        child(shared, &train)?;
    }
    let train_seconds = last_wall_seconds(&job.dir);
    let eval_started = Instant::now();
    let inproc = ConfigFile::load(&job.dir.join("config.toml"))?
        .deploy
        .transport
        == TransportKind::Inproc;
    let final_eval = job.dir.join("eval-final.json");
    let by_evaluator = std::fs::read(&final_eval)
        .ok()
        .and_then(|b| serde_json::from_slice::<RunEvaluation>(&b).ok())
        .filter(|e| !e.sheldon.is_empty() && job.dir.join("readout.npz").is_file());
    let evaluation: RunEvaluation = if let Some(evaluation) = by_evaluator {
        evaluation
    } else {
        // No evaluator process ran (inproc), or it did not finish: `intentions evaluate` does its
        // work, with the same code.
        let evaluate = strings(&[
            "evaluate",
            &dir,
            "--episodes",
            &args.eval_episodes.to_string(),
            "--sheldon",
            "--probe",
            "--readout",
            "--json",
            "--core",
            &core_arg,
        ]);
        let json = child(shared, &evaluate)?;
        serde_json::from_str(&json)
            .with_context(|| format!("{}: unexpected evaluate output", job.dir.display()))?
    };
    let readout = Readout::load(&job.dir.join("readout.npz"))?;
    if !args.keep_probes {
        let _ = std::fs::remove_file(job.dir.join("probes.npz"));
    }
    let times = EvaluatorTimes::read(&job.dir);
    let summary = RunSummary {
        scheme: Scheme::named(&job.scheme).expect("a scheme of the command line"),
        seed: job.seed,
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
        run_dir: job.dir.clone(),
    };
    let text = serde_json::to_string_pretty(&summary).expect("a summary always serialises");
    common::fsutil::write_atomic(&summary_path, text.as_bytes())?;
    Ok(JobOutcome { summary, resumed })
}

fn strings(words: &[&str]) -> Vec<String> {
    words.iter().map(|s| s.to_string()).collect()
}

/// The training wall time a run's metrics.csv ends with (its own clock, since the last start).
fn last_wall_seconds(dir: &Path) -> f64 {
    std::fs::read_to_string(dir.join("metrics.csv"))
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

    /// Asks git itself which files of a grid folder it would leave out.
    #[test]
    fn the_grids_gitignore_keeps_the_final_checkpoint_and_leaves_out_the_rest() {
        let root = std::env::temp_dir().join(format!("intentions-ignore-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        for run in ["vanilla-1", "population-1"] {
            std::fs::create_dir_all(root.join("runs").join(run).join("checkpoints")).unwrap();
        }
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
