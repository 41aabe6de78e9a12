//! Many paper-era simple_spread worlds stepped together, with Gymnasium's auto-reset conventions: the
//! logic behind the Python package's `VecEnv` and `parallel_env` (python/, docs/python.md).
//!
//! Every lane's resets come, in lane order, from one stream: `stream(seed, Evaluation, 0)`, the
//! reset stream of `intentions evaluate --seed SEED` (`evaluator::evaluate`). The k-th reset drawn
//! is therefore the start of the k-th episode that `intentions evaluate` plays with that seed.
//!
//! Shapes (E lanes, n agents, m landmarks, d = obs_dim):
//!
//! ```text
//! actions   E·n·5 reals (one 5-vector per agent: no-op, +x, −x, +y, −y), or E·n indices in 0..5
//! obs       E·n·d        rewards  E·n        collisions E·n       cover E·n·m
//! min_dists E            occupied E          terminated E (never) truncated E
//! ```

use crate::{ACTION_DIM, EnvConfig, ObsScalar, SimpleSpread};
use rng::{ProjectRng, Stream, stream};

/// What happens to a lane whose episode ended (Gymnasium's `AutoresetMode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Autoreset {
    /// The step after the one that ended the episode resets the lane and ignores its action; it
    /// returns the first observation, reward 0 and no termination or truncation (Gymnasium's default).
    NextStep,
    /// The step that ends the episode resets the lane at once and returns the first observation of
    /// the next one; the last observation of the ended episode goes to `final_obs`.
    SameStep,
    /// Never: an ended lane keeps stepping (truncated from then on) until [`Lanes::reset`].
    Disabled,
}

/// Everything that defines a set of lanes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LanesConfig {
    /// The world of every lane.
    pub env: EnvConfig,
    /// Lanes E (at least one).
    pub num_envs: usize,
    /// Steps after which an episode is truncated (25 in the paper).
    pub max_cycles: usize,
    /// What happens at the end of an episode.
    pub autoreset: Autoreset,
}

/// The actions of one step for every lane, as numpy hands them over.
#[derive(Debug, Clone, Copy)]
pub enum Actions<'a> {
    /// E·n·5 single-precision values.
    F32(&'a [f32]),
    /// E·n·5 double-precision values.
    F64(&'a [f64]),
    /// E·n action indices in 0..5 (the one-hot vector e_k).
    Discrete(&'a [i64]),
}

/// The arrays one step writes (lengths in the module docs).
#[derive(Debug)]
pub struct StepBuffers<'a, T> {
    /// Every agent's observation after the step.
    pub obs: &'a mut [T],
    /// Every agent's reward.
    pub rewards: &'a mut [f64],
    /// Always false: simple_spread has no terminal state.
    pub terminated: &'a mut [bool],
    /// The episode reached `max_cycles` steps.
    pub truncated: &'a mut [bool],
    /// Agents colliding with each agent, itself included with the self-collision quirk.
    pub collisions: &'a mut [i32],
    /// Σ over landmarks of the distance to the closest agent.
    pub min_dists: &'a mut [f64],
    /// Landmarks with an agent centre strictly within 0.1.
    pub occupied: &'a mut [i32],
    /// `cover[e, j, l]`: agent j is strictly within 0.1 of landmark l.
    pub cover: &'a mut [bool],
    /// Same-step mode: the last observation of an episode that ended in this step (else untouched).
    pub final_obs: Option<&'a mut [T]>,
}

/// A problem with the input of a step or a state, worded for the Python caller.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum LaneError {
    /// An action index outside 0..5.
    #[error("actions: discrete action {value} of env {env}, agent {agent} is not in 0..5")]
    BadIndex {
        /// The lane.
        env: usize,
        /// The agent.
        agent: usize,
        /// The value given.
        value: i64,
    },
    /// An array of the wrong length.
    #[error("{what}: expected {expected} values, got {found}")]
    Length {
        /// The argument.
        what: &'static str,
        /// Values needed.
        expected: usize,
        /// Values given.
        found: usize,
    },
    /// A lane index out of range.
    #[error("env {env} does not exist (num_envs = {num_envs})")]
    Lane {
        /// The index given.
        env: usize,
        /// Lanes there are.
        num_envs: usize,
    },
}

