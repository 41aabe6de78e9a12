//! The evaluator process: follows the learner's weights, evaluates the policy every `eval_every`
//! training episodes with deterministic actions into eval.csv, and when the learner stops evaluates
//! the final checkpoint on `final_eval_episodes` episodes into eval-final.json, with the same code
//! as `intentions evaluate`.

use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant};

use common::checkpoint::Checkpoint;
use common::config::ConfigFile;
use common::error::{CommonError, io_error};
use common::ipc::{self, ControlV1, IpcContext, IpcError};
use common::nn::{Mlp, MlpShape};
use common::policy::Policy;
use common::run_dir::RunDir;

use crate::evaluate::{EvalConfig, evaluate};

#[derive(Debug, thiserror::Error)]
pub enum EvaluatorError {
    #[error(transparent)]
    Common(#[from] CommonError),
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error("the learner is gone ({0})")]
    LearnerGone(String),
}

/// How the evaluator ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EvaluatorExit {
    /// The final evaluation is written.
    Finished,
    /// SIGINT/SIGTERM, or the learner was interrupted: no final evaluation.
    Interrupted,
}

pub const EVAL_CSV_HEADER: &str =
    "episodes,steps,weights_version,eval_episodes,all_covered,collisions_per_episode,mean_min_dist";

pub fn run(run_dir: &Path) -> Result<EvaluatorExit, EvaluatorError> {
    let run_dir = RunDir::new(run_dir);
    let file = ConfigFile::load(&run_dir.config())?;
    let (run, deploy) = (&file.run, &file.deploy);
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
    let shape = MlpShape {
        input: run.env.obs_dim(),
        hidden: run.maddpg.hidden,
        output: common::env::ACTION_DIM,
    };
    let csv_path = run_dir.eval_csv();
    let mut csv = if csv_path.exists() {
        std::fs::OpenOptions::new()
            .append(true)
            .open(&csv_path)
            .map_err(|e| io_error(&csv_path, e))?
    } else {
        let mut f = std::fs::File::create(&csv_path).map_err(|e| io_error(&csv_path, e))?;
        writeln!(f, "{EVAL_CSV_HEADER}").map_err(|e| io_error(&csv_path, e))?;
        f
    };
    let eval_config = |episodes: u64| EvalConfig {
        env: run.env,
        episodes,
        episode_len: run.train.episode_len,
        seed: run.train.seed,
        seating: common::seating::SeatingRule::evaluation(run),
    };
    // Set from the first weights: a resumed run does not re-evaluate the episode it resumed at.
    let mut next_mark: Option<u64> = None;
    let mut ctrl = ControlV1::default();
    let mut last_heard = Instant::now();
    let learner_stopped = loop {
        if node.wait(Duration::ZERO).is_err() {
            return Ok(EvaluatorExit::Interrupted);
        }
        let _ = listener.timed_wait(|_| {}, Duration::from_millis(200));
        let mut heard = false;
        while let Some(sample) = control.receive().ipc("receive control")? {
            ctrl = *sample.payload();
            heard = true;
        }
        let mut newest = None;
        while let Some(sample) = weights.receive().ipc("receive weights")? {
            newest = Some((*sample.user_header(), sample.payload().to_vec()));
            heard = true;
        }
        if let Some((header, params)) = newest {
            let mark = *next_mark.get_or_insert_with(|| {
                (header.episodes / deploy.eval_every + 1) * deploy.eval_every
            });
            if header.episodes >= mark {
                let per = header.params_per_actor as usize;
                let actors = params
                    .chunks_exact(per)
                    .map(|p| Mlp::from_params(shape, p.to_vec()))
                    .collect();
                let report = evaluate(&mut Policy::new(actors), &eval_config(deploy.eval_episodes));
                writeln!(
                    csv,
                    "{},{},{},{},{:.4},{:.4},{:.5}",
                    header.episodes,
                    header.steps,
                    header.version,
                    report.episodes,
                    report.all_covered,
                    report.collisions_per_episode,
                    report.mean_min_dist
                )
                .and_then(|()| csv.flush())
                .map_err(|e| io_error(&csv_path, e))?;
                next_mark = Some((header.episodes / deploy.eval_every + 1) * deploy.eval_every);
            }
        }
        if ctrl.stop == 1 {
            break true;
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
                    break true;
                }
                return Err(EvaluatorError::LearnerGone("its node is dead".into()));
            }
            last_heard = Instant::now();
        }
    };
    debug_assert!(learner_stopped);
    // The learner writes its final checkpoint before it says stop; an interrupted run's checkpoint is
    // not the end of training, so only a finished run gets the final evaluation.
    let path = Checkpoint::latest_in(&run_dir.root)?
        .ok_or_else(|| EvaluatorError::LearnerGone("it stopped without a checkpoint".into()))?;
    let checkpoint = Checkpoint::load(&path)?;
    if checkpoint.progress.episodes < run.train.episodes {
        return Ok(EvaluatorExit::Interrupted);
    }
    let mut policy = Policy::new(crate::session::acting_actors(&checkpoint));
    let report = evaluate(&mut policy, &eval_config(deploy.final_eval_episodes));
    let json = serde_json::to_string_pretty(&report).expect("a report always serialises");
    common::fsutil::write_atomic(&run_dir.final_eval(), json.as_bytes())?;
    Ok(EvaluatorExit::Finished)
}
