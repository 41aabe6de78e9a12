//! The cross-play matrix (`intentions crossplay`): every agent of every run with the other agents of
//! every run.
//!
//! ```text
//! cell(A, B, i) = the evaluation of agent i of run A in slot i, run B's agents in the other slots
//! M[A][B]       = mean_i all_covered(cell(A, B, i))           rows: A, columns: B; M[A][A] = self-play
//! self(A)       = M[A][A]
//! cross(A)      = mean_{B ≠ A, scheme(B) = scheme(A)} M[A][B]   (within the scheme)
//! cross_any(A)  = mean_{B ≠ A} M[A][B]                         (against every other run)
//! ```
//!
//! Per scheme, the summary is the mean over its runs A of self(A), cross(A) and cross_any(A), each
//! with a 95 % t-interval over the runs (`analysis::stats::Estimate`).
//!
//! **Seeding.** Every cell plays the same episodes: the resets of stream `Evaluation` 0 of one seed
//! (`--seed`, default 1), so cells differ only by who acts. Each run draws its ensemble members from
//! its own copy of stream `Evaluation` 2, episode by episode, and a slot takes the draw of its agent
//! (`common::partner`). A diagonal cell is therefore the evaluation of the run with that seed,
//! `intentions evaluate RUN --seed S`, up to the rounding of the batched forward passes
//! ([`crate::batched_partner_evaluation`]).
//!
//! **Work.** The cells are shared by `threads` threads, each taking the next cell not yet taken
//! (`common::work_sharing::share_work`); a cell is computed on its own, so the matrix does not depend on the number of threads or the order
//! in which they finish.

use std::path::{Path, PathBuf};

use analysis::figures::{crossplay_figure, figure_path};
use analysis::stats::Estimate;
use common::config::{DeployConfig, Scheme, TrainConfig};
use common::fsutil::write_atomic;
use common::partner::{Lineup, Partner, SeatedRun, TrainedSeat};
use common::work_sharing::share_work;
use serde::Serialize;

use crate::batched_partner_evaluation::evaluate_batched;
use crate::error::EvalError;
use crate::evaluate::EvalReport;

/// How the matrix is computed. The defaults are the command line's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CrossplayConfig {
    /// Episodes of every cell.
    pub episodes: u64,
    /// Seed of every cell's resets and member draws.
    pub seed: u64,
    /// Threads sharing the cells.
    pub threads: usize,
    /// Episodes stepped at once within a cell (the width of the batched forward passes).
    pub lanes: usize,
}

impl Default for CrossplayConfig {
    fn default() -> Self {
        Self {
            episodes: DeployConfig::default().final_eval_episodes,
            seed: TrainConfig::default().seed,
            threads: 2,
            lanes: 256,
        }
    }
}

/// A run of the matrix, as the files name it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunEntry {
    /// The run's [`SeatedRun::label`] (`intentions crossplay`: the run directory's name, or the
    /// paths as given when two names clash).
    pub label: String,
    /// The scheme it was trained with (`Scheme::name`: `vanilla`, `shuffle`, `shared`, `ensemble`).
    pub scheme: &'static str,
}

/// One cell: agent `slot` of run `row` with the other agents of run `col`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cell {
    /// Index into [`Crossplay::runs`] of run A, whose agent `slot` plays in slot `slot`.
    pub row: usize,
    /// Index into [`Crossplay::runs`] of run B, whose agents fill the other slots (equal to `row`
    /// on the diagonal: the run alone).
    pub col: usize,
    /// The slot, 0-based, and the agent of `row` seated in it.
    pub slot: usize,
    /// The evaluation of the cell's lineup over [`Crossplay::episodes`] episodes; its fields sit
    /// beside `row`, `col` and `slot` in the JSON.
    #[serde(flatten)]
    pub report: EvalReport,
}

/// A scheme's self-play and cross-play over its runs (the report reads it back from the JSON).
pub use analysis::report::beyond::SchemeSummary;

