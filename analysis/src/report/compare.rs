//! A grid against a reference grid of the same schemes (`intentions reproduce … --held-out DIR`):
//! the paper's open questions, answered with the protocol of results/paper and results/beyond.
//!
//! Every run of both grids (and of an optional population grid) is measured the same way, from its
//! final checkpoint and its files ([`CompareRun`]), then for each scheme of the grid:
//!
//! ```text
//! d(m)  = mean over this grid's runs of measure m − mean over the reference grid's runs of the scheme
//!         with its 95 % Welch interval and Welch's two-sided p
//! "≈"   the claim |d| < D (no more than a small difference): holds when the interval lies in ±D
//! ">"   the claim d > 0: holds when the interval lies above 0
//! ```
//!
//! D is [`SMALL`] for the fractions (coverage, readout accuracy, the intervention's switch rate) and
//! [`SMALL_KILO_EPISODES`] for the readout's half-time (in thousands of episodes).

use std::fmt::Write as _;
use std::path::Path;

use common::config::Scheme;
use serde::{Deserialize, Serialize};

use crate::error::AnalysisError;
use crate::stats::{Estimate, Published, Welch, welch};

use super::verdict::{RULE, Verdict, difference_text, mean_interval, p_text};

/// "No more than a small difference" for a fraction: ±0.1.
pub const SMALL: f64 = 0.1;
/// "No more than a small difference" for the readout's half-time, in thousands of episodes: ±10 (one
/// readout mark).
pub const SMALL_KILO_EPISODES: f64 = 10.0;

/// Which grid a run belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Group {
    /// The grid the report is about.
    Grid,
    /// The reference grid (`--held-out`): the same schemes without the change, and the held-out
    /// vanilla partners.
    Reference,
    /// The population grid (`--population-grid`), if given.
    Population,
}

/// One run and what it scored (each number as results/beyond defines it, docs/partners.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CompareRun {
    /// `SCHEME-SEED`.
    pub label: String,
    /// Its grid.
    pub group: Group,
    /// Its scheme.
    pub scheme: Scheme,
    /// All covered with its own partners (the final evaluation).
    pub self_play: f64,
    /// All covered with two Sheldons (mean over the Sheldon grid).
    pub sheldon: f64,
    /// Mean over agents of the Sheldon grid's best − worst free landmark: how much the agent
    /// depends on which landmark its partners leave it.
    pub sheldon_spread: f64,
    /// All covered with the reference grid's vanilla runs in the other slots (cross-play, mean over
    /// those runs but itself and over slots).
    pub cross_held_out: f64,
    /// All covered with the zoo's `nearest`, `random` and noisy held-out partners.
    pub zoo: [f64; 3],
    /// h1 readout of the other agents' final landmarks, all steps (self-play probes).
    pub readout_others_h1: f64,
    /// The same at t = 0.
    pub readout_others_h1_first: f64,
    /// h1 readout of a held-out partner's final landmark at t = 0.
    pub held_out_reading: f64,
    /// The readout's half-time over training (readout.csv; NaN without one).
    pub reading_half_time: f64,
    /// The intervention on h1 (onset 0, α = 1): switched, edit − control (NaN when not measured).
    pub intervention: f64,
}

/// A measure of the report: its words, how it is read off a run, and its small difference.
#[derive(Debug, Clone, Copy)]
struct Measure {
    name: &'static str,
    of: fn(&CompareRun) -> f64,
    small: f64,
}

const MEASURES: [Measure; 11] = [
    Measure {
        name: "own partners (self-play)",
        of: |r| r.self_play,
        small: SMALL,
    },
    Measure {
        name: "two Sheldons",
        of: |r| r.sheldon,
        small: SMALL,
    },
    Measure {
        name: "Sheldon spread (best − worst free landmark)",
        of: |r| r.sheldon_spread,
        small: SMALL,
    },
    Measure {
        name: "held-out vanilla partners (cross-play)",
        of: |r| r.cross_held_out,
        small: SMALL,
    },
    Measure {
        name: "`nearest` partners",
        of: |r| r.zoo[0],
        small: SMALL,
    },
    Measure {
        name: "`random` partners",
        of: |r| r.zoo[1],
        small: SMALL,
    },
    Measure {
        name: "noisy held-out partners (τ = 1)",
        of: |r| r.zoo[2],
        small: SMALL,
    },
    Measure {
        name: "h1 readout of the others' landmarks",
        of: |r| r.readout_others_h1,
        small: SMALL,
    },
    Measure {
        name: "the same at t = 0",
        of: |r| r.readout_others_h1_first,
        small: SMALL,
    },
    Measure {
        name: "readout half-time (10³ episodes)",
        of: |r| r.reading_half_time / 1000.0,
        small: SMALL_KILO_EPISODES,
    },
    Measure {
        name: "intervention: switched, edit − control",
        of: |r| r.intervention,
        small: SMALL,
    },
];

