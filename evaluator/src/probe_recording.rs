//! Probe recording (reference §3.7): the deterministic episodes of the evaluation, with what
//! each agent saw, what its actor computed and did, written into a [`Probes`] set (layouts in
//! `analysis::probes`).
//!
//! "Agent i's online actor" is the one the scheme's evaluation seating puts in slot i: trainer i
//! (vanilla, shuffle), the shared actor, or the ensemble member drawn for that episode (§3.4, §3.7).
//! h1, h2 and act come from the very forward pass that chose the action (the activations the policy
//! keeps), not from a second pass.

use analysis::probes::{ProbeDims, Probes};
use common::policy::Policy;
use common::seating::{Seating, SeatingRule};
use mpe::{ACTION_DIM, EnvConfig, SimpleSpread};
use nn::{Activations, Mlp};
use rng::{Stream, stream};

use crate::episode_loop::{EpisodeHook, EpisodeLoop, OwnAgents};
use crate::evaluate::member_stream;

/// What to record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbeConfig {
    /// The environment.
    pub env: EnvConfig,
    /// Episodes to record.
    pub episodes: usize,
    /// Steps per episode.
    pub episode_len: usize,
    /// Seed of the resets (the evaluation's streams).
    pub seed: u64,
    /// Who acts in each slot (the evaluation seating).
    pub seating: SeatingRule,
}

/// Runs `config.episodes` deterministic episodes with `actors` (all acting networks, in trainer
/// order) and records them.
pub fn record(actors: &[Mlp], config: &ProbeConfig) -> Probes {
    let ensemble = config.seating.scheme == common::config::Scheme::Ensemble;
    let probes = empty_probes(
        &config.env,
        config.episodes,
        config.episode_len,
        actors,
        ensemble,
    );
    let mut policy = Policy::new(actors.to_vec());
    let mut resets = stream(config.seed, Stream::Evaluation, 0);
    let mut hook = ProbeRecording {
        agents: OwnAgents::new(&mut policy, config.seating, member_stream(config.seed)),
        cover: vec![false; config.env.n_agents * config.env.n_landmarks],
        episode: 0,
        probes,
    };
    EpisodeLoop::new(config.env, config.episode_len).run(
        config.episodes as u64,
        &mut resets,
        &mut hook,
    );
    hook.probes
}

/// The recording's hook: the own agents act, and each slot's observation, activations and action
/// are written as they are computed.
struct ProbeRecording<'p> {
    agents: OwnAgents<'p>,
    probes: Probes,
    /// Scratch of the final cover (n × L).
    cover: Vec<bool>,
    /// The episode being played.
    episode: usize,
}

impl EpisodeHook for ProbeRecording<'_> {
    fn begin(&mut self, _lane: usize, _env: &SimpleSpread) {
        self.agents.draw_seating();
        write_members(&mut self.probes, self.episode, &self.agents.seating);
    }

    fn act(&mut self, t: usize, obs: &[f32], actions: &mut [f32]) {
        let dims = self.probes.dims;
        for (i, (o, a)) in obs
            .chunks_exact(dims.obs_dim)
            .zip(actions.chunks_exact_mut(ACTION_DIM))
            .enumerate()
        {
            self.agents.act(i, o, a, |_| {});
            let row = probe_row(&dims, i, self.episode, t);
            write_row(
                &mut self.probes,
                row,
                o,
                Some(self.agents.activations(i)),
                a,
            );
        }
    }

    fn end(&mut self, _lane: usize, env: &SimpleSpread) {
        write_final_cover(&mut self.probes, self.episode, env, &mut self.cover);
        self.episode += 1;
    }
}

/// The row of agent `i`, episode `e`, step `t` in every per-step array of a probe set.
pub(crate) fn probe_row(dims: &ProbeDims, i: usize, e: usize, t: usize) -> usize {
    (i * dims.episodes + e) * dims.steps + t
}

