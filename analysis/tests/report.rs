//! The reports of the reproductions (`results/paper-60k`, `results/paper`) are rebuilt byte for byte
//! from their run summaries: what `intentions reproduce` does when every run is finished.

use std::path::{Path, PathBuf};

use analysis::report::{ReportMeta, RunSummary, write_report};

#[test]
fn the_delivered_report_and_summary_csv_are_rebuilt_byte_for_byte_from_the_run_summaries() {
    rebuilds_byte_for_byte("results/paper-60k");
}

#[test]
fn the_100_000_episode_report_and_summary_csv_are_rebuilt_byte_for_byte_from_the_run_summaries() {
    rebuilds_byte_for_byte("results/paper");
}

/// Writes the report of the runs in `folder` and compares it and summary.csv with the committed ones.
fn rebuilds_byte_for_byte(folder: &str) {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let paper = repo.join(folder);
    let mut runs: Vec<RunSummary> = std::fs::read_dir(paper.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().path().join("summary.json"))
        .filter(|p| p.is_file())
        .map(|p| {
            let mut run: RunSummary =
                serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
            run.run_dir = repo.join(&run.run_dir);
            run
        })
        .collect();
    assert_eq!(runs.len(), 20, "4 schemes × 5 seeds");
    // the order reproduce finishes them in does not matter to the report, but summary.csv keeps it
    let order = read(&paper.join("summary.csv"));
    let position = |r: &RunSummary| {
        order
            .lines()
            .position(|l| l.starts_with(&format!("{},{},", r.scheme, r.seed)))
            .expect("every run is in summary.csv")
    };
    runs.sort_by_key(position);
    let wall: f64 = read(&paper.join("wall_seconds")).trim().parse().unwrap();
    let meta = ReportMeta {
        command: "intentions reproduce --out results/paper".into(),
        wall_seconds: wall,
        eval_episodes: 4000,
    };
    let tag = folder.replace('/', "-");
    let out = std::env::temp_dir().join(format!("intentions-report-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&out).unwrap();
    let report = write_report(&out, &runs, &meta).unwrap();
    assert!(
        read(&report) == read(&paper.join("report.md")),
        "report.md differs: diff {} {}",
        report.display(),
        paper.join("report.md").display()
    );
    assert_eq!(read(&out.join("summary.csv")), order);
    let _ = std::fs::remove_dir_all(&out);
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}
