//! The learner process: consume transition batches from the actors over iceoryx2, run the update
//! rounds, publish weights and credits, report status to launch.
//!
//! Loop: wait (blocking, with a timeout) for actor events, handing HELLOs to the protocol; drain the
//! transition subscriber, consuming each batch straight from shared memory; then tell the protocol
//! the drain is done and time has passed. What to send and when (weights, credits, ACKs, status, the
//! stop) is decided by [`LearnerProtocol`](crate::protocol::LearnerProtocol); this file only turns
//! iceoryx2 events into its events and its actions into sends.

use std::path::Path;
use std::time::{Duration, Instant};

use ::ipc::{
    self, ControlV1, IpcContext, IpcError, MAX_ACTORS, StatusV1, TransitionBatchV1, WeightsV1,
    event,
};
use common::config::ConfigFile;
use common::error::CommonError;
use common::run_dir::RunDir;
use common::transition::TransitionLayout;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use crate::core::{CoreOptions, LearnerCore};
pub use crate::protocol::LearnerExit;
use crate::protocol::{Action, CreditRule, Event, LearnerProgress, LearnerProtocol};

/// Why the learner process failed.
#[derive(Debug, thiserror::Error)]
pub enum LearnerError {
    /// The run's config, a checkpoint, the replay buffer or a CSV could not be read or written.
    #[error(transparent)]
    Common(#[from] CommonError),
    /// An iceoryx2 operation failed (a service, a port, a loan, a send).
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// An actor sent a batch that does not fit this run (an actor id out of range, records of another
    /// length).
    #[error("{0}")]
    Protocol(String),
}

/// Starts or resumes the run in `run_dir` (its config.toml is read) and serves it to the end.
pub fn run(run_dir: &Path, resume: bool) -> Result<LearnerExit, LearnerError> {
    let run_dir = RunDir::new(run_dir);
    let file = ConfigFile::load(&run_dir.config())?;
    let deploy = &file.deploy;
    let mut core = load_core(&run_dir, &file, resume)?;
    let rule = if deploy.lockstep {
        CreditRule::Lockstep {
            update_every: file.run.maddpg.update_every,
        }
    } else {
        CreditRule::Window {
            max_ahead: deploy.max_ahead_steps(&file.run),
        }
    };
    let mut protocol = LearnerProtocol::new(rule, progress_of(&core));

    let node = ipc::node(&deploy.run_id, "learner")?;
    let listener = ipc::open_actor_events(&node)?
        .listener_builder()
        .create()
        .ipc("actor-events listener")?;
    let mut ports = Ports::open(&node, &core)?;
    ports.perform(&core, protocol.start())?;
    let exit = loop {
        let mut hellos = Vec::new();
        let interrupted = node.wait(Duration::ZERO).is_err()
            || listener
                .timed_wait(
                    |activation| hellos.push(activation.id.as_value()),
                    Duration::from_millis(20),
                )
                .is_err();
        if interrupted {
            core.interrupt()?;
            // best effort: the final checkpoint is written, the actors may be gone already
            for action in protocol.on_event(Event::Interrupted) {
                let _ = ports.perform(&core, vec![action]);
            }
            break LearnerExit::Interrupted;
        }
        for id in hellos {
            if (event::HELLO..event::HELLO + MAX_ACTORS).contains(&id) {
                protocol.on_event(Event::Hello {
                    actor: id - event::HELLO,
                });
            }
        }
        drain_transitions(&mut core, &mut protocol, &mut ports)?;
        if let Some(exit) = protocol.exit() {
            break exit;
        }
        ports.perform(&core, protocol.on_event(Event::Drained))?;
        let now = Instant::now();
        ports.perform(&core, protocol.on_event(Event::Tick { now }))?;
    };
    // The per-actor tally, beside each actor's own count of what it sent (docs/reliability.md).
    eprintln!("learner: {}", core.receipts());
    // Give subscribers a moment to read the final values before the services go away.
    std::thread::sleep(Duration::from_millis(200));
    Ok(exit)
}

/// Consumes the batches that have arrived (until the protocol says the run ends) and performs
/// what the protocol answers to each.
fn drain_transitions(
    core: &mut LearnerCore,
    protocol: &mut LearnerProtocol,
    ports: &mut Ports,
) -> Result<(), LearnerError> {
    while protocol.exit().is_none()
        && let Some(sample) = ports.subscriber.receive().ipc("receive transitions")?
    {
        let header: TransitionBatchV1 = *sample.user_header();
        let actor = header.actor_id as usize;
        if actor >= MAX_ACTORS
            || header.record_len as usize != TransitionLayout::for_run(core.config()).len()
        {
            return Err(LearnerError::Protocol(format!(
                "a batch from actor {actor} with records of {} floats does not match this run",
                header.record_len
            )));
        }
        let outcome = core.consume(&header, sample.payload())?;
        drop(sample);
        let actions = protocol.on_event(Event::Consumed {
            actor,
            actor_steps: header.actor_steps,
            progress: progress_of(core),
            finished: outcome.finished,
        });
        ports.perform(core, actions)?;
    }
    Ok(())
}

/// The run's learner core: new, or resumed from the newest checkpoint (and the saved replay buffer).
fn load_core(
    run_dir: &RunDir,
    file: &ConfigFile,
    resume: bool,
) -> Result<LearnerCore, LearnerError> {
    let deploy = &file.deploy;
    let options = CoreOptions {
        checkpoint_replay: deploy.checkpoint_replay,
        learner_threads: deploy.learner_threads,
        cores: deploy.cores.clone(),
    };
    if resume {
        Ok(LearnerCore::resume_newest(run_dir.clone(), options)?.0)
    } else {
        Ok(LearnerCore::new(
            file.run.clone(),
            run_dir.clone(),
            options,
        )?)
    }
}

fn progress_of(core: &LearnerCore) -> LearnerProgress {
    LearnerProgress {
        steps: core.learner().steps(),
        weights_version: core.weights_version(),
    }
}

type Ipc = iceoryx2::service::ipc::Service;

/// The learner's iceoryx2 ports, which perform the protocol's actions.
struct Ports {
    subscriber: Subscriber<Ipc, [f32], TransitionBatchV1>,
    weights: Publisher<Ipc, [f32], WeightsV1>,
    control: Publisher<Ipc, ControlV1, ()>,
    status: Publisher<Ipc, StatusV1, ()>,
    notifier: Notifier<Ipc>,
    /// The weights message payload, reused.
    params: Vec<f32>,
}

impl std::fmt::Debug for Ports {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ports").finish_non_exhaustive()
    }
}

