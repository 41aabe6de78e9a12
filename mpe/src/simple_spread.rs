//! Paper-era MPE `simple_spread` ("cooperative navigation"), reference §1.
//!
//! This is the environment of openai/multiagent-particle-envs at `17fd2f7`, the version the paper ran on,
//! in `f64` like the original NumPy code. One step, for agent i with action a ∈ R⁵ (§1.3–1.4):
//!
//! ```text
//! u_i   = 5 · (a₁ − a₂, a₃ − a₄)                                   action force
//! f_ab  = 100 · k·softplus(−(d − 0.3)/k) · (p_a − p_b)/d,  k = 1e-3  soft contact, every agent pair a < b
//! v_i' = 0.75 · v_i + 0.1 · F_i                                      velocity first (semi-implicit Euler)
//! p_i' = p_i + 0.1 · v_i'                                            then position, with the new velocity
//! ```
//!
//! Reward (§1.6, paper-era, not shared): `r_i = −Σ_l min_j ‖p_j − L_l‖ − Σ_j [‖p_j − p_i‖ < 0.3]`, where the
//! collision sum includes j = i (the self-collision quirk: −1 every step). Observation (§1.5), 18 values for
//! 3 agents: `[v_i, p_i, L_l − p_i for each l, p_j − p_i for j ≠ i, c_j = 0 for j ≠ i]`.
//!
//! The number of agents and landmarks is a parameter; the loops are over runtime counts that are tiny,
//! and every buffer is allocated once at construction, so a step never allocates.

use rand::Rng;
use serde::{Deserialize, Serialize};

use rng::uniform_f64;

/// Agent radius (§1.1). Two agents collide when their centres are closer than `2 · AGENT_SIZE`.
pub const AGENT_SIZE: f64 = 0.15;
/// Simulation time step.
pub const DT: f64 = 0.1;
/// Velocity damping per step.
pub const DAMPING: f64 = 0.25;
/// Contact force constant.
pub const CONTACT_FORCE: f64 = 1e2;
/// Contact margin k of the softplus penetration.
pub const CONTACT_MARGIN: f64 = 1e-3;
/// Action sensitivity: force = 5 · (a₁ − a₂, a₃ − a₄).
pub const SENSITIVITY: f64 = 5.0;
/// A landmark is occupied ("covered") when some agent centre is strictly closer than this.
pub const OCCUPIED_RADIUS: f64 = 0.1;
/// Episode length used by the training loop (the environment itself never ends an episode).
pub const EPISODE_LEN: usize = 25;
/// Length of one agent's action vector: no-op, +x, −x, +y, −y.
pub const ACTION_DIM: usize = 5;
/// Width of the (always zero) communication state of a silent agent.
const COMM_DIM: usize = 2;

/// Which observation vector the agents receive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ObservationLayout {
    /// What the code feeds: 18 values for 3 agents, ending in the 4 always-zero comm slots (§1.5).
    #[default]
    Code18,
    /// What the paper describes: the same without the comm slots (14 values for 3 agents).
    Paper14,
}

/// Everything that defines one environment. The defaults are the paper's environment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvConfig {
    /// Number of agents (3 in the paper).
    pub n_agents: usize,
    /// Number of landmarks (3 in the paper).
    pub n_landmarks: usize,
    /// Post-July-2018 MPE: every agent receives the sum of all agents' rewards. Off in the paper.
    pub shared_reward: bool,
    /// Count the agent itself in its collision penalty and benchmark count (the paper-era quirk). On in the paper.
    pub self_collision: bool,
    /// Observation layout.
    pub observation: ObservationLayout,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            n_agents: 3,
            n_landmarks: 3,
            shared_reward: false,
            self_collision: true,
            observation: ObservationLayout::Code18,
        }
    }
}

impl EnvConfig {
    /// Length of one agent's observation: 4 + 2·landmarks + 2·(agents − 1) [+ 2·(agents − 1) comm].
    pub fn obs_dim(&self) -> usize {
        let others = self.n_agents.saturating_sub(1);
        let comm = match self.observation {
            ObservationLayout::Code18 => COMM_DIM * others,
            ObservationLayout::Paper14 => 0,
        };
        4 + 2 * self.n_landmarks + 2 * others + comm
    }

