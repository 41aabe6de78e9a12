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
