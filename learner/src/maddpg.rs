//! The MADDPG update of reference §2.6, for one trainer k, written in the order of the reference.
//!
//! Every batch has B = 1024 columns. The critic input is `[o_0; …; o_{n−1}; a_0; …; a_{n−1}]`
//! (`n·(obs_dim + 5) × B`, all observations first, then all actions).
//!
//! ```text
//! idx ~ U{0..len−1}^B                                  trainer k's own indices
//! a'_j = softmax(π'_j(o'_j) + g)  for every slot j     target actions, sampled
//! y    = r_k + γ (1 − d_k) Q'_k(o', a')
//! L_Q  = mean_b (Q_k(o, a) − y)²                        → clip each tensor to 0.5 → Adam
//! â_k  = softmax(π_k(o_k) + g')                         reparameterised through the softmax
//! L_π  = −mean_b Q_k(o, a | slot k ← â_k) + 1e-3 · mean(ℓ_k²)   with the critic just updated
//! θ'_π ← 0.99 θ'_π + 0.01 θ_π,   θ'_Q ← 0.99 θ'_Q + 0.01 θ_Q
//! ```
//!
//! With the intention objective (`RunConfig::intention`, weight w) the actor's loss gains
//! w · L_I, the mean cross-entropy of trainer k's head on h₁(o_own) against the final landmarks of
//! the record slot whose observation o_own is ([`IntentionWorkspace`]); its gradient enters the
//! actor's backward pass at h₁, and the head takes its own clipped Adam step.

use std::ops::Range;

use common::checkpoint::{AgentState, IntentionHead};
use common::config::MaddpgConfig;
use mpe::{ACTION_DIM, EnvConfig};
use nalgebra::DMatrix;
use nn::adam::{Adam, AdamConfig, clip_per_tensor, polyak};
use nn::gumbel::{gumbel_softmax, softmax_backward};
use nn::linear_head::{Labels, LinearHeadShape};
use nn::thread_pool::{ColumnPart, split_installed};
use nn::{Activations, Backward, BackwardScratch, InputGrad, Mlp, MlpShape};
use rand::Rng;
use rng::{Stream, stream};

use crate::replay::Replay;

/// Losses of one trainer's update.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UpdateStats {
    /// The critic loss L_Q = mean_b (Q − y)² before the critic's step (reference §2.6).
    pub critic_loss: f64,
    /// The actor loss L_π = −mean_b Q(o, â) + 1e-3 · mean of the squared logits, with the updated
    /// critic (+ w · L_I with the intention objective).
    pub actor_loss: f64,
    /// Mean over the batch of Q_k(o, a) before the critic's step.
    pub mean_q: f64,
}

/// The shapes of the networks of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NetShapes {
    /// The actor: observation (`obs_dim`) → 5 action logits.
    pub actor: MlpShape,
    /// The critic: every slot's observation and action (`n · (obs_dim + 5)`) → one Q-value.
    pub critic: MlpShape,
}

impl NetShapes {
    /// The networks of `env` with `hidden` units per hidden layer.
    pub fn new(env: &EnvConfig, hidden: usize) -> Self {
        Self {
            actor: MlpShape {
                input: env.obs_dim(),
                hidden,
                output: ACTION_DIM,
            },
            critic: MlpShape {
                input: env.critic_input_dim(),
                hidden,
                output: 1,
            },
        }
    }
}

/// A fresh trainer: four independently initialised networks (targets are not copies, reference
/// §2.2) and two zeroed optimisers. Network `4·index + {0, 1, 2, 3}` of the run's init stream.
pub fn new_agent(shapes: NetShapes, adam: AdamConfig, seed: u64, index: u64) -> AgentState {
    let rng = |net: u64| stream(seed, Stream::Init, 4 * index + net);
    AgentState {
        actor: Mlp::glorot(shapes.actor, &mut rng(0)),
        critic: Mlp::glorot(shapes.critic, &mut rng(1)),
        target_actor: Mlp::glorot(shapes.actor, &mut rng(2)),
        target_critic: Mlp::glorot(shapes.critic, &mut rng(3)),
        actor_opt: Adam::new(adam, shapes.actor.n_params()),
        critic_opt: Adam::new(adam, shapes.critic.n_params()),
        intention: None,
    }
}

/// Which data and networks fill each critic slot in one trainer's update.
///
/// Vanilla MADDPG is the identity: slot j holds agent j's data and target actor, and trainer k's own
/// slot is k. The training schemes (shuffle, shared, ensemble) change these roles, not the update.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UpdateRoles {
    /// The slot whose action the actor loss replaces and whose observation the actor is trained on.
    pub own_slot: usize,
    /// Whose reward (and done flag) enters y: a record slot for [`SlotData::EnvOrder`], a trainer id
    /// (its reconstructed buffer) for [`SlotData::TrainerBuffers`].
    pub reward_of: usize,
    /// For each slot j, the trainer whose target actor gives a'_j.
    pub target_actor_of: Vec<usize>,
    /// Where the (o, a, o') of each slot come from.
    pub data: SlotData,
}

