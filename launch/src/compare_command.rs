//! The numbers of a grid's comparison with a reference grid (`intentions reproduce … --held-out DIR`
//! for a grid without the population scheme; [`analysis::report::compare`] defines them and renders
//! the section): every run of the grid, the reference grid's runs of the same schemes and, with
//! `--population-grid`, that grid's population runs, each measured from its final checkpoint as the
//! beyond report measures its runs (`crate::beyond_command`), with the intervention on h1 beside.

use std::path::Path;

use analysis::report::beyond::ZooPartner;
use analysis::report::compare::{CompareMeta, CompareRun, Comparison, Group, reading_half_time};
use anyhow::{Result, ensure};
use common::config::Scheme;
use common::partner::SeatedRun;
use evaluator::crossplay::cell_lineup;
use evaluator::intervention_experiment::{InterveneConfig, intervene};
use evaluator::partner_evaluation::evaluate_lineup;

use crate::beyond_command::{Entry, held_out_reading, load_grid, zoo_lineup};

/// What the comparison is made from.
#[derive(Debug)]
pub struct CompareInput<'a> {
    /// The grid's folder, whose runs are measured.
    pub out: &'a Path,
    /// The reference grid: the same schemes without the change, and the held-out vanilla partners.
    pub reference: &'a Path,
    /// A population grid whose runs are compared too, if any.
    pub population: Option<&'a Path>,
    /// The change the grid makes, in words.
    pub change: String,
    /// Episodes of every cross-play cell and zoo lineup.
    pub episodes: u64,
    /// Threads sharing the runs.
    pub threads: usize,
}

/// The seed of every cell's resets and of the intervention (results/beyond's).
const SEED: u64 = 1;

/// One run to measure: its group, and the reference vanilla runs it plays with (all but itself).
struct Measured<'e> {
    entry: &'e Entry,
    group: Group,
    partners: Vec<&'e SeatedRun>,
    intervene: bool,
}

/// Measures every run of the comparison; nothing is written
/// ([`analysis::report::compare::write_comparison`] writes it).
pub fn measure_comparison(input: &CompareInput<'_>) -> Result<(Comparison, CompareMeta)> {
    let (grid, _) = load_grid(&input.out.join("runs"), &Scheme::ALL)?;
    ensure!(
        !grid.is_empty(),
        "no finished run with a final checkpoint in {}",
        input.out.display()
    );
    let (reference, _) = load_grid(&input.reference.join("runs"), &Scheme::PAPER)?;
    let vanilla: Vec<&Entry> = reference
        .iter()
        .filter(|e| e.summary.scheme == Scheme::Vanilla)
        .collect();
    ensure!(
        vanilla.len() >= 2,
        "{}: at least two vanilla runs with final checkpoints are needed as held-out partners",
        input.reference.display()
    );
    let population = match input.population {
        Some(dir) => load_grid(&dir.join("runs"), &[Scheme::Population])?.0,
        None => Vec::new(),
    };
    let measured = runs_to_measure(&grid, &reference, &vanilla, &population);
    eprintln!(
        "reproduce: comparing {} runs with {} held-out vanilla partners at {} episodes",
        measured.len(),
        vanilla.len(),
        input.episodes
    );
    let runs = common::work_sharing::share_work(
        measured.len(),
        input.threads,
        |k| measure(&measured[k], input.episodes),
        &|done, total| eprintln!("reproduce: compared {done}/{total} runs"),
    );
    let meta = CompareMeta {
        change: input.change.clone(),
        reference: input.reference.display().to_string(),
        population: input.population.map(|p| p.display().to_string()),
        episodes: input.episodes,
    };
    let runs = runs.into_iter().collect::<Result<Vec<_>>>()?;
    Ok((Comparison::of(runs), meta))
}

/// The grid's runs, the reference's runs of the grid's schemes and the population's, each with the
/// reference vanilla runs it plays with (all but itself).
fn runs_to_measure<'e>(
    grid: &'e [Entry],
    reference: &'e [Entry],
    vanilla: &[&'e Entry],
    population: &'e [Entry],
) -> Vec<Measured<'e>> {
    let schemes: Vec<Scheme> = grid.iter().map(|e| e.summary.scheme).collect();
    let partners_of = |e: &Entry| -> Vec<&'e SeatedRun> {
        vanilla
            .iter()
            .filter(|v| !std::ptr::eq(**v, e))
            .map(|v| &v.seated)
            .collect()
    };
    let partners_of = &partners_of;
    let groups: [(Vec<&Entry>, Group, bool); 3] = [
        (grid.iter().collect(), Group::Grid, true),
        (
            reference
                .iter()
                .filter(|e| schemes.contains(&e.summary.scheme))
                .collect(),
            Group::Reference,
            true,
        ),
        (population.iter().collect(), Group::Population, false),
    ];
    let measured: Vec<Measured<'_>> = groups
        .into_iter()
        .flat_map(|(entries, group, intervene)| {
            entries.into_iter().map(move |entry| Measured {
                entry,
                group,
                partners: partners_of(entry),
                intervene,
            })
        })
        .collect();
    measured
}

/// One run's numbers.
fn measure(m: &Measured<'_>, episodes: u64) -> Result<CompareRun> {
    let summary = &m.entry.summary;
    let run = &m.entry.seated;
    let n = run.env.n_agents;
    let cells: Vec<f64> = m
        .partners
        .iter()
        .flat_map(|&b| {
            let pair = [run.clone(), b.clone()];
            (0..n).map(move |slot| {
                evaluate_lineup(cell_lineup(&pair, 0, 1, slot), episodes, SEED).all_covered
            })
        })
        .collect();
    let noisy = m.partners[0];
    let zoo = ZooPartner::ALL.map(|p| {
        (0..n)
            .map(|slot| {
                evaluate_lineup(zoo_lineup(run, p, slot, noisy), episodes, SEED).all_covered
            })
            .sum::<f64>()
            / n as f64
    });
    Ok(CompareRun {
        label: run.label.clone(),
        group: m.group,
        scheme: summary.scheme,
        self_play: summary.evaluation.all_covered,
        sheldon: summary.evaluation.sheldon_mean(),
        sheldon_spread: summary.evaluation.sheldon_spread(),
        cross_held_out: cells.iter().sum::<f64>() / cells.len() as f64,
        zoo,
        readout_others_h1: summary.readout.others[1],
        readout_others_h1_first: summary.readout.others_first[1],
        held_out_reading: held_out_reading(run, noisy, episodes as usize)[0],
        reading_half_time: reading_half_time(&summary.run_dir)?,
        intervention: if m.intervene {
            intervention_effect(run)
        } else {
            f64::NAN
        },
    })
}

/// The intervention on h1 of results/beyond/intervention at onset 0, α = 1 (4000 fit and 1000 test
/// episodes, seed 1): switched, edit − control, pooled over reader–target pairs.
fn intervention_effect(run: &SeatedRun) -> f64 {
    let config = InterveneConfig {
        env: run.env,
        episode_len: run.episode_len,
        seating: run.rule,
        fit_episodes: 4000,
        episodes: 1000,
        seed: SEED,
        onsets: vec![0],
        scale: 1.0,
    };
    intervene(&run.actors, &config).summary[0]
        .switched_effect
        .mean
}