/// One measure of one scheme: this grid, the reference, the difference, and against the population.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MeasureRow {
    /// The measure's words.
    pub measure: &'static str,
    /// Over this grid's runs of the scheme.
    pub grid: Estimate,
    /// Over the reference grid's runs of the scheme.
    pub reference: Estimate,
    /// grid − reference.
    pub difference: Welch,
    /// "|grid − reference| < D".
    pub close: Verdict,
    /// "grid > reference".
    pub higher: Verdict,
    /// Over the population grid's runs, if any.
    pub population: Option<Estimate>,
    /// grid − population, if any.
    pub vs_population: Option<Welch>,
}

/// The comparison of one scheme.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SchemeComparison {
    /// The scheme.
    pub scheme: Scheme,
    /// One row per measure.
    pub rows: Vec<MeasureRow>,
}

/// The whole comparison and every run it measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    /// Per scheme of the grid.
    pub schemes: Vec<SchemeComparison>,
    /// Every run measured.
    pub runs: Vec<CompareRun>,
}

/// What the section says about where its numbers came from.
#[derive(Debug, Clone, PartialEq)]
pub struct CompareMeta {
    /// The change the grid makes, in words ("per-step shuffle", "the intention objective, w = 1").
    pub change: String,
    /// The reference grid's folder.
    pub reference: String,
    /// The population grid's folder, if any.
    pub population: Option<String>,
    /// Episodes of every cross-play cell and zoo lineup.
    pub episodes: u64,
}

/// The half-time of the readout of the others' final landmarks over training: the first readout.csv
/// mark at which the h1 readout at t = 0 minus chance reaches half of its final value (the grid
/// report's definition); NaN without a readout.csv.
pub fn reading_half_time(run_dir: &Path) -> Result<f64, AnalysisError> {
    let curves = super::over_training::TrainingCurves::read(run_dir)?;
    Ok(super::over_training::half_time(&curves.reading).unwrap_or(f64::NAN))
}

/// The estimate over the runs of `group` and `scheme` of `m`.
fn estimate(runs: &[CompareRun], group: Group, scheme: Option<Scheme>, m: &Measure) -> Estimate {
    let values: Vec<f64> = runs
        .iter()
        .filter(|r| r.group == group && scheme.is_none_or(|s| r.scheme == s))
        .map(m.of)
        .filter(|v| v.is_finite())
        .collect();
    Estimate::of(&values)
}

impl Comparison {
    /// The comparison of every scheme this grid's runs have.
    pub fn of(runs: Vec<CompareRun>) -> Self {
        let schemes = Scheme::ALL
            .into_iter()
            .filter(|s| {
                runs.iter()
                    .any(|r| r.group == Group::Grid && r.scheme == *s)
            })
            .map(|s| SchemeComparison {
                scheme: s,
                rows: MEASURES.iter().map(|m| row(&runs, s, m)).collect(),
            })
            .collect();
        Self { schemes, runs }
    }
}

/// One measure of scheme `s`.
fn row(runs: &[CompareRun], s: Scheme, m: &Measure) -> MeasureRow {
    let grid = estimate(runs, Group::Grid, Some(s), m);
    let reference = estimate(runs, Group::Reference, Some(s), m);
    let difference = welch(&grid, &Published::from(&reference));
    let has_population = runs.iter().any(|r| r.group == Group::Population);
    let population = has_population.then(|| estimate(runs, Group::Population, None, m));
    MeasureRow {
        measure: m.name,
        close: Verdict::within(difference.low, difference.high, 0.0, m.small),
        higher: Verdict::difference_above(&difference, 0.0),
        vs_population: population
            .as_ref()
            .map(|p| welch(&grid, &Published::from(p))),
        grid,
        reference,
        difference,
        population,
    }
}

/// Writes `compare.json` into `out` and appends the comparison's section to `out/report.md`.
pub fn write_comparison(
    out: &Path,
    comparison: &Comparison,
    meta: &CompareMeta,
) -> Result<(), AnalysisError> {
    let io = |path: &Path, e: String| AnalysisError::Io {
        path: path.to_owned(),
        source: std::io::Error::other(e),
    };
    let json = serde_json::to_string_pretty(comparison).expect("the comparison serialises");
    let path = out.join("compare.json");
    common::fsutil::write_atomic(&path, json.as_bytes()).map_err(|e| io(&path, e.to_string()))?;
    let report = out.join("report.md");
    let mut text = std::fs::read_to_string(&report).map_err(|e| io(&report, e.to_string()))?;
    text += &render(comparison, meta);
    common::fsutil::write_atomic(&report, text.as_bytes()).map_err(|e| io(&report, e.to_string()))
}