/// The source of each critic slot's (o, a, o') in a sampled record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SlotData {
    /// Slot j holds record slot j, env-agent order (vanilla, shared, the ensemble's joint buffer).
    EnvOrder,
    /// Slot j holds what trainer `buffer_of[j]`'s own replay buffer holds at that index in the
    /// reference: the record slot s where that trainer acted (`record.trainer[s] = buffer_of[j]`).
    /// This is how one joint ring reproduces the shuffle's per-trainer buffers (reference §2.4,
    /// §3.2).
    TrainerBuffers {
        /// For each slot j, the trainer whose buffer fills it (`n_agents` entries).
        buffer_of: Vec<usize>,
    },
    /// The population scheme: slot 0 holds the record slot s where learner `learner` acted (it moves
    /// from episode to episode), slots 1.. the other record slots in increasing order, the reward is
    /// s's. a' of a slot a frozen partner held is the partner's recorded next action
    /// (`TransitionLayout::partner_next_actions`); of a slot another learner held, that learner's
    /// target actor. `target_actor_of` is unused but for slot 0.
    Ego {
        /// The learner whose update this is (its trainer id).
        learner: usize,
        /// Learners L: trainer ids below L are learners, the others frozen partners.
        learners: usize,
    },
}

impl UpdateRoles {
    /// Vanilla MADDPG's update of trainer k of `n_agents` (reference §2.6): every role is the
    /// identity.
    pub fn vanilla(k: usize, n_agents: usize) -> Self {
        Self {
            own_slot: k,
            reward_of: k,
            target_actor_of: (0..n_agents).collect(),
            data: SlotData::EnvOrder,
        }
    }

    /// The shuffle update of trainer k (reference §3.2). `order[j]` is the trainer at list position
    /// j when the update runs. Published: slot j ← T_order[j]'s buffer and target actor, own slot k
    /// (so k's slot holds T_order[k]'s data), reward from T_k's buffer. Clean: slot j ← T_j's
    /// buffer and target actor.
    pub fn shuffle(k: usize, order: &[usize], published: bool) -> Self {
        let buffer_of: Vec<usize> = if published {
            order.to_vec()
        } else {
            (0..order.len()).collect()
        };
        Self {
            own_slot: k,
            reward_of: k,
            target_actor_of: buffer_of.clone(),
            data: SlotData::TrainerBuffers { buffer_of },
        }
    }
}

/// The record slot where trainer `trainer` acted: its position among the record's seats
/// (`record[layout.trainer()]`, one trainer id per slot). Every record seats the trainers whose data
/// the roles take from it (the shuffle's, the population's learners), so a miss is a bug.
fn seat_of(seats: &[f32], trainer: usize) -> usize {
    seats
        .iter()
        .position(|&t| t as usize == trainer)
        .expect("the record seats every trainer whose data it gives")
}

/// Preallocated buffers of the update: nothing is allocated per update in steady state.
#[derive(Debug)]
pub struct UpdateWorkspace {
    obs_dim: usize,
    n_agents: usize,
    batch: usize,
    indices: Vec<usize>,
    /// `[o; a]`, critic input, `n(obs+5) × B`.
    x: DMatrix<f32>,
    /// `[o'; a']`, target critic input.
    x_next: DMatrix<f32>,
    reward: Vec<f32>,
    done: Vec<f32>,
    /// TD targets.
    y: Vec<f32>,
    /// Ego gathers: the trainer id at critic slot j of sample b, at `j·B + b`.
    next_source: Vec<usize>,
    actor_act: Activations<f32>,
    critic_act: Activations<f32>,
    actor_scratch: BackwardScratch<f32>,
    critic_scratch: BackwardScratch<f32>,
    a_hat: DMatrix<f32>,
    d_a: DMatrix<f32>,
    d_logits: DMatrix<f32>,
    d_q: DMatrix<f32>,
    actor_grads: Vec<f32>,
    critic_grads: Vec<f32>,
    /// The intention objective's buffers, when the run has it.
    intention: Option<IntentionWorkspace>,
}

/// The intention objective's buffers (G = n − 1 other agents, C = L landmarks, B samples).
#[derive(Debug)]
pub struct IntentionWorkspace {
    /// The weight w of L_I.
    weight: f32,
    /// Per sample b, the final landmark of each other agent at `b·G + g` (negative: unlabelled): the
    /// others of the record slot whose observation trains the actor, in env order.
    labels: Vec<i32>,
    /// The head's logits, then ∂L/∂ℓ, `G·C × B`.
    logits: DMatrix<f32>,
    /// ∂(w · L_I)/∂h₁, `H × B`.
    d_h1: DMatrix<f32>,
    /// The head's parameter gradients.
    grads: Vec<f32>,
}

