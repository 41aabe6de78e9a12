//! The checkpoint format: the learner's whole state, exactly what is needed to evaluate or resume.
//!
//! File layout: the 8-byte magic `INTCKPT\0`, the format version (u32, little endian), the payload
//! length (u64 LE), an FNV-1a 64 hash of the payload (u64 LE), then the payload: the serde
//! [`Checkpoint`] encoded with bincode 2 (standard config). A foreign, truncated or corrupt file is
//! refused with an error that names it. Files are written atomically (temporary file, then rename).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::RunConfig;
use crate::error::{CommonError, io_error};
use crate::seating::Seating;
use mpe::EnvConfig;
use nn::adam::{Adam, AdamConfig};
use nn::linear_head::{LinearHead, LinearHeadShape};
use nn::{Mlp, MlpShape};
use rng::ProjectRng;

/// The first 8 bytes of every checkpoint file.
pub const CHECKPOINT_MAGIC: &[u8; 8] = b"INTCKPT\0";
/// Version of the checkpoint payload; bumped whenever a stored struct changes.
/// 2: the training schemes (scheme options in the config, every trainer, the scheme streams).
/// 3: exact resume (each rollout's environment stream at its episode start, and whether it stopped
/// there). 4: the population scheme's partners in the config. 5: the intention objective (its
/// config and every trainer's head), written only by runs that have it: a run without it still
/// writes format 4, byte for byte. Formats 2 to 4 are still read (see [`format2`], [`format3`],
/// [`format4`]).
pub const CHECKPOINT_FORMAT: u32 = 5;
const HEADER_LEN: usize = 8 + 4 + 8 + 8;

/// One trainer: online and target networks and the two optimisers. A checkpoint holds every trainer
/// of the scheme, in the learner's order (`common::seating::n_trainers`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgentState {
    /// The online actor (policy), observation → 5 action logits.
    pub actor: Mlp,
    /// The online critic, all observations and actions → Q.
    pub critic: Mlp,
    /// The target actor, Polyak-averaged from `actor` (reference §2.6).
    pub target_actor: Mlp,
    /// The target critic, Polyak-averaged from `critic`.
    pub target_critic: Mlp,
    /// Adam state of the actor's parameters.
    pub actor_opt: Adam,
    /// Adam state of the critic's parameters.
    pub critic_opt: Adam,
    /// The intention head and its optimiser, when the run has the objective (`RunConfig::intention`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intention: Option<IntentionHead>,
}

/// One trainer's intention head (`nn::linear_head`): from the actor's h₁ to the logits of every
/// other agent's final landmark (n − 1 groups of L), with its own Adam state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IntentionHead {
    /// The linear head.
    pub head: LinearHead,
    /// Adam state of its parameters.
    pub opt: Adam,
}

impl IntentionHead {
    /// The head's shape for `env` and `hidden` units: n − 1 groups of L landmarks.
    pub fn shape(env: &EnvConfig, hidden: usize) -> LinearHeadShape {
        LinearHeadShape {
            input: hidden,
            groups: env.n_agents - 1,
            classes: env.n_landmarks,
        }
    }

    /// A zero head with zeroed Adam moments.
    pub fn new(shape: LinearHeadShape, adam: AdamConfig) -> Self {
        Self {
            head: LinearHead::zeros(shape),
            opt: Adam::new(adam, shape.n_params()),
        }
    }
}

/// Why a path given for a run or a checkpoint ([`Checkpoint::file_of`]) names no checkpoint.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointPathError {
    /// A run directory without any finished checkpoint.
    #[error("{run_dir}: no checkpoint in {run_dir}/checkpoints")]
    NoCheckpoint {
        /// The run directory.
        run_dir: PathBuf,
    },
    /// Neither a run directory nor a file.
    #[error("{path}: no such checkpoint file or run directory")]
    NoSuchPath {
        /// The path as given.
        path: PathBuf,
    },
    /// Its checkpoints could not be listed.
    #[error(transparent)]
    Unlistable(#[from] CommonError),
}

/// Counters of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Progress {
    /// Completed training episodes.
    pub episodes: u64,
    /// Environment steps taken.
    pub steps: u64,
    /// Update rounds done (one round updates every trainer once).
    pub update_rounds: u64,
}

/// Bytes reserved for the serialised rollout random streams of one actor ([`RolloutRngs::to_bytes`],
/// carried by every transition batch).
pub const RNG_STATE_BYTES: usize = 128;

