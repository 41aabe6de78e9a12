//! `VecEnv`: the Python class over [`mpe::vec_env::Lanes`]. It turns numpy arrays into slices,
//! allocates the output arrays, and steps every lane with the GIL released.

use mpe::vec_env::{Actions, Autoreset, Lanes, LanesConfig, StepBuffers};
use mpe::{ACTION_DIM, EnvConfig, ObsScalar, ObservationLayout};
use numpy::{
    Element, PyArray1, PyArray2, PyArray3, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::errors::{lane_error, value_error};

/// Many paper-era simple_spread worlds, stepped together (see `intentions.VecEnv`).
#[pyclass(module = "intentions._intentions")]
#[derive(Debug)]
pub struct VecEnv {
    lanes: Lanes,
    float32: bool,
}

/// An action array borrowed from numpy for the length of one step.
enum Borrowed<'py> {
    F32(PyReadonlyArrayDyn<'py, f32>),
    F64(PyReadonlyArrayDyn<'py, f64>),
    Discrete(PyReadonlyArrayDyn<'py, i64>),
}

impl Borrowed<'_> {
    fn actions(&self) -> PyResult<Actions<'_>> {
        let not_contiguous = |_| value_error("actions: the array must be C-contiguous");
        Ok(match self {
            Borrowed::F32(a) => Actions::F32(a.as_slice().map_err(not_contiguous)?),
            Borrowed::F64(a) => Actions::F64(a.as_slice().map_err(not_contiguous)?),
            Borrowed::Discrete(a) => Actions::Discrete(a.as_slice().map_err(not_contiguous)?),
        })
    }
}

fn autoreset_of(name: &str) -> PyResult<Autoreset> {
    match name {
        "next_step" => Ok(Autoreset::NextStep),
        "same_step" => Ok(Autoreset::SameStep),
        "disabled" => Ok(Autoreset::Disabled),
        other => Err(value_error(format!(
            "autoreset: {other:?} is not one of \"next_step\", \"same_step\", \"disabled\""
        ))),
    }
}

fn observation_of(name: &str) -> PyResult<ObservationLayout> {
    match name {
        "code18" => Ok(ObservationLayout::Code18),
        "paper14" => Ok(ObservationLayout::Paper14),
        other => Err(value_error(format!(
            "observation: {other:?} is not one of \"code18\", \"paper14\""
        ))),
    }
}

/// The Python-side options of a `VecEnv`, before validation.
#[derive(Debug, Clone)]
struct Options<'a> {
    num_envs: usize,
    n_agents: usize,
    n_landmarks: usize,
    max_cycles: usize,
    autoreset: &'a str,
    observation: &'a str,
    shared_reward: bool,
    self_collision: bool,
}

impl Options<'_> {
    fn config(&self) -> PyResult<LanesConfig> {
        let positive = |name: &str, v: usize| {
            if v == 0 {
                Err(value_error(format!("{name} must be at least 1, not 0")))
            } else {
                Ok(())
            }
        };
        positive("num_envs", self.num_envs)?;
        positive("n_agents", self.n_agents)?;
        positive("max_cycles", self.max_cycles)?;
        if self.n_agents > common::config::MAX_AGENTS {
            return Err(value_error(format!(
                "n_agents: at most {} agents, not {}",
                common::config::MAX_AGENTS,
                self.n_agents
            )));
        }
        Ok(LanesConfig {
            env: EnvConfig {
                n_agents: self.n_agents,
                n_landmarks: self.n_landmarks,
                shared_reward: self.shared_reward,
                self_collision: self.self_collision,
                observation: observation_of(self.observation)?,
            },
            num_envs: self.num_envs,
            max_cycles: self.max_cycles,
            autoreset: autoreset_of(self.autoreset)?,
        })
    }
}

