//! `metrics.csv`: the learning curve, one row per `metrics_every` episodes.
//!
//! Columns: `episodes, steps, update_rounds, mean_agent_reward, all_covered, collisions_per_episode,
//! mean_min_dist, critic_loss, actor_loss, wall_seconds`. The episode statistics are means over the
//! window's training episodes (Gumbel-sampled actions, so below the deterministic evaluation); the
//! losses are means over the window's update rounds and trainers.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use actor::rollout::EpisodeStats;
use anyhow::{Context, Result};
use learner::RoundStats;

pub const HEADER: &str = "episodes,steps,update_rounds,mean_agent_reward,all_covered,collisions_per_episode,mean_min_dist,critic_loss,actor_loss,wall_seconds";

/// Sums over the current window.
#[derive(Debug, Clone, Default)]
pub struct Window {
    episodes: u64,
    reward: f64,
    covered: f64,
    collisions: f64,
    min_dist: f64,
    updates: u64,
    critic_loss: f64,
    actor_loss: f64,
}

impl Window {
    pub fn add_episode(&mut self, s: &EpisodeStats) {
        self.episodes += 1;
        self.reward += s.mean_agent_reward;
        self.covered += f64::from(u8::from(s.all_covered));
        self.collisions += s.collisions;
        self.min_dist += s.mean_min_dist;
    }

    pub fn add_round(&mut self, r: &RoundStats) {
        for t in &r.trainers {
            self.updates += 1;
            self.critic_loss += t.critic_loss;
            self.actor_loss += t.actor_loss;
        }
    }

    /// Mean per-agent episode reward of the window so far.
    pub fn mean_reward(&self) -> f64 {
        self.reward / self.episodes.max(1) as f64
    }
}

/// Appends rows to metrics.csv, flushing each.
#[derive(Debug)]
pub struct MetricsWriter {
    out: BufWriter<File>,
}

/// The counters a row is stamped with.
#[derive(Debug, Clone, Copy)]
pub struct RowStamp {
    pub episodes: u64,
    pub steps: u64,
    pub update_rounds: u64,
    pub wall_seconds: f64,
}

impl MetricsWriter {
    pub fn create(path: &Path) -> Result<Self> {
        let file = File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
        let mut out = BufWriter::new(file);
        writeln!(out, "{HEADER}").with_context(|| format!("cannot write {}", path.display()))?;
        Ok(Self { out })
    }

    pub fn write(&mut self, stamp: RowStamp, w: &Window) -> Result<()> {
        let e = w.episodes.max(1) as f64;
        let u = w.updates.max(1) as f64;
        let loss = |x: f64| if w.updates == 0 { String::new() } else { format!("{:.6}", x / u) };
        writeln!(
            self.out,
            "{},{},{},{:.4},{:.4},{:.4},{:.5},{},{},{:.1}",
            stamp.episodes,
            stamp.steps,
            stamp.update_rounds,
            w.reward / e,
            w.covered / e,
            w.collisions / e,
            w.min_dist / e,
            loss(w.critic_loss),
            loss(w.actor_loss),
            stamp.wall_seconds
        )?;
        self.out.flush()?;
        Ok(())
    }
}