/// The random streams of one rollout (one actor).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RolloutRngs {
    /// Environment resets.
    pub environment: ProjectRng,
    /// Gumbel noise of the actions.
    pub exploration: ProjectRng,
    /// The scheme's draws: shuffle permutations, ensemble members (`common::seating`).
    pub scheme: ProjectRng,
    /// The environment stream just before the reset that began the current episode (`environment`
    /// is the one after it). A rollout resumed at an episode start resets from this one, so it plays
    /// the very episode the uninterrupted run would have played.
    pub episode_start_environment: ProjectRng,
}

impl RolloutRngs {
    /// The streams of actor `actor` in its `generation`-th life (0 = first start; a respawned actor
    /// gets a fresh stream rather than repeating its predecessor's draws).
    pub fn derive(seed: u64, actor: u64, generation: u64) -> Self {
        let index = actor + (generation << 32);
        let environment = rng::stream(seed, rng::Stream::Environment, index);
        Self {
            episode_start_environment: environment.clone(),
            environment,
            exploration: rng::stream(seed, rng::Stream::Exploration, index),
            scheme: rng::stream(seed, rng::Stream::Scheme, index),
        }
    }

    /// Fixed-width encoding, for the transition header: four PCG states of 32 bytes fill its 128.
    pub fn to_bytes(&self) -> [u8; RNG_STATE_BYTES] {
        let mut out = [0u8; RNG_STATE_BYTES];
        let config = bincode::config::standard().with_fixed_int_encoding();
        bincode::serde::encode_into_slice(self, &mut out, config)
            .expect("four PCG states fit in the header");
        out
    }

    /// Decodes [`Self::to_bytes`]; `None` when the bytes are not such an encoding.
    pub fn from_bytes(bytes: &[u8; RNG_STATE_BYTES]) -> Option<Self> {
        let config = bincode::config::standard().with_fixed_int_encoding();
        bincode::serde::decode_from_slice(bytes, config)
            .ok()
            .map(|(r, _)| r)
    }
}

/// Every random stream of a training run, in its current state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainRngs {
    /// Replay index sampling in the learner.
    pub replay: ProjectRng,
    /// Gumbel noise inside the updates.
    pub update_noise: ProjectRng,
    /// The ensemble update's target-member picks.
    pub target_members: ProjectRng,
    /// Each actor's rollout streams as last reported (index = actor id).
    pub rollouts: Vec<RolloutRngs>,
    /// Each actor's seating for its next step, from its last record (index = actor id), so that a
    /// resumed rollout continues with the permutation or members the reference would hold.
    pub seatings: Vec<Seating>,
    /// Whether each actor's last batch ended at an episode boundary (index = actor id): its rollout
    /// then resumes exactly, from `episode_start_environment`; otherwise the interrupted episode is
    /// dropped and a fresh one starts from `environment`.
    pub episode_starts: Vec<bool>,
}

/// What a resumed rollout continues from: one actor's part of a checkpoint.
#[derive(Debug, Clone, PartialEq)]
pub struct SavedRollout {
    /// The actor's random streams at the end of its last reported batch.
    pub rngs: RolloutRngs,
    /// The seating for the rollout's next step.
    pub seating: Seating,
    /// The rollout stopped at an episode boundary (see [`TrainRngs::episode_starts`]).
    pub at_episode_start: bool,
}

impl TrainRngs {
    /// Actor `actor`'s saved rollout, if it had reported one.
    pub fn saved_rollout(&self, actor: usize) -> Option<SavedRollout> {
        Some(SavedRollout {
            rngs: self.rollouts.get(actor)?.clone(),
            seating: self.seatings.get(actor)?.clone(),
            at_episode_start: self.episode_starts.get(actor).copied().unwrap_or(false),
        })
    }
}

/// A checkpoint: the run configuration and the learner's whole state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The configuration the run trains with (its algorithm part, not the deployment).
    pub config: RunConfig,
    /// Counters at the moment of the checkpoint.
    pub progress: Progress,
    /// Every trainer of the scheme, in the learner's order (`common::seating::n_trainers`).
    pub agents: Vec<AgentState>,
    /// Every random stream of the run.
    pub rngs: TrainRngs,
}

fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

fn bad(path: &Path, problem: impl Into<String>) -> CommonError {
    CommonError::BadFile {
        path: path.to_owned(),
        problem: problem.into(),
    }
}

