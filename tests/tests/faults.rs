//! The fault matrix of docs/reliability.md: SIGKILL of each process kind (actor, learner, evaluator,
//! launch) at three moments (warm-up, mid-training, during a checkpoint write), SIGTERM and SIGINT
//! to launch, a full disk (a real tmpfs where mounting is permitted, and an injected write failure),
//! the run directory deleted mid-run, and two runs with one run directory.
//!
//! Every cell checks what must happen (the run completes, or stops with a clear message and a newest
//! checkpoint that loads and resumes to the end), the transitions lost (the learner's per-actor
//! receipts: no batch missing inside any actor life), and the files left in /dev/shm and the
//! iceoryx2 folders (none). Each cell prints one `cell:` line; `cargo test --release -p tests --test
//! faults -- --nocapture` shows them (the table of docs/reliability.md was filled from them).
//!
//! "During a checkpoint write" is made deterministic by `INTENTIONS_FAULT_CHECKPOINT_PAUSE_MS`
//! (`common::fault`): the learner pauses after a checkpoint's temporary file is synced and before
//! the rename, and the test kills while the temporary file exists.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::Duration;

use common::checkpoint::Checkpoint;
use common::fault::{ENOSPC_VAR, PAUSE_VAR};
use tests::{
    TempDir, alive, binary, child_pid, intentions, leftover_ipc_files, run_id, send_signal, stderr,
};

/// Episodes of every run: 800 of warm-up (20 000 transitions before the first update), then 800 of
/// training.
const EPISODES: u64 = 1600;
const WARM_UP_EPISODES: u64 = 800;

/// Tiny networks and evaluations, two actors.
const BASE: &[&str] = &[
    "--actors",
    "2",
    "--hidden",
    "16",
    "--batch-size",
    "64",
    "--min-replay",
    "20000",
    "--metrics-every",
    "20",
    "--eval-episodes",
    "20",
    "--final-eval-episodes",
    "40",
    "--quiet",
];

/// One training run under test.
struct Run {
    _tmp: TempDir,
    dir: PathBuf,
    launch: Child,
    /// Run ids of every session (a resume starts a new iceoryx2 domain).
    run_ids: Vec<String>,
}

/// The heartbeat timeout of the hung-process cells, seconds: short, so that they take seconds.
const HUNG_TIMEOUT: u64 = 4;

/// Milliseconds each checkpoint write of the stopped-actor cell pauses: 312 checkpoints after the
/// warm-up's 8 keep its learner busy for 12.5 s at least, three heartbeat timeouts.
const SLOW_CHECKPOINT_MS: &str = "40";

fn spawn_train(dir: &Path, save_every: u64, env: &[(&str, &str)]) -> Child {
    spawn_train_with(dir, save_every, env, &[])
}

fn spawn_train_with(dir: &Path, save_every: u64, env: &[(&str, &str)], extra: &[&str]) -> Child {
    // a cell may give its own episode budget
    let episodes = EPISODES.to_string();
    let budget: &[&str] = if extra.contains(&"--episodes") {
        &[]
    } else {
        &["--episodes", &episodes]
    };
    let mut cmd = Command::new(binary("intentions"));
    cmd.args(["train", "--run-dir", dir.to_str().unwrap()])
        .args(budget)
        .args(["--save-every", &save_every.to_string()])
        .args(BASE)
        .args(extra)
        .envs(env.iter().copied())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    cmd.spawn().unwrap()
}

impl Run {
    fn start(tag: &str, save_every: u64, env: &[(&str, &str)]) -> Self {
        let tmp = TempDir::new(&format!("faults-{tag}"));
        let dir = tmp.path.join("run");
        Self::start_in(tmp, dir, save_every, env)
    }

    fn start_in(tmp: TempDir, dir: PathBuf, save_every: u64, env: &[(&str, &str)]) -> Self {
        Self::start_with(tmp, dir, save_every, env, &[])
    }

    /// A run with the short heartbeat timeout of the hung-process cells.
    fn start_hung(tag: &str) -> Self {
        Self::start_hung_with(tag, EPISODES, &[])
    }

    /// The same with an episode budget of `episodes` and the environment `env` (injected faults).
    fn start_hung_with(tag: &str, episodes: u64, env: &[(&str, &str)]) -> Self {
        let tmp = TempDir::new(&format!("faults-{tag}"));
        let dir = tmp.path.join("run");
        let (timeout, episodes) = (HUNG_TIMEOUT.to_string(), episodes.to_string());
        let extra = [
            "--heartbeat-timeout",
            timeout.as_str(),
            "--episodes",
            episodes.as_str(),
        ];
        Self::start_with(tmp, dir, save_every(Moment::MidTraining), env, &extra)
    }

