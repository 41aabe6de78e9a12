//! The report of `intentions reproduce --schemes population` (results/beyond): does training against a
//! population of partners close the generalisation gap, and does it change intention reading?
//!
//! Every agent is tested with partners it never trained with (docs/partners.md):
//!
//! ```text
//! held-out  H = the vanilla runs of --held-out (results/paper), none of them in the population
//! self(A)   = all covered of A's final evaluation (its own agents; a population run: its learner
//!             in every slot)
//! sheldon(A)= mean of A's Sheldon grid (each agent with two Sheldons, 9 configurations)
//! cross(A)  = mean over B ∈ H, B ≠ A, and slots i of all covered(agent i of A, the others of B)
//! zoo(A, P) = mean over slots i of all covered(agent i of A, partner P in the other slots),
//!             P ∈ {nearest, random, noisy copy (τ = 1) of the agents of the first B ∈ H, B ≠ A}
//! ```
//!
//! Intention reading with a held-out partner: agent 0 of A in slot 0, the first B ∈ H, B ≠ A, in
//! the others; the readout of each partner's final landmark from agent 0's h1, and from its
//! observation for comparison, at t = 0 and at the last step.
//!
//! `launch` measures these numbers per run (it plays the lineups); this module summarises them per
//! scheme over its runs (mean, std, 95 % t-interval), compares the population's cross(A) and
//! zoo(A, P) with each scheme's by Welch's test, and renders `beyond.json`, `report.md` and
//! `figures/beyond.png`. Numbers print as the paper's report prints them ([`super::verdict`]).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use common::config::Scheme;
use serde::{Deserialize, Serialize};

use crate::error::AnalysisError;
use crate::figures::{Bar, BarGroup, bar_chart, figure_path};
use crate::stats::{Estimate, Published, Welch, nan_as_null, welch};

use super::verdict::{RULE, Verdict, difference_text, mean_interval, p_text};

/// A scripted or perturbed partner of the zoo (docs/partners.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ZooPartner {
    /// Each partner walks to its nearest landmark.
    Nearest,
    /// Each partner acts at random.
    Random,
    /// The agents of a held-out vanilla run, sampling their actions at τ = 1.
    Noisy,
}

impl ZooPartner {
    /// The partners of the zoo, in the report's order (the order of [`BeyondRun::zoo`]).
    pub const ALL: [ZooPartner; 3] = [ZooPartner::Nearest, ZooPartner::Random, ZooPartner::Noisy];
}

/// One run of the report and what it scored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BeyondRun {
    /// `SCHEME-SEED`.
    pub label: String,
    /// The run's scheme.
    pub scheme: Scheme,
    /// self(A).
    pub self_play: f64,
    /// sheldon(A) (NaN without a Sheldon grid).
    #[serde(deserialize_with = "nan_as_null::one")]
    pub sheldon: f64,
    /// cross(A) with the held-out vanilla runs.
    pub cross_held_out: f64,
    /// zoo(A, P) for P in [`ZooPartner::ALL`] order.
    #[serde(deserialize_with = "nan_as_null::many")]
    pub zoo: Vec<f64>,
    /// The h1 readout of the others' final landmarks, mean over pairs and steps (test accuracy).
    #[serde(deserialize_with = "nan_as_null::one")]
    pub readout_others_h1: f64,
    /// The same at t = 0.
    #[serde(deserialize_with = "nan_as_null::one")]
    pub readout_others_h1_first: f64,
    /// Reading a held-out partner's final landmark: h1 at t = 0, h1 at the last step, obs at t = 0,
    /// obs at the last step (test accuracy, mean over the two partners).
    #[serde(deserialize_with = "nan_as_null::four")]
    pub held_out_reading: [f64; 4],
}

/// A scheme's estimates over its runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BeyondScheme {
    /// The scheme.
    pub scheme: Scheme,
    /// Runs with a checkpoint.
    pub runs: usize,
    /// self(A).
    pub self_play: Estimate,
    /// sheldon(A).
    pub sheldon: Estimate,
    /// cross(A) with the held-out vanilla runs.
    pub cross_held_out: Estimate,
    /// zoo(A, P), [`ZooPartner::ALL`] order.
    pub zoo: Vec<Estimate>,
    /// readout_others_h1.
    pub readout_others_h1: Estimate,
    /// held_out_reading, the four entries.
    pub held_out_reading: Vec<Estimate>,
    /// Welch's p of the population against this scheme: cross_held_out, then each zoo partner
    /// (NaN for the population itself and for a scheme of fewer than two runs).
    #[serde(deserialize_with = "nan_as_null::many")]
    pub population_vs: Vec<f64>,
}