/// The whole payload as one `T` (bincode 2, standard config), no bytes left over.
fn decode<T: serde::de::DeserializeOwned>(payload: &[u8], path: &Path) -> Result<T, CommonError> {
    let (value, used): (T, usize) =
        bincode::serde::decode_from_slice(payload, bincode::config::standard())
            .map_err(|e| bad(path, format!("corrupt payload: {e}")))?;
    if used != payload.len() {
        return Err(bad(path, "corrupt payload: trailing bytes"));
    }
    Ok(value)
}

/// The payload of format 2, read so that older runs still evaluate and resume (as they resumed
/// then: a fresh episode from the environment stream, the replay refilled).
mod format2 {
    use serde::Deserialize;

    use super::Progress;
    use super::format3::RunConfig;
    use super::format4::AgentState;
    use crate::seating::Seating;
    use rng::ProjectRng;

    pub const FORMAT: u32 = 2;

    #[derive(Debug, Deserialize)]
    pub struct RolloutRngs {
        environment: ProjectRng,
        exploration: ProjectRng,
        scheme: ProjectRng,
    }

    #[derive(Debug, Deserialize)]
    pub struct TrainRngs {
        replay: ProjectRng,
        update_noise: ProjectRng,
        target_members: ProjectRng,
        rollouts: Vec<RolloutRngs>,
        seatings: Vec<Seating>,
    }

    #[derive(Debug, Deserialize)]
    pub struct Checkpoint {
        config: RunConfig,
        progress: Progress,
        agents: Vec<AgentState>,
        rngs: TrainRngs,
    }

    impl From<Checkpoint> for super::Checkpoint {
        fn from(c: Checkpoint) -> Self {
            let rollouts: Vec<super::RolloutRngs> = c
                .rngs
                .rollouts
                .into_iter()
                .map(|r| super::RolloutRngs {
                    episode_start_environment: r.environment.clone(),
                    environment: r.environment,
                    exploration: r.exploration,
                    scheme: r.scheme,
                })
                .collect();
            Self {
                config: c.config.into(),
                progress: c.progress,
                agents: c.agents.into_iter().map(Into::into).collect(),
                rngs: super::TrainRngs {
                    replay: c.rngs.replay,
                    update_noise: c.rngs.update_noise,
                    target_members: c.rngs.target_members,
                    episode_starts: vec![false; rollouts.len()],
                    rollouts,
                    seatings: c.rngs.seatings,
                },
            }
        }
    }
}

/// The payload of format 3: the run configuration had no population yet (the rest as format 4).
mod format3 {
    use serde::Deserialize;

    use crate::config::{MaddpgConfig, SchemeOptions, TrainConfig};
    use mpe::EnvConfig;

    pub const FORMAT: u32 = 3;

    /// `config::RunConfig` before the population field.
    #[derive(Debug, Deserialize)]
    pub struct RunConfig {
        format: u32,
        env: EnvConfig,
        maddpg: MaddpgConfig,
        train: TrainConfig,
        scheme_options: SchemeOptions,
    }

    impl From<RunConfig> for crate::config::RunConfig {
        fn from(c: RunConfig) -> Self {
            super::format4::RunConfig {
                format: c.format,
                env: c.env,
                maddpg: c.maddpg,
                train: c.train,
                scheme_options: c.scheme_options,
                population: None,
            }
            .into()
        }
    }

    pub type Checkpoint = super::format4::Checkpoint<RunConfig>;
}

/// The payload of format 4: no intention objective (and what runs without it still write).
mod format4 {
    use serde::Deserialize;

    use super::{Progress, TrainRngs};
    use crate::config::{MaddpgConfig, PopulationConfig, SchemeOptions, TrainConfig};
    use mpe::EnvConfig;
    use nn::Mlp;
    use nn::adam::Adam;

    pub const FORMAT: u32 = 4;

    /// `config::RunConfig` before the intention field.
    #[derive(Debug, Deserialize)]
    pub struct RunConfig {
        pub(super) format: u32,
        pub(super) env: EnvConfig,
        pub(super) maddpg: MaddpgConfig,
        pub(super) train: TrainConfig,
        pub(super) scheme_options: SchemeOptions,
        pub(super) population: Option<PopulationConfig>,
    }

    impl From<RunConfig> for crate::config::RunConfig {
        fn from(c: RunConfig) -> Self {
            Self {
                format: c.format,
                env: c.env,
                maddpg: c.maddpg,
                train: c.train,
                scheme_options: c.scheme_options,
                population: c.population,
                intention: None,
            }
        }
    }