impl IntentionWorkspace {
    /// Buffers for a head of `shape` with weight `weight` on batches of `batch`.
    pub fn new(shape: LinearHeadShape, weight: f64, batch: usize) -> Self {
        Self {
            weight: weight as f32,
            labels: vec![-1; shape.groups * batch],
            logits: DMatrix::zeros(shape.outputs(), batch),
            d_h1: DMatrix::zeros(shape.input, batch),
            grads: vec![0.0; shape.n_params()],
        }
    }
}

impl UpdateWorkspace {
    /// Buffers for updates of networks of `shapes` on batches of `batch` records of `env`.
    pub fn new(env: &EnvConfig, shapes: NetShapes, batch: usize) -> Self {
        Self {
            obs_dim: env.obs_dim(),
            n_agents: env.n_agents,
            batch,
            indices: Vec::with_capacity(batch),
            x: DMatrix::zeros(shapes.critic.input, batch),
            x_next: DMatrix::zeros(shapes.critic.input, batch),
            reward: vec![0.0; batch],
            done: vec![0.0; batch],
            y: vec![0.0; batch],
            next_source: vec![0; env.n_agents * batch],
            actor_act: Activations::new(shapes.actor, batch),
            critic_act: Activations::new(shapes.critic, batch),
            actor_scratch: BackwardScratch::new(shapes.actor, batch),
            critic_scratch: BackwardScratch::new(shapes.critic, batch),
            a_hat: DMatrix::zeros(ACTION_DIM, batch),
            d_a: DMatrix::zeros(ACTION_DIM, batch),
            d_logits: DMatrix::zeros(ACTION_DIM, batch),
            d_q: DMatrix::zeros(1, batch),
            actor_grads: vec![0.0; shapes.actor.n_params()],
            critic_grads: vec![0.0; shapes.critic.n_params()],
            intention: None,
        }
    }

    /// The same buffers with the intention objective's (a head of `shape`, weight `weight`).
    pub fn with_intention(mut self, shape: LinearHeadShape, weight: f64) -> Self {
        self.intention = Some(IntentionWorkspace::new(shape, weight, self.batch));
        self
    }

    /// Per sample, the final landmarks of the agents other than the one whose observation fills the
    /// own slot (`roles`), into the intention workspace's labels.
    fn gather_final_landmarks(&mut self, replay: &Replay, roles: &UpdateRoles) {
        let Some(iw) = self.intention.as_mut() else {
            return;
        };
        let layout = replay.layout();
        let n = self.n_agents;
        for (b, &i) in self.indices.iter().enumerate() {
            let record = replay.record(i);
            let seat_of = |t: usize| seat_of(&record[layout.trainer()], t);
            let own = match &roles.data {
                SlotData::EnvOrder => roles.own_slot,
                SlotData::TrainerBuffers { buffer_of } => seat_of(buffer_of[roles.own_slot]),
                SlotData::Ego { learner, .. } => seat_of(*learner),
            };
            let finals = &record[layout.final_landmarks()];
            let out = &mut iw.labels[b * (n - 1)..(b + 1) * (n - 1)];
            for (o, j) in out.iter_mut().zip((0..n).filter(|&j| j != own)) {
                *o = if finals[j] >= 0.0 {
                    finals[j] as i32
                } else {
                    -1
                };
            }
        }
    }

    /// Rows of slot j's observation in the critic input.
    fn obs_rows(&self, j: usize) -> Range<usize> {
        j * self.obs_dim..(j + 1) * self.obs_dim
    }

    /// Rows of slot j's action in the critic input.
    fn action_rows(&self, j: usize) -> Range<usize> {
        let start = self.n_agents * self.obs_dim + j * ACTION_DIM;
        start..start + ACTION_DIM
    }

    /// Copies the sampled records into `x`, `x_next` (observation rows; target actions come later),
    /// `reward` and `done`, as `roles` say.
    fn gather(&mut self, replay: &Replay, roles: &UpdateRoles) {
        match &roles.data {
            SlotData::EnvOrder => self.gather_env_order(replay, roles.reward_of),
            SlotData::TrainerBuffers { buffer_of } => {
                self.gather_trainer_buffers(replay, buffer_of, roles.reward_of)
            }
            SlotData::Ego { learner, .. } => self.gather_ego(replay, *learner),
        }
    }

