//! The evaluator process: follows the learner, records from the checkpoints of its marks a
//! deterministic evaluation every `eval_every` episodes (eval.csv) and probes with readouts every
//! `probe_every` episodes (readout.csv; [`crate::training_recorder`]), and when training ends evaluates the
//! final checkpoint with the code of `intentions evaluate`: `final_eval_episodes` episodes, the Sheldon
//! grid, probes and readouts (eval-final.json, probes.npz, readout.npz, figures/), then
//! `evaluator.json` with the time each part took.

use std::path::Path;
use std::time::{Duration, Instant};

use common::checkpoint::Checkpoint;
use common::config::ConfigFile;
use common::error::CommonError;
use common::run_dir::RunDir;
use ipc::{self, ControlV1, IpcContext, IpcError};
use serde::{Deserialize, Serialize};

use crate::error::EvalError;
use crate::evaluate_command::{Request, Source};
use crate::training_recorder::TrainingRecorder;

/// Why the evaluator process failed.
#[derive(Debug, thiserror::Error)]
pub enum EvaluatorError {
    /// The run's config or a checkpoint could not be read, or a file not written.
    #[error(transparent)]
    Common(#[from] CommonError),
    /// An iceoryx2 operation failed (a service, a port, a receive).
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The learner's node is dead before the run finished, or it stopped without a checkpoint.
    #[error("the learner is gone ({0})")]
    LearnerGone(String),
    /// An evaluation, probe recording, readout or figure failed.
    #[error(transparent)]
    Eval(#[from] EvalError),
}

/// How the evaluator ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EvaluatorExit {
    /// The final evaluation is written.
    Finished,
    /// SIGINT/SIGTERM, or the learner was interrupted: no final evaluation.
    Interrupted,
}

impl From<EvaluatorExit> for ipc::process::ProcessEnd {
    fn from(exit: EvaluatorExit) -> Self {
        match exit {
            EvaluatorExit::Finished => Self::Finished,
            EvaluatorExit::Interrupted => Self::Interrupted,
        }
    }
}

/// What the evaluator spent its time on (`RUN/evaluator.json`): the cost of the evaluation work during
/// training, reported apart from the learner's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EvaluatorTimes {
    /// Periodic deterministic evaluations (eval.csv).
    pub periodic_eval_seconds: f64,
    /// Probes and readouts during training (readout.csv).
    pub training_readout_seconds: f64,
    /// The final evaluation, Sheldon grid, probes, readout and figures.
    pub final_seconds: f64,
    /// Whether the evaluator ran at idle priority (it shared the learner's core).
    pub idle_priority: bool,
    /// CPU time (user + system) of the evaluator process when the file was written: what its work
    /// cost, unlike the wall times above, which at idle priority include the waits for the learner.
    #[serde(default)]
    pub cpu_seconds: f64,
}

impl EvaluatorTimes {
    /// The times of the run in `run_dir`, when its evaluator wrote them.
    pub fn read(run_dir: &Path) -> Option<Self> {
        let bytes = std::fs::read(run_dir.join("evaluator.json")).ok()?;
        serde_json::from_slice(&bytes).ok()
    }
}

/// Follows the run in `run_dir` until the learner says stop (or its final checkpoint is on disk), then
/// evaluates the final checkpoint; [`EvaluatorExit::Interrupted`] on SIGINT/SIGTERM or when training
/// did not finish.
pub fn run(run_dir: &Path) -> Result<EvaluatorExit, EvaluatorError> {
    let run_dir = RunDir::new(run_dir);
    let file = ConfigFile::load(&run_dir.config())?;
    let (run, deploy) = (&file.run, &file.deploy);
    // Sharing the learner's core (one core for the whole run), the evaluator takes only the time the
    // learner and the actors leave: it works from the checkpoints, so lagging behind costs nothing.
    let idle_priority = deploy.cores.len() == 1;
    if idle_priority {
        common::fsutil::set_idle_priority()?;
    }
    let node = ipc::node(&deploy.run_id, "evaluator")?;
    let weights = ipc::open_weights(&node)?
        .subscriber_builder()
        .create()
        .ipc("weights subscriber")?;
    let control = ipc::open_control(&node)?
        .subscriber_builder()
        .create()
        .ipc("control subscriber")?;
    let listener = ipc::open_learner_events(&node)?
        .listener_builder()
        .create()
        .ipc("learner-events listener")?;
    let mut recorder = TrainingRecorder::new(file.clone(), &run_dir.root)?;
    let mut ctrl = ControlV1::default();
    let mut last_heard = Instant::now();
    loop {
        if node.wait(Duration::ZERO).is_err() {
            return Ok(EvaluatorExit::Interrupted);
        }
        let _ = listener.timed_wait(|_| {}, Duration::from_millis(200));
        let mut heard = false;
        while let Some(sample) = control.receive().ipc("receive control")? {
            ctrl = *sample.payload();
            heard = true;
        }
        // The weights only say the learner is alive and moving: the work is done from checkpoints.
        while weights.receive().ipc("receive weights")?.is_some() {
            heard = true;
        }
        recorder.poll()?;
        if ctrl.stop == 1 {
            break;
        }
        if heard {
            last_heard = Instant::now();
        } else if last_heard.elapsed() > Duration::from_secs(2) {
            if !ipc::node_alive(&deploy.run_id, "learner") {
                // A short run can end before the learner's control publisher connected this
                // subscriber, so the stop never arrives: a final checkpoint on disk says it finished.
                let finished = match Checkpoint::latest_in(&run_dir.root)? {
                    Some(path) => Checkpoint::load(&path)?.progress.episodes >= run.train.episodes,
                    None => false,
                };
                if finished {
                    break;
                }
                return Err(EvaluatorError::LearnerGone("its node is dead".into()));
            }
            last_heard = Instant::now();
        }
    }
    finish(&file, &run_dir, &mut recorder, idle_priority)
}

