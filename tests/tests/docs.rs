//! The repository's Markdown (README.md, CHANGELOG.md, docs/, the results folders) describes the
//! software as it is: no words narrating how the work went, and every file path it names exists.

use std::path::{Path, PathBuf};

use tests::TempDir;
use tests::markdown::{missing_paths_in, narrative_in};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn report(what: &str, found: &[String]) -> String {
    format!("{} {what}:\n{}", found.len(), found.join("\n"))
}

#[test]
fn no_document_narrates_how_the_work_went() {
    let found = narrative_in(&repo());
    assert!(found.is_empty(), "{}", report("narrative phrases", &found));
}

#[test]
fn every_file_path_a_document_names_exists() {
    let found = missing_paths_in(&repo());
    assert!(
        found.is_empty(),
        "{}",
        report("paths that do not exist", &found)
    );
}

fn plant(root: &Path, file: &str, text: &str) {
    let path = root.join(file);
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, text).unwrap();
}

#[test]
fn both_checks_fail_on_a_planted_file_and_pass_on_a_clean_one() {
    let dir = TempDir::new("docs-planted");
    std::fs::create_dir_all(dir.path.join("common/src")).unwrap();
    plant(&dir.path, "common/src/env.rs", "");
    plant(
        &dir.path,
        "docs/clean.md",
        "The environment: `common/src/env.rs`, [a](../README.md).\n",
    );
    plant(&dir.path, "README.md", "See [the docs](docs/clean.md).\n");
    assert_eq!(narrative_in(&dir.path), Vec::<String>::new());
    assert_eq!(missing_paths_in(&dir.path), Vec::<String>::new());

    plant(
        &dir.path,
        "results/x/README.md",
        "Made tonight on this machine in /work/runs/x, see common/src/gone.rs and [b](../../docs/gone.md).\n",
    );
    assert_eq!(
        narrative_in(&dir.path),
        vec![
            "results/x/README.md:1: \"tonight\"".to_string(),
            "results/x/README.md:1: \"this machine\"".to_string(),
        ]
    );
    assert_eq!(
        missing_paths_in(&dir.path),
        vec![
            "results/x/README.md:1: ../../docs/gone.md (no such file or folder)".to_string(),
            "results/x/README.md:1: /work/runs/x (a path of the machine the file was made on)"
                .to_string(),
            "results/x/README.md:1: common/src/gone.rs (no such file or folder)".to_string(),
        ]
    );
}

/// Runs `put_block(doc, "compare", kind, [line])` of bench/perf_doc.py.
fn put_block(doc: &Path, kind: &str, line: &str) {
    let script = "import sys; sys.path.insert(0, sys.argv[1]); from perf_doc import put_block; \
                  put_block(sys.argv[2], 'compare', sys.argv[3], [sys.argv[4]])";
    let out = std::process::Command::new("python3")
        .args(["-c", script])
        .arg(repo().join("bench"))
        .arg(doc)
        .args([kind, line])
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A benchmark script writes its table into the block of docs/performance.md that belongs to its
/// kind of CPU (bench/perf_doc.py): a new kind gets a block of its own after the others, and a
/// rerun on a kind already there replaces only that kind's block.
#[test]
fn a_benchmark_rewrites_only_the_block_of_its_own_kind_of_cpu() {
    let dir = TempDir::new("perf-doc");
    let doc = dir.path.join("performance.md");
    let block = |kind: &str, line: &str| {
        format!("<!-- compare:begin {kind} -->\n### {kind}\n\n{line}\n<!-- compare:end {kind} -->")
    };
    let (zen3, zen5) = (
        "AMD EPYC, family 25 model 1, avx2 fma",
        "AMD EPYC, family 26 model 2, avx512f avx2 fma",
    );
    let page = |blocks: &[String]| format!("# Performance\n\n{}\n\n## Next\n", blocks.join("\n\n"));
    std::fs::write(&doc, page(&[block(zen3, "old")])).unwrap();

    put_block(&doc, zen5, "first");
    let both = page(&[block(zen3, "old"), block(zen5, "first")]);
    assert_eq!(std::fs::read_to_string(&doc).unwrap(), both);

    put_block(&doc, zen3, "new");
    let replaced = page(&[block(zen3, "new"), block(zen5, "first")]);
    assert_eq!(std::fs::read_to_string(&doc).unwrap(), replaced);
}

/// Every `<!-- NAME:begin KIND -->` of docs/performance.md is closed by its own
/// `<!-- NAME:end KIND -->` before the next block begins, so the scripts find what they replace.
#[test]
fn every_block_of_the_performance_page_is_closed_by_its_own_end() {
    let text = std::fs::read_to_string(repo().join("docs/performance.md")).unwrap();
    let markers: Vec<&str> = text
        .lines()
        .filter(|l| l.starts_with("<!-- ") && (l.contains(":begin") || l.contains(":end")))
        .collect();
    assert!(!markers.is_empty(), "docs/performance.md has no blocks");
    for pair in markers.chunks(2) {
        let [begin, end] = pair else {
            panic!("{pair:?} is not closed");
        };
        assert_eq!(
            end.replacen(":end", ":begin", 1),
            *begin,
            "{begin} is closed by {end}"
        );
    }
}