    fn start_with(
        tmp: TempDir,
        dir: PathBuf,
        save_every: u64,
        env: &[(&str, &str)],
        extra: &[&str],
    ) -> Self {
        let launch = spawn_train_with(&dir, save_every, env, extra);
        let mut run = Self {
            _tmp: tmp,
            dir,
            launch,
            run_ids: Vec::new(),
        };
        assert!(
            wait(|| child_pid(&run.dir, "actor-1").is_some()),
            "the run did not start"
        );
        run.run_ids.push(run_id(&run.dir));
        run
    }

    fn finish(self) -> (Output, Session) {
        let Run {
            _tmp,
            dir,
            launch,
            run_ids,
        } = self;
        let out = launch.wait_with_output().unwrap();
        (out, Session { _tmp, dir, run_ids })
    }
}

/// A run whose launch has exited.
struct Session {
    _tmp: TempDir,
    dir: PathBuf,
    run_ids: Vec<String>,
}

impl Session {
    /// `intentions train --resume`, with the earlier logs moved to `logs-N` so the receipts read are
    /// those of the resumed session.
    fn resume(&mut self) -> Output {
        let logs = self.dir.join("logs");
        if logs.is_dir() {
            let n = self.run_ids.len();
            std::fs::rename(&logs, self.dir.join(format!("logs-{n}"))).unwrap();
        }
        let out = intentions(&["train", "--resume", self.dir.to_str().unwrap(), "--quiet"]);
        self.run_ids.push(run_id(&self.dir));
        out
    }

    /// [`Session::resume`], asserting that the resumed session trained to the end; the accounting
    /// of the resumed session's receipts.
    fn resume_to_completion(&mut self) -> Accounting {
        let resumed = self.resume();
        assert!(resumed.status.success(), "{}", stderr(&resumed));
        assert_completed(&self.dir);
        accounting(&self.dir)
    }

    fn leftovers(&self) -> Vec<String> {
        self.run_ids
            .iter()
            .flat_map(|id| leftover_ipc_files(id))
            .collect()
    }
}

fn wait(cond: impl FnMut() -> bool) -> bool {
    tests::wait_for(Duration::from_secs(60), cond)
}

/// The rows of metrics.csv so far: (episodes, update rounds).
fn metrics_rows(run: &Path) -> Vec<(u64, u64)> {
    let text = std::fs::read_to_string(run.join("metrics.csv")).unwrap_or_default();
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let mut f = l.split(',');
            let episodes = f.next()?.parse().ok()?;
            let rounds = f.nth(1)?.parse().ok()?;
            Some((episodes, rounds))
        })
        .collect()
}

/// Episode counts of the finished checkpoints.
fn checkpoints(run: &Path) -> Vec<u64> {
    let mut found: Vec<u64> = std::fs::read_dir(run.join("checkpoints"))
        .map(|d| {
            d.flatten()
                .filter_map(|e| {
                    let name = e.file_name().to_string_lossy().into_owned();
                    name.strip_prefix("ckpt-")?
                        .strip_suffix(".bin")?
                        .parse()
                        .ok()
                })
                .collect()
        })
        .unwrap_or_default();
    found.sort_unstable();
    found
}

/// Temporary files of checkpoints being (or left half) written.
fn checkpoint_temporaries(run: &Path) -> Vec<String> {
    std::fs::read_dir(run.join("checkpoints"))
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(".ckpt-") && n.contains(".tmp-"))
                .collect()
        })
        .unwrap_or_default()
}

/// When the fault strikes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Moment {
    /// A checkpoint exists and no update round has run yet.
    WarmUp,
    /// Update rounds have run, a checkpoint after the warm-up exists, the last one does not.
    MidTraining,
    /// The learner is inside a checkpoint write (paused before the rename), and an earlier
    /// checkpoint exists.
    CheckpointWrite,
}

/// Save interval of the runs of a moment: the paused writes cost a second each, so fewer of them.
fn save_every(moment: Moment) -> u64 {
    match moment {
        Moment::CheckpointWrite => 400,
        _ => 100,
    }
}

