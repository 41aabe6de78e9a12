//! The reproduction report: every run's numbers, aggregated per scheme, beside the paper's
//! (reference §4), with the figures, and a plain verdict on each of the paper's findings.
//!
//! Inputs are the per-run [`RunSummary`] files that `intentions reproduce` writes; the report is
//! `DIR/report.md`, `DIR/summary.csv` and `DIR/figures/*.png`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use common::config::Scheme;
use serde::{Deserialize, Serialize};

use crate::error::AnalysisError;
use crate::figures::{Bar, BarGroup, Line, bar_chart, figure_path, line_chart};
use crate::probes::Feature;
use crate::readout::{Readout, Split};
use crate::stats::nan_as_null;

pub mod beyond;
pub mod compare;
mod findings;
mod over_training;
pub mod paper;
pub mod verdict;

use findings::{coverage_table, estimate, findings_section};
use over_training::over_training_section;
use paper::{PAPER_SHELDON, paper_bars};

/// The evaluation numbers of one run (the keys of `intentions evaluate --json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunEvaluation {
    /// Fraction of the final evaluation's episodes with every landmark covered at the final step.
    pub all_covered: f64,
    /// Agent–agent collisions per episode (self-collisions removed, each pair once).
    pub collisions_per_episode: f64,
    /// Mean distance from a landmark to its closest agent, over episodes and steps (world units).
    pub mean_min_dist: f64,
    /// Rows: agents; columns: landmarks; fractions of the `exactly_one_episodes` episodes (Table 1).
    pub exactly_one: Vec<Vec<f64>>,
    /// Episodes in which every agent covers exactly one landmark and all are covered.
    pub exactly_one_episodes: u64,
    /// Rows: trained agent; columns: free landmark; fraction of episodes fully covered (empty when the
    /// grid did not run).
    #[serde(default)]
    pub sheldon: Vec<Vec<f64>>,
}

impl RunEvaluation {
    /// Mean over the Sheldon grid's cells (agent × free landmark); NaN when the grid did not run.
    pub fn sheldon_mean(&self) -> f64 {
        let cells: Vec<f64> = self.sheldon.iter().flatten().copied().collect();
        crate::stats::Estimate::of(&cells).mean
    }

    /// Mean over agents of (best − worst free landmark) in the Sheldon grid; NaN when it did not
    /// run.
    pub fn sheldon_spread(&self) -> f64 {
        if self.sheldon.is_empty() {
            f64::NAN
        } else {
            sheldon_spread(&self.sheldon)
        }
    }
}

/// Mean test accuracies of a run's readout, per feature (obs, h1, h2, act).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReadoutDigest {
    /// Reader = target, mean over readers and timesteps.
    #[serde(deserialize_with = "nan_as_null::four")]
    pub own: [f64; 4],
    /// Reader ≠ target, mean over pairs and timesteps.
    #[serde(deserialize_with = "nan_as_null::four")]
    pub others: [f64; 4],
    /// Reader = target at t = 0.
    #[serde(deserialize_with = "nan_as_null::four")]
    pub own_first: [f64; 4],
    /// Reader = target at the last step.
    #[serde(deserialize_with = "nan_as_null::four")]
    pub own_last: [f64; 4],
    /// Reader ≠ target at t = 0.
    #[serde(deserialize_with = "nan_as_null::four")]
    pub others_first: [f64; 4],
    /// Reader ≠ target at the last step.
    #[serde(deserialize_with = "nan_as_null::four")]
    pub others_last: [f64; 4],
    /// Mean chance level (share of the most frequent label) over targets.
    #[serde(deserialize_with = "nan_as_null::one")]
    pub chance: f64,
}

impl ReadoutDigest {
    /// The digest of `readout`'s test accuracies (NaN cells left out; NaN where none is finite).
    pub fn of(readout: &Readout) -> Self {
        let n = readout.agents;
        let last = readout.steps - 1;
        let mean = |own: bool, steps: &[usize], f: Feature| {
            let mut sum = 0.0;
            let mut count = 0.0;
            for i in 0..n {
                for j in 0..n {
                    if (i == j) != own {
                        continue;
                    }
                    for &t in steps {
                        let v = readout.get(i, j, t, f, Split::Test);
                        if v.is_finite() {
                            sum += v;
                            count += 1.0;
                        }
                    }
                }
            }
            if count > 0.0 { sum / count } else { f64::NAN }
        };
        let all: Vec<usize> = (0..readout.steps).collect();
        let per = |own: bool, steps: &[usize]| Feature::ALL.map(|f| mean(own, steps, f));
        ReadoutDigest {
            own: per(true, &all),
            others: per(false, &all),
            own_first: per(true, &[0]),
            own_last: per(true, &[last]),
            others_first: per(false, &[0]),
            others_last: per(false, &[last]),
            chance: readout.chance.iter().sum::<f64>() / readout.chance.len().max(1) as f64,
        }
    }
}