#[pymethods]
impl VecEnv {
    /// `num_envs` worlds reset from the reset stream of `intentions evaluate --seed seed`.
    #[new]
    #[pyo3(signature = (num_envs, seed, *, n_agents=3, n_landmarks=3, max_cycles=25,
        autoreset="next_step", observation="code18", shared_reward=false, self_collision=true,
        float32=false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        num_envs: usize,
        seed: u64,
        n_agents: usize,
        n_landmarks: usize,
        max_cycles: usize,
        autoreset: &str,
        observation: &str,
        shared_reward: bool,
        self_collision: bool,
        float32: bool,
    ) -> PyResult<Self> {
        let options = Options {
            num_envs,
            n_agents,
            n_landmarks,
            max_cycles,
            autoreset,
            observation,
            shared_reward,
            self_collision,
        };
        Ok(Self {
            lanes: Lanes::new(options.config()?, seed),
            float32,
        })
    }

    /// Lanes E.
    #[getter]
    fn num_envs(&self) -> usize {
        self.lanes.config().num_envs
    }

    /// Agents per world.
    #[getter]
    fn n_agents(&self) -> usize {
        self.lanes.config().env.n_agents
    }

    /// Landmarks per world.
    #[getter]
    fn n_landmarks(&self) -> usize {
        self.lanes.config().env.n_landmarks
    }

    /// Length of one agent's observation.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.lanes.config().env.obs_dim()
    }

    /// Steps after which an episode is truncated.
    #[getter]
    fn max_cycles(&self) -> usize {
        self.lanes.config().max_cycles
    }

    /// Steps taken in each lane's current episode.
    #[getter]
    fn steps(&self) -> Vec<usize> {
        self.lanes.steps().to_vec()
    }

    /// Resets every lane (from the stream of `seed`, or from where the stream is); the observations.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> PyResult<Bound<'py, PyAny>> {
        let lanes = &mut self.lanes;
        py.detach(|| lanes.reset(seed));
        self.observe(py)
    }

    /// The current observations, `(E, n, obs_dim)`.
    fn observe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        if self.float32 {
            observe_as::<f32>(&self.lanes, py)
        } else {
            observe_as::<f64>(&self.lanes, py)
        }
    }

    /// One step of every lane: `(obs, rewards, terminated, truncated, info)`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let borrowed = self.borrow_actions(actions)?;
        let actions = borrowed.actions()?;
        self.lanes.check(actions).map_err(lane_error)?;
        if self.float32 {
            step_as::<f32>(&mut self.lanes, py, actions)
        } else {
            step_as::<f64>(&mut self.lanes, py, actions)
        }
    }

    /// Places lane `env`'s agents (at rest) and landmarks; restarts its step count.
    fn set_state(
        &mut self,
        env: usize,
        agents: Vec<[f64; 2]>,
        landmarks: Vec<[f64; 2]>,
    ) -> PyResult<()> {
        if agents
            .iter()
            .chain(&landmarks)
            .flatten()
            .any(|x| !x.is_finite())
        {
            return Err(value_error("set_state: positions must be finite numbers"));
        }
        self.lanes
            .set_state(env, &agents, &landmarks)
            .map_err(lane_error)
    }

    /// Positions and velocities of the agents, `(E, n, 2)` each, and the landmarks, `(E, m, 2)`.
    fn world<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let worlds = self.lanes.worlds();
        let flat = |f: &dyn Fn(&mpe::SimpleSpread) -> Vec<f64>| {
            worlds.iter().flat_map(f).collect::<Vec<f64>>()
        };
        let (e, n, m) = (worlds.len(), self.n_agents(), self.n_landmarks());
        let pos = flat(&|w| w.agents().iter().flat_map(|a| a.pos).collect());
        let vel = flat(&|w| w.agents().iter().flat_map(|a| a.vel).collect());
        let landmarks = flat(&|w| w.landmarks().iter().flatten().copied().collect());
        let out = PyDict::new(py);
        out.set_item("pos", PyArray1::from_vec(py, pos).reshape([e, n, 2])?)?;
        out.set_item("vel", PyArray1::from_vec(py, vel).reshape([e, n, 2])?)?;
        out.set_item(
            "landmarks",
            PyArray1::from_vec(py, landmarks).reshape([e, m, 2])?,
        )?;
        Ok(out)
    }
}

fn busy(_: numpy::BorrowError) -> PyErr {
    value_error("actions: the array is being written elsewhere")
}

impl VecEnv {
    /// The action array as a slice of one of the accepted dtypes, its shape checked.
    fn borrow_actions<'py>(&self, actions: &Bound<'py, PyAny>) -> PyResult<Borrowed<'py>> {
        let (e, n) = (self.num_envs(), self.n_agents());
        let shape_error = |expected: String, found: &[usize]| {
            value_error(format!(
                "actions: expected shape {expected}, got {:?}",
                found
            ))
        };
        if let Ok(a) = actions.cast::<PyArrayDyn<i64>>() {
            if a.shape() != [e, n] {
                return Err(shape_error(format!("({e}, {n})"), a.shape()));
            }
            return Ok(Borrowed::Discrete(a.try_readonly().map_err(busy)?));
        }
        let continuous_shape = [e, n, ACTION_DIM];
        if let Ok(a) = actions.cast::<PyArrayDyn<f32>>() {
            if a.shape() != continuous_shape {
                return Err(shape_error(format!("({e}, {n}, 5)"), a.shape()));
            }
            return Ok(Borrowed::F32(a.try_readonly().map_err(busy)?));
        }
        if let Ok(a) = actions.cast::<PyArrayDyn<f64>>() {
            if a.shape() != continuous_shape {
                return Err(shape_error(format!("({e}, {n}, 5)"), a.shape()));
            }
            return Ok(Borrowed::F64(a.try_readonly().map_err(busy)?));
        }
        Err(value_error(format!(
            "actions: expected a numpy array of float32 or float64 (continuous) or int64 (discrete), got {}",
            actions.get_type().name()?
        )))
    }
}