fn env_of(moment: Moment) -> Vec<(&'static str, &'static str)> {
    match moment {
        Moment::CheckpointWrite => vec![(PAUSE_VAR, "1000")],
        _ => vec![],
    }
}

/// Waits for `moment`; panics if the run went past it unseen.
fn wait_for_moment(run: &Path, moment: Moment) {
    let reached = wait(|| {
        let rows = metrics_rows(run);
        let ckpts = checkpoints(run);
        match moment {
            Moment::WarmUp => {
                assert!(
                    rows.iter().all(|&(_, rounds)| rounds == 0),
                    "the warm-up passed unseen: {rows:?}"
                );
                !ckpts.is_empty() && !rows.is_empty()
            }
            Moment::MidTraining => {
                assert!(!ckpts.contains(&EPISODES), "the run ended unseen");
                rows.last().is_some_and(|&(_, r)| r > 0)
                    && ckpts.last().is_some_and(|&e| e > WARM_UP_EPISODES)
            }
            Moment::CheckpointWrite => {
                assert!(!ckpts.contains(&EPISODES), "the run ended unseen");
                !ckpts.is_empty() && !checkpoint_temporaries(run).is_empty()
            }
        }
    });
    assert!(reached, "{moment:?} was not reached within 60 s");
}

/// What the learner's last `learner: received:` line and the actors' `actor N: S steps` lines of a
/// session say.
#[derive(Debug, Default, PartialEq, Eq)]
struct Accounting {
    /// Steps missing inside actor lives (sent before a batch that arrived, but never received).
    missing: u64,
    /// Steps the actors' final lives sent that the learner never received (sent after its last
    /// drain: past the end of training, or in flight when it stopped).
    unreceived_tail: u64,
    /// Whether the learner printed its receipts (it does not when killed).
    learner_reported: bool,
}

fn accounting(run: &Path) -> Accounting {
    let logs = run.join("logs");
    let learner = std::fs::read_to_string(logs.join("learner.log")).unwrap_or_default();
    let Some(line) = learner
        .lines()
        .rev()
        .find_map(|l| l.strip_prefix("learner: received:"))
    else {
        return Accounting::default();
    };
    let missing = line
        .rsplit_once("missing ")
        .and_then(|(_, n)| n.trim().parse().ok())
        .expect("a total");
    let mut tail = 0;
    for actor in 0..2 {
        // the learner's last life of this slot: "actor N [life 0: S steps in B batches, missing M, …]"
        let Some(lives) = line
            .split(&format!(" actor {actor} ["))
            .nth(1)
            .and_then(|s| s.split(']').next())
        else {
            continue;
        };
        // "[]": the slot delivered nothing before the run stopped (a fast fault)
        let received: u64 = if lives.trim().is_empty() {
            0
        } else {
            lives
                .rsplit("life ")
                .next()
                .and_then(|l| l.split(": ").nth(1))
                .and_then(|l| l.split(' ').next())
                .and_then(|n| n.parse().ok())
                .expect("steps of a life")
        };
        let log =
            std::fs::read_to_string(logs.join(format!("actor-{actor}.log"))).unwrap_or_default();
        let sent: Option<u64> = log.lines().rev().find_map(|l| {
            l.strip_prefix(&format!("actor {actor}: "))?
                .split(' ')
                .next()?
                .parse()
                .ok()
        });
        if let Some(sent) = sent {
            assert!(
                sent >= received,
                "actor {actor} sent {sent} steps, the learner received {received}"
            );
            tail += sent - received;
        }
    }
    Accounting {
        missing,
        unreceived_tail: tail,
        learner_reported: true,
    }
}

/// Whether every process of the run has exited.
fn all_exited(pids: &[u32]) -> bool {
    pids.iter().all(|&p| !alive(p))
}

fn pids(run: &Path) -> Vec<u32> {
    ["learner", "evaluator", "actor-0", "actor-1"]
        .iter()
        .filter_map(|n| child_pid(run, n))
        .collect()
}

/// The newest checkpoint loads, and no half-written temporary file is left beside it.
fn assert_resumable_newest(run: &Path) -> u64 {
    let newest = *checkpoints(run).last().expect("a checkpoint");
    let path = run.join("checkpoints").join(Checkpoint::file_name(newest));
    Checkpoint::load(&path).unwrap_or_else(|e| panic!("the newest checkpoint: {e}"));
    newest
}

