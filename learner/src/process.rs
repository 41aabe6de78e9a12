//! The learner process: consume transition batches from the actors over iceoryx2, run the update
//! rounds, publish weights and credits, report status to launch.
//!
//! Loop: wait (blocking, with a timeout) for actor events; on HELLO connect the new publisher and ACK;
//! drain the transition subscriber, consuming each batch straight from shared memory; after update
//! rounds publish the new weights, then the credits (so an actor that sees new credit already finds
//! the weights it must act with). Credits: actor i may have sent `consumed_i + max_ahead` steps; in
//! lockstep, the credits of all actors together stop at the next update boundary and move on only
//! after the round's weights are out.

use std::path::Path;
use std::time::{Duration, Instant};

use common::checkpoint::Checkpoint;
use common::config::ConfigFile;
use common::error::CommonError;
use common::ipc::{
    self, ControlV1, IpcContext, IpcError, MAX_ACTORS, StatusV1, TransitionBatchV1, WeightsV1,
    event,
};
use common::run_dir::RunDir;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use crate::core::{CoreOptions, LearnerCore};
use crate::replay::Replay;
use common::transition::TransitionLayout;

/// How the learner process ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LearnerExit {
    /// The episode budget was spent.
    Finished,
    /// SIGINT or SIGTERM: a final checkpoint was written.
    Interrupted,
}

#[derive(Debug, thiserror::Error)]
pub enum LearnerError {
    #[error(transparent)]
    Common(#[from] CommonError),
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error("{0}")]
    Protocol(String),
}