/// The whole matrix. Serialised as `crossplay.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Crossplay {
    /// Episodes of every cell.
    pub episodes: u64,
    /// Seed of every cell's resets and member draws ([`CrossplayConfig::seed`]).
    pub seed: u64,
    /// The runs in the order of the rows and of the columns.
    pub runs: Vec<RunEntry>,
    /// Row run, column run, slot; row-major.
    pub cells: Vec<Cell>,
    /// `all_covered[A][B]` = M[A][B], the mean over slots.
    pub all_covered: Vec<Vec<f64>>,
    /// One summary per scheme present, in the order vanilla, shuffle, shared, ensemble, population.
    pub schemes: Vec<SchemeSummary>,
}

/// Agent `slot` of `row` in its slot, the agents of `col` in the others (`col` alone if the same).
pub fn cell_lineup(runs: &[SeatedRun], row: usize, col: usize, slot: usize) -> Lineup {
    let mut lineup = Lineup::own(runs[col].clone());
    if row != col {
        lineup.runs.push(runs[row].clone());
        lineup.seats[slot] = Partner::Trained(TrainedSeat {
            run: 1,
            agent: slot,
            member: None,
        });
    }
    lineup
}

/// Computes every cell of `runs` × `runs` × slots, calling `progress(done, total)` after each.
pub fn crossplay(
    runs: &[SeatedRun],
    config: &CrossplayConfig,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Crossplay, EvalError> {
    let Some(first) = runs.first() else {
        return Err(EvalError::Crossplay("no runs to play".into()));
    };
    for run in runs {
        let (a, b) = (&run.env, &first.env);
        if (a.n_agents, a.n_landmarks, a.observation) != (b.n_agents, b.n_landmarks, b.observation)
        {
            return Err(EvalError::Crossplay(format!(
                "{} plays {} agents, {} landmarks, {:?} observations; {} plays {}, {}, {:?}",
                run.label,
                a.n_agents,
                a.n_landmarks,
                a.observation,
                first.label,
                b.n_agents,
                b.n_landmarks,
                b.observation
            )));
        }
    }
    if config.threads == 0 || config.lanes == 0 || config.episodes == 0 {
        return Err(EvalError::Crossplay(
            "episodes, threads and lanes must be positive".into(),
        ));
    }
    let n_runs = runs.len();
    let slots = first.env.n_agents;
    let total = n_runs * n_runs * slots;
    let reports = share_work(
        total,
        config.threads,
        |index| {
            let (row, col, slot) = (
                index / (n_runs * slots),
                index / slots % n_runs,
                index % slots,
            );
            let lineup = cell_lineup(runs, row, col, slot);
            evaluate_batched(&lineup, config.episodes, config.seed, config.lanes)
        },
        progress,
    );
    let cells: Vec<Cell> = reports
        .into_iter()
        .enumerate()
        .map(|(index, report)| Cell {
            row: index / (n_runs * slots),
            col: index / slots % n_runs,
            slot: index % slots,
            report,
        })
        .collect();
    let mut all_covered = vec![vec![0.0; n_runs]; n_runs];
    for cell in &cells {
        all_covered[cell.row][cell.col] += cell.report.all_covered / slots as f64;
    }
    let entries: Vec<RunEntry> = runs
        .iter()
        .map(|r| RunEntry {
            label: r.label.clone(),
            scheme: r.scheme.name(),
        })
        .collect();
    let schemes = summaries(&entries, &all_covered);
    Ok(Crossplay {
        episodes: config.episodes,
        seed: config.seed,
        runs: entries,
        cells,
        all_covered,
        schemes,
    })
}

/// The summary of every scheme present, in the order vanilla, shuffle, shared, ensemble, population.
pub fn summaries(runs: &[RunEntry], matrix: &[Vec<f64>]) -> Vec<SchemeSummary> {
    let mut out = Vec::new();
    for scheme in Scheme::ALL {
        let members: Vec<usize> = (0..runs.len())
            .filter(|&a| runs[a].scheme == scheme.name())
            .collect();
        if members.is_empty() {
            continue;
        }
        let mean_over = |a: usize, same_scheme: bool| {
            let others: Vec<f64> = (0..runs.len())
                .filter(|&b| b != a && (!same_scheme || runs[b].scheme == scheme.name()))
                .map(|b| matrix[a][b])
                .collect();
            if others.is_empty() {
                f64::NAN
            } else {
                others.iter().sum::<f64>() / others.len() as f64
            }
        };
        let self_play: Vec<f64> = members.iter().map(|&a| matrix[a][a]).collect();
        let cross: Vec<f64> = members.iter().map(|&a| mean_over(a, true)).collect();
        let cross_any: Vec<f64> = members.iter().map(|&a| mean_over(a, false)).collect();
        out.push(SchemeSummary {
            scheme,
            runs: members.len(),
            self_play: Estimate::of(&self_play),
            cross_play: Estimate::of(&cross),
            cross_play_any: Estimate::of(&cross_any),
        });
    }
    out
}

impl Crossplay {
    /// One row per cell: runs, slot and the evaluation's metrics.
    pub fn to_csv(&self) -> String {
        let mut s = String::from(
            "row_run,row_scheme,col_run,col_scheme,slot,episodes,all_covered,collisions_per_episode,mean_min_dist,exactly_one_episodes\n",
        );
        for c in &self.cells {
            let (a, b) = (&self.runs[c.row], &self.runs[c.col]);
            let r = &c.report;
            s.push_str(&format!(
                "{},{},{},{},{},{},{},{},{},{}\n",
                csv_field(&a.label),
                a.scheme,
                csv_field(&b.label),
                b.scheme,
                c.slot,
                r.episodes,
                r.all_covered,
                r.collisions_per_episode,
                r.mean_min_dist,
                r.exactly_one_episodes
            ));
        }
        s
    }

    /// The summary table for a person.
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "cross-play: {} runs, {} cells of {} episodes (seed {}); all landmarks covered, mean over slots\n",
            self.runs.len(),
            self.cells.len(),
            self.episodes,
            self.seed
        );
        s.push_str(
            "scheme    runs  self-play                      cross-play (same scheme)       cross-play (any other run)\n",
        );
        for x in &self.schemes {
            s.push_str(&format!(
                "{:<9} {:>4}  {:<30} {:<30} {}\n",
                x.scheme,
                x.runs,
                x.self_play.to_text(),
                x.cross_play.to_text(),
                x.cross_play_any.to_text()
            ));
        }
        s
    }
}

