//! The learner's work, independent of the transport: consume batches of transition records in arrival
//! order, run the update rounds they make due, and keep the run's books (metrics.csv, checkpoints).
//!
//! Records are stored and counted one by one, so the update schedule is exactly the serial one of
//! reference §2.5: a round after every `update_every` received steps once `min_replay` are stored.
//! Metrics rows and checkpoints are written at the end of the batch that crosses their episode
//! mark; with the inproc transport and in lockstep, batches end on update boundaries, which
//! 1000-episode marks are.
//!
//! A stop (SIGINT or SIGTERM) saves the replay buffer with its checkpoint, and a resume restores it
//! when its episode stamp is that of the newest checkpoint: with batches that end at episode
//! boundaries the resumed run is then the uninterrupted one. What else the learner holds is either in
//! the checkpoint or recomputed before it is used: the shuffle's trainer order is read from every
//! stored record before the update it orders, the update workspace is scratch space, and the metrics
//! window, the reward shown and the policy lag only feed metrics.csv and the progress line (the
//! rows after a resume cover a shorter window). Each resume is recorded in `resumes.csv`.

use std::time::Instant;

use common::checkpoint::{Checkpoint, RolloutRngs, SavedRollout};
use common::config::RunConfig;
use common::error::{CommonError, io_error};
use common::run_dir::{Resume, RunDir};
use common::seating::{Seating, SeatingRule};
use common::transition::TransitionLayout;
use ipc::TransitionBatchV1;

use crate::metrics::{MetricsWriter, RowStamp, Window};
use crate::receipts::Receipts;
use crate::replay::Replay;
use crate::update_schedule::Learner;

/// Options of the learner that do not change what it computes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CoreOptions {
    /// Save the replay buffer beside every checkpoint.
    pub checkpoint_replay: bool,
    /// Threads of the update round's passes and products (`DeployConfig::learner_threads`).
    pub learner_threads: usize,
    /// Cores the learner's threads are pinned to, in order (`DeployConfig::cores`; empty: none).
    pub cores: Vec<usize>,
}

/// What consuming one batch did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Consumed {
    /// Update rounds run (each is a new weights version).
    pub rounds: u64,
    /// Records stored (records after the last training episode are dropped).
    pub accepted: usize,
    /// The episode budget is spent; the final checkpoint is written.
    pub finished: bool,
}

/// Policy lag: how many weight versions behind the acting policy was, per batch.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LagStats {
    /// Batches counted (since this process started).
    pub batches: u64,
    /// Sum over those batches of the lag, in weight versions.
    pub sum: u64,
    /// Largest lag of a batch, in weight versions.
    pub max: u64,
}

impl LagStats {
    /// Mean lag per batch, in weight versions (0 before the first batch).
    pub fn mean(&self) -> f64 {
        self.sum as f64 / self.batches.max(1) as f64
    }
}

/// The learner and the run's books.
#[derive(Debug)]
pub struct LearnerCore {
    learner: Learner,
    run_dir: RunDir,
    options: CoreOptions,
    metrics: MetricsWriter,
    window: Window,
    last_reward: f64,
    episodes: u64,
    /// Each actor's rollout as last reported (what a checkpoint saves for it): its streams, its
    /// seating for the next step (the `next_seating` of its last record), and whether its last batch
    /// ended an episode.
    rollouts: Vec<Option<SavedRollout>>,
    lag: LagStats,
    /// What arrived from each actor (every batch, also those after the end).
    receipts: Receipts,
    started: Instant,
    /// Episodes and steps of the last checkpoint written (or resumed from).
    last_saved: Option<(u64, u64)>,
    finished: bool,
}

impl LearnerCore {
    /// A new run in `run_dir` (created, config written); metrics.csv is started.
    pub fn new(
        config: RunConfig,
        run_dir: RunDir,
        options: CoreOptions,
    ) -> Result<Self, CommonError> {
        let metrics = MetricsWriter::create(&run_dir.metrics())?;
        Ok(Self::with(
            Learner::new(config),
            run_dir,
            options,
            metrics,
            0,
            Vec::new(),
        ))
    }

