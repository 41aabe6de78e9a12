//! `metrics.csv`: the learning curve, one row per `metrics_every` episodes.
//!
//! Columns: `episodes, steps, update_rounds, mean_agent_reward, all_covered, collisions_per_episode,
//! mean_min_dist, critic_loss, actor_loss, steps_per_round, lag_mean, lag_max, wall_seconds`. The episode statistics are
//! means over the window's training episodes (Gumbel-sampled actions, so below the deterministic
//! evaluation); the losses are means over the window's updates; the policy lag (weight versions
//! between the acting policy and the learner's when a batch arrived) is over the run so far.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use common::error::{CommonError, io_error};
use ipc::EpisodeSums;

use crate::update_schedule::RoundStats;

/// The first line of metrics.csv: the columns of the module docs, in order.
pub const HEADER: &str = "episodes,steps,update_rounds,mean_agent_reward,all_covered,collisions_per_episode,mean_min_dist,critic_loss,actor_loss,steps_per_round,lag_mean,lag_max,wall_seconds";

/// Sums over the current window.
#[derive(Debug, Clone, Default)]
pub struct Window {
    sums: EpisodeSums,
    updates: u64,
    critic_loss: f64,
    actor_loss: f64,
}

impl Window {
    /// Adds the episodes a batch ended.
    pub fn add_episode_sums(&mut self, s: &EpisodeSums) {
        self.sums.episodes += s.episodes;
        self.sums.reward += s.reward;
        self.sums.covered += s.covered;
        self.sums.collisions += s.collisions;
        self.sums.min_dist += s.min_dist;
    }

    /// Adds the losses of one update round (one update per trainer).
    pub fn add_round(&mut self, r: &RoundStats) {
        for t in &r.trainers {
            self.updates += 1;
            self.critic_loss += t.critic_loss;
            self.actor_loss += t.actor_loss;
        }
    }

    /// Training episodes in the window so far.
    pub fn episodes(&self) -> u64 {
        self.sums.episodes
    }

    /// Mean per-agent episode reward of the window so far.
    pub fn mean_reward(&self) -> f64 {
        self.sums.reward / self.sums.episodes.max(1) as f64
    }
}

/// The counters a row is stamped with.
#[derive(Debug, Clone, Copy)]
pub struct RowStamp {
    /// Training episodes consumed when the row is written.
    pub episodes: u64,
    /// Environment steps stored.
    pub steps: u64,
    /// Update rounds run.
    pub update_rounds: u64,
    /// Mean policy lag per batch since the learner process started, in weight versions.
    pub lag_mean: f64,
    /// Largest policy lag of a batch, in weight versions.
    pub lag_max: u64,
    /// Seconds since the learner process started.
    pub wall_seconds: f64,
}

/// Appends rows to metrics.csv, flushing each.
#[derive(Debug)]
pub struct MetricsWriter {
    path: PathBuf,
    out: BufWriter<File>,
}

impl MetricsWriter {
    /// A new file with its header.
    pub fn create(path: &Path) -> Result<Self, CommonError> {
        let file = File::create(path).map_err(|e| io_error(path, e))?;
        let mut writer = Self {
            path: path.to_owned(),
            out: BufWriter::new(file),
        };
        writeln!(writer.out, "{HEADER}").map_err(|e| io_error(path, e))?;
        Ok(writer)
    }

    /// An existing file, continued (a resumed run); created with its header if missing.
    pub fn append(path: &Path) -> Result<Self, CommonError> {
        if !path.exists() {
            return Self::create(path);
        }
        let file = OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| io_error(path, e))?;
        Ok(Self {
            path: path.to_owned(),
            out: BufWriter::new(file),
        })
    }

    /// Appends the row of window `w` stamped with `stamp` and flushes: episode statistics are means over
    /// the window's episodes, losses means over its updates (empty cells when it had none).
    pub fn write(&mut self, stamp: RowStamp, w: &Window) -> Result<(), CommonError> {
        let e = w.sums.episodes.max(1) as f64;
        let u = w.updates.max(1) as f64;
        let loss = |x: f64| {
            if w.updates == 0 {
                String::new()
            } else {
                format!("{:.6}", x / u)
            }
        };
        let result = writeln!(
            self.out,
            "{},{},{},{:.4},{:.4},{:.4},{:.5},{},{},{},{:.3},{},{:.1}",
            stamp.episodes,
            stamp.steps,
            stamp.update_rounds,
            w.sums.reward / e,
            w.sums.covered / e,
            w.sums.collisions / e,
            w.sums.min_dist / e,
            loss(w.critic_loss),
            loss(w.actor_loss),
            if stamp.update_rounds == 0 {
                String::new()
            } else {
                format!("{:.2}", stamp.steps as f64 / stamp.update_rounds as f64)
            },
            stamp.lag_mean,
            stamp.lag_max,
            stamp.wall_seconds
        )
        .and_then(|()| self.out.flush());
        result.map_err(|e| io_error(&self.path, e))
    }
}
