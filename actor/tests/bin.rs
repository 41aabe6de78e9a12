//! The `actor` binary parses its flags (and `cargo test --workspace` builds it for the end-to-end tests).
#[test]
fn the_actor_binary_has_a_help() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_actor"))
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success());
}
