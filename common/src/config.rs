//! The typed configuration of a run, written first to `RUN_DIR/config.toml` and read by every component.
//! Every field has the paper's value as its default (reference §2.1).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{CommonError, io_error};
use mpe::{EPISODE_LEN, EnvConfig};

/// Version of the run configuration format; bumped when a field changes meaning.
pub const CONFIG_FORMAT: u32 = 1;

/// How trainers are assigned to agents (reference §3.1–3.4; docs/schemes.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Scheme {
    /// Three independent MADDPG trainers, trainer i always on agent i (§3.1).
    #[default]
    Vanilla,
    /// The trainers (actor, critic, replay) are permuted over the env-agent slots (§3.2).
    Shuffle,
    /// One actor, one critic and one set of targets for every agent (§3.3).
    Shared,
    /// K sub-policies per agent, one drawn to act per episode, one joint buffer (§3.4).
    Ensemble,
    /// Fictitious Co-Play (Strouse et al. 2021): learning agents trained as a best response to a
    /// frozen population of partners drawn per episode ([`PopulationConfig`], docs/partners.md).
    Population,
}

impl Scheme {
    /// The scheme's name in configs and on the command line (`vanilla`, `shuffle`, `shared`, `ensemble`).
    pub fn name(&self) -> &'static str {
        match self {
            Scheme::Vanilla => "vanilla",
            Scheme::Shuffle => "shuffle",
            Scheme::Shared => "shared",
            Scheme::Ensemble => "ensemble",
            Scheme::Population => "population",
        }
    }

    /// The scheme called `name` ([`Scheme::name`]).
    pub fn named(name: &str) -> Option<Scheme> {
        Scheme::ALL.into_iter().find(|s| s.name() == name)
    }

    /// Every scheme, in the reports' order (the paper's four, then the population).
    pub const ALL: [Scheme; 5] = [
        Scheme::Vanilla,
        Scheme::Shuffle,
        Scheme::Shared,
        Scheme::Ensemble,
        Scheme::Population,
    ];

    /// The paper's four schemes, in its order.
    pub const PAPER: [Scheme; 4] = [
        Scheme::Vanilla,
        Scheme::Shuffle,
        Scheme::Shared,
        Scheme::Ensemble,
    ];
}

/// The scheme's [`Scheme::name`].
impl std::fmt::Display for Scheme {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.name())
    }
}

/// When a scheme redraws who acts in each slot (shuffle permutation, ensemble members).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SwitchEvery {
    /// After every episode reset (the paper's runs).
    #[default]
    Episode,
    /// Before every step (the reference's `timestep` variants).
    Step,
}

impl SwitchEvery {
    /// Its name in config files and on command lines: `episode`, `step`.
    pub fn name(self) -> &'static str {
        match self {
            SwitchEvery::Episode => "episode",
            SwitchEvery::Step => "step",
        }
    }
}

/// Which buffers fill the critic slots of a shuffle update.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ShuffleOrdering {
    /// As the reference (§3.2): slot j holds the data and target actor of T_σ(j), σ = the permutation at
    /// update time, so trainer k's own slot k holds T_σ(k)'s data.
    #[default]
    Published,
    /// Slot j always holds trainer j's own buffer and target actor (the per-trainer view, no mixing).
    Clean,
}

/// How the shared networks are trained (§3.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SharedUpdates {
    /// `coop_navi_shared_once` (the paper's bar plot): one update per round, from agent 0's view.
    #[default]
    Once,
    /// The earlier variant: each agent updates the shared networks in turn, each with its own Adam state.
    All,
}

/// The options of the training schemes; each applies to one scheme and is ignored by the others.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SchemeOptions {
    /// Shuffle: when the permutation is redrawn.
    pub shuffle_every: SwitchEvery,
    /// Shuffle: the update's slot ordering.
    pub shuffle_ordering: ShuffleOrdering,
    /// Shared: one update per round, or one per agent.
    pub shared_updates: SharedUpdates,
    /// Ensemble: when the members are redrawn.
    pub ensemble_every: SwitchEvery,
    /// Ensemble: sub-policies per agent (K).
    pub ensemble_size: usize,
}