    /// Width of the centralised critic's input: all observations, then all actions.
    pub fn critic_input_dim(&self) -> usize {
        self.n_agents * (self.obs_dim() + ACTION_DIM)
    }
}

/// Position and velocity of one agent.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Body {
    /// Centre `[x, y]`, world units.
    pub pos: [f64; 2],
    /// Velocity `[x, y]`, world units per second (reference §1.4 integrates it with dt = 0.1).
    pub vel: [f64; 2],
}

/// The per-agent benchmark values of the last step (§1.7), plus the rewards.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StepOutcome {
    /// Reward of each agent.
    pub rewards: Vec<f64>,
    /// Agents colliding with each agent, itself included when `self_collision` is on.
    pub collisions: Vec<u32>,
    /// Σ over landmarks of the distance to the closest agent (the same for every agent).
    pub min_dists: f64,
    /// Landmarks with an agent centre strictly within 0.1.
    pub occupied: u32,
}

/// The simple_spread world: agents, fixed landmarks, and the values of the last step.
#[derive(Debug, Clone)]
pub struct SimpleSpread {
    config: EnvConfig,
    agents: Vec<Body>,
    landmarks: Vec<[f64; 2]>,
    /// Scratch: total force on each agent during a step.
    forces: Vec<[f64; 2]>,
    outcome: StepOutcome,
}

/// Euclidean distance, summed in the order of `np.sqrt(np.sum(np.square(a - b)))`.
#[inline(always)]
fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    let dx = a[0] - b[0];
    let dy = a[1] - b[1];
    (dx * dx + dy * dy).sqrt()
}

/// `np.logaddexp(0, x)`: a softplus that neither overflows nor loses small values.
#[inline(always)]
fn softplus(x: f64) -> f64 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

impl SimpleSpread {
    /// A world with every agent and landmark at the origin; call [`Self::reset`] or [`Self::set_state`].
    pub fn new(config: EnvConfig) -> Self {
        assert!(
            config.n_agents >= 1,
            "simple_spread needs at least one agent"
        );
        Self {
            config,
            agents: vec![Body::default(); config.n_agents],
            landmarks: vec![[0.0; 2]; config.n_landmarks],
            forces: vec![[0.0; 2]; config.n_agents],
            outcome: StepOutcome {
                rewards: vec![0.0; config.n_agents],
                collisions: vec![0; config.n_agents],
                min_dists: 0.0,
                occupied: 0,
            },
        }
    }

    /// The world's configuration.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    /// The agents, in env-agent order.
    pub fn agents(&self) -> &[Body] {
        &self.agents
    }

    /// The landmark centres `[x, y]`, fixed for the episode.
    pub fn landmarks(&self) -> &[[f64; 2]] {
        &self.landmarks
    }

    /// Rewards and benchmark values of the last step.
    pub fn outcome(&self) -> &StepOutcome {
        &self.outcome
    }

    /// §1.2: every agent's position ~ U(−1, 1)² in index order (velocity 0), then every landmark's.
    pub fn reset(&mut self, rng: &mut impl Rng) {
        for agent in &mut self.agents {
            agent.pos = [uniform_f64(rng, -1.0, 1.0), uniform_f64(rng, -1.0, 1.0)];
            agent.vel = [0.0; 2];
        }
        for landmark in &mut self.landmarks {
            *landmark = [uniform_f64(rng, -1.0, 1.0), uniform_f64(rng, -1.0, 1.0)];
        }
    }

    /// Place agents (at rest) and landmarks explicitly, as a fixture scenario does.
    pub fn set_state(&mut self, agent_pos: &[[f64; 2]], landmark_pos: &[[f64; 2]]) {
        assert_eq!(agent_pos.len(), self.config.n_agents);
        assert_eq!(landmark_pos.len(), self.config.n_landmarks);
        for (agent, &pos) in self.agents.iter_mut().zip(agent_pos) {
            *agent = Body { pos, vel: [0.0; 2] };
        }
        self.landmarks.copy_from_slice(landmark_pos);
    }

