//! `--transport iceoryx2`: spawn the learner, the actors and the evaluator, pin them, show one
//! progress bar from the learner's status, respawn killed actors, and stop everything cleanly. What
//! a child's exit means (respawn, failure, the end) is the [`Supervisor`]'s decision; this file
//! spawns, signals and reports.
//!
//! Placement on `--cores a,b,…`: the learner alone on the first core; the actors round-robin on the
//! others, the evaluator on the last (with one core, everything shares it). Children run in their own
//! process group, so a Ctrl-C at the terminal reaches only launch, which forwards SIGTERM to the
//! learner: it writes a final checkpoint and tells the actors and the evaluator to stop.
//! Each child's standard error goes to `RUN_DIR/logs/NAME.log`, and `RUN_DIR/processes.txt` lists the
//! live children's pids.

use std::fs::File;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use common::config::ConfigFile;
use common::ipc::{self, IpcContext, StatusV1};
use common::run_dir::RunDir;
use iceoryx2::port::ReceiveError;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

use crate::progress::{Progress, Signals};
use crate::summary::TrainSummary;
use crate::supervisor::{
    Action, Event, Failure, HEARTBEAT_TIMEOUT, MAX_RESPAWNS, Outcome, Role, Supervisor,
};

/// One child process.
#[derive(Debug)]
struct Proc {
    name: String,
    child: Child,
    log: PathBuf,
    exited: Option<ExitStatus>,
}

/// The binaries next to `intentions`.
fn sibling(name: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot locate the intentions executable")?;
    let path = exe.with_file_name(name);
    if !path.is_file() {
        bail!(
            "cannot find the {name} binary next to intentions (expected {})",
            path.display()
        );
    }
    Ok(path)
}

fn tail(path: &Path, lines: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let all: Vec<&str> = text.lines().collect();
    all[all.len().saturating_sub(lines)..].join("\n")
}

fn describe(status: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit code {c}"),
        (None, Some(s)) => format!("signal {s}"),
        _ => "unknown status".into(),
    }
}

struct Spawner {
    run_dir: RunDir,
    logs: PathBuf,
}

impl Spawner {
    fn spawn(
        &self,
        name: &str,
        binary: &str,
        args: &[String],
        core: Option<usize>,
    ) -> Result<Proc> {
        let log = self.logs.join(format!("{name}.log"));
        let err = File::options()
            .create(true)
            .append(true)
            .open(&log)
            .with_context(|| format!("cannot open {}", log.display()))?;
        let mut cmd = Command::new(sibling(binary)?);
        cmd.arg("--run-dir").arg(&self.run_dir.root).args(args);
        if let Some(core) = core {
            cmd.arg("--core").arg(core.to_string());
        }
        cmd.stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(err)
            .process_group(0);
        let child = cmd
            .spawn()
            .with_context(|| format!("cannot start {name}"))?;
        Ok(Proc {
            name: name.to_owned(),
            child,
            log,
            exited: None,
        })
    }
}

fn write_pids(run_dir: &RunDir, procs: &[&Proc]) {
    let text: String = procs
        .iter()
        .filter(|p| p.exited.is_none())
        .map(|p| format!("{} {}\n", p.name, p.child.id()))
        .collect();
    let _ = common::fsutil::write_atomic(&run_dir.root.join("processes.txt"), text.as_bytes());
}

fn signal(proc: &Proc, sig: Signal) {
    if proc.exited.is_none() {
        let _ = kill(Pid::from_raw(proc.child.id() as i32), sig);
    }
}

/// The message of a failed run, with the tail of the log of the child that failed.
fn explain(
    failure: Failure,
    run_dir: &RunDir,
    learner: &Proc,
    evaluator: &Proc,
    actors: &[Proc],
) -> String {
    match failure {
        Failure::LearnerExited(status) => format!(
            "the learner exited ({}) before the end of training; continue with `intentions train --resume {}`\n{}",
            describe(&status),
            run_dir.root.display(),
            tail(&learner.log, 10)
        ),
        Failure::LearnerSilent => format!(
            "the learner has not reported for {} s",
            HEARTBEAT_TIMEOUT.as_secs()
        ),
        Failure::EvaluatorExited(status) => format!(
            "the evaluator exited ({}):\n{}",
            describe(&status),
            tail(&evaluator.log, 10)
        ),
        Failure::ActorDiedTooOften { actor } => format!(
            "actor {actor} died {MAX_RESPAWNS} times:\n{}",
            tail(&actors[actor].log, 10)
        ),
        Failure::DidNotStop => "the actors or the evaluator did not stop after the learner".into(),
    }
}

/// Runs the distributed training to the end (or to a signal) and cleans up the run's shared memory.
pub fn train(
    file: &ConfigFile,
    run_dir: &RunDir,
    resume: bool,
    progress: &Progress,
    signals: &Signals,
) -> Result<TrainSummary> {
    let run_id = file.deploy.run_id.clone();
    let result = supervise(file, run_dir, resume, progress, signals);
    ipc::remove_run_files(&run_id);
    result
}

