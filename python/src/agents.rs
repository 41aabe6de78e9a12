//! `Agents`: the acting networks of a checkpoint (`evaluator::evaluate_command::acting_actors`), acting as
//! `intentions evaluate` acts, with their hidden layers, and that evaluation itself.
//!
//! For a batch of B joint observations `(B, n, d)` and a seating (network `s_i` in slot i), every
//! (b, i) goes through network `s_i` alone, batch 1, exactly as in `evaluator::evaluate`:
//!
//! ```text
//! h1 = relu(W1 o + b1)   h2 = relu(W2 h1 + b2)   logits = W3 h2 + b3   action = softmax(logits)
//! shapes: actions, logits (B, n, 5); h1, h2 (B, n, H)
//! ```

use std::path::{Path, PathBuf};

use common::checkpoint::{Checkpoint, CheckpointPathError};
use common::config::RunConfig;
use common::policy::{ActionMode, Policy};
use common::seating::SeatingRule;
use evaluator::evaluate::{EvalConfig, evaluate, member_stream};
use evaluator::evaluate_command::acting_actors;
use mpe::ACTION_DIM;
use numpy::{PyArray1, PyArray3, PyArrayMethods, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::PyFileNotFoundError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rng::{ProjectRng, Stream, stream};

use crate::errors::{common_error, value_error};

/// The agents of one checkpoint (see `intentions.load`).
#[pyclass(module = "intentions._intentions")]
#[derive(Debug)]
pub struct Agents {
    path: PathBuf,
    config: RunConfig,
    episodes_trained: u64,
    policy: Policy,
    rule: SeatingRule,
    /// Deterministic actions draw no noise; the stream only satisfies `Policy::act`'s signature.
    no_noise: ProjectRng,
}

/// The per-episode seatings of the evaluation of `intentions evaluate --seed seed`.
#[pyclass(module = "intentions._intentions")]
#[derive(Debug)]
pub struct Seatings {
    rule: SeatingRule,
    members: ProjectRng,
}

#[pymethods]
impl Seatings {
    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    /// The next episode's networks, one per slot.
    fn __next__(&mut self) -> Vec<usize> {
        self.rule.episode(&mut self.members).trainer
    }
}

/// The checkpoint file `path` names: the file itself, or the newest in a run directory.
fn checkpoint_file(path: &Path) -> PyResult<PathBuf> {
    Checkpoint::file_of(path).map_err(|e| match e {
        CheckpointPathError::Unlistable(e) => common_error(e),
        missing => PyFileNotFoundError::new_err(missing.to_string()),
    })
}

impl Agents {
    fn from_checkpoint(path: PathBuf, checkpoint: &Checkpoint) -> Self {
        Self {
            policy: Policy::new(acting_actors(checkpoint)),
            rule: SeatingRule::evaluation(&checkpoint.config),
            config: checkpoint.config.clone(),
            episodes_trained: checkpoint.progress.episodes,
            no_noise: stream(checkpoint.config.train.seed, Stream::Evaluation, 1),
            path,
        }
    }

    /// `seating`, or the evaluation's seating without draws; checked against the networks.
    fn seating_or_default(&self, seating: Option<Vec<usize>>) -> PyResult<Vec<usize>> {
        let n = self.config.env.n_agents;
        let seating = seating.unwrap_or_else(|| self.rule.fixed().trainer);
        if seating.len() != n {
            return Err(value_error(format!(
                "seating: expected one network per agent ({n}), got {}",
                seating.len()
            )));
        }
        if let Some(bad) = seating.iter().find(|&&k| k >= self.policy.n_agents()) {
            return Err(value_error(format!(
                "seating: network {bad} does not exist (this run has {} networks, 0..{})",
                self.policy.n_agents(),
                self.policy.n_agents()
            )));
        }
        Ok(seating)
    }

    fn check_obs(&self, shape: &[usize]) -> PyResult<()> {
        let (n, d) = (self.config.env.n_agents, self.config.env.obs_dim());
        if shape[1..] != [n, d] {
            return Err(value_error(format!(
                "obs: expected shape (..., {n}, {d}) (one {d}-value observation per agent), got {:?}",
                &shape[1..]
            )));
        }
        Ok(())
    }
}

/// What one forward pass over a batch writes (shapes in the module docs).
struct Forward<'a> {
    actions: &'a mut [f32],
    logits: Option<&'a mut [f32]>,
    h1: Option<&'a mut [f32]>,
    h2: Option<&'a mut [f32]>,
}

