//! The Sheldon grid (reference §3.5): one trained agent among scripted partners.
//!
//! For 3 agents: trained agent i ∈ {0, 1, 2} keeps its own actor (trainer i in slot i); the other two
//! env agents are [`Sheldon`]s. Their ids, in increasing order, are {1,2}, {0,2} or {0,1}, and their
//! targets, in the same order, are one of the landmark pairs {1,2}, {0,2}, {0,1}. The landmark that no
//! Sheldon targets is the *free* one, which the trained agent must cover. 3 × 3 configurations, each
//! E deterministic episodes, give
//!
//! ```text
//! table[i][f] = #{episodes with every landmark covered at the final step} / E
//!               (trained agent i, free landmark f)
//! ```
//!
//! For n agents and n landmarks the same construction holds: the n − 1 Sheldons (increasing id) take
//! the n − 1 non-free landmarks in increasing order. Every configuration replays the same seeded
//! resets as [`crate::evaluate`] (stream `Evaluation`, index 0), so the cells differ only by who acts.

use common::policy::Policy;
use common::seating::SeatingRule;
use mpe::sheldon_partner::Sheldon;
use mpe::{ACTION_DIM, EnvConfig, SimpleSpread};
use nn::Mlp;
use rng::{Stream, stream};

pub use analysis::sheldon_table::SheldonTable;

use crate::episode_loop::{EpisodeHook, EpisodeLoop, OwnAgents};
use crate::error::EvalError;
use crate::evaluate::member_stream;

/// One Sheldon of a configuration: the env agent it drives and the landmark it heads for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SheldonSeat {
    /// The env agent the Sheldon drives.
    pub agent: usize,
    /// The landmark it heads for.
    pub target: usize,
}

/// One cell of the grid.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SheldonConfiguration {
    /// The env agent that keeps its trained actor.
    pub trained: usize,
    /// The landmark no Sheldon targets.
    pub free_landmark: usize,
    /// The other n − 1 agents, each driven by a Sheldon heading for one of the other landmarks.
    pub sheldons: Vec<SheldonSeat>,
}

/// The n × n configurations, row by row (trained agent), then by free landmark.
pub fn configurations(n: usize) -> Vec<SheldonConfiguration> {
    let mut cells = Vec::with_capacity(n * n);
    for trained in 0..n {
        for free_landmark in 0..n {
            let agents = (0..n).filter(|&a| a != trained);
            let targets = (0..n).filter(|&l| l != free_landmark);
            let sheldons = agents
                .zip(targets)
                .map(|(agent, target)| SheldonSeat { agent, target })
                .collect();
            cells.push(SheldonConfiguration {
                trained,
                free_landmark,
                sheldons,
            });
        }
    }
    cells
}

/// What to run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SheldonConfig {
    /// The environment (as many landmarks as agents, at least 2).
    pub env: EnvConfig,
    /// Episodes per configuration (4000 in the paper).
    pub episodes: u64,
    /// Steps per episode (25).
    pub episode_len: usize,
    /// Seed of the resets and member draws.
    pub seed: u64,
    /// Who the trained agent is (its trainer; the ensemble still draws a member per episode, §3.5).
    pub seating: SeatingRule,
}

/// Runs every configuration of the grid with the trained `actors` (all acting networks, trainer order).
pub fn sheldon_grid(actors: &[Mlp], config: &SheldonConfig) -> Result<SheldonTable, EvalError> {
    let n = config.env.n_agents;
    if n < 2 || config.env.n_landmarks != n {
        return Err(EvalError::SheldonShape {
            agents: n,
            landmarks: config.env.n_landmarks,
        });
    }
    let mut policy = Policy::new(actors.to_vec());
    let mut covered = vec![vec![0.0; n]; n];
    for cell in configurations(n) {
        let full = run_configuration(&mut policy, &cell, config);
        covered[cell.trained][cell.free_landmark] = full as f64 / config.episodes.max(1) as f64;
    }
    Ok(SheldonTable {
        episodes: config.episodes,
        covered,
    })
}

/// Episodes of one configuration that end with every landmark covered.
fn run_configuration(
    policy: &mut Policy,
    cell: &SheldonConfiguration,
    config: &SheldonConfig,
) -> u64 {
    let mut resets = stream(config.seed, Stream::Evaluation, 0);
    let mut hook = SheldonCell {
        agents: OwnAgents::new(policy, config.seating, member_stream(config.seed)),
        cell,
        full: 0,
    };
    EpisodeLoop::new(config.env, config.episode_len).run(config.episodes, &mut resets, &mut hook);
    hook.full
}