fn supervise(
    file: &ConfigFile,
    run_dir: &RunDir,
    resume: bool,
    progress: &Progress,
    signals: &Signals,
) -> Result<TrainSummary> {
    let deploy = &file.deploy;
    let logs = run_dir.root.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let spawner = Spawner {
        run_dir: run_dir.clone(),
        logs,
    };
    let cores = &deploy.cores;
    let learner_core = cores.first().copied();
    let other_core = |i: usize| match cores.len() {
        0 => None,
        1 => Some(cores[0]),
        n => Some(cores[1 + i % (n - 1)]),
    };
    let resume_arg: Vec<String> = if resume {
        vec!["--resume".into()]
    } else {
        vec![]
    };

    // launch's own node: status from the learner
    let node = ipc::node_without_signal_handling(&deploy.run_id, "launch")?;
    let status_sub = ipc::open_status(&node)?
        .subscriber_builder()
        .create()
        .ipc("status subscriber")?;
    let listener = ipc::open_learner_events(&node)?
        .listener_builder()
        .create()
        .ipc("learner-events listener")?;

    let mut learner = spawner.spawn("learner", "learner", &resume_arg, learner_core)?;
    let mut evaluator = spawner.spawn("evaluator", "evaluator", &[], cores.last().copied())?;
    let actor_args = |i: usize, generation: u64| {
        let mut a = vec![
            "--actor-id".to_string(),
            i.to_string(),
            "--generation".into(),
            generation.to_string(),
        ];
        if resume && generation == 0 {
            a.push("--resume".into());
        }
        a
    };
    let mut actors = (0..deploy.actors)
        .map(|i| {
            spawner.spawn(
                &format!("actor-{i}"),
                "actor",
                &actor_args(i, 0),
                other_core(i),
            )
        })
        .collect::<Result<Vec<_>>>()?;
    let pids = |l: &Proc, e: &Proc, a: &[Proc]| {
        let mut all = vec![l, e];
        all.extend(a.iter());
        write_pids(run_dir, &all);
    };
    pids(&learner, &evaluator, &actors);

    let mut supervisor = Supervisor::new(deploy.actors, Instant::now());
    let mut status = StatusV1::default();
    let mut stop_signal = None;
    let mut announced = false;
    let outcome = loop {
        if stop_signal.is_none()
            && let Some(sig) = signals.received()
        {
            stop_signal = Some(sig);
            if let Some(Action::TerminateLearner) =
                supervisor.on_event(Instant::now(), Event::StopRequested)
            {
                progress.println("stopping: the learner writes a final checkpoint …");
                signal(&learner, Signal::SIGTERM);
            }
        }
        let _ = listener.timed_wait(|_| {}, Duration::from_millis(100));
        loop {
            let sample = match status_sub.receive() {
                Ok(Some(sample)) => sample,
                Ok(None) => break,
                // The learner's publisher is gone or going (it crashed): not launch's failure. The
                // supervisor judges the learner by its exit and heartbeat, and the children are
                // still stopped below.
                Err(ReceiveError::ConnectionFailure(_)) => break,
                Err(e) => return Err(e).ipc("receive status").map_err(Into::into),
            };
            status = *sample.payload();
            let event = Event::Status {
                beat: status.beat,
                done: status.done == 1,
            };
            supervisor.on_event(Instant::now(), event);
        }
        progress.update(
            status.episodes,
            status.steps,
            status.update_rounds,
            status.lag_mean,
            status.recent_reward,
        );

        // children, the learner first: an actor that exits after it is not replaced
        let mut exits = Vec::new();
        for (child, proc) in std::iter::once((Role::Learner, &mut learner))
            .chain(std::iter::once((Role::Evaluator, &mut evaluator)))
            .chain(
                actors
                    .iter_mut()
                    .enumerate()
                    .map(|(i, a)| (Role::Actor(i), a)),
            )
        {
            if proc.exited.is_none()
                && let Some(status) = proc.child.try_wait()?
            {
                proc.exited = Some(status);
                exits.push(Event::Exited { child, status });
            }
        }
        let mut respawned = false;
        for event in exits {
            if let Some(Action::Respawn {
                actor: i,
                generation,
                status,
            }) = supervisor.on_event(Instant::now(), event)
            {
                progress.println(&format!(
                    "actor {i} exited ({}); respawned with a fresh random stream",
                    describe(&status)
                ));
                actors[i] = spawner.spawn(
                    &format!("actor-{i}"),
                    "actor",
                    &actor_args(i, generation),
                    other_core(i),
                )?;
                respawned = true;
            }
        }
        if respawned {
            pids(&learner, &evaluator, &actors);
        }
        if let Some(outcome) = supervisor.outcome(Instant::now()) {
            break outcome;
        }
        if !announced && supervisor.evaluator_at_final_work() {
            progress.println("training done; the evaluator evaluates the final checkpoint …");
            announced = true;
        }
    };
    // Whatever is still running now is stopped: politely, then for good.
    let mut rest: Vec<&mut Proc> = std::iter::once(&mut learner)
        .chain(std::iter::once(&mut evaluator))
        .chain(actors.iter_mut())
        .collect();
    for p in rest.iter() {
        signal(p, Signal::SIGTERM);
    }
    let deadline = Instant::now() + Duration::from_secs(5);
    for p in rest.iter_mut() {
        while p.exited.is_none() {
            if let Some(code) = p.child.try_wait()? {
                p.exited = Some(code);
            } else if Instant::now() > deadline {
                let _ = p.child.kill();
                p.exited = p.child.wait().ok();
            } else {
                std::thread::sleep(Duration::from_millis(20));
            }
        }
    }
    let _ = std::fs::remove_file(run_dir.root.join("processes.txt"));
    if let Outcome::Failed(failure) = outcome {
        bail!(
            "{}",
            explain(failure, run_dir, &learner, &evaluator, &actors)
        );
    }
    Ok(TrainSummary {
        episodes: status.episodes,
        steps: status.steps,
        update_rounds: status.update_rounds,
        lag_mean: status.lag_mean,
        lag_max: status.lag_max,
        interrupted: stop_signal,
    })
}