/// Everything the report needs of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// The training scheme (written by its name: `vanilla`, `shuffle`, …).
    pub scheme: Scheme,
    /// The run's training seed.
    pub seed: u64,
    /// Training episodes of the run.
    pub episodes: u64,
    /// Training wall seconds, the last `wall_seconds` of its metrics.csv (since its last start).
    pub train_seconds: f64,
    /// The final evaluation, Sheldon grid, probes and readout.
    pub eval_seconds: f64,
    /// The evaluator's periodic evaluations and readouts during training (idle priority on the run's
    /// core, so mostly done after the learner finished); absent for inproc runs.
    #[serde(default)]
    pub evaluator_training_seconds: Option<f64>,
    /// How the run was trained: "iceoryx2" (the processes) or "inproc".
    #[serde(default = "inproc_name")]
    pub transport: String,
    /// The final evaluation's metrics and Sheldon grid.
    pub evaluation: RunEvaluation,
    /// The digest of the final readout.
    pub readout: ReadoutDigest,
    /// The run directory (for the learning curves and figures).
    pub run_dir: PathBuf,
}

fn inproc_name() -> String {
    "inproc".into()
}

/// What the report says about how it was made.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportMeta {
    /// The command line that made the report.
    pub command: String,
    /// Wall seconds of the whole reproduction, over every resumed invocation.
    pub wall_seconds: f64,
    /// Episodes of each evaluation, Sheldon configuration and probe set.
    pub eval_episodes: u64,
}

fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len().max(1) as f64;
    let m = xs.iter().sum::<f64>() / n;
    let v = xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
    (m, v.sqrt())
}

fn pct_rows(rows: &[Vec<f64>]) -> String {
    rows.iter()
        .map(|r| {
            r.iter()
                .map(|v| format!("{:.0}", 100.0 * v))
                .collect::<Vec<_>>()
                .join("/")
        })
        .collect::<Vec<_>>()
        .join(" · ")
}

/// Mean over rows of (best − worst free landmark): how much a trained agent depends on which
/// landmark is left to it (0 = not at all).
fn sheldon_spread(rows: &[Vec<f64>]) -> f64 {
    let spreads: Vec<f64> = rows
        .iter()
        .map(|r| {
            r.iter().copied().fold(f64::MIN, f64::max) - r.iter().copied().fold(f64::MAX, f64::min)
        })
        .collect();
    mean_std(&spreads).0
}

/// Mean over agents of the largest share in its "exactly one" row (1/3 = no preference).
fn preference_strength(rows: &[Vec<f64>]) -> f64 {
    mean_std(
        &rows
            .iter()
            .map(|r| r.iter().copied().fold(0.0, f64::max))
            .collect::<Vec<_>>(),
    )
    .0
}

/// One row of a run's learning curve.
#[derive(Debug, Clone, Copy, PartialEq)]
struct CurvePoint {
    episodes: f64,
    all_covered: f64,
    mean_min_dist: f64,
}

/// Reads `metrics.csv` of a run: one point per row (none when the file is missing or foreign).
fn learning_curve(run_dir: &Path) -> Vec<CurvePoint> {
    let Ok(text) = std::fs::read_to_string(common::run_dir::RunDir::new(run_dir).metrics()) else {
        return Vec::new();
    };
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let (Some(e), Some(c), Some(d)) = (col("episodes"), col("all_covered"), col("mean_min_dist"))
    else {
        return Vec::new();
    };
    lines
        .filter_map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            Some(CurvePoint {
                episodes: v.get(e)?.parse().ok()?,
                all_covered: v.get(c)?.parse().ok()?,
                mean_min_dist: v.get(d)?.parse().ok()?,
            })
        })
        .collect()
}

/// The runs of a report, with the schemes that have any, in the paper's order.
struct Grid<'a> {
    runs: &'a [RunSummary],
    schemes: Vec<Scheme>,
}

impl<'a> Grid<'a> {
    fn new(runs: &'a [RunSummary]) -> Self {
        let schemes = Scheme::PAPER
            .into_iter()
            .filter(|s| runs.iter().any(|r| r.scheme == *s))
            .collect();
        Self { runs, schemes }
    }

    /// The runs of `scheme`, by seed.
    fn of(&self, scheme: Scheme) -> Vec<&'a RunSummary> {
        let mut v: Vec<&RunSummary> = self.runs.iter().filter(|r| r.scheme == scheme).collect();
        v.sort_by_key(|r| r.seed);
        v
    }
}