fn observe_as<'py, T: Element + ObsScalar>(
    lanes: &Lanes,
    py: Python<'py>,
) -> PyResult<Bound<'py, PyAny>> {
    let c = lanes.config();
    let obs = PyArray3::<T>::zeros(py, [c.num_envs, c.env.n_agents, c.env.obs_dim()], false);
    {
        let mut rw = obs.readwrite();
        let slice = rw.as_slice_mut().expect("a new array is contiguous");
        lanes.observe(slice);
    }
    Ok(obs.into_any())
}

/// The fresh numpy arrays one step fills (shapes in `mpe::vec_env`).
struct StepArrays<'py, T: Element> {
    obs: Bound<'py, PyArray3<T>>,
    rewards: Bound<'py, PyArray2<f64>>,
    terminated: Bound<'py, PyArray1<bool>>,
    truncated: Bound<'py, PyArray1<bool>>,
    collisions: Bound<'py, PyArray2<i32>>,
    min_dists: Bound<'py, PyArray1<f64>>,
    occupied: Bound<'py, PyArray1<i32>>,
    cover: Bound<'py, PyArray3<bool>>,
    final_obs: Option<Bound<'py, PyArray3<T>>>,
}

impl<'py, T: Element> StepArrays<'py, T> {
    fn new(py: Python<'py>, c: &LanesConfig) -> Self {
        let (e, n, m, d) = (
            c.num_envs,
            c.env.n_agents,
            c.env.n_landmarks,
            c.env.obs_dim(),
        );
        Self {
            obs: PyArray3::zeros(py, [e, n, d], false),
            rewards: PyArray2::zeros(py, [e, n], false),
            terminated: PyArray1::zeros(py, e, false),
            truncated: PyArray1::zeros(py, e, false),
            collisions: PyArray2::zeros(py, [e, n], false),
            min_dists: PyArray1::zeros(py, e, false),
            occupied: PyArray1::zeros(py, e, false),
            cover: PyArray3::zeros(py, [e, n, m], false),
            final_obs: (c.autoreset == Autoreset::SameStep)
                .then(|| PyArray3::zeros(py, [e, n, d], false)),
        }
    }

    /// `(obs, rewards, terminated, truncated, info)`, Gymnasium's order.
    fn into_tuple(self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let info = PyDict::new(py);
        info.set_item("collisions", self.collisions)?;
        info.set_item("min_dists", self.min_dists)?;
        info.set_item("occupied", self.occupied)?;
        info.set_item("cover", self.cover)?;
        if let Some(final_obs) = self.final_obs {
            info.set_item("final_obs", final_obs)?;
            info.set_item(
                "_final_obs",
                PyArray1::from_vec(py, self.truncated.to_vec()?),
            )?;
        }
        PyTuple::new(
            py,
            [
                self.obs.into_any(),
                self.rewards.into_any(),
                self.terminated.into_any(),
                self.truncated.into_any(),
                info.into_any(),
            ],
        )
    }
}

/// Steps `lanes` with the GIL released, into freshly allocated numpy arrays.
fn step_as<'py, T: Element + ObsScalar + Send>(
    lanes: &mut Lanes,
    py: Python<'py>,
    actions: Actions<'_>,
) -> PyResult<Bound<'py, PyTuple>> {
    let arrays = StepArrays::<T>::new(py, lanes.config());
    {
        let a = &arrays;
        let (mut o, mut r, mut te, mut tr) = (
            a.obs.readwrite(),
            a.rewards.readwrite(),
            a.terminated.readwrite(),
            a.truncated.readwrite(),
        );
        let (mut co, mut md, mut oc, mut cv) = (
            a.collisions.readwrite(),
            a.min_dists.readwrite(),
            a.occupied.readwrite(),
            a.cover.readwrite(),
        );
        let mut fo = a.final_obs.as_ref().map(|f| f.readwrite());
        let contiguous = "a new array is contiguous";
        let mut buffers = StepBuffers {
            obs: o.as_slice_mut().expect(contiguous),
            rewards: r.as_slice_mut().expect(contiguous),
            terminated: te.as_slice_mut().expect(contiguous),
            truncated: tr.as_slice_mut().expect(contiguous),
            collisions: co.as_slice_mut().expect(contiguous),
            min_dists: md.as_slice_mut().expect(contiguous),
            occupied: oc.as_slice_mut().expect(contiguous),
            cover: cv.as_slice_mut().expect(contiguous),
            final_obs: fo.as_mut().map(|f| f.as_slice_mut().expect(contiguous)),
        };
        py.detach(|| lanes.step(actions, &mut buffers));
    }
    arrays.into_tuple(py)
}
