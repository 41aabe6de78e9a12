//! Helpers for the end-to-end tests in `tests/tests/`: where the real binaries are, temporary run
//! directories, and running a command to completion.
//!
//! The binaries are those `cargo test --workspace` builds next to the test executables (the `launch`
//! package has an integration test of its own, so Cargo builds `intentions` before any test runs).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The path of a workspace binary built by the same `cargo test` invocation.
pub fn binary(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("the test executable has a path");
    // target/<profile>/deps/<test-exe> → target/<profile>/<name>
    let dir = exe.parent().and_then(Path::parent).expect("tests run from target/<profile>/deps");
    let path = dir.join(name);
    assert!(path.is_file(), "{} not built: run the tests with `cargo test --workspace`", path.display());
    path
}

/// The repository's shared/ folder (beside the repository).
pub fn shared_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared")
}

/// A fresh, empty temporary directory, removed when dropped.
#[derive(Debug)]
pub struct TempDir {
    pub path: PathBuf,
}

impl TempDir {
    pub fn new(tag: &str) -> Self {
        let path = std::env::temp_dir().join(format!("intentions-test-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&path);
        std::fs::create_dir_all(&path).expect("temp dir");
        Self { path }
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.path);
    }
}

/// Runs `intentions ARGS…` to completion.
pub fn intentions(args: &[&str]) -> Output {
    Command::new(binary("intentions")).args(args).output().expect("intentions runs")
}

/// Standard error as text.
pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Standard output as text.
pub fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}