    /// Per sample b, record t: critic slot 0 ← the record slot s where `learner` acted, slots 1.. ←
    /// the other record slots in increasing order; the partners' recorded next actions go straight
    /// into the action rows of `x_next` (a learner's are overwritten by its target actor after), and
    /// the trainer id of each slot into `next_source`.
    fn gather_ego(&mut self, replay: &Replay, learner: usize) {
        let layout = replay.layout();
        let (n, d, batch) = (self.n_agents, self.obs_dim, self.batch);
        let rows = self.x.nrows();
        let x = self.x.as_mut_slice();
        let x_next = self.x_next.as_mut_slice();
        for (b, &i) in self.indices.iter().enumerate() {
            let record = replay.record(i);
            let trainer = &record[layout.trainer()];
            let own = seat_of(trainer, learner);
            let column = &mut x[b * rows..(b + 1) * rows];
            let next = &mut x_next[b * rows..(b + 1) * rows];
            let others = (0..n).filter(|&s| s != own);
            for (j, s) in std::iter::once(own).chain(others).enumerate() {
                let (o, a, o2, a2) = (
                    layout.obs().start + s * d,
                    layout.actions().start + s * ACTION_DIM,
                    layout.next_obs().start + s * d,
                    layout.partner_next_actions().start + s * ACTION_DIM,
                );
                let act = n * d + j * ACTION_DIM..n * d + (j + 1) * ACTION_DIM;
                column[j * d..(j + 1) * d].copy_from_slice(&record[o..o + d]);
                column[act.clone()].copy_from_slice(&record[a..a + ACTION_DIM]);
                next[j * d..(j + 1) * d].copy_from_slice(&record[o2..o2 + d]);
                next[act].copy_from_slice(&record[a2..a2 + ACTION_DIM]);
                self.next_source[j * batch + b] = trainer[s] as usize;
            }
            self.reward[b] = record[layout.rewards().start + own];
            self.done[b] = record[layout.done().start + own];
        }
    }

    /// Per sample b, record t: for slot j the record slot s with `trainer_t[s] = buffer_of[j]`; the
    /// reward and done of the slot where trainer `reward_of` acted.
    fn gather_trainer_buffers(&mut self, replay: &Replay, buffer_of: &[usize], reward_of: usize) {
        let layout = replay.layout();
        let (n, d) = (self.n_agents, self.obs_dim);
        self.gather_columns(replay, |record, sample| {
            let slot_of = |trainer: usize| seat_of(&record[layout.trainer()], trainer);
            for (j, &trainer) in buffer_of.iter().enumerate() {
                let s = slot_of(trainer);
                let (o, a, o2) = (
                    layout.obs().start + s * d,
                    layout.actions().start + s * ACTION_DIM,
                    layout.next_obs().start + s * d,
                );
                sample.x[j * d..(j + 1) * d].copy_from_slice(&record[o..o + d]);
                sample.x[n * d + j * ACTION_DIM..n * d + (j + 1) * ACTION_DIM]
                    .copy_from_slice(&record[a..a + ACTION_DIM]);
                sample.x_next[j * d..(j + 1) * d].copy_from_slice(&record[o2..o2 + d]);
            }
            let s = slot_of(reward_of);
            *sample.reward = record[layout.rewards().start + s];
            *sample.done = record[layout.done().start + s];
        });
    }

    fn gather_env_order(&mut self, replay: &Replay, reward_of: usize) {
        let layout = replay.layout();
        let (obs, actions, rewards, next_obs, dones) = (
            layout.obs(),
            layout.actions(),
            layout.rewards(),
            layout.next_obs(),
            layout.done(),
        );
        self.gather_columns(replay, |record, sample| {
            sample.x[..obs.len()].copy_from_slice(&record[obs.clone()]);
            sample.x[obs.len()..].copy_from_slice(&record[actions.clone()]);
            sample.x_next[..next_obs.len()].copy_from_slice(&record[next_obs.clone()]);
            *sample.reward = record[rewards.start + reward_of];
            *sample.done = record[dones.start + reward_of];
        });
    }

