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
use common::run_dir::RunDir;
use iceoryx2::port::ReceiveError;
use iceoryx2::port::subscriber::Subscriber;
use ipc::{self, IpcContext, StatusV1};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

use crate::progress::{Progress, Signals, StopSignal};
use crate::summary::TrainSummary;
use crate::supervisor::{Action, Event, Failure, MAX_RESPAWNS, Outcome, Role, Supervisor};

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
    cores: Vec<usize>,
    resume: bool,
}

impl Spawner {
    fn spawn_actor(&self, i: usize, generation: u64) -> Result<Proc> {
        let mut args = vec![
            "--actor-id".to_string(),
            i.to_string(),
            "--generation".into(),
            generation.to_string(),
        ];
        if self.resume && generation == 0 {
            args.push("--resume".into());
        }
        self.spawn(&format!("actor-{i}"), "actor", &args, self.actor_core(i))
    }

    /// Placement: the learner alone on the first core, the actors round-robin on the others.
    fn actor_core(&self, i: usize) -> Option<usize> {
        match self.cores.len() {
            0 => None,
            1 => Some(self.cores[0]),
            n => Some(self.cores[1 + i % (n - 1)]),
        }
    }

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

/// Whether the process is stopped (SIGSTOP, SIGTSTP, a tracer): state `T` or `t` in
/// `/proc/PID/stat`, the field after the command name in parentheses.
fn is_stopped(proc: &Proc) -> bool {
    let Ok(stat) = std::fs::read_to_string(format!("/proc/{}/stat", proc.child.id())) else {
        return false;
    };
    stat.rsplit_once(')')
        .and_then(|(_, rest)| rest.split_whitespace().next())
        .is_some_and(|state| state == "T" || state == "t")
}

/// The message of a failed run, with the tail of the log of the child that failed.
fn explain(failure: Failure, run_dir: &RunDir, children: &Children, timeout: Duration) -> String {
    let resume = format!(
        "continue with `intentions train --resume {}`",
        run_dir.root.display()
    );
    if !run_dir.root.exists() {
        return format!(
            "the run directory {} vanished while the run trained (deleted or unmounted); the run \
             cannot be continued",
            run_dir.root.display()
        );
    }
    let secs = timeout.as_secs_f64();
    match failure {
        Failure::LearnerExited(status) => format!(
            "the learner exited ({}) before the end of training; {resume}\n{}",
            describe(&status),
            tail(&children.learner.log, 10)
        ),
        Failure::LearnerSilent => {
            format!("the learner has not reported for {secs} s (hung) and was killed; {resume}")
        }
        Failure::Hung(role) => format!(
            "the {} was stopped for {secs} s (hung) and was killed; {resume}",
            match role {
                Role::Learner => "learner".to_owned(),
                Role::Evaluator => "evaluator".to_owned(),
                Role::Actor(i) => format!("actor {i}"),
            }
        ),
        Failure::EvaluatorExited(status) => format!(
            "the evaluator exited ({}):\n{}",
            describe(&status),
            tail(&children.evaluator.log, 10)
        ),
        Failure::ActorDiedTooOften { actor } => format!(
            "actor {actor} died {MAX_RESPAWNS} times:\n{}",
            tail(&children.actors[actor].log, 10)
        ),
        Failure::DidNotStop => "the actors or the evaluator did not stop after the learner".into(),
    }
}

/// Runs the distributed training to the end (or to a signal) and cleans up the run's shared memory;
/// a child stopped or silent for `heartbeat_timeout` is hung.
pub fn train(
    file: &ConfigFile,
    run_dir: &RunDir,
    resume: bool,
    heartbeat_timeout: Duration,
    progress: &Progress,
    signals: &Signals,
) -> Result<TrainSummary> {
    let run_id = file.deploy.run_id.clone();
    let result = supervise(file, run_dir, resume, heartbeat_timeout, progress, signals);
    ipc::remove_run_files(&run_id);
    result
}

/// The run's child processes.
struct Children {
    spawner: Spawner,
    learner: Proc,
    evaluator: Proc,
    actors: Vec<Proc>,
}

impl Children {
    /// Spawns the learner, the evaluator and the actors, and lists their pids.
    fn spawn(file: &ConfigFile, run_dir: &RunDir, resume: bool) -> Result<Self> {
        let deploy = &file.deploy;
        let logs = run_dir.logs();
        std::fs::create_dir_all(&logs)
            .with_context(|| format!("cannot create {}", logs.display()))?;
        let spawner = Spawner {
            run_dir: run_dir.clone(),
            logs,
            cores: deploy.cores.clone(),
            resume,
        };
        let resume_arg: Vec<String> = if resume {
            vec!["--resume".into()]
        } else {
            vec![]
        };
        let learner = spawner.spawn(
            "learner",
            "learner",
            &resume_arg,
            deploy.cores.first().copied(),
        )?;
        let evaluator =
            spawner.spawn("evaluator", "evaluator", &[], deploy.cores.last().copied())?;
        let actors = (0..deploy.actors)
            .map(|i| spawner.spawn_actor(i, 0))
            .collect::<Result<Vec<_>>>()?;
        let children = Self {
            spawner,
            learner,
            evaluator,
            actors,
        };
        children.write_pids();
        Ok(children)
    }

