//! End-to-end tests of exact resume: a run stopped by SIGINT or SIGTERM mid-training and resumed ends
//! with the final checkpoint of the uninterrupted run, byte for byte, with the inproc transport and in
//! lockstep; after a crash the resume is inexact, and resumes.csv says so.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::time::Duration;

use common::checkpoint::Checkpoint;
use common::run_dir::{Resume, read_resumes};
use tests::{
    TempDir, assert_no_leftovers, binary, child_pid, intentions, send_signal, stderr, wait_for,
};

/// Long enough to be stopped after its first periodic checkpoint, while it is updating: a few seconds
/// (with the sizes of [`flags`]; `tests::TINY` runs this in under a second).
const EPISODES: u64 = 2000;
/// A multiple of the 4 episodes between update boundaries, so inproc checkpoints hit the marks.
const SAVE_EVERY: u64 = 200;
/// The first update round runs once `--min-replay 400` transitions are stored: after 16 episodes.
const FIRST_UPDATE_EPISODE: u64 = 400 / 25;
// The first periodic checkpoint already comes after the first update round.
const _: () = assert!(SAVE_EVERY > FIRST_UPDATE_EPISODE);
const SEED: &str = "21";

fn flags() -> Vec<String> {
    [
        "--episodes",
        &EPISODES.to_string(),
        "--save-every",
        &SAVE_EVERY.to_string(),
        "--seed",
        SEED,
        "--eval-episodes",
        "10",
        "--final-eval-episodes",
        "20",
        "--min-replay",
        "400",
        "--batch-size",
        "256",
        "--hidden",
        "64",
        "--quiet",
    ]
    .iter()
    .map(|s| (*s).to_owned())
    .collect()
}

fn final_checkpoint(run: &Path) -> PathBuf {
    run.join("checkpoints")
        .join(Checkpoint::file_name(EPISODES))
}

/// The final checkpoint of the uninterrupted inproc run, computed once for every test here.
fn uninterrupted() -> &'static [u8] {
    static BYTES: OnceLock<Vec<u8>> = OnceLock::new();
    BYTES.get_or_init(|| {
        let tmp = TempDir::new("resume-reference");
        let run = tmp.path.join("run");
        let run_dir = run.to_str().unwrap();
        let mut args = vec!["train", "--run-dir", run_dir, "--transport", "inproc"];
        let flags = flags();
        args.extend(flags.iter().map(String::as_str));
        let out = intentions(&args);
        assert!(out.status.success(), "{}", stderr(&out));
        std::fs::read(final_checkpoint(&run)).unwrap()
    })
}