    /// Calls `fill(record, sample)` for each sample b, with record `indices[b]` and the sample's
    /// [`GatherColumn`]: the samples split over the installed pool (a copy's bits do not depend on
    /// the thread that makes it).
    fn gather_columns(&mut self, replay: &Replay, fill: impl Fn(&[f32], GatherColumn<'_>) + Sync) {
        let (indices, rows) = (&self.indices, self.x.nrows());
        let buffers = [
            ColumnPart::whole(&mut self.x),
            ColumnPart::whole(&mut self.x_next),
            ColumnPart::flat(&mut self.reward),
            ColumnPart::flat(&mut self.done),
        ];
        split_installed(
            self.batch,
            0,
            buffers,
            |samples, [mut x, mut x_next, mut r, mut d]| {
                let (x, x_next) = (x.as_mut_slice(), x_next.as_mut_slice());
                let columns = x.chunks_exact_mut(rows).zip(x_next.chunks_exact_mut(rows));
                let scalars = r.as_mut_slice().iter_mut().zip(d.as_mut_slice());
                for ((&i, (x, x_next)), (r, d)) in indices[samples].iter().zip(columns).zip(scalars)
                {
                    let sample = GatherColumn {
                        x,
                        x_next,
                        reward: r,
                        done: d,
                    };
                    fill(replay.record(i), sample);
                }
            },
        );
    }
}

/// What a gather fills for one sample b: column b of the critic inputs and element b of the reward
/// and done.
struct GatherColumn<'a> {
    /// Column b of `x` (`[o; a]`).
    x: &'a mut [f32],
    /// Column b of `x_next` (`[o'; a']`; the gathers write the observation rows).
    x_next: &'a mut [f32],
    reward: &'a mut f32,
    done: &'a mut f32,
}

/// The two random streams an update draws from: replay indices and Gumbel noise.
#[derive(Debug)]
pub struct UpdateRngs<'a, R: Rng> {
    /// Draws the replay indices of the minibatch.
    pub replay: &'a mut R,
    /// Draws the Gumbel noise of the target actions and of the actor loss's â.
    pub noise: &'a mut R,
}

/// One trainer's update (reference §2.6). `agents[k]` is updated; the others only lend their target
/// actors.
pub fn update_trainer(
    agents: &mut [AgentState],
    k: usize,
    roles: &UpdateRoles,
    config: &MaddpgConfig,
    replay: &Replay,
    ws: &mut UpdateWorkspace,
    rngs: &mut UpdateRngs<'_, impl Rng>,
) -> UpdateStats {
    let batch = ws.batch;
    replay.sample_indices(rngs.replay, &mut ws.indices, batch);
    ws.gather(replay, roles);
    ws.gather_final_landmarks(replay, roles);
    target_actions(agents, roles, ws, rngs.noise);
    let agent = &mut agents[k];
    let critic = critic_step(agent, config, ws);
    let actor_loss = actor_step(agent, roles, config, ws, rngs.noise);
    soft_update_targets(agent, config.tau);
    UpdateStats {
        critic_loss: critic.loss_sum / batch as f64,
        actor_loss,
        mean_q: critic.q_sum / batch as f64,
    }
}

/// Target actions a'_j = GumbelSoftmax(π'_j(o'_j)) into the action rows of `ws.x_next`, sampled with
/// fresh noise (the population's partners keep their recorded ones).
fn target_actions(
    agents: &[AgentState],
    roles: &UpdateRoles,
    ws: &mut UpdateWorkspace,
    noise: &mut impl Rng,
) {
    if let SlotData::Ego { learner, learners } = roles.data {
        ego_target_actions(agents, learner, learners, ws, noise);
        return;
    }
    for j in 0..ws.n_agents {
        let target_actor = &agents[roles.target_actor_of[j]].target_actor;
        target_actor.forward(
            &ws.x_next.rows(ws.obs_rows(j).start, ws.obs_dim),
            &mut ws.actor_act,
        );
        gumbel_softmax(&ws.actor_act.out, noise, &mut ws.a_hat);
        let rows = ws.action_rows(j);
        ws.x_next
            .rows_mut(rows.start, ACTION_DIM)
            .copy_from(&ws.a_hat);
    }
}

/// Sums over the batch of one critic step, in f64.
struct CriticSums {
    /// Σ_b (Q_b − y_b)².
    loss_sum: f64,
    /// Σ_b Q_b.
    q_sum: f64,
}

/// The critic's step: y = r + γ (1 − d) Q'_k(o', a'), then L_Q = mean (Q − y)² with
/// ∂L/∂Q = 2 (Q − y) / B, clipped per tensor, one Adam step.
fn critic_step(
    agent: &mut AgentState,
    config: &MaddpgConfig,
    ws: &mut UpdateWorkspace,
) -> CriticSums {
    let batch = ws.batch;
    let scale = 1.0 / batch as f32;
    agent.target_critic.forward(&ws.x_next, &mut ws.critic_act);
    let gamma = config.gamma as f32;
    for b in 0..batch {
        let target_q = ws.critic_act.out[(0, b)];
        ws.y[b] = ws.reward[b] + gamma * (1.0 - ws.done[b]) * target_q;
    }
    agent.critic.forward(&ws.x, &mut ws.critic_act);
    let mut sums = CriticSums {
        loss_sum: 0.0,
        q_sum: 0.0,
    };
    for b in 0..batch {
        let q = ws.critic_act.out[(0, b)];
        let err = q - ws.y[b];
        sums.loss_sum += f64::from(err * err);
        sums.q_sum += f64::from(q);
        ws.d_q[(0, b)] = 2.0 * err * scale;
    }
    agent.critic.backward(
        Backward {
            x: &ws.x,
            act: &ws.critic_act,
            d_out: &ws.d_q,
            grads: Some(&mut ws.critic_grads),
            h1_grad: None,
            input_grad: None,
        },
        &mut ws.critic_scratch,
    );
    clip_per_tensor(
        &mut ws.critic_grads,
        &agent.critic.shape().tensors(),
        config.grad_clip,
    );
    agent
        .critic_opt
        .step(agent.critic.params_mut(), &ws.critic_grads);
    sums
}

