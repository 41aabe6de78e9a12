//! Probe recording (reference spec §3.7): what each agent saw, what its actor computed and did.
//!
//! E deterministic episodes (actions = softmax(logits), trainer i on env agent i, the same seeded
//! resets as [`crate::evaluate`]), T = 25 steps each. For agent i, episode e, step t:
//!
//! ```text
//! obs[i, e, t, :]   = o_i(t), before acting (t = 0 is the reset observation)         [n, E, T, obs_dim]
//! h1[i, e, t, :]    = ReLU(W₁ o + b₁) of agent i's online actor                       [n, E, T, hidden]
//! h2[i, e, t, :]    = ReLU(W₂ h₁ + b₂)                                                 [n, E, T, hidden]
//! act[i, e, t, :]   = softmax(W₃ h₂ + b₃), the action taken                            [n, E, T, 5]
//! final_cover[e, j, l] = 1 if ‖p_j − L_l‖ < 0.1 at the final state, else 0           [E, n, L]  (u8)
//! member[e, i]      = the ensemble member k_i that acted for agent i in episode e    [E, n]  (u8, ensemble only)
//! ```
//!
//! "Agent i's online actor" is the one the scheme's evaluation seating puts in slot i: trainer i
//! (vanilla, shuffle), the shared actor, or the ensemble member drawn for that episode (§3.4, §3.7).
//!
//! h1, h2 and act come from the very forward pass that chose the action (the activations the policy
//! keeps), not from a second pass. All arrays are C-ordered f32 except `final_cover`.

use std::path::Path;

use common::policy::{ActionMode, Policy};
use common::env::{ACTION_DIM, EnvConfig, SimpleSpread};
use common::nn::Mlp;
use common::rng::{Stream, stream};
use common::seating::SeatingRule;

use crate::error::EvalError;
use crate::npz::{ArrayData, NamedArray, NpzFile, write_npz};

/// The feature sets a readout can use, in the order of readout.npz's `feature` axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Feature {
    Obs,
    H1,
    H2,
    Act,
}

impl Feature {
    pub const ALL: [Feature; 4] = [Feature::Obs, Feature::H1, Feature::H2, Feature::Act];

    pub fn name(&self) -> &'static str {
        match self {
            Feature::Obs => "obs",
            Feature::H1 => "h1",
            Feature::H2 => "h2",
            Feature::Act => "act",
        }
    }
}

/// What to record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbeConfig {
    pub env: EnvConfig,
    pub episodes: usize,
    pub episode_len: usize,
    pub seed: u64,
    /// Who acts in each slot (the evaluation seating).
    pub seating: SeatingRule,
}

/// Sizes of a probe set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProbeDims {
    pub agents: usize,
    pub episodes: usize,
    pub steps: usize,
    pub obs_dim: usize,
    pub hidden: usize,
    pub landmarks: usize,
}

/// A recorded probe set (layouts in the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Probes {
    pub dims: ProbeDims,
    pub obs: Vec<f32>,
    pub h1: Vec<f32>,
    pub h2: Vec<f32>,
    pub act: Vec<f32>,
    pub final_cover: Vec<u8>,
    /// `member[e · n + i]` (ensemble runs only).
    pub member: Option<Vec<u8>>,
}

/// One agent's feature `f`: `data[(e · steps + t) · dim + k]`.
#[derive(Debug, Clone, Copy)]
pub struct FeatureView<'a> {
    pub data: &'a [f32],
    pub dim: usize,
}