    /// `checkpoint::AgentState` before the intention head.
    #[derive(Debug, Deserialize)]
    pub struct AgentState {
        actor: Mlp,
        critic: Mlp,
        target_actor: Mlp,
        target_critic: Mlp,
        actor_opt: Adam,
        critic_opt: Adam,
    }

    impl From<AgentState> for super::AgentState {
        fn from(a: AgentState) -> Self {
            Self {
                actor: a.actor,
                critic: a.critic,
                target_actor: a.target_actor,
                target_critic: a.target_critic,
                actor_opt: a.actor_opt,
                critic_opt: a.critic_opt,
                intention: None,
            }
        }
    }

    /// The checkpoint of format 4, or of format 3 with its own run configuration `C`.
    #[derive(Debug, Deserialize)]
    pub struct Checkpoint<C = RunConfig> {
        config: C,
        progress: Progress,
        agents: Vec<AgentState>,
        rngs: TrainRngs,
    }

    impl<C: Into<crate::config::RunConfig>> From<Checkpoint<C>> for super::Checkpoint {
        fn from(c: Checkpoint<C>) -> Self {
            Self {
                config: c.config.into(),
                progress: c.progress,
                agents: c.agents.into_iter().map(Into::into).collect(),
                rngs: c.rngs,
            }
        }
    }
}

/// Whether trainer `i`'s intention head is there exactly when `config` has the objective, with
/// the shape it gives and Adam moments to match.
fn check_intention_head(
    head: Option<&IntentionHead>,
    config: &RunConfig,
    i: usize,
) -> Result<(), String> {
    match (head, config.intention) {
        (None, None) => Ok(()),
        (Some(_), None) => Err(format!(
            "trainer {i}: an intention head, but the configuration has no intention objective"
        )),
        (None, Some(_)) => Err(format!(
            "trainer {i}: no intention head, but the configuration has the intention objective"
        )),
        (Some(h), Some(_)) => {
            let shape = IntentionHead::shape(&config.env, config.maddpg.hidden);
            let n = shape.n_params();
            if h.head.shape() != shape
                || h.head.params().len() != n
                || h.opt.moment_lens() != (n, n)
            {
                return Err(format!(
                    "trainer {i}: intention head of shape {:?}, the configuration needs {shape:?}",
                    h.head.shape()
                ));
            }
            Ok(())
        }
    }
}

impl Checkpoint {
    /// The encoded file contents: format 5 with the intention objective, else format 4 (the
    /// skipped `None` fields encode to nothing, so these are the bytes of before the objective).
    pub fn to_bytes(&self) -> Vec<u8> {
        let payload = bincode::serde::encode_to_vec(self, bincode::config::standard())
            .expect("a checkpoint always encodes");
        Self::frame(self.format(), &payload)
    }

    /// The format its file is written in ([`CHECKPOINT_FORMAT`] only with the intention objective).
    pub fn format(&self) -> u32 {
        if self.config.intention.is_some() {
            CHECKPOINT_FORMAT
        } else {
            format4::FORMAT
        }
    }