/// The actor's step: â = GumbelSoftmax(π_k(o_own)), L_π = −mean Q_k(o, a | own slot ← â) + reg ·
/// mean(ℓ²), the gradient through the critic's input and the softmax, clipped per tensor, one Adam
/// step. Returns L_π.
fn actor_step(
    agent: &mut AgentState,
    roles: &UpdateRoles,
    config: &MaddpgConfig,
    ws: &mut UpdateWorkspace,
    noise: &mut impl Rng,
) -> f64 {
    let batch = ws.batch;
    let own_obs = ws.obs_rows(roles.own_slot);
    let own_action = ws.action_rows(roles.own_slot);
    agent
        .actor
        .forward(&ws.x.rows(own_obs.start, ws.obs_dim), &mut ws.actor_act);
    gumbel_softmax(&ws.actor_act.out, noise, &mut ws.a_hat);
    ws.x.rows_mut(own_action.start, ACTION_DIM)
        .copy_from(&ws.a_hat);
    agent.critic.forward(&ws.x, &mut ws.critic_act);
    let mean_q_hat = ws.critic_act.out.iter().map(|&q| f64::from(q)).sum::<f64>() / batch as f64;
    ws.d_q.fill(-1.0 / batch as f32);
    agent.critic.backward(
        Backward {
            x: &ws.x,
            act: &ws.critic_act,
            d_out: &ws.d_q,
            grads: None,
            h1_grad: None,
            input_grad: Some(InputGrad {
                rows: own_action.clone(),
                out: &mut ws.d_a,
            }),
        },
        &mut ws.critic_scratch,
    );
    softmax_backward(&ws.a_hat, &ws.d_a, &mut ws.d_logits);
    let reg_loss = add_logit_regulariser(config, ws);
    let intention_loss = match (agent.intention.as_mut(), ws.intention.as_mut()) {
        (Some(head), Some(iw)) => intention_step(head, iw, &ws.actor_act.h1, config.grad_clip),
        _ => 0.0,
    };
    agent.actor.backward(
        Backward {
            x: &ws.x.rows(own_obs.start, ws.obs_dim),
            act: &ws.actor_act,
            d_out: &ws.d_logits,
            grads: Some(&mut ws.actor_grads),
            h1_grad: ws.intention.as_ref().map(|iw| &iw.d_h1),
            input_grad: None,
        },
        &mut ws.actor_scratch,
    );
    clip_per_tensor(
        &mut ws.actor_grads,
        &agent.actor.shape().tensors(),
        config.grad_clip,
    );
    agent
        .actor_opt
        .step(agent.actor.params_mut(), &ws.actor_grads);
    -mean_q_hat + reg_loss + intention_loss
}

/// The intention head's part of the actor step: L_I on the head's logits of `h1` against the
/// gathered labels, ∂(w · L_I)/∂h₁ into `iw.d_h1` (with the head's weights before its step), then
/// the head's clipped Adam step. Returns w · L_I (0 when the batch has no label).
fn intention_step(
    head: &mut IntentionHead,
    iw: &mut IntentionWorkspace,
    h1: &DMatrix<f32>,
    grad_clip: f64,
) -> f64 {
    head.head.logits(h1, &mut iw.logits);
    let labelled = iw.labels.iter().filter(|&&y| y >= 0).count();
    let scale = iw.weight / labelled.max(1) as f32;
    let loss = head.head.loss_gradient(
        &mut iw.logits,
        Labels {
            classes: &iw.labels,
        },
        scale,
    );
    head.head
        .backward(h1, &iw.logits, &mut iw.grads, &mut iw.d_h1);
    clip_per_tensor(&mut iw.grads, &head.head.shape().tensors(), grad_clip);
    head.opt.step(head.head.params_mut(), &iw.grads);
    f64::from(iw.weight) * loss.sum / labelled.max(1) as f64
}