/// The section: how it is decided, then one table per scheme.
pub fn render(c: &Comparison, meta: &CompareMeta) -> String {
    let mut s = format!(
        "\n## Against {}: {}\n\nEvery run of this grid and of `{}`{} measured the same way, from its \
         final checkpoint and files, as results/beyond measures its runs (docs/partners.md): \
         cross-play with the reference grid's vanilla runs, the zoo, {} episodes per cell on the \
         resets of seed 1; the readouts and Sheldons of the final evaluation; the readout's half-time \
         over training (readout.csv); the intervention on h1 at onset 0 with α = 1 \
         (docs/intervention.md). Difference = this grid − the reference grid's runs of the same \
         scheme, with its 95 % Welch interval. \"≈\" is the claim |difference| < {SMALL} (for the \
         half-time {SMALL_KILO_EPISODES} × 10³ episodes); \">\" the claim difference > 0.\n\n{RULE}\n",
        meta.reference,
        meta.change,
        meta.reference,
        meta.population.as_ref().map_or(String::new(), |p| format!(
            " and of the population grid `{p}`"
        )),
        meta.episodes,
    );
    for scheme in &c.schemes {
        s += &scheme_table(scheme, meta);
    }
    s
}

/// One scheme's table.
fn scheme_table(c: &SchemeComparison, meta: &CompareMeta) -> String {
    let population = meta.population.is_some();
    let mut s = format!(
        "\n### {}: {} against the reference\n\n| measure | this grid | reference | difference [95 % Welch] | p | \"≈\" | \">\" |{}\n|---|---|---|---|---|---|---|{}\n",
        c.scheme.name(),
        meta.change,
        if population {
            " population | this grid − population | p |"
        } else {
            ""
        },
        if population { "---|---|---|" } else { "" },
    );
    for r in &c.rows {
        let _ = write!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} |",
            r.measure,
            mean_interval(&r.grid),
            mean_interval(&r.reference),
            difference_text(&r.difference),
            p_text(r.difference.p),
            r.close.text(),
            r.higher.text(),
        );
        if let (Some(p), Some(w)) = (&r.population, &r.vs_population) {
            let _ = write!(
                s,
                " {} | {} | {} |",
                mean_interval(p),
                difference_text(w),
                p_text(w.p)
            );
        }
        s.push('\n');
    }
    s + &in_short(c)
}

/// The table in one paragraph: where a difference was shown (either way), and where no more than a
/// small one.
fn in_short(c: &SchemeComparison) -> String {
    let names = |keep: &dyn Fn(&MeasureRow) -> bool| -> String {
        let picked: Vec<&str> = c
            .rows
            .iter()
            .filter(|r| keep(r))
            .map(|r| r.measure)
            .collect();
        if picked.is_empty() {
            "none".into()
        } else {
            picked.join("; ")
        }
    };
    format!(
        "\n**In short.** Higher than the reference: {}. Lower: {}. Within the small difference \
         (\"≈\" holds): {}.\n",
        names(&|r| r.higher == Verdict::Holds),
        names(&|r| r.higher == Verdict::DoesNotHold),
        names(&|r| r.close == Verdict::Holds),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(group: Group, seed: usize, value: f64) -> CompareRun {
        CompareRun {
            label: format!("shuffle-{seed}"),
            group,
            scheme: Scheme::Shuffle,
            self_play: value,
            sheldon: value,
            sheldon_spread: value,
            cross_held_out: value,
            zoo: [value; 3],
            readout_others_h1: value,
            readout_others_h1_first: value,
            held_out_reading: value,
            reading_half_time: value * 1e5,
            intervention: f64::NAN,
        }
    }

    #[test]
    fn a_grid_equal_to_its_reference_is_close_and_a_far_one_is_higher() {
        let reference: Vec<CompareRun> = (0..5)
            .map(|k| run(Group::Reference, k, 0.30 + 0.01 * k as f64))
            .collect();
        let near = (0..5).map(|k| run(Group::Grid, k, 0.305 + 0.01 * k as f64));
        let c = Comparison::of(reference.iter().cloned().chain(near).collect());
        assert_eq!(c.schemes.len(), 1);
        let coverage = &c.schemes[0].rows[0];
        assert_eq!(coverage.close, Verdict::Holds, "{coverage:?}");
        assert_eq!(coverage.higher, Verdict::Undecided);
        assert!(
            c.schemes[0].rows[10].grid.mean.is_nan(),
            "no intervention measured"
        );
        let far = (0..5).map(|k| run(Group::Grid, k, 0.60 + 0.01 * k as f64));
        let c = Comparison::of(reference.into_iter().chain(far).collect());
        let coverage = &c.schemes[0].rows[0];
        assert_eq!(coverage.close, Verdict::DoesNotHold);
        assert_eq!(coverage.higher, Verdict::Holds);
        let text = render(
            &c,
            &CompareMeta {
                change: "per-step shuffle".into(),
                reference: "results/paper".into(),
                population: None,
                episodes: 4000,
            },
        );
        assert!(
            text.contains("### shuffle: per-step shuffle against the reference"),
            "{text}"
        );
        assert!(text.contains("+0.300"), "{text}");
        assert!(
            !text.contains("NaN"),
            "a measure without runs reads –: {text}"
        );
    }
}
