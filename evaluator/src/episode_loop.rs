//! The evaluator's one episode loop. Every episode the evaluator plays (the evaluation, lineups of
//! partners batched or not, the Sheldon grid, probe recording, the intervention's baseline, edit and
//! control, the viewer's episodes) goes through [`EpisodeLoop`]: the environments and the
//! observation and action buffers are set up once, and an [`EpisodeHook`] says who acts and what is
//! recorded.
//!
//! ```text
//! for each batch of w ≤ lanes episodes:
//!     lane k = 0..w:  env_k.reset(resets), o_k = observe(env_k);  hook.begin(k, env_k)
//!     hook.begin_batch(w)
//!     for t in 0..T:
//!         hook.act(t, o[0..w], a[0..w])                       who acts   (o: w × n × obs_dim, a: w × n × 5)
//!         lane k:  env_k.step(a_k), o_k = observe(env_k);  hook.after_step(k, t, env_k)   what is recorded
//!     lane k:  hook.end(k, env_k)
//! ```
//!
//! Resets are drawn in episode order from one stream (stream `Evaluation` 0 of the seed for the
//! evaluation's episodes), so a lane count of 1 plays episode e from the e-th reset, and so does any
//! other lane count. The hooks draw their own streams (seatings, partner noise) in the same order the
//! episodes are played.

use common::policy::{ActionMode, Policy};
use common::seating::{Seating, SeatingRule};
use mpe::{ACTION_DIM, EnvConfig, SimpleSpread};
use rng::{ProjectRng, Stream, stream};

/// Who acts and what is recorded, called by [`EpisodeLoop`] at the points of the module's loop.
/// `lane` is the episode's lane within its batch (always 0 when the loop has one lane).
pub trait EpisodeHook {
    /// Lane `lane`'s episode starts: its environment is reset and observed.
    fn begin(&mut self, _lane: usize, _env: &SimpleSpread) {}
    /// Every lane of a batch of `width` episodes has begun.
    fn begin_batch(&mut self, _width: usize) {}
    /// The actions of step `t` of every lane, `actions` (`width × n × 5`), for the observations `obs`
    /// (`width × n × obs_dim`, lane then slot order).
    fn act(&mut self, t: usize, obs: &[f32], actions: &mut [f32]);
    /// Lane `lane` took step `t`; `env` is its state after the step.
    fn after_step(&mut self, _lane: usize, _t: usize, _env: &SimpleSpread) {}
    /// Lane `lane`'s episode ended in the state `env`.
    fn end(&mut self, _lane: usize, _env: &SimpleSpread) {}
}

/// The per-step edit of a played episode: `edit(step, slot, h1)` may change slot `slot`'s first
/// hidden layer at step `step` before the rest of its forward pass.
pub type H1Edit<'e> = dyn FnMut(usize, usize, &mut [f32]) + 'e;

/// Environments (one per lane) and their observation and action buffers, reused for every episode.
#[derive(Debug, Clone)]
pub struct EpisodeLoop {
    envs: Vec<SimpleSpread>,
    obs: Vec<f32>,
    actions: Vec<f32>,
    steps: usize,
}

impl EpisodeLoop {
    /// A loop of one lane: episodes of `steps` steps of `env`, one after the other.
    pub fn new(env: EnvConfig, steps: usize) -> Self {
        Self::with_lanes(env, steps, 1)
    }

    /// A loop that steps up to `lanes` episodes in lockstep (at least 1).
    pub fn with_lanes(env: EnvConfig, steps: usize, lanes: usize) -> Self {
        assert!(lanes > 0, "at least one lane");
        let n = env.n_agents;
        Self {
            envs: (0..lanes).map(|_| SimpleSpread::new(env)).collect(),
            obs: vec![0.0; lanes * n * env.obs_dim()],
            actions: vec![0.0; lanes * n * ACTION_DIM],
            steps,
        }
    }

    /// Plays `episodes` episodes, `lanes` at a time (the last batch may be narrower), each from the
    /// next reset of `resets`.
    pub fn run(&mut self, episodes: u64, resets: &mut ProjectRng, hook: &mut impl EpisodeHook) {
        let lanes = self.envs.len() as u64;
        let mut done = 0;
        while done < episodes {
            let width = (episodes - done).min(lanes);
            self.play_batch(width as usize, resets, hook);
            done += width;
        }
    }

    /// Plays one episode from the next reset of `resets` (in lane 0).
    pub fn play(&mut self, resets: &mut ProjectRng, hook: &mut impl EpisodeHook) {
        self.play_batch(1, resets, hook);
    }

    /// Plays `width` episodes in lockstep, lane k from the k-th next reset of `resets`.
    pub fn play_batch(
        &mut self,
        width: usize,
        resets: &mut ProjectRng,
        hook: &mut impl EpisodeHook,
    ) {
        assert!(
            (1..=self.envs.len()).contains(&width),
            "1 to lanes episodes"
        );
        let config = *self.envs[0].config();
        let (obs_len, act_len) = (
            config.n_agents * config.obs_dim(),
            config.n_agents * ACTION_DIM,
        );
        for (lane, env) in self.envs[..width].iter_mut().enumerate() {
            env.reset(resets);
            env.observe_all(&mut self.obs[lane * obs_len..(lane + 1) * obs_len]);
            hook.begin(lane, env);
        }
        hook.begin_batch(width);
        for t in 0..self.steps {
            hook.act(
                t,
                &self.obs[..width * obs_len],
                &mut self.actions[..width * act_len],
            );
            for (lane, env) in self.envs[..width].iter_mut().enumerate() {
                env.step(&self.actions[lane * act_len..(lane + 1) * act_len]);
                env.observe_all(&mut self.obs[lane * obs_len..(lane + 1) * obs_len]);
                hook.after_step(lane, t, env);
            }
        }
        for (lane, env) in self.envs[..width].iter().enumerate() {
            hook.end(lane, env);
        }
    }
}