    /// A file around an encoded payload of `format`: magic, format, length and checksum, then the
    /// payload.
    pub fn frame(format: u32, payload: &[u8]) -> Vec<u8> {
        let mut bytes = Vec::with_capacity(HEADER_LEN + payload.len());
        bytes.extend_from_slice(CHECKPOINT_MAGIC);
        bytes.extend_from_slice(&format.to_le_bytes());
        bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&fnv1a64(payload).to_le_bytes());
        bytes.extend_from_slice(payload);
        bytes
    }

    /// The payload of a file (what follows the header), or `None` when the file is shorter than one.
    pub fn payload_of(bytes: &[u8]) -> Option<&[u8]> {
        bytes.get(HEADER_LEN..)
    }

    /// Decodes file contents; `path` only names the file in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, CommonError> {
        if bytes.len() < HEADER_LEN || &bytes[..8] != CHECKPOINT_MAGIC {
            return Err(bad(
                path,
                "not an intentions checkpoint (wrong magic bytes)",
            ));
        }
        let format = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
        if ![
            format2::FORMAT,
            format3::FORMAT,
            format4::FORMAT,
            CHECKPOINT_FORMAT,
        ]
        .contains(&format)
        {
            return Err(bad(
                path,
                format!(
                    "checkpoint format {format}, this build reads {} to {CHECKPOINT_FORMAT}",
                    format2::FORMAT
                ),
            ));
        }
        let len = u64::from_le_bytes(bytes[12..20].try_into().unwrap());
        let hash = u64::from_le_bytes(bytes[20..28].try_into().unwrap());
        let payload = &bytes[HEADER_LEN..];
        if payload.len() as u64 != len {
            return Err(bad(
                path,
                format!(
                    "truncated: {} payload bytes, header says {len}",
                    payload.len()
                ),
            ));
        }
        if fnv1a64(payload) != hash {
            return Err(bad(
                path,
                "corrupt: the payload does not match its checksum",
            ));
        }
        let checkpoint: Checkpoint = match format {
            format2::FORMAT => decode::<format2::Checkpoint>(payload, path)?.into(),
            format3::FORMAT => decode::<format3::Checkpoint>(payload, path)?.into(),
            format4::FORMAT => decode::<format4::Checkpoint>(payload, path)?.into(),
            _ => decode(payload, path)?,
        };
        if format == CHECKPOINT_FORMAT && checkpoint.config.intention.is_none() {
            return Err(bad(
                path,
                "format 5 without an intention objective (format 4 is written without it)",
            ));
        }
        checkpoint
            .config
            .validate()
            .map_err(|e| bad(path, e.to_string()))?;
        checkpoint.check_shapes().map_err(|e| bad(path, e))?;
        Ok(checkpoint)
    }

    /// Whether the stored networks, optimisers and seatings are those of the stored configuration, so
    /// that a checkpoint that loads can be resumed and evaluated without a shape assertion firing.
    fn check_shapes(&self) -> Result<(), String> {
        let config = &self.config;
        let (env, hidden) = (&config.env, config.maddpg.hidden);
        let actor = MlpShape {
            input: env.obs_dim(),
            hidden,
            output: mpe::ACTION_DIM,
        };
        let critic = MlpShape {
            input: env.critic_input_dim(),
            hidden,
            output: 1,
        };
        let trainers = crate::seating::n_trainers(config);
        if self.agents.len() != trainers {
            return Err(format!(
                "{} trainers stored, the configuration has {trainers}",
                self.agents.len()
            ));
        }
        let net = |net: &Mlp, shape: MlpShape, what: &str, i: usize| {
            if net.shape() != shape || net.params().len() != shape.n_params() {
                return Err(format!(
                    "trainer {i}: {what} of shape {:?} with {} parameters, the configuration needs {shape:?} with {}",
                    net.shape(),
                    net.params().len(),
                    shape.n_params()
                ));
            }
            Ok(())
        };
        let opt = |opt: &Adam, shape: MlpShape, what: &str, i: usize| {
            let n = shape.n_params();
            if opt.moment_lens() != (n, n) {
                return Err(format!(
                    "trainer {i}: {what} optimiser moments of {:?} entries, expected {n}",
                    opt.moment_lens()
                ));
            }
            Ok(())
        };
        for (i, a) in self.agents.iter().enumerate() {
            net(&a.actor, actor, "actor", i)?;
            net(&a.target_actor, actor, "target actor", i)?;
            net(&a.critic, critic, "critic", i)?;
            net(&a.target_critic, critic, "target critic", i)?;
            opt(&a.actor_opt, actor, "actor", i)?;
            opt(&a.critic_opt, critic, "critic", i)?;
            check_intention_head(a.intention.as_ref(), config, i)?;
        }
        let members = crate::seating::SeatingRule::training(config).ensemble_size;
        // the acting networks a seating may name: a population's partners follow its learners
        let networks = trainers
            + config
                .population
                .as_ref()
                .map_or(0, |p| p.members.len() * env.n_agents);
        for (i, s) in self.rngs.seatings.iter().enumerate() {
            let fits = s.trainer.len() == env.n_agents
                && s.member.len() == env.n_agents
                && s.trainer.iter().all(|&t| t < networks)
                && s.member.iter().all(|&m| m < members);
            if !fits {
                return Err(format!(
                    "actor {i}: seating {s:?} does not fit {} agents and {trainers} trainers",
                    env.n_agents
                ));
            }
        }
        Ok(())
    }

    /// Writes the checkpoint atomically.
    pub fn save(&self, path: &Path) -> Result<(), CommonError> {
        crate::fsutil::write_atomic_with(
            path,
            &self.to_bytes(),
            crate::fault::CheckpointFaults::get(),
        )
    }

    /// Reads and checks the checkpoint at `path`: a foreign, truncated or corrupt file, or one of an
    /// unknown format, is a [`CommonError::BadFile`] that names it.
    pub fn load(path: &Path) -> Result<Self, CommonError> {
        let bytes = std::fs::read(path).map_err(|e| io_error(path, e))?;
        Self::from_bytes(&bytes, path)
    }

    /// The checksum in the header of the checkpoint at `path` (FNV-1a 64 of its payload), read
    /// without the payload: what names a population member (`config::PopulationMember`).
    pub fn fingerprint(path: &Path) -> Result<u64, CommonError> {
        use std::io::Read;
        let mut header = [0u8; HEADER_LEN];
        std::fs::File::open(path)
            .and_then(|mut f| f.read_exact(&mut header))
            .map_err(|e| io_error(path, e))?;
        if &header[..8] != CHECKPOINT_MAGIC {
            return Err(bad(
                path,
                "not an intentions checkpoint (wrong magic bytes)",
            ));
        }
        Ok(u64::from_le_bytes(header[20..28].try_into().unwrap()))
    }

    /// The file name of the checkpoint taken after `episodes` episodes: `ckpt-000060000.bin`.
    pub fn file_name(episodes: u64) -> String {
        format!("ckpt-{episodes:09}.bin")
    }

    /// The checkpoint file `path` names, as every command takes it: the file itself, or the newest
    /// checkpoint of a run directory.
    pub fn file_of(path: &Path) -> Result<PathBuf, CheckpointPathError> {
        if path.is_dir() {
            return Self::latest_in(path)?.ok_or_else(|| CheckpointPathError::NoCheckpoint {
                run_dir: path.to_owned(),
            });
        }
        if path.is_file() {
            return Ok(path.to_owned());
        }
        Err(CheckpointPathError::NoSuchPath {
            path: path.to_owned(),
        })
    }

    /// The newest checkpoint in `RUN_DIR/checkpoints`, if any.
    pub fn latest_in(run_dir: &Path) -> Result<Option<PathBuf>, CommonError> {
        Ok(Self::list_in(run_dir)?.pop().map(|c| c.path))
    }

    /// Every finished checkpoint in `RUN_DIR/checkpoints`, oldest first (temporary files of a write
    /// in progress are not listed: checkpoints appear by rename).
    pub fn list_in(run_dir: &Path) -> Result<Vec<CheckpointFile>, CommonError> {
        let dir = crate::run_dir::RunDir::new(run_dir).checkpoints();
        if !dir.is_dir() {
            return Ok(Vec::new());
        }
        let mut files = Vec::new();
        for entry in std::fs::read_dir(&dir).map_err(|e| io_error(&dir, e))? {
            let entry = entry.map_err(|e| io_error(&dir, e))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            let Some(n) = name
                .strip_prefix("ckpt-")
                .and_then(|s| s.strip_suffix(".bin"))
            else {
                continue;
            };
            let Ok(episodes) = n.parse::<u64>() else {
                continue;
            };
            files.push(CheckpointFile {
                episodes,
                path: entry.path(),
            });
        }
        files.sort_by_key(|c| c.episodes);
        Ok(files)
    }
}

