//! End-to-end tests of the distributed system: the real `intentions`, `learner`, `actor` and
//! `evaluator` binaries over iceoryx2, each test with its own run directory and run id.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use tests::{
    TempDir, alive, assert_no_leftovers, binary, child_pid, intentions, send_signal, stderr,
    train_tiny, wait_for,
};

/// Tiny networks and batches: a run of a few hundred episodes takes well under a second.

#[test]
fn one_actor_and_the_learner_exchange_transitions_and_weights() {
    let tmp = TempDir::new("exchange");
    let run = tmp.path.join("run");
    let out = train_tiny(
        &run,
        &[
            "--actors",
            "1",
            "--episodes",
            "120",
            "--save-every",
            "40",
            "--metrics-every",
            "40",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(run.join("checkpoints/ckpt-000000120.bin").is_file());
    let metrics = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    let last: Vec<&str> = metrics.lines().last().unwrap().split(',').collect();
    assert_eq!(last[0], "120");
    assert!(
        last[2].parse::<u64>().unwrap() > 10,
        "the learner's update count must advance: {metrics}"
    );
    // the evaluator acted with ever newer weights: the weights version of eval.csv advances
    let eval = std::fs::read_to_string(run.join("eval.csv")).unwrap();
    let versions: Vec<u64> = eval
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
        .collect();
    assert!(
        versions.len() >= 2 && versions.windows(2).all(|w| w[0] < w[1]),
        "{eval}"
    );
    assert!(run.join("eval-final.json").is_file());
    assert!(stderr(&out).contains("ratio"), "{}", stderr(&out));
    assert_no_leftovers(&run);
}

#[test]
fn lockstep_with_one_actor_gives_checkpoints_bit_identical_to_inproc() {
    let tmp = TempDir::new("lockstep");
    let (a, b) = (tmp.path.join("inproc"), tmp.path.join("lockstep"));
    let common = ["--episodes", "200", "--save-every", "100", "--seed", "11"];
    let out = train_tiny(&a, &[&["--transport", "inproc"][..], &common].concat());
    assert!(out.status.success(), "{}", stderr(&out));
    let out = train_tiny(
        &b,
        &[&["--actors", "1", "--lockstep"][..], &common].concat(),
    );
    assert!(out.status.success(), "{}", stderr(&out));
    for ckpt in ["ckpt-000000100.bin", "ckpt-000000200.bin"] {
        let x = std::fs::read(a.join("checkpoints").join(ckpt)).unwrap();
        let y = std::fs::read(b.join("checkpoints").join(ckpt)).unwrap();
        assert!(x == y, "{ckpt} differs between inproc and lockstep");
    }
    assert_no_leftovers(&b);
}

#[test]
fn two_concurrent_runs_on_one_machine_stay_apart() {
    let tmp = TempDir::new("concurrent");
    let runs: Vec<_> = (0..2).map(|i| tmp.path.join(format!("run{i}"))).collect();
    let handles: Vec<_> = runs
        .iter()
        .enumerate()
        .map(|(i, run)| {
            let run = run.clone();
            let seed = (21 + i).to_string();
            std::thread::spawn(move || {
                train_tiny(
                    &run,
                    &[
                        "--actors",
                        "1",
                        "--lockstep",
                        "--episodes",
                        "160",
                        "--save-every",
                        "160",
                        "--seed",
                        &seed,
                    ],
                )
            })
        })
        .collect();
    for h in handles {
        let out = h.join().unwrap();
        assert!(out.status.success(), "{}", stderr(&out));
    }
    // each equals its own serial run: no transition or weight crossed over
    for (i, run) in runs.iter().enumerate() {
        let serial = tmp.path.join(format!("serial{i}"));
        let seed = (21 + i).to_string();
        let out = train_tiny(
            &serial,
            &[
                "--transport",
                "inproc",
                "--episodes",
                "160",
                "--save-every",
                "160",
                "--seed",
                &seed,
            ],
        );
        assert!(out.status.success(), "{}", stderr(&out));
        let x = std::fs::read(run.join("checkpoints/ckpt-000000160.bin")).unwrap();
        let y = std::fs::read(serial.join("checkpoints/ckpt-000000160.bin")).unwrap();
        assert!(x == y, "run {i} was disturbed by the other");
        assert_no_leftovers(run);
    }
}

/// Whether the run has written a checkpoint (with two actors, a mark is crossed at a batch end, so
/// the episode count in the name need not be a multiple of 250).
/// A finished checkpoint exists (not only the temporary file of one being written).
fn has_checkpoint(run: &Path) -> bool {
    std::fs::read_dir(run.join("checkpoints")).is_ok_and(|d| {
        d.flatten().any(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            name.starts_with("ckpt-") && name.ends_with(".bin")
        })
    })
}

/// A run long enough to be interfered with: a few seconds.
fn start_long_run(run: &Path, extra: &[&str]) -> std::process::Child {
    let mut cmd = Command::new(binary("intentions"));
    cmd.args([
        "train",
        "--run-dir",
        run.to_str().unwrap(),
        "--episodes",
        "3000",
        "--save-every",
        "250",
    ])
    .args([
        "--min-replay",
        "400",
        "--batch-size",
        "256",
        "--hidden",
        "64",
        "--quiet",
    ])
    .args(extra)
    .stdout(Stdio::null())
    .stderr(Stdio::piped());
    cmd.spawn().unwrap()
}

#[test]
fn an_actor_killed_mid_run_is_replaced_and_the_run_finishes() {
    let tmp = TempDir::new("kill-actor");
    let run = tmp.path.join("run");
    let launch = start_long_run(&run, &["--actors", "2"]);
    assert!(
        wait_for(Duration::from_secs(30), || has_checkpoint(&run)),
        "no checkpoint appeared"
    );
    let victim = child_pid(&run, "actor-1").expect("actor-1 is listed");
    send_signal(victim, "KILL");
    let out = launch.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("actor 1 exited") && err.contains("respawned"),
        "{err}"
    );
    assert!(run.join("checkpoints/ckpt-000003000.bin").is_file());
    assert_no_leftovers(&run);
}

