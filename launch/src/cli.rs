//! The command line. Every flag's default is the paper's setting.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use common::config::{
    AnalysisConfig, DeployConfig, Scheme, SchemeOptions, SwitchEvery, TrainConfig,
};
use common::partner::PartnerSpec;
use evaluator::crossplay::CrossplayConfig;
use evaluator::evaluate_command::InterveneRequest;
use evaluator::view::ViewOptions;
use mpe::EnvConfig;

/// The parsed command line of `intentions`.
#[derive(Debug, Parser)]
#[command(
    name = "intentions",
    version,
    about = "MADDPG on paper-era simple_spread, and whether agents model each other's intentions"
)]
pub struct Cli {
    /// The subcommand to run.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands of `intentions`.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Replay a fixture scenario through the environment and print the trajectory as JSON.
    Replay {
        /// Scenario file: {"agents": [[x, y]…], "landmarks": [[x, y]…], "actions": [[[a0..a4]…]…]}.
        scenario: PathBuf,
    },
    /// Train a run.
    Train(TrainArgs),
    /// Evaluate a checkpoint, or the newest checkpoint of a run directory, with deterministic actions.
    Evaluate(EvaluateArgs),
    /// The cross-play matrix: agent i of run A with the other agents of run B, for every ordered pair
    /// of runs and every slot i; crossplay.csv, crossplay.json and figures/crossplay.png in --out.
    Crossplay(CrossplayArgs),
    /// Benchmarks: environment steps per second and update rounds, on one core.
    Bench(BenchArgs),
    /// The paper's whole grid: train every scheme × seed, evaluate, Sheldon grid, probes, readouts,
    /// and a report beside the paper's numbers. Resumable: finished runs are not redone.
    Reproduce(ReproduceArgs),
    /// Watch a run's agents play, with the linear readout's predictions of where every agent will end:
    /// one self-contained HTML file (docs/viewer.md).
    View(ViewArgs),
}

/// `--transport`: how the processes of a run are connected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Transport {
    /// Actor, learner and evaluator processes over iceoryx2 shared memory.
    Iceoryx2,
    /// Actor and learner in one process, stepped serially (the reference loop).
    Inproc,
}

/// Training schemes (docs/schemes.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SchemeArg {
    /// Independent trainers, trainer i on agent i.
    Vanilla,
    /// Trainers permuted over the agents (reference `--shuffle`).
    Shuffle,
    /// One actor and critic for every agent (reference `--shared`).
    Shared,
    /// K sub-policies per agent, one joint buffer (reference `ensemble.py`).
    Ensemble,
    /// Fictitious Co-Play: learners trained with frozen partners drawn from --population
    /// (docs/partners.md).
    Population,
}

impl From<SchemeArg> for Scheme {
    fn from(arg: SchemeArg) -> Self {
        match arg {
            SchemeArg::Vanilla => Scheme::Vanilla,
            SchemeArg::Shuffle => Scheme::Shuffle,
            SchemeArg::Shared => Scheme::Shared,
            SchemeArg::Ensemble => Scheme::Ensemble,
            SchemeArg::Population => Scheme::Population,
        }
    }
}

/// When a shuffle permutation or ensemble members are redrawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum EveryArg {
    /// After every episode reset (the paper's runs).
    Episode,
    /// Before every step (the reference's `timestep` variants).
    Step,
}

impl From<EveryArg> for SwitchEvery {
    fn from(arg: EveryArg) -> Self {
        match arg {
            EveryArg::Episode => SwitchEvery::Episode,
            EveryArg::Step => SwitchEvery::Step,
        }
    }
}

/// The slot ordering of the shuffle update.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OrderingArg {
    /// As the reference: slots in the permuted order at update time (reference §3.2).
    Published,
    /// Each trainer's own buffer and target actor in its own slot.
    Clean,
}

/// How the shared networks are updated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SharedUpdatesArg {
    /// Once per round from agent 0's view (`coop_navi_shared_once`, the paper's plot).
    Once,
    /// Once per agent per round, each with its own Adam state (the earlier variant).
    All,
}

