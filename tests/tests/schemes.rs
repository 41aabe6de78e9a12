//! End-to-end tests of the training schemes (docs/schemes.md): every scheme trains with both
//! transports, lockstep with one actor equals inproc, and evaluation runs on each scheme's checkpoint.

use common::checkpoint::Checkpoint;
use tests::{TempDir, intentions, stderr, train_tiny};

fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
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
    let out = train_tiny(
        &run,
        &[
            "--transport",
            "inproc",
            "--episodes",
            "80",
            "--save-every",
            "40",
            "--seed",
            "7",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let hashes: Vec<u64> = ["ckpt-000000040.bin", "ckpt-000000080.bin"]
        .iter()
        .map(|c| vanilla_state_hash(&Checkpoint::load(&run.join("checkpoints").join(c)).unwrap()))
        .collect();
    eprintln!("vanilla state hashes: {hashes:?}");
    assert_eq!(hashes, VANILLA_REFERENCE);
}

/// The scheme flags of every variant the tests train.
const VARIANTS: &[(&str, &[&str])] = &[
    ("shuffle", &["--scheme", "shuffle"]),
    (
        "shuffle-step-clean",
        &[
            "--scheme",
            "shuffle",
            "--shuffle-every",
            "step",
            "--shuffle-ordering",
            "clean",
        ],
    ),
    ("shared", &["--scheme", "shared"]),
    (
        "shared-all",
        &["--scheme", "shared", "--shared-updates", "all"],
    ),
    ("ensemble", &["--scheme", "ensemble"]),
    (
        "ensemble-step-k2",
        &[
            "--scheme",
            "ensemble",
            "--ensemble-every",
            "step",
            "--ensemble-size",
            "2",
        ],
    ),
    ("vanilla-intention", &["--intention-weight", "1"]),
    (
        "shuffle-intention",
        &["--scheme", "shuffle", "--intention-weight", "0.5"],
    ),
];

#[test]
fn every_scheme_trains_inproc_and_lockstep_with_one_actor_gives_the_same_checkpoints() {
    let tmp = TempDir::new("schemes-lockstep");
    let common = ["--episodes", "48", "--save-every", "24", "--seed", "13"];
    for (name, flags) in VARIANTS {
        let (a, b) = (
            tmp.path.join(format!("{name}-inproc")),
            tmp.path.join(format!("{name}-lockstep")),
        );
        let out = train_tiny(
            &a,
            &[&["--transport", "inproc"][..], &common, flags].concat(),
        );
        assert!(out.status.success(), "{name} inproc: {}", stderr(&out));
        let out = train_tiny(
            &b,
            &[
                &[
                    "--actors",
                    "1",
                    "--lockstep",
                    "--eval-episodes",
                    "10",
                    "--final-eval-episodes",
                    "20",
                ][..],
                &common,
                flags,
            ]
            .concat(),
        );
        assert!(out.status.success(), "{name} lockstep: {}", stderr(&out));
        for ckpt in ["ckpt-000000024.bin", "ckpt-000000048.bin"] {
            let x = std::fs::read(a.join("checkpoints").join(ckpt)).unwrap();
            let y = std::fs::read(b.join("checkpoints").join(ckpt)).unwrap();
            assert!(x == y, "{name}: {ckpt} differs between inproc and lockstep");
        }
        let c = Checkpoint::load(&a.join("checkpoints/ckpt-000000048.bin")).unwrap();
        let trainers = match *name {
            "shared" => 1,
            "ensemble" => 9,
            "ensemble-step-k2" => 6,
            _ => 3,
        };
        assert_eq!(c.agents.len(), trainers, "{name}");
        let heads = c.agents.iter().filter(|a| a.intention.is_some()).count();
        let with_heads = name.ends_with("-intention");
        assert_eq!(heads, if with_heads { trainers } else { 0 }, "{name}");
        assert!(c.progress.update_rounds > 0, "{name}: no update ran");
        assert!(
            b.join("eval-final.json").is_file(),
            "{name}: the evaluator ran on the final checkpoint"
        );
    }
}

/// (Short periodic evaluations: a 400-episode evaluation that overlaps the learner's exit can make the
/// evaluator report the learner gone, a race of the evaluator process that predates the schemes.)
#[test]
fn every_scheme_trains_with_two_free_running_actors() {
    let tmp = TempDir::new("schemes-distributed");
    for (name, flags) in [VARIANTS[0], VARIANTS[2], VARIANTS[4]] {
        let run = tmp.path.join(name);
        let args = [
            &[
                "--actors",
                "2",
                "--episodes",
                "48",
                "--save-every",
                "48",
                "--eval-episodes",
                "10",
                "--final-eval-episodes",
                "20",
            ][..],
            flags,
        ]
        .concat();
        let out = train_tiny(&run, &args);
        assert!(out.status.success(), "{name}: {}", stderr(&out));
        assert!(
            run.join("checkpoints/ckpt-000000048.bin").is_file(),
            "{name}"
        );
    }
}

#[test]
fn evaluate_sheldon_and_probe_run_on_a_checkpoint_of_every_scheme() {
    let tmp = TempDir::new("schemes-eval");
    for (name, flags) in [
        ("vanilla", &[][..]),
        VARIANTS[0],
        VARIANTS[2],
        VARIANTS[3],
        VARIANTS[4],
    ] {
        let run = tmp.path.join(name);
        let out = train_tiny(
            &run,
            &[
                &[
                    "--transport",
                    "inproc",
                    "--episodes",
                    "24",
                    "--save-every",
                    "24",
                ][..],
                flags,
            ]
            .concat(),
        );
        assert!(out.status.success(), "{name}: {}", stderr(&out));
        let out = intentions(&[
            "evaluate",
            run.to_str().unwrap(),
            "--episodes",
            "12",
            "--sheldon",
            "--probe",
            "--json",
        ]);
        assert!(out.status.success(), "{name}: {}", stderr(&out));
        let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(json["episodes"], 12, "{name}");
        assert_eq!(json["sheldon"].as_array().map(Vec::len), Some(3), "{name}");
        // zip entries are named in the clear: the ensemble's probes carry the active members
        let probes = std::fs::read(run.join("probes.npz")).unwrap();
        let has_member = probes.windows(10).any(|w| w == b"member.npy");
        assert_eq!(has_member, name == "ensemble", "{name}: member key");
    }
}

/// A resumed rollout continues with the seating saved in the checkpoint: its streams and pending
/// seating at the end equal those of the uninterrupted run (the networks differ: no replay was saved).
/// The ensemble shows it, since a fresh start would draw new members and shift the scheme stream.
#[test]
fn a_resumed_ensemble_rollout_continues_with_the_members_it_was_interrupted_at() {
    let tmp = TempDir::new("schemes-resume");
    let (whole, split) = (tmp.path.join("whole"), tmp.path.join("split"));
    let flags = [
        "--transport",
        "inproc",
        "--scheme",
        "ensemble",
        "--seed",
        "3",
        "--save-every",
        "24",
        "--episodes",
        "48",
    ];
    let out = train_tiny(&whole, &flags);
    assert!(out.status.success(), "{}", stderr(&out));
    std::fs::create_dir_all(split.join("checkpoints")).unwrap();
    std::fs::copy(whole.join("config.toml"), split.join("config.toml")).unwrap();
    std::fs::copy(whole.join("metrics.csv"), split.join("metrics.csv")).unwrap();
    std::fs::copy(
        whole.join("checkpoints/ckpt-000000024.bin"),
        split.join("checkpoints/ckpt-000000024.bin"),
    )
    .unwrap();
    let out = intentions(&["train", "--resume", split.to_str().unwrap(), "--quiet"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let a = Checkpoint::load(&whole.join("checkpoints/ckpt-000000048.bin")).unwrap();
    let b = Checkpoint::load(&split.join("checkpoints/ckpt-000000048.bin")).unwrap();
    let (ra, rb) = (&a.rngs.rollouts[0], &b.rngs.rollouts[0]);
    // the checkpoint is at an episode boundary: the resumed rollout redoes that episode's reset
    assert!(ra.environment == rb.environment);
    assert!(ra.exploration == rb.exploration);
    assert!(ra.scheme == rb.scheme, "the scheme stream continues");
    assert_eq!(a.rngs.seatings, b.rngs.seatings);
    let mid = Checkpoint::load(&whole.join("checkpoints/ckpt-000000024.bin")).unwrap();
    assert_ne!(
        mid.rngs.seatings, a.rngs.seatings,
        "members were redrawn in between"
    );
}

#[test]
fn a_bad_scheme_option_is_refused_naming_the_field_and_the_options_are_in_the_help() {
    let tmp = TempDir::new("schemes-bad");
    let out = train_tiny(
        &tmp.path.join("run"),
        &[
            "--transport",
            "inproc",
            "--scheme",
            "ensemble",
            "--ensemble-size",
            "0",
        ],
    );
    assert!(!out.status.success());
    let err = stderr(&out);
    assert!(
        err.contains("scheme_options.ensemble_size") && !err.contains("panicked"),
        "{err}"
    );
    let help = tests::stdout(&intentions(&["train", "--help"]));
    for flag in [
        "--shuffle-every",
        "--shuffle-ordering",
        "--shared-updates",
        "--ensemble-every",
        "--ensemble-size",
    ] {
        assert!(help.contains(flag), "{flag} missing from --help");
    }
}