/// The run's own acting networks in the evaluation seating, acting deterministically (softmax of the
/// logits): trainer `seating.trainer[i]` in slot i, the seating drawn per episode from `members`.
#[derive(Debug)]
pub struct OwnAgents<'p> {
    policy: &'p mut Policy,
    rule: SeatingRule,
    members: ProjectRng,
    /// The seating of the current episode (the rule's fixed seating until the first draw).
    pub seating: Seating,
    /// Deterministic actions draw no noise; the stream only satisfies `Policy::act`'s signature.
    no_noise: ProjectRng,
}

impl<'p> OwnAgents<'p> {
    /// `policy`'s networks seated by `rule`, the seatings drawn from `members`.
    pub fn new(policy: &'p mut Policy, rule: SeatingRule, members: ProjectRng) -> Self {
        Self {
            policy,
            seating: rule.fixed(),
            rule,
            members,
            no_noise: stream(0, Stream::Evaluation, 1),
        }
    }

    /// Draws the seating of the episode that starts now.
    pub fn draw_seating(&mut self) {
        self.seating = self.rule.episode(&mut self.members);
    }

    /// Slot `slot`'s action for its observation `obs` into `action` (5 values); `edit` may change
    /// the first hidden layer before the rest of the forward pass (`Policy::act_with_h1`).
    pub fn act(
        &mut self,
        slot: usize,
        obs: &[f32],
        action: &mut [f32],
        edit: impl FnOnce(&mut [f32]),
    ) {
        let trainer = self.seating.trainer[slot];
        self.policy.act_with_h1(
            trainer,
            obs,
            ActionMode::Mode,
            &mut self.no_noise,
            action,
            edit,
        );
    }

    /// Every slot's action (`obs`: n × obs_dim, `actions`: n × 5), h1 unedited.
    pub fn act_all(&mut self, obs: &[f32], actions: &mut [f32]) {
        let dim = obs.len() / self.seating.trainer.len();
        for (i, (o, a)) in obs
            .chunks_exact(dim)
            .zip(actions.chunks_exact_mut(ACTION_DIM))
            .enumerate()
        {
            self.act(i, o, a, |_| {});
        }
    }

    /// The activations (h1, h2, logits) of the forward pass that chose slot `slot`'s last action.
    pub fn activations(&self, slot: usize) -> &nn::Activations<f32> {
        self.policy.activations(self.seating.trainer[slot])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mpe::sheldon_partner::Sheldon;

    /// Sheldons heading for landmark (slot + 1) mod 3, recording every episode's start and end
    /// positions in the order the loop reports them.
    #[derive(Default)]
    struct Recorded {
        starts: Vec<Vec<[f64; 2]>>,
        ends: Vec<Vec<[f64; 2]>>,
        steps: usize,
        batches: Vec<usize>,
    }

    fn positions(env: &SimpleSpread) -> Vec<[f64; 2]> {
        env.agents().iter().map(|a| a.pos).collect()
    }

    impl EpisodeHook for Recorded {
        fn begin(&mut self, _lane: usize, env: &SimpleSpread) {
            self.starts.push(positions(env));
        }
        fn begin_batch(&mut self, width: usize) {
            self.batches.push(width);
        }
        fn act(&mut self, _t: usize, obs: &[f32], actions: &mut [f32]) {
            for (k, (o, a)) in obs
                .chunks_exact(18)
                .zip(actions.chunks_exact_mut(ACTION_DIM))
                .enumerate()
            {
                Sheldon::new((k % 3 + 1) % 3).act(o, a);
            }
        }
        fn after_step(&mut self, _lane: usize, _t: usize, _env: &SimpleSpread) {
            self.steps += 1;
        }
        fn end(&mut self, _lane: usize, env: &SimpleSpread) {
            self.ends.push(positions(env));
        }
    }

    fn run(lanes: usize) -> Recorded {
        let mut hook = Recorded::default();
        let mut resets = stream(3, Stream::Evaluation, 0);
        EpisodeLoop::with_lanes(EnvConfig::default(), 25, lanes).run(11, &mut resets, &mut hook);
        hook
    }

    #[test]
    fn lanes_in_lockstep_play_the_episodes_one_lane_plays_one_after_the_other() {
        let one = run(1);
        assert_eq!(one.starts.len(), 11);
        assert_eq!(one.steps, 11 * 25);
        assert_eq!(one.batches, vec![1; 11]);
        assert_ne!(one.starts[0], one.starts[1], "each episode its own reset");
        for lanes in [2, 4, 11, 16] {
            let many = run(lanes);
            assert_eq!(many.starts, one.starts, "{lanes} lanes");
            assert_eq!(many.ends, one.ends, "{lanes} lanes");
            assert_eq!(many.steps, one.steps);
            assert_eq!(many.batches.iter().sum::<usize>(), 11);
        }
        assert_eq!(run(4).batches, vec![4, 4, 3], "the last batch is narrower");
    }
}