/// The flags of `intentions train`; defaults come from the config types of `common::config`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Continue the run in this directory from its newest checkpoint (its config.toml is used; the
    /// other run flags are ignored, but for --cores).
    #[arg(long, value_name = "RUN_DIR")]
    pub resume: Option<PathBuf>,
    /// How actors and the learner are connected.
    #[arg(long, value_enum, default_value = "iceoryx2")]
    pub transport: Transport,
    /// Actor processes (iceoryx2 transport).
    #[arg(long, default_value_t = DeployConfig::default().actors)]
    pub actors: usize,
    /// Seconds after which a child is hung: the learner silent (no status) or any process stopped
    /// (SIGSTOP). A hung actor is killed and respawned; a hung learner or evaluator is killed and
    /// the run stops resumably.
    #[arg(long, value_name = "SECS", default_value_t = crate::supervisor::HEARTBEAT_TIMEOUT.as_secs_f64())]
    pub heartbeat_timeout: f64,
    /// Actors wait for each new weight version before going on (with one actor: bit-identical to inproc).
    #[arg(long)]
    pub lockstep: bool,
    /// CPU cores to pin the processes to: the learner on the first, actors and evaluator on the rest
    /// (one core: everything on it, the evaluator at idle priority) [default: 0,1]. With --resume it
    /// replaces the run's cores.
    #[arg(long, value_delimiter = ',')]
    pub cores: Option<Vec<usize>>,
    /// Threads the learner splits its update passes and products over, on the first of --cores and
    /// the next ones (bit-identical results for any count).
    #[arg(long, default_value_t = DeployConfig::default().learner_threads)]
    pub learner_threads: usize,
    /// Steps an actor may run ahead of what the learner consumed from it [default: one update period].
    #[arg(long)]
    pub max_ahead: Option<u64>,
    /// Episodes of each periodic evaluation by the evaluator process.
    #[arg(long, default_value_t = DeployConfig::default().eval_episodes)]
    pub eval_episodes: u64,
    /// Episodes of the final evaluation by the evaluator process.
    #[arg(long, default_value_t = DeployConfig::default().final_eval_episodes)]
    pub final_eval_episodes: u64,
    /// Save the replay buffer with every checkpoint, so that --resume continues with it (a stop by
    /// SIGINT/SIGTERM always saves it with its final checkpoint).
    #[arg(long)]
    pub checkpoint_replay: bool,
    /// The evaluator records probes and fits readouts (into readout.csv) every this many training
    /// episodes [0 = never].
    #[arg(long, default_value_t = AnalysisConfig::default().probe_every)]
    pub probe_every: u64,
    /// Episodes of each probe set recorded during training.
    #[arg(long, default_value_t = AnalysisConfig::default().probe_episodes)]
    pub probe_episodes: u64,
    /// After training, skip the evaluator's Sheldon grid.
    #[arg(long)]
    pub no_final_sheldon: bool,
    /// After training, skip the evaluator's probes.npz, readout.npz and readout figure.
    #[arg(long)]
    pub no_final_probes: bool,
    /// Training scheme.
    #[arg(long, value_enum, default_value = "vanilla")]
    pub scheme: SchemeArg,
    /// Shuffle: redraw the permutation after every episode reset, or before every step.
    #[arg(long, value_enum, default_value = "episode")]
    pub shuffle_every: EveryArg,
    /// The intention objective's weight w (docs/schemes.md, "The intention objective"): a linear
    /// head on each agent's h1 predicts the other agents' final landmarks, trained with the actor
    /// [0 = off, the runs of the paper].
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "W",
        allow_negative_numbers = true
    )]
    pub intention_weight: f64,
    /// Shuffle: slot ordering of the update.
    #[arg(long, value_enum, default_value = "published")]
    pub shuffle_ordering: OrderingArg,
    /// Shared: updates per round.
    #[arg(long, value_enum, default_value = "once")]
    pub shared_updates: SharedUpdatesArg,
    /// Ensemble: redraw the members after every episode reset, or before every step.
    #[arg(long, value_enum, default_value = "episode")]
    pub ensemble_every: EveryArg,
    /// Ensemble: sub-policies per agent (K).
    #[arg(long, default_value_t = SchemeOptions::default().ensemble_size)]
    pub ensemble_size: usize,
    /// Population: the frozen partners, comma-separated run directories (each stands for its
    /// checkpoints nearest 1/3 and 2/3 of its training and its final one, as Fictitious Co-Play
    /// uses) or checkpoint files. Every episode one of these checkpoints is drawn and its agents fill
    /// the slots the learners do not take.
    #[arg(long, value_delimiter = ',', value_name = "RUN")]
    pub population: Option<Vec<PathBuf>>,
    /// Population: agents that learn in every episode (1, or up to agents − 1: the others are
    /// partners).
    #[arg(long, default_value_t = common::config::DEFAULT_POPULATION_LEARNERS)]
    pub population_learners: usize,
    /// Seed of every random stream of the run.
    #[arg(long, default_value_t = TrainConfig::default().seed)]
    pub seed: u64,
    /// Training episodes (25 steps each): the paper's 100 000 (reference §5.2); the reference
    /// code's default is 60 000.
    #[arg(long, default_value_t = TrainConfig::default().episodes)]
    pub episodes: u64,
    /// Run directory [default: runs/SCHEME-SEED].
    #[arg(long)]
    pub run_dir: Option<PathBuf>,
    /// Replace an existing run directory.
    #[arg(long)]
    pub force: bool,
    /// A checkpoint every this many episodes (and one at the end).
    #[arg(long, default_value_t = TrainConfig::default().save_every)]
    pub save_every: u64,
    /// A metrics.csv row every this many episodes.
    #[arg(long, default_value_t = TrainConfig::default().metrics_every)]
    pub metrics_every: u64,
    /// Network and batch sizes (`--hidden`, `--batch-size`, `--min-replay`).
    #[command(flatten)]
    pub sizes: SizeArgs,
    /// Environment option: every agent receives the sum of all rewards (post-2018 MPE; off in the paper).
    #[arg(long)]
    pub shared_reward: bool,
    /// Environment option: do not count an agent's collision with itself (on in the paper).
    #[arg(long)]
    pub no_self_collision: bool,
    /// Environment option: the paper's 14-value observation instead of the code's 18.
    #[arg(long)]
    pub paper_observation: bool,
    /// Number of agents (and of landmarks unless --landmarks is given).
    #[arg(long, default_value_t = EnvConfig::default().n_agents)]
    pub agents: usize,
    /// Number of landmarks [default: as many as agents].
    #[arg(long)]
    pub landmarks: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// The flags of `intentions evaluate`.
