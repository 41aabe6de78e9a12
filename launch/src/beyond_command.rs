//! The numbers of the beyond report (`intentions reproduce --schemes population`,
//! [`analysis::report::beyond`] defines them and renders the report): the runs of the held-out grid
//! and of the population loaded with their final checkpoints, then played. Every number is computed
//! from the runs' final checkpoints: the cross-play matrix with `evaluator::crossplay` (written to
//! `OUT/crossplay/`), the zoo with `evaluator::partner_evaluation`, the held-out partner's readout with
//! `evaluator::view` and `analysis::readout::fit_cells` (the paper's classifier and split), all on
//! the resets of seed 1 (the same episodes for every cell).

use std::path::{Path, PathBuf};

use analysis::probes::Feature;
use analysis::readout::{ReadoutConfig, fit_cells};
use analysis::report::RunSummary;
use analysis::report::beyond::{Beyond, BeyondMeta, BeyondRun, ZooPartner, write_beyond_report};
use anyhow::{Context, Result};
use common::checkpoint::Checkpoint;
use common::config::Scheme;
use common::partner::{Lineup, Partner, SeatedRun, TrainedSeat};
use common::run_dir::RunDir;
use evaluator::crossplay::{Crossplay, CrossplayConfig, crossplay};
use evaluator::partner_evaluation::evaluate_lineup;
use evaluator::view::{ViewConfig, record_view};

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

/// A run of the report: its summary and its seated agents.
pub(crate) struct Entry {
    pub(crate) summary: RunSummary,
    pub(crate) seated: SeatedRun,
}

/// The runs the report plays: the held-out grid's, then the population's.
struct Loaded {
    entries: Vec<Entry>,
    /// Indices into `entries` of the held-out vanilla runs.
    vanilla: Vec<usize>,
    /// Held-out runs without a final checkpoint.
    without_checkpoint: Vec<String>,
}

impl Loaded {
    /// The held-out partner of run `a`: the first held-out vanilla run other than `a`.
    fn partner_of(&self, a: usize) -> usize {
        *self
            .vanilla
            .iter()
            .find(|&&b| b != a)
            .expect("two vanilla runs")
    }

    fn seated(&self) -> Vec<SeatedRun> {
        self.entries.iter().map(|e| e.seated.clone()).collect()
    }
}