/// Writes one probe row: the observation, the activations of the forward pass that chose `action`
/// (None for a scripted agent: its h1 and h2 stay zero), and the action.
pub(crate) fn write_row(
    probes: &mut Probes,
    row: usize,
    obs: &[f32],
    forward: Option<&Activations<f32>>,
    action: &[f32],
) {
    let (d, h) = (probes.dims.obs_dim, probes.dims.hidden);
    probes.obs[row * d..(row + 1) * d].copy_from_slice(obs);
    if let Some(forward) = forward {
        probes.h1[row * h..(row + 1) * h].copy_from_slice(forward.h1.as_slice());
        probes.h2[row * h..(row + 1) * h].copy_from_slice(forward.h2.as_slice());
    }
    probes.act[row * ACTION_DIM..(row + 1) * ACTION_DIM].copy_from_slice(action);
}

/// Writes episode `e`'s `final_cover` from the environment's final state (`cover`: scratch, n × L).
pub(crate) fn write_final_cover(
    probes: &mut Probes,
    e: usize,
    env: &SimpleSpread,
    cover: &mut [bool],
) {
    let nl = probes.dims.agents * probes.dims.landmarks;
    env.cover(cover);
    for (o, &c) in probes.final_cover[e * nl..(e + 1) * nl]
        .iter_mut()
        .zip(cover.iter())
    {
        *o = u8::from(c);
    }
}

/// Writes episode `e`'s ensemble members (a no-op for the other schemes).
pub(crate) fn write_members(probes: &mut Probes, e: usize, seating: &Seating) {
    let n = probes.dims.agents;
    if let Some(member) = probes.member.as_mut() {
        for i in 0..n {
            member[e * n + i] = seating.member[i] as u8;
        }
    }
}

/// An all-zero probe set of `episodes` × `steps` for the environment and the `actors`' hidden size
/// (with a member array for the ensemble).
pub(crate) fn empty_probes(
    env: &EnvConfig,
    episodes: usize,
    steps: usize,
    actors: &[Mlp],
    ensemble: bool,
) -> Probes {
    let dims = ProbeDims {
        agents: env.n_agents,
        episodes,
        steps,
        obs_dim: env.obs_dim(),
        hidden: actors[0].shape().hidden,
        landmarks: env.n_landmarks,
    };
    let rows = dims.agents * dims.episodes * dims.steps;
    Probes {
        dims,
        obs: vec![0.0; rows * dims.obs_dim],
        h1: vec![0.0; rows * dims.hidden],
        h2: vec![0.0; rows * dims.hidden],
        act: vec![0.0; rows * ACTION_DIM],
        final_cover: vec![0; dims.episodes * dims.agents * dims.landmarks],
        member: ensemble.then(|| vec![0; dims.episodes * dims.agents]),
    }
}

