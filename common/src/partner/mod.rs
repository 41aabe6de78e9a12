//! Partners: who may sit in an env-agent slot besides the run's own agents, and how they act.
//!
//! A [`Lineup`] seats one [`Partner`] per slot. Trained partners name a [`SeatedRun`] (a checkpoint's
//! acting networks and its evaluation seating rule) and an agent of it:
//!
//! ```text
//! trained  a = softmax(π(o))                      (the evaluation's deterministic action)
//! noisy    a = softmax((π(o) + g) / τ),  g_k ~ Gumbel(0, 1)    (τ = 1: the training's exploration)
//! sheldon  a = Sheldon(L)(o)                       (mpe::sheldon_partner)
//! nearest  a = Sheldon(l*)(o),  l* = argmin_l ‖o[4+2l .. 6+2l]‖  (re-chosen every step, lowest l on ties)
//! random   a_k = e_k / Σ_j e_j,  e_k = −ln u_k     (uniform on the simplex, i.e. Dirichlet(1, …, 1))
//! ```
//!
//! **Agent i of a run** is the network that acts in slot i under the run's evaluation seating
//! (`common::seating::SeatingRule::evaluation`): vanilla and shuffle trainer i; shared the one
//! network whatever i; ensemble the member of agent i drawn at every episode start, or the fixed
//! member k with `RUN:i.k`. Every run of the lineup draws its members as its own evaluation would:
//! one [`SeatingRule::episode`] per episode, from its own copy of the member stream the caller gives,
//! and slot s with agent i of that run takes the draw of agent i. A lineup of a run's own agents in
//! their own slots therefore acts exactly as `intentions evaluate` does, bit for bit.
//!
//! Noisy and random partners draw from their slot's noise stream (one per slot, given by the caller),
//! so replacing one slot's partner never changes another slot's noise.

pub mod resolve;
pub mod spec;

use rand::Rng;

use crate::config::Scheme;
use crate::policy::{ActionMode, Policy};
use crate::seating::{Seating, SeatingRule};
use mpe::sheldon_partner::Sheldon;
use mpe::{ACTION_DIM, EnvConfig};
use nn::Mlp;
use nn::gumbel::{gumbel_noise, softmax_in_place};
use rng::{ProjectRng, open_unit_f32};

pub use mpe::sheldon_partner::nearest;
pub use resolve::{OwnRun, ResolveError, resolve};
pub use spec::{AgentRef, PartnerSpec, RunRef, SpecError, parse_list};

/// A trained run as partners use it: its acting networks and its evaluation seating rule.
#[derive(Debug, Clone)]
pub struct SeatedRun {
    /// How the run was named (the path given, or `self`).
    pub label: String,
    /// The scheme it was trained with (a shuffle run evaluates as vanilla: see `rule`).
    pub scheme: Scheme,
    /// The acting networks in trainer order (`common::seating::n_acting`).
    pub actors: Vec<Mlp>,
    /// Who acts in each slot in evaluation.
    pub rule: SeatingRule,
    /// The environment it was trained in (agent and landmark counts, observation layout); a lineup
    /// seats it only in the same counts and observation.
    pub env: EnvConfig,
    /// Steps per episode of its training config (`train.episode_len`).
    pub episode_len: usize,
}

/// One agent of a [`SeatedRun`] of the lineup.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrainedSeat {
    /// Index into [`Lineup::runs`].
    pub run: usize,
    /// Agent i of that run (0-based), the network that acts in its slot i under the run's
    /// evaluation seating; it may sit in any slot of the lineup.
    pub agent: usize,
    /// A fixed ensemble member, or `None` for the member drawn every episode.
    pub member: Option<usize>,
}

/// Who acts in one slot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Partner {
    /// A trained agent acting deterministically: softmax of its logits, as in the evaluation.
    Trained(TrainedSeat),
    /// A trained agent acting with `softmax((logits + g) / tau)`, g ~ Gumbel(0, 1) drawn from the
    /// slot's noise stream.
    Noisy {
        /// The trained agent whose logits are perturbed.
        seat: TrainedSeat,
        /// The Gumbel-softmax temperature τ (> 0; 1 is the training's exploration).
        tau: f32,
    },
    /// A scripted agent heading for its fixed target landmark.
    Sheldon(Sheldon),
    /// Heads for the nearest of `landmarks` landmarks.
    Nearest {
        /// How many landmarks it chooses among (the environment's `n_landmarks`), indices 0-based.
        landmarks: usize,
    },
    /// A uniform random point of the action simplex every step, from the slot's noise stream.
    Random,
}

/// One partner per slot and the runs they come from.
#[derive(Debug, Clone)]
pub struct Lineup {
    /// The runs the trained partners come from, each once ([`TrainedSeat::run`] indexes it); with
    /// an evaluated run, it is run 0.
    pub runs: Vec<SeatedRun>,
    /// `seats[i]` acts in slot i (0-based); one per agent of `env`.
    pub seats: Vec<Partner>,
    /// The environment the lineup plays: that of run 0, or, without runs, the default with one agent
    /// and one landmark per slot.
    pub env: EnvConfig,
    /// Steps per episode: run 0's, or `mpe::EPISODE_LEN` without runs.
    pub episode_len: usize,
}

