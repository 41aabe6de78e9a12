//! Helpers for the end-to-end tests in `tests/tests/`: where the real binaries are, temporary run
//! directories, and running a command to completion.
//!
//! The binaries are those `cargo test --workspace` builds next to the test executables (the `launch`
//! package has an integration test of its own, so Cargo builds `intentions` before any test runs).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub mod markdown;

/// The path of a workspace binary built by the same `cargo test` invocation.
pub fn binary(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("the test executable has a path");
    // target/<profile>/deps/<test-exe> → target/<profile>/<name>
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("tests run from target/<profile>/deps");
    let path = dir.join(name);
    assert!(
        path.is_file(),
        "{} not built: run the tests with `cargo test --workspace`",
        path.display()
    );
    path
}

/// The reference trajectories of the original MPE code, kept in the repository
/// (`tests/fixtures/mpe_paper`, described by its README).
pub fn fixture_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/mpe_paper")
}

/// A fresh, empty temporary directory, removed when dropped.
#[derive(Debug)]
pub struct TempDir {
    /// The directory, `$TMPDIR/intentions-test-TAG-PID`.
    pub path: PathBuf,
}

impl TempDir {
    /// Creates the directory for `tag` (unique per test process), emptied if a previous run left it.
    pub fn new(tag: &str) -> Self {
        let path =
            std::env::temp_dir().join(format!("intentions-test-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&path);
        std::fs::create_dir_all(&path).expect("temp dir");
        Self { path }
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.path);
    }
}

/// Runs `intentions ARGS…` to completion.
pub fn intentions(args: &[&str]) -> Output {
    Command::new(binary("intentions"))
        .args(args)
        .output()
        .expect("intentions runs")
}

/// Tiny networks and batches: a run of a few hundred episodes takes well under a second.
pub const TINY: &[&str] = &[
    "--min-replay",
    "400",
    "--batch-size",
    "64",
    "--hidden",
    "16",
    "--quiet",
];

/// `intentions train --run-dir RUN` with the [`TINY`] sizes and the `extra` flags.
pub fn train_tiny(run: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["train", "--run-dir", run.to_str().expect("a UTF-8 path")];
    args.extend_from_slice(TINY);
    args.extend_from_slice(extra);
    intentions(&args)
}

/// The budget of the small runs the evaluate, view and CLI tests train: 40 episodes, a checkpoint and
/// a metrics row every 20.
pub const SMALL_RUN: &[&str] = &[
    "--episodes",
    "40",
    "--save-every",
    "20",
    "--metrics-every",
    "20",
];

/// [`train_tiny`] with the [`SMALL_RUN`] budget and `extra`.
pub fn small_run(run: &Path, extra: &[&str]) -> Output {
    let mut args = SMALL_RUN.to_vec();
    args.extend_from_slice(extra);
    train_tiny(run, &args)
}

/// [`small_run`], asserting that it trained.
pub fn small_run_ok(run: &Path, extra: &[&str]) {
    let out = small_run(run, extra);
    assert!(out.status.success(), "{}", stderr(&out));
}

/// Standard error as text.
pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Asserts that `out` failed with `needle` in its standard error and without a panic: how every
/// user mistake must end.
pub fn assert_clean_failure(out: &Output, needle: &str) {
    assert!(!out.status.success(), "expected failure");
    let err = stderr(out);
    assert!(
        err.contains(needle),
        "stderr does not mention {needle:?}:\n{err}"
    );
    assert!(
        !err.contains("panicked"),
        "a user mistake must not panic:\n{err}"
    );
}

/// Standard output as text.
pub fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The iceoryx2 run id written into a run directory's config.toml.
pub fn run_id(run_dir: &Path) -> String {
    let text = std::fs::read_to_string(run_dir.join("config.toml")).expect("config.toml");
    text.lines()
        .find_map(|l| {
            l.trim()
                .strip_prefix("run_id = ")
                .map(|v| v.trim_matches('"').to_owned())
        })
        .expect("a run_id line")
}

/// Files of a run's iceoryx2 domain left in /dev/shm or /tmp/iceoryx2.
pub fn leftover_ipc_files(run_id: &str) -> Vec<String> {
    ipc::run_files(run_id)
}

/// Asserts that the run in `run` left no files of its iceoryx2 domain behind.
pub fn assert_no_leftovers(run: &Path) {
    let id = run_id(run);
    assert!(
        leftover_ipc_files(&id).is_empty(),
        "leftover shared-memory files: {:?}",
        leftover_ipc_files(&id)
    );
}

/// Waits until `cond` holds, polling every 20 ms; false after `timeout`.
pub fn wait_for(timeout: std::time::Duration, mut cond: impl FnMut() -> bool) -> bool {
    let start = std::time::Instant::now();
    while start.elapsed() < timeout {
        if cond() {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    cond()
}

/// The pid of child `name` (learner, evaluator, actor-N) of a running distributed run.
pub fn child_pid(run_dir: &Path, name: &str) -> Option<u32> {
    let text = std::fs::read_to_string(run_dir.join("processes.txt")).ok()?;
    text.lines().find_map(|l| {
        let (n, pid) = l.split_once(' ')?;
        (n == name).then(|| pid.trim().parse().ok()).flatten()
    })
}

/// Whether process `pid` still exists (and is not a zombie).
pub fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| s.split_whitespace().nth(2).is_none_or(|state| state != "Z"))
        .unwrap_or(false)
}

/// Sends a signal with the `kill` command.
pub fn send_signal(pid: u32, signal: &str) {
    let _ = Command::new("kill")
        .arg(format!("-{signal}"))
        .arg(pid.to_string())
        .status();
}

/// `intentions reproduce --out OUT` of a tiny grid: `schemes` × `seeds` seeds × `episodes` episodes,
/// the [`TINY`] sizes, 40 evaluation episodes, probes of 100 episodes every `probe_every` (0: none).
pub fn tiny_grid(
    out: &Path,
    schemes: &str,
    seeds: &str,
    episodes: &str,
    probe_every: &str,
) -> Vec<String> {
    // the sizes of TINY, without its --quiet (a `train` flag)
    let sizes: Vec<&str> = TINY.iter().copied().filter(|&a| a != "--quiet").collect();
    grid(out, schemes, seeds, episodes, probe_every, &sizes)
}

/// [`tiny_grid`] with other network and batch `sizes` (`--hidden`, `--batch-size`, `--min-replay`).
pub fn grid(
    out: &Path,
    schemes: &str,
    seeds: &str,
    episodes: &str,
    probe_every: &str,
    sizes: &[&str],
) -> Vec<String> {
    let out = out.to_str().expect("a UTF-8 path");
    let mut args = vec![
        "reproduce",
        "--out",
        out,
        "--schemes",
        schemes,
        "--seeds",
        seeds,
        "--episodes",
        episodes,
        "--eval-episodes",
        "40",
        "--probe-every",
        probe_every,
        "--probe-episodes",
        "100",
    ];
    args.extend_from_slice(sizes);
    args.into_iter().map(str::to_owned).collect()
}
