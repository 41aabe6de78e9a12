//! End-to-end: `intentions evaluate` with --sheldon, --probe and --readout on a tiny trained run.

use std::path::Path;

use serde_json::Value;
use tests::{TempDir, assert_clean_failure, intentions, small_run_ok, stderr, stdout};

/// A tiny run: 40 episodes, 16 hidden units.
fn tiny_run(dir: &Path) {
    small_run_ok(dir, &[]);
}

#[test]
fn sheldon_probe_and_readout_write_their_files_and_json_keys() {
    let tmp = TempDir::new("eval-all");
    let run = tmp.path.join("run");
    tiny_run(&run);
    let out = intentions(&[
        "evaluate",
        run.to_str().unwrap(),
        "--episodes",
        "30",
        "--sheldon",
        "--probe",
        "--readout",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let json: Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(json["episodes"], 30);
    let sheldon = json["sheldon"].as_array().expect("a sheldon key");
    assert_eq!(sheldon.len(), 3);
    for row in sheldon {
        let row = row.as_array().unwrap();
        assert_eq!(row.len(), 3);
        assert!(
            row.iter()
                .all(|v| (0.0..=1.0).contains(&v.as_f64().unwrap()))
        );
    }
    for file in [
        "probes.npz",
        "readout.npz",
        "figures/readout.png",
        "figures/sheldon.png",
    ] {
        assert!(run.join(file).is_file(), "{file} missing");
    }
    assert!(json["readout"]["seconds"].as_f64().is_some());
    assert!(json["probes"].as_str().unwrap().ends_with("probes.npz"));

    // a probes file read out into another folder
    let other = tmp.path.join("other");
    let probes = run.join("probes.npz");
    let out = intentions(&[
        "evaluate",
        probes.to_str().unwrap(),
        "--readout",
        "--out",
        other.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stdout(&out).contains("Readout"));
    assert!(other.join("readout.npz").is_file() && other.join("figures/readout.png").is_file());
    assert!(
        !other.join("probes.npz").exists(),
        "reading a probe file does not copy it"
    );
}

#[test]
fn the_readout_reuses_existing_probes_unless_probes_are_asked_for() {
    let tmp = TempDir::new("eval-reuse");
    let run = tmp.path.join("run");
    tiny_run(&run);
    let path = run.to_str().unwrap();
    assert!(
        intentions(&["evaluate", path, "--episodes", "20", "--probe"])
            .status
            .success()
    );
    let before = std::fs::read(run.join("probes.npz")).unwrap();
    // different episode count: a re-recording would change the file
    let out = intentions(&["evaluate", path, "--episodes", "10", "--readout"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(
        std::fs::read(run.join("probes.npz")).unwrap(),
        before,
        "probes.npz was rewritten"
    );
    assert!(
        !stderr(&out)
            .lines()
            .any(|l| l.starts_with("wrote") && l.ends_with("probes.npz"))
    );
}

#[test]
fn foreign_and_malformed_probe_files_get_clear_errors() {
    let tmp = TempDir::new("eval-bad");
    let foreign = tmp.path.join("foreign.npz");
    std::fs::write(&foreign, b"PK but not really a zip archive").unwrap();
    assert_clean_failure(
        &intentions(&["evaluate", foreign.to_str().unwrap(), "--readout"]),
        "foreign.npz",
    );
    assert_clean_failure(
        &intentions(&["evaluate", foreign.to_str().unwrap()]),
        "--readout",
    );
    let missing = tmp.path.join("nothing.npz");
    assert_clean_failure(
        &intentions(&["evaluate", missing.to_str().unwrap(), "--readout"]),
        "nothing.npz",
    );
    // a real probe file with one array removed: repack a readout.npz as if it were probes
    let run = tmp.path.join("run");
    tiny_run(&run);
    assert!(
        intentions(&[
            "evaluate",
            run.to_str().unwrap(),
            "--episodes",
            "10",
            "--probe",
            "--readout"
        ])
        .status
        .success()
    );
    let out = intentions(&[
        "evaluate",
        run.join("readout.npz").to_str().unwrap(),
        "--readout",
    ]);
    assert_clean_failure(&out, "readout.npz");
    assert_clean_failure(&out, "no array `obs`");
}

#[test]
fn the_intervention_writes_its_json_and_figure_and_bad_flags_are_refused() {
    let tmp = TempDir::new("eval-intervene");
    let run = tmp.path.join("run");
    tiny_run(&run);
    let out = intentions(&[
        "evaluate",
        run.to_str().unwrap(),
        "--episodes",
        "10",
        "--intervene",
        "--intervene-episodes",
        "8",
        "--intervene-fit-episodes",
        "80",
        "--intervene-onsets",
        "0,20",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let json: Value = serde_json::from_str(&stdout(&out)).unwrap();
    let path = json["intervention"]["path"]
        .as_str()
        .expect("an intervention key");
    let report: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    assert_eq!(report["onsets"], serde_json::json!([0, 20]));
    assert_eq!(report["cells"].as_array().unwrap().len(), 6 * 2);
    assert!(run.join("figures/intervene.png").is_file());

    let bad_onset = intentions(&[
        "evaluate",
        run.to_str().unwrap(),
        "--intervene",
        "--intervene-onsets",
        "25",
    ]);
    assert_clean_failure(&bad_onset, "--intervene-onsets: 25 is not a step");
    let bad_scale = intentions(&[
        "evaluate",
        run.to_str().unwrap(),
        "--intervene",
        "--intervene-scale=0",
    ]);
    assert_clean_failure(&bad_scale, "--intervene-scale must be a positive number");
}
