//! The workspace's structure as docs/architecture.md draws it: which crate may depend on which, and
//! that the test helpers and the fuzzer stay out of the binaries a user builds.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn cargo(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO"))
        .args(args)
        .args(["--offline", "--locked"])
        .current_dir(workspace())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "cargo {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// Every workspace crate and its workspace dependencies of `kind` ("normal" or "dev").
fn workspace_deps(kind: &str) -> BTreeMap<String, Vec<String>> {
    let meta: serde_json::Value =
        serde_json::from_str(&cargo(&["metadata", "--format-version", "1", "--no-deps"])).unwrap();
    let packages = meta["packages"].as_array().unwrap();
    let ours: Vec<&str> = packages
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    packages
        .iter()
        .map(|p| {
            let deps = p["dependencies"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|d| d["kind"].as_str().unwrap_or("normal") == kind)
                .map(|d| d["name"].as_str().unwrap().to_owned())
                .filter(|d| ours.contains(&d.as_str()))
                .collect();
            (p["name"].as_str().unwrap().to_owned(), deps)
        })
        .collect()
}

#[test]
fn no_process_crate_depends_on_another_and_the_layers_point_down() {
    let deps = workspace_deps("normal");
    let may = |krate: &str, allowed: &[&str]| {
        let theirs = &deps[krate];
        let extra: Vec<&String> = theirs
            .iter()
            .filter(|d| !allowed.contains(&d.as_str()))
            .collect();
        assert!(
            extra.is_empty(),
            "{krate} depends on {extra:?} (it may use {allowed:?})"
        );
    };
    may("rng", &[]);
    may("mpe", &["rng"]);
    may("nn", &["rng"]);
    may("common", &["mpe", "nn", "rng"]);
    may("ipc", &["common"]);
    may("analysis", &["common", "mpe", "nn", "rng"]);
    for process in ["actor", "learner"] {
        may(process, &["common", "ipc", "mpe", "nn", "rng"]);
    }
    may(
        "evaluator",
        &["common", "ipc", "mpe", "nn", "rng", "analysis"],
    );
    assert_eq!(
        deps.len(),
        11,
        "the crates of docs/architecture.md: {deps:?}"
    );
}

#[test]
fn the_fuzzer_and_the_test_helpers_are_only_in_test_builds() {
    let tree = |edges: &str| {
        cargo(&[
            "tree", "-p", "launch", "-e", edges, "-i", "common", "--prefix", "none",
        ])
    };
    let release = tree("normal,features");
    assert!(
        !release.contains("common feature \"testing\""),
        "a user's build of intentions enables common's testing feature:\n{release}"
    );
    // the same question about the test builds finds the feature: the check can see it
    let tests = cargo(&[
        "tree",
        "-p",
        "actor",
        "-e",
        "normal,dev,features",
        "-i",
        "common",
        "--prefix",
        "none",
    ]);
    assert!(tests.contains("common feature \"testing\""), "{tests}");
}