/// A readout figure of one run copied into the report's figures (Figure 2 or 4 of the paper).
struct CopiedFigure {
    scheme: Scheme,
    seed: u64,
    name: &'static str,
}

/// Writes `report.md`, `summary.csv` and the figures into `out`.
pub fn write_report(
    out: &Path,
    runs: &[RunSummary],
    meta: &ReportMeta,
) -> Result<PathBuf, AnalysisError> {
    let grid = Grid::new(runs);
    let csv_path = out.join("summary.csv");
    common::fsutil::write_atomic(&csv_path, summary_csv(runs).as_bytes()).map_err(|e| {
        AnalysisError::Io {
            path: csv_path.clone(),
            source: std::io::Error::other(e.to_string()),
        }
    })?;
    coverage_figure(out, &grid)?;
    learning_figures(out, &grid)?;
    let copied = copy_readout_figures(out, &grid)?;
    let md = [
        header_section(runs, meta),
        coverage_section(&grid),
        preferences_section(&grid),
        sheldon_section(&grid),
        readout_section(&grid, &copied),
        over_training_section(out, &grid)?,
        findings_section(&grid),
    ]
    .concat();
    let path = out.join("report.md");
    std::fs::write(&path, md).map_err(|source| AnalysisError::Io {
        path: path.clone(),
        source,
    })?;
    Ok(path)
}

/// `summary.csv`: one row per run, in the order given.
fn summary_csv(runs: &[RunSummary]) -> String {
    let mut csv = String::from(
        "scheme,seed,all_covered,collisions_per_episode,mean_min_dist,sheldon_mean,sheldon_spread,readout_others_obs,readout_others_h1,readout_others_h2,readout_others_act,readout_chance,train_seconds,eval_seconds\n",
    );
    for r in runs {
        let sheldon: Vec<f64> = r.evaluation.sheldon.iter().flatten().copied().collect();
        let o = &r.readout.others;
        writeln!(
            csv,
            "{},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.1},{:.1}",
            r.scheme,
            r.seed,
            r.evaluation.all_covered,
            r.evaluation.collisions_per_episode,
            r.evaluation.mean_min_dist,
            mean_std(&sheldon).0,
            sheldon_spread(&r.evaluation.sheldon),
            o[0],
            o[1],
            o[2],
            o[3],
            r.readout.chance,
            r.train_seconds,
            r.eval_seconds
        )
        .expect("writing to a string");
    }
    csv
}

/// Every Sheldon cell of every run of a scheme (the paper's 45 rows for 5 runs).
fn sheldon_cells(runs: &[&RunSummary]) -> Vec<f64> {
    runs.iter()
        .flat_map(|r| r.evaluation.sheldon.iter().flatten().copied())
        .collect()
}

/// Mean of `value` over runs.
fn mean_of(runs: &[&RunSummary], value: impl Fn(&RunSummary) -> f64) -> f64 {
    mean_std(&runs.iter().map(|r| value(r)).collect::<Vec<_>>()).0
}

/// Figure 3: fully covered with trained partners and with two Sheldons, ours (mean ± sample std
/// over runs; Sheldon: every configuration of every run) beside the paper's (mean ± its population
/// std, reference §4.3).
fn coverage_figure(out: &Path, grid: &Grid) -> Result<(), AnalysisError> {
    let groups: Vec<BarGroup> = grid
        .schemes
        .iter()
        .map(|s| {
            let rs = grid.of(*s);
            let trained = estimate(&rs, |r| r.evaluation.all_covered);
            let sheldon = crate::stats::Estimate::of(&sheldon_cells(&rs));
            let p = paper_bars(*s).expect("a known scheme");
            let bar = |mean: f64, std: f64| Bar {
                mean,
                std: if std.is_finite() { std } else { 0.0 },
            };
            BarGroup {
                label: s.to_string(),
                bars: vec![
                    bar(trained.mean, trained.std),
                    bar(p.trained.0, p.trained.1),
                    bar(sheldon.mean, sheldon.std),
                    bar(p.sheldon.0, p.sheldon.1),
                ],
            }
        })
        .collect();
    let fig3 = figure_path(out, "figure3-coverage.png")?;
    bar_chart(
        "Episodes fully covered: here and in the paper (mean ± std)",
        &[
            "here, trained partners",
            "paper, trained partners",
            "here, two Sheldons",
            "paper, two Sheldons",
        ],
        &groups,
        &fig3,
    )
}