impl Default for SchemeOptions {
    fn default() -> Self {
        Self {
            shuffle_every: SwitchEvery::Episode,
            shuffle_ordering: ShuffleOrdering::Published,
            shared_updates: SharedUpdates::Once,
            ensemble_every: SwitchEvery::Episode,
            ensemble_size: 3,
        }
    }
}

/// Learning agents of a population run unless asked otherwise: one learner, n − 1 partners (FCP's).
pub const DEFAULT_POPULATION_LEARNERS: usize = 1;

/// The frozen partners of the population scheme and how many agents learn (docs/partners.md).
///
/// Each entry is one checkpoint of another run (FCP's population: independently trained runs and
/// their past checkpoints). Every episode one entry is drawn uniformly, the learning agents take
/// uniformly drawn slots, and each other slot j is filled by the entry's agent j, the one that
/// acted in slot j when that run was evaluated (acting deterministically, frozen).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PopulationConfig {
    /// Agents that learn in every episode (1: one learner and n − 1 partners; at most n − 1).
    pub learners: usize,
    /// The partner checkpoints, in the order their entry ids count.
    pub members: Vec<PopulationMember>,
}

/// One frozen checkpoint of the population.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PopulationMember {
    /// The checkpoint file, relative to the run directory (runs made before stored it absolute).
    pub checkpoint: std::path::PathBuf,
    /// The FNV-1a hash of its payload (the checkpoint header's checksum): a file replaced since the
    /// run started is refused.
    pub fingerprint: u64,
}

/// The auxiliary intention objective (docs/schemes.md, "The intention objective"): a linear head on
/// each trainer's first hidden layer predicts every other agent's final landmark, trained with the
/// actor. Absent (the default) it does not exist: no head, no labels, the runs of before.
///
/// ```text
/// ℓ_j = W_j h₁ + b_j            for every other agent j (env order, self excluded), L logits each
/// L_I = w · mean_{(b, j) labelled} −log softmax(ℓ_j)[y_j]     y_j: the landmark j covers at the end
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntentionConfig {
    /// The weight w of L_I in the actor's loss (positive).
    pub weight: f64,
}

/// Most ensemble members per agent (member ids are stored as u8 in probes.npz).
pub const MAX_ENSEMBLE_SIZE: usize = 16;

/// Most partner checkpoints of a population.
pub const MAX_POPULATION: usize = 256;

/// Most agents a run can have (the one bound every fixed-size table of the code uses).
pub const MAX_AGENTS: usize = 16;

/// Most landmarks a run can have (the readout's classes: `analysis::softmax_minibatch::MAX_OUTPUTS` holds them).
pub const MAX_LANDMARKS: usize = 16;

/// MADDPG hyperparameters (reference §2.1, the intentions fork's defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaddpgConfig {
    /// Hidden units of every actor and critic.
    pub hidden: usize,
    /// Adam learning rate of actors and critics.
    pub lr: f64,
    /// Discount.
    pub gamma: f64,
    /// Polyak rate: θ' ← (1 − τ)θ' + τθ after every update.
    pub tau: f64,
    /// Transitions per update batch, sampled with replacement.
    pub batch_size: usize,
    /// Replay capacity per agent.
    pub replay_capacity: usize,
    /// Transitions stored before the first update (batch × episode length in the reference).
    pub min_replay: usize,
    /// An update round every this many environment steps.
    pub update_every: u64,
    /// Per-tensor gradient L2-norm clip.
    pub grad_clip: f64,
    /// Weight of the actor regulariser mean(logits²).
    pub actor_reg: f64,
}

