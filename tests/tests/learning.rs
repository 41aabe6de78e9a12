//! Learning must not break: a short run (4000 episodes, ~750 update rounds of the paper's settings)
//! must clearly beat the untrained policy's mean landmark distance (about 0.67, reference §4.3
//! reading).

use serde_json::Value;
use tests::{TempDir, intentions, stderr, stdout};

fn mean_min_dist(path: &str) -> f64 {
    let out = intentions(&["evaluate", path, "--episodes", "500", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let report: Value = serde_json::from_str(&stdout(&out)).unwrap();
    report["mean_min_dist"].as_f64().unwrap()
}

#[test]
fn a_short_vanilla_run_clearly_beats_the_untrained_policy() {
    let tmp = TempDir::new("learning");
    let run = tmp.path.join("run");
    let run_s = run.to_str().unwrap();
    let out = intentions(&[
        "train",
        "--transport",
        "inproc",
        "--episodes",
        "4000",
        "--save-every",
        "1000",
        "--quiet",
        "--run-dir",
        run_s,
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    // Before any update (1000 episodes < 25 600 transitions) the checkpoint is the initial policy.
    let untrained = mean_min_dist(run.join("checkpoints/ckpt-000001000.bin").to_str().unwrap());
    let trained = mean_min_dist(run_s);
    eprintln!("mean min distance: untrained {untrained:.3}, trained {trained:.3}");
    assert!(
        untrained > 0.55,
        "the untrained policy should be near random (~0.67), got {untrained}"
    );
    assert!(
        trained < 0.8 * untrained,
        "learning broke: trained {trained:.3} vs untrained {untrained:.3}"
    );
}