/// A scheme's self-play and cross-play over its runs in a cross-play matrix
/// (`evaluator::crossplay`, `crossplay.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SchemeSummary {
    /// The scheme.
    pub scheme: Scheme,
    /// How many of the matrix's runs have this scheme.
    pub runs: usize,
    /// self(A) = M[A][A] (all-covered fraction), over the scheme's runs A.
    pub self_play: Estimate,
    /// cross(A), with the other runs of the same scheme, over the scheme's runs A; a scheme with a
    /// single run has no cross(A), so n = 0 and the mean is NaN.
    pub cross_play: Estimate,
    /// cross_any(A), with every other run, over the scheme's runs A.
    pub cross_play_any: Estimate,
}

/// `beyond.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Beyond {
    /// Episodes per cell and lineup.
    pub episodes: u64,
    /// Every run, held-out and population.
    pub runs: Vec<BeyondRun>,
    /// Per scheme.
    pub schemes: Vec<BeyondScheme>,
    /// Held-out runs left out for want of a final checkpoint.
    pub without_checkpoint: Vec<String>,
    /// The cross-play matrix summarised per scheme (self-play, cross-play within the scheme and
    /// with any other run), as in `crossplay/crossplay.json`.
    pub matrix: Vec<SchemeSummary>,
}

/// What the report says about how it was made.
#[derive(Debug, Clone)]
pub struct BeyondMeta {
    /// The command that made the report.
    pub command: String,
    /// The seeds of the population runs trained for it.
    pub population_seeds: Vec<u64>,
    /// The grid of the paper's schemes whose vanilla runs are the held-out partners.
    pub held_out: PathBuf,
}

/// One number of a run, for the per-scheme estimates.
type RunMeasure = Box<dyn Fn(&BeyondRun) -> f64>;

impl Beyond {
    /// Summarises `runs` per scheme ([`Scheme::ALL`] order, the schemes that have runs).
    pub fn summarise(
        episodes: u64,
        runs: Vec<BeyondRun>,
        without_checkpoint: Vec<String>,
        matrix: Vec<SchemeSummary>,
    ) -> Self {
        let schemes = Scheme::ALL
            .into_iter()
            .filter(|s| runs.iter().any(|r| r.scheme == *s))
            .map(|s| scheme_estimates(&runs, s))
            .collect();
        Self {
            episodes,
            runs,
            schemes,
            without_checkpoint,
            matrix,
        }
    }

    /// The population's estimates, if it has runs.
    fn population(&self) -> Option<&BeyondScheme> {
        self.schemes.iter().find(|s| s.scheme == Scheme::Population)
    }
}

/// The estimate over the runs of `scheme` of one number per run.
fn estimate_of(runs: &[BeyondRun], scheme: Scheme, f: &dyn Fn(&BeyondRun) -> f64) -> Estimate {
    let values: Vec<f64> = runs.iter().filter(|r| r.scheme == scheme).map(f).collect();
    Estimate::of(&values)
}

/// One scheme's estimates and Welch's p of the population against it.
fn scheme_estimates(runs: &[BeyondRun], s: Scheme) -> BeyondScheme {
    let of = |f: &dyn Fn(&BeyondRun) -> f64| estimate_of(runs, s, f);
    let n_zoo = ZooPartner::ALL.len();
    let measures: Vec<RunMeasure> =
        std::iter::once(Box::new(|r: &BeyondRun| r.cross_held_out) as RunMeasure)
            .chain((0..n_zoo).map(|p| Box::new(move |r: &BeyondRun| r.zoo[p]) as RunMeasure))
            .collect();
    let population_vs = measures
        .iter()
        .map(|m| {
            let pop = estimate_of(runs, Scheme::Population, m.as_ref());
            let other = of(m.as_ref());
            if s == Scheme::Population || other.n < 2 {
                f64::NAN
            } else {
                welch(&pop, &Published::from(&other)).p
            }
        })
        .collect();
    BeyondScheme {
        scheme: s,
        runs: runs.iter().filter(|r| r.scheme == s).count(),
        self_play: of(&|r| r.self_play),
        sheldon: of(&|r| r.sheldon),
        cross_held_out: of(&|r| r.cross_held_out),
        zoo: (0..n_zoo).map(|p| of(&|r| r.zoo[p])).collect(),
        readout_others_h1: of(&|r| r.readout_others_h1),
        held_out_reading: (0..4).map(|k| of(&|r| r.held_out_reading[k])).collect(),
        population_vs,
    }
}

