//! Property tests of the parsers of `common`: thousands of mutated valid inputs (bit flips,
//! truncations, splices, random bytes, overwritten length fields; `common::mutate`) each get an
//! error that names the file, never a panic, and never a huge allocation.
//!
//! The generator is seeded, so a failure names the case (seed, index and the mutations applied).

use std::path::{Path, PathBuf};

use common::checkpoint::{AgentState, Checkpoint, Progress, RolloutRngs, TrainRngs};
use common::config::{ConfigFile, DeployConfig, RunConfig};
use common::mutate::{PeakAllocator, fuzz};
use common::seating::{SeatingRule, n_trainers};
use mpe::ACTION_DIM;
use mpe::scenario::Scenario;
use nn::adam::{Adam, AdamConfig};
use nn::{Mlp, MlpShape};
use rng::{Stream, stream};

#[global_allocator]
static ALLOCATOR: PeakAllocator = PeakAllocator;

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("intentions-parsers-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A checkpoint of a small but consistent run: hidden 8, every trainer of the scheme.
fn small_checkpoint() -> Checkpoint {
    let mut config = RunConfig::default();
    config.maddpg.hidden = 8;
    let env = config.env;
    let actor = MlpShape {
        input: env.obs_dim(),
        hidden: 8,
        output: ACTION_DIM,
    };
    let critic = MlpShape {
        input: env.critic_input_dim(),
        hidden: 8,
        output: 1,
    };
    let mut rng = stream(3, Stream::Init, 0);
    let agents = (0..n_trainers(&config))
        .map(|_| {
            let (a, c) = (Mlp::glorot(actor, &mut rng), Mlp::glorot(critic, &mut rng));
            AgentState {
                actor_opt: Adam::new(AdamConfig::default(), actor.n_params()),
                critic_opt: Adam::new(AdamConfig::default(), critic.n_params()),
                intention: None,
                target_actor: a.clone(),
                target_critic: c.clone(),
                actor: a,
                critic: c,
            }
        })
        .collect();
    let rule = SeatingRule::training(&config);
    Checkpoint {
        config,
        progress: Progress {
            episodes: 1000,
            steps: 25_000,
            update_rounds: 240,
        },
        agents,
        rngs: TrainRngs {
            replay: stream(3, Stream::Replay, 0),
            update_noise: stream(3, Stream::UpdateNoise, 0),
            target_members: stream(3, Stream::TargetMembers, 0),
            rollouts: (0..2).map(|i| RolloutRngs::derive(3, i, 0)).collect(),
            seatings: vec![rule.fixed(), rule.fixed()],
            episode_starts: vec![true, true],
        },
    }
}

/// What resuming and evaluating rely on (each would otherwise panic on a shape assertion later).
fn assert_usable(c: &Checkpoint) {
    let valid = small_checkpoint();
    let env = c.config.env;
    let hidden = c.config.maddpg.hidden;
    assert_eq!(c.agents.len(), n_trainers(&c.config));
    for a in &c.agents {
        for (net, input, output) in [
            (&a.actor, env.obs_dim(), ACTION_DIM),
            (&a.target_actor, env.obs_dim(), ACTION_DIM),
            (&a.critic, env.critic_input_dim(), 1),
            (&a.target_critic, env.critic_input_dim(), 1),
        ] {
            let shape = MlpShape {
                input,
                hidden,
                output,
            };
            assert_eq!(net.shape(), shape);
            let _ = Mlp::from_params(shape, net.params().to_vec());
        }
        assert_eq!(a.actor_opt.moment_lens().0, a.actor.params().len());
        assert_eq!(a.critic_opt.moment_lens().1, a.critic.params().len());
    }
    assert_eq!(
        c.rngs.seatings[0].trainer.len(),
        valid.rngs.seatings[0].trainer.len()
    );
}

#[test]
fn mutated_checkpoint_files_are_refused_naming_the_file_without_a_panic() {
    let path = Path::new("runs/fuzz/checkpoints/ckpt-000001000.bin");
    let valid = small_checkpoint().to_bytes();
    assert!(Checkpoint::from_bytes(&valid, path).is_ok());
    let tally = fuzz("checkpoint file", 1, 3000, &valid, path, |b| {
        Checkpoint::from_bytes(b, path)
    });
    assert!(tally.errors > 2900, "{tally:?}");
}

/// The header's length and checksum are made to fit the mutated payload, so every mutation reaches
/// the decoder (as a file written by a foreign or buggy program would).
#[test]
fn mutated_checkpoint_payloads_with_a_fitting_checksum_are_refused_naming_the_file_without_a_panic()
{
    let path = Path::new("runs/fuzz/checkpoints/ckpt-000001000.bin");
    let valid = small_checkpoint().to_bytes();
    let payload = Checkpoint::payload_of(&valid).expect("a header").to_vec();
    let tally = fuzz("checkpoint payload", 2, 4000, &payload, path, |p| {
        Checkpoint::from_bytes(&Checkpoint::frame(4, p), path).map(|c| assert_usable(&c))
    });
    // a flipped bit inside a float is still a valid checkpoint; most mutations are not
    assert!(tally.errors > 2000, "{tally:?}");
}

#[test]
fn checkpoint_load_names_the_file_of_a_mutated_checkpoint_on_disk() {
    let dir = temp_dir("ckpt");
    let path = dir.join("ckpt-000001000.bin");
    let valid = small_checkpoint().to_bytes();
    let tally = fuzz("checkpoint on disk", 3, 300, &valid, &path, |b| {
        std::fs::write(&path, b).unwrap();
        Checkpoint::load(&path)
    });
    assert!(tally.errors > 290, "{tally:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn mutated_config_files_are_refused_naming_the_file_without_a_panic() {
    let dir = temp_dir("config");
    let path = dir.join("config.toml");
    let file = ConfigFile {
        run: RunConfig::default(),
        deploy: DeployConfig {
            run_id: "fuzz-1".into(),
            ..DeployConfig::default()
        },
    };
    file.save(&path).unwrap();
    let valid = std::fs::read(&path).unwrap();
    assert_eq!(ConfigFile::load(&path).unwrap(), file);
    let tally = fuzz("config.toml", 4, 3000, &valid, &path, |b| {
        std::fs::write(&path, b).unwrap();
        ConfigFile::load(&path)
    });
    assert!(tally.errors > 1500, "{tally:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A scenario that parses is also replayed: the whole `intentions replay` path must not panic.
#[test]
fn mutated_scenarios_are_refused_naming_the_file_or_replayed_without_a_panic() {
    let dir = temp_dir("scenario");
    let path = dir.join("scenario.json");
    let action = |t: usize, i: usize| -> String {
        let v: Vec<String> = (0..5)
            .map(|k| format!("{:.3}", ((t * 7 + i * 3 + k) % 11) as f64 / 10.0 - 0.5))
            .collect();
        format!("[{}]", v.join(", "))
    };
    let steps: Vec<String> = (0..6)
        .map(|t| {
            format!(
                "[{}]",
                (0..3).map(|i| action(t, i)).collect::<Vec<_>>().join(", ")
            )
        })
        .collect();
    let valid = format!(
        r#"{{"agents": [[0.1, -0.2], [0.5, 0.5], [-0.7, 0.3]], "landmarks": [[0.0, 0.9], [-0.4, -0.4], [0.8, -0.1]], "actions": [{}]}}"#,
        steps.join(", ")
    );
    std::fs::write(&path, &valid).unwrap();
    assert_eq!(Scenario::load(&path).unwrap().actions.len(), 6);
    let tally = fuzz("scenario", 5, 3000, valid.as_bytes(), &path, |b| {
        std::fs::write(&path, b).unwrap();
        Scenario::load(&path).map(|s| s.replay())
    });
    assert!(tally.errors > 1500, "{tally:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