/// The files [`Crossplay::write`] writes into the output folder.
pub const FILES: [&str; 3] = ["crossplay.csv", "crossplay.json", "figures/crossplay.png"];

/// Refuses an output folder that already holds a matrix's files, unless `force`: checked before the
/// cells are computed, so that a long computation never ends in a refusal.
pub fn check_out(out: &Path, force: bool) -> Result<(), EvalError> {
    if out.exists() && !out.is_dir() {
        return Err(EvalError::Crossplay(format!(
            "{}: not a directory",
            out.display()
        )));
    }
    match FILES.iter().find(|f| out.join(f).exists()) {
        Some(file) if !force => Err(EvalError::Crossplay(format!(
            "{} already holds a cross-play matrix ({file}); add --force to replace it",
            out.display()
        ))),
        _ => Ok(()),
    }
}

impl Crossplay {
    /// Writes [`FILES`] into `out` (created if missing), each atomically; returns their paths.
    pub fn write(&self, out: &Path) -> Result<Vec<PathBuf>, EvalError> {
        std::fs::create_dir_all(out).map_err(|source| EvalError::Io {
            path: out.to_owned(),
            source,
        })?;
        let csv = out.join(FILES[0]);
        write_atomic(&csv, self.to_csv().as_bytes())?;
        let json = out.join(FILES[1]);
        let text = serde_json::to_string_pretty(self).expect("a matrix always serialises");
        write_atomic(&json, text.as_bytes())?;
        let figure = figure_path(out, "crossplay.png")?;
        let labels: Vec<String> = self.runs.iter().map(|r| r.label.clone()).collect();
        let groups: Vec<&str> = self.runs.iter().map(|r| r.scheme).collect();
        crossplay_figure(&labels, &groups, &self.all_covered, self.episodes, &figure)?;
        Ok(vec![csv, json, figure])
    }
}