#[derive(Debug, Args)]
pub struct EvaluateArgs {
    /// A checkpoint file, a run directory (its newest checkpoint is used), or a probes.npz (--readout only).
    pub path: PathBuf,
    /// Evaluation episodes (those of a run's final evaluation).
    #[arg(long, default_value_t = DeployConfig::default().final_eval_episodes)]
    pub episodes: u64,
    /// Seed of the evaluation resets [default: the run's seed].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Also run the Sheldon grid: each trained agent with two scripted partners, 9 configurations of
    /// --episodes episodes; prints the table and writes figures/sheldon.png.
    #[arg(long)]
    pub sheldon: bool,
    /// Record probes (obs, h1, h2, act, final_cover) of --episodes episodes into probes.npz.
    #[arg(long)]
    pub probe: bool,
    /// Fit the linear readouts (reader × target × timestep × feature) from probes.npz, recording it
    /// first if it does not exist; writes readout.npz and figures/readout.png. PATH may be a probes.npz.
    #[arg(long)]
    pub readout: bool,
    /// Intervene on the first hidden layer: set the readout of agent j's target in agent i's h1 to
    /// "j goes to i's landmark" from each onset step on, against an equal-norm random control, and
    /// measure whether i switches landmark (docs/intervention.md); writes intervene.json and
    /// figures/intervene.png.
    #[arg(long)]
    pub intervene: bool,
    /// Test episodes of --intervene (per reader, target and onset; baseline, edit and control each).
    #[arg(long, default_value_t = InterveneRequest::default().episodes)]
    pub intervene_episodes: usize,
    /// Probe episodes whose h1 fits the readouts and class means of --intervene.
    #[arg(long, default_value_t = InterveneRequest::default().fit_episodes)]
    pub intervene_fit_episodes: usize,
    /// First edited steps of --intervene (every step from there to the end is edited).
    #[arg(long, value_delimiter = ',', default_values_t = InterveneRequest::default().onsets)]
    pub intervene_onsets: Vec<usize>,
    /// Scale α of --intervene: the edit is α·δ (1 = exactly the other landmark's class mean in the
    /// readout's subspace), the control's norm α·‖δ‖.
    #[arg(long, default_value_t = InterveneRequest::default().scale)]
    pub intervene_scale: f64,
    /// Folder for probes.npz, readout.npz and figures/ [default: the run directory, or the folder of
    /// the probes.npz given as PATH].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Pin the evaluation to this CPU core.
    #[arg(long)]
    pub core: Option<usize>,
    /// Evaluate a lineup instead of the run's own agents: one partner per slot, comma-separated, each
    /// `self` (the run's own agent), `RUN[:AGENT[.MEMBER]]` (a run directory or checkpoint; AGENT
    /// default: the slot), `noisy:RUN:AGENT:TAU` (Gumbel-softmax at temperature TAU), `sheldon:L`,
    /// `nearest` or `random`. Indices from 0; RUN may be `self`. See docs/partners.md. Not with
    /// --sheldon, --probe or --readout [default: self,self,…].
    #[arg(
        long,
        value_name = "SPEC",
        value_parser = parse_partners,
        conflicts_with_all = ["sheldon", "probe", "readout"]
    )]
    pub partners: Option<PartnerList>,
}

