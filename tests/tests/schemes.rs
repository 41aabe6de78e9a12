//! End-to-end tests of the training schemes (docs/schemes.md): every scheme trains with both
//! transports, lockstep with one actor equals inproc, and evaluation runs on each scheme's checkpoint.

use std::path::Path;

use common::checkpoint::Checkpoint;
use tests::{TempDir, intentions, stderr};

/// Tiny networks and batches.
const TINY: &[&str] = &["--min-replay", "400", "--batch-size", "64", "--hidden", "16", "--quiet"];

fn train(run: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["train", "--run-dir", run.to_str().unwrap()];
    args.extend_from_slice(TINY);
    args.extend_from_slice(extra);
    intentions(&args)
}

fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

/// A hash of what a vanilla run computes: every trainer's networks and Adam moments, and the replay,
/// update-noise, environment and exploration streams. It leaves out what the schemes added to the
/// file (config fields, the scheme streams), so it is comparable across checkpoint formats.
fn vanilla_state_hash(checkpoint: &Checkpoint) -> u64 {
    let config = bincode::config::standard();
    let mut bytes = bincode::serde::encode_to_vec(&checkpoint.agents, config).unwrap();
    bytes.extend(bincode::serde::encode_to_vec(&checkpoint.rngs.replay, config).unwrap());
    bytes.extend(bincode::serde::encode_to_vec(&checkpoint.rngs.update_noise, config).unwrap());
    for r in &checkpoint.rngs.rollouts {
        bytes.extend(bincode::serde::encode_to_vec(&r.environment, config).unwrap());
        bytes.extend(bincode::serde::encode_to_vec(&r.exploration, config).unwrap());
    }
    bytes.extend(bincode::serde::encode_to_vec(checkpoint.progress, config).unwrap());
    fnv1a64(&bytes)
}

/// Generated from main at 91b4265 (before the schemes existed), with this very test.
const VANILLA_REFERENCE: [u64; 2] = [9931876187900421468, 8497940322094333979];

#[test]
fn vanilla_checkpoints_are_bit_identical_to_those_before_the_schemes() {
    let tmp = TempDir::new("vanilla-reference");
    let run = tmp.path.join("run");
    let out = train(&run, &["--transport", "inproc", "--episodes", "80", "--save-every", "40", "--seed", "7"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let hashes: Vec<u64> = ["ckpt-000000040.bin", "ckpt-000000080.bin"]
        .iter()
        .map(|c| vanilla_state_hash(&Checkpoint::load(&run.join("checkpoints").join(c)).unwrap()))
        .collect();
    eprintln!("vanilla state hashes: {hashes:?}");
    assert_eq!(hashes, VANILLA_REFERENCE);
}
