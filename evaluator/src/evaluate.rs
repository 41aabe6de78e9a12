//! Deterministic evaluation and the paper's metrics (reference §3.6).
//!
//! Actions are softmax(logits), 25-step episodes from seeded resets. Who acts follows the scheme's
//! evaluation seating (`common::seating::SeatingRule::evaluation`): trainer i on agent i for vanilla and
//! shuffle (no shuffle in evaluation, reference §3.2), the shared actor everywhere, and for the
//! ensemble a member per agent drawn at every episode start from stream `Evaluation`, index 2
//! (§3.4).
//!
//! ```text
//! all_covered            = #{episodes with occupied = L at the final step} / E
//! collisions_per_episode = mean_e Σ_t Σ_i (collisions_i − self) / 2       (self = 1 with the quirk, else 0)
//! mean_min_dist          = mean_{e,t} min_dists / L                        (landmark to its closest agent)
//! exactly_one[j][l]      = share of "perfect" episodes in which agent j ends on landmark l, where an
//!                          episode is perfect when every agent covers exactly one landmark and all
//!                          landmarks are covered
//! ```

use common::policy::Policy;
use common::seating::SeatingRule;
use mpe::{EnvConfig, SimpleSpread, StepOutcome};
use rng::{Stream, stream};
use serde::Serialize;

use crate::episode_loop::{EpisodeHook, EpisodeLoop, OwnAgents};

/// The paper's evaluation metrics. Field names are the keys of `intentions evaluate --json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalReport {
    /// Episodes evaluated (E).
    pub episodes: u64,
    /// Fraction of the episodes with every landmark covered at the final step (reference §3.6).
    pub all_covered: f64,
    /// Agent–agent collisions per episode, self-collisions removed and each pair counted once.
    pub collisions_per_episode: f64,
    /// Mean over episodes and steps of the mean distance from a landmark to its closest agent (world
    /// units).
    pub mean_min_dist: f64,
    /// Rows: agents; columns: landmarks; fractions of the `exactly_one_episodes` episodes.
    pub exactly_one: Vec<Vec<f64>>,
    /// Episodes in which every agent covers exactly one landmark and all are covered (the denominator of
    /// `exactly_one`).
    pub exactly_one_episodes: u64,
}

/// What to evaluate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalConfig {
    /// The environment (its agent and landmark counts, the self-collision quirk).
    pub env: EnvConfig,
    /// Episodes to run (4000 in the paper's evaluations).
    pub episodes: u64,
    /// Steps per episode (25).
    pub episode_len: usize,
    /// Seed of the evaluation's streams (resets, ensemble members), independent of training's.
    pub seed: u64,
    /// Who acts in each slot.
    pub seating: SeatingRule,
}

/// The stream of the evaluation's ensemble member draws (one per configuration or recording).
pub fn member_stream(seed: u64) -> rng::ProjectRng {
    stream(seed, Stream::Evaluation, 2)
}

/// Runs `config.episodes` deterministic episodes with `policy` (all acting networks, trainer order).
pub fn evaluate(policy: &mut Policy, config: &EvalConfig) -> EvalReport {
    let mut resets = stream(config.seed, Stream::Evaluation, 0);
    let mut hook = Evaluation {
        agents: OwnAgents::new(policy, config.seating, member_stream(config.seed)),
        tally: Tally::new(&config.env),
    };
    EpisodeLoop::new(config.env, config.episode_len).run(config.episodes, &mut resets, &mut hook);
    hook.tally.report(config.episode_len)
}

/// The evaluation's hook: the own agents act, every step and episode end is tallied.
struct Evaluation<'p> {
    agents: OwnAgents<'p>,
    tally: Tally,
}

impl EpisodeHook for Evaluation<'_> {
    fn begin(&mut self, _lane: usize, _env: &SimpleSpread) {
        self.agents.draw_seating();
    }

    fn act(&mut self, _t: usize, obs: &[f32], actions: &mut [f32]) {
        self.agents.act_all(obs, actions);
    }

    fn after_step(&mut self, _lane: usize, _t: usize, env: &SimpleSpread) {
        self.tally.step(env.outcome());
    }

    fn end(&mut self, _lane: usize, env: &SimpleSpread) {
        self.tally.end_episode(env);
    }
}