/// Writes `beyond.json`, `figures/beyond.png` and `report.md` into `out`; returns the report's path.
pub fn write_beyond_report(
    out: &Path,
    beyond: &Beyond,
    meta: &BeyondMeta,
) -> Result<PathBuf, AnalysisError> {
    let json = serde_json::to_string_pretty(beyond).expect("the report serialises");
    write_file(&out.join("beyond.json"), json.as_bytes())?;
    figure(out, beyond)?;
    let report = out.join("report.md");
    write_file(&report, render(beyond, meta).as_bytes())?;
    Ok(report)
}

/// Writes `bytes` to `path` wholly or not at all.
fn write_file(path: &Path, bytes: &[u8]) -> Result<(), AnalysisError> {
    common::fsutil::write_atomic(path, bytes).map_err(|e| AnalysisError::Io {
        path: path.to_owned(),
        source: std::io::Error::other(e.to_string()),
    })
}

/// Figure 3 of the paper with the population and a third bar: self-play, two Sheldons, cross-play
/// with held-out vanilla runs (mean ± std over runs).
fn figure(out: &Path, beyond: &Beyond) -> Result<(), AnalysisError> {
    let bar = |e: &Estimate| Bar {
        mean: e.mean,
        std: if e.std.is_finite() { e.std } else { 0.0 },
    };
    let groups: Vec<BarGroup> = beyond
        .schemes
        .iter()
        .map(|s| BarGroup {
            label: s.scheme.name().to_owned(),
            bars: vec![bar(&s.self_play), bar(&s.sheldon), bar(&s.cross_held_out)],
        })
        .collect();
    bar_chart(
        "Episodes fully covered with trained, scripted and held-out partners (mean ± std over runs)",
        &[
            "own partners (self-play)",
            "two Sheldons",
            "held-out vanilla partners (cross-play)",
        ],
        &groups,
        &figure_path(out, "beyond.png")?,
    )
}

/// `report.md`.
pub fn render(b: &Beyond, meta: &BeyondMeta) -> String {
    [
        header_section(b, meta),
        findings(b),
        coverage_section(b),
        matrix_section(b),
        reading_section(b),
        runs_section(b),
    ]
    .concat()
}

/// The title, how the report was made, the population and the held-out partners.
fn header_section(b: &Beyond, meta: &BeyondMeta) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Beyond the paper: training against a population of partners\n\n\
         Made by `{}`. Numbers computed from the final checkpoints, {} episodes per cell, the \
         resets of seed 1 (the same episodes everywhere). Intervals: 95 % Student t over runs; \
         p: Welch's two-sided test of the population scheme against the scheme of the row. \
         The method and its caveats: docs/partners.md.\n",
        meta.command, b.episodes
    );
    let seeds: Vec<String> = meta.population_seeds.iter().map(u64::to_string).collect();
    let _ = writeln!(
        md,
        "**Population.** {} learner run(s) (seeds {}), each trained with one learning agent and, \
         every episode, one frozen checkpoint of the vanilla runs of --population-seeds in the \
         other slots (their checkpoints at 1/3, 2/3 and the end, as Fictitious Co-Play uses). \
         **Held-out partners**: the vanilla runs of `{}`, none of them in the population.\n",
        b.population().map_or(0, |p| p.runs),
        seeds.join(", "),
        meta.held_out.display()
    );
    if !b.without_checkpoint.is_empty() {
        let _ = writeln!(
            md,
            "Left out, no final checkpoint committed (retrain them with the grid's flags to add \
             them; the runs are bit-identical): {}.\n",
            b.without_checkpoint.join(", ")
        );
    }
    md
}

/// One claim of [`findings`]: population − `scheme` on `measure`, by Welch's interval.
struct Claim {
    measure: &'static str,
    scheme: Scheme,
    test: Welch,
}

