//! The binary starts and describes itself. (Also makes `cargo test --workspace` build `intentions`,
//! and through the other crates' tests `learner`, `actor` and `evaluator`, before the end-to-end
//! tests of the `tests` crate run them.)

use std::process::Command;

#[test]
fn help_lists_every_subcommand() {
    let out = Command::new(env!("CARGO_BIN_EXE_intentions"))
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for sub in ["replay", "train", "evaluate", "bench"] {
        assert!(text.contains(sub), "--help does not mention {sub}:\n{text}");
    }
}

/// `bench peak --json` measures the fma ceiling with the instruction set the products use and reports
/// it as JSON (the figure compare.sh divides the round by).
#[test]
fn bench_peak_reports_the_fma_ceiling_as_json() {
    let out = Command::new(env!("CARGO_BIN_EXE_intentions"))
        .args(["bench", "peak", "--repeats", "1", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let peak = &report["peak"];
    let gflops = peak["gflops"].as_f64().unwrap();
    assert!(gflops.is_finite() && gflops > 0.0, "{report}");
    assert!(
        peak["gflops_median"].as_f64().unwrap() <= gflops,
        "{report}"
    );
    assert!(peak["chains"].as_u64().unwrap() >= 8, "{report}");
    assert!(
        ["avx512", "avx512-tiles", "avx2", "scalar"].contains(&peak["isa"].as_str().unwrap()),
        "{report}"
    );
    assert!(
        report.get("update").is_none() && report.get("env").is_none(),
        "{report}"
    );
}