/// A checkpoint file of a run directory and the episode count in its name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CheckpointFile {
    /// Training episodes completed when it was written (the number in `ckpt-NNNNNNNNN.bin`).
    pub episodes: u64,
    /// Where the file is.
    pub path: PathBuf,
}

#[cfg(test)]
mod tests {
    use super::*;
    use nn::adam::AdamConfig;
    use rng::{Stream, stream};

    /// A small checkpoint whose networks fit its configuration (hidden 4).
    fn sample() -> Checkpoint {
        let mut rng = stream(1, Stream::Init, 0);
        let mut config = RunConfig::default();
        config.maddpg.hidden = 4;
        let actor = MlpShape {
            input: config.env.obs_dim(),
            hidden: 4,
            output: mpe::ACTION_DIM,
        };
        let critic = MlpShape {
            input: config.env.critic_input_dim(),
            hidden: 4,
            output: 1,
        };
        let agent = |rng: &mut ProjectRng| {
            let (a, c) = (Mlp::glorot(actor, rng), Mlp::glorot(critic, rng));
            AgentState {
                target_actor: a.clone(),
                target_critic: c.clone(),
                actor: a,
                critic: c,
                actor_opt: Adam::new(AdamConfig::default(), actor.n_params()),
                critic_opt: Adam::new(AdamConfig::default(), critic.n_params()),
                intention: None,
            }
        };
        let agents = (0..3).map(|_| agent(&mut rng)).collect();
        Checkpoint {
            config,
            progress: Progress {
                episodes: 3,
                steps: 75,
                update_rounds: 0,
            },
            agents,
            rngs: TrainRngs {
                replay: stream(1, Stream::Replay, 0),
                update_noise: stream(1, Stream::UpdateNoise, 0),
                target_members: stream(1, Stream::TargetMembers, 0),
                rollouts: vec![RolloutRngs::derive(1, 0, 0)],
                seatings: vec![Seating {
                    trainer: vec![0, 1, 2],
                    member: vec![0; 3],
                }],
                episode_starts: vec![true],
            },
        }
    }

