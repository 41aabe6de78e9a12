//! The evaluation with a lineup of partners (`intentions evaluate RUN --partners SPEC`): the same
//! episodes, metrics and streams as [`crate::evaluate`], with `common::partner::Table` choosing the
//! actions.
//!
//! Streams, all `Evaluation` of the seed: index 0 the resets (the evaluation's, so every lineup plays
//! the same initial states), 2 the ensemble member draws (one copy per run of the lineup), and
//! `NOISE_STREAM + i` the noise of slot i (noisy and random partners). With the run's own agents in
//! their own slots the result is [`crate::evaluate`]'s, bit for bit.

use common::partner::{Lineup, Table, TableStreams};
use mpe::SimpleSpread;
use rng::{Stream, stream};

use crate::episode_loop::{EpisodeHook, EpisodeLoop};
use crate::evaluate::{EvalReport, Tally, member_stream};

/// `Evaluation` stream index of slot 0's partner noise (slot i: this + i).
pub const NOISE_STREAM: u64 = 100;

/// The streams of a lineup of `n` partners evaluated with `seed`.
pub fn table_streams(seed: u64, n: usize) -> TableStreams {
    TableStreams {
        members: member_stream(seed),
        noise: (0..n as u64)
            .map(|i| stream(seed, Stream::Evaluation, NOISE_STREAM + i))
            .collect(),
    }
}

/// `episodes` episodes of `lineup`, from the resets of `seed`.
pub fn evaluate_lineup(lineup: Lineup, episodes: u64, seed: u64) -> EvalReport {
    let (env, episode_len) = (lineup.env, lineup.episode_len);
    let mut resets = stream(seed, Stream::Evaluation, 0);
    let mut hook = LineupEvaluation {
        table: Table::new(lineup, table_streams(seed, env.n_agents)),
        tally: Tally::new(&env),
    };
    EpisodeLoop::new(env, episode_len).run(episodes, &mut resets, &mut hook);
    hook.tally.report(episode_len)
}

/// The lineup's hook: the table acts, every step and episode end is tallied.
struct LineupEvaluation {
    table: Table,
    tally: Tally,
}

impl EpisodeHook for LineupEvaluation {
    fn begin(&mut self, _lane: usize, _env: &SimpleSpread) {
        self.table.begin_episode();
    }

    fn act(&mut self, _t: usize, obs: &[f32], actions: &mut [f32]) {
        self.table.act(obs, actions);
    }

    fn after_step(&mut self, _lane: usize, _t: usize, env: &SimpleSpread) {
        self.tally.step(env.outcome());
    }

    fn end(&mut self, _lane: usize, env: &SimpleSpread) {
        self.tally.end_episode(env);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::config::Scheme;
    use common::partner::{Partner, SeatedRun, TrainedSeat};
    use common::policy::Policy;
    use common::testing::small_seated_run;
    use mpe::sheldon_partner::Sheldon;

    use crate::evaluate::{EvalConfig, evaluate};

    fn run(scheme: Scheme, seed: u64) -> SeatedRun {
        small_seated_run(scheme, seed)
    }

    #[test]
    fn a_run_with_its_own_agents_gives_the_evaluation_bit_for_bit() {
        for scheme in [
            Scheme::Vanilla,
            Scheme::Shuffle,
            Scheme::Shared,
            Scheme::Ensemble,
        ] {
            let run = run(scheme, 3);
            let config = EvalConfig {
                env: run.env,
                episodes: 60,
                episode_len: run.episode_len,
                seed: 11,
                seating: run.rule,
            };
            let expected = evaluate(&mut Policy::new(run.actors.clone()), &config);
            let got = evaluate_lineup(Lineup::own(run), 60, 11);
            assert_eq!(got, expected, "{scheme:?}");
            assert_eq!(
                got.mean_min_dist.to_bits(),
                expected.mean_min_dist.to_bits()
            );
        }
    }

    #[test]
    fn the_lineup_changes_the_result_and_a_lineup_replays_itself() {
        let own = run(Scheme::Vanilla, 4);
        let mut lineup = Lineup::own(own);
        lineup.seats[1] = Partner::Sheldon(Sheldon::new(0));
        lineup.seats[2] = Partner::Random;
        let a = evaluate_lineup(lineup.clone(), 40, 5);
        let b = evaluate_lineup(lineup.clone(), 40, 5);
        assert_eq!(a, b);
        let c = evaluate_lineup(lineup.clone(), 40, 6);
        assert_ne!(a, c, "another seed, other episodes");
        lineup.seats[2] = Partner::Nearest { landmarks: 3 };
        assert_ne!(evaluate_lineup(lineup, 40, 5), a);
    }

    #[test]
    fn a_partner_from_another_run_plays_with_the_own_agents() {
        let own = run(Scheme::Vanilla, 5);
        let other = run(Scheme::Ensemble, 6);
        let mut lineup = Lineup::own(own);
        lineup.runs.push(other);
        lineup.seats[0] = Partner::Trained(TrainedSeat {
            run: 1,
            agent: 0,
            member: Some(1),
        });
        let report = evaluate_lineup(lineup, 30, 1);
        assert_eq!(report.episodes, 30);
        assert_eq!(report.exactly_one.len(), 3);
        assert!((0.0..=1.0).contains(&report.all_covered));
    }
}
