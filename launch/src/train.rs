//! `intentions train`: resolve and validate the configuration, prepare the run directory, then run
//! the chosen transport.

use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use common::checkpoint::Checkpoint;
use common::config::{
    AnalysisConfig, ConfigFile, DeployConfig, RunConfig, Scheme, SchemeOptions, SharedUpdates,
    ShuffleOrdering, TransportKind,
};
use common::run_dir::{RunDir, RunLock, default_run_dir};
use learner::core::{CoreOptions, LearnerCore};
use mpe::{EnvConfig, ObservationLayout};

use crate::cli::{OrderingArg, SharedUpdatesArg, TrainArgs, Transport};
use crate::progress::{Progress, Signals};

/// The run configuration the flags describe, validated.
pub fn config_from_args(args: &TrainArgs) -> Result<ConfigFile> {
    let mut run = RunConfig {
        env: EnvConfig {
            n_agents: args.agents,
            n_landmarks: args.landmarks.unwrap_or(args.agents),
            shared_reward: args.shared_reward,
            self_collision: !args.no_self_collision,
            observation: if args.paper_observation {
                ObservationLayout::Paper14
            } else {
                ObservationLayout::Code18
            },
        },
        ..RunConfig::default()
    };
    run.train.scheme = args.scheme.into();
    run.population = match (run.train.scheme, &args.population) {
        (Scheme::Population, None) => {
            bail!(
                "--scheme population needs --population RUN,… (the frozen partners' runs or checkpoints)"
            )
        }
        (Scheme::Population, Some(paths)) => Some(
            common::population::population_of(paths, args.population_learners)
                .context("--population")?,
        ),
        (_, Some(_)) => bail!("--population is only for --scheme population"),
        (_, None) => None,
    };
    run.scheme_options = SchemeOptions {
        shuffle_every: args.shuffle_every.into(),
        shuffle_ordering: match args.shuffle_ordering {
            OrderingArg::Published => ShuffleOrdering::Published,
            OrderingArg::Clean => ShuffleOrdering::Clean,
        },
        shared_updates: match args.shared_updates {
            SharedUpdatesArg::Once => SharedUpdates::Once,
            SharedUpdatesArg::All => SharedUpdates::All,
        },
        ensemble_every: args.ensemble_every.into(),
        ensemble_size: args.ensemble_size,
    };
    run.train.seed = args.seed;
    run.train.episodes = args.episodes;
    run.train.save_every = args.save_every;
    run.train.metrics_every = args.metrics_every;
    let sizes = &args.sizes;
    run.maddpg.batch_size = sizes.batch_size.unwrap_or(run.maddpg.batch_size);
    run.maddpg.hidden = sizes.hidden.unwrap_or(run.maddpg.hidden);
    run.maddpg.min_replay = sizes
        .min_replay
        .unwrap_or(run.maddpg.batch_size * run.train.episode_len);
    let transport = match args.transport {
        Transport::Iceoryx2 => TransportKind::Iceoryx2,
        Transport::Inproc => TransportKind::Inproc,
    };
    let deploy = DeployConfig {
        transport,
        actors: if transport == TransportKind::Inproc {
            1
        } else {
            args.actors
        },
        lockstep: args.lockstep,
        cores: args
            .cores
            .clone()
            .unwrap_or_else(|| DeployConfig::default().cores),
        learner_threads: args.learner_threads,
        max_ahead: args.max_ahead.unwrap_or(0),
        eval_episodes: args.eval_episodes,
        eval_every: args.save_every,
        final_eval_episodes: args.final_eval_episodes,
        checkpoint_replay: args.checkpoint_replay,
        run_id: new_run_id(),
        analysis: AnalysisConfig {
            final_sheldon: !args.no_final_sheldon,
            final_probes: !args.no_final_probes,
            probe_every: args.probe_every,
            probe_episodes: args.probe_episodes,
            ..AnalysisConfig::default()
        },
    };
    // the partners must be able to act beside the learners: checked before anything is written
    common::population::partner_actors(&run, Path::new("/")).context("--population")?;
    let file = ConfigFile { run, deploy };
    file.validate()
        .context("the flags describe an invalid run")?;
    check_cores(&file.deploy.cores)?;
    Ok(file)
}

fn check_cores(cores: &[usize]) -> Result<()> {
    let n_cores = common::fsutil::online_cores();
    if let Some(&bad) = cores.iter().find(|&&c| c >= n_cores) {
        bail!(
            "--cores: this machine has cores 0..{}, not {bad}",
            n_cores - 1
        );
    }
    Ok(())
}

/// A run id unique on this machine: process id and start time.
fn new_run_id() -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    format!("{}-{:x}", std::process::id(), nanos & 0xffff_ffff_ffff)
}

