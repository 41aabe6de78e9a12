//! End-to-end: the `intentions` binary on fixtures, bad input, and tiny training runs.

use serde_json::Value;
use tests::{TempDir, assert_clean_failure, fixture_dir, intentions, small_run, stderr, stdout};

fn max_abs_diff(a: &Value, b: &Value) -> f64 {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => (x.as_f64().unwrap() - y.as_f64().unwrap()).abs(),
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len());
            x.iter()
                .zip(y)
                .map(|(x, y)| max_abs_diff(x, y))
                .fold(0.0, f64::max)
        }
        (Value::Object(x), Value::Object(y)) => {
            assert_eq!(x.keys().collect::<Vec<_>>(), y.keys().collect::<Vec<_>>());
            x.iter()
                .map(|(k, v)| max_abs_diff(v, &y[k]))
                .fold(0.0, f64::max)
        }
        _ => panic!("different JSON kinds"),
    }
}

#[test]
fn replay_prints_the_fixture_trajectory_to_1e9() {
    let dir = fixture_dir();
    for n in ["000", "007", "015"] {
        let out = intentions(&[
            "replay",
            dir.join(format!("scenario_{n}.json")).to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", stderr(&out));
        let actual: Value = serde_json::from_str(&stdout(&out)).unwrap();
        let expected: Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join(format!("expected_{n}.json"))).unwrap(),
        )
        .unwrap();
        assert!(max_abs_diff(&expected, &actual) <= 1e-9);
    }
}

#[test]
fn a_malformed_scenario_is_refused_naming_the_file_and_field() {
    let tmp = TempDir::new("bad-scenario");
    let path = tmp.path.join("s.json");
    std::fs::write(
        &path,
        r#"{"agents": [[0,0],[1,1]], "landmarks": [[0,1]], "actions": [[[0,0,0,0,0],[1,2,3]]]}"#,
    )
    .unwrap();
    let out = intentions(&["replay", path.to_str().unwrap()]);
    assert_clean_failure(&out, "actions[0][1]: expected 5 numbers, found 3");
    assert_clean_failure(&out, "s.json");
    std::fs::write(&path, "{not json").unwrap();
    assert_clean_failure(
        &intentions(&["replay", path.to_str().unwrap()]),
        "not valid JSON",
    );
    assert_clean_failure(
        &intentions(&["replay", "/no/such/file.json"]),
        "/no/such/file.json",
    );
}

/// A tiny inproc run: 40 episodes, updates from 400 transitions on, batch 64.
fn tiny_run(dir: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["--transport", "inproc"];
    args.extend_from_slice(extra);
    small_run(dir, &args)
}

#[test]
fn a_tiny_run_writes_config_metrics_and_checkpoints_and_evaluates_as_json() {
    let tmp = TempDir::new("tiny");
    let run = tmp.path.join("run");
    let out = tiny_run(&run, &[]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(run.join("config.toml").is_file());
    for ckpt in ["ckpt-000000020.bin", "ckpt-000000040.bin"] {
        assert!(
            run.join("checkpoints").join(ckpt).is_file(),
            "{ckpt} missing"
        );
    }
    let metrics = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    let lines: Vec<&str> = metrics.lines().collect();
    assert_eq!(lines.len(), 3, "{metrics}");
    assert!(lines[0].starts_with("episodes,steps,update_rounds"));
    assert!(lines[2].starts_with("40,1000,"), "{}", lines[2]);

    let out = intentions(&[
        "evaluate",
        run.to_str().unwrap(),
        "--episodes",
        "50",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let report: Value = serde_json::from_str(&stdout(&out)).unwrap();
    for key in [
        "all_covered",
        "collisions_per_episode",
        "mean_min_dist",
        "exactly_one",
        "exactly_one_episodes",
        "episodes",
    ] {
        assert!(report.get(key).is_some(), "missing key {key}: {report}");
    }
    assert_eq!(report["episodes"], 50);
    assert_eq!(report["exactly_one"].as_array().unwrap().len(), 3);
}

#[test]
fn the_same_seed_gives_bit_identical_checkpoints() {
    let tmp = TempDir::new("seed");
    let (a, b) = (tmp.path.join("a"), tmp.path.join("b"));
    assert!(tiny_run(&a, &["--seed", "7"]).status.success());
    assert!(tiny_run(&b, &["--seed", "7"]).status.success());
    let ckpt =
        |d: &std::path::Path| std::fs::read(d.join("checkpoints/ckpt-000000040.bin")).unwrap();
    assert_eq!(ckpt(&a), ckpt(&b));
    let c = tmp.path.join("c");
    assert!(tiny_run(&c, &["--seed", "8"]).status.success());
    assert_ne!(ckpt(&a), ckpt(&c));
}

#[test]
fn an_existing_run_directory_is_kept_unless_forced() {
    let tmp = TempDir::new("force");
    let run = tmp.path.join("run");
    std::fs::create_dir_all(&run).unwrap();
    std::fs::write(run.join("precious.txt"), "keep me").unwrap();
    assert_clean_failure(&tiny_run(&run, &[]), "--force");
    assert_eq!(
        std::fs::read_to_string(run.join("precious.txt")).unwrap(),
        "keep me"
    );
    let out = tiny_run(&run, &["--force"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(!run.join("precious.txt").exists());
}

#[test]
fn bad_flags_and_bad_checkpoints_get_clear_errors() {
    let tmp = TempDir::new("bad");
    assert_clean_failure(
        &tiny_run(&tmp.path.join("r"), &["--agents", "0"]),
        "env.n_agents",
    );
    assert!(
        !tmp.path.join("r").exists(),
        "an invalid run must not create its directory"
    );
    let bogus = tmp.path.join("bogus.bin");
    std::fs::write(&bogus, b"definitely not a checkpoint").unwrap();
    assert_clean_failure(
        &intentions(&["evaluate", bogus.to_str().unwrap()]),
        "bogus.bin",
    );
    assert_clean_failure(
        &intentions(&["evaluate", tmp.path.to_str().unwrap()]),
        "no checkpoint",
    );
    // a truncated real checkpoint
    let run = tmp.path.join("run");
    assert!(tiny_run(&run, &[]).status.success());
    let ckpt = run.join("checkpoints/ckpt-000000040.bin");
    let bytes = std::fs::read(&ckpt).unwrap();
    let cut = tmp.path.join("cut.bin");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out = intentions(&["evaluate", cut.to_str().unwrap()]);
    assert_clean_failure(&out, "cut.bin");
    assert_clean_failure(&out, "truncated");
}