/// A CSV field, quoted when it holds a comma, a quote or a line break.
fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::config::RunConfig;
    use common::testing::small_checkpoint;

    use crate::evaluate::{EvalConfig, evaluate};
    use crate::partner_evaluation::evaluate_lineup;

    fn runs() -> Vec<SeatedRun> {
        [
            (Scheme::Vanilla, 1),
            (Scheme::Ensemble, 2),
            (Scheme::Vanilla, 3),
            (Scheme::Shared, 4),
        ]
        .into_iter()
        .map(|(scheme, seed)| {
            let mut config = RunConfig::default();
            config.train.scheme = scheme;
            SeatedRun::from_checkpoint(
                format!("{}-{seed}", scheme.name()),
                &small_checkpoint(config, 16, seed),
            )
        })
        .collect()
    }

    fn config(threads: usize, lanes: usize) -> CrossplayConfig {
        CrossplayConfig {
            episodes: 30,
            seed: 5,
            threads,
            lanes,
        }
    }

    #[test]
    fn the_matrix_does_not_depend_on_the_threads_or_the_lanes() {
        let runs = runs();
        let one = crossplay(&runs, &config(1, 30), &|_, _| {}).unwrap();
        assert_eq!(one.cells.len(), 4 * 4 * 3);
        for (threads, lanes) in [(2, 30), (3, 7), (5, 1)] {
            let other = crossplay(&runs, &config(threads, lanes), &|_, _| {}).unwrap();
            // (the summaries hold NaN for single-run schemes, so compare what they are made of)
            assert_eq!(other.cells, one.cells, "{threads} threads, {lanes} lanes");
            assert_eq!(other.all_covered, one.all_covered);
        }
    }

    #[test]
    fn a_cell_is_its_lineup_and_the_diagonal_is_the_runs_own_evaluation() {
        let runs = runs();
        let m = crossplay(&runs, &config(2, 16), &|_, _| {}).unwrap();
        let cell = |row, col, slot| {
            &m.cells
                .iter()
                .find(|c| (c.row, c.col, c.slot) == (row, col, slot))
                .unwrap()
                .report
        };
        // agent 2 of run 1 (ensemble) with run 3's shared network in slots 0 and 1
        let lineup = cell_lineup(&runs, 1, 3, 2);
        assert_eq!(
            lineup.seats[2],
            Partner::Trained(TrainedSeat {
                run: 1,
                agent: 2,
                member: None
            })
        );
        assert_eq!(lineup.runs[0].label, "shared-4");
        assert_eq!(cell(1, 3, 2), &evaluate_batched(&lineup, 30, 5, 30));
        for (a, run) in runs.iter().enumerate() {
            let own = evaluate(
                &mut common::policy::Policy::new(run.actors.clone()),
                &EvalConfig {
                    env: run.env,
                    episodes: 30,
                    episode_len: run.episode_len,
                    seed: 5,
                    seating: run.rule,
                },
            );
            for slot in 0..3 {
                let diagonal = cell(a, a, slot);
                assert_eq!(
                    diagonal,
                    cell(a, a, 0),
                    "every slot of the diagonal is self-play"
                );
                assert!((diagonal.all_covered - own.all_covered).abs() <= 1.0 / 30.0);
                assert!(
                    (diagonal.mean_min_dist - own.mean_min_dist).abs() <= 1e-3 * own.mean_min_dist
                );
            }
            assert_eq!(
                evaluate_lineup(cell_lineup(&runs, a, a, 0), 30, 5),
                own,
                "the diagonal lineup is the run's own"
            );
        }
        let mean: f64 = (0..3).map(|s| cell(0, 2, s).all_covered).sum::<f64>() / 3.0;
        assert_eq!(m.all_covered[0][2], mean);
    }

    #[test]
    fn the_summary_averages_self_and_cross_play_over_the_runs_of_a_scheme() {
        let runs: Vec<RunEntry> = ["vanilla", "vanilla", "shared"]
            .iter()
            .enumerate()
            .map(|(i, s)| RunEntry {
                label: format!("r{i}"),
                scheme: s,
            })
            .collect();
        let m = vec![
            vec![0.6, 0.2, 0.1],
            vec![0.3, 0.8, 0.5],
            vec![0.0, 0.4, 0.9],
        ];
        let s = summaries(&runs, &m);
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].scheme, Scheme::Vanilla);
        assert!((s[0].self_play.mean - 0.7).abs() < 1e-12);
        assert!((s[0].cross_play.mean - 0.25).abs() < 1e-12);
        assert!((s[0].cross_play_any.mean - (0.15 + 0.4) / 2.0).abs() < 1e-12);
        // t₀.₉₇₅(1) = 12.706: 0.25 ± 12.706 · 0.0707 / √2
        assert!((s[0].cross_play.high - (0.25 + 12.706_2 * 0.05)).abs() < 1e-3);
        assert_eq!(s[1].runs, 1);
        assert!(s[1].cross_play.mean.is_nan(), "no other shared run");
        assert!((s[1].cross_play_any.mean - 0.2).abs() < 1e-12);
    }

    #[test]
    fn runs_of_other_environments_are_refused_by_name() {
        let mut runs = runs();
        runs[2].env.n_landmarks = 4;
        let e = crossplay(&runs, &config(1, 4), &|_, _| {}).unwrap_err();
        assert!(
            e.to_string()
                .contains("vanilla-3 plays 3 agents, 4 landmarks"),
            "{e}"
        );
    }

    #[test]
    fn the_files_are_written_once_and_replaced_only_when_forced() {
        let out =
            std::env::temp_dir().join(format!("intentions-crossplay-out-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        check_out(&out, false).expect("a missing folder is free");
        let m = crossplay(&runs()[..2], &config(2, 8), &|_, _| {}).unwrap();
        let files = match m.write(&out) {
            Ok(files) => files,
            Err(EvalError::Analysis(e)) if e.to_string().contains("font") => {
                eprintln!("skipped: {e}");
                return;
            }
            Err(e) => panic!("{e}"),
        };
        assert_eq!(files.len(), 3);
        let csv = std::fs::read_to_string(out.join("crossplay.csv")).unwrap();
        assert_eq!(csv.lines().count(), 1 + 2 * 2 * 3);
        assert!(csv.starts_with("row_run,row_scheme,col_run,col_scheme,slot,"));
        assert!(csv.contains("\nvanilla-1,vanilla,ensemble-2,ensemble,2,30,"));
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("crossplay.json")).unwrap())
                .unwrap();
        assert_eq!(json["cells"].as_array().unwrap().len(), 12);
        assert_eq!(json["cells"][5]["slot"], 2);
        assert!(
            json["cells"][5]["exactly_one"].is_array(),
            "the evaluation's keys"
        );
        assert_eq!(json["schemes"][0]["scheme"], "vanilla");
        assert!(
            json["schemes"][0]["cross_play"]["mean"].is_null(),
            "NaN: one vanilla run"
        );
        let e = check_out(&out, false).unwrap_err().to_string();
        assert!(e.contains("--force") && e.contains("crossplay.csv"), "{e}");
        check_out(&out, true).unwrap();
        let _ = std::fs::remove_dir_all(&out);
    }

    #[test]
    fn labels_with_commas_are_quoted_in_the_csv() {
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("runs/vanilla-1"), "runs/vanilla-1");
        assert_eq!(csv_field("q\",x"), "\"q\"\",x\"");
    }
}
