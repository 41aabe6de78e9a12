//! The `learner` binary parses its flags (and `cargo test --workspace` builds it for the end-to-end tests).
#[test]
fn the_learner_binary_has_a_help() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_learner"))
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success());
}