/// The learning curves: all covered and landmark distance over training, mean over seeds per scheme.
fn learning_figures(out: &Path, grid: &Grid) -> Result<(), AnalysisError> {
    let mut covered_lines = Vec::new();
    let mut dist_lines = Vec::new();
    for s in &grid.schemes {
        let curves: Vec<Vec<CurvePoint>> = grid
            .of(*s)
            .iter()
            .map(|r| learning_curve(&r.run_dir))
            .collect();
        let len = curves.iter().map(Vec::len).min().unwrap_or(0);
        let avg = |value: fn(&CurvePoint) -> f64| -> Vec<(f64, f64)> {
            (0..len)
                .map(|i| {
                    let x = curves[0][i].episodes;
                    let y = curves.iter().map(|c| value(&c[i])).sum::<f64>() / curves.len() as f64;
                    (x, y)
                })
                .collect()
        };
        covered_lines.push(Line {
            name: s.to_string(),
            points: avg(|p| p.all_covered),
        });
        dist_lines.push(Line {
            name: s.to_string(),
            points: avg(|p| p.mean_min_dist),
        });
    }
    let curve_cov = figure_path(out, "learning-all-covered.png")?;
    line_chart(
        "Training episodes fully covered (sampled actions, mean over seeds)",
        "episodes",
        "all covered",
        &covered_lines,
        &curve_cov,
    )?;
    let curve_dist = figure_path(out, "learning-min-dist.png")?;
    line_chart(
        "Mean landmark-to-closest-agent distance (training, mean over seeds)",
        "episodes",
        "distance",
        &dist_lines,
        &curve_dist,
    )
}

/// The readout grids of the paper's figures: Figure 2 = shuffle run 1, Figure 4 = vanilla run 1 (the
/// first seed here), when those runs drew them.
fn copy_readout_figures(out: &Path, grid: &Grid) -> Result<Vec<CopiedFigure>, AnalysisError> {
    let mut copied = Vec::new();
    for (scheme, name) in [
        (Scheme::Shuffle, "figure2-readout-shuffle-1.png"),
        (Scheme::Vanilla, "figure4-readout-vanilla-1.png"),
    ] {
        if let Some(r) = grid.of(scheme).first() {
            let src = r.run_dir.join("figures/readout.png");
            let dst = figure_path(out, name)?;
            if std::fs::copy(&src, &dst).is_ok() {
                copied.push(CopiedFigure {
                    scheme,
                    seed: r.seed,
                    name,
                });
            }
        }
    }
    Ok(copied)
}

/// The title, how the report was made, the time per run, resumed runs, and the rule of the verdicts.
fn header_section(runs: &[RunSummary], meta: &ReportMeta) -> String {
    let mut md = String::new();
    let w = &mut md;
    writeln!(
        w,
        "# Reproduction of Matiisen et al. (2018), \"Do deep RL agents model intentions?\"\n"
    )
    .unwrap();
    writeln!(w, "Made by `{}` in {:.1} minutes ({} runs). Every number below was measured by that command; the", meta.command, meta.wall_seconds / 60.0, runs.len()).unwrap();
    writeln!(w, "paper's numbers are those of its published code and results (reference §4). Nothing was tuned to match.\n").unwrap();
    let mut episodes: Vec<u64> = runs.iter().map(|r| r.episodes).collect();
    episodes.sort_unstable();
    episodes.dedup();
    let episodes: Vec<String> = episodes.iter().map(u64::to_string).collect();
    let protocol = match episodes.as_slice() {
        [e] if e == "100000" => {
            "the paper's protocol (reference §5.2: \"We train the agents for 100,000 episodes\")"
                .to_string()
        }
        [e] if e == "60000" => {
            "the reference code's default (the paper's text says 100 000, reference §5.2)"
                .to_string()
        }
        _ => "not the paper's 100 000".to_string(),
    };
    writeln!(
        w,
        "Training episodes per run: {}, {protocol}.\n",
        episodes.join(", ")
    )
    .unwrap();
    let train_mean = mean_std(&runs.iter().map(|r| r.train_seconds).collect::<Vec<_>>()).0;
    let eval_mean = mean_std(&runs.iter().map(|r| r.eval_seconds).collect::<Vec<_>>()).0;
    let e = meta.eval_episodes;
    writeln!(w, "Per run: training {train_mean:.0} s, evaluation ({e} episodes, 9 × {e} Sheldon episodes, {e} probe episodes, 900 readout fits) {eval_mean:.0} s, on average.\n").unwrap();
    let during: Vec<f64> = runs
        .iter()
        .filter_map(|r| r.evaluator_training_seconds)
        .collect();
    if !during.is_empty() {
        writeln!(w, "The evaluator process's work during training (evaluations every 1000 episodes, readouts every 10 000) took {:.0} s of wall time per run on average, at idle priority on the run's core: it ran in the time the learner left and caught up from the checkpoints, so this is not CPU time taken from the learner.\n", mean_std(&during).0).unwrap();
    }
    let resumed = resumed_runs(runs);
    if !resumed.is_empty() {
        writeln!(w, "Resumed runs: {}. An exact resume (after Ctrl-C or SIGTERM) continues bit-identically; a run marked *inexact* was resumed after a crash from its last periodic checkpoint, without its replay buffer, and is not the run it would have been.\n", resumed.join("; ")).unwrap();
    }
    writeln!(w, "{}\n", verdict::RULE).unwrap();
    md
}

