//! The grid as a plan: every run of `intentions reproduce` and what its run directory says of it
//! (finished, trained but not yet evaluated, interrupted and resumable, training now, not started).
//! The local scheduler, `--plan`, `--slurm`, `--cell` and `--report-only` all start from this value.

use std::fmt;
use std::path::PathBuf;

use anyhow::{Result, bail};
use common::checkpoint::Checkpoint;
use common::config::{Scheme, SwitchEvery};
use common::run_dir::RunDir;

use crate::cli::ReproduceArgs;

/// One cell of the grid: a scheme and a seed (`vanilla-3`, the name of its run directory).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cell {
    /// The training scheme.
    pub scheme: Scheme,
    /// The training seed.
    pub seed: u64,
}

impl fmt::Display for Cell {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}-{}", self.scheme.name(), self.seed)
    }
}

/// Every scheme, in the paper's order and then the population.
pub const SCHEMES: [Scheme; 5] = [
    Scheme::Vanilla,
    Scheme::Shuffle,
    Scheme::Shared,
    Scheme::Ensemble,
    Scheme::Population,
];

impl std::str::FromStr for Cell {
    type Err = String;

    /// `SCHEME-SEED`, as the run directories are named.
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let bad =
            || format!("`{text}` is not a run of the grid: expected SCHEME-SEED, e.g. vanilla-1");
        let (scheme, seed) = text.rsplit_once('-').ok_or_else(bad)?;
        let scheme = SCHEMES
            .into_iter()
            .find(|s| s.name() == scheme)
            .ok_or_else(bad)?;
        let seed = seed.parse().map_err(|_| bad())?;
        Ok(Self { scheme, seed })
    }
}

/// When a run can start: the population runs need the vanilla runs they play with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Phase {
    /// The paper's schemes and the population's partner runs.
    First,
    /// The population runs, after every run of the first phase.
    Population,
}

/// What a run directory says of its run, read when it is needed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunStatus {
    /// `summary.json` of this grid's episode count: nothing left to do.
    Finished,
    /// The final checkpoint is written; its evaluation or summary is missing.
    Trained,
    /// A configuration and a checkpoint after `episodes` episodes: the run is resumed from there.
    Interrupted {
        /// Episodes of its newest checkpoint.
        episodes: u64,
    },
    /// Another process holds the run directory's lock (`RUN_DIR/.lock`): it trains now.
    Training,
    /// Nothing to resume from: the run starts afresh (replacing what its directory holds).
    NotStarted,
}

impl RunStatus {
    /// What a person reads: `finished`, `interrupted at episode 4000`, …
    pub fn describe(&self) -> String {
        match self {
            RunStatus::Finished => "finished".into(),
            RunStatus::Trained => "trained, not evaluated".into(),
            RunStatus::Interrupted { episodes } => {
                format!("interrupted at episode {episodes} (resumable)")
            }
            RunStatus::Training => "training now (its run directory is locked)".into(),
            RunStatus::NotStarted => "not started".into(),
        }
    }
}

/// Reads the status of the run in `dir` of a grid of `episodes` episodes per run.
pub fn status_of(dir: &RunDir, episodes: u64) -> RunStatus {
    let summary = std::fs::read(dir.summary())
        .ok()
        .and_then(|b| serde_json::from_slice::<analysis::report::RunSummary>(&b).ok());
    if summary.is_some_and(|s| s.episodes == episodes) {
        return RunStatus::Finished;
    }
    let newest = Checkpoint::list_in(&dir.root)
        .ok()
        .and_then(|mut c| c.pop())
        .map(|c| c.episodes);
    let Some(newest) = newest.filter(|_| dir.config().is_file()) else {
        return RunStatus::NotStarted;
    };
    // a training run holds the lock; taking it for an instant tells whether one does
    if dir.lock().is_err() {
        return RunStatus::Training;
    }
    if dir.checkpoint(episodes).is_file() {
        RunStatus::Trained
    } else {
        RunStatus::Interrupted { episodes: newest }
    }
}

/// One run of the grid and where it goes.
#[derive(Debug, Clone)]
pub struct PlannedRun {
    /// Its scheme and seed.
    pub cell: Cell,
    /// `OUT/runs/SCHEME-SEED`.
    pub dir: RunDir,
    /// The population's partner runs (empty for the other schemes).
    pub partners: Vec<PathBuf>,
    /// When it may start.
    pub phase: Phase,
    /// What its run directory said when the plan was read.
    pub status: RunStatus,
}

/// Every run of the grid `ReproduceArgs` describes, longest first within each phase.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The runs, first phase first.
    pub runs: Vec<PlannedRun>,
    /// The schemes of the command line, in its order (the report's order), without repeats.
    pub schemes: Vec<Scheme>,
    /// `OUT/runs`.
    pub runs_dir: PathBuf,
}