impl Default for MaddpgConfig {
    fn default() -> Self {
        Self {
            hidden: 128,
            lr: 1e-2,
            gamma: 0.95,
            tau: 0.01,
            batch_size: 1024,
            replay_capacity: 1_000_000,
            min_replay: 1024 * EPISODE_LEN,
            update_every: 100,
            grad_clip: 0.5,
            actor_reg: 1e-3,
        }
    }
}

/// Training episodes of the paper's runs: "We train the agents for 100,000 episodes, when approximately
/// the convergence happens" (reference §5.2). The reference code's own default is 60 000.
pub const PAPER_EPISODES: u64 = 100_000;

/// What to train and for how long.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// How trainers are assigned to agents [default: vanilla].
    pub scheme: Scheme,
    /// Every random stream of the run is derived from this seed.
    pub seed: u64,
    /// Training episodes.
    pub episodes: u64,
    /// Steps per episode.
    pub episode_len: usize,
    /// A checkpoint every this many episodes (and one at the end).
    pub save_every: u64,
    /// A metrics.csv row every this many episodes.
    pub metrics_every: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            scheme: Scheme::Vanilla,
            seed: 1,
            episodes: PAPER_EPISODES,
            episode_len: EPISODE_LEN,
            save_every: 1000,
            metrics_every: 1000,
        }
    }
}

/// How actors and the learner are connected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum TransportKind {
    /// Separate actor, learner and evaluator processes over iceoryx2 shared memory.
    #[default]
    Iceoryx2,
    /// Actor and learner in one process, stepped serially.
    Inproc,
}

/// How a run is deployed: everything that does not change what is computed in lockstep mode, and is
/// therefore kept out of the checkpoint. Fields added later read as their defaults from older files.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DeployConfig {
    /// How the processes are connected [default: iceoryx2].
    pub transport: TransportKind,
    /// Actor processes.
    pub actors: usize,
    /// Actors wait for each new weight version (with one actor: the serial loop, bit for bit).
    pub lockstep: bool,
    /// CPU cores the processes are pinned to (`--cores 0,1`); empty = no pinning.
    pub cores: Vec<usize>,
    /// Threads the learner splits each update's passes and products over, pinned to the first
    /// `learner_threads` of `cores` (the results do not depend on it) [1: one core per run].
    #[serde(default = "default_learner_threads")]
    pub learner_threads: usize,
    /// Environment steps an actor may run ahead of what the learner has consumed from it
    /// [0 = one update period or one episode, whichever is longer].
    pub max_ahead: u64,
    /// Episodes per periodic evaluation by the evaluator process.
    pub eval_episodes: u64,
    /// Training episodes between periodic evaluations.
    pub eval_every: u64,
    /// Episodes of the final evaluation.
    pub final_eval_episodes: u64,
    /// Save the replay buffer with each checkpoint, so that a resumed run continues with it.
    pub checkpoint_replay: bool,
    /// Iceoryx2 domain of the run (unique per run; children find each other through it).
    pub run_id: String,
    /// What the evaluator process records during and after training.
    pub analysis: AnalysisConfig,
}

/// What the evaluator process records besides its periodic evaluations: intention probes and readouts
/// during training, and the paper's whole evaluation of the final checkpoint (architecture.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AnalysisConfig {
    /// After training: the Sheldon grid (9 configurations × `final_eval_episodes`) into eval-final.json.
    pub final_sheldon: bool,
    /// After training: probes.npz of `final_eval_episodes` episodes, all readouts into readout.npz, figures.
    pub final_probes: bool,
    /// During training: probes and readouts every this many episodes into readout.csv [0 = never],
    /// from the first checkpoint at or past each mark.
    pub probe_every: u64,
    /// Episodes of each probe set recorded during training.
    pub probe_episodes: u64,
    /// The readouts during training are fitted at t = 0, k, 2k, … and the last step (k = this).
    pub probe_step_stride: usize,
}

impl Default for AnalysisConfig {
    fn default() -> Self {
        Self {
            final_sheldon: true,
            final_probes: true,
            probe_every: 10_000,
            probe_episodes: 1000,
            probe_step_stride: 12,
        }
    }
}