/// After training: the marks not yet recorded, then the final evaluation of a finished run, and the
/// evaluator's times.
fn finish(
    file: &ConfigFile,
    run_dir: &RunDir,
    recorder: &mut TrainingRecorder,
    idle_priority: bool,
) -> Result<EvaluatorExit, EvaluatorError> {
    // The marks the learner passed while this process waited for the core.
    recorder.poll()?;
    // The learner writes its final checkpoint before it says stop; an interrupted run's checkpoint is
    // not the end of training, so only a finished run gets the final evaluation.
    let path = Checkpoint::latest_in(&run_dir.root)?
        .ok_or_else(|| EvaluatorError::LearnerGone("it stopped without a checkpoint".into()))?;
    let checkpoint = Checkpoint::load(&path)?;
    let mut times = EvaluatorTimes {
        periodic_eval_seconds: recorder.eval_seconds,
        training_readout_seconds: recorder.probe_seconds,
        final_seconds: 0.0,
        idle_priority,
        cpu_seconds: 0.0,
    };
    if checkpoint.progress.episodes < file.run.train.episodes {
        write_times(run_dir, &times)?;
        return Ok(EvaluatorExit::Interrupted);
    }
    let started = Instant::now();
    final_analysis(file, run_dir, checkpoint)?;
    times.final_seconds = started.elapsed().as_secs_f64();
    write_times(run_dir, &times)?;
    Ok(EvaluatorExit::Finished)
}

/// The paper's evaluation of the final checkpoint, with the code of `intentions evaluate`:
/// eval-final.json (its JSON: the metrics, and `sheldon` rows when the grid ran), and with
/// `final_probes` probes.npz, readout.npz and the figures; then the readout-over-training figure.
fn final_analysis(
    file: &ConfigFile,
    run_dir: &RunDir,
    checkpoint: Checkpoint,
) -> Result<(), EvaluatorError> {
    let analysis = &file.deploy.analysis;
    let request = Request {
        seed: checkpoint.config.train.seed,
        source: Source::Checkpoint(Box::new(checkpoint)),
        episodes: file.deploy.final_eval_episodes,
        sheldon: analysis.final_sheldon,
        probe: analysis.final_probes,
        readout: analysis.final_probes,
        intervene: None,
        partners: None,
        out: run_dir.root.clone(),
    };
    let outcome = crate::evaluate_command::run(&request)?.relative_to(&run_dir.root);
    let json = serde_json::to_string_pretty(&outcome).expect("an outcome always serialises");
    common::fsutil::write_atomic(&run_dir.final_eval(), json.as_bytes())?;
    let csv = run_dir.readout_csv();
    if csv.is_file() {
        let figure = analysis::figures::figure_path(&run_dir.root, "readout-training.png")
            .map_err(EvalError::from)?;
        analysis::figures::readout_training_figure(&csv, &figure).map_err(EvalError::from)?;
    }
    Ok(())
}

fn write_times(run_dir: &RunDir, times: &EvaluatorTimes) -> Result<(), EvaluatorError> {
    let times = EvaluatorTimes {
        cpu_seconds: common::fsutil::process_cpu_seconds(),
        ..*times
    };
    let json = serde_json::to_string_pretty(&times).expect("times always serialise");
    common::fsutil::write_atomic(&run_dir.root.join("evaluator.json"), json.as_bytes())?;
    Ok(())
}