/// One configuration's hook: the trained agent and the Sheldons act; full coverage at the end counts.
struct SheldonCell<'p, 'c> {
    agents: OwnAgents<'p>,
    cell: &'c SheldonConfiguration,
    full: u64,
}

impl EpisodeHook for SheldonCell<'_, '_> {
    fn begin(&mut self, _lane: usize, _env: &SimpleSpread) {
        self.agents.draw_seating();
    }

    fn act(&mut self, _t: usize, obs: &[f32], actions: &mut [f32]) {
        let dim = obs.len() / self.agents.seating.trainer.len();
        let slot = |k: usize| (k * dim..(k + 1) * dim, k * ACTION_DIM..(k + 1) * ACTION_DIM);
        let (o, a) = slot(self.cell.trained);
        self.agents
            .act(self.cell.trained, &obs[o], &mut actions[a], |_| {});
        for seat in &self.cell.sheldons {
            let (o, a) = slot(seat.agent);
            Sheldon::new(seat.target).act(&obs[o], &mut actions[a]);
        }
    }

    fn end(&mut self, _lane: usize, env: &SimpleSpread) {
        if env.outcome().occupied as usize == env.config().n_agents {
            self.full += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::testing::{actor_shape, glorot_actors};

    #[test]
    fn the_three_agent_grid_is_the_papers_nine_configurations() {
        let cells = configurations(3);
        assert_eq!(cells.len(), 9);
        let seat = |agent, target| SheldonSeat { agent, target };
        // trained agent 0, free landmark 1: Sheldons 1 → 0 and 2 → 2
        assert_eq!(
            cells[1],
            SheldonConfiguration {
                trained: 0,
                free_landmark: 1,
                sheldons: vec![seat(1, 0), seat(2, 2)]
            }
        );
        // trained agent 2, free landmark 0: Sheldons 0 → 1 and 1 → 2
        assert_eq!(cells[6].sheldons, vec![seat(0, 1), seat(1, 2)]);
        for c in &cells {
            assert!(
                c.sheldons
                    .iter()
                    .all(|s| s.agent != c.trained && s.target != c.free_landmark)
            );
        }
    }

    #[test]
    fn the_grid_on_a_tiny_network_is_a_three_by_three_table_of_fractions() {
        let actors = glorot_actors(3, actor_shape(8), &mut stream(5, Stream::Init, 0));
        let config = SheldonConfig {
            env: EnvConfig::default(),
            episodes: 20,
            episode_len: 25,
            seed: 3,
            seating: SeatingRule::vanilla(3),
        };
        let table = sheldon_grid(&actors, &config).unwrap();
        assert_eq!(table.covered.len(), 3);
        for row in &table.covered {
            assert_eq!(row.len(), 3);
            for &v in row {
                assert!((0.0..=1.0).contains(&v));
                assert_eq!((v * 20.0).fract(), 0.0, "a fraction of 20 episodes");
            }
        }
        assert!(table.to_text().contains("agent 3"));
    }

    #[test]
    fn three_sheldons_on_distinct_landmarks_usually_cover_all_of_them() {
        let mut env = SimpleSpread::new(EnvConfig::default());
        let mut rng = stream(2, Stream::Evaluation, 0);
        let (mut obs, mut actions) = (vec![0.0f32; 54], vec![0.0f32; 15]);
        let mut full = 0;
        for _ in 0..100 {
            env.reset(&mut rng);
            for _ in 0..25 {
                env.observe_all(&mut obs);
                for j in 0..3 {
                    Sheldon::new(j)
                        .act(&obs[j * 18..(j + 1) * 18], &mut actions[j * 5..(j + 1) * 5]);
                }
                env.step(&actions);
            }
            full += usize::from(env.outcome().occupied == 3);
        }
        assert!(full >= 60, "{full} of 100 episodes fully covered");
    }

    #[test]
    fn a_grid_with_fewer_landmarks_than_agents_is_refused() {
        let env = EnvConfig {
            n_landmarks: 2,
            ..EnvConfig::default()
        };
        let config = SheldonConfig {
            env,
            episodes: 1,
            episode_len: 25,
            seed: 1,
            seating: SeatingRule::vanilla(3),
        };
        assert!(matches!(
            sheldon_grid(&[], &config),
            Err(EvalError::SheldonShape {
                agents: 3,
                landmarks: 2
            })
        ));
    }
}