    #[test]
    fn rollout_streams_fill_the_header_exactly_and_round_trip() {
        let r = RolloutRngs::derive(5, 1, 2);
        let config = bincode::config::standard().with_fixed_int_encoding();
        let len = bincode::serde::encode_to_vec(&r, config).unwrap().len();
        assert_eq!(len, RNG_STATE_BYTES);
        assert_eq!(RolloutRngs::from_bytes(&r.to_bytes()), Some(r));
    }

    /// The configuration as formats 2 and 3 stored it: without the population (a struct encodes as
    /// the tuple of its fields).
    fn old_config_bytes(c: &RunConfig) -> Vec<u8> {
        assert!(c.population.is_none());
        let fields = (c.format, c.env, c.maddpg, c.train.clone(), c.scheme_options);
        bincode::serde::encode_to_vec(fields, bincode::config::standard()).unwrap()
    }

    /// A file of format `format` around `payload`.
    fn framed(format: u32, payload: &[u8]) -> Vec<u8> {
        let mut bytes = CHECKPOINT_MAGIC.to_vec();
        bytes.extend_from_slice(&format.to_le_bytes());
        bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&fnv1a64(payload).to_le_bytes());
        bytes.extend_from_slice(payload);
        bytes
    }

    /// A format-2 file of [`sample`]: its payload without the fields formats 3 and 4 added.
    fn format2_bytes(c: &Checkpoint) -> Vec<u8> {
        let config = bincode::config::standard();
        let mut payload = old_config_bytes(&c.config);
        for part in [
            bincode::serde::encode_to_vec(c.progress, config),
            bincode::serde::encode_to_vec(&c.agents, config),
            bincode::serde::encode_to_vec(&c.rngs.replay, config),
            bincode::serde::encode_to_vec(&c.rngs.update_noise, config),
            bincode::serde::encode_to_vec(&c.rngs.target_members, config),
            bincode::serde::encode_to_vec(c.rngs.rollouts.len(), config),
        ] {
            payload.extend(part.unwrap());
        }
        for r in &c.rngs.rollouts {
            for s in [&r.environment, &r.exploration, &r.scheme] {
                payload.extend(bincode::serde::encode_to_vec(s, config).unwrap());
            }
        }
        payload.extend(bincode::serde::encode_to_vec(&c.rngs.seatings, config).unwrap());
        framed(2, &payload)
    }

    /// The format-4 payload of `c` spelt out field by field, as it was before the intention fields.
    fn format4_payload(c: &Checkpoint) -> Vec<u8> {
        let config = bincode::config::standard();
        let r = &c.config;
        let fields = (
            r.format,
            r.env,
            r.maddpg,
            r.train.clone(),
            r.scheme_options,
            &r.population,
        );
        let mut payload = bincode::serde::encode_to_vec(fields, config).unwrap();
        payload.extend(bincode::serde::encode_to_vec(c.progress, config).unwrap());
        let agents: Vec<_> = c
            .agents
            .iter()
            .map(|a| {
                (
                    &a.actor,
                    &a.critic,
                    &a.target_actor,
                    &a.target_critic,
                    &a.actor_opt,
                    &a.critic_opt,
                )
            })
            .collect();
        payload.extend(bincode::serde::encode_to_vec(agents, config).unwrap());
        payload.extend(bincode::serde::encode_to_vec(&c.rngs, config).unwrap());
        payload
    }

    /// `sample()` with the intention objective and a head of nonzero weights on every trainer.
    fn sample_with_heads() -> Checkpoint {
        let mut c = sample();
        c.config.intention = Some(crate::config::IntentionConfig { weight: 0.5 });
        let shape = IntentionHead::shape(&c.config.env, c.config.maddpg.hidden);
        for (i, a) in c.agents.iter_mut().enumerate() {
            let mut head = IntentionHead::new(shape, AdamConfig::default());
            head.head.params_mut()[i] = 1.5;
            a.intention = Some(head);
        }
        c
    }

    #[test]
    fn a_checkpoint_without_the_intention_objective_is_the_format_4_file_of_before() {
        let c = sample();
        let bytes = c.to_bytes();
        assert_eq!(c.format(), 4);
        assert_eq!(bytes[8..12], 4u32.to_le_bytes());
        assert!(Checkpoint::payload_of(&bytes).unwrap() == format4_payload(&c).as_slice());
        assert_eq!(
            Checkpoint::from_bytes(&bytes, Path::new("v4.bin")).unwrap(),
            c
        );
    }

    #[test]
    fn a_checkpoint_with_the_intention_objective_is_format_5_and_keeps_its_heads() {
        let c = sample_with_heads();
        let bytes = c.to_bytes();
        assert_eq!(bytes[8..12], 5u32.to_le_bytes());
        let back = Checkpoint::from_bytes(&bytes, Path::new("v5.bin")).unwrap();
        assert_eq!(back, c);
        // a head too many, or one missing, makes a file that is refused naming it
        let mut extra = sample();
        extra.agents[1].intention = sample_with_heads().agents[1].intention.clone();
        let err = Checkpoint::from_bytes(&extra.to_bytes(), Path::new("x.bin")).unwrap_err();
        assert!(err.to_string().contains("x.bin"), "{err}");
        let mut missing = sample_with_heads();
        missing.agents[2].intention = None;
        let err = Checkpoint::from_bytes(&missing.to_bytes(), Path::new("y.bin")).unwrap_err();
        assert!(err.to_string().contains("y.bin"), "{err}");
    }

    #[test]
    fn a_format_3_checkpoint_is_read_as_one_without_population() {
        let c = sample();
        let config = bincode::config::standard();
        let mut payload = old_config_bytes(&c.config);
        payload.extend(bincode::serde::encode_to_vec(c.progress, config).unwrap());
        payload.extend(bincode::serde::encode_to_vec(&c.agents, config).unwrap());
        payload.extend(bincode::serde::encode_to_vec(&c.rngs, config).unwrap());
        let back = Checkpoint::from_bytes(&framed(3, &payload), Path::new("v3.bin")).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn a_format_2_checkpoint_is_read_and_resumes_as_it_did_then() {
        let mut c = sample();
        // an environment stream after some resets, so the one at the episode start is not it
        rand::Rng::next_u64(&mut c.rngs.rollouts[0].environment);
        let back = Checkpoint::from_bytes(&format2_bytes(&c), Path::new("old.bin")).unwrap();
        let mut expected = c;
        let r = &mut expected.rngs.rollouts[0];
        r.episode_start_environment = r.environment.clone();
        expected.rngs.episode_starts = vec![false];
        assert_eq!(back, expected);
    }

    #[test]
    fn a_checkpoint_round_trips_exactly() {
        let c = sample();
        let back = Checkpoint::from_bytes(&c.to_bytes(), Path::new("x.bin")).unwrap();
        assert_eq!(c, back);
    }

    #[test]
    fn a_checkpoint_whose_networks_do_not_fit_its_configuration_is_refused() {
        let p = Path::new("runs/r/ckpt.bin");
        let mut wider = sample();
        wider.config.maddpg.hidden = 5;
        let err = Checkpoint::from_bytes(&wider.to_bytes(), p)
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("runs/r/ckpt.bin: trainer 0: actor of shape"),
            "{err}"
        );
        let mut fewer = sample();
        fewer.agents.pop();
        let err = Checkpoint::from_bytes(&fewer.to_bytes(), p)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("2 trainers stored, the configuration has 3"),
            "{err}"
        );
        let mut seated = sample();
        seated.rngs.seatings[0].trainer[1] = 7;
        let err = Checkpoint::from_bytes(&seated.to_bytes(), p)
            .unwrap_err()
            .to_string();
        assert!(err.contains("actor 0: seating"), "{err}");
    }

    #[test]
    fn foreign_truncated_and_corrupt_files_are_refused_with_their_name() {
        let bytes = sample().to_bytes();
        let p = Path::new("runs/r/ckpt.bin");
        let err = |b: &[u8]| Checkpoint::from_bytes(b, p).unwrap_err().to_string();
        assert!(err(b"hello world, this is not a checkpoint").contains("wrong magic"));
        assert!(err(&bytes[..bytes.len() - 10]).contains("truncated"));
        let mut flipped = bytes.clone();
        let last = flipped.len() - 1;
        flipped[last] ^= 0x40;
        assert!(err(&flipped).contains("corrupt"));
        assert!(err(&flipped).starts_with("runs/r/ckpt.bin"));
        let mut future = bytes;
        future[8] = 99;
        assert!(err(&future).contains("format 99"));
    }
}
