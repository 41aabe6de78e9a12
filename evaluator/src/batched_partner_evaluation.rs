//! A lineup of trained and scripted partners played over many episodes at once: the episodes of a
//! batch step in lockstep, and each network acts for all its (slot, episode) pairs in one batched
//! forward pass, one GEMM per layer through the project's kernel (`nn::kernel`).
//!
//! The episodes, streams and metrics are those of [`crate::partner_evaluation::evaluate_lineup`]: episode e
//! starts from the e-th reset of stream `Evaluation` 0 and each run draws its members for episode e
//! as the e-th draw of its member stream. Only the arithmetic differs: the kernel sums a layer as
//! `b + fma-chain` where batch-1 acting sums `b + w·x` step by step, so logits differ in their last
//! bits and an episode may, rarely, end otherwise. The kernel computes each column of a product
//! independently of the others, and a network with a single column is padded to two (a single
//! column would take `Mlp::forward`'s matrix–vector path), so the result does not depend on the
//! batch size nor on which runs share a batch; per-episode sums are added in episode order.

use common::partner::{Lineup, Partner, nearest};
use common::seating::Seating;
use mpe::sheldon_partner::Sheldon;
use mpe::{ACTION_DIM, SimpleSpread};
use nalgebra::DMatrix;
use nn::gumbel::softmax_in_place;
use nn::{Activations, Mlp};
use rng::{ProjectRng, Stream, stream};

use crate::episode_loop::{EpisodeHook, EpisodeLoop};
use crate::evaluate::{EvalReport, Tally, member_stream};

/// The (slot, lane) pairs one network acts for during a batch, and its buffers.
#[derive(Debug)]
struct Group {
    run: usize,
    trainer: usize,
    /// `(slot, lane)` of each input column.
    columns: Vec<(usize, usize)>,
    input: DMatrix<f32>,
    act: Activations<f32>,
}

/// `episodes` episodes of `lineup` (trained, Sheldon and nearest partners only: noisy and random
/// ones draw per slot, in episode order, which a batch does not keep), `lanes` at a time.
pub fn evaluate_batched(lineup: &Lineup, episodes: u64, seed: u64, lanes: usize) -> EvalReport {
    assert!(lanes > 0);
    assert!(
        lineup
            .seats
            .iter()
            .all(|p| !matches!(p, Partner::Noisy { .. } | Partner::Random)),
        "batched lineups are deterministic"
    );
    let env = lineup.env;
    let mut resets = stream(seed, Stream::Evaluation, 0);
    let mut hook = BatchedLineup {
        lineup,
        members: lineup.runs.iter().map(|_| member_stream(seed)).collect(),
        seatings: Vec::with_capacity(lanes),
        groups: Vec::new(),
        tallies: (0..lanes).map(|_| Tally::new(&env)).collect(),
        total: Tally::new(&env),
    };
    EpisodeLoop::with_lanes(env, lineup.episode_len, lanes).run(episodes, &mut resets, &mut hook);
    hook.total.report(lineup.episode_len)
}

/// The batched lineup's hook: each lane's seatings, the networks' batched forward passes, per-lane
/// tallies added to the total in lane (episode) order.
struct BatchedLineup<'l> {
    lineup: &'l Lineup,
    /// One member stream per run.
    members: Vec<ProjectRng>,
    /// Per lane of the batch, every run's seating.
    seatings: Vec<Vec<Seating>>,
    groups: Vec<Group>,
    tallies: Vec<Tally>,
    total: Tally,
}

impl EpisodeHook for BatchedLineup<'_> {
    fn begin(&mut self, lane: usize, env: &SimpleSpread) {
        if lane == 0 {
            self.seatings.clear();
        }
        let seating = self
            .lineup
            .runs
            .iter()
            .zip(&mut self.members)
            .map(|(run, rng)| run.rule.episode(rng))
            .collect();
        self.seatings.push(seating);
        self.tallies[lane] = Tally::new(env.config());
    }

    fn begin_batch(&mut self, _width: usize) {
        self.groups = groups(self.lineup, &self.seatings);
    }

    fn act(&mut self, _t: usize, obs: &[f32], actions: &mut [f32]) {
        let env = self.lineup.env;
        let (n, dim) = (env.n_agents, env.obs_dim());
        for group in &mut self.groups {
            group.act(self.lineup, n, obs, actions);
        }
        for (o, a) in obs
            .chunks_exact(n * dim)
            .zip(actions.chunks_exact_mut(n * ACTION_DIM))
        {
            for (slot, partner) in self.lineup.seats.iter().enumerate() {
                let (o, a) = (
                    &o[slot * dim..(slot + 1) * dim],
                    &mut a[slot * ACTION_DIM..(slot + 1) * ACTION_DIM],
                );
                match *partner {
                    Partner::Sheldon(s) => s.act(o, a),
                    Partner::Nearest { landmarks } => Sheldon::new(nearest(o, landmarks)).act(o, a),
                    _ => {}
                }
            }
        }
    }

    fn after_step(&mut self, lane: usize, _t: usize, env: &SimpleSpread) {
        self.tallies[lane].step(env.outcome());
    }

    fn end(&mut self, lane: usize, env: &SimpleSpread) {
        self.tallies[lane].end_episode(env);
        self.total.merge(&self.tallies[lane]);
    }
}