/// `intentions train --run-dir RUN` with the shared flags and `extra`, in the background.
fn start(run: &Path, extra: &[&str]) -> Child {
    Command::new(binary("intentions"))
        .args(["train", "--run-dir", run.to_str().unwrap()])
        .args(flags())
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// `intentions train --resume RUN` in the background.
fn start_resume(run: &Path) -> Child {
    Command::new(binary("intentions"))
        .args(["train", "--resume", run.to_str().unwrap(), "--quiet"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// The episode count of the newest checkpoint.
fn newest(run: &Path) -> u64 {
    Checkpoint::latest_in(run)
        .unwrap()
        .map(|p| Checkpoint::load(&p).unwrap().progress.episodes)
        .unwrap_or(0)
}

/// Waits for a checkpoint of more than `episodes` episodes.
fn wait_for_checkpoint_after(run: &Path, episodes: u64) {
    assert!(
        wait_for(Duration::from_secs(60), || {
            Checkpoint::latest_in(run)
                .unwrap()
                .and_then(|p| p.file_stem()?.to_str()?.strip_prefix("ckpt-")?.parse().ok())
                .is_some_and(|e: u64| e > episodes)
        }),
        "no checkpoint after {episodes} episodes appeared"
    );
}

/// Stops `child` with `signal` once its first periodic checkpoint is written, checks that it stopped
/// mid-training with the replay saved beside its checkpoint, and returns where it stopped.
fn stop_after_first_checkpoint(run: &Path, child: Child, pid: u32, signal: &str, code: i32) -> u64 {
    wait_for_checkpoint_after(run, 0);
    send_signal(pid, signal);
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(code), "{}", stderr(&out));
    let stopped = newest(run);
    assert!(
        (SAVE_EVERY..EPISODES).contains(&stopped),
        "the stop was not mid-training: newest checkpoint after {stopped} episodes"
    );
    let checkpoint =
        Checkpoint::load(&run.join("checkpoints").join(Checkpoint::file_name(stopped)));
    assert!(checkpoint.unwrap().progress.update_rounds > 0);
    assert!(
        run.join("checkpoints/replay.bin").is_file(),
        "the stop saved no replay buffer"
    );
    stopped
}

#[test]
fn an_inproc_run_stopped_by_sigint_mid_training_resumes_to_the_uninterrupted_final_checkpoint() {
    let reference = uninterrupted();
    let tmp = TempDir::new("resume-inproc");
    let run = tmp.path.join("run");
    let child = start(&run, &["--transport", "inproc"]);
    let pid = child.id();
    let stopped = stop_after_first_checkpoint(&run, child, pid, "INT", 130);
    let out = intentions(&["train", "--resume", run.to_str().unwrap(), "--quiet"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        std::fs::read(final_checkpoint(&run)).unwrap() == reference,
        "the resumed run's final checkpoint differs from the uninterrupted run's"
    );
    let resumes = read_resumes(&run).unwrap();
    assert_eq!(resumes.len(), 1);
    assert_eq!((resumes[0].episodes, resumes[0].exact), (stopped, true));
    assert!(stderr(&out).contains("exactly"), "{}", stderr(&out));
    assert!(
        !run.join("checkpoints/replay.bin").exists(),
        "the stale replay buffer was left behind"
    );
}

#[test]
fn a_lockstep_run_stopped_by_sigterm_to_launch_resumes_to_the_uninterrupted_final_checkpoint() {
    let reference = uninterrupted();
    let tmp = TempDir::new("resume-lockstep");
    let run = tmp.path.join("run");
    let child = start(
        &run,
        &["--transport", "iceoryx2", "--actors", "1", "--lockstep"],
    );
    let pid = child.id();
    let stopped = stop_after_first_checkpoint(&run, child, pid, "TERM", 143);
    let out = intentions(&["train", "--resume", run.to_str().unwrap(), "--quiet"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        std::fs::read(final_checkpoint(&run)).unwrap() == reference,
        "the resumed lockstep run's final checkpoint differs from the uninterrupted run's"
    );
    let resumes = read_resumes(&run).unwrap();
    assert_eq!(resumes.len(), 1);
    assert_eq!((resumes[0].episodes, resumes[0].exact), (stopped, true));
    assert_no_leftovers(&run);
}

/// The crash leaves the replay buffer of the earlier stop (as a crash between writing a checkpoint and
/// removing the stale buffer would): its stamp is that of the older checkpoint, so it is refused.
#[test]
fn a_killed_learner_resumes_inexactly_refusing_the_stale_replay_and_resumes_csv_says_so() {
    let reference = uninterrupted();
    let tmp = TempDir::new("resume-killed");
    let run = tmp.path.join("run");
    let lockstep = ["--transport", "iceoryx2", "--actors", "1", "--lockstep"];
    let child = start(&run, &lockstep);
    let pid = child.id();
    let stopped = stop_after_first_checkpoint(&run, child, pid, "TERM", 143);
    let stale = tmp.path.join("replay-of-the-stop.bin");
    std::fs::copy(run.join("checkpoints/replay.bin"), &stale).unwrap();

    // resumed, then the learner is killed after a newer checkpoint: no replay is saved with it
    let child = start_resume(&run);
    wait_for_checkpoint_after(&run, stopped);
    send_signal(child_pid(&run, "learner").expect("a learner"), "KILL");
    let out = child.wait_with_output().unwrap();
    assert!(!out.status.success(), "{}", stderr(&out));
    let crashed = newest(&run);
    assert!(crashed > stopped && crashed < EPISODES, "{crashed}");
    std::fs::copy(&stale, run.join("checkpoints/replay.bin")).unwrap();

    let out = intentions(&["train", "--resume", run.to_str().unwrap(), "--quiet"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(final_checkpoint(&run).is_file());
    let resumes = read_resumes(&run).unwrap();
    let rows: Vec<(u64, bool)> = resumes.iter().map(|r| (r.episodes, r.exact)).collect();
    assert_eq!(rows, vec![(stopped, true), (crashed, false)]);
    let Resume { reason, .. } = &resumes[1];
    assert!(
        reason.contains("refills") && reason.contains(&format!("episode {stopped}")),
        "{reason}"
    );
    assert!(
        std::fs::read(final_checkpoint(&run)).unwrap() != reference,
        "a crash resume refills the replay buffer, so it cannot end where the uninterrupted run did"
    );
}

/// With the intention objective the heads, their Adam states and the replay's labels are part of
/// what a stop saves: the resumed run ends on the uninterrupted run's final checkpoint, byte for byte.
#[test]
fn an_intention_run_stopped_by_sigint_resumes_to_its_uninterrupted_final_checkpoint() {
    let extra = [
        "--transport",
        "inproc",
        "--scheme",
        "shuffle",
        "--intention-weight",
        "0.5",
    ];
    let tmp = TempDir::new("resume-intention");
    let whole = tmp.path.join("whole");
    let out = start(&whole, &extra).wait_with_output().unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let reference = std::fs::read(final_checkpoint(&whole)).unwrap();
    assert_eq!(reference[8..12], 5u32.to_le_bytes(), "format 5");
    let run = tmp.path.join("run");
    let child = start(&run, &extra);
    let pid = child.id();
    stop_after_first_checkpoint(&run, child, pid, "INT", 130);
    let out = intentions(&["train", "--resume", run.to_str().unwrap(), "--quiet"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        std::fs::read(final_checkpoint(&run)).unwrap() == reference,
        "the resumed intention run's final checkpoint differs from the uninterrupted run's"
    );
}
