//! `intentions train`: resolve and validate the configuration, prepare the run directory, then run
//! the chosen transport.

use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use common::checkpoint::Checkpoint;
use common::config::{
    AnalysisConfig, ConfigFile, DeployConfig, IntentionConfig, PopulationConfig, RunConfig, Scheme,
    SchemeOptions, SharedUpdates, ShuffleOrdering, TransportKind,
};
use common::run_dir::{RunDir, RunLock, default_run_dir};
use learner::core::{CoreOptions, LearnerCore};
use mpe::{EnvConfig, ObservationLayout};

use crate::cli::{OrderingArg, SharedUpdatesArg, TrainArgs, Transport};
use crate::progress::{Progress, Signals};
use crate::summary::TrainSummary;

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
    run.population = population(args, run.train.scheme)?;
    run.scheme_options = scheme_options(args);
    run.intention = intention(args.intention_weight)?;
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
    // the partners must be able to act beside the learners: checked before anything is written
    common::population::partner_actors(&run, Path::new("/")).context("--population")?;
    let file = ConfigFile {
        run,
        deploy: deploy_config(args),
    };
    file.validate()
        .context("the flags describe an invalid run")?;
    check_cores(&file.deploy.cores)?;
    Ok(file)
}

/// `--population` for `--scheme population` (required there, refused elsewhere).
fn population(args: &TrainArgs, scheme: Scheme) -> Result<Option<PopulationConfig>> {
    match (scheme, &args.population) {
        (Scheme::Population, None) => {
            bail!(
                "--scheme population needs --population RUN,… (the frozen partners' runs or checkpoints)"
            )
        }
        (Scheme::Population, Some(paths)) => Ok(Some(
            common::population::population_of(paths, args.population_learners)
                .context("--population")?,
        )),
        (_, Some(_)) => bail!("--population is only for --scheme population"),
        (_, None) => Ok(None),
    }
}

/// The intention objective of `--intention-weight W`: off for 0, on for a positive W.
pub fn intention(weight: f64) -> Result<Option<IntentionConfig>> {
    if weight == 0.0 {
        return Ok(None);
    }
    if !(weight > 0.0 && weight.is_finite()) {
        bail!("--intention-weight {weight}: must be a positive number, or 0 for off");
    }
    Ok(Some(IntentionConfig { weight }))
}

/// The schemes' options of the flags.
fn scheme_options(args: &TrainArgs) -> SchemeOptions {
    SchemeOptions {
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
    }
}

/// How the run is deployed: processes, cores, evaluation and analysis, with a new run id.
fn deploy_config(args: &TrainArgs) -> DeployConfig {
    let transport = match args.transport {
        Transport::Iceoryx2 => TransportKind::Iceoryx2,
        Transport::Inproc => TransportKind::Inproc,
    };
    DeployConfig {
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
    }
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
    let OpenedRun {
        file,
        run_dir,
        lock,
        resume,
    } = match &args.resume {
        Some(dir) => open_resume(&args, RunDir::new(dir))?,
        None => open_new(&args)?,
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
    final_line(&run_dir, &summary, started.elapsed().as_secs_f64());
    Ok(match summary.interrupted {
        Some(signal) => ExitCode::from(signal.exit_code()),
        None => ExitCode::SUCCESS,
    })
}

/// A run directory claimed for training, with its configuration.
struct OpenedRun {
    /// The configuration, as written to `config.toml`.
    file: ConfigFile,
    /// Where the run goes.
    run_dir: RunDir,
    /// The run directory's lock, held while the run trains.
    lock: RunLock,
    /// Whether the run continues from its newest checkpoint.
    resume: bool,
}

/// `--resume RUN_DIR`: its config.toml with a fresh run id (and `--cores`, if given), rewritten.
fn open_resume(args: &TrainArgs, run_dir: RunDir) -> Result<OpenedRun> {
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
    Ok(OpenedRun {
        file,
        run_dir,
        lock,
        resume: true,
    })
}

/// A new run: the flags' configuration in a new run directory (`--run-dir`, or the default one),
/// its population named relative to it.
fn open_new(args: &TrainArgs) -> Result<OpenedRun> {
    let mut file = config_from_args(args)?;
    let run_dir = RunDir::new(
        args.run_dir
            .clone()
            .unwrap_or_else(|| default_run_dir(file.run.train.scheme.name(), args.seed)),
    );
    let lock = run_dir.create(args.force)?;
    if let Some(population) = &file.run.population {
        file.run.population = Some(common::population::relative_to(population, &run_dir.root)?);
    }
    file.save(&run_dir.config())?;
    Ok(OpenedRun {
        file,
        run_dir,
        lock,
        resume: false,
    })
}

/// The run's last line on stderr: counters, the policy lag and the time.
fn final_line(run_dir: &RunDir, summary: &TrainSummary, secs: f64) {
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