impl Claim {
    /// "population > scheme" by the report's rule (the interval of the difference above 0).
    fn verdict(&self) -> Verdict {
        Verdict::difference_above(&self.test, 0.0)
    }
}

/// A measure of the findings: its words and where a scheme's estimate of it is.
struct Measure {
    words: &'static str,
    of: fn(&BeyondScheme) -> &Estimate,
}

/// The measures of the findings, in the table's order.
const MEASURES: [Measure; 6] = [
    Measure {
        words: "held-out vanilla partners (cross-play)",
        of: |s| &s.cross_held_out,
    },
    Measure {
        words: "`nearest` partners",
        of: |s| &s.zoo[0],
    },
    Measure {
        words: "noisy held-out partners (τ = 1)",
        of: |s| &s.zoo[2],
    },
    Measure {
        words: "two Sheldons",
        of: |s| &s.sheldon,
    },
    Measure {
        words: "h1 readout of its own partners' landmarks (self-play probes)",
        of: |s| &s.readout_others_h1,
    },
    Measure {
        words: "h1 readout of a held-out partner's landmark at t = 0",
        of: |s| &s.held_out_reading[0],
    },
];

/// The words for a sentence on "population > scheme": higher than, lower than, not
/// distinguishable from.
fn comparative(verdict: Verdict) -> &'static str {
    match verdict {
        Verdict::Holds => "higher than",
        Verdict::DoesNotHold => "lower than",
        Verdict::Undecided => "not distinguishable from",
    }
}

/// Welch's test of the difference a − b of two means over runs (NaN without two runs a side).
fn versus(a: &Estimate, b: &Estimate) -> Welch {
    welch(a, &Published::from(b))
}

/// The report's answer, decided by the rule of the paper's report ([`RULE`]): for every measure
/// with partners never trained with, and for intention reading, the claim "population > scheme"
/// with Welch's 95 % interval of the difference of the means over runs and its p-value; then the
/// gap itself, g = self(vanilla) − cross(vanilla), and how much of it the population closes,
/// (cross(population) − cross(vanilla)) / g, with the claim "cross(population) < self(vanilla)"
/// (a gap remains).
fn findings(b: &Beyond) -> String {
    let mut md = String::new();
    let Some(pop) = b.population() else {
        return md;
    };
    let others: Vec<&BeyondScheme> = b
        .schemes
        .iter()
        .filter(|s| s.scheme != Scheme::Population)
        .collect();
    let claims: Vec<Claim> = MEASURES
        .iter()
        .flat_map(|m| {
            others.iter().map(move |s| Claim {
                measure: m.words,
                scheme: s.scheme,
                test: versus((m.of)(pop), (m.of)(s)),
            })
        })
        .collect();
    let _ = writeln!(
        md,
        "## What training against a population changes\n\n{RULE} Here each claim is \
         \"population > scheme\" for a measure taken with partners the agent never trained with \
         (or for a readout); the difference is population − scheme.\n"
    );
    if let Some(v) = others.iter().find(|s| s.scheme == Scheme::Vanilla) {
        md.push_str(&gap_paragraph(v, pop));
    }
    md.push_str(&claims_table(&claims));
    md.push_str(&in_short(&claims));
    md
}

/// **The gap**: vanilla's own-partner and held-out coverage, and how much of the gap the population
/// closes.
fn gap_paragraph(v: &BeyondScheme, pop: &BeyondScheme) -> String {
    let gap = versus(&v.self_play, &v.cross_held_out);
    let narrowed = versus(&pop.cross_held_out, &v.cross_held_out);
    let remains = versus(&pop.cross_held_out, &v.self_play);
    let closed = narrowed.difference / gap.difference;
    format!(
        "**The gap.** Vanilla agents cover all landmarks in {} of episodes with their own \
         partners and in {} with held-out vanilla partners: a generalisation gap of {} \
         (Welch). Population agents with the same held-out partners: {}, {} vanilla's \
         cross-play (difference {}, {}); that is {:.0} % of the gap closed (point estimate). \
         \"A gap remains\" (population cross-play below vanilla's own-partner coverage, \
         difference {}): {}.\n\n",
        mean_interval(&v.self_play),
        mean_interval(&v.cross_held_out),
        difference_text(&gap),
        mean_interval(&pop.cross_held_out),
        comparative(Verdict::difference_above(&narrowed, 0.0)),
        difference_text(&narrowed),
        p_text(narrowed.p),
        100.0 * closed,
        difference_text(&remains),
        Verdict::below(remains.low, remains.high, 0.0).text(),
    )
}