    fn write_pids(&self) {
        let mut all = vec![&self.learner, &self.evaluator];
        all.extend(self.actors.iter());
        write_pids(&self.spawner.run_dir, &all);
    }

    /// Every child with its role, the learner first.
    fn each(&mut self) -> impl Iterator<Item = (Role, &mut Proc)> {
        std::iter::once((Role::Learner, &mut self.learner))
            .chain(std::iter::once((Role::Evaluator, &mut self.evaluator)))
            .chain(
                self.actors
                    .iter_mut()
                    .enumerate()
                    .map(|(i, a)| (Role::Actor(i), a)),
            )
    }

    fn get(&self, role: Role) -> &Proc {
        match role {
            Role::Learner => &self.learner,
            Role::Evaluator => &self.evaluator,
            Role::Actor(i) => &self.actors[i],
        }
    }

    /// The exits since the last call, and each running child's stopped state.
    fn observe(&mut self) -> Result<(Vec<Event>, Vec<Event>)> {
        let mut exits = Vec::new();
        let mut states = Vec::new();
        for (child, proc) in self.each() {
            if proc.exited.is_some() {
                continue;
            }
            if let Some(status) = proc.child.try_wait()? {
                proc.exited = Some(status);
                exits.push(Event::Exited { child, status });
            } else {
                states.push(Event::Stopped {
                    child,
                    stopped: is_stopped(proc),
                });
            }
        }
        Ok((exits, states))
    }

    /// Whatever is still running is stopped: politely, then for good after 5 s.
    fn shut_down(&mut self) -> Result<()> {
        let mut rest: Vec<&mut Proc> = self.each().map(|(_, p)| p).collect();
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
        let _ = std::fs::remove_file(self.spawner.run_dir.root.join("processes.txt"));
        Ok(())
    }
}

/// Launch's view of the run while it trains: its node's ports, the supervisor, the newest status.
struct Pump<'a> {
    status_sub: Subscriber<iceoryx2::service::ipc::Service, StatusV1, ()>,
    listener: ipc::Listener,
    supervisor: Supervisor,
    status: StatusV1,
    stop_signal: Option<StopSignal>,
    announced: bool,
    progress: &'a Progress,
    signals: &'a Signals,
}

impl<'a> Pump<'a> {
    /// Launch's own node's ports: the learner's status and its events.
    fn open(
        node: &ipc::IpcNode,
        supervisor: Supervisor,
        progress: &'a Progress,
        signals: &'a Signals,
    ) -> Result<Self> {
        let status_sub = ipc::open_status(node)?
            .subscriber_builder()
            .create()
            .ipc("status subscriber")?;
        let listener = ipc::open_learner_events(node)?
            .listener_builder()
            .create()
            .ipc("learner-events listener")?;
        Ok(Self {
            status_sub,
            listener,
            supervisor,
            status: StatusV1::default(),
            stop_signal: None,
            announced: false,
            progress,
            signals,
        })
    }

    /// A SIGINT or SIGTERM at launch: the learner is told to stop (once).
    fn forward_stop(&mut self, children: &Children) {
        if self.stop_signal.is_some() {
            return;
        }
        let Some(sig) = self.signals.received() else {
            return;
        };
        self.stop_signal = Some(sig);
        if let Some(Action::TerminateLearner) = self
            .supervisor
            .on_event(Instant::now(), Event::StopRequested)
        {
            self.progress
                .println("stopping: the learner writes a final checkpoint …");
            signal(&children.learner, Signal::SIGTERM);
        }
    }