impl Probes {
    /// Runs `config.episodes` deterministic episodes with `actors` (all acting networks, in trainer
    /// order) and records them.
    pub fn record(actors: &[Mlp], config: &ProbeConfig) -> Self {
        let env_config = config.env;
        let n = env_config.n_agents;
        let ensemble = config.seating.scheme == common::config::Scheme::Ensemble;
        let dims = ProbeDims {
            agents: n,
            episodes: config.episodes,
            steps: config.episode_len,
            obs_dim: env_config.obs_dim(),
            hidden: actors[0].shape().hidden,
            landmarks: env_config.n_landmarks,
        };
        let (d, h) = (dims.obs_dim, dims.hidden);
        let rows = n * dims.episodes * dims.steps;
        let mut probes = Probes {
            dims,
            obs: vec![0.0; rows * d],
            h1: vec![0.0; rows * h],
            h2: vec![0.0; rows * h],
            act: vec![0.0; rows * ACTION_DIM],
            final_cover: vec![0; dims.episodes * n * dims.landmarks],
            member: ensemble.then(|| vec![0; dims.episodes * n]),
        };
        let mut members = crate::evaluate::member_stream(config.seed);
        let mut policy = Policy::new(actors.to_vec());
        let mut env = SimpleSpread::new(env_config);
        let mut reset_rng = stream(config.seed, Stream::Evaluation, 0);
        let mut no_noise = stream(config.seed, Stream::Evaluation, 1);
        let mut obs = vec![0.0f32; n * d];
        let mut actions = vec![0.0f32; n * ACTION_DIM];
        let mut cover = vec![false; n * dims.landmarks];
        for e in 0..dims.episodes {
            env.reset(&mut reset_rng);
            env.observe_all(&mut obs);
            let seating = config.seating.episode(&mut members);
            if let Some(member) = probes.member.as_mut() {
                for i in 0..n {
                    member[e * n + i] = seating.member[i] as u8;
                }
            }
            for t in 0..dims.steps {
                for i in 0..n {
                    let row = (i * dims.episodes + e) * dims.steps + t;
                    let o = &obs[i * d..(i + 1) * d];
                    let a = &mut actions[i * ACTION_DIM..(i + 1) * ACTION_DIM];
                    let trainer = seating.trainer[i];
                    policy.act(trainer, o, ActionMode::Mode, &mut no_noise, a);
                    let forward = policy.activations(trainer);
                    probes.obs[row * d..(row + 1) * d].copy_from_slice(o);
                    probes.h1[row * h..(row + 1) * h].copy_from_slice(forward.h1.as_slice());
                    probes.h2[row * h..(row + 1) * h].copy_from_slice(forward.h2.as_slice());
                    probes.act[row * ACTION_DIM..(row + 1) * ACTION_DIM].copy_from_slice(a);
                }
                env.step(&actions);
                env.observe_all(&mut obs);
            }
            env.cover(&mut cover);
            let out = &mut probes.final_cover[e * n * dims.landmarks..(e + 1) * n * dims.landmarks];
            for (o, &c) in out.iter_mut().zip(&cover) {
                *o = u8::from(c);
            }
        }
        probes
    }

