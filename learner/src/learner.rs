//! The learner: replay, the trainers and the update schedule of spec §2.5.
//!
//! After every received transition the global step counter t advances; when the buffer holds at least
//! `min_replay` transitions and t is a multiple of `update_every`, every trainer is updated once, in
//! list order (trainer k+1 already sees trainer k's soft-updated target actor).

use common::checkpoint::{AgentState, Checkpoint, Progress, RolloutRngs, TrainRngs};
use common::config::RunConfig;
use common::nn::Mlp;
use common::nn::adam::AdamConfig;
use common::rng::{ProjectRng, Stream, stream};
use common::transition::TransitionLayout;

use crate::maddpg::{NetShapes, UpdateRoles, UpdateStats, UpdateWorkspace, new_agent, update_trainer};
use crate::replay::Replay;

/// What one update round did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RoundStats {
    /// One entry per trainer, in update order.
    pub trainers: Vec<UpdateStats>,
}

/// The learner's whole state, and the buffers it works in.
#[derive(Debug)]
pub struct Learner {
    config: RunConfig,
    agents: Vec<AgentState>,
    replay: Replay,
    workspace: UpdateWorkspace,
    replay_rng: ProjectRng,
    noise_rng: ProjectRng,
    steps: u64,
    update_rounds: u64,
}

impl Learner {
    /// A fresh learner for `config` (validated by the caller).
    pub fn new(config: RunConfig) -> Self {
        let seed = config.train.seed;
        let shapes = NetShapes::new(&config.env, config.maddpg.hidden);
        let adam = AdamConfig { lr: config.maddpg.lr, ..AdamConfig::default() };
        let agents = (0..config.env.n_agents as u64).map(|i| new_agent(shapes, adam, seed, i)).collect();
        Self::from_parts(
            config,
            agents,
            stream(seed, Stream::Replay, 0),
            stream(seed, Stream::UpdateNoise, 0),
            Progress::default(),
        )
    }

    /// A learner restored from a checkpoint (its replay buffer starts empty).
    pub fn from_checkpoint(checkpoint: Checkpoint) -> Self {
        Self::from_parts(
            checkpoint.config,
            checkpoint.agents,
            checkpoint.rngs.replay,
            checkpoint.rngs.update_noise,
            checkpoint.progress,
        )
    }

    fn from_parts(
        config: RunConfig,
        agents: Vec<AgentState>,
        replay_rng: ProjectRng,
        noise_rng: ProjectRng,
        progress: Progress,
    ) -> Self {
        let shapes = NetShapes::new(&config.env, config.maddpg.hidden);
        let layout = TransitionLayout::new(&config.env);
        Self {
            replay: Replay::new(layout, config.maddpg.replay_capacity),
            workspace: UpdateWorkspace::new(&config.env, shapes, config.maddpg.batch_size),
            agents,
            replay_rng,
            noise_rng,
            steps: progress.steps,
            update_rounds: progress.update_rounds,
            config,
        }
    }

    pub fn config(&self) -> &RunConfig {
        &self.config
    }

    pub fn agents(&self) -> &[AgentState] {
        &self.agents
    }

    /// The online actors (what acting and evaluation use).
    pub fn actors(&self) -> impl Iterator<Item = &Mlp> {
        self.agents.iter().map(|a| &a.actor)
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    pub fn update_rounds(&self) -> u64 {
        self.update_rounds
    }

    pub fn replay_len(&self) -> usize {
        self.replay.len()
    }

    /// Stores one transition, advances t, and runs an update round when it is due.
    pub fn observe(&mut self, record: &[f32]) -> Option<RoundStats> {
        self.replay.push(record);
        self.steps += 1;
        let m = &self.config.maddpg;
        if self.replay.len() >= m.min_replay && self.steps.is_multiple_of(m.update_every) {
            Some(self.update_round())
        } else {
            None
        }
    }

    /// Stores one transition without advancing the schedule (benchmarks and tests).
    pub fn push_only(&mut self, record: &[f32]) {
        self.replay.push(record);
    }

    /// Updates every trainer once, in list order.
    pub fn update_round(&mut self) -> RoundStats {
        let n = self.agents.len();
        let trainers = (0..n)
            .map(|k| {
                update_trainer(
                    &mut self.agents,
                    k,
                    &UpdateRoles::vanilla(k, n),
                    &self.config.maddpg,
                    &self.replay,
                    &mut self.workspace,
                    &mut self.replay_rng,
                    &mut self.noise_rng,
                )
            })
            .collect();
        self.update_rounds += 1;
        RoundStats { trainers }
    }

    /// The checkpoint of the current state; `episodes` and the rollout streams come from the actor side.
    pub fn checkpoint(&self, episodes: u64, rollouts: Vec<RolloutRngs>) -> Checkpoint {
        Checkpoint {
            config: self.config.clone(),
            progress: Progress { episodes, steps: self.steps, update_rounds: self.update_rounds },
            agents: self.agents.clone(),
            rngs: TrainRngs { replay: self.replay_rng.clone(), update_noise: self.noise_rng.clone(), rollouts },
        }
    }

    pub fn replay(&self) -> &Replay {
        &self.replay
    }

    /// Replaces the (empty) replay buffer of a resumed learner with a saved one.
    pub fn set_replay(&mut self, replay: Replay) {
        assert_eq!(replay.layout(), self.replay.layout(), "saved replay of another layout");
        self.replay = replay;
    }
}