/// The partners of `--partners`, one per slot (a newtype: clap reads a bare `Vec` as repeated values).
#[derive(Debug, Clone, PartialEq)]
pub struct PartnerList(pub Vec<PartnerSpec>);

fn parse_partners(text: &str) -> Result<PartnerList, common::partner::SpecError> {
    common::partner::parse_list(text).map(PartnerList)
}

/// The flags of `intentions crossplay`.
#[derive(Debug, Args)]
pub struct CrossplayArgs {
    /// Run directories (their newest checkpoint) or checkpoint files, in the order of the rows and
    /// columns.
    #[arg(required = true, value_name = "RUN")]
    pub runs: Vec<PathBuf>,
    /// Episodes of every cell.
    #[arg(long, default_value_t = CrossplayConfig::default().episodes)]
    pub episodes: u64,
    /// Seed of every cell's resets and ensemble member draws (every cell plays the same episodes).
    #[arg(long, default_value_t = CrossplayConfig::default().seed)]
    pub seed: u64,
    /// Threads sharing the cells (the matrix does not depend on it).
    #[arg(long, default_value_t = CrossplayConfig::default().threads)]
    pub threads: usize,
    /// Episodes of a cell stepped at once: the width of the batched forward passes (the matrix does
    /// not depend on it).
    #[arg(long, default_value_t = CrossplayConfig::default().lanes)]
    pub lanes: usize,
    /// Output folder for crossplay.csv, crossplay.json and figures/crossplay.png (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace the matrix files of an --out that already holds them.
    #[arg(long)]
    pub force: bool,
    /// Print the summary per scheme as one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// The flags of `intentions view`.
#[derive(Debug, Args)]
pub struct ViewArgs {
    /// A run directory (its newest checkpoint is used) or a checkpoint file.
    pub run: PathBuf,
    /// Episodes in the page.
    #[arg(long, default_value_t = ViewOptions::default().episodes)]
    pub episodes: usize,
    /// Who sits in each slot, one partner per agent, comma-separated, as `evaluate --partners` takes
    /// them: `self` (the run's own agent of the slot, a reader), `RUN[:AGENT[.MEMBER]]`,
    /// `noisy:RUN:AGENT:TAU`, `sheldon:L`, `nearest` or `random`. Indices from 0 (agents, members,
    /// landmarks: `sheldon:0` heads for the page's L1); RUN may be `self`. Only `self` slots are read
    /// out; every other partner is a target. E.g. `self,sheldon:0,nearest`; docs/partners.md
    /// [default: self in every slot].
    #[arg(long, value_name = "SPEC", value_parser = parse_partners)]
    pub partners: Option<PartnerList>,
    /// Seed of the viewed episodes' resets (a stream apart from the evaluation's, so the readout was
    /// never fitted on them) [default: the run's seed].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Episodes of the self-play probes the readout is fitted on when the run has no probes.npz
    /// (recorded now, with the run's seed).
    #[arg(long, default_value_t = ViewOptions::default().readout_episodes)]
    pub readout_episodes: usize,
    /// Show every episode beside a copy from the same reset with the same partners in which READER's
    /// h1 is told, from step ONSET on, that TARGET goes to the landmark READER ends at, as `evaluate
    /// --intervene` edits it (READER and TARGET are agents counted from 1, as the page labels them,
    /// unlike the 0-based indices of --partners; READER's slot must be `self`; ONSET a step 0..24,
    /// SCALE α > 0, default 1; e.g. `1:2:5` or `1:2:0:4`; docs/viewer.md).
    #[arg(long, value_name = "READER:TARGET:ONSET[:SCALE]")]
    pub intervene: Option<String>,
    /// With --intervene: show the equal-norm random control instead of the readout edit.
    #[arg(long, requires = "intervene")]
    pub intervene_control: bool,
    /// The HTML file to write (an existing file is replaced).
    #[arg(long)]
    pub out: PathBuf,
}

/// The flags of `intentions reproduce`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Output folder: runs/SCHEME-SEED/ for every run, report.md, summary.csv, figures/.
    #[arg(long)]
    pub out: PathBuf,
    /// Seeds per scheme (N: seeds S..S+N−1, S of --first-seed).
    #[arg(long, default_value_t = 5)]
    pub seeds: u64,
    /// The first seed S of the grid (1: the seeds of the committed grids; a pilot takes others).
    #[arg(long, default_value_t = 1, value_name = "S")]
    pub first_seed: u64,
    /// Schemes to run.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "vanilla,shuffle,shared,ensemble"
    )]
    pub schemes: Vec<SchemeArg>,
    /// Training episodes per run: the paper's 100 000 (reference §5.2); the reference code's
    /// default is 60 000 (results/paper-60k).
    #[arg(long, default_value_t = TrainConfig::default().episodes)]
    pub episodes: u64,
    /// Episodes of each evaluation, of each of the 9 Sheldon configurations and of the probes.
    #[arg(long, default_value_t = DeployConfig::default().final_eval_episodes)]
    pub eval_episodes: u64,
    /// Runs at a time [default: one per core of --cores]; more runs than cores share them, run k on
    /// core k mod n.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Cores for the runs [default: every online core; with --cell, the cores this process may run
    /// on].
    #[arg(long, value_delimiter = ',')]
    pub cores: Option<Vec<usize>>,
    /// Every run on one core, even when a second core would shorten the grid (by default the
    /// longest runs take two cores and two learner threads when cores would otherwise idle: the
    /// results do not depend on it).
    #[arg(long)]
    pub one_core_per_run: bool,
    /// Without a terminal (a log), a progress line per running run every this many seconds.
    #[arg(long, value_name = "SECONDS", default_value_t = GRID_PROGRESS_EVERY_SECONDS)]
    pub progress_every: f64,
    /// Print the unfinished runs as plain commands (one `intentions reproduce … --cell RUN` each, then
    /// the report's) for any scheduler, and exit.
    #[arg(long, conflicts_with_all = ["slurm", "report_only", "cell"])]
    pub plan: bool,
    /// Write a Slurm job array of the unfinished runs and a dependent job for the report into
    /// OUT/slurm/ (docs/cluster.md); the optional value holds extra sbatch options, e.g.
    /// `--slurm='--partition=cpu --account=lab'` (their --time, --mem or --cpus-per-task replace the
    /// estimates).
    #[arg(
        long,
        value_name = "SBATCH_OPTIONS",
        num_args = 0..=1,
        require_equals = true,
        default_missing_value = "",
        allow_hyphen_values = true,
        conflicts_with_all = ["report_only", "cell"]
    )]
    pub slurm: Option<String>,
    /// With --slurm: submit the scripts (sbatch) instead of only writing them.
    #[arg(long, requires = "slurm")]
    pub submit: bool,
    /// Write the report from the finished runs of OUT and name the missing ones; trains nothing.
    #[arg(long, conflicts_with = "cell")]
    pub report_only: bool,
    /// Train (or resume) and evaluate only this run of the grid, SCHEME-SEED (what a cluster task
    /// does; see --plan).
    #[arg(long, value_name = "SCHEME-SEED")]
    pub cell: Option<crate::reproduce::plan::Cell>,
    /// Shuffle runs: redraw the permutation after every episode reset (the paper's runs) or before
    /// every step (docs/schemes.md, "When the permutation is redrawn"); passed to every shuffle
    /// `train` of the grid, and a grid's existing runs must have been trained with the same value.
    #[arg(long, value_enum, default_value = "episode")]
    pub shuffle_every: EveryArg,
    /// The intention objective's weight for every run of the grid (`train --intention-weight`; 0 =
    /// off); a grid's existing runs must have been trained with the same value.
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "W",
        allow_negative_numbers = true
    )]
    pub intention_weight: f64,
    /// Keep each run's probes.npz (335 MB each at 4000 episodes) instead of deleting it after the readout.
    #[arg(long)]
    pub keep_probes: bool,
    /// How each run is trained: the learner, actor and evaluator processes over iceoryx2 (the system
    /// itself), or in one process (then `intentions evaluate` does the final evaluation).
    #[arg(long, value_enum, default_value = "iceoryx2")]
    pub transport: Transport,
    /// Actor processes per run (iceoryx2).
    #[arg(long, default_value_t = 1)]
    pub actors: usize,
    /// Let the actors run free instead of in lockstep with the learner (lockstep with one actor is
    /// bit-identical to inproc; free-running actors are not reproducible to the bit).
    #[arg(long)]
    pub no_lockstep: bool,
    /// The evaluator's probes and readouts during training, every this many episodes [0 = never].
    #[arg(long, default_value_t = AnalysisConfig::default().probe_every)]
    pub probe_every: u64,
    /// Episodes of each probe set recorded during training.
    #[arg(long, default_value_t = AnalysisConfig::default().probe_episodes)]
    pub probe_episodes: u64,
    /// With `--schemes population`: the seeds of the vanilla runs (OUT/runs/vanilla-S, trained
    /// first unless they exist) whose checkpoints at 1/3, 2/3 and the end are the frozen partners;
    /// population runs take the seeds 1..=--seeds that are not among these.
    #[arg(long, value_delimiter = ',', default_values_t = [6u64, 7, 8, 9, 10])]
    pub population_seeds: Vec<u64>,
    /// With `--schemes population`: agents that learn in every episode.
    #[arg(long, default_value_t = common::config::DEFAULT_POPULATION_LEARNERS)]
    pub population_learners: usize,
    /// A finished grid of the four paper schemes (e.g. results/paper) whose vanilla runs are the
    /// held-out partners of the cross-play and partner-zoo tables (docs/partners.md): with
    /// `--schemes population` the report's; for any other grid, a section comparing it with that
    /// grid's runs of the same schemes (docs/questions.md).
    #[arg(long, value_name = "DIR")]
    pub held_out: Option<PathBuf>,
    /// With --held-out, for a grid without the population scheme: a population grid (e.g.
    /// results/beyond) whose runs the comparison adds.
    #[arg(long, value_name = "DIR", requires = "held_out")]
    pub population_grid: Option<PathBuf>,
    /// Smaller networks, batches and warm-up for a quick trial of the whole pipeline (passed to every
    /// `train`) [default: the paper's 128 hidden units, batch 1024, 25 600 transitions].
    #[command(flatten)]
    pub sizes: SizeArgs,
}