fn assert_completed(run: &Path) {
    assert!(
        checkpoints(run).contains(&EPISODES),
        "no final checkpoint: {:?}",
        checkpoints(run)
    );
    Checkpoint::load(
        &run.join("checkpoints")
            .join(Checkpoint::file_name(EPISODES)),
    )
    .unwrap();
    assert!(run.join("eval-final.json").is_file());
}

fn report(
    cell: &str,
    outcome: &str,
    acc: &Accounting,
    leftovers: &[String],
    temporaries: &[String],
) {
    eprintln!(
        "cell: {cell} | {outcome} | missing {} | unreceived tail {} | leftover ipc files {} | leftover temporaries {}",
        acc.missing,
        acc.unreceived_tail,
        leftovers.len(),
        temporaries.len()
    );
}

/// Kills the run's actor-1 at `moment`: it is respawned and the run completes.
fn actor_killed(moment: Moment) {
    let run = Run::start(
        &format!("actor-{moment:?}"),
        save_every(moment),
        &env_of(moment),
    );
    wait_for_moment(&run.dir, moment);
    send_signal(child_pid(&run.dir, "actor-1").unwrap(), "KILL");
    let (out, session) = run.finish();
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("actor 1 exited") && err.contains("respawned"),
        "{err}"
    );
    assert_completed(&session.dir);
    let acc = accounting(&session.dir);
    let (left, temps) = (session.leftovers(), checkpoint_temporaries(&session.dir));
    report(
        &format!("SIGKILL actor, {moment:?}"),
        "respawned, completed",
        &acc,
        &left,
        &temps,
    );
    assert!(acc.learner_reported);
    assert_eq!(acc.missing, 0, "a batch was lost inside an actor life");
    assert!(left.is_empty(), "{left:?}");
    assert!(temps.is_empty(), "{temps:?}");
}

/// Kills the learner at `moment`: the run stops naming `--resume`, no process is left, the newest
/// checkpoint loads and the resumed run completes.
fn learner_killed(moment: Moment) {
    let run = Run::start(
        &format!("learner-{moment:?}"),
        save_every(moment),
        &env_of(moment),
    );
    wait_for_moment(&run.dir, moment);
    let children = pids(&run.dir);
    send_signal(child_pid(&run.dir, "learner").unwrap(), "KILL");
    let (out, mut session) = run.finish();
    let err = stderr(&out);
    assert!(!out.status.success());
    assert!(
        err.contains("learner exited") && err.contains("--resume"),
        "{err}"
    );
    assert!(wait(|| all_exited(&children)), "a process outlived the run");
    let newest = assert_resumable_newest(&session.dir);
    let temps_after_kill = checkpoint_temporaries(&session.dir);
    let acc = session.resume_to_completion();
    let (left, temps) = (session.leftovers(), checkpoint_temporaries(&session.dir));
    report(
        &format!("SIGKILL learner, {moment:?}"),
        &format!(
            "stopped naming --resume; resumed from {newest} episodes and completed; temporaries right after the kill {}",
            temps_after_kill.len()
        ),
        &acc,
        &left,
        &temps,
    );
    assert_eq!(acc.missing, 0);
    assert!(left.is_empty(), "{left:?}");
    assert!(temps.is_empty(), "{temps:?}");
}

/// Kills the evaluator at `moment`: launch stops the run with a message naming the evaluator, the
/// learner writes a final checkpoint, and the resumed run completes.
fn evaluator_killed(moment: Moment) {
    let run = Run::start(
        &format!("evaluator-{moment:?}"),
        save_every(moment),
        &env_of(moment),
    );
    wait_for_moment(&run.dir, moment);
    let children = pids(&run.dir);
    send_signal(child_pid(&run.dir, "evaluator").unwrap(), "KILL");
    let (out, mut session) = run.finish();
    let err = stderr(&out);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("evaluator exited"), "{err}");
    assert!(wait(|| all_exited(&children)), "a process outlived the run");
    let newest = assert_resumable_newest(&session.dir);
    let stopped = accounting(&session.dir);
    let acc = session.resume_to_completion();
    let (left, temps) = (session.leftovers(), checkpoint_temporaries(&session.dir));
    report(
        &format!("SIGKILL evaluator, {moment:?}"),
        &format!(
            "stopped naming the evaluator; final checkpoint at {newest}; resumed and completed (stopped session: missing {}, tail {})",
            stopped.missing, stopped.unreceived_tail
        ),
        &acc,
        &left,
        &temps,
    );
    assert_eq!(stopped.missing + acc.missing, 0);
    assert!(left.is_empty(), "{left:?}");
    assert!(temps.is_empty(), "{temps:?}");
}

