//! `--transport inproc`: the actor and learner libraries wired together in one process, stepped
//! serially. This is the reference loop of spec §2.5 step for step: act, step, store, update when due,
//! and the acting policy takes the new weights right after each update round.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use actor::policy::Policy;
use actor::rollout::{Rollout, RolloutRngs};
use anyhow::{Context, Result};
use common::checkpoint::Checkpoint;
use common::config::RunConfig;
use common::rng::{Stream, stream};
use indicatif::{ProgressBar, ProgressStyle};
use learner::Learner;

use crate::metrics::{MetricsWriter, RowStamp, Window};
use crate::run_dir::RunDir;

/// How a training run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainSummary {
    pub episodes: u64,
    pub steps: u64,
    pub update_rounds: u64,
    pub wall_seconds: f64,
    pub interrupted: bool,
}

/// Trains `config` in `run_dir` (already created, config written) until the episode budget is spent or
/// `stop` is raised; checkpoints every `save_every` episodes, at the end, and on interruption.
pub fn train(config: &RunConfig, run_dir: &RunDir, progress: bool, stop: &AtomicBool) -> Result<TrainSummary> {
    let seed = config.train.seed;
    let mut learner = Learner::new(config.clone());
    let mut policy = Policy::new(learner.actors().cloned().collect());
    let mut rollout = Rollout::new(
        config.env,
        config.train.episode_len,
        RolloutRngs { environment: stream(seed, Stream::Environment, 0), exploration: stream(seed, Stream::Exploration, 0) },
    );
    let mut record = vec![0.0f32; rollout.layout().len()];
    let mut metrics = MetricsWriter::create(&run_dir.metrics())?;
    let mut window = Window::default();
    let target = config.train.episodes;
    let bar = progress_bar(target, progress);
    let started = Instant::now();
    let mut episodes = 0u64;
    let save = |learner: &Learner, rollout: &Rollout, episodes: u64| -> Result<()> {
        let checkpoint: Checkpoint =
            learner.checkpoint(episodes, rollout.rngs.environment.clone(), rollout.rngs.exploration.clone());
        let path = run_dir.checkpoints().join(Checkpoint::file_name(episodes));
        checkpoint.save(&path).with_context(|| "cannot write a checkpoint (the last good one is kept)".to_string())
    };
    let mut interrupted = false;
    while episodes < target {
        if stop.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        let finished = rollout.step(&mut policy, &mut record);
        if let Some(round) = learner.observe(&record) {
            for (i, actor) in learner.actors().enumerate() {
                policy.set_params(i, actor.params());
            }
            window.add_round(&round);
        }
        let Some(stats) = finished else { continue };
        episodes += 1;
        window.add_episode(&stats);
        if episodes.is_multiple_of(config.train.metrics_every) || episodes == target {
            let stamp = RowStamp {
                episodes,
                steps: learner.steps(),
                update_rounds: learner.update_rounds(),
                wall_seconds: started.elapsed().as_secs_f64(),
            };
            metrics.write(stamp, &window).with_context(|| format!("cannot write {}", run_dir.metrics().display()))?;
            bar.set_message(status(&learner, started, window.mean_reward()));
            window = Window::default();
        } else if episodes.is_multiple_of(50) {
            bar.set_message(status(&learner, started, window.mean_reward()));
        }
        bar.set_position(episodes);
        if episodes.is_multiple_of(config.train.save_every) || episodes == target {
            save(&learner, &rollout, episodes)?;
        }
    }
    if interrupted {
        save(&learner, &rollout, episodes)?;
    }
    bar.finish_and_clear();
    Ok(TrainSummary {
        episodes,
        steps: learner.steps(),
        update_rounds: learner.update_rounds(),
        wall_seconds: started.elapsed().as_secs_f64(),
        interrupted,
    })
}

fn progress_bar(len: u64, visible: bool) -> ProgressBar {
    if !visible {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} episodes  {msg}  ETA {eta}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    bar
}

fn status(learner: &Learner, started: Instant, recent_reward: f64) -> String {
    let secs = started.elapsed().as_secs_f64().max(1e-9);
    format!(
        "{:.0} steps/s  {:.1} updates/s  reward {:.1}",
        learner.steps() as f64 / secs,
        learner.update_rounds() as f64 / secs,
        recent_reward
    )
}