/// Seconds between the progress lines of `reproduce` in a log.
pub const GRID_PROGRESS_EVERY_SECONDS: f64 = 300.0;

/// Network and batch sizes of `train`, also settable for a whole `reproduce` grid.
#[derive(Debug, Clone, Args)]
pub struct SizeArgs {
    /// Transitions stored before the first update [default: 25600 = batch × episode length].
    #[arg(long)]
    pub min_replay: Option<usize>,
    /// Update batch size [default: 1024].
    #[arg(long)]
    pub batch_size: Option<usize>,
    /// Hidden units of every network [default: 128].
    #[arg(long)]
    pub hidden: Option<usize>,
}

impl SizeArgs {
    /// The flags again, for a child `intentions train`.
    pub fn to_args(&self) -> Vec<String> {
        let mut out = Vec::new();
        let mut push = |flag: &str, v: Option<usize>| {
            if let Some(v) = v {
                out.push(flag.to_string());
                out.push(v.to_string());
            }
        };
        push("--min-replay", self.min_replay);
        push("--batch-size", self.batch_size);
        push("--hidden", self.hidden);
        out
    }
}

/// `intentions bench TARGET`: what to measure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BenchTarget {
    /// Environment steps per second, policy excluded.
    Env,
    /// One MADDPG update round (3 agents, batch 1024, 128 units).
    Update,
    /// The f32 products at the shapes of bench/reference/sgemm_rate.py (the SGEMM floor's shapes).
    Gemm,
    /// The core's fused-multiply-add peak: independent fma chains in registers, no memory (the
    /// ceiling of any product).
    Peak,
    /// Env and update.
    All,
}