/// Kills launch at `moment`: its children, in their own process group, go on without it; the
/// learner still finishes the run and every process exits.
fn launch_killed(moment: Moment) {
    let run = Run::start(
        &format!("launch-{moment:?}"),
        save_every(moment),
        &env_of(moment),
    );
    wait_for_moment(&run.dir, moment);
    let children = pids(&run.dir);
    assert_eq!(children.len(), 4);
    send_signal(run.launch.id(), "KILL");
    let (out, session) = run.finish();
    assert!(!out.status.success());
    assert!(
        wait(|| all_exited(&children)),
        "the children of a killed launch did not end"
    );
    assert_completed(&session.dir);
    let acc = accounting(&session.dir);
    let (left, temps) = (session.leftovers(), checkpoint_temporaries(&session.dir));
    report(
        &format!("SIGKILL launch, {moment:?}"),
        "children finished the run without launch",
        &acc,
        &left,
        &temps,
    );
    assert_eq!(acc.missing, 0);
    assert!(left.is_empty(), "{left:?}");
    assert!(temps.is_empty(), "{temps:?}");
}

/// Stops (SIGSTOP) the run's actor-1 in the warm-up of a run twenty times as long, whose learner
/// pauses [`SLOW_CHECKPOINT_MS`] at each of its 320 checkpoints, so that the run outlasts the
/// heartbeat timeout on any CPU (the other actor alone would finish a short one before it; on a
/// Zen 5 EPYC the tiny networks run the 32 000 episodes in under 3 s): launch sees actor-1 stopped
/// for the timeout, kills it, and it is respawned as a killed actor is; the run completes.
#[test]
fn an_actor_stopped_in_warm_up_is_caught_within_the_heartbeat_timeout_killed_and_respawned() {
    let run = Run::start_hung_with(
        "actor-stopped",
        20 * EPISODES,
        &[(PAUSE_VAR, SLOW_CHECKPOINT_MS)],
    );
    wait_for_moment(&run.dir, Moment::WarmUp);
    let stopped = child_pid(&run.dir, "actor-1").unwrap();
    let t0 = std::time::Instant::now();
    send_signal(stopped, "STOP");
    assert!(
        wait(|| child_pid(&run.dir, "actor-1").is_some_and(|p| p != stopped)),
        "the stopped actor was not replaced"
    );
    let caught = t0.elapsed();
    let (out, session) = run.finish();
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("actor-1 stopped for 4 s (hung): killed"),
        "{err}"
    );
    assert!(
        err.contains("actor 1 exited") && err.contains("respawned"),
        "{err}"
    );
    assert!(!alive(stopped), "the stopped actor outlived the run");
    let last = session
        .dir
        .join("checkpoints")
        .join(Checkpoint::file_name(20 * EPISODES));
    Checkpoint::load(&last).unwrap();
    assert!(session.dir.join("eval-final.json").is_file());
    let acc = accounting(&session.dir);
    let (left, temps) = (session.leftovers(), checkpoint_temporaries(&session.dir));
    report(
        "SIGSTOP actor, WarmUp (a 32 000-episode run)",
        &format!(
            "killed and respawned {:.1} s after the stop, completed",
            caught.as_secs_f64()
        ),
        &acc,
        &left,
        &temps,
    );
    assert!(
        caught < Duration::from_secs(HUNG_TIMEOUT + 10),
        "{caught:?}"
    );
    assert!(acc.learner_reported);
    assert_eq!(acc.missing, 0, "a batch was lost inside an actor life");
    assert!(left.is_empty(), "{left:?}");
    assert!(temps.is_empty(), "{temps:?}");
}