    /// The run in `run_dir` resumed from its newest checkpoint, and what the resume restored (also
    /// appended to resumes.csv). The replay buffer saved with that checkpoint is restored when its
    /// episode stamp matches; otherwise (a crash: no replay, or one of an earlier stop) the buffer
    /// refills before updates resume.
    pub fn resume_newest(
        run_dir: RunDir,
        options: CoreOptions,
    ) -> Result<(Self, Resume), CommonError> {
        let path = Checkpoint::latest_in(&run_dir.root)?.ok_or_else(|| CommonError::BadFile {
            path: run_dir.checkpoints(),
            problem: "no checkpoint to resume from".into(),
        })?;
        let checkpoint = Checkpoint::load(&path)?;
        let episodes = checkpoint.progress.episodes;
        let replay_path = run_dir.replay();
        let name = |p: &std::path::Path| {
            p.file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned())
        };
        let mut missing = Vec::new();
        let replay = match Replay::saved_episodes(&replay_path)? {
            Some(stamp) if stamp == episodes => {
                let layout = TransitionLayout::for_run(&checkpoint.config);
                Some(Replay::load(&replay_path, layout, episodes)?)
            }
            Some(stamp) => {
                missing.push(format!(
                    "the replay buffer refills ({} is of episode {stamp} and {} of {episodes})",
                    name(&replay_path),
                    name(&path)
                ));
                None
            }
            None => {
                missing.push(format!(
                    "the replay buffer refills (none was saved with {})",
                    name(&path)
                ));
                None
            }
        };
        let rngs = &checkpoint.rngs;
        for actor in 0..rngs.rollouts.len() {
            if !rngs
                .saved_rollout(actor)
                .is_some_and(|r| r.at_episode_start)
            {
                missing.push(format!(
                    "actor {actor} starts a fresh episode (it stopped mid-episode)"
                ));
            }
        }
        let resume = Resume {
            episodes,
            exact: missing.is_empty(),
            reason: if missing.is_empty() {
                "replay buffer and episode boundaries restored".into()
            } else {
                missing.join("; ")
            },
        };
        let core = Self::resume(checkpoint, replay, run_dir, options)?;
        core.run_dir.record_resume(&resume)?;
        Ok((core, resume))
    }

    /// A run resumed from `checkpoint`; metrics.csv is appended to. The replay buffer is `replay` when
    /// one was saved, otherwise empty (and refills before updates resume).
    pub fn resume(
        checkpoint: Checkpoint,
        replay: Option<Replay>,
        run_dir: RunDir,
        options: CoreOptions,
    ) -> Result<Self, CommonError> {
        let metrics = MetricsWriter::append(&run_dir.metrics())?;
        let episodes = checkpoint.progress.episodes;
        let rollouts = (0..checkpoint.rngs.rollouts.len())
            .map(|actor| checkpoint.rngs.saved_rollout(actor))
            .collect();
        let mut learner = Learner::from_checkpoint(checkpoint);
        if let Some(replay) = replay {
            learner.set_replay(replay);
        }
        let mut core = Self::with(learner, run_dir, options, metrics, episodes, rollouts);
        core.last_saved = Some((episodes, core.learner.steps()));
        Ok(core)
    }

    fn with(
        learner: Learner,
        run_dir: RunDir,
        options: CoreOptions,
        metrics: MetricsWriter,
        episodes: u64,
        rollouts: Vec<Option<SavedRollout>>,
    ) -> Self {
        let mut learner = learner;
        learner.set_threads(options.learner_threads, &options.cores);
        Self {
            learner,
            run_dir,
            options,
            metrics,
            window: Window::default(),
            last_reward: f64::NAN,
            episodes,
            rollouts,
            lag: LagStats::default(),
            receipts: Receipts::default(),
            started: Instant::now(),
            last_saved: None,
            finished: false,
        }
    }

    /// The learner: networks, optimisers, replay and counters.
    pub fn learner(&self) -> &Learner {
        &self.learner
    }

    /// The run directory it writes to.
    pub fn run_dir(&self) -> &RunDir {
        &self.run_dir
    }

    /// The run's configuration.
    pub fn config(&self) -> &RunConfig {
        self.learner.config()
    }

    /// Training episodes consumed (ended by a stored record), up to `train.episodes`.
    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// The policy lag of the batches consumed since this process started.
    pub fn lag(&self) -> LagStats {
        self.lag
    }

    /// Whether the episode budget is spent (the final checkpoint is then written).
    pub fn is_finished(&self) -> bool {
        self.finished
    }

    /// What arrived from each actor so far.
    pub fn receipts(&self) -> &Receipts {
        &self.receipts
    }

    /// Mean per-agent episode reward of the last complete metrics window (NaN before the first).
    pub fn recent_reward(&self) -> f64 {
        if self.window.episodes() > 0 {
            self.window.mean_reward()
        } else {
            self.last_reward
        }
    }

    /// The current weights version: one per update round.
    pub fn weights_version(&self) -> u64 {
        self.learner.update_rounds()
    }

    /// The rollout actor `actor` should continue when (re)started: the one saved in the checkpoint
    /// this run resumed from, if any (taken once).
    pub fn take_saved_rollout(&mut self, actor: usize) -> Option<SavedRollout> {
        self.rollouts.get_mut(actor).and_then(Option::take)
    }

    /// Every acting network's parameters, in trainer order (the weights message payload).
    pub fn actor_params(&self, out: &mut Vec<f32>) {
        out.clear();
        for actor in self.learner.actors() {
            out.extend_from_slice(actor.params());
        }
    }

    /// Stores a batch, runs the rounds it makes due, and writes metrics rows and checkpoints whose
    /// marks it crosses. Batches after the end are ignored.
    pub fn consume(
        &mut self,
        header: &TransitionBatchV1,
        records: &[f32],
    ) -> Result<Consumed, CommonError> {
        let mut done = Consumed::default();
        self.receipts.add(header);
        if self.finished {
            return Ok(done);
        }
        let len = header.record_len as usize;
        let episode_len = self.config().train.episode_len;
        let target = self.config().train.episodes;
        let lag = self
            .weights_version()
            .saturating_sub(header.weights_version);
        self.lag.batches += 1;
        self.lag.sum += lag;
        self.lag.max = self.lag.max.max(lag);
        let episodes_before = self.episodes;
        let actor = header.actor_id as usize;
        let mut last_record: Option<&[f32]> = None;
        for (r, record) in records
            .chunks_exact(len)
            .take(header.records as usize)
            .enumerate()
        {
            last_record = Some(record);
            if let Some(round) = self.learner.observe_from(actor, record) {
                self.window.add_round(&round);
                done.rounds += 1;
            }
            done.accepted += 1;
            if (header.first_episode_step as usize + r + 1).is_multiple_of(episode_len) {
                self.episodes += 1;
                if self.episodes >= target {
                    break;
                }
            }
        }
        if self.rollouts.len() <= actor {
            self.rollouts.resize(actor + 1, None);
        }
        let layout = self.learner.replay().layout();
        let seating = match last_record {
            Some(record) => Seating::read(&record[layout.next_seating()]),
            None => self.rollouts[actor]
                .as_ref()
                .map_or_else(|| self.fixed_seating(), |r| r.seating.clone()),
        };
        let at_episode_start = (u64::from(header.first_episode_step) + u64::from(header.records))
            .is_multiple_of(episode_len as u64);
        self.rollouts[actor] =
            RolloutRngs::from_bytes(&header.rng_state).map(|rngs| SavedRollout {
                rngs,
                seating,
                at_episode_start,
            });
        self.window.add_episode_sums(&header.episodes);
        let t = &self.config().train;
        let (metrics_every, save_every) = (t.metrics_every, t.save_every);
        // A mark is crossed when this batch ended an episode whose count is a multiple of `every`,
        // or the last one.
        let episodes = self.episodes;
        let crossed = |every: u64| {
            episodes > episodes_before
                && (episodes / every > episodes_before / every || episodes >= target)
        };
        if crossed(metrics_every) {
            self.write_metrics()?;
        }
        if self.episodes >= target {
            self.finished = true;
            done.finished = true;
        }
        if crossed(save_every) || self.finished {
            self.save_checkpoint()?;
        }
        Ok(done)
    }

    fn write_metrics(&mut self) -> Result<(), CommonError> {
        let stamp = RowStamp {
            episodes: self.episodes,
            steps: self.learner.steps(),
            update_rounds: self.learner.update_rounds(),
            lag_mean: self.lag.mean(),
            lag_max: self.lag.max,
            wall_seconds: self.started.elapsed().as_secs_f64(),
        };
        self.metrics.write(stamp, &self.window)?;
        self.last_reward = self.window.mean_reward();
        self.window = Window::default();
        Ok(())
    }

    /// The checkpoint of the current state.
    pub fn checkpoint(&self) -> Checkpoint {
        // Only actors that reported (index = actor id as long as every actor reported).
        let rollouts: Vec<SavedRollout> = self.rollouts.iter().flatten().cloned().collect();
        self.learner.checkpoint(self.episodes, &rollouts)
    }

    fn fixed_seating(&self) -> Seating {
        SeatingRule::training(self.config()).fixed()
    }

    /// Writes the checkpoint of the current state (atomically; a failure leaves the last good one),
    /// with the replay buffer under `--checkpoint-replay`.
    pub fn save_checkpoint(&mut self) -> Result<(), CommonError> {
        self.save(self.options.checkpoint_replay)
    }

    /// Writes the checkpoint unless this state's is written already, and the replay buffer stamped
    /// with it if `with_replay`. A checkpoint written without the replay makes a saved one stale for
    /// good (resumes read the newest checkpoint only), so that file is removed: it can be 564 MB.
    fn save(&mut self, with_replay: bool) -> Result<(), CommonError> {
        let now = (self.episodes, self.learner.steps());
        if self.last_saved != Some(now) || self.finished {
            self.checkpoint()
                .save(&self.run_dir.checkpoint(self.episodes))?;
            self.last_saved = Some(now);
            if !with_replay {
                let path = self.run_dir.replay();
                match std::fs::remove_file(&path) {
                    Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                        return Err(io_error(&path, e));
                    }
                    _ => {}
                }
            }
        }
        if with_replay {
            self.learner
                .replay()
                .save(&self.run_dir.replay(), self.episodes)?;
        }
        Ok(())
    }

    /// On an interruption: a final metrics row, and the checkpoint of what has been done with the
    /// replay buffer beside it, so that `--resume` continues exactly.
    pub fn interrupt(&mut self) -> Result<(), CommonError> {
        if self.window.episodes() > 0 {
            self.write_metrics()?;
        }
        self.save(true)
    }
}