/// The metrics' running sums over the episodes played so far, in the order they were played.
#[derive(Debug, Clone)]
pub struct Tally {
    n: usize,
    m: usize,
    /// The self-collisions in every step's count (n with the quirk, else 0).
    self_hits: f64,
    episodes: u64,
    covered_episodes: u64,
    collisions: f64,
    min_dist: f64,
    perfect: u64,
    preference: Vec<Vec<u64>>,
    cover: Vec<bool>,
}

impl Tally {
    /// An empty tally (no episodes) for `env`'s agent and landmark counts; with the self-collision
    /// quirk, each step's count has its n self-collisions taken off.
    pub fn new(env: &EnvConfig) -> Self {
        let (n, m) = (env.n_agents, env.n_landmarks);
        Self {
            n,
            m,
            self_hits: if env.self_collision { n as f64 } else { 0.0 },
            episodes: 0,
            covered_episodes: 0,
            collisions: 0.0,
            min_dist: 0.0,
            perfect: 0,
            preference: vec![vec![0; m]; n],
            cover: vec![false; n * m],
        }
    }

    /// Adds the step that `outcome` describes.
    pub fn step(&mut self, outcome: &StepOutcome) {
        let hits: f64 = outcome.collisions.iter().map(|&c| f64::from(c)).sum();
        self.collisions += (hits - self.self_hits) / 2.0;
        self.min_dist += outcome.min_dists / self.m as f64;
    }

    /// Adds the end of an episode, read off its final state `env`.
    pub fn end_episode(&mut self, env: &SimpleSpread) {
        let m = self.m;
        self.episodes += 1;
        let all = env.outcome().occupied as usize == m;
        if all {
            self.covered_episodes += 1;
        }
        env.cover(&mut self.cover);
        let ones: Vec<Option<usize>> = self
            .cover
            .chunks_exact(m)
            .map(|row| {
                if row.iter().filter(|&&c| c).count() == 1 {
                    row.iter().position(|&c| c)
                } else {
                    None
                }
            })
            .collect();
        if all && ones.iter().all(Option::is_some) {
            self.perfect += 1;
            for (j, l) in ones.iter().enumerate() {
                self.preference[j][l.expect("checked above")] += 1;
            }
        }
    }

    /// Adds another tally's episodes after this one's (sums in that order).
    pub fn merge(&mut self, other: &Tally) {
        assert_eq!((self.n, self.m), (other.n, other.m), "tallies of one shape");
        self.episodes += other.episodes;
        self.covered_episodes += other.covered_episodes;
        self.collisions += other.collisions;
        self.min_dist += other.min_dist;
        self.perfect += other.perfect;
        for (row, other_row) in self.preference.iter_mut().zip(&other.preference) {
            for (c, o) in row.iter_mut().zip(other_row) {
                *c += o;
            }
        }
    }

    /// The metrics of the episodes added, each `episode_len` steps long.
    pub fn report(&self, episode_len: usize) -> EvalReport {
        let e = self.episodes.max(1) as f64;
        let perfect = self.perfect;
        EvalReport {
            episodes: self.episodes,
            all_covered: self.covered_episodes as f64 / e,
            collisions_per_episode: self.collisions / e,
            mean_min_dist: self.min_dist / (e * episode_len as f64),
            exactly_one: self
                .preference
                .iter()
                .map(|row| {
                    row.iter()
                        .map(|&c| {
                            if perfect > 0 {
                                c as f64 / perfect as f64
                            } else {
                                0.0
                            }
                        })
                        .collect()
                })
                .collect(),
            exactly_one_episodes: perfect,
        }
    }
}

impl EvalReport {
    /// A table for a person.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        s.push_str(&format!("episodes                {}\n", self.episodes));
        s.push_str(&format!(
            "all landmarks covered   {:.3}\n",
            self.all_covered
        ));
        s.push_str(&format!(
            "collisions per episode  {:.3}\n",
            self.collisions_per_episode
        ));
        s.push_str(&format!(
            "mean min distance       {:.3}\n",
            self.mean_min_dist
        ));
        s.push_str(&format!(
            "exactly one landmark per agent, all covered: {} episodes (% per agent row)\n",
            self.exactly_one_episodes
        ));
        let m = self.exactly_one.first().map_or(0, Vec::len);
        s.push_str("          ");
        for l in 0..m {
            s.push_str(&format!("  L{}   ", l + 1));
        }
        s.push('\n');
        for (j, row) in self.exactly_one.iter().enumerate() {
            s.push_str(&format!("agent {}  ", j + 1));
            for v in row {
                s.push_str(&format!("{:6.1} ", 100.0 * v));
            }
            s.push('\n');
        }
        s
    }
}