/// The most threads a learner may split its products over.
pub const MAX_LEARNER_THREADS: usize = 64;

/// Most actor processes a run can have (the iceoryx2 services are sized for it).
pub const MAX_ACTORS: usize = 16;

fn default_learner_threads() -> usize {
    1
}

impl Default for DeployConfig {
    fn default() -> Self {
        Self {
            transport: TransportKind::Iceoryx2,
            actors: 2,
            lockstep: false,
            cores: vec![0, 1],
            learner_threads: default_learner_threads(),
            max_ahead: 0,
            eval_episodes: 400,
            eval_every: 1000,
            final_eval_episodes: 4000,
            checkpoint_replay: false,
            run_id: String::new(),
            analysis: AnalysisConfig::default(),
        }
    }
}

impl DeployConfig {
    /// The run-ahead window of an actor, in environment steps.
    pub fn max_ahead_steps(&self, run: &RunConfig) -> u64 {
        if self.max_ahead > 0 {
            self.max_ahead
        } else {
            run.maddpg.update_every.max(run.train.episode_len as u64)
        }
    }
}

/// `config.toml`: the run (what is computed, stored in every checkpoint) and its deployment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfigFile {
    /// What is computed: stored in every checkpoint.
    pub run: RunConfig,
    /// How it is deployed: processes, cores, evaluation and analysis.
    pub deploy: DeployConfig,
}

impl ConfigFile {
    /// Checks the deployment's values (actor and thread counts, evaluation sizes, the run id's characters)
    /// and the run's ([`RunConfig::validate`]); the first bad one is a [`CommonError::InvalidConfig`]
    /// that names its field.
    pub fn validate(&self) -> Result<(), CommonError> {
        self.run.validate()?;
        let d = &self.deploy;
        let invalid = |field: &str, problem: &str| {
            Err(CommonError::InvalidConfig(format!("{field}: {problem}")))
        };
        if d.actors == 0 || d.actors > MAX_ACTORS {
            return invalid(
                "deploy.actors",
                &format!("must be between 1 and {}", MAX_ACTORS),
            );
        }
        if d.learner_threads == 0 || d.learner_threads > MAX_LEARNER_THREADS {
            return invalid(
                "deploy.learner_threads",
                &format!("must be between 1 and {MAX_LEARNER_THREADS}"),
            );
        }
        if d.transport == TransportKind::Inproc && d.actors != 1 {
            return invalid(
                "deploy.actors",
                "the inproc transport runs exactly one actor",
            );
        }
        if d.eval_episodes == 0 || d.eval_every == 0 || d.final_eval_episodes == 0 {
            return invalid("deploy.eval_*", "must be positive");
        }
        let a = &d.analysis;
        if a.probe_every > 0 && (a.probe_episodes < 2 || a.probe_step_stride == 0) {
            return invalid(
                "deploy.analysis",
                "probe_episodes must be at least 2 and probe_step_stride positive",
            );
        }
        if !d
            .run_id
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
            || d.run_id.len() > 64
        {
            return invalid("deploy.run_id", "letters, digits, - and _ only, at most 64");
        }
        Ok(())
    }

    /// Reads and validates `config.toml`.
    pub fn load(path: &Path) -> Result<Self, CommonError> {
        let text = std::fs::read_to_string(path).map_err(|e| io_error(path, e))?;
        let config: ConfigFile = toml::from_str(&text).map_err(|e| CommonError::BadFile {
            path: path.to_owned(),
            problem: e.to_string(),
        })?;
        config.validate().map_err(|e| CommonError::BadFile {
            path: path.to_owned(),
            problem: e.to_string(),
        })?;
        Ok(config)
    }

    /// Writes `config.toml` atomically.
    pub fn save(&self, path: &Path) -> Result<(), CommonError> {
        let text = toml::to_string_pretty(self).expect("a config always serialises");
        crate::fsutil::write_atomic(path, text.as_bytes())
    }
}

