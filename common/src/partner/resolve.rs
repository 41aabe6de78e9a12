//! From parsed partners to a [`Lineup`]: load every run named (once, however often it is named),
//! check the indices against it, and check that it plays the same environment.

use std::path::{Path, PathBuf};

use super::spec::{AgentRef, PartnerSpec, RunRef};
use super::{Lineup, Partner, SeatedRun, TrainedSeat};
use crate::checkpoint::{Checkpoint, CheckpointPathError};
use crate::config::Scheme;
use crate::error::CommonError;
use crate::seating::{SeatingRule, n_acting};
use mpe::sheldon_partner::Sheldon;
use mpe::{EPISODE_LEN, EnvConfig};

/// The run being evaluated, which `self` names.
#[derive(Debug, Clone, Copy)]
pub struct OwnRun<'a> {
    /// The label its [`SeatedRun`] gets (`self` in `intentions evaluate`).
    pub label: &'a str,
    /// Its checkpoint, already loaded: the lineup's run 0.
    pub checkpoint: &'a Checkpoint,
}

/// Why parsed partners cannot be seated. Every variant names the partner (or run) text at fault.
#[derive(Debug, thiserror::Error)]
pub enum ResolveError {
    /// The list does not have one partner per agent of the lineup's environment (checked after the
    /// runs are loaded, since the environment is run 0's).
    #[error("{got} partners for {expected} slots: give one partner per agent of the run")]
    SlotCount {
        /// Slots of the lineup: `n_agents` of its environment.
        expected: usize,
        /// Partners given.
        got: usize,
    },
    /// A partner is `self` or has RUN `self`, and [`resolve`] was given no [`OwnRun`].
    #[error("partner `{spec}`: `self` names the evaluated run, and there is none here")]
    NoOwnRun {
        /// The partner in canonical text (its `Display`).
        spec: String,
    },
    /// A RUN path is neither a directory nor a file.
    #[error("partner `{spec}`: {path}: no such run directory or checkpoint file{hint}")]
    NoSuchRun {
        /// The partner in canonical text (its `Display`).
        spec: String,
        /// The path as given.
        path: PathBuf,
        /// For a bare name (no `/`, perhaps a misspelt keyword), the list of partner forms after a
        /// space; otherwise empty.
        hint: &'static str,
    },
    /// A run directory with no finished checkpoint in its `checkpoints/` folder.
    #[error("partner `{spec}`: {path}: no checkpoint in {path}/checkpoints")]
    NoCheckpoint {
        /// The partner in canonical text (its `Display`).
        spec: String,
        /// The run directory.
        path: PathBuf,
    },
    /// Listing a run directory's checkpoints, or loading the checkpoint, failed.
    #[error("partner `{spec}`: {source}")]
    BadCheckpoint {
        /// The partner in canonical text (its `Display`).
        spec: String,
        /// The I/O or format error of `common::checkpoint`.
        #[source]
        source: CommonError,
    },
    /// The AGENT index is not below the run's agent count.
    #[error("partner `{spec}`: agent {agent} is out of range (the run has agents 0..{agents})")]
    AgentOutOfRange {
        /// The partner in canonical text (its `Display`).
        spec: String,
        /// The agent given (0-based).
        agent: usize,
        /// The run's `n_agents`.
        agents: usize,
    },
    /// The MEMBER index is not below the ensemble's size K.
    #[error(
        "partner `{spec}`: member {member} is out of range (the ensemble has members 0..{members})"
    )]
    MemberOutOfRange {
        /// The partner in canonical text (its `Display`).
        spec: String,
        /// The member given (0-based).
        member: usize,
        /// The run's ensemble size K.
        members: usize,
    },
    /// A MEMBER is given for a run that is not an ensemble.
    #[error(
        "partner `{spec}`: a member (.{member}) names an ensemble member, and this run is {scheme}"
    )]
    NotEnsemble {
        /// The partner in canonical text (its `Display`).
        spec: String,
        /// The member given.
        member: usize,
        /// The run's scheme (`Scheme::name`: `vanilla`, `shuffle` or `shared`).
        scheme: &'static str,
    },
    /// A `sheldon:L` landmark is not below the lineup's landmark count.
    #[error(
        "partner `{spec}`: landmark {landmark} is out of range (the run has landmarks 0..{landmarks})"
    )]
    LandmarkOutOfRange {
        /// The partner in canonical text (its `Display`).
        spec: String,
        /// The landmark given (0-based).
        landmark: usize,
        /// The lineup's `n_landmarks`.
        landmarks: usize,
    },
    /// A trained partner's run plays other agent or landmark counts, or another observation
    /// layout, than the lineup (run 0).
    #[error("partner `{spec}`: {problem}")]
    OtherEnvironment {
        /// The partner in canonical text (its `Display`).
        spec: String,
        /// Which of them differs, with both values.
        problem: String,
    },
}