impl Ports {
    fn open(node: &ipc::IpcNode, core: &LearnerCore) -> Result<Self, IpcError> {
        let params_len = core
            .learner()
            .actors()
            .map(|a| a.params().len())
            .sum::<usize>();
        Ok(Self {
            subscriber: ipc::open_transitions(node)?
                .subscriber_builder()
                .buffer_size(8)
                .create()
                .ipc("transitions subscriber")?,
            weights: ipc::open_weights(node)?
                .publisher_builder()
                .initial_max_slice_len(params_len)
                .create()
                .ipc("weights publisher")?,
            control: ipc::open_control(node)?
                .publisher_builder()
                .create()
                .ipc("control publisher")?,
            status: ipc::open_status(node)?
                .publisher_builder()
                .create()
                .ipc("status publisher")?,
            notifier: ipc::open_learner_events(node)?
                .notifier_builder()
                .create()
                .ipc("learner-events notifier")?,
            params: Vec::with_capacity(params_len),
        })
    }

    fn perform(&mut self, core: &LearnerCore, actions: Vec<Action>) -> Result<(), IpcError> {
        for action in actions {
            match action {
                Action::PublishWeights => self.publish_weights(core)?,
                Action::ConnectNewPorts => {
                    self.subscriber
                        .update_connections()
                        .ipc("connect new actors")?;
                    self.refresh_connections()?;
                }
                Action::SendControl(ctrl) => {
                    self.control.send_copy(ctrl).ipc("send control")?;
                    self.notify(event::CONTROL, "notify control")?;
                }
                Action::Ack => self.notify(event::ACK, "ack")?,
                Action::SendStatus { beat, done } => {
                    self.status
                        .send_copy(status_of(core, beat, done))
                        .ipc("send status")?;
                    self.notify(event::STATUS, "notify status")?;
                }
                Action::RefreshConnections => self.refresh_connections()?,
            }
        }
        Ok(())
    }

    fn publish_weights(&mut self, core: &LearnerCore) -> Result<(), IpcError> {
        core.actor_params(&mut self.params);
        let mut sample = self
            .weights
            .loan_slice_uninit(self.params.len())
            .ipc("loan weights")?;
        *sample.user_header_mut() = WeightsV1 {
            version: core.weights_version(),
            update_rounds: core.learner().update_rounds(),
            steps: core.learner().steps(),
            episodes: core.episodes(),
            // every acting network has the same shape (docs/schemes.md, "Weights")
            params_per_actor: (self.params.len() / common::seating::n_acting(core.config())) as u64,
        };
        sample
            .write_from_slice(&self.params)
            .send()
            .ipc("send weights")?;
        Ok(())
    }

    /// Late subscribers of weights and control receive the newest values at once.
    fn refresh_connections(&self) -> Result<(), IpcError> {
        self.weights
            .update_connections()
            .ipc("weights to new subscribers")?;
        self.control
            .update_connections()
            .ipc("control to new subscribers")
    }

    fn notify(&self, id: usize, what: &str) -> Result<(), IpcError> {
        self.notifier
            .notify_with_custom_event_id(EventId::new(id))
            .map(|_| ())
            .ipc(what)
    }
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