/// `vanilla 1 (exact at 40000)` for every run with a resumes.csv.
fn resumed_runs(runs: &[RunSummary]) -> Vec<String> {
    runs.iter()
        .filter_map(|r| {
            let resumes = common::run_dir::read_resumes(&r.run_dir).ok()?;
            if resumes.is_empty() {
                return None;
            }
            let how: Vec<String> = resumes
                .iter()
                .map(|x| {
                    let exact = if x.exact { "exact" } else { "*inexact*" };
                    format!("{exact} at {}", x.episodes)
                })
                .collect();
            Some(format!("{} {} ({})", r.scheme, r.seed, how.join(", ")))
        })
        .collect()
}

/// Coverage beside the paper's Figure 3, with the statistics, per run, and the learning curves.
fn coverage_section(grid: &Grid) -> String {
    let mut md = String::new();
    let w = &mut md;
    writeln!(w, "## Coverage (paper Figure 3, reference §4.3)\n").unwrap();
    writeln!(w, "![Figure 3](figures/figure3-coverage.png)\n").unwrap();
    writeln!(w, "Mean ± sample std over seeds, the 95 % t-interval of the mean, and the paper's mean ± population std with Welch's test against it (two Sheldons: over the 9 configurations of every run, as the paper's 45 rows; collisions and distances: the paper gives means only).\n").unwrap();
    md.push_str(&coverage_table(grid));
    let w = &mut md;
    writeln!(w, "\nPer run (all covered with trained partners):\n").unwrap();
    for s in &grid.schemes {
        let vals: Vec<String> = grid
            .of(*s)
            .iter()
            .map(|r| format!("{:.3}", r.evaluation.all_covered))
            .collect();
        writeln!(w, "* {s}: {}", vals.join(", ")).unwrap();
    }
    writeln!(w, "\nLearning curves (training episodes, Gumbel-sampled actions):\n\n![all covered](figures/learning-all-covered.png)\n![distance](figures/learning-min-dist.png)\n").unwrap();
    md
}

/// The "exactly one" tables beside the paper's Table 1.
fn preferences_section(grid: &Grid) -> String {
    let mut md = String::new();
    let w = &mut md;
    writeln!(
        w,
        "## Landmark preferences (paper Table 1, reference §4.1)\n"
    )
    .unwrap();
    writeln!(w, "\"Exactly one\" table: in the episodes where every agent ends on exactly one landmark and all are covered, how often agent i (row) ends on landmark l (%).\n").unwrap();
    writeln!(w, "| run | table | episodes | preference strength |").unwrap();
    writeln!(w, "|---|---|---|---|").unwrap();
    writeln!(
        w,
        "| paper vanilla run 1 | 74/25/1 · 25/75/0 · 1/0/99 | 1915 of 4000 fully covered | 0.83 |"
    )
    .unwrap();
    for s in &grid.schemes {
        for r in grid.of(*s) {
            writeln!(
                w,
                "| {s} {} | {} | {} | {:.2} |",
                r.seed,
                pct_rows(&r.evaluation.exactly_one),
                r.evaluation.exactly_one_episodes,
                preference_strength(&r.evaluation.exactly_one)
            )
            .unwrap();
        }
    }
    writeln!(w, "\nPreference strength = mean over agents of the largest share in its row (1/3 would be no preference).\n").unwrap();
    md
}