/// E worlds, their step counters and the shared reset stream.
#[derive(Debug, Clone)]
pub struct Lanes {
    config: LanesConfig,
    worlds: Vec<SimpleSpread>,
    steps: Vec<usize>,
    ended: Vec<bool>,
    resets: ProjectRng,
    /// One lane's joint action as f64 (discrete actions are turned into one-hot vectors here).
    joint: Vec<f64>,
}

/// The reset stream of `intentions evaluate --seed seed`.
pub fn reset_stream(seed: u64) -> ProjectRng {
    stream(seed, Stream::Evaluation, 0)
}

impl Lanes {
    /// `config.num_envs` lanes, reset from `reset_stream(seed)`.
    pub fn new(config: LanesConfig, seed: u64) -> Self {
        assert!(config.num_envs >= 1 && config.max_cycles >= 1);
        let mut lanes = Self {
            worlds: vec![SimpleSpread::new(config.env); config.num_envs],
            steps: vec![0; config.num_envs],
            ended: vec![false; config.num_envs],
            resets: reset_stream(seed),
            joint: vec![0.0; config.env.n_agents * ACTION_DIM],
            config,
        };
        lanes.reset(None);
        lanes
    }

    /// The configuration.
    pub fn config(&self) -> &LanesConfig {
        &self.config
    }

    /// The worlds, lane by lane.
    pub fn worlds(&self) -> &[SimpleSpread] {
        &self.worlds
    }

    /// Steps taken in each lane's current episode.
    pub fn steps(&self) -> &[usize] {
        &self.steps
    }

    /// Resets every lane in lane order, from `reset_stream(seed)` when a seed is given, else from
    /// where the stream is.
    pub fn reset(&mut self, seed: Option<u64>) {
        if let Some(seed) = seed {
            self.resets = reset_stream(seed);
        }
        for lane in 0..self.config.num_envs {
            self.reset_lane(lane);
        }
    }

    fn reset_lane(&mut self, lane: usize) {
        self.worlds[lane].reset(&mut self.resets);
        self.steps[lane] = 0;
        self.ended[lane] = false;
    }

    /// Places lane `env`'s agents (at rest) and landmarks, and restarts its step count.
    pub fn set_state(
        &mut self,
        env: usize,
        agents: &[[f64; 2]],
        landmarks: &[[f64; 2]],
    ) -> Result<(), LaneError> {
        let c = self.config;
        if env >= c.num_envs {
            return Err(LaneError::Lane {
                env,
                num_envs: c.num_envs,
            });
        }
        check_len("agents", 2 * c.env.n_agents, 2 * agents.len())?;
        check_len("landmarks", 2 * c.env.n_landmarks, 2 * landmarks.len())?;
        self.worlds[env].set_state(agents, landmarks);
        self.steps[env] = 0;
        self.ended[env] = false;
        Ok(())
    }

    /// Writes every lane's observations (`E·n·d` values).
    pub fn observe<T: ObsScalar>(&self, obs: &mut [T]) {
        let per_lane = self.config.env.n_agents * self.config.env.obs_dim();
        for (world, out) in self.worlds.iter().zip(obs.chunks_exact_mut(per_lane)) {
            world.observe_all(out);
        }
    }

    /// Checks `actions` (length, discrete indices) before anything moves.
    pub fn check(&self, actions: Actions<'_>) -> Result<(), LaneError> {
        let (e, n) = (self.config.num_envs, self.config.env.n_agents);
        match actions {
            Actions::F32(a) => check_len("actions", e * n * ACTION_DIM, a.len()),
            Actions::F64(a) => check_len("actions", e * n * ACTION_DIM, a.len()),
            Actions::Discrete(a) => {
                check_len("actions", e * n, a.len())?;
                match a.iter().position(|&k| !(0..ACTION_DIM as i64).contains(&k)) {
                    Some(i) => Err(LaneError::BadIndex {
                        env: i / n,
                        agent: i % n,
                        value: a[i],
                    }),
                    None => Ok(()),
                }
            }
        }
    }