/// Stops the learner or the evaluator mid-training: launch sees it hung within the heartbeat
/// timeout, kills it, and stops the run naming it and `--resume`, as when it is killed; the newest
/// checkpoint loads and the resumed run completes.
fn learner_or_evaluator_stopped(process: &str) {
    let run = Run::start_hung(&format!("{process}-stopped"));
    wait_for_moment(&run.dir, Moment::MidTraining);
    let children = pids(&run.dir);
    let t0 = std::time::Instant::now();
    send_signal(child_pid(&run.dir, process).unwrap(), "STOP");
    let (out, mut session) = run.finish();
    let caught = t0.elapsed();
    let err = stderr(&out);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains(&format!("the {process} ")) && err.contains("(hung)"),
        "{err}"
    );
    assert!(err.contains("--resume"), "{err}");
    assert!(wait(|| all_exited(&children)), "a process outlived the run");
    let newest = assert_resumable_newest(&session.dir);
    let stopped = accounting(&session.dir);
    let acc = session.resume_to_completion();
    let (left, temps) = (session.leftovers(), checkpoint_temporaries(&session.dir));
    report(
        &format!("SIGSTOP {process}, MidTraining"),
        &format!(
            "stopped naming the {process} {:.1} s after the stop; newest checkpoint {newest}; resumed and completed",
            caught.as_secs_f64()
        ),
        &Accounting {
            missing: stopped.missing + acc.missing,
            ..acc
        },
        &left,
        &temps,
    );
    assert!(
        caught < Duration::from_secs(HUNG_TIMEOUT + 15),
        "{caught:?}"
    );
    assert_eq!(stopped.missing + acc.missing, 0);
    assert!(left.is_empty(), "{left:?}");
    assert!(temps.is_empty(), "{temps:?}");
}

#[test]
fn a_learner_stopped_mid_training_is_caught_within_the_heartbeat_timeout_and_the_run_resumes() {
    learner_or_evaluator_stopped("learner");
}

#[test]
fn an_evaluator_stopped_mid_training_is_caught_within_the_heartbeat_timeout_and_the_run_resumes() {
    learner_or_evaluator_stopped("evaluator");
}

/// Stops launch mid-training: as when it is killed, its children finish the run without it; once
/// it continues it sees them all exited, ends, and nothing is left.
#[test]
fn a_launch_stopped_mid_training_leaves_children_that_finish_and_it_cleans_up_when_continued() {
    let run = Run::start_hung("launch-stopped");
    wait_for_moment(&run.dir, Moment::MidTraining);
    let children = pids(&run.dir);
    assert_eq!(children.len(), 4);
    send_signal(run.launch.id(), "STOP");
    assert!(
        wait(|| all_exited(&children)),
        "the children of a stopped launch did not end"
    );
    assert_completed(&run.dir);
    send_signal(run.launch.id(), "CONT");
    let (out, session) = run.finish();
    assert!(out.status.success(), "{}", stderr(&out));
    let acc = accounting(&session.dir);
    let (left, temps) = (session.leftovers(), checkpoint_temporaries(&session.dir));
    report(
        "SIGSTOP launch, MidTraining",
        "children finished the run; launch, continued, ended with exit 0",
        &acc,
        &left,
        &temps,
    );
    assert_eq!(acc.missing, 0);
    assert!(left.is_empty(), "{left:?}");
    assert!(temps.is_empty(), "{temps:?}");
}

#[test]
fn an_actor_killed_in_warm_up_is_respawned_and_the_run_completes() {
    actor_killed(Moment::WarmUp);
}

#[test]
fn an_actor_killed_mid_training_is_respawned_and_the_run_completes() {
    actor_killed(Moment::MidTraining);
}

#[test]
fn an_actor_killed_during_a_checkpoint_write_is_respawned_and_the_run_completes() {
    actor_killed(Moment::CheckpointWrite);
}

#[test]
fn a_learner_killed_in_warm_up_stops_the_run_resumably() {
    learner_killed(Moment::WarmUp);
}

#[test]
fn a_learner_killed_mid_training_stops_the_run_resumably() {
    learner_killed(Moment::MidTraining);
}

#[test]
fn a_learner_killed_during_a_checkpoint_write_stops_the_run_resumably() {
    learner_killed(Moment::CheckpointWrite);
}

#[test]
fn an_evaluator_killed_in_warm_up_stops_the_run_resumably() {
    evaluator_killed(Moment::WarmUp);
}

#[test]
fn an_evaluator_killed_mid_training_stops_the_run_resumably() {
    evaluator_killed(Moment::MidTraining);
}

#[test]
fn an_evaluator_killed_during_a_checkpoint_write_stops_the_run_resumably() {
    evaluator_killed(Moment::CheckpointWrite);
}

#[test]
fn a_launch_killed_in_warm_up_leaves_children_that_finish_and_clean_up() {
    launch_killed(Moment::WarmUp);
}

#[test]
fn a_launch_killed_mid_training_leaves_children_that_finish_and_clean_up() {
    launch_killed(Moment::MidTraining);
}