impl Plan {
    /// The grid of `args` with the status of every run read from `OUT/runs/*`.
    pub fn read(args: &ReproduceArgs) -> Result<Self> {
        let mut schemes: Vec<Scheme> = Vec::new();
        for s in args.schemes.iter().map(|&s| Scheme::from(s)) {
            if !schemes.contains(&s) {
                schemes.push(s);
            }
        }
        let runs_dir = args.out.join("runs");
        let mut cells: Vec<(Cell, Phase)> = schemes
            .iter()
            .filter(|&&s| s != Scheme::Population)
            .flat_map(|&scheme| seed_range(args).map(move |seed| Cell { scheme, seed }))
            .map(|cell| (cell, Phase::First))
            .collect();
        if schemes.contains(&Scheme::Population) {
            cells.extend(population_cells(args, &cells)?);
        }
        // Longest first within a phase, so that the cores finish together: an ensemble round updates
        // 3·K trainers, shared-once one, the others three (a stable sort keeps the seed order).
        cells.sort_by_key(|(cell, phase)| (*phase, std::cmp::Reverse(relative_cost(cell.scheme))));
        let partners = partner_dirs(args, &runs_dir);
        let runs = cells
            .into_iter()
            .map(|(cell, phase)| {
                let dir = RunDir::new(runs_dir.join(cell.to_string()));
                PlannedRun {
                    status: status_of(&dir, args.episodes),
                    partners: if cell.scheme == Scheme::Population {
                        partners.clone()
                    } else {
                        Vec::new()
                    },
                    cell,
                    dir,
                    phase,
                }
            })
            .collect::<Vec<PlannedRun>>();
        for run in &runs {
            check_variant(args, run)?;
        }
        Ok(Self {
            runs,
            schemes,
            runs_dir,
        })
    }

    /// The runs that are not finished.
    pub fn unfinished(&self) -> impl Iterator<Item = &PlannedRun> {
        self.runs.iter().filter(|r| r.status != RunStatus::Finished)
    }

    /// The run of `cell`, if the grid has it.
    pub fn run_of(&self, cell: Cell) -> Option<&PlannedRun> {
        self.runs.iter().find(|r| r.cell == cell)
    }

    /// The runs of `phase`.
    pub fn phase(&self, phase: Phase) -> Vec<PlannedRun> {
        self.runs
            .iter()
            .filter(|r| r.phase == phase)
            .cloned()
            .collect()
    }
}

/// The grid's seeds: `--seeds` of them from `--first-seed` on.
pub fn seed_range(args: &ReproduceArgs) -> std::ops::RangeInclusive<u64> {
    args.first_seed..=args.first_seed + args.seeds - 1
}

/// Refuses a grid whose existing run was trained with another variant than the flags ask for
/// (`--shuffle-every`, `--intention-weight`): resuming it, or counting it as finished, would mix
/// two experiments in one report.
fn check_variant(args: &ReproduceArgs, run: &PlannedRun) -> Result<()> {
    if run.status == RunStatus::NotStarted {
        return Ok(());
    }
    let config = common::config::ConfigFile::load(&run.dir.config())?;
    let weight = |c: Option<common::config::IntentionConfig>| c.map_or(0.0, |i| i.weight);
    let (asked, trained) = (args.intention_weight, weight(config.run.intention));
    if asked != trained {
        bail!(
            "{}: trained with --intention-weight {trained}, this grid asks for --intention-weight {asked}: give the grid another --out",
            run.dir.root.display(),
        );
    }
    if run.cell.scheme != Scheme::Shuffle {
        return Ok(());
    }
    let asked = SwitchEvery::from(args.shuffle_every);
    let trained = config.run.scheme_options.shuffle_every;
    if trained != asked {
        bail!(
            "{}: trained with --shuffle-every {}, this grid asks for --shuffle-every {}: give the grid another --out",
            run.dir.root.display(),
            trained.name(),
            asked.name()
        );
    }
    Ok(())
}

/// The population runs and the vanilla partner runs the first phase lacks.
fn population_cells(args: &ReproduceArgs, first: &[(Cell, Phase)]) -> Result<Vec<(Cell, Phase)>> {
    if args.population_seeds.is_empty() {
        bail!("--schemes population needs --population-seeds (the vanilla runs it plays with)");
    }
    let mut cells = Vec::new();
    for &seed in &args.population_seeds {
        let partner = Cell {
            scheme: Scheme::Vanilla,
            seed,
        };
        if !first.iter().any(|(c, _)| *c == partner) {
            cells.push((partner, Phase::First));
        }
    }
    let population: Vec<(Cell, Phase)> = seed_range(args)
        .filter(|seed| !args.population_seeds.contains(seed))
        .map(|seed| {
            let cell = Cell {
                scheme: Scheme::Population,
                seed,
            };
            (cell, Phase::Population)
        })
        .collect();
    if population.is_empty() {
        bail!("--seeds: every population seed is also a --population-seeds seed");
    }
    cells.extend(population);
    Ok(cells)
}

/// `OUT/runs/vanilla-S` for every `--population-seeds` S: the population's frozen partners.
fn partner_dirs(args: &ReproduceArgs, runs_dir: &std::path::Path) -> Vec<PathBuf> {
    args.population_seeds
        .iter()
        .map(|seed| runs_dir.join(format!("vanilla-{seed}")))
        .collect()
}

/// The order of the queue: how long a scheme's update round is, relative to the others.
fn relative_cost(scheme: Scheme) -> u32 {
    match scheme {
        Scheme::Ensemble => 3,
        Scheme::Shared => 0,
        _ => 1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cell_reads_back_from_its_run_directory_name_and_a_foreign_name_is_refused() {
        for text in ["vanilla-1", "shared-12", "population-3"] {
            assert_eq!(text.parse::<Cell>().unwrap().to_string(), text);
        }
        for bad in ["vanilla", "nope-1", "vanilla-x", "-1"] {
            let err = bad.parse::<Cell>().unwrap_err();
            assert!(err.contains(bad) && err.contains("SCHEME-SEED"), "{err}");
        }
    }
}