/// One row per claim: measure, scheme, difference with its interval, p, verdict.
fn claims_table(claims: &[Claim]) -> String {
    let mut md = String::from(
        "| measure | population vs | difference [95 % Welch] | p | \"population > scheme\" |\n\
         |---|---|---|---|---|\n",
    );
    for c in claims {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} |",
            c.measure,
            c.scheme,
            difference_text(&c.test),
            p_text(c.test.p),
            c.verdict().text()
        );
    }
    md
}

/// The schemes of one measure grouped by verdict: "higher than vanilla and ensemble, lower than …".
fn verdict_sentence(claims: &[Claim], measure: &str) -> String {
    [Verdict::Holds, Verdict::DoesNotHold, Verdict::Undecided]
        .iter()
        .filter_map(|&v| {
            let schemes: Vec<&str> = claims
                .iter()
                .filter(|c| c.measure == measure && c.verdict() == v)
                .map(|c| c.scheme.name())
                .collect();
            let (last, rest) = schemes.split_last()?;
            let names = if rest.is_empty() {
                (*last).to_owned()
            } else {
                format!("{} and {last}", rest.join(", "))
            };
            Some(format!("{} {names}", comparative(v)))
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// **In short**: the table's verdicts in words.
fn in_short(claims: &[Claim]) -> String {
    let sentence = |k: usize| verdict_sentence(claims, MEASURES[k].words);
    format!(
        "\n**In short** (the differences are in the table). With held-out vanilla partners the \
         population agent's coverage is {}. With `nearest` partners it is {}; with noisy held-out \
         partners {}. Its own partners' final landmarks are read from its h1 {}; a held-out \
         partner's at t = 0 {}.\n\n",
        sentence(0),
        sentence(1),
        sentence(2),
        sentence(4),
        sentence(5),
    )
}

/// Coverage with partners never trained with, per scheme, with the population's p beside each.
fn coverage_section(b: &Beyond) -> String {
    let mut md = String::from(
        "## Coverage with partners never trained with\n\n\
         | scheme | runs | own partners | two Sheldons | held-out vanilla (cross-play) | p | \
         nearest | p | random | p | noisy held-out (τ = 1) | p |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for s in &b.schemes {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            s.scheme,
            s.runs,
            mean_interval(&s.self_play),
            mean_interval(&s.sheldon),
            mean_interval(&s.cross_held_out),
            p_text(s.population_vs[0]),
            mean_interval(&s.zoo[0]),
            p_text(s.population_vs[1]),
            mean_interval(&s.zoo[1]),
            p_text(s.population_vs[2]),
            mean_interval(&s.zoo[2]),
            p_text(s.population_vs[3]),
        );
    }
    md
}

/// The cross-play matrix summarised per scheme.
fn matrix_section(b: &Beyond) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "\n![coverage](figures/beyond.png)\n\n## The cross-play matrix\n\n\
         Every ordered pair of runs (A, B) and every slot i: agent i of A with the other agents of \
         B, {} episodes per cell; M[A][B] is the mean over slots. Per scheme, over its runs A: \
         self-play M[A][A], cross-play with the other runs of the same scheme, and with every \
         other run of the matrix (95 % t-intervals over runs).\n\n\
         | scheme | runs | self-play | cross-play, same scheme | cross-play, any other run |\n\
         |---|---|---|---|---|",
        b.episodes
    );
    for s in &b.matrix {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} |",
            s.scheme,
            s.runs,
            mean_interval(&s.self_play),
            mean_interval(&s.cross_play),
            mean_interval(&s.cross_play_any)
        );
    }
    md.push_str(
        "\nThe whole matrix: crossplay/crossplay.csv, crossplay/crossplay.json, \
         crossplay/figures/crossplay.png.\n\n",
    );
    md
}

