//! The rollout loop of reference §2.5: act, step, record the transition, reset after 25 steps.
//!
//! The training scheme decides which actor network acts in each slot ([`Seating`]): slot i acts with
//! the policy's network `seating.trainer[i]`. The seating of each step and the one after it are
//! written into the record (`common::transition`); after a step the rule redraws it (episode end, or
//! every step for the `step` variants) from the rollout's `scheme` stream.
//!
//! The environment is reset eagerly, at the end of each episode, so the streams a batch reports are
//! those after the next episode's reset; `episode_start_environment` keeps the stream from before it,
//! which is where [`Rollout::resume`] resets from to continue exactly at an episode boundary.

pub use common::checkpoint::{RolloutRngs, SavedRollout};
use common::config::RunConfig;
use common::policy::{ActionMode, Policy};
use common::seating::{Seating, SeatingRule};
use common::transition::{LANDMARK_PENDING, NO_LANDMARK, TransitionLayout};
use mpe::{ACTION_DIM, EnvConfig, SimpleSpread};

/// What one finished episode looked like (for the learning curve).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EpisodeStats {
    /// Mean over agents of the episode's summed reward.
    pub mean_agent_reward: f64,
    /// All landmarks covered at the final step.
    pub all_covered: bool,
    /// Agent–agent collisions over the episode, self excluded, each pair once.
    pub collisions: f64,
    /// Mean over steps of the mean distance from a landmark to its closest agent.
    pub mean_min_dist: f64,
}

/// Running sums of the current episode.
#[derive(Debug, Clone, Default)]
struct EpisodeSums {
    reward: f64,
    collisions: f64,
    min_dist: f64,
}

/// One environment driven by a policy snapshot, producing transition records.
#[derive(Debug, Clone)]
pub struct Rollout {
    env: SimpleSpread,
    layout: TransitionLayout,
    episode_len: usize,
    obs: Vec<f32>,
    actions: Vec<f32>,
    episode_step: usize,
    sums: EpisodeSums,
    rule: SeatingRule,
    seating: Seating,
    /// Scratch for the final cover (n × L), with the intention objective's labels.
    cover: Vec<bool>,
    /// The rollout's random streams, current (what a batch header and a checkpoint carry).
    pub rngs: RolloutRngs,
}

impl Rollout {
    /// A rollout whose first episode starts now (the environment is reset from `rngs.environment`).
    /// `resumed` is the seating saved with the rollout streams of a resumed run; a fresh rollout starts
    /// with [`SeatingRule::first`].
    pub fn new(
        env_config: EnvConfig,
        episode_len: usize,
        mut rngs: RolloutRngs,
        rule: SeatingRule,
        resumed: Option<Seating>,
    ) -> Self {
        let mut env = SimpleSpread::new(env_config);
        start_episode(&mut env, &mut rngs);
        let seating = resumed.unwrap_or_else(|| rule.first(&mut rngs.scheme));
        assert_eq!(
            seating.trainer.len(),
            env_config.n_agents,
            "a seating of another agent count"
        );
        let layout = TransitionLayout {
            partner_actions: rule.scheme == common::config::Scheme::Population,
            ..TransitionLayout::new(&env_config)
        };
        let mut obs = vec![0.0; layout.obs().len()];
        env.observe_all(&mut obs);
        Self {
            env,
            layout,
            episode_len,
            obs,
            actions: vec![0.0; env_config.n_agents * ACTION_DIM],
            episode_step: 0,
            sums: EpisodeSums::default(),
            rule,
            seating,
            cover: vec![false; env_config.n_agents * env_config.n_landmarks],
            rngs,
        }
    }

    /// The training rollout of `run`: resumed from `saved` when given, otherwise fresh from `rngs`;
    /// its records of `TransitionLayout::for_run(run)`.
    pub fn for_run(run: &RunConfig, rngs: RolloutRngs, saved: Option<SavedRollout>) -> Self {
        let (env, episode_len, rule) = (run.env, run.train.episode_len, SeatingRule::training(run));
        let rollout = match saved {
            Some(saved) => Self::resume(env, episode_len, rule, saved),
            None => Self::new(env, episode_len, rngs, rule, None),
        };
        rollout.with_layout(TransitionLayout::for_run(run))
    }

