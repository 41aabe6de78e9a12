//! What tests of every crate build their inputs from: random transition records and small actor
//! networks. Only in test builds (`cfg(test)`) and behind the `testing` feature, which the other
//! crates' dev-dependencies enable, so it is never in a release binary.

use rand::Rng;

use crate::transition::TransitionLayout;
use mpe::ACTION_DIM;
use nn::{Mlp, MlpShape};
use rng::uniform_f64;

/// Fills `record` with uniform values in (−1, 1), turns each agent's action into a distribution
/// (|a| / Σ|a|) and clears the done flags. The seating blocks keep their random values: a caller
/// that needs valid trainer ids writes them after.
pub fn random_record(layout: &TransitionLayout, rng: &mut impl Rng, record: &mut [f32]) {
    for x in record.iter_mut() {
        *x = uniform_f64(rng, -1.0, 1.0) as f32;
    }
    for a in record[layout.actions()].chunks_exact_mut(ACTION_DIM) {
        let sum: f32 = a.iter().map(|v| v.abs()).sum();
        a.iter_mut().for_each(|v| *v = v.abs() / sum);
    }
    record[layout.done()].fill(0.0);
}

/// The actor shape of the default environment with `hidden` units: 18 → hidden → hidden → 5.
pub fn actor_shape(hidden: usize) -> MlpShape {
    MlpShape {
        input: mpe::EnvConfig::default().obs_dim(),
        hidden,
        output: ACTION_DIM,
    }
}

/// `count` Glorot-initialised networks of `shape`, drawn one after the other from `rng`.
pub fn glorot_actors(count: usize, shape: MlpShape, rng: &mut impl Rng) -> Vec<Mlp> {
    (0..count).map(|_| Mlp::glorot(shape, rng)).collect()
}

/// A consistent checkpoint of `config` with `hidden` units: every trainer of its scheme, Glorot
/// networks drawn from `stream(seed, Init, 0)`, fresh Adam states and streams.
pub fn small_checkpoint(
    mut config: crate::config::RunConfig,
    hidden: usize,
    seed: u64,
) -> crate::checkpoint::Checkpoint {
    use crate::checkpoint::{AgentState, Checkpoint, Progress, RolloutRngs, TrainRngs};
    use crate::seating::{SeatingRule, n_trainers};
    use nn::adam::{Adam, AdamConfig};
    use rng::{Stream, stream};
    config.maddpg.hidden = hidden;
    let env = config.env;
    let actor = MlpShape {
        input: env.obs_dim(),
        hidden,
        output: ACTION_DIM,
    };
    let critic = MlpShape {
        input: env.critic_input_dim(),
        hidden,
        output: 1,
    };
    let mut rng = stream(seed, Stream::Init, 0);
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
    let seating = SeatingRule::training(&config).fixed();
    Checkpoint {
        config,
        progress: Progress::default(),
        agents,
        rngs: TrainRngs {
            replay: stream(seed, Stream::Replay, 0),
            update_noise: stream(seed, Stream::UpdateNoise, 0),
            target_members: stream(seed, Stream::TargetMembers, 0),
            rollouts: vec![RolloutRngs::derive(seed, 0, 0)],
            seatings: vec![seating],
            episode_starts: vec![true],
        },
    }
}

/// The seated agents of a [`small_checkpoint`] of `scheme` (the default config otherwise, 16 hidden
/// units), labelled with the scheme's name.
pub fn small_seated_run(scheme: crate::config::Scheme, seed: u64) -> crate::partner::SeatedRun {
    let mut config = crate::config::RunConfig::default();
    config.train.scheme = scheme;
    crate::partner::SeatedRun::from_checkpoint(scheme.name(), &small_checkpoint(config, 16, seed))
}
