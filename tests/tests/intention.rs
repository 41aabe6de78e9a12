//! End-to-end tests of the intention objective (docs/schemes.md, "The intention objective"): a bad
//! weight is refused naming the flag, and a run with it evaluates like any other.

use common::checkpoint::Checkpoint;
use tests::{TempDir, assert_clean_failure, intentions, small_run, stderr};

#[test]
fn a_bad_intention_weight_is_refused_naming_the_flag_before_anything_is_written() {
    let tmp = TempDir::new("intention-bad");
    for bad in ["-0.5", "inf", "NaN"] {
        let run = tmp.path.join("run");
        let out = small_run(&run, &["--transport", "inproc", "--intention-weight", bad]);
        assert_clean_failure(&out, "--intention-weight");
        assert!(!run.exists(), "{bad}: a run directory was written");
    }
}

#[test]
fn an_intention_run_saves_a_trained_head_per_trainer_and_evaluates_with_probes() {
    let tmp = TempDir::new("intention-run");
    let run = tmp.path.join("run");
    let out = small_run(
        &run,
        &[
            "--transport",
            "inproc",
            "--scheme",
            "shared",
            "--shared-updates",
            "all",
            "--intention-weight",
            "2",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let checkpoint = Checkpoint::load(&run.join("checkpoints/ckpt-000000040.bin")).unwrap();
    assert_eq!(checkpoint.config.intention.map(|i| i.weight), Some(2.0));
    let heads: Vec<&[f32]> = checkpoint
        .agents
        .iter()
        .map(|a| a.intention.as_ref().expect("a head").head.params())
        .collect();
    assert_eq!(heads.len(), 3);
    assert!(heads[0].iter().any(|&p| p != 0.0), "the head was trained");
    assert!(
        heads.iter().all(|h| *h == heads[0]),
        "shared-all: one set of networks, heads included"
    );
    let out = intentions(&[
        "evaluate",
        run.to_str().unwrap(),
        "--episodes",
        "12",
        "--sheldon",
        "--probe",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["episodes"], 12);
}
