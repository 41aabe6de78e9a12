//! What the evaluator process records while a run trains: a deterministic evaluation every
//! `eval_every` episodes (eval.csv) and, every `probe_every` episodes, probes and readouts
//! (readout.csv), the intention reading over training.
//!
//! Both are computed from the **checkpoints** at their marks, not from the newest weights on the
//! topic: a checkpoint is written at every `save_every` mark, atomically, so the evaluator may lag
//! behind the learner (it runs at idle priority when it shares the learner's core) and still evaluates
//! exactly the policy of each mark, and two runs of the same seed give the same files.
//!
//! ```text
//! mark schedule   next = (e / every + 1) · every   after evaluating a checkpoint of e episodes
//! readout.csv     episodes, reader, target, feature, t, test_accuracy, train_accuracy, chance,
//!                 selected_episodes     one row per fitted (reader, target, feature, t)
//! ```
//! The readouts during training fit t = 0, k, 2k, … and the last step (k = `probe_step_stride`, 12:
//! t = 0, 12, 24) on `probe_episodes` episodes, with the final readout's classifier and seed.

use std::io::Write;
use std::path::Path;

use common::checkpoint::{Checkpoint, CheckpointFile};
use common::config::ConfigFile;
use common::error::{CommonError, io_error};
use common::run_dir::RunDir;
use common::seating::SeatingRule;

use analysis::probes::Feature;
use analysis::readout::{Readout, ReadoutConfig, Split, readout};
use common::policy::Policy;

use crate::error::EvalError;
use crate::evaluate::{EvalConfig, EvalReport, evaluate};
use crate::evaluate_command::acting_actors;
use crate::probe_recording::{ProbeConfig, record};

/// The header of eval.csv.
pub const EVAL_CSV_HEADER: &str =
    "episodes,steps,weights_version,eval_episodes,all_covered,collisions_per_episode,mean_min_dist";

/// The header of readout.csv.
pub const READOUT_CSV_HEADER: &str =
    "episodes,reader,target,feature,t,test_accuracy,train_accuracy,chance,selected_episodes";

/// When the next evaluation of one kind is due: the first checkpoint at or past `next`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MarkSchedule {
    /// Episodes between marks [0 = never].
    pub every: u64,
    /// The next mark.
    pub next: u64,
}

impl MarkSchedule {
    /// Marks every `every` episodes, continuing after `done` (the last mark already recorded, 0 if none).
    pub fn after(every: u64, done: u64) -> Self {
        Self {
            every,
            // every = 0: no marks
            next: done
                .checked_div(every)
                .map_or(u64::MAX, |marks| (marks + 1) * every),
        }
    }

    /// Whether a checkpoint of `episodes` episodes is due; if so the schedule moves past it.
    pub fn take(&mut self, episodes: u64) -> bool {
        if self.every == 0 || episodes < self.next {
            return false;
        }
        self.next = (episodes / self.every + 1) * self.every;
        true
    }
}

/// The evaluator's books during training: the schedules, the CSV files, the time spent.
#[derive(Debug)]
pub struct TrainingRecorder {
    config: ConfigFile,
    run_dir: RunDir,
    evals: MarkSchedule,
    probes: MarkSchedule,
    /// The newest checkpoint looked at (each is looked at once).
    seen: u64,
    /// Wall seconds spent on the periodic evaluations (eval.csv).
    pub eval_seconds: f64,
    /// Wall seconds spent on the probes and readouts during training (readout.csv).
    pub probe_seconds: f64,
}

impl TrainingRecorder {
    /// Continues after whatever eval.csv and readout.csv of `run_dir` already hold (a resumed run
    /// does not repeat a mark).
    pub fn new(config: ConfigFile, run_dir: &Path) -> Result<Self, CommonError> {
        let dir = RunDir::new(run_dir);
        let eval_done = last_episodes(&dir.eval_csv())?;
        let probe_done = last_episodes(&dir.readout_csv())?;
        let d = &config.deploy;
        Ok(Self {
            evals: MarkSchedule::after(d.eval_every, eval_done),
            probes: MarkSchedule::after(d.analysis.probe_every, probe_done),
            seen: eval_done.min(probe_done),
            config,
            run_dir: dir,
            eval_seconds: 0.0,
            probe_seconds: 0.0,
        })
    }

