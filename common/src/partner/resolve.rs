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
    let mut runs: Vec<SeatedRun> = Vec::new();
    // The checkpoint file of every loaded run but the own one, to load each only once.
    let mut files: Vec<Option<PathBuf>> = Vec::new();
    if let Some(own) = own {
        runs.push(SeatedRun::from_checkpoint(own.label, own.checkpoint));
        files.push(None);
    }
    let mut trained: Vec<Option<(usize, String)>> = Vec::with_capacity(specs.len());
    for spec in specs {
        let text = spec.to_string();
        let run = match spec {
            PartnerSpec::Trained { run, .. } | PartnerSpec::Noisy { run, .. } => run,
            _ => {
                trained.push(None);
                continue;
            }
        };
        let index = match run {
            RunRef::Own if own.is_some() => 0,
            RunRef::Own => return Err(ResolveError::NoOwnRun { spec: text }),
            RunRef::Path(path) => {
                let file = checkpoint_file(path, &text)?;
                let canonical = file.canonicalize().unwrap_or(file);
                match files.iter().position(|f| f.as_ref() == Some(&canonical)) {
                    Some(i) => i,
                    None => {
                        let checkpoint = Checkpoint::load(&canonical).map_err(|source| {
                            ResolveError::BadCheckpoint {
                                spec: text.clone(),
                                source,
                            }
                        })?;
                        let label = path.display().to_string();
                        runs.push(SeatedRun::from_checkpoint(label, &checkpoint));
                        files.push(Some(canonical));
                        runs.len() - 1
                    }
                }
            }
        };
        trained.push(Some((index, text)));
    }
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
    for (slot, (spec, trained)) in specs.iter().zip(&trained).enumerate() {
        let text = spec.to_string();
        let partner = match (spec, trained) {
            (PartnerSpec::Trained { agent, .. }, Some((run, _))) => {
                let agent = agent.unwrap_or(AgentRef {
                    agent: slot,
                    member: None,
                });
                Partner::Trained(seat(&runs, *run, agent, &env, &text)?)
            }
            (PartnerSpec::Noisy { agent, tau, .. }, Some((run, _))) => Partner::Noisy {
                seat: seat(&runs, *run, *agent, &env, &text)?,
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
        seats.push(partner);
    }
    Ok(Lineup {
        runs,
        seats,
        env,
        episode_len,
    })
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