impl SeatedRun {
    /// The acting networks and evaluation seating of `checkpoint`.
    pub fn from_checkpoint(label: impl Into<String>, checkpoint: &Checkpoint) -> Self {
        let config = &checkpoint.config;
        Self {
            label: label.into(),
            scheme: config.train.scheme,
            actors: checkpoint
                .agents
                .iter()
                .take(n_acting(config))
                .map(|a| a.actor.clone())
                .collect(),
            rule: SeatingRule::evaluation(config),
            env: config.env,
            episode_len: config.train.episode_len,
        }
    }
}

/// The checkpoint file `path` names: the file itself, or the newest in a run directory. `spec` is the
/// text the path came from, for the errors.
pub fn checkpoint_file(path: &Path, spec: &str) -> Result<PathBuf, ResolveError> {
    Checkpoint::file_of(path).map_err(|e| match e {
        CheckpointPathError::NoCheckpoint { run_dir } => ResolveError::NoCheckpoint {
            spec: spec.into(),
            path: run_dir,
        },
        CheckpointPathError::NoSuchPath { path } => ResolveError::NoSuchRun {
            spec: spec.into(),
            hint: if path.to_string_lossy().contains('/') {
                ""
            } else {
                " (partners are self, RUN[:AGENT], noisy:RUN:AGENT:TAU, sheldon:L, nearest, random)"
            },
            path,
        },
        CheckpointPathError::Unlistable(source) => ResolveError::BadCheckpoint {
            spec: spec.into(),
            source,
        },
    })
}

/// Loads the run at `path` (directory or checkpoint file).
pub fn load_run(path: &Path, spec: &str) -> Result<SeatedRun, ResolveError> {
    let file = checkpoint_file(path, spec)?;
    let checkpoint = Checkpoint::load(&file).map_err(|source| ResolveError::BadCheckpoint {
        spec: spec.into(),
        source,
    })?;
    Ok(SeatedRun::from_checkpoint(
        path.display().to_string(),
        &checkpoint,
    ))
}

/// Seats `specs` (one per slot), loading the runs they name. The lineup plays the environment of
/// `own` if given, else of the first run named, else the default environment with one agent and one
/// landmark per partner.
pub fn resolve(specs: &[PartnerSpec], own: Option<OwnRun<'_>>) -> Result<Lineup, ResolveError> {
    let mut loaded = LoadedRuns::new(own);
    let trained = index_runs(specs, own.is_some(), &mut loaded)?;
    let runs = loaded.runs;
    let (env, episode_len) = match runs.first() {
        Some(r) => (r.env, r.episode_len),
        None => (
            EnvConfig {
                n_agents: specs.len(),
                n_landmarks: specs.len(),
                ..EnvConfig::default()
            },
            EPISODE_LEN,
        ),
    };
    if specs.len() != env.n_agents {
        return Err(ResolveError::SlotCount {
            expected: env.n_agents,
            got: specs.len(),
        });
    }
    let mut seats = Vec::with_capacity(specs.len());
    for (slot, (spec, run)) in specs.iter().zip(&trained).enumerate() {
        seats.push(seat_partner(spec, *run, slot, &runs, &env)?);
    }
    Ok(Lineup {
        runs,
        seats,
        env,
        episode_len,
    })
}

/// The runs the partners name, each loaded once, in the order they are first named (the own run,
/// if any, first).
#[derive(Debug)]
struct LoadedRuns {
    /// The runs, as the lineup holds them.
    runs: Vec<SeatedRun>,
    /// The checkpoint file of every loaded run but the own one (`None`), to load each only once.
    files: Vec<Option<PathBuf>>,
}

impl LoadedRuns {
    /// The own run alone, if given; else no run.
    fn new(own: Option<OwnRun<'_>>) -> Self {
        let mut loaded = Self {
            runs: Vec::new(),
            files: Vec::new(),
        };
        if let Some(own) = own {
            loaded
                .runs
                .push(SeatedRun::from_checkpoint(own.label, own.checkpoint));
            loaded.files.push(None);
        }
        loaded
    }

    /// The index of the run `run` names, loading it on its first mention. `has_own` says whether
    /// run 0 is the own run; `text` is the partner's text, for the errors.
    fn index_of(&mut self, run: &RunRef, has_own: bool, text: &str) -> Result<usize, ResolveError> {
        match run {
            RunRef::Own if has_own => Ok(0),
            RunRef::Own => Err(ResolveError::NoOwnRun { spec: text.into() }),
            RunRef::Path(path) => self.index_of_path(path, text),
        }
    }

