//! End-to-end: the Python package `intentions` (python/, docs/python.md) passes its pytest suite.
//!
//! `python/setup-venv.sh` makes `.venv-python/` and installs the package from `./python` with maturin
//! (its crate compiled into `target/python`, so the nested cargo does not wait for the build
//! directory this `cargo test` holds), then pytest runs `python/tests` against the `intentions`
//! binary of this build. Any pytest failure fails this test, with pytest's output.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use tests::binary;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ sits in the repository")
        .to_owned()
}

fn show(what: &str, out: &Output) -> String {
    format!(
        "{what} exited with {}\n--- stdout\n{}\n--- stderr\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

#[test]
fn the_python_package_builds_installs_and_passes_its_pytest_suite() {
    let repo = repo();
    let setup = Command::new("bash")
        .arg(repo.join("python/setup-venv.sh"))
        .current_dir(&repo)
        .output()
        .expect("bash runs");
    assert!(
        setup.status.success(),
        "{}",
        show("python/setup-venv.sh", &setup)
    );
    let pytest = Command::new(repo.join(".venv-python/bin/python"))
        .args([
            "-m",
            "pytest",
            "python/tests",
            "-q",
            "-p",
            "no:cacheprovider",
        ])
        .current_dir(&repo)
        .env("INTENTIONS_BIN", binary("intentions"))
        .output()
        .expect("the venv's python runs");
    let report = show("pytest python/tests", &pytest);
    println!("{report}");
    assert!(pytest.status.success(), "{report}");
    let stdout = String::from_utf8_lossy(&pytest.stdout);
    assert!(
        stdout.contains(" passed") && !stdout.contains(" failed"),
        "{report}"
    );
}