#[test]
fn a_killed_learner_ends_the_run_without_hanging_actors_and_resume_finishes_it() {
    let tmp = TempDir::new("kill-learner");
    let run = tmp.path.join("run");
    let launch = start_long_run(&run, &["--actors", "2"]);
    assert!(
        wait_for(Duration::from_secs(30), || has_checkpoint(&run)),
        "no checkpoint appeared"
    );
    let actors: Vec<u32> = (0..2)
        .filter_map(|i| child_pid(&run, &format!("actor-{i}")))
        .collect();
    send_signal(child_pid(&run, "learner").unwrap(), "KILL");
    let out = launch.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("learner exited") && err.contains("--resume"),
        "{err}"
    );
    assert!(
        actors.iter().all(|&pid| !alive(pid)),
        "an actor outlived the run"
    );
    assert_no_leftovers(&run);
    // --resume continues from the last checkpoint to the end
    let out = intentions(&["train", "--resume", run.to_str().unwrap(), "--quiet"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(run.join("checkpoints/ckpt-000003000.bin").is_file());
    assert_no_leftovers(&run);
}

#[test]
fn sigterm_to_launch_stops_every_process_with_a_final_checkpoint_and_exit_143() {
    let tmp = TempDir::new("sigterm");
    let run = tmp.path.join("run");
    let launch = start_long_run(&run, &["--actors", "2"]);
    assert!(
        wait_for(Duration::from_secs(30), || has_checkpoint(&run)),
        "no checkpoint appeared"
    );
    let children: Vec<u32> = ["learner", "evaluator", "actor-0", "actor-1"]
        .iter()
        .filter_map(|n| child_pid(&run, n))
        .collect();
    send_signal(launch.id(), "TERM");
    let out = launch.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(143),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(children.iter().all(|&pid| !alive(pid)));
    // the final checkpoint is the state at the stop: training had not reached its end
    let newest = common_newest(&run);
    assert!(
        newest > 0 && newest < 3000,
        "newest checkpoint after {newest} episodes"
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("interrupted"));
    assert_no_leftovers(&run);
}

#[test]
fn each_process_binary_describes_itself() {
    for name in ["learner", "actor", "evaluator"] {
        let out = Command::new(binary(name)).arg("--help").output().unwrap();
        assert!(out.status.success(), "{name} --help");
        assert!(String::from_utf8_lossy(&out.stdout).contains("--run-dir"));
    }
}

/// Episodes of the newest checkpoint of a run.
fn common_newest(run: &Path) -> u64 {
    std::fs::read_dir(run.join("checkpoints"))
        .unwrap()
        .filter_map(|e| {
            let name = e.ok()?.file_name().to_string_lossy().into_owned();
            name.strip_prefix("ckpt-")?
                .strip_suffix(".bin")?
                .parse()
                .ok()
        })
        .max()
        .unwrap_or(0)
}