/// Starts or resumes the run in `run_dir` (its config.toml is read) and serves it to the end.
pub fn run(run_dir: &Path, resume: bool) -> Result<LearnerExit, LearnerError> {
    let run_dir = RunDir::new(run_dir);
    let file = ConfigFile::load(&run_dir.config())?;
    let deploy = &file.deploy;
    let options = CoreOptions {
        checkpoint_replay: deploy.checkpoint_replay,
    };
    let mut core = if resume {
        let path = Checkpoint::latest_in(&run_dir.root)?.ok_or_else(|| {
            LearnerError::Protocol(format!(
                "{}: no checkpoint to resume from",
                run_dir.root.display()
            ))
        })?;
        let checkpoint = Checkpoint::load(&path)?;
        let replay = if deploy.checkpoint_replay && run_dir.replay().exists() {
            let layout = TransitionLayout::new(&checkpoint.config.env);
            Some(Replay::load(
                &run_dir.replay(),
                layout,
                checkpoint.progress.episodes,
            )?)
        } else {
            None
        };
        LearnerCore::resume(checkpoint, replay, run_dir.clone(), options)?
    } else {
        LearnerCore::new(file.run.clone(), run_dir.clone(), options)?
    };
    let window = deploy.max_ahead_steps(&file.run);
    let lockstep = deploy.lockstep;
    let update_every = file.run.maddpg.update_every;

    let node = ipc::node(&deploy.run_id, "learner")?;
    let transitions = ipc::open_transitions(&node)?;
    let weights_service = ipc::open_weights(&node)?;
    let control_service = ipc::open_control(&node)?;
    let status_service = ipc::open_status(&node)?;
    let actor_events = ipc::open_actor_events(&node)?;
    let learner_events = ipc::open_learner_events(&node)?;
    let subscriber = transitions
        .subscriber_builder()
        .buffer_size(8)
        .create()
        .ipc("transitions subscriber")?;
    let params_len = core
        .learner()
        .actors()
        .map(|a| a.params().len())
        .sum::<usize>();
    let weights = weights_service
        .publisher_builder()
        .initial_max_slice_len(params_len)
        .create()
        .ipc("weights publisher")?;
    let control = control_service
        .publisher_builder()
        .create()
        .ipc("control publisher")?;
    let status = status_service
        .publisher_builder()
        .create()
        .ipc("status publisher")?;
    let listener = actor_events
        .listener_builder()
        .create()
        .ipc("actor-events listener")?;
    let notifier = learner_events
        .notifier_builder()
        .create()
        .ipc("learner-events notifier")?;

    let mut params = Vec::with_capacity(params_len);
    let publish_weights = |core: &LearnerCore, params: &mut Vec<f32>| -> Result<(), IpcError> {
        core.actor_params(params);
        let mut sample = weights
            .loan_slice_uninit(params.len())
            .ipc("loan weights")?;
        *sample.user_header_mut() = WeightsV1 {
            version: core.weights_version(),
            update_rounds: core.learner().update_rounds(),
            steps: core.learner().steps(),
            episodes: core.episodes(),
            // every acting network has the same shape (docs/schemes.md, "Weights")
            params_per_actor: (params.len() / common::seating::n_acting(core.config())) as u64,
        };
        sample.write_from_slice(params).send().ipc("send weights")?;
        Ok(())
    };
    publish_weights(&core, &mut params)?;

    let mut ctrl = ControlV1 {
        weights_version: core.weights_version(),
        ..ControlV1::default()
    };
    // Steps consumed from each actor (its own counter, from the batch headers).
    let mut consumed = [0u64; MAX_ACTORS];
    let mut beat = 0u64;
    let mut last_status = Instant::now() - Duration::from_secs(10);
    let mut control_dirty = true;
    let grant = |ctrl: &mut ControlV1, consumed: &[u64; MAX_ACTORS], core: &LearnerCore| {
        let connected: Vec<usize> = (0..MAX_ACTORS)
            .filter(|&i| ctrl.connected[i] == 1)
            .collect();
        if lockstep {
            // Together, exactly up to the next update boundary, granted to one actor in turn (with one
            // actor this is the serial loop); nothing more until those steps are consumed.
            let to_boundary = update_every - core.learner().steps() % update_every;
            let outstanding: u64 = connected
                .iter()
                .map(|&i| ctrl.credit[i].saturating_sub(consumed[i]))
                .sum();
            if outstanding == 0 {
                if let Some(&i) = connected
                    .get((core.learner().steps() / update_every) as usize % connected.len().max(1))
                {
                    ctrl.credit[i] = consumed[i] + to_boundary;
                }
            }
        } else {
            for &i in &connected {
                ctrl.credit[i] = consumed[i] + window;
            }
        }
    };

    let exit = loop {
        if node.wait(Duration::ZERO).is_err() {
            core.interrupt()?;
            break LearnerExit::Interrupted;
        }
        let mut hellos = Vec::new();
        let wait = listener.timed_wait(
            |activation| {
                let id = activation.id.as_value();
                if (event::HELLO..event::HELLO + MAX_ACTORS).contains(&id) {
                    hellos.push(id - event::HELLO);
                }
            },
            Duration::from_millis(20),
        );
        if wait.is_err() {
            core.interrupt()?;
            break LearnerExit::Interrupted;
        }
        while let Some(sample) = subscriber.receive().ipc("receive transitions")? {
            let header: TransitionBatchV1 = *sample.user_header();
            let actor = header.actor_id as usize;
            if actor >= MAX_ACTORS
                || header.record_len as usize != TransitionLayout::new(&core.config().env).len()
            {
                return Err(LearnerError::Protocol(format!(
                    "a batch from actor {actor} with records of {} floats does not match this run",
                    header.record_len
                )));
            }
            let outcome = core.consume(&header, sample.payload())?;
            drop(sample);
            consumed[actor] = consumed[actor].max(header.actor_steps);
            control_dirty = true;
            if outcome.rounds > 0 {
                // publish before consuming more, so that lockstep actors never act on stale weights
                publish_weights(&core, &mut params)?;
            }
            if core.is_finished() {
                break;
            }
        }
        if core.is_finished() {
            ctrl.stop = 1;
            ctrl.weights_version = core.weights_version();
            control.send_copy(ctrl).ipc("send stop")?;
            status
                .send_copy(status_of(&core, beat + 1, true))
                .ipc("send final status")?;
            notifier
                .notify_with_custom_event_id(EventId::new(event::CONTROL))
                .ipc("notify stop")?;
            notifier
                .notify_with_custom_event_id(EventId::new(event::STATUS))
                .ipc("notify status")?;
            break LearnerExit::Finished;
        }
        // HELLOs after the drain: a respawned actor's predecessor's batches are consumed first.
        if !hellos.is_empty() {
            subscriber.update_connections().ipc("connect new actors")?;
            weights
                .update_connections()
                .ipc("weights to new subscribers")?;
            control
                .update_connections()
                .ipc("control to new subscribers")?;
            for actor in hellos {
                // A (re)started actor counts its steps from zero.
                ctrl.connected[actor] = 1;
                consumed[actor] = 0;
                ctrl.credit[actor] = 0;
            }
            grant(&mut ctrl, &consumed, &core);
            ctrl.weights_version = core.weights_version();
            control.send_copy(ctrl).ipc("send control")?;
            notifier
                .notify_with_custom_event_id(EventId::new(event::CONTROL))
                .ipc("notify control")?;
            notifier
                .notify_with_custom_event_id(EventId::new(event::ACK))
                .ipc("ack")?;
            control_dirty = false;
        }
        if control_dirty {
            grant(&mut ctrl, &consumed, &core);
            ctrl.weights_version = core.weights_version();
            control.send_copy(ctrl).ipc("send control")?;
            notifier
                .notify_with_custom_event_id(EventId::new(event::CONTROL))
                .ipc("notify control")?;
            control_dirty = false;
        }
        if last_status.elapsed() > Duration::from_millis(250) {
            beat += 1;
            status
                .send_copy(status_of(&core, beat, false))
                .ipc("send status")?;
            notifier
                .notify_with_custom_event_id(EventId::new(event::STATUS))
                .ipc("notify status")?;
            // late joiners get the newest weights and control at once
            weights
                .update_connections()
                .ipc("weights to new subscribers")?;
            control
                .update_connections()
                .ipc("control to new subscribers")?;
            last_status = Instant::now();
        }
    };
    if exit == LearnerExit::Interrupted {
        ctrl.stop = 1;
        let _ = control.send_copy(ctrl);
        let _ = status.send_copy(status_of(&core, beat + 1, false));
        let _ = notifier.notify_with_custom_event_id(EventId::new(event::CONTROL));
        let _ = notifier.notify_with_custom_event_id(EventId::new(event::STATUS));
    }
    // The per-actor tally, beside each actor's own count of what it sent (docs/reliability.md).
    eprintln!("learner: {}", core.receipts());
    // Give subscribers a moment to read the final values before the services go away.
    std::thread::sleep(Duration::from_millis(200));
    Ok(exit)
}

fn status_of(core: &LearnerCore, beat: u64, done: bool) -> StatusV1 {
    StatusV1 {
        episodes: core.episodes(),
        target_episodes: core.config().train.episodes,
        steps: core.learner().steps(),
        update_rounds: core.learner().update_rounds(),
        weights_version: core.weights_version(),
        lag_mean: core.lag().mean(),
        lag_max: core.lag().max,
        recent_reward: core.recent_reward(),
        beat,
        done: u32::from(done),
        _pad: 0,
    }
}