/// The runs of `runs_dir` (OUT/runs) of `schemes` with a summary.json and a final checkpoint; the
/// names of those without a checkpoint.
pub(crate) fn load_grid(runs_dir: &Path, schemes: &[Scheme]) -> Result<(Vec<Entry>, Vec<String>)> {
    let mut entries = Vec::new();
    let mut missing = Vec::new();
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(runs_dir)
        .with_context(|| format!("cannot read {}", runs_dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| RunDir::new(p).summary().is_file())
        .collect();
    dirs.sort();
    for dir in dirs {
        let path = RunDir::new(&dir).summary();
        let summary: RunSummary = serde_json::from_slice(
            &std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?,
        )
        .with_context(|| format!("{}: not a run summary", path.display()))?;
        if !schemes.contains(&summary.scheme) {
            continue;
        }
        let label = format!("{}-{}", summary.scheme, summary.seed);
        let final_ckpt = RunDir::new(&dir).checkpoint(summary.episodes);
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

/// The held-out grid's runs of the paper's schemes, then the population runs of `input.out`.
fn load(input: &BeyondInput<'_>) -> Result<Loaded> {
    let (mut entries, without_checkpoint) =
        load_grid(&input.held_out.join("runs"), &Scheme::PAPER)?;
    let held_out = entries.len();
    entries.extend(load_grid(&input.out.join("runs"), &[Scheme::Population])?.0);
    anyhow::ensure!(
        !input.population.is_empty() && entries.len() > held_out,
        "no finished population run in {}",
        input.out.display()
    );
    let vanilla: Vec<usize> = (0..held_out)
        .filter(|&i| entries[i].summary.scheme == Scheme::Vanilla)
        .collect();
    anyhow::ensure!(
        vanilla.len() >= 2,
        "{}: at least two vanilla runs with final checkpoints are needed as held-out partners",
        input.held_out.display()
    );
    Ok(Loaded {
        entries,
        vanilla,
        without_checkpoint,
    })
}

/// Agent `slot` of `run` with `partner` in every other slot (`noisy`: the first held-out vanilla run
/// other than `run`, its agent of each slot at τ = 1).
pub(crate) fn zoo_lineup(
    run: &SeatedRun,
    partner: ZooPartner,
    slot: usize,
    noisy: &SeatedRun,
) -> Lineup {
    let mut lineup = Lineup::own(run.clone());
    let n = run.env.n_agents;
    if partner == ZooPartner::Noisy {
        lineup.runs.push(noisy.clone());
    }
    for j in (0..n).filter(|&j| j != slot) {
        lineup.seats[j] = match partner {
            ZooPartner::Nearest => Partner::Nearest {
                landmarks: run.env.n_landmarks,
            },
            ZooPartner::Random => Partner::Random,
            ZooPartner::Noisy => Partner::Noisy {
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
pub(crate) fn held_out_reading(run: &SeatedRun, partner: &SeatedRun, episodes: usize) -> [f64; 4] {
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

/// zoo(A, P) of every run A and partner P ([`ZooPartner::ALL`] order), each the mean over slots;
/// the lineups shared by `threads` threads.
fn zoo_scores(
    loaded: &Loaded,
    seated: &[SeatedRun],
    episodes: u64,
    seed: u64,
    threads: usize,
) -> Vec<Vec<f64>> {
    let n = seated[0].env.n_agents;
    let zoo = ZooPartner::ALL;
    let tasks: Vec<(usize, ZooPartner, usize)> = (0..seated.len())
        .flat_map(|a| {
            zoo.into_iter()
                .flat_map(move |p| (0..n).map(move |slot| (a, p, slot)))
        })
        .collect();
    let results = common::work_sharing::share_work(
        tasks.len(),
        threads,
        |t| {
            let (a, p, slot) = tasks[t];
            let noisy = &seated[loaded.partner_of(a)];
            evaluate_lineup(zoo_lineup(&seated[a], p, slot, noisy), episodes, seed).all_covered
        },
        &|_, _| {},
    );
    results
        .chunks(zoo.len() * n)
        .map(|run| {
            run.chunks(n)
                .map(|slots| slots.iter().sum::<f64>() / n as f64)
                .collect()
        })
        .collect()
}

/// Each run's numbers from the matrix, the zoo and the held-out readings.
fn measure_runs(
    loaded: &Loaded,
    matrix: &Crossplay,
    zoo: Vec<Vec<f64>>,
    reading: Vec<[f64; 4]>,
) -> Vec<BeyondRun> {
    loaded
        .entries
        .iter()
        .zip(zoo)
        .zip(reading)
        .enumerate()
        .map(|(a, ((e, zoo), held_out_reading))| {
            let cross: Vec<f64> = loaded
                .vanilla
                .iter()
                .filter(|&&b| b != a)
                .map(|&b| matrix.all_covered[a][b])
                .collect();
            BeyondRun {
                label: e.seated.label.clone(),
                scheme: e.summary.scheme,
                self_play: e.summary.evaluation.all_covered,
                sheldon: e.summary.evaluation.sheldon_mean(),
                cross_held_out: cross.iter().sum::<f64>() / cross.len() as f64,
                zoo,
                readout_others_h1: e.summary.readout.others[1],
                readout_others_h1_first: e.summary.readout.others_first[1],
                held_out_reading,
            }
        })
        .collect()
}

/// Plays every run of the report: the cross-play matrix (written to `OUT/crossplay/`), the zoo and
/// the held-out readings.
fn compute(input: &BeyondInput<'_>, loaded: &Loaded) -> Result<Beyond> {
    let seated = loaded.seated();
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
    let zoo = zoo_scores(loaded, &seated, input.episodes, config.seed, input.threads);
    eprintln!("reproduce: reading held-out partners' intentions");
    let reading: Vec<[f64; 4]> = (0..seated.len())
        .map(|a| {
            held_out_reading(
                &seated[a],
                &seated[loaded.partner_of(a)],
                input.episodes as usize,
            )
        })
        .collect();
    let runs = measure_runs(loaded, &matrix, zoo, reading);
    Ok(Beyond::summarise(
        input.episodes,
        runs,
        loaded.without_checkpoint.clone(),
        matrix.schemes.clone(),
    ))
}

/// Computes the report's numbers and writes `beyond.json`, `report.md`, `figures/beyond.png` and
/// `crossplay/` into `input.out`; returns the report's path.
pub fn write_beyond(input: &BeyondInput<'_>) -> Result<PathBuf> {
    let loaded = load(input)?;
    let beyond = compute(input, &loaded)?;
    let meta = BeyondMeta {
        command: input.command.clone(),
        population_seeds: input.population.iter().map(|r| r.seed).collect(),
        held_out: input.held_out.to_owned(),
    };
    Ok(write_beyond_report(input.out, &beyond, &meta)?)
}