    /// The same rollout writing records of `layout` (`TransitionLayout::for_run` of its run: with the
    /// final landmarks when the run has the intention objective).
    pub fn with_layout(mut self, layout: TransitionLayout) -> Self {
        assert_eq!(
            (layout.n_agents, layout.obs_dim, layout.partner_actions),
            (
                self.layout.n_agents,
                self.layout.obs_dim,
                self.layout.partner_actions
            ),
            "a layout of another environment or scheme"
        );
        self.layout = layout;
        self
    }

    /// A rollout that continues from a checkpoint. Saved at an episode boundary, it is the rollout the
    /// interrupted run had: the current episode's reset is redone from the stream before it, which
    /// lands on the saved environment stream. Saved mid-episode (free-running actors), the interrupted
    /// episode cannot be continued (the environment's state is not saved): a fresh one starts from the
    /// saved environment stream.
    pub fn resume(
        env_config: EnvConfig,
        episode_len: usize,
        rule: SeatingRule,
        saved: SavedRollout,
    ) -> Self {
        let SavedRollout {
            mut rngs,
            seating,
            at_episode_start,
        } = saved;
        if !at_episode_start {
            return Self::new(env_config, episode_len, rngs, rule, Some(seating));
        }
        let after_reset = rngs.environment.clone();
        rngs.environment.clone_from(&rngs.episode_start_environment);
        let rollout = Self::new(env_config, episode_len, rngs, rule, Some(seating));
        assert!(
            rollout.rngs.environment == after_reset,
            "the episode-start environment stream does not lead to the saved one"
        );
        rollout
    }

    /// Who acts in each slot at the next step.
    pub fn seating(&self) -> &Seating {
        &self.seating
    }

    /// The layout of the records it writes.
    pub fn layout(&self) -> TransitionLayout {
        self.layout
    }

    /// Steps taken in the current episode (0 at an episode start).
    pub fn episode_step(&self) -> usize {
        self.episode_step
    }

    /// How network `network` acts in training: sampled, or its mode for a frozen partner.
    fn mode_of(&self, network: usize) -> ActionMode {
        if self.rule.is_partner(network) {
            ActionMode::Mode
        } else {
            ActionMode::Sample
        }
    }

    /// One joint step with Gumbel-softmax actions (a population's frozen partners act with their
    /// mode and draw no noise). Writes the transition into `record` (`layout().len()` floats) and
    /// returns the episode's statistics when this step ended it.
    pub fn step(&mut self, policy: &mut Policy, record: &mut [f32]) -> Option<EpisodeStats> {
        let n = self.layout.n_agents;
        let dim = self.layout.obs_dim;
        for i in 0..n {
            let network = self.seating.trainer[i];
            policy.act(
                network,
                &self.obs[i * dim..(i + 1) * dim],
                self.mode_of(network),
                &mut self.rngs.exploration,
                &mut self.actions[i * ACTION_DIM..(i + 1) * ACTION_DIM],
            );
        }
        self.env.step(&self.actions);
        let out = self.env.outcome();
        record[self.layout.obs()].copy_from_slice(&self.obs);
        record[self.layout.actions()].copy_from_slice(&self.actions);
        for (r, &x) in record[self.layout.rewards()].iter_mut().zip(&out.rewards) {
            *r = x as f32;
        }
        self.env.observe_all(&mut record[self.layout.next_obs()]);
        record[self.layout.done()].fill(0.0);
        self.obs.copy_from_slice(&record[self.layout.next_obs()]);
        if self.layout.partner_actions {
            // a'_j of every partner slot: the partner's mode at o'_j (the action it takes next,
            // unless the episode ends here)
            let next = self.layout.partner_next_actions();
            let out = &mut record[next];
            out.fill(0.0);
            for i in 0..n {
                let network = self.seating.trainer[i];
                if self.rule.is_partner(network) {
                    policy.act(
                        network,
                        &self.obs[i * dim..(i + 1) * dim],
                        ActionMode::Mode,
                        &mut self.rngs.exploration,
                        &mut out[i * ACTION_DIM..(i + 1) * ACTION_DIM],
                    );
                }
            }
        }
        self.seating.write(&mut record[self.layout.seating()]);
        let terminal = self.episode_step + 1 >= self.episode_len;
        self.rule
            .after_step(terminal, &mut self.rngs.scheme, &mut self.seating);
        self.seating.write(&mut record[self.layout.next_seating()]);
        if self.layout.final_landmarks {
            let out = &mut record[self.layout.final_landmarks()];
            write_final_landmarks(&self.env, terminal, &mut self.cover, out);
        }

        self.sums.reward += out.rewards.iter().sum::<f64>() / n as f64;
        let self_hits = if self.env.config().self_collision {
            n as f64
        } else {
            0.0
        };
        self.sums.collisions +=
            (out.collisions.iter().map(|&c| f64::from(c)).sum::<f64>() - self_hits) / 2.0;
        self.sums.min_dist += out.min_dists / self.env.config().n_landmarks as f64;
        self.episode_step += 1;
        if self.episode_step < self.episode_len {
            return None;
        }
        let stats = EpisodeStats {
            mean_agent_reward: self.sums.reward,
            all_covered: out.occupied as usize == self.env.config().n_landmarks,
            collisions: self.sums.collisions,
            mean_min_dist: self.sums.min_dist / self.episode_len as f64,
        };
        self.sums = EpisodeSums::default();
        self.episode_step = 0;
        start_episode(&mut self.env, &mut self.rngs);
        self.env.observe_all(&mut self.obs);
        Some(stats)
    }
}

