//! Probe sets (reference §3.7): what each agent saw, what its actor computed and did, in E
//! deterministic episodes of T = 25 steps (recorded by the evaluator's `probes` module). For agent i,
//! episode e, step t:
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
//! All arrays are C-ordered f32 except `final_cover` and `member`. `probes.npz` holds them under
//! these keys ([`Probes::save`], [`Probes::load`]).

use std::path::Path;

use mpe::ACTION_DIM;

use crate::error::AnalysisError;
use crate::npz::{ArrayData, NamedArray, NpzFile, write_npz};

/// The feature sets a readout can use, in the order of readout.npz's `feature` axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Feature {
    /// The agent's observation before acting, `obs_dim` wide.
    Obs,
    /// The first hidden layer of its actor after the ReLU, `hidden` wide.
    H1,
    /// The second hidden layer after the ReLU, `hidden` wide.
    H2,
    /// The action taken, softmax of the logits, 5 wide.
    Act,
}

impl Feature {
    /// Every feature set, in the order of the `feature` axis.
    pub const ALL: [Feature; 4] = [Feature::Obs, Feature::H1, Feature::H2, Feature::Act];

    /// The key of the feature's array in probes.npz and its label in tables: `obs`, `h1`, `h2`, `act`.
    pub fn name(&self) -> &'static str {
        match self {
            Feature::Obs => "obs",
            Feature::H1 => "h1",
            Feature::H2 => "h2",
            Feature::Act => "act",
        }
    }
}

/// Sizes of a probe set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProbeDims {
    /// Agents n.
    pub agents: usize,
    /// Episodes E.
    pub episodes: usize,
    /// Steps per episode T (25).
    pub steps: usize,
    /// Observation length.
    pub obs_dim: usize,
    /// Hidden units per layer.
    pub hidden: usize,
    /// Landmarks L.
    pub landmarks: usize,
}

/// A recorded probe set (layouts in the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Probes {
    /// The sizes of every array below.
    pub dims: ProbeDims,
    /// `[n, E, T, obs_dim]`, C order: observations before acting.
    pub obs: Vec<f32>,
    /// `[n, E, T, hidden]`, C order: first hidden layer, post-ReLU.
    pub h1: Vec<f32>,
    /// `[n, E, T, hidden]`, C order: second hidden layer, post-ReLU.
    pub h2: Vec<f32>,
    /// `[n, E, T, 5]`, C order: the actions taken.
    pub act: Vec<f32>,
    /// `[E, n, L]`, C order: 1 when agent j's centre is within 0.1 of landmark l at the final state.
    pub final_cover: Vec<u8>,
    /// `member[e · n + i]` (ensemble runs only).
    pub member: Option<Vec<u8>>,
}

/// One agent's feature `f`: `data[(e · steps + t) · dim + k]`.
#[derive(Debug, Clone, Copy)]
pub struct FeatureView<'a> {
    /// The agent's part of the feature array: `episodes × steps × dim` floats, C order.
    pub data: &'a [f32],
    /// The feature's width.
    pub dim: usize,
}

impl Probes {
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
    pub fn save(&self, path: &Path) -> Result<(), AnalysisError> {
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
    pub fn load(path: &Path) -> Result<Self, AnalysisError> {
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
        let bad = |problem: &str| AnalysisError::BadProbes {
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
