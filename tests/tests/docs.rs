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