/// The intention objective's labels into `out` (n floats, `common::transition`): at an episode's
/// last step, the landmark each agent covers (the one within 0.1, or [`NO_LANDMARK`]); before it,
/// pending. `cover` is scratch of n × L.
fn write_final_landmarks(env: &SimpleSpread, terminal: bool, cover: &mut [bool], out: &mut [f32]) {
    if !terminal {
        out.fill(LANDMARK_PENDING);
        return;
    }
    env.cover(cover);
    let m = env.config().n_landmarks;
    for (label, covers) in out.iter_mut().zip(cover.chunks_exact(m)) {
        let mut covered = (0..m).filter(|&l| covers[l]);
        *label = match (covered.next(), covered.next()) {
            (Some(l), None) => l as f32,
            _ => NO_LANDMARK,
        };
    }
}

/// Resets the environment for a new episode, remembering the stream from before the reset.
fn start_episode(env: &mut SimpleSpread, rngs: &mut RolloutRngs) {
    rngs.episode_start_environment.clone_from(&rngs.environment);
    env.reset(&mut rngs.environment);
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::config::{RunConfig, Scheme};
    use common::testing::{actor_shape, glorot_actors};
    use rng::{Stream, stream};

    /// A rollout of `scheme` from seed 3 and a tiny random policy.
    fn rollout_and_policy(scheme: Scheme) -> (Rollout, Policy) {
        let mut run = RunConfig::default();
        run.train.scheme = scheme;
        let rule = SeatingRule::training(&run);
        let actors = glorot_actors(
            common::seating::n_acting(&run),
            actor_shape(8),
            &mut stream(1, Stream::Init, 0),
        );
        let rollout = Rollout::new(run.env, 25, RolloutRngs::derive(3, 0, 0), rule, None);
        (rollout, Policy::new(actors))
    }

    /// The next `steps` records of `rollout`.
    fn take(rollout: &mut Rollout, policy: &mut Policy, steps: usize) -> Vec<Vec<f32>> {
        (0..steps)
            .map(|_| {
                let mut record = vec![0.0; rollout.layout().len()];
                rollout.step(policy, &mut record);
                record
            })
            .collect()
    }

    fn records(scheme: Scheme, steps: usize) -> (TransitionLayout, Vec<Vec<f32>>) {
        let (mut rollout, mut policy) = rollout_and_policy(scheme);
        let layout = rollout.layout();
        (layout, take(&mut rollout, &mut policy, steps))
    }

    /// What a checkpoint saves of `rollout` after the batch that ended its last step.
    fn saved(rollout: &Rollout) -> SavedRollout {
        SavedRollout {
            rngs: rollout.rngs.clone(),
            seating: rollout.seating().clone(),
            at_episode_start: rollout.episode_step() == 0,
        }
    }

    #[test]
    fn a_rollout_resumed_at_an_episode_boundary_produces_the_records_of_the_uninterrupted_one() {
        for scheme in [Scheme::Vanilla, Scheme::Ensemble] {
            let (mut whole, mut policy) = rollout_and_policy(scheme);
            take(&mut whole, &mut policy, 100);
            let at_stop = saved(&whole);
            assert!(at_stop.at_episode_start);
            let expected = take(&mut whole, &mut policy, 75);
            let mut resumed = Rollout::resume(*whole.env.config(), 25, whole.rule, at_stop.clone());
            assert_eq!(take(&mut resumed, &mut policy, 75), expected, "{scheme:?}");
            // a rollout restarted from the saved streams as they are would reset once more
            let mut fresh = Rollout::new(
                *whole.env.config(),
                25,
                at_stop.rngs,
                whole.rule,
                Some(at_stop.seating),
            );
            assert_ne!(take(&mut fresh, &mut policy, 75), expected);
        }
    }

    #[test]
    fn a_rollout_resumed_mid_episode_starts_a_fresh_episode_from_the_saved_streams() {
        let (mut whole, mut policy) = rollout_and_policy(Scheme::Vanilla);
        take(&mut whole, &mut policy, 60);
        let at_stop = saved(&whole);
        assert!(!at_stop.at_episode_start);
        let mut resumed = Rollout::resume(*whole.env.config(), 25, whole.rule, at_stop.clone());
        let mut fresh = Rollout::new(
            *whole.env.config(),
            25,
            at_stop.rngs,
            whole.rule,
            Some(at_stop.seating),
        );
        assert_eq!(resumed.episode_step(), 0);
        assert_eq!(
            take(&mut resumed, &mut policy, 30),
            take(&mut fresh, &mut policy, 30)
        );
    }

    #[test]
    fn the_shuffle_records_the_identity_in_episode_one_and_the_next_permutation_at_its_end() {
        let (layout, records) = records(Scheme::Shuffle, 25 * 40);
        let trainer = |r: &[f32]| Seating::read(&r[layout.seating()]).trainer;
        let next = |r: &[f32]| Seating::read(&r[layout.next_seating()]).trainer;
        for r in &records[..24] {
            assert_eq!(trainer(r), vec![0, 1, 2]);
            assert_eq!(next(r), vec![0, 1, 2]);
        }
        let mut changed = 0;
        for e in 0..39 {
            let last = &records[25 * e + 24];
            // the permutation after the reset is the next episode's, constant through it
            for r in &records[25 * (e + 1)..25 * (e + 2)] {
                assert_eq!(trainer(r), next(last));
            }
            changed += usize::from(trainer(last) != next(last));
        }
        assert!(
            changed > 15,
            "about 5/6 of the redraws change the order: {changed} of 39"
        );
    }

    #[test]
    fn the_ensemble_records_members_drawn_per_episode_and_vanilla_records_the_identity() {
        let (layout, ensemble) = records(Scheme::Ensemble, 25 * 4);
        for e in 0..4 {
            let first = Seating::read(&ensemble[25 * e][layout.seating()]);
            for i in 0..3 {
                assert_eq!(first.trainer[i], 3 * i + first.member[i]);
            }
            for r in &ensemble[25 * e..25 * (e + 1)] {
                assert_eq!(Seating::read(&r[layout.seating()]), first);
            }
        }
        let (layout, vanilla) = records(Scheme::Vanilla, 30);
        for r in &vanilla {
            assert_eq!(&r[layout.seating()], &[0.0, 1.0, 2.0, 0.0, 0.0, 0.0]);
            assert_eq!(&r[layout.next_seating()], &[0.0, 1.0, 2.0, 0.0, 0.0, 0.0]);
        }
    }
}