/// Everything that defines a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Version of the config format; must be [`CONFIG_FORMAT`].
    pub format: u32,
    /// The environment (reference §1).
    pub env: EnvConfig,
    /// MADDPG's hyperparameters (reference §2.1).
    pub maddpg: MaddpgConfig,
    /// The scheme, the seed and the budgets.
    pub train: TrainConfig,
    /// Options of `train.scheme` (absent in configs written before the schemes: the defaults).
    #[serde(default)]
    pub scheme_options: SchemeOptions,
    /// The population scheme's partners (absent for every other scheme).
    #[serde(default)]
    pub population: Option<PopulationConfig>,
    /// The auxiliary intention objective, if on. Skipped when absent, so a run without it encodes
    /// exactly as before it existed (config.toml and format-4 checkpoints alike).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intention: Option<IntentionConfig>,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            format: CONFIG_FORMAT,
            env: EnvConfig::default(),
            maddpg: MaddpgConfig::default(),
            train: TrainConfig::default(),
            scheme_options: SchemeOptions::default(),
            population: None,
            intention: None,
        }
    }
}

impl RunConfig {
    /// Checks the values that no type can: a run that would fail later fails here, before anything starts.
    pub fn validate(&self) -> Result<(), CommonError> {
        if self.format != CONFIG_FORMAT {
            return invalid(
                "format",
                &format!("is {}, this build reads {CONFIG_FORMAT}", self.format),
            );
        }
        validate_env(&self.env)?;
        validate_maddpg(&self.maddpg)?;
        validate_train(&self.train)?;
        validate_scheme_options(&self.scheme_options)?;
        validate_population(self.population.as_ref(), self.train.scheme, &self.env)?;
        validate_intention(self.intention.as_ref(), &self.env)
    }
}

/// Checks the intention objective's weight, and that there are others to predict.
fn validate_intention(
    intention: Option<&IntentionConfig>,
    env: &EnvConfig,
) -> Result<(), CommonError> {
    let Some(intention) = intention else {
        return Ok(());
    };
    if !(intention.weight > 0.0 && intention.weight.is_finite()) {
        return invalid(
            "intention.weight",
            "must be a positive number (leave the objective out to turn it off)",
        );
    }
    if env.n_agents < 2 {
        return invalid(
            "intention",
            "needs at least two agents (there are no others to predict)",
        );
    }
    Ok(())
}

/// The [`CommonError::InvalidConfig`] that names `field` and its `problem`.
fn invalid(field: &str, problem: &str) -> Result<(), CommonError> {
    Err(CommonError::InvalidConfig(format!("{field}: {problem}")))
}

/// Checks `env`'s agent and landmark counts.
fn validate_env(env: &EnvConfig) -> Result<(), CommonError> {
    if env.n_agents == 0 || env.n_agents > MAX_AGENTS {
        return invalid(
            "env.n_agents",
            &format!("must be between 1 and {MAX_AGENTS}"),
        );
    }
    if env.n_landmarks == 0 || env.n_landmarks > MAX_LANDMARKS {
        return invalid(
            "env.n_landmarks",
            &format!("must be between 1 and {MAX_LANDMARKS}"),
        );
    }
    Ok(())
}

/// Checks MADDPG's sizes and rates.
fn validate_maddpg(m: &MaddpgConfig) -> Result<(), CommonError> {
    if m.hidden == 0 {
        return invalid("maddpg.hidden", "must be positive");
    }
    if m.batch_size == 0 {
        return invalid("maddpg.batch_size", "must be positive");
    }
    if m.replay_capacity < m.batch_size {
        return invalid("maddpg.replay_capacity", "must hold at least one batch");
    }
    if m.update_every == 0 {
        return invalid("maddpg.update_every", "must be positive");
    }
    if !(m.lr > 0.0 && m.lr.is_finite()) {
        return invalid("maddpg.lr", "must be a positive number");
    }
    if !(0.0..=1.0).contains(&m.gamma) {
        return invalid("maddpg.gamma", "must be in [0, 1]");
    }
    if !(0.0..=1.0).contains(&m.tau) {
        return invalid("maddpg.tau", "must be in [0, 1]");
    }
    if m.grad_clip.is_nan() || m.grad_clip <= 0.0 {
        return invalid("maddpg.grad_clip", "must be positive");
    }
    Ok(())
}