    /// One world step (§1.4) with `actions` = one 5-vector per agent, concatenated (`n_agents · 5` values),
    /// then the rewards and benchmark values of the new state (§1.6–1.7).
    pub fn step<A: Copy + Into<f64>>(&mut self, actions: &[A]) {
        let n = self.config.n_agents;
        assert_eq!(actions.len(), n * ACTION_DIM, "one 5-vector per agent");
        // 1. action force u = 5 · (a1 − a2, a3 − a4)
        for (force, a) in self.forces.iter_mut().zip(actions.chunks_exact(ACTION_DIM)) {
            let a: [f64; ACTION_DIM] = [
                a[0].into(),
                a[1].into(),
                a[2].into(),
                a[3].into(),
                a[4].into(),
            ];
            *force = [
                (0.0 + (a[1] - a[2])) * SENSITIVITY,
                (0.0 + (a[3] - a[4])) * SENSITIVITY,
            ];
        }
        // 2. soft contact forces on unordered agent pairs, in entity order (landmarks never collide)
        let dist_min = AGENT_SIZE + AGENT_SIZE;
        for a in 0..n {
            for b in a + 1..n {
                let pa = self.agents[a].pos;
                let pb = self.agents[b].pos;
                let delta = [pa[0] - pb[0], pa[1] - pb[1]];
                let dist = (delta[0] * delta[0] + delta[1] * delta[1]).sqrt();
                let penetration = softplus(-(dist - dist_min) / CONTACT_MARGIN) * CONTACT_MARGIN;
                let f = [
                    CONTACT_FORCE * delta[0] / dist * penetration,
                    CONTACT_FORCE * delta[1] / dist * penetration,
                ];
                self.forces[a] = [f[0] + self.forces[a][0], f[1] + self.forces[a][1]];
                self.forces[b] = [-f[0] + self.forces[b][0], -f[1] + self.forces[b][1]];
            }
        }
        // 3. integrate: velocity first, then position with the new velocity (mass 1, no speed cap)
        for (agent, force) in self.agents.iter_mut().zip(&self.forces) {
            for d in 0..2 {
                agent.vel[d] *= 1.0 - DAMPING;
                agent.vel[d] += (force[d] / 1.0) * DT;
                agent.pos[d] += agent.vel[d] * DT;
            }
        }
        self.score();
    }

    /// Rewards and benchmark values of the current state (§1.6–1.7).
    fn score(&mut self) {
        let mut distance_term = 0.0;
        let mut occupied = 0;
        for &landmark in &self.landmarks {
            let closest = self
                .agents
                .iter()
                .map(|agent| distance(agent.pos, landmark))
                .fold(f64::INFINITY, f64::min);
            distance_term -= closest;
            if closest < OCCUPIED_RADIUS {
                occupied += 1;
            }
        }
        self.outcome.min_dists = -distance_term;
        self.outcome.occupied = occupied;
        let dist_min = AGENT_SIZE + AGENT_SIZE;
        let n = self.config.n_agents;
        for i in 0..n {
            let mut collisions = 0u32;
            for j in 0..n {
                let counts = j != i || self.config.self_collision;
                if counts && distance(self.agents[j].pos, self.agents[i].pos) < dist_min {
                    collisions += 1;
                }
            }
            self.outcome.collisions[i] = collisions;
            self.outcome.rewards[i] = distance_term - f64::from(collisions);
        }
        if self.config.shared_reward {
            let total: f64 = self.outcome.rewards.iter().sum();
            self.outcome.rewards.fill(total);
        }
    }

    /// Writes agent `i`'s observation (§1.5) into `out`, which must be `obs_dim` long.
    pub fn observe<T: ObsScalar>(&self, i: usize, out: &mut [T]) {
        assert_eq!(out.len(), self.config.obs_dim());
        let me = self.agents[i];
        let mut k = 0;
        let mut put = |x: f64| {
            out[k] = T::from_f64(x);
            k += 1;
        };
        put(me.vel[0]);
        put(me.vel[1]);
        put(me.pos[0]);
        put(me.pos[1]);
        for landmark in &self.landmarks {
            put(landmark[0] - me.pos[0]);
            put(landmark[1] - me.pos[1]);
        }
        for (j, other) in self.agents.iter().enumerate() {
            if j != i {
                put(other.pos[0] - me.pos[0]);
                put(other.pos[1] - me.pos[1]);
            }
        }
        if self.config.observation == ObservationLayout::Code18 {
            for _ in 0..COMM_DIM * (self.config.n_agents - 1) {
                put(0.0);
            }
        }
    }