    /// Waits up to 100 ms for the learner, then feeds every new status to the supervisor.
    fn receive_status(&mut self) -> Result<()> {
        let _ = self.listener.timed_wait(|_| {}, Duration::from_millis(100));
        loop {
            let sample = match self.status_sub.receive() {
                Ok(Some(sample)) => sample,
                Ok(None) => break,
                // The learner's publisher is gone or going (it crashed): not launch's failure. The
                // supervisor judges the learner by its exit and heartbeat, and the children are
                // still stopped below.
                Err(ReceiveError::ConnectionFailure(_)) => break,
                Err(e) => return Err(e).ipc("receive status").map_err(Into::into),
            };
            self.status = *sample.payload();
            let event = Event::Status {
                beat: self.status.beat,
                done: self.status.done == 1,
            };
            self.supervisor.on_event(Instant::now(), event);
        }
        let s = &self.status;
        self.progress.update(
            s.episodes,
            s.steps,
            s.update_rounds,
            s.lag_mean,
            s.recent_reward,
        );
        Ok(())
    }

    /// Children's exits and states to the supervisor, the learner first (an actor that exits after
    /// it is not replaced); performs the respawns and kills it asks for.
    fn supervise_children(&mut self, children: &mut Children) -> Result<()> {
        let (exits, states) = children.observe()?;
        let mut respawned = false;
        for event in exits.into_iter().chain(states) {
            match self.supervisor.on_event(Instant::now(), event) {
                Some(Action::Respawn {
                    actor: i,
                    generation,
                    status,
                }) => {
                    self.progress.println(&format!(
                        "actor {i} exited ({}); respawned with a fresh random stream",
                        describe(&status)
                    ));
                    children.actors[i] = children.spawner.spawn_actor(i, generation)?;
                    respawned = true;
                }
                Some(Action::Kill { child }) => {
                    let proc = children.get(child);
                    self.progress.println(&format!(
                        "{} stopped for {} s (hung): killed",
                        proc.name,
                        self.supervisor.heartbeat_timeout().as_secs_f64()
                    ));
                    signal(proc, Signal::SIGKILL);
                }
                Some(Action::TerminateLearner) | None => {}
            }
        }
        if respawned {
            children.write_pids();
        }
        Ok(())
    }

    /// One round: signals, status, children; the outcome once the run is over.
    fn round(&mut self, children: &mut Children) -> Result<Option<Outcome>> {
        self.forward_stop(children);
        self.receive_status()?;
        self.supervise_children(children)?;
        if let Some(outcome) = self.supervisor.outcome(Instant::now()) {
            return Ok(Some(outcome));
        }
        if !self.announced && self.supervisor.evaluator_at_final_work() {
            self.progress
                .println("training done; the evaluator evaluates the final checkpoint …");
            self.announced = true;
        }
        Ok(None)
    }
}

fn supervise(
    file: &ConfigFile,
    run_dir: &RunDir,
    resume: bool,
    heartbeat_timeout: Duration,
    progress: &Progress,
    signals: &Signals,
) -> Result<TrainSummary> {
    let deploy = &file.deploy;
    // launch's own node: status from the learner
    let node = ipc::node_without_signal_handling(&deploy.run_id, "launch")?;
    let supervisor = Supervisor::new(deploy.actors, Instant::now(), heartbeat_timeout);
    let mut pump = Pump::open(&node, supervisor, progress, signals)?;
    let mut children = Children::spawn(file, run_dir, resume)?;
    let outcome = loop {
        match pump.round(&mut children) {
            Ok(Some(outcome)) => break outcome,
            Ok(None) => {}
            Err(e) => {
                children.shut_down()?;
                return Err(e);
            }
        }
    };
    children.shut_down()?;
    if let Outcome::Failed(failure) = outcome {
        bail!(
            "{}",
            explain(failure, run_dir, &children, heartbeat_timeout)
        );
    }
    let status = pump.status;
    Ok(TrainSummary {
        episodes: status.episodes,
        steps: status.steps,
        update_rounds: status.update_rounds,
        lag_mean: status.lag_mean,
        lag_max: status.lag_max,
        interrupted: pump.stop_signal,
    })
}