/// The logits' regulariser reg · mean(ℓ²) (reference §2.6): adds its gradient 2·reg·ℓ / (B·5) to
/// `ws.d_logits` and returns its value.
fn add_logit_regulariser(config: &MaddpgConfig, ws: &mut UpdateWorkspace) -> f64 {
    let n = (ws.batch * ACTION_DIM) as f32;
    let reg = config.actor_reg as f32;
    let reg_grad = 2.0 * reg / n;
    let mut sum = 0.0f64;
    for (d, &l) in ws.d_logits.iter_mut().zip(ws.actor_act.out.iter()) {
        *d += reg_grad * l;
        sum += f64::from(l * l);
    }
    f64::from(reg) * sum / (ws.batch * ACTION_DIM) as f64
}

/// θ' ← τ θ + (1 − τ) θ' for the target actor and the target critic.
fn soft_update_targets(agent: &mut AgentState, tau: f64) {
    polyak(agent.target_actor.params_mut(), agent.actor.params(), tau);
    polyak(agent.target_critic.params_mut(), agent.critic.params(), tau);
}

/// The population's target actions (after [`UpdateWorkspace::gather_ego`]): slot 0 from `learner`'s
/// target actor; in slots 1.., for every other learner ℓ in order, ℓ's target actor over the whole
/// batch (so the noise drawn does not depend on the samples), kept in the samples where ℓ sat; the
/// partners' recorded actions stay where partners sat.
fn ego_target_actions(
    agents: &[AgentState],
    learner: usize,
    learners: usize,
    ws: &mut UpdateWorkspace,
    noise: &mut impl Rng,
) {
    let batch = ws.batch;
    agents[learner]
        .target_actor
        .forward(&ws.x_next.rows(0, ws.obs_dim), &mut ws.actor_act);
    gumbel_softmax(&ws.actor_act.out, noise, &mut ws.a_hat);
    let rows = ws.action_rows(0);
    ws.x_next
        .rows_mut(rows.start, ACTION_DIM)
        .copy_from(&ws.a_hat);
    for j in 1..ws.n_agents {
        for other in (0..learners).filter(|&l| l != learner) {
            agents[other].target_actor.forward(
                &ws.x_next.rows(ws.obs_rows(j).start, ws.obs_dim),
                &mut ws.actor_act,
            );
            gumbel_softmax(&ws.actor_act.out, noise, &mut ws.a_hat);
            let rows = ws.action_rows(j);
            for b in 0..batch {
                if ws.next_source[j * batch + b] == other {
                    ws.x_next
                        .view_mut((rows.start, b), (ACTION_DIM, 1))
                        .copy_from(&ws.a_hat.column(b));
                }
            }
        }
    }
}