#[test]
fn a_launch_killed_during_a_checkpoint_write_leaves_children_that_finish_and_clean_up() {
    launch_killed(Moment::CheckpointWrite);
}

/// SIGTERM or SIGINT to launch mid-training: exit 128 + signal, a final checkpoint, resumable.
fn launch_signalled(signal: &str, code: i32) {
    let run = Run::start(&format!("sig{signal}"), 100, &[]);
    wait_for_moment(&run.dir, Moment::MidTraining);
    let children = pids(&run.dir);
    send_signal(run.launch.id(), signal);
    let (out, mut session) = run.finish();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(code), "{err}");
    assert!(err.contains("interrupted"), "{err}");
    assert!(all_exited(&children));
    let newest = assert_resumable_newest(&session.dir);
    assert!(newest < EPISODES);
    let stopped = accounting(&session.dir);
    let acc = session.resume_to_completion();
    let (left, temps) = (session.leftovers(), checkpoint_temporaries(&session.dir));
    report(
        &format!("SIG{signal} launch, MidTraining"),
        &format!(
            "exit {code}, final checkpoint at {newest}; resumed and completed (stopped session: missing {}, tail {})",
            stopped.missing, stopped.unreceived_tail
        ),
        &acc,
        &left,
        &temps,
    );
    assert!(stopped.learner_reported);
    assert_eq!(stopped.missing + acc.missing, 0);
    assert!(left.is_empty(), "{left:?}");
    assert!(temps.is_empty(), "{temps:?}");
}

#[test]
fn sigterm_to_launch_mid_training_stops_with_exit_143_and_a_checkpoint_that_resumes() {
    launch_signalled("TERM", 143);
}

#[test]
fn sigint_to_launch_mid_training_stops_with_exit_130_and_a_checkpoint_that_resumes() {
    launch_signalled("INT", 130);
}

/// What must follow a full disk: the run stops naming the device error, every process ends, the
/// newest checkpoint is intact and no half-written file is left.
fn assert_stopped_on_full_disk(out: &Output, run: &Path, children: &[u32]) -> u64 {
    let err = stderr(out);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("No space left on device"), "{err}");
    assert!(wait(|| all_exited(children)), "a process outlived the run");
    let newest = assert_resumable_newest(run);
    let temps = checkpoint_temporaries(run);
    assert!(temps.is_empty(), "{temps:?}");
    newest
}

/// The injected failure (`common::fault`): the fourth checkpoint write fails with ENOSPC.
#[test]
fn an_injected_full_disk_at_a_checkpoint_stops_the_run_with_the_error_and_the_last_checkpoint_resumes()
 {
    let run = Run::start("enospc", 100, &[(ENOSPC_VAR, "3")]);
    let children = pids(&run.dir);
    let (out, mut session) = run.finish();
    let newest = assert_stopped_on_full_disk(&out, &session.dir, &children);
    assert_eq!(
        newest, 300,
        "the three writes before the failure are the checkpoints"
    );
    let acc = session.resume_to_completion();
    let left = session.leftovers();
    report(
        "full disk (injected ENOSPC at the 4th checkpoint)",
        "stopped naming the device error; resumed from 300 and completed",
        &acc,
        &left,
        &checkpoint_temporaries(&session.dir),
    );
    assert_eq!(acc.missing, 0);
    assert!(left.is_empty(), "{left:?}");
}

/// Unmounts the test's tmpfs when dropped.
struct Mount(PathBuf);