    /// Evaluates every new checkpoint that is due, oldest first. Returns how many were looked at.
    pub fn poll(&mut self) -> Result<usize, EvalError> {
        let files: Vec<CheckpointFile> = Checkpoint::list_in(&self.run_dir.root)?
            .into_iter()
            .filter(|c| c.episodes > self.seen)
            .collect();
        for file in &files {
            self.seen = file.episodes;
            let eval_due = self.evals.take(file.episodes);
            let probe_due = self.probes.take(file.episodes);
            if !(eval_due || probe_due) {
                continue;
            }
            let checkpoint = Checkpoint::load(&file.path)?;
            if eval_due {
                let start = std::time::Instant::now();
                self.record_eval(&checkpoint)?;
                self.eval_seconds += start.elapsed().as_secs_f64();
            }
            if probe_due {
                let start = std::time::Instant::now();
                self.record_readout(&checkpoint)?;
                self.probe_seconds += start.elapsed().as_secs_f64();
            }
        }
        Ok(files.len())
    }

    fn record_eval(&self, checkpoint: &Checkpoint) -> Result<(), EvalError> {
        let run = &self.config.run;
        let config = EvalConfig {
            env: run.env,
            episodes: self.config.deploy.eval_episodes,
            episode_len: run.train.episode_len,
            seed: run.train.seed,
            seating: SeatingRule::evaluation(run),
        };
        let report = evaluate(&mut Policy::new(acting_actors(checkpoint)), &config);
        let p = &checkpoint.progress;
        append_rows(
            &self.run_dir.eval_csv(),
            EVAL_CSV_HEADER,
            &[eval_row(p.episodes, p.steps, p.update_rounds, &report)],
        )
    }

    fn record_readout(&self, checkpoint: &Checkpoint) -> Result<(), EvalError> {
        let run = &self.config.run;
        let analysis = &self.config.deploy.analysis;
        let probe_config = ProbeConfig {
            env: run.env,
            episodes: analysis.probe_episodes as usize,
            episode_len: run.train.episode_len,
            seed: run.train.seed,
            seating: SeatingRule::evaluation(run),
        };
        let probes = record(&acting_actors(checkpoint), &probe_config);
        let result = readout(
            &probes,
            &ReadoutConfig {
                seed: run.train.seed,
                step_stride: analysis.probe_step_stride,
                ..ReadoutConfig::default()
            },
        );
        // A mark with no fit (no episode in which the target covers exactly one landmark) adds no row.
        let rows = readout_rows(checkpoint.progress.episodes, &result);
        append_rows(&self.run_dir.readout_csv(), READOUT_CSV_HEADER, &rows)
    }
}

/// One eval.csv row (`weights_version` = update rounds: the version the learner published with them).
pub fn eval_row(episodes: u64, steps: u64, version: u64, report: &EvalReport) -> String {
    format!(
        "{},{},{},{},{:.4},{:.4},{:.5}",
        episodes,
        steps,
        version,
        report.episodes,
        report.all_covered,
        report.collisions_per_episode,
        report.mean_min_dist
    )
}

/// The readout.csv rows of one readout: every fitted cell (NaN cells, steps not fitted, are left out).
pub fn readout_rows(episodes: u64, result: &Readout) -> Vec<String> {
    let mut rows = Vec::new();
    let n = result.agents;
    for i in 0..n {
        for j in 0..n {
            for t in 0..result.steps {
                for f in Feature::ALL {
                    let test = result.get(i, j, t, f, Split::Test);
                    if !test.is_finite() {
                        continue;
                    }
                    rows.push(format!(
                        "{episodes},{i},{j},{},{t},{test:.4},{:.4},{:.4},{}",
                        f.name(),
                        result.get(i, j, t, f, Split::Train),
                        result.chance[j],
                        result.selected_episodes[j]
                    ));
                }
            }
        }
    }
    rows
}