    /// The index of the run at `path` (directory or checkpoint file), loading its checkpoint unless
    /// the same file (canonical path) is loaded already.
    fn index_of_path(&mut self, path: &Path, text: &str) -> Result<usize, ResolveError> {
        let file = checkpoint_file(path, text)?;
        let canonical = file.canonicalize().unwrap_or(file);
        if let Some(i) = self
            .files
            .iter()
            .position(|f| f.as_ref() == Some(&canonical))
        {
            return Ok(i);
        }
        let checkpoint =
            Checkpoint::load(&canonical).map_err(|source| ResolveError::BadCheckpoint {
                spec: text.into(),
                source,
            })?;
        let label = path.display().to_string();
        self.runs
            .push(SeatedRun::from_checkpoint(label, &checkpoint));
        self.files.push(Some(canonical));
        Ok(self.runs.len() - 1)
    }
}

/// For each of `specs`, the index in `loaded` of the run it names (`None` for a partner without a
/// run), loading the runs in the order they are named. `has_own` says whether run 0 is the own run.
fn index_runs(
    specs: &[PartnerSpec],
    has_own: bool,
    loaded: &mut LoadedRuns,
) -> Result<Vec<Option<usize>>, ResolveError> {
    let mut trained = Vec::with_capacity(specs.len());
    for spec in specs {
        let text = spec.to_string();
        let run = match spec {
            PartnerSpec::Trained { run, .. } | PartnerSpec::Noisy { run, .. } => run,
            _ => {
                trained.push(None);
                continue;
            }
        };
        trained.push(Some(loaded.index_of(run, has_own, &text)?));
    }
    Ok(trained)
}

/// The partner `spec` seated in slot `slot` of a lineup that plays `env`; `run` is the index in
/// `runs` of the run a trained or noisy partner names.
fn seat_partner(
    spec: &PartnerSpec,
    run: Option<usize>,
    slot: usize,
    runs: &[SeatedRun],
    env: &EnvConfig,
) -> Result<Partner, ResolveError> {
    let text = spec.to_string();
    let partner = match (spec, run) {
        (PartnerSpec::Trained { agent, .. }, Some(run)) => {
            let agent = agent.unwrap_or(AgentRef {
                agent: slot,
                member: None,
            });
            Partner::Trained(seat(runs, run, agent, env, &text)?)
        }
        (PartnerSpec::Noisy { agent, tau, .. }, Some(run)) => Partner::Noisy {
            seat: seat(runs, run, *agent, env, &text)?,
            tau: *tau,
        },
        (PartnerSpec::Sheldon { landmark }, _) => {
            if *landmark >= env.n_landmarks {
                return Err(ResolveError::LandmarkOutOfRange {
                    spec: text,
                    landmark: *landmark,
                    landmarks: env.n_landmarks,
                });
            }
            Partner::Sheldon(Sheldon::new(*landmark))
        }
        (PartnerSpec::Nearest, _) => Partner::Nearest {
            landmarks: env.n_landmarks,
        },
        (PartnerSpec::Random, _) => Partner::Random,
        (PartnerSpec::Trained { .. } | PartnerSpec::Noisy { .. }, None) => {
            unreachable!("every trained partner has a run")
        }
    };
    Ok(partner)
}

/// Checks `agent` against run `run` and the run's environment against the lineup's.
fn seat(
    runs: &[SeatedRun],
    run: usize,
    agent: AgentRef,
    env: &EnvConfig,
    text: &str,
) -> Result<TrainedSeat, ResolveError> {
    let r = &runs[run];
    let other = |problem: String| ResolveError::OtherEnvironment {
        spec: text.into(),
        problem,
    };
    if r.env.n_agents != env.n_agents || r.env.n_landmarks != env.n_landmarks {
        return Err(other(format!(
            "the run has {} agents and {} landmarks, the lineup {} and {}",
            r.env.n_agents, r.env.n_landmarks, env.n_agents, env.n_landmarks
        )));
    }
    if r.env.observation != env.observation {
        return Err(other(format!(
            "the run observes {:?}, the lineup {:?}",
            r.env.observation, env.observation
        )));
    }
    if agent.agent >= r.env.n_agents {
        return Err(ResolveError::AgentOutOfRange {
            spec: text.into(),
            agent: agent.agent,
            agents: r.env.n_agents,
        });
    }
    if let Some(member) = agent.member {
        if r.scheme != Scheme::Ensemble {
            return Err(ResolveError::NotEnsemble {
                spec: text.into(),
                member,
                scheme: r.scheme.name(),
            });
        }
        if member >= r.rule.ensemble_size {
            return Err(ResolveError::MemberOutOfRange {
                spec: text.into(),
                member,
                members: r.rule.ensemble_size,
            });
        }
    }
    Ok(TrainedSeat {
        run,
        agent: agent.agent,
        member: agent.member,
    })
}