/// `intentions bench --isa`: a path of `nn::kernel::Isa`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum IsaArg {
    /// matrixmultiply's AVX-512 kernel (`avx512f`).
    Avx512,
    /// The kernel module's own AVX-512 tiles (`avx512f`).
    Avx512Tiles,
    /// The kernel module's AVX2 + FMA tiles.
    Avx2,
    /// One lane, `f32::mul_add`.
    Scalar,
}

impl From<IsaArg> for nn::kernel::Isa {
    fn from(arg: IsaArg) -> Self {
        use nn::kernel::Isa;
        match arg {
            IsaArg::Avx512 => Isa::Avx512,
            IsaArg::Avx512Tiles => Isa::Avx512Tiles,
            IsaArg::Avx2 => Isa::Avx2,
            IsaArg::Scalar => Isa::Scalar,
        }
    }
}

/// The flags of `intentions bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// What to measure.
    #[arg(value_enum, default_value = "all")]
    pub target: BenchTarget,
    /// The scheme whose update round is measured (its defaults: ensemble = 9 trainer updates).
    #[arg(long, value_enum, default_value = "vanilla")]
    pub scheme: SchemeArg,
    /// Repetitions; the median is reported.
    #[arg(long, default_value_t = 7)]
    pub repeats: usize,
    /// Threads of the update round's passes and products (unpinned: restrict them with taskset).
    #[arg(long, default_value_t = 1)]
    pub learner_threads: usize,
    /// The path of the products, to time each: avx512 (matrixmultiply's AVX-512 kernel),
    /// avx512-tiles, avx2 or scalar; default the widest the CPU has. Every path gives the same
    /// bits.
    #[arg(long, value_enum)]
    pub isa: Option<IsaArg>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}
