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
//!
//! Intention reading with a held-out partner: agent 0 of A in slot 0, the first B ∈ H, B ≠ A, in
//! the others; the readout (`analysis::readout::fit_cells`, the paper's classifier and split) of each
//! partner's final landmark from agent 0's h1, and from its observation for comparison, at t = 0 and
//! at the last step.
//!
//! Each is summarised per scheme over its runs (mean, std, 95 % t-interval), and the population's
//! cross(A) and zoo(A, P) are compared with each scheme's by Welch's test. Every number is computed
//! from the runs' final checkpoints: the matrix with `evaluator::crossplay` (written to
//! `OUT/crossplay/`), the zoo with `evaluator::partner_evaluation`, on the resets of seed 1 (the same episodes for
//! every cell).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use analysis::figures::{Bar, BarGroup, bar_chart, figure_path};
use analysis::probes::Feature;
use analysis::readout::{ReadoutConfig, fit_cells};
use analysis::report::RunSummary;
use analysis::report::verdict::{RULE, Verdict};
use analysis::stats::{Estimate, Published, Welch, welch};
use anyhow::{Context, Result};
use common::checkpoint::Checkpoint;
use common::partner::{Lineup, Partner, SeatedRun, TrainedSeat};
use evaluator::crossplay::{CrossplayConfig, SchemeSummary, crossplay};
use evaluator::partner_evaluation::evaluate_lineup;
use evaluator::view::{ViewConfig, record_view};
use serde::Serialize;

/// The schemes of the report, in its order.
const SCHEMES: [&str; 5] = ["vanilla", "shuffle", "shared", "ensemble", "population"];

/// The partners of the zoo, in the report's order.
const ZOO: [&str; 3] = ["nearest", "random", "noisy"];

/// What the report is made from.
#[derive(Debug)]
pub struct BeyondInput<'a> {
    /// The output folder (report.md, beyond.json, crossplay/, figures/).
    pub out: &'a Path,
    /// The population runs trained here.
    pub population: &'a [RunSummary],
    /// The grid of the four paper schemes whose runs are the held-out agents.
    pub held_out: &'a Path,
    /// Episodes of every cross-play cell and zoo lineup.
    pub episodes: u64,
    /// Threads sharing the cells.
    pub threads: usize,
    /// The command that made the report.
    pub command: String,
}

/// One run of the report and what it scored.
#[derive(Debug, Clone, Serialize)]
pub struct BeyondRun {
    /// `SCHEME-SEED`.
    pub label: String,
    /// The scheme's name.
    pub scheme: String,
    /// self(A).
    pub self_play: f64,
    /// sheldon(A) (NaN without a Sheldon grid).
    pub sheldon: f64,
    /// cross(A) with the held-out vanilla runs.
    pub cross_held_out: f64,
    /// zoo(A, P) for P in [`ZOO`] order.
    pub zoo: Vec<f64>,
    /// The h1 readout of the others' final landmarks, mean over pairs and steps (test accuracy).
    pub readout_others_h1: f64,
    /// The same at t = 0.
    pub readout_others_h1_first: f64,
    /// Reading a held-out partner's final landmark ([`held_out_reading`]): h1 at t = 0, h1 at the
    /// last step, obs at t = 0, obs at the last step (test accuracy, mean over the two partners).
    pub held_out_reading: [f64; 4],
}

/// A scheme's estimates over its runs.
#[derive(Debug, Clone, Serialize)]
pub struct BeyondScheme {
    /// The scheme's name.
    pub scheme: String,
    /// Runs with a checkpoint.
    pub runs: usize,
    /// self(A).
    pub self_play: Estimate,
    /// sheldon(A).
    pub sheldon: Estimate,
    /// cross(A) with the held-out vanilla runs.
    pub cross_held_out: Estimate,
    /// zoo(A, P), [`ZOO`] order.
    pub zoo: Vec<Estimate>,
    /// readout_others_h1.
    pub readout_others_h1: Estimate,
    /// held_out_reading, the four entries.
    pub held_out_reading: Vec<Estimate>,
    /// Welch's p of the population against this scheme: cross_held_out, then each zoo partner.
    pub population_vs: Vec<f64>,
}

/// `beyond.json`.
#[derive(Debug, Clone, Serialize)]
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

/// One number of a run (cross-play, a zoo partner), for the per-scheme tests.
type RunMeasure = Box<dyn Fn(&BeyondRun) -> f64>;

