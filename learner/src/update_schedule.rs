//! The learner: replay, the trainers and the update schedule of reference §2.5.
//!
//! After every received transition the global step counter t advances; when the buffer holds at least
//! `min_replay` transitions and t is a multiple of `update_every`, an update round runs. What a round
//! is depends on the scheme (reference §3.1–3.4, docs/schemes.md):
//!
//! ```text
//! vanilla        for k in 0..n:  update T_k, roles vanilla(k)
//! shuffle        for k in 0..n:  update T_k, roles shuffle(k, σ), σ = list order after the last step
//! shared once    update the one trainer from agent 0's view (slot 0, r_0), target actors all shared
//! shared all     for k in 0..n:  update the shared networks from slot k with T_k's Adam state
//! ensemble       for i in 0..n, for m in 0..K:  m_j ~ U{0..K−1} for every j (target members),
//!                update T_{i·K+m} with r_i, slot i, target actor of slot j = T_{j·K+m_j}
//! population     for l in 0..L:  update learner l from its own view (`SlotData::Ego`): its slot
//!                first, its reward; a' of a partner's slot = the partner's recorded next action
//! ```
//!
//! Updates are sequential: a trainer already sees the soft-updated target actors of those before it.

use common::checkpoint::{
    AgentState, Checkpoint, IntentionHead, Progress, SavedRollout, TrainRngs,
};
use common::config::{RunConfig, Scheme, SharedUpdates, ShuffleOrdering};
use common::seating::{n_acting, n_trainers};
use common::transition::TransitionLayout;
use nn::Mlp;
use nn::adam::AdamConfig;
use nn::kernel::Isa;
use nn::thread_pool::Pool;
use rng::{ProjectRng, Stream, below, stream};

use crate::maddpg::{
    NetShapes, SlotData, UpdateRngs, UpdateRoles, UpdateStats, UpdateWorkspace, new_agent,
    update_trainer,
};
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
    /// The ensemble's target-member picks.
    member_rng: ProjectRng,
    /// Shuffle: the trainer list order after the last stored step (`next_trainer` of its record).
    order: Vec<usize>,
    steps: u64,
    update_rounds: u64,
    /// Worker threads for the matrix products (none: this thread alone).
    pool: Option<Pool>,
}

impl Learner {
    /// A fresh learner for `config` (validated by the caller).
    pub fn new(config: RunConfig) -> Self {
        let seed = config.train.seed;
        let shapes = NetShapes::new(&config.env, config.maddpg.hidden);
        let adam = AdamConfig {
            lr: config.maddpg.lr,
            ..AdamConfig::default()
        };
        let shared = config.train.scheme == Scheme::Shared;
        // Shared-all: n Adam states on one set of networks, so every copy starts from trainer 0's.
        let head = IntentionHead::shape(&config.env, config.maddpg.hidden);
        let with_head = config.intention.is_some();
        let agents = (0..n_trainers(&config) as u64)
            .map(|i| AgentState {
                intention: with_head.then(|| IntentionHead::new(head, adam)),
                ..new_agent(shapes, adam, seed, if shared { 0 } else { i })
            })
            .collect();
        Self::from_parts(
            config,
            agents,
            stream(seed, Stream::Replay, 0),
            stream(seed, Stream::UpdateNoise, 0),
            stream(seed, Stream::TargetMembers, 0),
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
            checkpoint.rngs.target_members,
            checkpoint.progress,
        )
    }

    fn from_parts(
        config: RunConfig,
        agents: Vec<AgentState>,
        replay_rng: ProjectRng,
        noise_rng: ProjectRng,
        member_rng: ProjectRng,
        progress: Progress,
    ) -> Self {
        assert_eq!(
            agents.len(),
            n_trainers(&config),
            "a trainer list of another scheme"
        );
        let layout = TransitionLayout::for_run(&config);
        Self {
            member_rng,
            order: (0..config.env.n_agents).collect(),
            replay: Replay::new(layout, config.maddpg.replay_capacity),
            workspace: workspace(&config),
            agents,
            replay_rng,
            noise_rng,
            steps: progress.steps,
            update_rounds: progress.update_rounds,
            pool: None,
            config,
        }
    }