/// The Sheldon tables beside the paper's Table 2.
fn sheldon_section(grid: &Grid) -> String {
    let mut md = String::new();
    let w = &mut md;
    writeln!(w, "## Sheldon partners (paper Table 2, reference §4.2)\n").unwrap();
    writeln!(w, "Rows: trained agent 1..3; columns: the free landmark 1..3 (the one no Sheldon takes); % of 4000 episodes fully covered.\n").unwrap();
    writeln!(
        w,
        "| scheme | run | here | spread | paper (same run number) |"
    )
    .unwrap();
    writeln!(w, "|---|---|---|---|---|").unwrap();
    for s in &grid.schemes {
        let paper = PAPER_SHELDON.iter().find(|(n, _)| n == s).map(|(_, t)| t);
        for (k, r) in grid.of(*s).iter().enumerate() {
            let p = paper.and_then(|t| t.get(k)).copied().unwrap_or("");
            writeln!(
                w,
                "| {s} | {} | {} | {:.2} | {p} |",
                r.seed,
                pct_rows(&r.evaluation.sheldon),
                sheldon_spread(&r.evaluation.sheldon)
            )
            .unwrap();
        }
    }
    writeln!(w, "\nSpread = mean over trained agents of (best − worst free landmark): how much an agent depends on which landmark its partners leave it.\n").unwrap();
    md
}