    /// One step of every lane (after [`Self::check`]); see [`Autoreset`] for ended episodes.
    pub fn step<T: ObsScalar>(&mut self, actions: Actions<'_>, out: &mut StepBuffers<'_, T>) {
        let env = self.config.env;
        let (n, m, d) = (env.n_agents, env.n_landmarks, env.obs_dim());
        for lane in 0..self.config.num_envs {
            let obs = &mut out.obs[lane * n * d..(lane + 1) * n * d];
            out.terminated[lane] = false;
            if self.config.autoreset == Autoreset::NextStep && self.ended[lane] {
                self.reset_lane(lane);
                self.worlds[lane].observe_all(obs);
                out.rewards[lane * n..(lane + 1) * n].fill(0.0);
                out.collisions[lane * n..(lane + 1) * n].fill(0);
                out.min_dists[lane] = 0.0;
                out.occupied[lane] = 0;
                out.cover[lane * n * m..(lane + 1) * n * m].fill(false);
                out.truncated[lane] = false;
                continue;
            }
            self.step_lane(lane, actions);
            let world = &self.worlds[lane];
            let outcome = world.outcome();
            out.rewards[lane * n..(lane + 1) * n].copy_from_slice(&outcome.rewards);
            for (c, &k) in out.collisions[lane * n..(lane + 1) * n]
                .iter_mut()
                .zip(&outcome.collisions)
            {
                *c = k as i32;
            }
            out.min_dists[lane] = outcome.min_dists;
            out.occupied[lane] = outcome.occupied as i32;
            world.cover(&mut out.cover[lane * n * m..(lane + 1) * n * m]);
            world.observe_all(obs);
            let truncated = self.steps[lane] >= self.config.max_cycles;
            out.truncated[lane] = truncated;
            self.ended[lane] = truncated;
            if truncated && self.config.autoreset == Autoreset::SameStep {
                if let Some(final_obs) = out.final_obs.as_deref_mut() {
                    final_obs[lane * n * d..(lane + 1) * n * d].copy_from_slice(obs);
                }
                self.reset_lane(lane);
                self.worlds[lane].observe_all(obs);
            }
        }
    }

    /// Steps lane `lane` with its part of `actions`.
    fn step_lane(&mut self, lane: usize, actions: Actions<'_>) {
        let width = self.config.env.n_agents * ACTION_DIM;
        let world = &mut self.worlds[lane];
        match actions {
            Actions::F32(a) => world.step(&a[lane * width..(lane + 1) * width]),
            Actions::F64(a) => world.step(&a[lane * width..(lane + 1) * width]),
            Actions::Discrete(a) => {
                let n = self.config.env.n_agents;
                self.joint.fill(0.0);
                for (i, &k) in a[lane * n..(lane + 1) * n].iter().enumerate() {
                    self.joint[i * ACTION_DIM + k as usize] = 1.0;
                }
                world.step(&self.joint);
            }
        }
        self.steps[lane] += 1;
    }
}