/// A run of the report: its summary and its seated agents.
struct Entry {
    summary: RunSummary,
    seated: SeatedRun,
}

/// The runs of `runs_dir` (OUT/runs) with a summary.json and a final checkpoint; the names of those
/// without a checkpoint.
fn load_grid(runs_dir: &Path, schemes: &[&str]) -> Result<(Vec<Entry>, Vec<String>)> {
    let mut entries = Vec::new();
    let mut missing = Vec::new();
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(runs_dir)
        .with_context(|| format!("cannot read {}", runs_dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("summary.json").is_file())
        .collect();
    dirs.sort();
    for dir in dirs {
        let path = dir.join("summary.json");
        let summary: RunSummary = serde_json::from_slice(
            &std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?,
        )
        .with_context(|| format!("{}: not a run summary", path.display()))?;
        if !schemes.contains(&summary.scheme.as_str()) {
            continue;
        }
        let label = format!("{}-{}", summary.scheme, summary.seed);
        let final_ckpt = dir
            .join("checkpoints")
            .join(Checkpoint::file_name(summary.episodes));
        if !final_ckpt.is_file() {
            missing.push(label);
            continue;
        }
        let checkpoint = Checkpoint::load(&final_ckpt)?;
        entries.push(Entry {
            seated: SeatedRun::from_checkpoint(label, &checkpoint),
            summary: RunSummary {
                run_dir: dir,
                ..summary
            },
        });
    }
    Ok((entries, missing))
}

/// Agent `slot` of `run` with `partner` in every other slot (`noisy`: the first held-out vanilla run
/// other than `run`, its agent of each slot at τ = 1).
fn zoo_lineup(run: &SeatedRun, partner: &str, slot: usize, noisy: &SeatedRun) -> Lineup {
    let mut lineup = Lineup::own(run.clone());
    let n = run.env.n_agents;
    if partner == "noisy" {
        lineup.runs.push(noisy.clone());
    }
    for j in (0..n).filter(|&j| j != slot) {
        lineup.seats[j] = match partner {
            "nearest" => Partner::Nearest {
                landmarks: run.env.n_landmarks,
            },
            "random" => Partner::Random,
            _ => Partner::Noisy {
                seat: TrainedSeat {
                    run: 1,
                    agent: j,
                    member: None,
                },
                tau: 1.0,
            },
        };
    }
    lineup
}

/// Reading a held-out partner's intention: `run`'s agent 0 in slot 0 with `partner`'s agents in the
/// other slots, `episodes` episodes of seed 1's view resets; the readouts of each partner's final
/// landmark from agent 0's h1 and observation at t = 0 and the last step (module docs).
fn held_out_reading(run: &SeatedRun, partner: &SeatedRun, episodes: usize) -> [f64; 4] {
    let n = run.env.n_agents;
    let mut lineup = Lineup::own(run.clone());
    lineup.runs.push(partner.clone());
    for j in 1..n {
        lineup.seats[j] = Partner::Trained(TrainedSeat {
            run: 1,
            agent: j,
            member: None,
        });
    }
    let config = ViewConfig {
        env: run.env,
        episodes,
        episode_len: run.episode_len,
        seed: 1,
        seating: run.rule,
    };
    let viewed = record_view(&lineup, &config, Vec::new(), None);
    let last = run.episode_len - 1;
    let readout = ReadoutConfig {
        step_stride: last.max(1),
        ..ReadoutConfig::default()
    };
    let mut sums = [(0.0, 0usize); 4];
    fit_cells(
        &viewed.features,
        &readout,
        |c| c.reader == 0 && c.target != 0 && matches!(c.feature, Feature::H1 | Feature::Obs),
        |c, fit| {
            let k = usize::from(c.t == last) + if c.feature == Feature::Obs { 2 } else { 0 };
            sums[k].0 += fit.test;
            sums[k].1 += 1;
        },
    );
    sums.map(|(s, k)| if k == 0 { f64::NAN } else { s / k as f64 })
}

/// Computes the report's numbers and writes `beyond.json`, `report.md`, `figures/beyond.png` and
/// `crossplay/` into `input.out`; returns the report's path.
pub fn write_beyond(input: &BeyondInput<'_>) -> Result<PathBuf> {
    let (mut entries, without_checkpoint) = load_grid(&input.held_out.join("runs"), &SCHEMES[..4])?;
    let held_out = entries.len();
    entries.extend(load_grid(&input.out.join("runs"), &["population"])?.0);
    anyhow::ensure!(
        !input.population.is_empty() && entries.len() > held_out,
        "no finished population run in {}",
        input.out.display()
    );
    let vanilla: Vec<usize> = (0..held_out)
        .filter(|&i| entries[i].summary.scheme == "vanilla")
        .collect();
    anyhow::ensure!(
        vanilla.len() >= 2,
        "{}: at least two vanilla runs with final checkpoints are needed as held-out partners",
        input.held_out.display()
    );
    let seated: Vec<SeatedRun> = entries.iter().map(|e| e.seated.clone()).collect();
    let config = CrossplayConfig {
        episodes: input.episodes,
        threads: input.threads,
        ..CrossplayConfig::default()
    };
    eprintln!(
        "reproduce: cross-play of {} runs × {} slots at {} episodes",
        seated.len(),
        seated[0].env.n_agents,
        input.episodes
    );
    let matrix = crossplay(&seated, &config, &|_, _| {})?;
    matrix.write(&input.out.join("crossplay"))?;

    // the zoo: every run × partner × slot, shared by the threads
    let n = seated[0].env.n_agents;
    let noisy_of = |a: usize| *vanilla.iter().find(|&&b| b != a).expect("two vanilla runs");
    let tasks: Vec<(usize, usize, usize)> = (0..seated.len())
        .flat_map(|a| (0..ZOO.len()).flat_map(move |p| (0..n).map(move |slot| (a, p, slot))))
        .collect();
    let results = common::work_sharing::share_work(
        tasks.len(),
        input.threads,
        |t| {
            let (a, p, slot) = tasks[t];
            let lineup = zoo_lineup(&seated[a], ZOO[p], slot, &seated[noisy_of(a)]);
            evaluate_lineup(lineup, input.episodes, config.seed).all_covered
        },
        &|_, _| {},
    );
    eprintln!("reproduce: reading held-out partners' intentions");
    let reading: Vec<[f64; 4]> = (0..seated.len())
        .map(|a| held_out_reading(&seated[a], &seated[noisy_of(a)], input.episodes as usize))
        .collect();
    let zoo_of = |a: usize, p: usize| {
        let start = (a * ZOO.len() + p) * n;
        results[start..start + n].iter().sum::<f64>() / n as f64
    };

    let runs: Vec<BeyondRun> = entries
        .iter()
        .enumerate()
        .map(|(a, e)| {
            let cross: Vec<f64> = vanilla
                .iter()
                .filter(|&&b| b != a)
                .map(|&b| matrix.all_covered[a][b])
                .collect();
            let sheldon: Vec<f64> = e
                .summary
                .evaluation
                .sheldon
                .iter()
                .flatten()
                .copied()
                .collect();
            BeyondRun {
                label: e.seated.label.clone(),
                scheme: e.summary.scheme.clone(),
                self_play: e.summary.evaluation.all_covered,
                sheldon: Estimate::of(&sheldon).mean,
                cross_held_out: cross.iter().sum::<f64>() / cross.len() as f64,
                zoo: (0..ZOO.len()).map(|p| zoo_of(a, p)).collect(),
                readout_others_h1: e.summary.readout.others[1],
                readout_others_h1_first: e.summary.readout.others_first[1],
                held_out_reading: reading[a],
            }
        })
        .collect();
    let of = |scheme: &str, f: &dyn Fn(&BeyondRun) -> f64| {
        Estimate::of(
            &runs
                .iter()
                .filter(|r| r.scheme == scheme)
                .map(f)
                .collect::<Vec<_>>(),
        )
    };
    let measures: Vec<RunMeasure> =
        std::iter::once(Box::new(|r: &BeyondRun| r.cross_held_out) as RunMeasure)
            .chain((0..ZOO.len()).map(|p| Box::new(move |r: &BeyondRun| r.zoo[p]) as RunMeasure))
            .collect();
    let schemes: Vec<BeyondScheme> = SCHEMES
        .iter()
        .filter(|s| runs.iter().any(|r| r.scheme == **s))
        .map(|&s| BeyondScheme {
            scheme: s.to_owned(),
            runs: runs.iter().filter(|r| r.scheme == s).count(),
            self_play: of(s, &|r| r.self_play),
            sheldon: of(s, &|r| r.sheldon),
            cross_held_out: of(s, &|r| r.cross_held_out),
            zoo: (0..ZOO.len()).map(|p| of(s, &|r| r.zoo[p])).collect(),
            readout_others_h1: of(s, &|r| r.readout_others_h1),
            held_out_reading: (0..4).map(|k| of(s, &|r| r.held_out_reading[k])).collect(),
            population_vs: measures
                .iter()
                .map(|m| {
                    let pop = of("population", m.as_ref());
                    let other = of(s, m.as_ref());
                    if s == "population" || other.n < 2 {
                        f64::NAN
                    } else {
                        welch(&pop, &Published::from(&other)).p
                    }
                })
                .collect(),
        })
        .collect();
    let beyond = Beyond {
        episodes: input.episodes,
        runs,
        schemes,
        without_checkpoint,
        matrix: matrix.schemes.clone(),
    };
    let json = input.out.join("beyond.json");
    common::fsutil::write_atomic(
        &json,
        serde_json::to_string_pretty(&beyond)
            .expect("the report serialises")
            .as_bytes(),
    )?;
    figure(input.out, &beyond)?;
    let report = input.out.join("report.md");
    common::fsutil::write_atomic(&report, markdown(input, &beyond).as_bytes())?;
    Ok(report)
}

/// Figure 3 of the paper with the population and a third bar: self-play, two Sheldons, cross-play
/// with held-out vanilla runs (mean ± std over runs).
fn figure(out: &Path, beyond: &Beyond) -> Result<()> {
    let bar = |e: &Estimate| Bar {
        mean: e.mean,
        std: if e.std.is_finite() { e.std } else { 0.0 },
    };
    let groups: Vec<BarGroup> = beyond
        .schemes
        .iter()
        .map(|s| BarGroup {
            label: s.scheme.clone(),
            bars: vec![bar(&s.self_play), bar(&s.sheldon), bar(&s.cross_held_out)],
        })
        .collect();
    let path = figure_path(out, "beyond.png")?;
    bar_chart(
        "Episodes fully covered with trained, scripted and held-out partners (mean ± std over runs)",
        &[
            "own partners (self-play)",
            "two Sheldons",
            "held-out vanilla partners (cross-play)",
        ],
        &groups,
        &path,
    )?;
    Ok(())
}

/// One claim of [`findings`]: population − `scheme` on `measure`, by Welch's interval.
struct Claim {
    measure: &'static str,
    scheme: String,
    test: Welch,
}

impl Claim {
    /// "population > scheme" by the report's rule (the interval of the difference above 0).
    fn verdict(&self) -> Verdict {
        Verdict::difference_above(&self.test, 0.0)
    }
}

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

/// `+0.032 [−0.051, +0.115]`.
fn difference(w: &Welch) -> String {
    if w.low.is_finite() {
        format!("{:+.3} [{:+.3}, {:+.3}]", w.difference, w.low, w.high)
    } else {
        format!("{:+.3}", w.difference)
    }
}

/// The report's answer, decided by the rule of the paper's report ([`RULE`]): for every measure
/// with partners never trained with, and for intention reading, the claim "population > scheme"
/// with Welch's 95 % interval of the difference of the means over runs and its p-value; then the
/// gap itself, g = self(vanilla) − cross(vanilla), and how much of it the population closes,
/// (cross(population) − cross(vanilla)) / g, with the claim "cross(population) < self(vanilla)"
/// (a gap remains).
fn findings(b: &Beyond) -> String {
    let mut md = String::new();
    let Some(pop) = b.schemes.iter().find(|s| s.scheme == "population") else {
        return md;
    };
    let others: Vec<&BeyondScheme> = b
        .schemes
        .iter()
        .filter(|s| s.scheme != "population")
        .collect();
    type Measure = (&'static str, fn(&BeyondScheme) -> &Estimate);
    let measures: [Measure; 6] = [
        ("held-out vanilla partners (cross-play)", |s| {
            &s.cross_held_out
        }),
        ("`nearest` partners", |s| &s.zoo[0]),
        ("noisy held-out partners (τ = 1)", |s| &s.zoo[2]),
        ("two Sheldons", |s| &s.sheldon),
        (
            "h1 readout of its own partners' landmarks (self-play probes)",
            |s| &s.readout_others_h1,
        ),
        (
            "h1 readout of a held-out partner's landmark at t = 0",
            |s| &s.held_out_reading[0],
        ),
    ];
    let claims: Vec<Claim> = measures
        .iter()
        .flat_map(|&(measure, f)| {
            others.iter().map(move |s| Claim {
                measure,
                scheme: s.scheme.clone(),
                test: versus(f(pop), f(s)),
            })
        })
        .collect();
    let _ = writeln!(
        md,
        "## What training against a population changes\n\n{RULE} Here each claim is \
         \"population > scheme\" for a measure taken with partners the agent never trained with \
         (or for a readout); the difference is population − scheme.\n"
    );
    if let Some(v) = others.iter().find(|s| s.scheme == "vanilla") {
        let gap = versus(&v.self_play, &v.cross_held_out);
        let narrowed = versus(&pop.cross_held_out, &v.cross_held_out);
        let remains = versus(&pop.cross_held_out, &v.self_play);
        let closed = narrowed.difference / gap.difference;
        let _ = writeln!(
            md,
            "**The gap.** Vanilla agents cover all landmarks in {} of episodes with their own \
             partners and in {} with held-out vanilla partners: a generalisation gap of {} \
             (Welch). Population agents with the same held-out partners: {}, {} vanilla's \
             cross-play (difference {}, p = {}); that is {:.0} % of the gap closed (point estimate). \
             \"A gap remains\" (population cross-play below vanilla's own-partner coverage, \
             difference {}): {}.\n",
            est(&v.self_play),
            est(&v.cross_held_out),
            difference(&gap),
            est(&pop.cross_held_out),
            comparative(Verdict::difference_above(&narrowed, 0.0)),
            difference(&narrowed),
            p_value(narrowed.p),
            100.0 * closed,
            difference(&remains),
            Verdict::below(remains.low, remains.high, 0.0).text(),
        );
    }
    let _ = writeln!(
        md,
        "| measure | population vs | difference [95 % Welch] | p | \"population > scheme\" |\n\
         |---|---|---|---|---|"
    );
    for c in &claims {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} |",
            c.measure,
            c.scheme,
            difference(&c.test),
            p_value(c.test.p),
            c.verdict().text()
        );
    }
    // the schemes of one measure grouped by verdict: "higher than vanilla and ensemble, lower than …"
    let sentence = |measure: &str| {
        [Verdict::Holds, Verdict::DoesNotHold, Verdict::Undecided]
            .iter()
            .filter_map(|&v| {
                let schemes: Vec<&str> = claims
                    .iter()
                    .filter(|c| c.measure == measure && c.verdict() == v)
                    .map(|c| c.scheme.as_str())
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
    };
    let _ = writeln!(
        md,
        "\n**In short** (the differences are in the table). With held-out vanilla partners the \
         population agent's coverage is {}. With `nearest` partners it is {}; with noisy held-out \
         partners {}. Its own partners' final landmarks are read from its h1 {}; a held-out \
         partner's at t = 0 {}.\n",
        sentence(measures[0].0),
        sentence(measures[1].0),
        sentence(measures[2].0),
        sentence(measures[4].0),
        sentence(measures[5].0),
    );
    md
}

/// `0.517 [0.373, 0.660]`.
fn est(e: &Estimate) -> String {
    if e.n >= 2 {
        format!("{:.3} [{:.3}, {:.3}]", e.mean, e.low, e.high)
    } else if e.mean.is_finite() {
        format!("{:.3}", e.mean)
    } else {
        "–".into()
    }
}

fn p_value(p: f64) -> String {
    if p.is_finite() {
        format!("{p:.3}")
    } else {
        "–".into()
    }
}

/// report.md.
fn markdown(input: &BeyondInput<'_>, b: &Beyond) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Beyond the paper: training against a population of partners\n\n\
         Made by `{}`. Numbers computed from the final checkpoints, {} episodes per cell, the \
         resets of seed 1 (the same episodes everywhere). Intervals: 95 % Student t over runs; \
         p: Welch's two-sided test of the population scheme against the scheme of the row. \
         The method and its caveats: docs/partners.md.\n",
        input.command, b.episodes
    );
    let population = b.schemes.iter().find(|s| s.scheme == "population");
    let _ = writeln!(
        md,
        "**Population.** {} learner run(s) (seeds {}), each trained with one learning agent and, \
         every episode, one frozen checkpoint of the vanilla runs of --population-seeds in the \
         other slots (their checkpoints at 1/3, 2/3 and the end, as Fictitious Co-Play uses). \
         **Held-out partners**: the vanilla runs of `{}`, none of them in the population.\n",
        population.map_or(0, |p| p.runs),
        input
            .population
            .iter()
            .map(|r| r.seed.to_string())
            .collect::<Vec<_>>()
            .join(", "),
        input.held_out.display()
    );
    if !b.without_checkpoint.is_empty() {
        let _ = writeln!(
            md,
            "Left out, no final checkpoint committed (retrain them with the grid's flags to add \
             them; the runs are bit-identical): {}.\n",
            b.without_checkpoint.join(", ")
        );
    }
    md.push_str(&findings(b));
    let _ = writeln!(
        md,
        "## Coverage with partners never trained with\n\n\
         | scheme | runs | own partners | two Sheldons | held-out vanilla (cross-play) | p | \
         nearest | p | random | p | noisy held-out (τ = 1) | p |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for s in &b.schemes {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            s.scheme,
            s.runs,
            est(&s.self_play),
            est(&s.sheldon),
            est(&s.cross_held_out),
            p_value(s.population_vs[0]),
            est(&s.zoo[0]),
            p_value(s.population_vs[1]),
            est(&s.zoo[1]),
            p_value(s.population_vs[2]),
            est(&s.zoo[2]),
            p_value(s.population_vs[3]),
        );
    }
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
            est(&s.self_play),
            est(&s.cross_play),
            est(&s.cross_play_any)
        );
    }
    let _ = writeln!(
        md,
        "\nThe whole matrix: crossplay/crossplay.csv, crossplay/crossplay.json, \
         crossplay/figures/crossplay.png.\n"
    );
    let _ = writeln!(
        md,
        "## Intention reading\n\n\
         The linear readout of the other agents' final landmarks from each agent's h1 (test \
         accuracy, mean over reader–target pairs; the run's own probes, self-play).\n\n\
         | scheme | h1, all steps | \n|---|---|"
    );
    for s in &b.schemes {
        let _ = writeln!(md, "| {} | {} |", s.scheme, est(&s.readout_others_h1));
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
        let r = &s.held_out_reading;
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} |",
            s.scheme,
            est(&r[0]),
            est(&r[1]),
            est(&r[2]),
            est(&r[3])
        );
    }
    let _ = writeln!(
        md,
        "\n## Runs\n\n| run | own | Sheldons | held-out cross-play | nearest | random | noisy | \
         h1 readout | held-out h1, t = 0 |\n|---|---|---|---|---|---|---|---|---|"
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

    /// A scheme whose every measure over its runs is `values` (the same sample for each).
    fn scheme(name: &str, self_play: &[f64], cross: &[f64]) -> BeyondScheme {
        let e = Estimate::of(cross);
        BeyondScheme {
            scheme: name.into(),
            runs: cross.len(),
            self_play: Estimate::of(self_play),
            sheldon: e,
            cross_held_out: e,
            zoo: vec![e; ZOO.len()],
            readout_others_h1: e,
            held_out_reading: vec![e; 4],
            population_vs: vec![f64::NAN; 1 + ZOO.len()],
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

    #[test]
    fn findings_decide_each_claim_by_welchs_interval() {
        let b = beyond(vec![
            scheme("vanilla", &[0.5, 0.55, 0.6], &[0.20, 0.22, 0.24]),
            scheme("shuffle", &[0.3, 0.4, 0.35], &[0.29, 0.31, 0.30]),
            scheme("shared", &[0.3, 0.4, 0.35], &[0.10, 0.30, 0.50]),
            scheme("population", &[0.1, 0.1, 0.1], &[0.34, 0.35, 0.36]),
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
        assert!(md.contains("not distinguishable from shared"), "{md}");

        let worse = beyond(vec![
            scheme("vanilla", &[0.5, 0.55, 0.6], &[0.20, 0.22, 0.24]),
            scheme("population", &[0.1, 0.1, 0.1], &[0.09, 0.10, 0.11]),
        ]);
        let md = findings(&worse);
        assert!(
            row_ends(&md, cross, "vanilla", "| **does not hold** |"),
            "{md}"
        );
        assert!(md.contains("lower than vanilla"), "{md}");
    }

    fn row_ends(md: &str, measure: &str, scheme: &str, end: &str) -> bool {
        md.lines()
            .any(|l| l.starts_with(&format!("| {measure} | {scheme} |")) && l.ends_with(end))
    }

    #[test]
    fn findings_need_a_population() {
        let b = beyond(vec![scheme("vanilla", &[0.5, 0.6], &[0.2, 0.3])]);
        assert!(findings(&b).is_empty());
    }
}