/// Intention reading: the run's own probes, then a held-out partner's landmark.
fn reading_section(b: &Beyond) -> String {
    let mut md = String::from(
        "## Intention reading\n\n\
         The linear readout of the other agents' final landmarks from each agent's h1 (test \
         accuracy, mean over reader–target pairs; the run's own probes, self-play).\n\n\
         | scheme | h1, all steps | \n|---|---|\n",
    );
    for s in &b.schemes {
        let _ = writeln!(
            md,
            "| {} | {} |",
            s.scheme,
            mean_interval(&s.readout_others_h1)
        );
    }
    let _ = writeln!(
        md,
        "\nReading a **held-out partner**: agent 0 of the run in slot 0, the agents of a held-out \
         vanilla run (the first one other than the run) in slots 1 and 2, {} episodes; the readout \
         of each partner's final landmark from agent 0's h1 and, for comparison, from its \
         observation (test accuracy, mean over the two partners).\n\n\
         | scheme | h1, t = 0 | h1, last step | obs, t = 0 | obs, last step |\n|---|---|---|---|---|",
        b.episodes
    );
    for s in &b.schemes {
        let r: Vec<String> = s.held_out_reading.iter().map(mean_interval).collect();
        let _ = writeln!(md, "| {} | {} |", s.scheme, r.join(" | "));
    }
    md
}