/// Floating-point operations (2 per multiply–add) of the matrix products of one update round:
/// every trainer does n target-actor passes, a target-critic pass, the critic's forward and backward,
/// and the actor loss (actor forward, critic forward, critic backward to the action rows only, actor
/// backward). Element-wise work (bias, ReLU, softmax, Adam) is not counted.
pub fn round_flops(shapes: NetShapes, n_agents: usize, batch: usize) -> f64 {
    let fwd = |s: MlpShape| s.forward_macs();
    let hidden_back = |s: MlpShape| s.hidden * s.output + s.hidden * s.hidden;
    let (a, c) = (shapes.actor, shapes.critic);
    let per_sample = n_agents * fwd(a)           // target actions
        + fwd(c)                                 // target critic
        + 2 * fwd(c) + hidden_back(c)            // critic forward, weight and hidden gradients
        + fwd(a) + fwd(c)                        // actor loss forward
        + hidden_back(c) + ACTION_DIM * c.hidden // critic backward to the action rows
        + fwd(a) + hidden_back(a); // actor weight and hidden gradients
    2.0 * (n_agents * per_sample * batch) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::config::{RunConfig, Scheme};
    use common::seating::Seating;
    use common::transition::TransitionLayout;
    use rng::{Stream, stream};

    /// A population record whose every float names its block, slot and position: obs 1000·s + k,
    /// action 2000·s + k, next obs 3000·s + k, partner action 4000·s + k, reward 10·s; learner 0 in
    /// slot `own`, partners (network ids 1 + j) elsewhere.
    fn record(layout: &TransitionLayout, own: usize) -> Vec<f32> {
        let mut r = vec![0.0; layout.len()];
        let (d, n) = (layout.obs_dim, layout.n_agents);
        for s in 0..n {
            for k in 0..d {
                r[layout.obs().start + s * d + k] = (1000 * s + k) as f32;
                r[layout.next_obs().start + s * d + k] = (3000 * s + k) as f32;
            }
            for k in 0..ACTION_DIM {
                r[layout.actions().start + s * ACTION_DIM + k] = (2000 * s + k) as f32;
                r[layout.partner_next_actions().start + s * ACTION_DIM + k] = (4000 * s + k) as f32;
            }
            r[layout.rewards().start + s] = (10 * s) as f32;
        }
        let seating = Seating {
            trainer: (0..n).map(|s| if s == own { 0 } else { 1 + s }).collect(),
            member: vec![0; n],
        };
        seating.write(&mut r[layout.seating()]);
        seating.write(&mut r[layout.next_seating()]);
        r
    }

    #[test]
    fn the_intention_labels_are_the_final_landmarks_of_the_others_of_the_trained_observation() {
        let mut run = RunConfig::default();
        run.train.scheme = Scheme::Population;
        run.intention = Some(common::config::IntentionConfig { weight: 1.0 });
        let layout = TransitionLayout::for_run(&run);
        let mut replay = Replay::new(layout, 4);
        // learner 0 in slot 2; slot s ends on landmark s, but slot 1 on none
        let mut r = record(&layout, 2);
        r[layout.final_landmarks()].copy_from_slice(&[0.0, -2.0, 2.0]);
        replay.push(&r);
        let shapes = NetShapes::new(&run.env, 8);
        let head = IntentionHead::shape(&run.env, 8);
        let mut ws = UpdateWorkspace::new(&run.env, shapes, 1).with_intention(head, 1.0);
        ws.indices = vec![0];
        let labels = |ws: &UpdateWorkspace| ws.intention.as_ref().unwrap().labels.clone();
        let ego = UpdateRoles {
            own_slot: 0,
            reward_of: 0,
            target_actor_of: vec![0; 3],
            data: SlotData::Ego {
                learner: 0,
                learners: 1,
            },
        };
        ws.gather_final_landmarks(&replay, &ego);
        assert_eq!(
            labels(&ws),
            vec![0, -1],
            "the others of slot 2: slots 0 and 1"
        );
        ws.gather_final_landmarks(&replay, &UpdateRoles::vanilla(0, 3));
        assert_eq!(labels(&ws), vec![-1, 2], "slot 0's others");
        // trainer 2 (record slot 1) fills own slot 0
        let buffers = UpdateRoles {
            data: SlotData::TrainerBuffers {
                buffer_of: vec![2, 0, 1],
            },
            ..UpdateRoles::vanilla(0, 3)
        };
        ws.gather_final_landmarks(&replay, &buffers);
        assert_eq!(labels(&ws), vec![0, 2], "slot 1's others");
    }

    #[test]
    fn the_ego_gather_puts_the_learner_first_and_keeps_the_partners_recorded_next_actions() {
        let mut run = RunConfig::default();
        run.train.scheme = Scheme::Population;
        let layout = TransitionLayout::for_run(&run);
        let mut replay = Replay::new(layout, 16);
        for own in 0..3 {
            replay.push(&record(&layout, own));
        }
        let shapes = NetShapes::new(&run.env, 8);
        let mut ws = UpdateWorkspace::new(&run.env, shapes, 3);
        ws.indices = vec![2, 0, 1];
        ws.gather_ego(&replay, 0);
        let d = layout.obs_dim;
        for (b, own) in [2usize, 0, 1].into_iter().enumerate() {
            let others: Vec<usize> = (0..3).filter(|&s| s != own).collect();
            let order = [own, others[0], others[1]];
            for (j, &s) in order.iter().enumerate() {
                assert_eq!(ws.x[(j * d, b)], (1000 * s) as f32, "obs of slot {j}");
                assert_eq!(ws.x_next[(j * d + 1, b)], (3000 * s + 1) as f32);
                let a = ws.action_rows(j).start;
                assert_eq!(ws.x[(a + 4, b)], (2000 * s + 4) as f32);
                assert_eq!(ws.x_next[(a + 2, b)], (4000 * s + 2) as f32);
                assert_eq!(ws.next_source[j * 3 + b], if j == 0 { 0 } else { 1 + s });
            }
            assert_eq!(ws.reward[b], (10 * own) as f32);
        }
        // the target actions: the learner's own slot from its target actor, partners' as recorded
        let agents = vec![new_agent(shapes, AdamConfig::default(), 1, 0)];
        let partner_rows = ws
            .x_next
            .rows(ws.action_rows(1).start, 2 * ACTION_DIM)
            .into_owned();
        ego_target_actions(
            &agents,
            0,
            1,
            &mut ws,
            &mut stream(1, Stream::UpdateNoise, 0),
        );
        assert_eq!(
            ws.x_next.rows(ws.action_rows(1).start, 2 * ACTION_DIM),
            partner_rows
        );
        for b in 0..3 {
            let own = ws
                .x_next
                .view((ws.action_rows(0).start, b), (ACTION_DIM, 1));
            assert!((own.sum() - 1.0).abs() < 1e-5, "a distribution: {own}");
        }
    }
}