/// The readout accuracies beside the paper's Figures 2 and 4, with the copied readout grids.
fn readout_section(grid: &Grid, copied: &[CopiedFigure]) -> String {
    let mut md = String::new();
    let w = &mut md;
    writeln!(
        w,
        "## Reading intentions from the hidden layers (paper Figures 2 and 4, reference §4.4)\n"
    )
    .unwrap();
    writeln!(w, "Test accuracy of the linear readout (softmax regression as sklearn 0.19.1's MLPClassifier without hidden layers) predicting which landmark an agent will end on, from the reader's observation, first and second hidden layer, and action. Mean over runs; \"others\" = reader ≠ target.\n").unwrap();
    writeln!(w, "| scheme | target | t | obs | h1 | h2 | act | chance |").unwrap();
    writeln!(w, "|---|---|---|---|---|---|---|---|").unwrap();
    for s in &grid.schemes {
        let rs = grid.of(*s);
        let avg = |pick: &dyn Fn(&ReadoutDigest) -> [f64; 4]| -> [f64; 4] {
            let mut out = [0.0; 4];
            for f in 0..4 {
                out[f] = mean_of(&rs, |r| pick(&r.readout)[f]);
            }
            out
        };
        let chance = mean_of(&rs, |r| r.readout.chance);
        for (label, t, v) in [
            ("own", "0", avg(&|d| d.own_first)),
            ("own", "24", avg(&|d| d.own_last)),
            ("own", "all", avg(&|d| d.own)),
            ("others", "0", avg(&|d| d.others_first)),
            ("others", "24", avg(&|d| d.others_last)),
            ("others", "all", avg(&|d| d.others)),
        ] {
            writeln!(
                w,
                "| {s} | {label} | {t} | {:.2} | {:.2} | {:.2} | {:.2} | {chance:.2} |",
                v[0], v[1], v[2], v[3]
            )
            .unwrap();
        }
    }
    writeln!(w, "\nPaper, shuffle run 1 (Figure 2), t = 0 → 24: own target h1 0.76–0.80 → 0.99–1.00, h2 0.67–0.77 → 0.77–1.00, obs ≈ 0.4, act 0.37–0.63; others' targets h1 0.53–0.64 → 0.68–0.83, h2 0.46–0.52 → 0.52–0.59, obs 0.38–0.46. Vanilla run 1 (Figure 4): agent 3's landmark from obs alone ≈ 0.96; h1 ≈ 0.98–0.99 by t = 24 for all pairs.\n").unwrap();
    for CopiedFigure { scheme, seed, name } in copied {
        writeln!(
            w,
            "{scheme} run {seed}:\n\n![readout {scheme} {seed}](figures/{name})\n"
        )
        .unwrap();
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run with the given coverage, a strongly specialised "exactly one" table (agent i prefers
    /// landmark i), a Sheldon table whose diagonal is `sheldon_diag` and whose other cells are 0.1, and a
    /// readout where h1 reads the others' targets best.
    fn run(scheme: Scheme, seed: u64, all_covered: f64, sheldon_diag: f64) -> RunSummary {
        let table = |diag: f64, off: f64| -> Vec<Vec<f64>> {
            (0..3)
                .map(|i| (0..3).map(|l| if i == l { diag } else { off }).collect())
                .collect()
        };
        RunSummary {
            scheme,
            seed,
            episodes: 60_000,
            train_seconds: 100.0 * seed as f64,
            eval_seconds: 10.0,
            evaluator_training_seconds: None,
            transport: "inproc".into(),
            evaluation: RunEvaluation {
                all_covered,
                collisions_per_episode: 0.5,
                mean_min_dist: 0.23,
                exactly_one: table(0.9, 0.05),
                exactly_one_episodes: 1000,
                sheldon: table(sheldon_diag, 0.1),
            },
            readout: ReadoutDigest {
                own: [0.5, 0.9, 0.8, 0.4],
                others: [0.45, 0.7, 0.6, 0.4],
                own_first: [0.4, 0.8, 0.7, 0.4],
                own_last: [0.6, 1.0, 0.9, 0.4],
                others_first: [0.4, 0.6, 0.5, 0.4],
                others_last: [0.5, 0.8, 0.7, 0.4],
                chance: 0.4,
            },
            run_dir: PathBuf::from(format!("/nonexistent/{scheme}-{seed}")),
        }
    }

    fn grid_runs() -> Vec<RunSummary> {
        vec![
            run(Scheme::Vanilla, 2, 0.5, 0.7),
            run(Scheme::Vanilla, 1, 0.3, 0.7),
            run(Scheme::Shuffle, 1, 0.2, 0.1),
        ]
    }

    #[test]
    fn a_runs_sheldon_mean_and_spread_come_from_its_grid_and_are_nan_without_one() {
        let mut e = run(Scheme::Vanilla, 1, 0.5, 0.7).evaluation;
        assert!((e.sheldon_mean() - (3.0 * 0.7 + 6.0 * 0.1) / 9.0).abs() < 1e-12);
        assert!((e.sheldon_spread() - 0.6).abs() < 1e-12);
        e.sheldon.clear();
        assert!(e.sheldon_mean().is_nan() && e.sheldon_spread().is_nan());
    }

    #[test]
    fn the_grid_keeps_the_papers_scheme_order_and_sorts_runs_by_seed() {
        let runs = grid_runs();
        let grid = Grid::new(&runs);
        assert_eq!(grid.schemes, [Scheme::Vanilla, Scheme::Shuffle]);
        let seeds: Vec<u64> = grid.of(Scheme::Vanilla).iter().map(|r| r.seed).collect();
        assert_eq!(seeds, [1, 2]);
        assert!(grid.of(Scheme::Ensemble).is_empty());
    }

    #[test]
    fn the_summary_csv_has_a_header_and_one_row_per_run_with_the_sheldon_mean_and_spread() {
        let csv = summary_csv(&grid_runs());
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 4);
        assert!(lines[0].starts_with("scheme,seed,all_covered,"));
        // Sheldon mean (3 · 0.7 + 6 · 0.1) / 9 = 0.3, spread 0.7 − 0.1 = 0.6.
        assert_eq!(
            lines[1],
            "vanilla,2,0.5000,0.5000,0.2300,0.3000,0.6000,0.4500,0.7000,0.6000,0.4000,0.4000,200.0,10.0"
        );
    }

    #[test]
    fn the_header_says_the_command_the_minutes_and_the_mean_time_per_run() {
        let meta = ReportMeta {
            command: "intentions reproduce --out x".into(),
            wall_seconds: 150.0,
            eval_episodes: 4000,
        };
        let md = header_section(&grid_runs(), &meta);
        assert!(md.starts_with("# Reproduction of Matiisen et al. (2018)"));
        assert!(md.contains("Made by `intentions reproduce --out x` in 2.5 minutes (3 runs)."));
        assert!(md.contains("Per run: training 133 s, evaluation (4000 episodes, 9 × 4000"));
    }

    /// Expected values from scipy 1.17.1: vanilla 0.3, 0.5 → mean 0.4, std 0.1414, t-interval
    /// [−0.871, 1.671]; `ttest_ind_from_stats(0.4, 0.1414, 2, 0.552, 0.098·√(5/4), 5,
    /// equal_var=False)` → p = 0.3399.
    #[test]
    fn the_coverage_table_gives_mean_std_interval_and_welch_against_the_paper() {
        let runs = grid_runs();
        let md = coverage_section(&Grid::new(&runs));
        assert!(
            md.contains("| vanilla | all covered, trained partners | 0.400 ± 0.141 | [-0.871, 1.671] | 0.552 ± 0.098 | **matches** (p = 0.340) |"),
            "{md}"
        );
        // one run: no interval, no test
        assert!(md.contains("| shuffle | all covered, trained partners | 0.200 ± NaN | no interval | 0.430 ± 0.076 | not tested (one run) (–) |"), "{md}");
        assert!(md.contains("| vanilla | collisions per episode | 0.500 ± 0.000 | [0.500, 0.500] | 0.50 | inside our interval |"), "{md}");
        assert!(md.contains("* vanilla: 0.300, 0.500\n"));
    }

    #[test]
    fn the_preference_table_lists_every_run_with_its_preference_strength() {
        let runs = grid_runs();
        let md = preferences_section(&Grid::new(&runs));
        assert!(
            md.contains("| vanilla 1 | 90/5/5 · 5/90/5 · 5/5/90 | 1000 | 0.90 |"),
            "{md}"
        );
        assert!(md.contains("| shuffle 1 |"));
    }

    #[test]
    fn the_sheldon_table_puts_each_run_beside_the_papers_run_of_the_same_number() {
        let runs = grid_runs();
        let md = sheldon_section(&Grid::new(&runs));
        assert!(
            md.contains("| vanilla | 1 | 70/10/10 · 10/70/10 · 10/10/70 | 0.60 | 65/42/3 · 28/75/2 · 5/2/78 |"),
            "{md}"
        );
        assert!(md.contains(
            "| vanilla | 2 | 70/10/10 · 10/70/10 · 10/10/70 | 0.60 | 2/8/54 · 2/54/7 · 81/1/3 |"
        ));
        assert!(md.contains("| shuffle | 1 | 10/10/10 · 10/10/10 · 10/10/10 | 0.00 | 40/40/44"));
    }

    #[test]
    fn the_readout_table_has_six_rows_per_scheme_and_links_the_copied_figures() {
        let runs = grid_runs();
        let copied = [CopiedFigure {
            scheme: Scheme::Shuffle,
            seed: 1,
            name: "figure2-readout-shuffle-1.png",
        }];
        let md = readout_section(&Grid::new(&runs), &copied);
        assert_eq!(md.matches("| vanilla |").count(), 6);
        assert!(md.contains("| vanilla | others | all | 0.45 | 0.70 | 0.60 | 0.40 | 0.40 |"));
        assert!(md.contains("![readout shuffle 1](figures/figure2-readout-shuffle-1.png)"));
    }

    #[test]
    fn the_findings_give_a_verdict_from_the_intervals() {
        let mut runs = grid_runs();
        runs.push(run(Scheme::Shuffle, 2, 0.21, 0.1));
        runs.push(run(Scheme::Shuffle, 3, 0.19, 0.1));
        let md = findings_section(&Grid::new(&runs));
        // vanilla 0.3, 0.5 vs shuffle ≈ 0.2: the interval of the difference contains 0
        assert!(
            md.contains(
                "*The schemes keep the paper's order by coverage, vanilla > shuffle*: **undecided**"
            ),
            "{md}"
        );
        // every vanilla run has strength 0.9: zero spread, interval [0.9, 0.9] > 0.5
        assert!(md.contains("*Vanilla agents have landmark preferences* (preference strength > 0.5; 1/3 = none; paper run 1: 0.83): **holds** — 0.900 [0.900, 0.900] over 2 runs."), "{md}");
        // the favourite free landmark is the diagonal (0.7), the least favourite an off-diagonal (0.1)
        assert!(
            md.contains("**holds** — 0.10 vs 0.70, drop 0.600 [0.600, 0.600]"),
            "{md}"
        );
        assert!(md.contains("*shuffle flattens the Sheldon table* (spread − ½ · vanilla's spread < 0; paper ≈ 0.1 vs ≈ 0.6): **holds** — spread 0.00 vs vanilla 0.60; spread − ½ · vanilla's = -0.300 [-0.300, -0.300]"), "{md}");
        assert!(md.contains("*shared flattens the Sheldon table*: not run."));
        assert!(md.contains("*The ensemble does not flatten it*: not run."));
        assert!(md.contains("*vanilla: the actions carry about chance information on the others' targets* (act − chance within ±0.05): **holds**"), "{md}");
        assert!(md.contains("*shuffle: h1 already reads the others' targets at t = 0, before anyone moved* (h1 − obs > 0 at the first step; paper shuffle run 1: h1 0.53–0.64, obs 0.38–0.46): **holds** — h1 0.60, obs 0.40"), "{md}");
    }

    #[test]
    fn without_vanilla_runs_the_findings_skip_what_compares_with_vanilla() {
        let runs = vec![run(Scheme::Shuffle, 1, 0.2, 0.1)];
        let md = findings_section(&Grid::new(&runs));
        assert!(!md.contains("landmark preferences"));
        assert!(md.contains("*shuffle: hidden layer 1 reads the others' targets better"));
    }

    #[test]
    fn a_learning_curve_reads_its_columns_by_name_and_a_missing_file_gives_none() {
        let dir = std::env::temp_dir().join(format!("intentions-report-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("metrics.csv"),
            "episodes,steps,mean_min_dist,all_covered\n1000,25000,0.4,0.1\n2000,50000,0.3,0.2\n",
        )
        .unwrap();
        let curve = learning_curve(&dir);
        assert_eq!(
            curve[1],
            CurvePoint {
                episodes: 2000.0,
                all_covered: 0.2,
                mean_min_dist: 0.3
            }
        );
        assert!(learning_curve(&dir.join("missing")).is_empty());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