    /// Agent `agent`'s feature `f`, episodes × steps × dim.
    pub fn feature(&self, f: Feature, agent: usize) -> FeatureView<'_> {
        let (all, dim) = match f {
            Feature::Obs => (&self.obs, self.dims.obs_dim),
            Feature::H1 => (&self.h1, self.dims.hidden),
            Feature::H2 => (&self.h2, self.dims.hidden),
            Feature::Act => (&self.act, ACTION_DIM),
        };
        let per_agent = self.dims.episodes * self.dims.steps * dim;
        FeatureView {
            data: &all[agent * per_agent..(agent + 1) * per_agent],
            dim,
        }
    }

    /// `final_cover[e, j, l]` as a bool.
    pub fn covers(&self, episode: usize, agent: usize, landmark: usize) -> bool {
        let m = self.dims.landmarks;
        self.final_cover[(episode * self.dims.agents + agent) * m + landmark] != 0
    }

    /// Writes `probes.npz` (keys obs, h1, h2, act, final_cover, and member for the ensemble).
    pub fn save(&self, path: &Path) -> Result<(), EvalError> {
        let ProbeDims {
            agents,
            episodes,
            steps,
            obs_dim,
            hidden,
            landmarks,
        } = self.dims;
        let [n, e, t] = [agents as u64, episodes as u64, steps as u64];
        let mut arrays = vec![
            NamedArray {
                name: "obs",
                shape: vec![n, e, t, obs_dim as u64],
                data: ArrayData::F32(&self.obs),
            },
            NamedArray {
                name: "h1",
                shape: vec![n, e, t, hidden as u64],
                data: ArrayData::F32(&self.h1),
            },
            NamedArray {
                name: "h2",
                shape: vec![n, e, t, hidden as u64],
                data: ArrayData::F32(&self.h2),
            },
            NamedArray {
                name: "act",
                shape: vec![n, e, t, ACTION_DIM as u64],
                data: ArrayData::F32(&self.act),
            },
            NamedArray {
                name: "final_cover",
                shape: vec![e, n, landmarks as u64],
                data: ArrayData::U8(&self.final_cover),
            },
        ];
        if let Some(member) = &self.member {
            arrays.push(NamedArray {
                name: "member",
                shape: vec![e, n],
                data: ArrayData::U8(member),
            });
        }
        write_npz(path, &arrays)?;
        Ok(())
    }

    /// Reads a `probes.npz` and checks that its arrays agree with each other.
    pub fn load(path: &Path) -> Result<Self, EvalError> {
        let mut npz = NpzFile::open(path)?;
        let obs = npz.read_shaped::<f32>("obs", &[None, None, None, None])?;
        let [n, e, t, d] = [obs.shape[0], obs.shape[1], obs.shape[2], obs.shape[3]];
        let h1 = npz.read_shaped::<f32>("h1", &[Some(n), Some(e), Some(t), None])?;
        let h = h1.shape[3];
        let h2 = npz.read_shaped::<f32>("h2", &[Some(n), Some(e), Some(t), Some(h)])?;
        let act =
            npz.read_shaped::<f32>("act", &[Some(n), Some(e), Some(t), Some(ACTION_DIM as u64)])?;
        let cover = npz.read_shaped::<u8>("final_cover", &[Some(e), Some(n), None])?;
        let member = if npz.names().iter().any(|k| k == "member") {
            Some(npz.read_shaped::<u8>("member", &[Some(e), Some(n)])?.data)
        } else {
            None
        };
        let bad = |problem: &str| EvalError::BadProbes {
            path: path.to_owned(),
            problem: problem.to_owned(),
        };
        if n == 0 || e == 0 || t == 0 {
            return Err(bad("empty probe set (no agents, episodes or steps)"));
        }
        if cover.data.iter().any(|&c| c > 1) {
            return Err(bad("final_cover holds values other than 0 and 1"));
        }
        let dims = ProbeDims {
            agents: n as usize,
            episodes: e as usize,
            steps: t as usize,
            obs_dim: d as usize,
            hidden: h as usize,
            landmarks: cover.shape[2] as usize,
        };
        Ok(Probes {
            dims,
            obs: obs.data,
            h1: h1.data,
            h2: h2.data,
            act: act.data,
            final_cover: cover.data,
            member,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::nn::gumbel::softmax_in_place;
    use common::nn::{Activations, MlpShape};
    use nalgebra::DMatrix;

    fn tiny_actors() -> Vec<Mlp> {
        let mut rng = stream(9, Stream::Init, 0);
        let shape = MlpShape {
            input: 18,
            hidden: 16,
            output: 5,
        };
        (0..3).map(|_| Mlp::glorot(shape, &mut rng)).collect()
    }

    fn tiny_probes() -> Probes {
        let config = ProbeConfig {
            env: EnvConfig::default(),
            episodes: 6,
            episode_len: 25,
            seed: 4,
            seating: SeatingRule::vanilla(3),
        };
        Probes::record(&tiny_actors(), &config)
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
        let mut rng = stream(9, Stream::Init, 1);
        let shape = MlpShape {
            input: 18,
            hidden: 16,
            output: 5,
        };
        let actors: Vec<Mlp> = (0..9).map(|_| Mlp::glorot(shape, &mut rng)).collect();
        let config = ProbeConfig {
            env: EnvConfig::default(),
            episodes: 30,
            episode_len: 25,
            seed: 4,
            seating: SeatingRule::evaluation(&run),
        };
        let probes = Probes::record(&actors, &config);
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
