//! The README's promises, checked: its results table agrees with the committed grid
//! (`results/paper/summary.csv` and `results/paper/report.md`), and its quickstart runs as written.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use tests::{TempDir, binary, stderr, stdout};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the tests crate lies in the workspace")
        .to_path_buf()
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The lines of `text` between `<!-- NAME:begin -->` and `<!-- NAME:end -->`.
fn block<'a>(text: &'a str, name: &str) -> Vec<&'a str> {
    let begin = format!("<!-- {name}:begin -->");
    let end = format!("<!-- {name}:end -->");
    let lines: Vec<&str> = text.lines().collect();
    let from = lines.iter().position(|l| l.trim() == begin);
    let to = lines.iter().position(|l| l.trim() == end);
    match (from, to) {
        (Some(a), Some(b)) if a < b => lines[a + 1..b].to_vec(),
        _ => panic!("README.md has no {begin} … {end} block"),
    }
}

/// The cells of a Markdown table row, trimmed.
fn cells(row: &str) -> Vec<String> {
    row.trim()
        .trim_matches('|')
        .split('|')
        .map(|c| c.trim().to_owned())
        .collect()
}

/// Mean and sample standard deviation.
fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

/// Per scheme, per column of `summary.csv`, the values over seeds.
fn summary_columns() -> BTreeMap<String, BTreeMap<String, Vec<f64>>> {
    let text = read(&repo().join("results/paper/summary.csv"));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let mut out: BTreeMap<String, BTreeMap<String, Vec<f64>>> = BTreeMap::new();
    for line in lines.filter(|l| !l.is_empty()) {
        let fields: Vec<&str> = line.split(',').collect();
        let scheme = out.entry(fields[0].to_owned()).or_default();
        for (name, value) in header.iter().zip(&fields).skip(2) {
            let v = value.parse().unwrap_or_else(|_| panic!("{name}: {value}"));
            scheme.entry((*name).to_owned()).or_default().push(v);
        }
    }
    out
}

/// The paper column and the p-value of a row of the report's coverage table, e.g.
/// `| vanilla | all covered, trained partners | … | 0.552 ± 0.098 | **matches** (p = 0.633) |`.
fn report_paper_and_p(report: &str, scheme: &str, quantity: &str) -> (String, String) {
    let row = report
        .lines()
        .map(cells)
        .find(|c| c.len() == 6 && c[0] == scheme && c[1] == quantity)
        .unwrap_or_else(|| panic!("report.md has no row {scheme} | {quantity}"));
    let p = row[5]
        .split("p = ")
        .nth(1)
        .and_then(|s| s.strip_suffix(')'))
        .unwrap_or_else(|| panic!("no p-value in {:?}", row[5]))
        .to_owned();
    (row[4].clone(), p)
}

#[test]
fn the_readme_results_table_is_the_committed_grid() {
    let readme = read(&repo().join("README.md"));
    let report = read(&repo().join("results/paper/report.md"));
    let summary = summary_columns();
    let rows: Vec<Vec<String>> = block(&readme, "results-table")
        .into_iter()
        .skip(2) // header and separator
        .map(cells)
        .collect();
    let schemes: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(schemes, ["vanilla", "shuffle", "shared", "ensemble"]);
    for row in &rows {
        let scheme = &summary[&row[0]];
        let (m, s) = mean_std(&scheme["all_covered"]);
        assert_eq!(
            row[1],
            format!("{m:.3} ± {s:.3}"),
            "{}: all covered",
            row[0]
        );
        let (paper, p) = report_paper_and_p(&report, &row[0], "all covered, trained partners");
        assert_eq!(
            (row[2].as_str(), row[3].as_str()),
            (paper.as_str(), p.as_str())
        );
        let (sheldon, _) = mean_std(&scheme["sheldon_mean"]);
        assert_eq!(row[4], format!("{sheldon:.3}"), "{}: two Sheldons", row[0]);
        let (paper, p) = report_paper_and_p(&report, &row[0], "all covered, two Sheldons (cells)");
        assert_eq!(
            (row[5].as_str(), row[6].as_str()),
            (paper.as_str(), p.as_str())
        );
        let (h1, _) = mean_std(&scheme["readout_others_h1"]);
        let (obs, _) = mean_std(&scheme["readout_others_obs"]);
        assert_eq!(row[7], format!("{h1:.3} / {obs:.3}"), "{}: readout", row[0]);
    }
}

/// The quickstart's commands, as the README writes them (each starts with the built binary's
/// path relative to the repository).
fn quickstart_commands() -> Vec<Vec<String>> {
    let readme = read(&repo().join("README.md"));
    block(&readme, "quickstart")
        .into_iter()
        .filter(|l| !l.starts_with("```") && !l.trim().is_empty())
        .map(|l| l.split_whitespace().map(str::to_owned).collect())
        .collect()
}

#[test]
fn the_readme_quickstart_runs_as_written() {
    let commands = quickstart_commands();
    assert_eq!(commands.len(), 3, "train, evaluate, view");
    let dir = TempDir::new("quickstart");
    let mut outputs = Vec::new();
    for words in &commands {
        assert_eq!(words[0], "target/release/intentions", "{words:?}");
        let out = Command::new(binary("intentions"))
            .args(&words[1..])
            .current_dir(&dir.path)
            .output()
            .expect("intentions runs");
        assert!(out.status.success(), "{words:?}:\n{}", stderr(&out));
        outputs.push(format!("{}{}", stdout(&out), stderr(&out)));
    }
    let run = dir.path.join("runs/quickstart");
    for file in ["eval-final.json", "probes.npz", "readout.npz", "view.html"] {
        assert!(run.join(file).is_file(), "the quickstart wrote no {file}");
    }
    assert!(
        outputs[0].contains("runs/quickstart: 4000 episodes, 100000 steps"),
        "{}",
        outputs[0]
    );
    // The README says the agents approach the landmarks: untrained, the distance is about 0.65.
    let distance: f64 = outputs[1]
        .lines()
        .find_map(|l| l.strip_prefix("mean min distance"))
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or_else(|| panic!("no mean distance in:\n{}", outputs[1]));
    assert!(
        distance < 0.55,
        "mean min distance {distance} after 4000 episodes"
    );
}