/// Checks the training budgets and intervals.
fn validate_train(t: &TrainConfig) -> Result<(), CommonError> {
    if t.episodes == 0 {
        return invalid("train.episodes", "must be positive");
    }
    if t.episode_len == 0 {
        return invalid("train.episode_len", "must be positive");
    }
    if t.save_every == 0 || t.metrics_every == 0 {
        return invalid("train.save_every / train.metrics_every", "must be positive");
    }
    Ok(())
}

/// Checks the ensemble size of the scheme options.
fn validate_scheme_options(options: &SchemeOptions) -> Result<(), CommonError> {
    let k = options.ensemble_size;
    if k == 0 || k > MAX_ENSEMBLE_SIZE {
        return invalid(
            "scheme_options.ensemble_size",
            &format!("must be between 1 and {MAX_ENSEMBLE_SIZE}"),
        );
    }
    Ok(())
}

/// Checks that `population` is given exactly for the population `scheme`, and its member and
/// learner counts (the learners leave at least one of `env`'s agents to the partners).
fn validate_population(
    population: Option<&PopulationConfig>,
    scheme: Scheme,
    env: &EnvConfig,
) -> Result<(), CommonError> {
    match (population, scheme) {
        (None, Scheme::Population) => {
            return invalid("population", "the population scheme needs its partners");
        }
        (Some(_), s) if s != Scheme::Population => {
            return invalid("population", "partners are only for the population scheme");
        }
        (Some(p), _) => {
            if p.members.is_empty() {
                return invalid("population.members", "at least one partner checkpoint");
            }
            if p.members.len() > MAX_POPULATION {
                return invalid(
                    "population.members",
                    &format!("at most {MAX_POPULATION} checkpoints"),
                );
            }
            if p.learners == 0 || p.learners >= env.n_agents {
                return invalid(
                    "population.learners",
                    &format!("must be between 1 and {}", env.n_agents - 1),
                );
            }
        }
        (None, _) => {}
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_config_is_valid_and_survives_a_toml_round_trip() {
        let config = RunConfig::default();
        config.validate().unwrap();
        let text = toml::to_string_pretty(&config).unwrap();
        let back: RunConfig = toml::from_str(&text).unwrap();
        assert_eq!(config, back);
        let file = ConfigFile {
            run: config,
            deploy: DeployConfig {
                run_id: "abc-1".into(),
                ..DeployConfig::default()
            },
        };
        file.validate().unwrap();
        let back: ConfigFile = toml::from_str(&toml::to_string_pretty(&file).unwrap()).unwrap();
        assert_eq!(file, back);
    }

    #[test]
    fn a_config_written_before_the_schemes_reads_as_vanilla_with_default_options() {
        let mut text = toml::to_string_pretty(&RunConfig::default()).unwrap();
        let start = text.find("[scheme_options]").unwrap();
        text.truncate(start);
        let back: RunConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, RunConfig::default());
    }

    #[test]
    fn an_ensemble_of_zero_members_is_refused() {
        let mut config = RunConfig::default();
        config.train.scheme = Scheme::Ensemble;
        config.scheme_options.ensemble_size = 0;
        assert!(
            config
                .validate()
                .unwrap_err()
                .to_string()
                .contains("ensemble_size")
        );
    }

    #[test]
    fn a_bad_value_is_named() {
        let mut config = RunConfig::default();
        config.maddpg.batch_size = 0;
        assert!(
            config
                .validate()
                .unwrap_err()
                .to_string()
                .contains("maddpg.batch_size")
        );
    }
}