/// Appends `rows` to a CSV file, writing `header` first when the file is new (so a file exists once
/// its first mark was recorded, rows or not).
fn append_rows(path: &Path, header: &str, rows: &[String]) -> Result<(), EvalError> {
    let new = !path.exists();
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| io_error(path, e))?;
    let mut text = String::new();
    if new {
        text.push_str(header);
        text.push('\n');
    }
    for row in rows {
        text.push_str(row);
        text.push('\n');
    }
    f.write_all(text.as_bytes())
        .and_then(|()| f.flush())
        .map_err(|e| io_error(path, e))?;
    Ok(())
}

/// The `episodes` column of the last row of a CSV file (0 when it does not exist or has no rows).
fn last_episodes(path: &Path) -> Result<u64, CommonError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(io_error(path, e)),
    };
    Ok(text
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').next()?.parse::<u64>().ok())
        .max()
        .unwrap_or(0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mark_is_taken_by_the_first_checkpoint_at_or_past_it_and_only_once() {
        let mut s = MarkSchedule::after(1000, 0);
        assert!(!s.take(999));
        assert!(
            s.take(1004),
            "a free-running run's checkpoint past the mark"
        );
        assert!(!s.take(1500));
        assert!(s.take(2000));
        assert!(!s.take(2000));
        assert!(s.take(5000), "skipped marks collapse into one");
        assert_eq!(s.next, 6000);
    }

    #[test]
    fn a_resumed_schedule_continues_after_the_last_recorded_mark() {
        let mut s = MarkSchedule::after(10_000, 30_000);
        assert!(!s.take(30_000));
        assert!(s.take(40_000));
    }

    #[test]
    fn a_zero_period_never_comes_due() {
        let mut s = MarkSchedule::after(0, 0);
        assert!(!s.take(u64::MAX - 1));
    }

    #[test]
    fn readout_rows_list_every_fitted_cell_and_leave_out_the_unfitted_steps() {
        // 2 agents, 3 steps, only t = 0 and t = 2 fitted (stride 2); accuracy[i, j, t, f, split]
        let (n, steps, features) = (2, 3, Feature::ALL.len());
        let mut accuracy = vec![f64::NAN; n * n * steps * features * 2];
        for i in 0..n {
            for j in 0..n {
                for t in [0, 2] {
                    for f in 0..features {
                        let cell = ((i * n + j) * steps + t) * features + f;
                        accuracy[cell * 2] = 0.75;
                        accuracy[cell * 2 + 1] = 0.5 + 0.1 * t as f64;
                    }
                }
            }
        }
        let result = Readout {
            agents: n,
            steps,
            accuracy,
            epochs: vec![0; n * n * steps * features],
            selected_episodes: vec![10, 12],
            chance: vec![0.4, 0.6],
            seconds: 0.0,
        };
        let rows = readout_rows(5000, &result);
        assert_eq!(rows.len(), n * n * 2 * features);
        assert!(rows.contains(&"5000,0,1,h1,2,0.7000,0.7500,0.6000,12".to_string()));
        assert!(rows.iter().all(|r| r.split(',').count() == 9));
        assert!(!rows.iter().any(|r| r.split(',').nth(4) == Some("1")));
    }

    #[test]
    fn the_last_episodes_of_a_csv_are_read_from_its_first_column() {
        let dir = std::env::temp_dir().join(format!("intentions-marks-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("eval.csv");
        assert_eq!(last_episodes(&path).unwrap(), 0);
        std::fs::write(&path, format!("{EVAL_CSV_HEADER}\n1000,1,2\n2000,3,4\n")).unwrap();
        assert_eq!(last_episodes(&path).unwrap(), 2000);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