/// Every run's numbers.
fn runs_section(b: &Beyond) -> String {
    let mut md = String::from(
        "\n## Runs\n\n| run | own | Sheldons | held-out cross-play | nearest | random | noisy | \
         h1 readout | held-out h1, t = 0 |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in &b.runs {
        let _ = writeln!(
            md,
            "| {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |",
            r.label,
            r.self_play,
            r.sheldon,
            r.cross_held_out,
            r.zoo[0],
            r.zoo[1],
            r.zoo[2],
            r.readout_others_h1,
            r.held_out_reading[0]
        );
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scheme whose every measure over its runs is the estimate of `cross` (self-play aside).
    fn scheme(s: Scheme, self_play: &[f64], cross: &[f64]) -> BeyondScheme {
        let e = Estimate::of(cross);
        BeyondScheme {
            scheme: s,
            runs: cross.len(),
            self_play: Estimate::of(self_play),
            sheldon: e,
            cross_held_out: e,
            zoo: vec![e; ZooPartner::ALL.len()],
            readout_others_h1: e,
            held_out_reading: vec![e; 4],
            population_vs: vec![f64::NAN; 1 + ZooPartner::ALL.len()],
        }
    }

    fn beyond(schemes: Vec<BeyondScheme>) -> Beyond {
        Beyond {
            episodes: 10,
            runs: Vec::new(),
            schemes,
            without_checkpoint: Vec::new(),
            matrix: Vec::new(),
        }
    }

    fn row_ends(md: &str, measure: &str, scheme: &str, end: &str) -> bool {
        md.lines()
            .any(|l| l.starts_with(&format!("| {measure} | {scheme} |")) && l.ends_with(end))
    }

    #[test]
    fn findings_decide_each_claim_by_welchs_interval() {
        use Scheme::*;
        let b = beyond(vec![
            scheme(Vanilla, &[0.5, 0.55, 0.6], &[0.20, 0.22, 0.24]),
            scheme(Shuffle, &[0.3, 0.4, 0.35], &[0.29, 0.31, 0.30]),
            scheme(Shared, &[0.3, 0.4, 0.35], &[0.10, 0.30, 0.50]),
            scheme(Population, &[0.1, 0.1, 0.1], &[0.34, 0.35, 0.36]),
        ]);
        let md = findings(&b);
        // every measure × the three other schemes
        let rows = md
            .lines()
            .filter(|l| l.starts_with("| ") && !l.starts_with("| measure"));
        assert_eq!(rows.count(), 6 * 3);
        let row = |measure: &str, scheme: &str| {
            md.lines()
                .find(|l| l.starts_with(&format!("| {measure} | {scheme} |")))
                .unwrap_or_else(|| panic!("no row {measure} / {scheme} in\n{md}"))
                .to_owned()
        };
        let cross = "held-out vanilla partners (cross-play)";
        assert!(row(cross, "vanilla").ends_with("| **holds** |"));
        assert!(row(cross, "vanilla").contains("+0.130"));
        assert!(row(cross, "shuffle").ends_with("| **holds** |"));
        assert!(row(cross, "shared").ends_with("| **undecided** |"));
        // the gap: 0.55 − 0.22 = 0.33, closed by (0.35 − 0.22) / 0.33 = 39 %; a gap remains
        assert!(md.contains("a generalisation gap of +0.330"), "{md}");
        assert!(md.contains("39 % of the gap closed"), "{md}");
        assert!(md.contains("difference -0.200"), "{md}");
        assert!(md.contains("): **holds**."), "{md}");
        assert!(
            md.contains(
                "coverage is higher than vanilla and shuffle, not distinguishable from shared."
            ),
            "{md}"
        );

        let worse = beyond(vec![
            scheme(Vanilla, &[0.5, 0.55, 0.6], &[0.20, 0.22, 0.24]),
            scheme(Population, &[0.1, 0.1, 0.1], &[0.09, 0.10, 0.11]),
        ]);
        let md = findings(&worse);
        assert!(
            row_ends(&md, cross, "vanilla", "| **does not hold** |"),
            "{md}"
        );
        assert!(md.contains("lower than vanilla"), "{md}");
    }

    #[test]
    fn findings_need_a_population() {
        let b = beyond(vec![scheme(Scheme::Vanilla, &[0.5, 0.6], &[0.2, 0.3])]);
        assert!(findings(&b).is_empty());
    }

    #[test]
    fn p_values_and_intervals_print_as_in_the_papers_report() {
        use Scheme::*;
        let b = beyond(vec![
            scheme(Vanilla, &[0.5, 0.55, 0.6], &[0.20, 0.22, 0.24]),
            scheme(Population, &[0.1, 0.1, 0.1], &[0.34, 0.35, 0.36]),
        ]);
        let md = findings(&b);
        let cross = "held-out vanilla partners (cross-play)";
        let row = md
            .lines()
            .find(|l| l.starts_with(&format!("| {cross} | vanilla |")))
            .unwrap();
        // Welch: se = √(0.01²/3 + 0.02²/3) = 0.0129, t = 10.1, ν = 2.94, t₀.₉₇₅(ν) = 3.2: the
        // interval's ends without a sign, p with its name
        assert!(
            row.contains("| +0.130 [0.088, 0.172] | p = 0.002 |"),
            "{row}"
        );
        assert!(
            md.contains("(difference +0.130 [0.088, 0.172], p = 0.002); that is"),
            "{md}"
        );
    }

    #[test]
    fn summarising_gives_each_scheme_its_estimates_and_the_populations_welch_p() {
        let run = |scheme: Scheme, seed: u64, cross: f64| BeyondRun {
            label: format!("{scheme}-{seed}"),
            scheme,
            self_play: 0.5,
            sheldon: f64::NAN,
            cross_held_out: cross,
            zoo: vec![cross; 3],
            readout_others_h1: 0.9,
            readout_others_h1_first: 0.8,
            held_out_reading: [0.7; 4],
        };
        let runs = vec![
            run(Scheme::Population, 1, 0.34),
            run(Scheme::Vanilla, 1, 0.20),
            run(Scheme::Population, 2, 0.36),
            run(Scheme::Vanilla, 2, 0.24),
        ];
        let b = Beyond::summarise(10, runs, Vec::new(), Vec::new());
        let order: Vec<Scheme> = b.schemes.iter().map(|s| s.scheme).collect();
        assert_eq!(order, [Scheme::Vanilla, Scheme::Population]);
        let v = &b.schemes[0];
        assert_eq!(v.runs, 2);
        assert!((v.cross_held_out.mean - 0.22).abs() < 1e-12);
        // Welch of {0.34, 0.36} vs {0.20, 0.24}: t = 0.13 / √(0.0002/2 + 0.0008/2) = 5.81
        let expected = welch(
            &Estimate::of(&[0.34, 0.36]),
            &Published::from(&Estimate::of(&[0.20, 0.24])),
        );
        assert_eq!(v.population_vs[0], expected.p);
        assert!(b.schemes[1].population_vs.iter().all(|p| p.is_nan()));
        assert!(v.sheldon.mean.is_nan(), "NaN runs are left out");
    }

    #[test]
    fn beyond_json_reads_back_with_its_nans() {
        let b = beyond(vec![scheme(Scheme::Population, &[0.1], &[0.3])]);
        let json = serde_json::to_string(&b).unwrap();
        assert!(json.contains("null"));
        let back: Beyond = serde_json::from_str(&json).unwrap();
        assert!(back.schemes[0].population_vs[0].is_nan());
        assert!(back.schemes[0].self_play.low.is_nan());
        assert_eq!(back.schemes[0].self_play.mean, 0.1);
    }
}