impl Group {
    /// The group's network acts for its (slot, lane) columns in one forward pass: softmax(logits)
    /// into `actions` (`lanes × n × 5`) for the observations `obs` (`lanes × n × obs_dim`).
    fn act(&mut self, lineup: &Lineup, n: usize, obs: &[f32], actions: &mut [f32]) {
        let net: &Mlp = &lineup.runs[self.run].actors[self.trainer];
        let dim = self.input.nrows();
        for (c, &(slot, lane)) in self.columns.iter().enumerate() {
            let o = (lane * n + slot) * dim;
            self.input.as_mut_slice()[c * dim..(c + 1) * dim].copy_from_slice(&obs[o..o + dim]);
        }
        net.forward(&self.input, &mut self.act);
        for (c, &(slot, lane)) in self.columns.iter().enumerate() {
            let a = (lane * n + slot) * ACTION_DIM;
            let action = &mut actions[a..a + ACTION_DIM];
            action.copy_from_slice(&self.act.out.as_slice()[c * ACTION_DIM..(c + 1) * ACTION_DIM]);
            softmax_in_place(action);
        }
    }
}

/// The networks that act in this batch, each with its (slot, lane) columns in slot-then-lane order.
fn groups(lineup: &Lineup, seatings: &[Vec<Seating>]) -> Vec<Group> {
    let mut groups: Vec<Group> = Vec::new();
    for (slot, partner) in lineup.seats.iter().enumerate() {
        let Partner::Trained(seat) = *partner else {
            continue;
        };
        for (lane, lane_seatings) in seatings.iter().enumerate() {
            let trainer = lineup.trainer(seat, &lane_seatings[seat.run]);
            let group = match groups
                .iter_mut()
                .position(|g| g.run == seat.run && g.trainer == trainer)
            {
                Some(i) => &mut groups[i],
                None => {
                    groups.push(Group {
                        run: seat.run,
                        trainer,
                        columns: Vec::new(),
                        input: DMatrix::zeros(0, 0),
                        act: Activations::new(lineup.runs[seat.run].actors[0].shape(), 0),
                    });
                    groups.last_mut().expect("just pushed")
                }
            };
            group.columns.push((slot, lane));
        }
    }
    for g in &mut groups {
        let shape = lineup.runs[g.run].actors[g.trainer].shape();
        // At least two columns: one would take the matrix–vector path and round otherwise.
        let width = g.columns.len().max(2);
        g.input = DMatrix::zeros(shape.input, width);
        g.act = Activations::new(shape, width);
    }
    groups
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::config::Scheme;
    use common::partner::{SeatedRun, TrainedSeat};
    use common::testing::small_seated_run;

    use crate::partner_evaluation::evaluate_lineup;

    fn run(scheme: Scheme, seed: u64) -> SeatedRun {
        small_seated_run(scheme, seed)
    }

    /// Agent `row_slot` of `a` with the other agents of `b`.
    fn cross(a: SeatedRun, b: SeatedRun, row_slot: usize) -> Lineup {
        let mut lineup = Lineup::own(b);
        lineup.runs.push(a);
        lineup.seats[row_slot] = Partner::Trained(TrainedSeat {
            run: 1,
            agent: row_slot,
            member: None,
        });
        lineup
    }

    #[test]
    fn the_result_does_not_depend_on_the_batch_size() {
        let lineups = [
            Lineup::own(run(Scheme::Vanilla, 1)),
            Lineup::own(run(Scheme::Ensemble, 2)),
            cross(run(Scheme::Shared, 3), run(Scheme::Ensemble, 4), 1),
            {
                let mut l = cross(run(Scheme::Vanilla, 5), run(Scheme::Shared, 6), 0);
                l.seats[2] = Partner::Nearest { landmarks: 3 };
                l
            },
        ];
        for lineup in &lineups {
            let one = evaluate_batched(lineup, 37, 9, 1);
            for lanes in [2, 5, 16, 64] {
                let other = evaluate_batched(lineup, 37, 9, lanes);
                assert_eq!(other, one, "{lanes} lanes");
                assert_eq!(other.mean_min_dist.to_bits(), one.mean_min_dist.to_bits());
            }
        }
    }

    #[test]
    fn the_batch_plays_the_episodes_of_the_sequential_evaluation_up_to_rounding() {
        // Same resets and seats; only the summation order of the layers differs, so the metrics
        // agree up to the rare episode whose end those last bits change.
        for lineup in [
            Lineup::own(run(Scheme::Vanilla, 7)),
            Lineup::own(run(Scheme::Ensemble, 8)),
            cross(run(Scheme::Vanilla, 9), run(Scheme::Shared, 10), 2),
        ] {
            let batched = evaluate_batched(&lineup, 200, 4, 64);
            let sequential = evaluate_lineup(lineup, 200, 4);
            assert_eq!(batched.episodes, 200);
            assert!(
                (batched.all_covered - sequential.all_covered).abs() <= 0.01,
                "{batched:?} vs {sequential:?}"
            );
            assert!(
                (batched.mean_min_dist - sequential.mean_min_dist).abs()
                    <= 1e-3 * sequential.mean_min_dist,
                "{batched:?} vs {sequential:?}"
            );
            assert!(
                (batched.collisions_per_episode - sequential.collisions_per_episode).abs() <= 0.05
            );
        }
    }
}