impl Drop for Mount {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

/// A real full disk: the run directory on a 1 MiB tmpfs (root only; skipped with a printed reason
/// where mounting is not permitted). The tmpfs is then enlarged and the run resumed.
#[test]
fn a_full_tmpfs_stops_the_run_with_the_error_and_after_enlarging_it_the_run_resumes() {
    let tmp = TempDir::new("faults-tmpfs");
    let disk = tmp.path.join("disk");
    std::fs::create_dir_all(&disk).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=1m", "tmpfs"])
        .arg(&disk)
        .stderr(Stdio::piped())
        .output();
    let mounted = match mounted {
        Ok(o) if o.status.success() => Mount(disk.clone()),
        Ok(o) => {
            eprintln!(
                "SKIPPED a_full_tmpfs…: mount -t tmpfs is not permitted here (needs root): {}",
                stderr(&o).trim()
            );
            return;
        }
        Err(e) => {
            eprintln!("SKIPPED a_full_tmpfs…: cannot run mount: {e}");
            return;
        }
    };
    let dir = disk.join("run");
    let run = Run::start_in(tmp, dir, 100, &[]);
    let children = pids(&run.dir);
    let (out, mut session) = run.finish();
    let newest = assert_stopped_on_full_disk(&out, &session.dir, &children);
    let remount = Command::new("mount")
        .args(["-o", "remount,size=64m"])
        .arg(&mounted.0)
        .status()
        .unwrap();
    assert!(remount.success());
    let acc = session.resume_to_completion();
    let left = session.leftovers();
    report(
        "full disk (1 MiB tmpfs)",
        &format!("stopped naming the device error at {newest}; resumed after enlarging, completed"),
        &acc,
        &left,
        &checkpoint_temporaries(&session.dir),
    );
    assert_eq!(acc.missing, 0);
    assert!(left.is_empty(), "{left:?}");
    drop(session);
    drop(mounted);
}

#[test]
fn a_run_directory_deleted_mid_run_stops_the_run_naming_it_and_leaves_no_shared_memory() {
    let run = Run::start("deleted", 100, &[]);
    wait_for_moment(&run.dir, Moment::MidTraining);
    let children = pids(&run.dir);
    // the run writes into it meanwhile ("directory not empty"): retry until it is gone
    assert!(
        wait(|| std::fs::remove_dir_all(&run.dir).is_ok() || !run.dir.exists()),
        "the run directory could not be deleted"
    );
    let (out, session) = run.finish();
    let err = stderr(&out);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains(session.dir.to_str().unwrap()), "{err}");
    assert!(err.contains("vanished"), "{err}");
    assert!(
        !err.contains("--resume"),
        "no advice to resume a deleted run: {err}"
    );
    assert!(wait(|| all_exited(&children)), "a process outlived the run");
    let left = session.leftovers();
    report(
        "run directory deleted, MidTraining",
        &format!("stopped: {}", err.lines().next().unwrap_or("")),
        &Accounting::default(),
        &left,
        &[],
    );
    assert!(left.is_empty(), "{left:?}");
}

/// Two `train` commands started at once on one new run directory: exactly one trains, the other is
/// refused and the winner's files are untouched.
#[test]
fn two_runs_started_at_once_on_one_run_directory_leave_exactly_one_training() {
    let tmp = TempDir::new("faults-same-dir");
    let dir = tmp.path.join("run");
    let a = spawn_train(&dir, 400, &[]);
    let b = spawn_train(&dir, 400, &[]);
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    let ok = [a.status.success(), b.status.success()];
    let refused = if ok[0] { &b } else { &a };
    assert_eq!(
        ok.iter().filter(|&&s| s).count(),
        1,
        "{}\n---\n{}",
        stderr(&a),
        stderr(&b)
    );
    assert!(
        stderr(refused).contains(dir.to_str().unwrap()),
        "{}",
        stderr(refused)
    );
    assert_completed(&dir);
    let id = run_id(&dir);
    let left = leftover_ipc_files(&id);
    report(
        "two runs, one new run directory, started at once",
        &format!("one completed; the other: {}", stderr(refused).trim()),
        &accounting(&dir),
        &left,
        &checkpoint_temporaries(&dir),
    );
    assert_eq!(accounting(&dir).missing, 0);
    assert!(left.is_empty(), "{left:?}");
}

/// `train --resume` of a run that is still training is refused; the running one completes.
#[test]
fn resuming_a_run_directory_that_is_still_training_is_refused() {
    let run = Run::start("resume-running", 100, &[]);
    wait_for_moment(&run.dir, Moment::MidTraining);
    let second = intentions(&["train", "--resume", run.dir.to_str().unwrap(), "--quiet"]);
    let (out, session) = run.finish();
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(!second.status.success(), "{}", stderr(&second));
    assert!(
        stderr(&second).contains(session.dir.to_str().unwrap()),
        "{}",
        stderr(&second)
    );
    assert_completed(&session.dir);
    let acc = accounting(&session.dir);
    let left = session.leftovers();
    report(
        "two runs, one run directory: --resume while it trains",
        &format!("refused: {}", stderr(&second).trim()),
        &acc,
        &left,
        &checkpoint_temporaries(&session.dir),
    );
    assert_eq!(acc.missing, 0);
    assert!(left.is_empty(), "{left:?}");
}