impl Lineup {
    /// A run's own agents in their own slots: what `intentions evaluate` plays.
    pub fn own(run: SeatedRun) -> Self {
        let n = run.env.n_agents;
        Self {
            env: run.env,
            episode_len: run.episode_len,
            runs: vec![run],
            seats: (0..n)
                .map(|agent| {
                    Partner::Trained(TrainedSeat {
                        run: 0,
                        agent,
                        member: None,
                    })
                })
                .collect(),
        }
    }

    /// The trainer that acts for `seat` in an episode where its run is seated as `seating`.
    pub fn trainer(&self, seat: TrainedSeat, seating: &Seating) -> usize {
        match seat.member {
            Some(k) => seat.agent * self.runs[seat.run].rule.ensemble_size + k,
            None => seating.trainer[seat.agent],
        }
    }
}

/// The random streams of a [`Table`].
#[derive(Debug, Clone)]
pub struct TableStreams {
    /// Copied once per run: its ensemble member draws.
    pub members: ProjectRng,
    /// One per slot: the noise of noisy and random partners.
    pub noise: Vec<ProjectRng>,
}

/// A lineup ready to act: its networks' buffers, the runs' member streams and current seatings, and
/// the slots' noise streams.
#[derive(Debug, Clone)]
pub struct Table {
    lineup: Lineup,
    policies: Vec<Policy>,
    members: Vec<ProjectRng>,
    seatings: Vec<Seating>,
    noise: Vec<ProjectRng>,
}

impl Table {
    /// A table for `lineup`, every run seated by its fixed seating (`SeatingRule::fixed`: no draw,
    /// ensemble member 0) until the first [`Table::begin_episode`]. Every run starts from its own
    /// copy of `streams.members`.
    ///
    /// Panics unless the lineup has one partner per agent of its environment and `streams.noise`
    /// one stream per slot.
    pub fn new(lineup: Lineup, streams: TableStreams) -> Self {
        let n = lineup.seats.len();
        assert_eq!(n, lineup.env.n_agents, "one partner per slot");
        assert_eq!(streams.noise.len(), n, "one noise stream per slot");
        let policies = lineup
            .runs
            .iter()
            .map(|r| Policy::new(r.actors.clone()))
            .collect();
        let seatings = lineup.runs.iter().map(|r| r.rule.fixed()).collect();
        Self {
            members: vec![streams.members; lineup.runs.len()],
            noise: streams.noise,
            policies,
            seatings,
            lineup,
        }
    }

    /// The lineup this table plays.
    pub fn lineup(&self) -> &Lineup {
        &self.lineup
    }

    /// Draws every run's seating for the episode that starts now.
    pub fn begin_episode(&mut self) {
        for (r, run) in self.lineup.runs.iter().enumerate() {
            self.seatings[r] = run.rule.episode(&mut self.members[r]);
        }
    }

    /// Every slot's action for the observations `obs` (`n × obs_dim`, slot order), into `actions`
    /// (`n × 5`).
    pub fn act(&mut self, obs: &[f32], actions: &mut [f32]) {
        let n = self.lineup.seats.len();
        let dim = obs.len() / n;
        assert_eq!(actions.len(), n * ACTION_DIM);
        for (i, partner) in self.lineup.seats.iter().enumerate() {
            let o = &obs[i * dim..(i + 1) * dim];
            let a = &mut actions[i * ACTION_DIM..(i + 1) * ACTION_DIM];
            let rng = &mut self.noise[i];
            match *partner {
                Partner::Trained(seat) => {
                    let trainer = self.lineup.trainer(seat, &self.seatings[seat.run]);
                    self.policies[seat.run].act(trainer, o, ActionMode::Mode, rng, a);
                }
                Partner::Noisy { seat, tau } => {
                    let trainer = self.lineup.trainer(seat, &self.seatings[seat.run]);
                    let policy = &mut self.policies[seat.run];
                    policy.act(trainer, o, ActionMode::Mode, rng, a);
                    let logits = policy.activations(trainer).out.as_slice();
                    for (a, &l) in a.iter_mut().zip(logits) {
                        *a = (l + gumbel_noise::<f32>(rng)) / tau;
                    }
                    softmax_in_place(a);
                }
                Partner::Sheldon(sheldon) => sheldon.act(o, a),
                Partner::Nearest { landmarks } => Sheldon::new(nearest(o, landmarks)).act(o, a),
                Partner::Random => random_simplex(rng, a),
            }
        }
    }
}

/// A uniform point of the simplex: normalised standard exponentials.
pub fn random_simplex(rng: &mut impl Rng, action: &mut [f32]) {
    let mut sum = 0.0;
    for a in action.iter_mut() {
        *a = -open_unit_f32(rng).ln();
        sum += *a;
    }
    for a in action.iter_mut() {
        *a /= sum;
    }
}

#[cfg(test)]
mod tests;