    /// The run's configuration.
    pub fn config(&self) -> &RunConfig {
        &self.config
    }

    /// Every trainer's state, in the learner's order (`common::seating::n_trainers`).
    pub fn agents(&self) -> &[AgentState] {
        &self.agents
    }

    /// The online actors that act, in trainer order (shared: the one shared actor).
    pub fn actors(&self) -> impl Iterator<Item = &Mlp> {
        self.agents
            .iter()
            .take(n_acting(&self.config))
            .map(|a| &a.actor)
    }

    /// Environment steps stored: the global step counter t of reference §2.5.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Update rounds run (a round updates every trainer once, reference §2.5).
    pub fn update_rounds(&self) -> u64 {
        self.update_rounds
    }

    /// Transitions in the replay buffer (at most `maddpg.replay_capacity`).
    pub fn replay_len(&self) -> usize {
        self.replay.len()
    }

    /// Stores one transition of actor 0 ([`Self::observe_from`]).
    pub fn observe(&mut self, record: &[f32]) -> Option<RoundStats> {
        self.observe_from(0, record)
    }

    /// Stores one transition of actor `source` (whose records arrive in order), advances t, and runs
    /// an update round when it is due.
    pub fn observe_from(&mut self, source: usize, record: &[f32]) -> Option<RoundStats> {
        self.replay.push_from(source, record);
        if self.config.train.scheme == Scheme::Shuffle {
            let next = &record[self.replay.layout().next_trainer()];
            for (o, &t) in self.order.iter_mut().zip(next) {
                *o = t as usize;
            }
        }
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

    /// One update round of the scheme (module docs).
    pub fn update_round(&mut self) -> RoundStats {
        let n = self.config.env.n_agents;
        let options = self.config.scheme_options;
        let mut trainers = Vec::with_capacity(self.agents.len());
        match self.config.train.scheme {
            Scheme::Vanilla => {
                for k in 0..n {
                    trainers.push(self.update(k, &UpdateRoles::vanilla(k, n)));
                }
            }
            Scheme::Shuffle => {
                let published = options.shuffle_ordering == ShuffleOrdering::Published;
                for k in 0..n {
                    let roles = UpdateRoles::shuffle(k, &self.order, published);
                    trainers.push(self.update(k, &roles));
                }
            }
            Scheme::Shared => match options.shared_updates {
                SharedUpdates::Once => trainers.push(self.update(0, &shared_roles(0, 0, n))),
                SharedUpdates::All => {
                    for k in 0..n {
                        trainers.push(self.update(k, &shared_roles(k, k, n)));
                        self.share_networks_of(k);
                    }
                }
            },
            Scheme::Ensemble => {
                let size = options.ensemble_size;
                for i in 0..n {
                    for m in 0..size {
                        let target_actor_of = (0..n)
                            .map(|j| j * size + below(&mut self.member_rng, size))
                            .collect();
                        let roles = UpdateRoles {
                            own_slot: i,
                            reward_of: i,
                            target_actor_of,
                            data: SlotData::EnvOrder,
                        };
                        trainers.push(self.update(i * size + m, &roles));
                    }
                }
            }
            Scheme::Population => {
                let learners = self.agents.len();
                for l in 0..learners {
                    let roles = UpdateRoles {
                        own_slot: 0,
                        reward_of: l,
                        target_actor_of: vec![l; n],
                        data: SlotData::Ego {
                            learner: l,
                            learners,
                        },
                    };
                    trainers.push(self.update(l, &roles));
                }
            }
        }
        self.update_rounds += 1;
        RoundStats { trainers }
    }

    fn update(&mut self, trainer: usize, roles: &UpdateRoles) -> UpdateStats {
        let mut update = || {
            update_trainer(
                &mut self.agents,
                trainer,
                roles,
                &self.config.maddpg,
                &self.replay,
                &mut self.workspace,
                &mut UpdateRngs {
                    replay: &mut self.replay_rng,
                    noise: &mut self.noise_rng,
                },
            )
        };
        match &self.pool {
            Some(pool) => pool.install(update),
            None => update(),
        }
    }

    /// Splits the forward and backward passes and the matrix products of every update over
    /// `threads` threads (this one and `threads − 1` workers, worker t pinned to `cores[t]` when
    /// given). The results are bit-identical for every thread count (`nn::kernel`,
    /// `nn::Mlp::forward`).
    pub fn set_threads(&mut self, threads: usize, cores: &[usize]) {
        self.pool = (threads > 1).then(|| Pool::new(threads, cores, Isa::selected()));
    }

    /// Shared-all: trainer k just updated the shared networks; every other trainer's copy follows.
    fn share_networks_of(&mut self, k: usize) {
        let (before, rest) = self.agents.split_at_mut(k);
        let (source, after) = rest.split_first_mut().expect("k is a trainer");
        for other in before.iter_mut().chain(after) {
            other
                .actor
                .params_mut()
                .copy_from_slice(source.actor.params());
            other
                .critic
                .params_mut()
                .copy_from_slice(source.critic.params());
            other
                .target_actor
                .params_mut()
                .copy_from_slice(source.target_actor.params());
            other
                .target_critic
                .params_mut()
                .copy_from_slice(source.target_critic.params());
            if let (Some(to), Some(from)) = (other.intention.as_mut(), source.intention.as_ref()) {
                to.head.params_mut().copy_from_slice(from.head.params());
            }
        }
    }

    /// The checkpoint of the current state; `episodes` and the actors' rollouts (streams, pending
    /// seatings, episode boundaries; index = actor id) come from the actor side.
    pub fn checkpoint(&self, episodes: u64, rollouts: &[SavedRollout]) -> Checkpoint {
        Checkpoint {
            config: self.config.clone(),
            progress: Progress {
                episodes,
                steps: self.steps,
                update_rounds: self.update_rounds,
            },
            agents: self.agents.clone(),
            rngs: TrainRngs {
                replay: self.replay_rng.clone(),
                update_noise: self.noise_rng.clone(),
                target_members: self.member_rng.clone(),
                rollouts: rollouts.iter().map(|r| r.rngs.clone()).collect(),
                seatings: rollouts.iter().map(|r| r.seating.clone()).collect(),
                episode_starts: rollouts.iter().map(|r| r.at_episode_start).collect(),
            },
        }
    }

    /// The replay buffer.
    pub fn replay(&self) -> &Replay {
        &self.replay
    }

    /// Replaces the (empty) replay buffer of a resumed learner with a saved one.
    pub fn set_replay(&mut self, replay: Replay) {
        assert_eq!(
            replay.layout(),
            self.replay.layout(),
            "saved replay of another layout"
        );
        self.replay = replay;
    }
}

/// Shared: trainer `k` updates the shared networks from slot `slot` (its reward); every target action
/// comes from the shared target actor (trainer k's copy, equal to all others).
/// The update buffers of `config`'s networks and batch, with the intention objective's when it has it.
fn workspace(config: &RunConfig) -> UpdateWorkspace {
    let shapes = NetShapes::new(&config.env, config.maddpg.hidden);
    let ws = UpdateWorkspace::new(&config.env, shapes, config.maddpg.batch_size);
    match config.intention {
        Some(intention) => ws.with_intention(
            IntentionHead::shape(&config.env, config.maddpg.hidden),
            intention.weight,
        ),
        None => ws,
    }
}

fn shared_roles(k: usize, slot: usize, n: usize) -> UpdateRoles {
    UpdateRoles {
        own_slot: slot,
        reward_of: slot,
        target_actor_of: vec![k; n],
        data: SlotData::EnvOrder,
    }
}