/// `--heartbeat-timeout`, checked.
fn heartbeat_timeout(args: &TrainArgs) -> Result<std::time::Duration> {
    let secs = args.heartbeat_timeout;
    if !(secs.is_finite() && secs > 0.0) {
        bail!("--heartbeat-timeout {secs}: must be a positive number of seconds");
    }
    Ok(std::time::Duration::from_secs_f64(secs))
}

/// Trains the run `args` describe (or resumes `--resume RUN_DIR`) to the end or to SIGINT/SIGTERM
/// (exit code 130/143, after a final checkpoint).
pub fn train(args: TrainArgs) -> Result<ExitCode> {
    let heartbeat = heartbeat_timeout(&args)?;
    let signals = Signals::install().context("cannot install the signal handlers")?;
    // `lock` claims the run directory until this function returns; the children inherit it, so
    // that it stays claimed while any of them lives even if launch itself is killed.
    let (file, run_dir, lock, resume) = match &args.resume {
        Some(dir) => {
            let run_dir = RunDir::new(dir);
            let mut file = ConfigFile::load(&run_dir.config()).context("cannot resume")?;
            let lock = run_dir.lock()?;
            if Checkpoint::latest_in(&run_dir.root)?.is_none() {
                bail!(
                    "{}: no checkpoint to resume from",
                    run_dir.checkpoints().display()
                );
            }
            // a fresh iceoryx2 domain: the crashed run's files may still be there
            file.deploy.run_id = new_run_id();
            if let Some(cores) = &args.cores {
                file.deploy.cores = cores.clone();
                check_cores(&file.deploy.cores)?;
            }
            file.save(&run_dir.config())?;
            (file, run_dir, lock, true)
        }
        None => {
            let file = config_from_args(&args)?;
            let run_dir = RunDir::new(
                args.run_dir
                    .clone()
                    .unwrap_or_else(|| default_run_dir(file.run.train.scheme.name(), args.seed)),
            );
            let lock = run_dir.create(args.force)?;
            let mut file = file;
            if let Some(population) = &file.run.population {
                file.run.population =
                    Some(common::population::relative_to(population, &run_dir.root)?);
            }
            file.save(&run_dir.config())?;
            (file, run_dir, lock, false)
        }
    };
    inherited_by_children(&lock)?;
    run_dir.remove_partial_writes();
    let progress = Progress::new(file.run.train.episodes, !args.quiet);
    let started = Instant::now();
    let summary = match file.deploy.transport {
        TransportKind::Inproc => {
            // one process, one core: the first of --cores
            if let Some(&core) = file.deploy.cores.first() {
                common::fsutil::pin_to_core(core)?;
            }
            crate::inproc::train(learner_core(&file, &run_dir, resume)?, &progress, &signals)?
        }
        TransportKind::Iceoryx2 => {
            crate::distributed::train(&file, &run_dir, resume, heartbeat, &progress, &signals)?
        }
    };
    progress.finish();
    if resume {
        // written by the learner (in this process, or the learner process) when it resumed
        if let Some(r) = common::run_dir::read_resumes(&run_dir.root)?.last() {
            eprintln!("{}: {}", run_dir.root.display(), r.describe());
        }
    }
    let secs = started.elapsed().as_secs_f64();
    eprintln!(
        "{}: {} episodes, {} steps, {} update rounds (ratio {:.1} steps/round), policy lag mean {:.2} max {}, in {:.1} s{}",
        run_dir.root.display(),
        summary.episodes,
        summary.steps,
        summary.update_rounds,
        summary.steps as f64 / summary.update_rounds.max(1) as f64,
        summary.lag_mean,
        summary.lag_max,
        secs,
        if summary.interrupted.is_some() {
            " (interrupted; final checkpoint written)"
        } else {
            ""
        }
    );
    Ok(match summary.interrupted {
        Some(signal) => ExitCode::from(signal.exit_code()),
        None => ExitCode::SUCCESS,
    })
}

/// Lets the child processes inherit the run directory's lock (Rust opens files close-on-exec).
fn inherited_by_children(lock: &RunLock) -> Result<()> {
    use nix::fcntl::{FcntlArg, FdFlag, fcntl};
    fcntl(&lock.file, FcntlArg::F_SETFD(FdFlag::empty()))
        .context("cannot pass the run directory's lock to the child processes")?;
    Ok(())
}

/// The learner state of an inproc run: new, or resumed from the newest checkpoint.
fn learner_core(file: &ConfigFile, run_dir: &RunDir, resume: bool) -> Result<LearnerCore> {
    let options = CoreOptions {
        checkpoint_replay: file.deploy.checkpoint_replay,
        learner_threads: file.deploy.learner_threads,
        cores: file.deploy.cores.clone(),
    };
    if !resume {
        return Ok(LearnerCore::new(
            file.run.clone(),
            run_dir.clone(),
            options,
        )?);
    }
    Ok(LearnerCore::resume_newest(run_dir.clone(), options)?.0)
}