    /// Writes every agent's observation, agent after agent, into `out` (`n_agents · obs_dim` values).
    pub fn observe_all<T: ObsScalar>(&self, out: &mut [T]) {
        let dim = self.config.obs_dim();
        for (i, chunk) in out.chunks_exact_mut(dim).enumerate() {
            self.observe(i, chunk);
        }
    }

    /// `cover[j][l]`: agent j's centre is strictly within 0.1 of landmark l (the per-agent target of §3.6),
    /// written row after row into `out` (`n_agents · n_landmarks` values).
    pub fn cover(&self, out: &mut [bool]) {
        let m = self.config.n_landmarks;
        assert_eq!(out.len(), self.config.n_agents * m);
        for (j, agent) in self.agents.iter().enumerate() {
            for (l, &landmark) in self.landmarks.iter().enumerate() {
                out[j * m + l] = distance(agent.pos, landmark) < OCCUPIED_RADIUS;
            }
        }
    }
}

/// A float type an observation can be written in: `f64` for the fixtures, `f32` for the networks.
pub trait ObsScalar: Copy {
    /// `x` rounded to this type.
    fn from_f64(x: f64) -> Self;
}

impl ObsScalar for f64 {
    fn from_f64(x: f64) -> Self {
        x
    }
}

impl ObsScalar for f32 {
    fn from_f64(x: f64) -> Self {
        x as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn observation_has_eighteen_values_for_three_agents_and_fourteen_in_the_paper_layout() {
        assert_eq!(EnvConfig::default().obs_dim(), 18);
        assert_eq!(EnvConfig::default().critic_input_dim(), 69);
        let paper = EnvConfig {
            observation: ObservationLayout::Paper14,
            ..EnvConfig::default()
        };
        assert_eq!(paper.obs_dim(), 14);
    }

    #[test]
    fn an_agent_alone_at_rest_is_penalised_for_colliding_with_itself() {
        let mut env = SimpleSpread::new(EnvConfig::default());
        env.set_state(
            &[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
            &[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
        );
        env.step(&[0.0f64; 15]);
        let out = env.outcome();
        assert_eq!(out.collisions, vec![1, 1, 1]);
        assert_eq!(out.occupied, 3);
        assert!((out.rewards[0] + 1.0).abs() < 1e-12);
        let no_self = EnvConfig {
            self_collision: false,
            ..EnvConfig::default()
        };
        let mut env = SimpleSpread::new(no_self);
        env.set_state(
            &[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
            &[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
        );
        env.step(&[0.0f64; 15]);
        assert_eq!(env.outcome().collisions, vec![0, 0, 0]);
    }

    #[test]
    fn shared_reward_gives_every_agent_the_sum() {
        let cfg = EnvConfig {
            shared_reward: true,
            ..EnvConfig::default()
        };
        let mut env = SimpleSpread::new(cfg);
        env.set_state(
            &[[0.0, 0.0], [0.1, 0.0], [0.9, 0.9]],
            &[[0.5, 0.5], [-0.5, 0.5], [0.0, -0.5]],
        );
        env.step(&[0.2f64; 15]);
        let r = &env.outcome().rewards;
        assert!(r.iter().all(|&x| x == r[0]));
        let per_agent = {
            let mut e = SimpleSpread::new(EnvConfig::default());
            e.set_state(
                &[[0.0, 0.0], [0.1, 0.0], [0.9, 0.9]],
                &[[0.5, 0.5], [-0.5, 0.5], [0.0, -0.5]],
            );
            e.step(&[0.2f64; 15]);
            e.outcome().rewards.iter().sum::<f64>()
        };
        assert!((r[0] - per_agent).abs() < 1e-12);
    }

    #[test]
    fn four_agents_and_five_landmarks_work() {
        let cfg = EnvConfig {
            n_agents: 4,
            n_landmarks: 5,
            ..EnvConfig::default()
        };
        assert_eq!(cfg.obs_dim(), 4 + 10 + 6 + 6);
        let mut env = SimpleSpread::new(cfg);
        let mut rng = rng::stream(7, rng::Stream::Environment, 0);
        env.reset(&mut rng);
        env.step(&[0.1f32; 20]);
        let mut obs = vec![0.0f32; 4 * cfg.obs_dim()];
        env.observe_all(&mut obs);
        assert!(obs.iter().all(|x| x.is_finite()));
        assert_eq!(env.outcome().rewards.len(), 4);
    }
}
