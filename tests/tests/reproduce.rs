//! End-to-end tests of `intentions reproduce`: each grid cell is trained by the learner, actor and
//! evaluator processes, the evaluator writes the final evaluation, probes and readouts (also during
//! training), a second invocation reuses finished runs, and an interrupt with queued runs ends promptly.

use std::path::Path;
use std::time::{Duration, Instant};

use tests::{TempDir, binary, send_signal, stderr, wait_for};

/// A tiny grid: small networks, short runs, few evaluation episodes.
fn tiny_grid(
    out: &Path,
    seeds: &str,
    episodes: &str,
    jobs: &str,
    probe_every: &str,
) -> Vec<String> {
    [
        "reproduce",
        "--out",
        out.to_str().unwrap(),
        "--schemes",
        "vanilla",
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
        "--jobs",
        jobs,
        "--min-replay",
        "400",
        "--batch-size",
        "64",
        "--hidden",
        "16",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

#[test]
fn the_grid_is_trained_by_the_processes_and_its_evaluator_writes_every_file() {
    let tmp = TempDir::new("reproduce-grid");
    let out = tmp.path.join("grid");
    let args = tiny_grid(&out, "2", "2000", "2", "1000");
    let run = std::process::Command::new(binary("intentions"))
        .args(&args)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", stderr(&run));
    for seed in [1, 2] {
        let dir = out.join(format!("runs/vanilla-{seed}"));
        let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
        assert!(config.contains("transport = \"iceoryx2\""), "{config}");
        assert!(config.contains("lockstep = true"), "{config}");
        assert!(config.contains("cores = ["), "{config}");
        let final_eval: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("eval-final.json")).unwrap()).unwrap();
        assert_eq!(final_eval["episodes"], 40);
        assert_eq!(final_eval["sheldon"].as_array().unwrap().len(), 3);
        assert!(dir.join("readout.npz").is_file());
        assert!(dir.join("figures/readout.png").is_file());
        assert!(dir.join("figures/sheldon.png").is_file());
        assert!(dir.join("figures/readout-training.png").is_file());
        // evaluations at every checkpoint mark (1000, 2000), probes + readouts at each probe mark
        let eval_csv = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
        let marks: Vec<&str> = eval_csv
            .lines()
            .skip(1)
            .map(|l| l.split(',').next().unwrap())
            .collect();
        assert_eq!(marks, ["1000", "2000"]);
        let readout_csv = std::fs::read_to_string(dir.join("readout.csv")).unwrap();
        assert!(readout_csv.starts_with("episodes,reader,target,feature,t,"));
        for row in readout_csv.lines().skip(1) {
            let cols: Vec<&str> = row.split(',').collect();
            assert!(["1000", "2000"].contains(&cols[0]), "{row}");
            assert!(["0", "12", "24"].contains(&cols[4]), "{row}");
        }
        let times: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("evaluator.json")).unwrap()).unwrap();
        assert_eq!(times["idle_priority"], true, "one core per run");
        let summary: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
        assert_eq!(summary["transport"], "iceoryx2");
        // probes are deleted after the readout unless --keep-probes
        assert!(!dir.join("probes.npz").exists());
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("vanilla"), "{report}");
    // A second invocation reuses the finished runs: no run is trained again.
    let before = std::fs::metadata(out.join("runs/vanilla-1/eval-final.json"))
        .unwrap()
        .modified()
        .unwrap();
    let again = std::process::Command::new(binary("intentions"))
        .args(&args)
        .output()
        .unwrap();
    assert!(again.status.success(), "{}", stderr(&again));
    let after = std::fs::metadata(out.join("runs/vanilla-1/eval-final.json"))
        .unwrap()
        .modified()
        .unwrap();
    assert_eq!(before, after);
}

#[test]
fn an_interrupt_with_queued_runs_ends_reproduce_promptly_after_the_running_one_saved() {
    let tmp = TempDir::new("reproduce-interrupt");
    let out = tmp.path.join("grid");
    // one job, three runs long enough to be interrupted in the first
    let args = tiny_grid(&out, "3", "50000", "1", "0");
    // (no probes during training: the run is interrupted long before its end)
    let mut child = std::process::Command::new(binary("intentions"))
        .args(&args)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let first = out.join("runs/vanilla-1/checkpoints");
    let checkpoint_written = wait_for(Duration::from_secs(120), || {
        std::fs::read_dir(&first).is_ok_and(|d| {
            d.filter_map(Result::ok)
                .any(|e| e.file_name().to_string_lossy().ends_with(".bin"))
        })
    });
    assert!(checkpoint_written, "the first run never checkpointed");
    let sent = Instant::now();
    send_signal(child.id(), "INT");
    let exited = wait_for(Duration::from_secs(30), || {
        child.try_wait().ok().flatten().is_some()
    });
    assert!(exited, "reproduce did not exit after SIGINT");
    let status = child.wait().unwrap();
    let took = sent.elapsed();
    assert_eq!(status.code(), Some(130), "exit status {status}");
    assert!(took < Duration::from_secs(20), "took {took:?}");
    // The queued runs were not started; the interrupted one left a checkpoint to resume from.
    assert!(!out.join("runs/vanilla-2").exists());
    assert!(!out.join("runs/vanilla-3").exists());
    assert!(first.read_dir().unwrap().count() > 0);
}