/// Probes of `episodes` episodes of the default environment with `actors` in the vanilla seating and
/// the resets of `seed`: the fit data of the evaluator's unit tests.
#[cfg(test)]
pub(crate) fn vanilla_probes(actors: &[Mlp], episodes: usize, seed: u64) -> Probes {
    record(
        actors,
        &ProbeConfig {
            env: EnvConfig::default(),
            episodes,
            episode_len: 25,
            seed,
            seating: SeatingRule::vanilla(3),
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use analysis::npz::{ArrayData, NamedArray, write_npz};
    use analysis::probes::Feature;
    use common::testing::{actor_shape, glorot_actors};
    use nalgebra::DMatrix;
    use nn::Activations;
    use nn::gumbel::softmax_in_place;

    fn tiny_actors() -> Vec<Mlp> {
        glorot_actors(3, actor_shape(16), &mut stream(9, Stream::Init, 0))
    }

    fn tiny_probes() -> Probes {
        let config = ProbeConfig {
            env: EnvConfig::default(),
            episodes: 6,
            episode_len: 25,
            seed: 4,
            seating: SeatingRule::vanilla(3),
        };
        record(&tiny_actors(), &config)
    }

    #[test]
    fn hidden_states_equal_a_fresh_forward_pass_and_actions_are_the_softmax_of_the_logits() {
        let actors = tiny_actors();
        let probes = tiny_probes();
        let d = probes.dims.obs_dim;
        let mut act = Activations::new(actors[0].shape(), 1);
        for (i, actor) in actors.iter().enumerate() {
            let (obs, h1, h2, a) = (
                probes.feature(Feature::Obs, i),
                probes.feature(Feature::H1, i),
                probes.feature(Feature::H2, i),
                probes.feature(Feature::Act, i),
            );
            for row in [0, 1, 24, 77, 6 * 25 - 1] {
                let x = DMatrix::from_column_slice(d, 1, &obs.data[row * d..(row + 1) * d]);
                actor.forward(&x, &mut act);
                assert_eq!(act.h1.as_slice(), &h1.data[row * 16..(row + 1) * 16]);
                assert_eq!(act.h2.as_slice(), &h2.data[row * 16..(row + 1) * 16]);
                let mut expected = act.out.as_slice().to_vec();
                softmax_in_place(&mut expected);
                assert_eq!(&expected[..], &a.data[row * 5..(row + 1) * 5]);
            }
        }
    }

    #[test]
    fn ensemble_probes_record_the_member_of_each_episode_and_its_hidden_states() {
        let mut run = common::config::RunConfig::default();
        run.train.scheme = common::config::Scheme::Ensemble;
        let shape = actor_shape(16);
        let actors = glorot_actors(9, shape, &mut stream(9, Stream::Init, 1));
        let config = ProbeConfig {
            env: EnvConfig::default(),
            episodes: 30,
            episode_len: 25,
            seed: 4,
            seating: SeatingRule::evaluation(&run),
        };
        let probes = record(&actors, &config);
        let member = probes
            .member
            .as_ref()
            .expect("an ensemble records its members");
        assert!((0..3).all(|k| member.contains(&k)), "{member:?}");
        let mut act = Activations::new(shape, 1);
        for i in 0..3 {
            let (obs, h1) = (
                probes.feature(Feature::Obs, i),
                probes.feature(Feature::H1, i),
            );
            for e in [0, 7, 29] {
                let row = e * 25 + 3;
                let x = DMatrix::from_column_slice(18, 1, &obs.data[row * 18..(row + 1) * 18]);
                actors[3 * i + member[e * 3 + i] as usize].forward(&x, &mut act);
                assert_eq!(act.h1.as_slice(), &h1.data[row * 16..(row + 1) * 16]);
            }
        }
    }

    #[test]
    fn the_first_observation_is_the_reset_and_coverage_matches_the_evaluation() {
        let probes = tiny_probes();
        let obs = probes.feature(Feature::Obs, 0);
        assert_eq!(
            &obs.data[0..2],
            &[0.0, 0.0],
            "velocity is zero at the reset"
        );
        let mut policy = Policy::new(tiny_actors());
        let report = crate::evaluate(
            &mut policy,
            &crate::EvalConfig {
                env: EnvConfig::default(),
                episodes: 6,
                episode_len: 25,
                seed: 4,
                seating: SeatingRule::vanilla(3),
            },
        );
        let full = (0..6)
            .filter(|&e| (0..3).all(|l| (0..3).any(|j| probes.covers(e, j, l))))
            .count();
        assert_eq!(full as f64 / 6.0, report.all_covered);
    }

    #[test]
    fn probes_survive_an_npz_round_trip_and_a_mismatched_file_is_refused() {
        let dir = std::env::temp_dir().join(format!("intentions-probes-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let probes = tiny_probes();
        let path = dir.join("probes.npz");
        probes.save(&path).unwrap();
        assert_eq!(Probes::load(&path).unwrap(), probes);
        let bad = dir.join("bad.npz");
        write_npz(
            &bad,
            &[
                NamedArray {
                    name: "obs",
                    shape: vec![1, 1, 1, 2],
                    data: ArrayData::F32(&[0.0, 1.0]),
                },
                NamedArray {
                    name: "h1",
                    shape: vec![1, 2, 1, 1],
                    data: ArrayData::F32(&[0.0, 1.0]),
                },
            ],
        )
        .unwrap();
        let err = Probes::load(&bad).unwrap_err().to_string();
        assert!(
            err.contains("bad.npz") && err.contains("h1") && err.contains("shape"),
            "{err}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