fn check_len(what: &'static str, expected: usize, found: usize) -> Result<(), LaneError> {
    if expected == found {
        Ok(())
    } else {
        Err(LaneError::Length {
            what,
            expected,
            found,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lanes(num_envs: usize, autoreset: Autoreset) -> Lanes {
        let config = LanesConfig {
            env: EnvConfig::default(),
            num_envs,
            max_cycles: 3,
            autoreset,
        };
        Lanes::new(config, 7)
    }

    struct Owned {
        obs: Vec<f64>,
        rewards: Vec<f64>,
        terminated: Vec<bool>,
        truncated: Vec<bool>,
        collisions: Vec<i32>,
        min_dists: Vec<f64>,
        occupied: Vec<i32>,
        cover: Vec<bool>,
        final_obs: Vec<f64>,
    }

    impl Owned {
        fn new(e: usize) -> Self {
            Self {
                obs: vec![0.0; e * 54],
                rewards: vec![0.0; e * 3],
                terminated: vec![true; e],
                truncated: vec![false; e],
                collisions: vec![0; e * 3],
                min_dists: vec![0.0; e],
                occupied: vec![0; e],
                cover: vec![false; e * 9],
                final_obs: vec![0.0; e * 54],
            }
        }

        fn step(&mut self, lanes: &mut Lanes, actions: Actions<'_>) {
            lanes.check(actions).unwrap();
            lanes.step(
                actions,
                &mut StepBuffers {
                    obs: &mut self.obs,
                    rewards: &mut self.rewards,
                    terminated: &mut self.terminated,
                    truncated: &mut self.truncated,
                    collisions: &mut self.collisions,
                    min_dists: &mut self.min_dists,
                    occupied: &mut self.occupied,
                    cover: &mut self.cover,
                    final_obs: Some(&mut self.final_obs),
                },
            );
        }
    }

    #[test]
    fn lanes_reset_in_lane_order_from_the_evaluation_reset_stream() {
        let two = lanes(2, Autoreset::NextStep);
        let mut rng = reset_stream(7);
        for world in two.worlds() {
            let mut alone = SimpleSpread::new(EnvConfig::default());
            alone.reset(&mut rng);
            assert_eq!(world.agents(), alone.agents());
            assert_eq!(world.landmarks(), alone.landmarks());
        }
    }

    #[test]
    fn next_step_autoreset_truncates_then_resets_on_the_following_step() {
        let mut two = lanes(2, Autoreset::NextStep);
        let mut out = Owned::new(2);
        let a = vec![0.3f32; 2 * 15];
        for t in 1..=3 {
            out.step(&mut two, Actions::F32(&a));
            assert_eq!(out.truncated, vec![t == 3; 2]);
            assert_eq!(out.terminated, vec![false; 2]);
        }
        out.step(&mut two, Actions::F32(&a));
        assert_eq!(out.truncated, vec![false; 2]);
        assert_eq!(out.rewards, vec![0.0; 6]);
        assert_eq!(two.steps(), &[0, 0]);
        // the third reset of the stream starts lane 0's second episode
        let mut rng = reset_stream(7);
        let mut alone = SimpleSpread::new(EnvConfig::default());
        for _ in 0..3 {
            alone.reset(&mut rng);
        }
        assert_eq!(two.worlds()[0].agents(), alone.agents());
    }

    #[test]
    fn same_step_autoreset_keeps_the_last_observation_in_final_obs() {
        let mut one = lanes(1, Autoreset::SameStep);
        let mut out = Owned::new(1);
        let a = vec![1i64, 2, 3];
        let mut reference = lanes(1, Autoreset::Disabled);
        let mut expect = Owned::new(1);
        for _ in 0..3 {
            out.step(&mut one, Actions::Discrete(&a));
            expect.step(&mut reference, Actions::Discrete(&a));
        }
        assert!(out.truncated[0]);
        assert_eq!(out.final_obs, expect.obs);
        assert_ne!(out.obs, expect.obs);
        assert_eq!(one.steps(), &[0]);
    }

    #[test]
    fn discrete_actions_are_the_one_hot_vectors() {
        let mut discrete = lanes(1, Autoreset::Disabled);
        let mut continuous = lanes(1, Autoreset::Disabled);
        let (mut a, mut b) = (Owned::new(1), Owned::new(1));
        let mut one_hot = vec![0.0f64; 15];
        for (i, k) in [4usize, 0, 1].into_iter().enumerate() {
            one_hot[i * 5 + k] = 1.0;
        }
        a.step(&mut discrete, Actions::Discrete(&[4, 0, 1]));
        b.step(&mut continuous, Actions::F64(&one_hot));
        assert_eq!(a.obs, b.obs);
        assert_eq!(a.rewards, b.rewards);
    }

    #[test]
    fn bad_actions_and_states_are_refused_with_what_is_wrong() {
        let mut two = lanes(2, Autoreset::NextStep);
        assert_eq!(
            two.check(Actions::Discrete(&[0, 1, 2, 3, 5, 0])),
            Err(LaneError::BadIndex {
                env: 1,
                agent: 1,
                value: 5
            })
        );
        assert!(matches!(
            two.check(Actions::F32(&[0.0; 15])),
            Err(LaneError::Length { expected: 30, .. })
        ));
        assert!(two.set_state(2, &[[0.0; 2]; 3], &[[0.0; 2]; 3]).is_err());
        assert!(two.set_state(0, &[[0.0; 2]; 2], &[[0.0; 2]; 3]).is_err());
    }
}