/// Every (b, i) of `obs` through network `seating[i]`, batch 1, in b-then-i order.
fn forward_batch(
    policy: &mut Policy,
    rng: &mut ProjectRng,
    seating: &[usize],
    obs: &[f32],
    dim: usize,
    out: &mut Forward<'_>,
) {
    let n = seating.len();
    let hidden = policy.actors()[0].shape().hidden;
    for (row, o) in obs.chunks_exact(dim).enumerate() {
        let network = seating[row % n];
        let action = &mut out.actions[row * ACTION_DIM..(row + 1) * ACTION_DIM];
        policy.act(network, o, ActionMode::Mode, rng, action);
        let act = policy.activations(network);
        if let Some(logits) = out.logits.as_deref_mut() {
            logits[row * ACTION_DIM..(row + 1) * ACTION_DIM].copy_from_slice(act.out.as_slice());
        }
        if let Some(h1) = out.h1.as_deref_mut() {
            h1[row * hidden..(row + 1) * hidden].copy_from_slice(act.h1.as_slice());
        }
        if let Some(h2) = out.h2.as_deref_mut() {
            h2[row * hidden..(row + 1) * hidden].copy_from_slice(act.h2.as_slice());
        }
    }
}

#[pymethods]
impl Agents {
    /// The agents of a checkpoint file, or of the newest checkpoint of a run directory.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let file = checkpoint_file(&path)?;
        let checkpoint = py
            .detach(|| Checkpoint::load(&file))
            .map_err(common_error)?;
        Ok(Self::from_checkpoint(file, &checkpoint))
    }

    /// The checkpoint file the agents come from.
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    /// The run's training scheme: vanilla, shuffle, shared, ensemble or population.
    #[getter]
    fn scheme(&self) -> &'static str {
        self.config.train.scheme.name()
    }

    /// Agents (slots) n.
    #[getter]
    fn n_agents(&self) -> usize {
        self.config.env.n_agents
    }

    /// Landmarks m.
    #[getter]
    fn n_landmarks(&self) -> usize {
        self.config.env.n_landmarks
    }

    /// Length of one agent's observation.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.config.env.obs_dim()
    }

    /// Width H of the hidden layers.
    #[getter]
    fn hidden(&self) -> usize {
        self.config.maddpg.hidden
    }

    /// Acting networks: n (vanilla, shuffle), 1 (shared), n·K (ensemble), L (population).
    #[getter]
    fn n_networks(&self) -> usize {
        self.policy.n_agents()
    }

    /// Ensemble members K per agent (1 for the other schemes).
    #[getter]
    fn ensemble_size(&self) -> usize {
        self.rule.ensemble_size
    }

    /// The run's seed (the default seed of `intentions evaluate`).
    #[getter]
    fn seed(&self) -> u64 {
        self.config.train.seed
    }

    /// Steps per episode of the run (25).
    #[getter]
    fn episode_len(&self) -> usize {
        self.config.train.episode_len
    }

    /// Training episodes done when the checkpoint was written.
    #[getter]
    fn episodes_trained(&self) -> u64 {
        self.episodes_trained
    }

    /// The run configuration as JSON text.
    fn config_json(&self) -> String {
        serde_json::to_string(&self.config).expect("a configuration always serialises")
    }

    /// The seating without draws: network per slot (ensemble: member 0 of each agent).
    fn default_seating(&self) -> Vec<usize> {
        self.rule.fixed().trainer
    }

    /// The per-episode seatings of `intentions evaluate --seed seed`, in episode order.
    fn seatings(&self, seed: u64) -> Seatings {
        Seatings {
            rule: self.rule,
            members: member_stream(seed),
        }
    }

    /// Deterministic actions, and on request logits and hidden layers, for `obs` `(B, n, d)` float32.
    #[pyo3(signature = (obs, seating=None, hidden=false))]
    fn forward<'py>(
        &mut self,
        py: Python<'py>,
        obs: PyReadonlyArray3<'py, f32>,
        seating: Option<Vec<usize>>,
        hidden: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let seating = self.seating_or_default(seating)?;
        self.check_obs(obs.shape())?;
        let (b, n) = (obs.shape()[0], self.n_agents());
        let h = self.hidden();
        let slice = obs
            .as_slice()
            .map_err(|_| value_error("obs: the array must be C-contiguous"))?;
        let actions = PyArray3::<f32>::zeros(py, [b, n, ACTION_DIM], false);
        let extra = |width: usize| hidden.then(|| PyArray3::<f32>::zeros(py, [b, n, width], false));
        let (logits, h1, h2) = (extra(ACTION_DIM), extra(h), extra(h));
        {
            let mut a = actions.readwrite();
            let mut l = logits.as_ref().map(|x| x.readwrite());
            let mut x1 = h1.as_ref().map(|x| x.readwrite());
            let mut x2 = h2.as_ref().map(|x| x.readwrite());
            let contiguous = "a new array is contiguous";
            let mut out = Forward {
                actions: a.as_slice_mut().expect(contiguous),
                logits: l.as_mut().map(|x| x.as_slice_mut().expect(contiguous)),
                h1: x1.as_mut().map(|x| x.as_slice_mut().expect(contiguous)),
                h2: x2.as_mut().map(|x| x.as_slice_mut().expect(contiguous)),
            };
            let dim = self.obs_dim();
            let (policy, rng) = (&mut self.policy, &mut self.no_noise);
            py.detach(|| forward_batch(policy, rng, &seating, slice, dim, &mut out));
        }
        let result = PyDict::new(py);
        result.set_item("actions", actions)?;
        if let (Some(l), Some(x1), Some(x2)) = (logits, h1, h2) {
            result.set_item("logits", l)?;
            result.set_item("h1", x1)?;
            result.set_item("h2", x2)?;
        }
        Ok(result)
    }

    /// `intentions evaluate --episodes episodes --seed seed --json` of these agents, as JSON text.
    fn evaluate_json(&mut self, py: Python<'_>, episodes: u64, seed: u64) -> PyResult<String> {
        if episodes == 0 {
            return Err(value_error("episodes must be positive"));
        }
        let config = EvalConfig {
            env: self.config.env,
            episodes,
            episode_len: self.config.train.episode_len,
            seed,
            seating: self.rule,
        };
        let policy = &mut self.policy;
        let report = py.detach(|| evaluate(policy, &config));
        Ok(serde_json::to_string(&report).expect("a report always serialises"))
    }

    /// Network `network`'s parameters, flat, in the layout of `nn` (W1, b1, W2, b2, W3, b3;
    /// each W column-major out × in), and its widths (input, hidden, output).
    fn params<'py>(
        &self,
        py: Python<'py>,
        network: usize,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, (usize, usize, usize))> {
        let actors = self.policy.actors();
        let Some(net) = actors.get(network) else {
            return Err(value_error(format!(
                "network {network} does not exist (this run has {} networks)",
                actors.len()
            )));
        };
        let shape = net.shape();
        Ok((
            PyArray1::from_slice(py, net.params()),
            (shape.input, shape.hidden, shape.output),
        ))
    }
}
