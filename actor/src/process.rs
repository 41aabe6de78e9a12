//! The actor process: step the environment with the newest weights it holds and publish batches of
//! transitions to the learner, within the credits the learner grants.
//!
//! The loop: take what arrived (weights, control messages) and hand it to the
//! [`ActorProtocol`](crate::protocol::ActorProtocol), then do what it says: wait for events, say
//! HELLO, ask whether the learner lives, or produce and send a batch (lossless; a send that cannot be
//! delivered for 2 s means the learner is gone). The first weights build the actor's core. The
//! handshake, the credits, liveness and the stop are the protocol's (see its module doc).

use std::path::Path;
use std::time::{Duration, Instant};

use ::ipc::{self, IpcContext, IpcError, WeightsV1, event};
use common::checkpoint::{Checkpoint, RolloutRngs, SavedRollout};
use common::config::ConfigFile;
use common::config::RunConfig;
use common::error::CommonError;
use common::run_dir::RunDir;
use iceoryx2::port::SendError;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use nn::Mlp;

use crate::core::ActorCore;
use crate::protocol::{Action, ActorProtocol, Event, LearnerGone};
use crate::rollout::Rollout;

/// Which actor to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ActorArgs {
    /// The actor's id (`--actor-id`, 0-based, below [`ipc::MAX_ACTORS`] and `deploy.actors`).
    pub actor_id: u32,
    /// How many times this actor slot has been started before (0 = first): a respawned actor draws
    /// from a fresh stream.
    pub generation: u64,
    /// Continue the rollout streams saved in the newest checkpoint (on `--resume`).
    pub resume: bool,
}

/// Why an actor process failed.
#[derive(Debug, thiserror::Error)]
pub enum ActorError {
    /// The run's config or checkpoint could not be read.
    #[error(transparent)]
    Common(#[from] CommonError),
    /// An iceoryx2 operation failed (a service, a port, a loan, a send).
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The learner is gone (dead, never came, or of another build): the run cannot go on from here.
    #[error("the learner is gone ({0})")]
    LearnerGone(LearnerGone),
}

/// How the actor ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActorExit {
    /// The learner said stop.
    Stopped,
    /// SIGINT or SIGTERM.
    Interrupted,
}

impl From<ActorExit> for ipc::process::ProcessEnd {
    fn from(exit: ActorExit) -> Self {
        match exit {
            ActorExit::Stopped => Self::Finished,
            ActorExit::Interrupted => Self::Interrupted,
        }
    }
}

/// Runs actor `args.actor_id` of the run in `run_dir` until the learner says stop, a signal arrives
/// (SIGINT/SIGTERM: [`ActorExit::Interrupted`]) or the learner is gone.
pub fn run(run_dir: &Path, args: ActorArgs) -> Result<ActorExit, ActorError> {
    let run_dir = RunDir::new(run_dir);
    let file = ConfigFile::load(&run_dir.config())?;
    let (run, deploy) = (&file.run, &file.deploy);
    let id = args.actor_id as usize;
    let node = ipc::node(&deploy.run_id, &format!("actor-{id}"))?;
    let max_batch = deploy.max_ahead_steps(run);
    let ports = Ports::open(&node, run, max_batch)?;
    let mut protocol = ActorProtocol::new(id, max_batch, Instant::now());
    // Built from the first weights (history 1: the learner's newest).
    let mut core: Option<ActorCore> = None;
    let mut stats = TransportStats::default();
    loop {
        if node.wait(Duration::ZERO).is_err() {
            return Ok(ActorExit::Interrupted);
        }
        while let Some(sample) = ports.weights.receive().ipc("receive weights")? {
            let header = *sample.user_header();
            match &mut core {
                None => core = Some(first_core(&run_dir, run, args, &header, sample.payload())?),
                Some(core) if header.version > core.weights_version() => {
                    core.set_weights(sample.payload(), header.version);
                }
                Some(_) => {}
            }
            protocol.on_event(Instant::now(), Event::Weights);
        }
        while let Some(sample) = ports.control.receive().ipc("receive control")? {
            protocol.on_event(Instant::now(), Event::Control(*sample.payload()));
        }
        let sent = core.as_ref().map_or(0, ActorCore::steps);
        match protocol.poll(Instant::now(), sent) {
            Action::Produce { steps } => {
                let core = core
                    .as_mut()
                    .expect("streaming begins after the first weights");
                ports.send_batch(core, steps, &deploy.run_id, &mut stats)?;
            }
            Action::Stop => {
                stats.report(id, sent);
                return Ok(ActorExit::Stopped);
            }
            Action::Fail(gone) => return Err(ActorError::LearnerGone(gone)),
            other => ports.perform(other, id, &deploy.run_id, &mut protocol)?,
        }
    }
}

type Ipc = iceoryx2::service::ipc::Service;

/// The actor's iceoryx2 ports, which perform the protocol's actions.
struct Ports {
    publisher: Publisher<Ipc, [f32], ipc::TransitionBatchV1>,
    weights: Subscriber<Ipc, [f32], WeightsV1>,
    control: Subscriber<Ipc, ipc::ControlV1, ()>,
    notifier: Notifier<Ipc>,
    listener: Listener<Ipc>,
    /// Floats per transition record.
    record_len: usize,
}

impl Ports {
    /// The ports of an actor of `run` that sends at most `max_batch` steps at a time.
    fn open(node: &ipc::IpcNode, run: &RunConfig, max_batch: u64) -> Result<Self, IpcError> {
        let record_len = common::transition::TransitionLayout::for_run(run).len();
        Ok(Self {
            publisher: ipc::open_transitions(node)?
                .publisher_builder()
                .initial_max_slice_len(max_batch as usize * record_len)
                .allocation_strategy(AllocationStrategy::PowerOfTwo)
                .backpressure_strategy(ipc::TRANSITION_BACKPRESSURE)
                .set_backpressure_handler(ipc::bounded_backpressure)
                .create()
                .ipc("transitions publisher")?,
            weights: ipc::open_weights(node)?
                .subscriber_builder()
                .create()
                .ipc("weights subscriber")?,
            control: ipc::open_control(node)?
                .subscriber_builder()
                .create()
                .ipc("control subscriber")?,
            notifier: ipc::open_actor_events(node)?
                .notifier_builder()
                .create()
                .ipc("actor-events notifier")?,
            listener: ipc::open_learner_events(node)?
                .listener_builder()
                .create()
                .ipc("learner-events listener")?,
            record_len,
        })
    }

    /// Performs a wait, a HELLO, forgetting events or a liveness check, and tells `protocol` what
    /// came of it.
    fn perform(
        &self,
        action: Action,
        id: usize,
        run_id: &str,
        protocol: &mut ActorProtocol,
    ) -> Result<(), IpcError> {
        match action {
            Action::Wait(timeout) => {
                let waited = wait(&self.listener, timeout);
                protocol.on_event(Instant::now(), waited);
            }
            Action::ForgetEvents => {
                let _ = self.listener.try_wait(|_| {});
            }
            Action::SayHello { wait: timeout } => {
                self.notifier
                    .notify_with_custom_event_id(EventId::new(event::HELLO + id))
                    .ipc("hello")?;
                let waited = wait(&self.listener, timeout);
                protocol.on_event(Instant::now(), waited);
            }
            Action::CheckLearner => {
                let alive = ipc::node_alive(run_id, "learner");
                protocol.on_event(Instant::now(), Event::LearnerAlive(alive));
            }
            Action::Produce { .. } | Action::Stop | Action::Fail(_) => {
                unreachable!("the actor's loop handles {action:?}")
            }
        }
        Ok(())
    }

    /// Produces `steps` steps with the newest weights straight into a loaned slice and sends them
    /// (lossless; a batch that cannot be delivered while the learner's node is gone ends the actor).
    fn send_batch(
        &self,
        core: &mut ActorCore,
        steps: u64,
        run_id: &str,
        stats: &mut TransportStats,
    ) -> Result<(), ActorError> {
        // New weights may have arrived together with the credit: the control message is sent after
        // the weights, so draining them again here makes a lockstep actor act on the newest ones.
        while let Some(sample) = self.weights.receive().ipc("receive weights")? {
            let header = *sample.user_header();
            if header.version > core.weights_version() {
                core.set_weights(sample.payload(), header.version);
            }
        }
        let t0 = Instant::now();
        let mut sample = self
            .publisher
            .loan_slice(steps as usize * self.record_len)
            .ipc("loan transitions")?;
        let t1 = Instant::now();
        let header = core.produce(sample.payload_mut());
        let t2 = Instant::now();
        *sample.user_header_mut() = header;
        let sent = sample.send();
        // A batch the bounded backpressure gave up on, or a broken connection, is the learner's death
        // when its node is gone; any other send error is this actor's own.
        if let Err(
            SendError::UnableToDeliver
            | SendError::ConnectionCorrupted
            | SendError::ConnectionError(_),
        ) = sent
            && !ipc::node_alive(run_id, "learner")
        {
            return Err(ActorError::LearnerGone(LearnerGone::Undeliverable));
        }
        sent.ipc("send transitions")?;
        self.notifier
            .notify_with_custom_event_id(EventId::new(event::DATA))
            .ipc("notify data")?;
        stats.batches += 1;
        stats.producing += t2 - t1;
        stats.transport += (t1 - t0) + t2.elapsed();
        Ok(())
    }
}

/// The actor's core, from the first weights the learner sent.
fn first_core(
    run_dir: &RunDir,
    run: &RunConfig,
    args: ActorArgs,
    header: &WeightsV1,
    params: &[f32],
) -> Result<ActorCore, ActorError> {
    let id = args.actor_id as usize;
    let shapes = learner_shapes(run);
    let per = header.params_per_actor as usize;
    if per != shapes.n_params() || params.len() != per * common::seating::n_acting(run) {
        return Err(ActorError::LearnerGone(LearnerGone::OtherShape));
    }
    let actors: Vec<Mlp> = params
        .chunks_exact(per)
        .map(|p| Mlp::from_params(shapes, p.to_vec()))
        .collect();
    let saved = if args.resume {
        saved_rollout(run_dir, id)?
    } else {
        None
    };
    let rngs = RolloutRngs::derive(run.train.seed, id as u64, args.generation);
    let rollout = Rollout::for_run(run, rngs, saved);
    // a population's frozen partners: loaded once from their checkpoints, never sent
    let partners = common::population::partner_actors(run, &run_dir.root)?;
    let mut core = ActorCore::new(args.actor_id, rollout, actors, partners);
    core.set_weights(params, header.version);
    Ok(core)
}

/// Where an actor's time goes: producing batches (acting and stepping) against moving them (loan,
/// send, notify). Printed to the actor's log when it stops.
#[derive(Debug, Default)]
struct TransportStats {
    batches: u64,
    producing: Duration,
    transport: Duration,
}

impl TransportStats {
    fn report(&self, id: usize, steps: u64) {
        let (p, t) = (self.producing.as_secs_f64(), self.transport.as_secs_f64());
        eprintln!(
            "actor {id}: {steps} steps in {} batches; producing {p:.3} s, transport {t:.3} s ({:.2} % of producing, {:.1} µs per batch)",
            self.batches,
            100.0 * t / p.max(1e-12),
            1e6 * t / self.batches.max(1) as f64
        );
    }
}

/// Waits up to `timeout` for learner events (none when interrupted: the caller's `node.wait` sees it).
fn wait(listener: &Listener<Ipc>, timeout: Duration) -> Event {
    let mut ids = Vec::new();
    let _ = listener.timed_wait(|activation| ids.push(activation.id.as_value()), timeout);
    Event::Waited {
        ack: ids.contains(&event::ACK),
        woken: !ids.is_empty(),
    }
}

fn learner_shapes(run: &common::config::RunConfig) -> nn::MlpShape {
    nn::MlpShape {
        input: run.env.obs_dim(),
        hidden: run.maddpg.hidden,
        output: mpe::ACTION_DIM,
    }
}

/// The rollout of actor `id` saved in the newest checkpoint (streams, pending seating, episode
/// boundary), if it has one.
fn saved_rollout(run_dir: &RunDir, id: usize) -> Result<Option<SavedRollout>, CommonError> {
    let Some(path) = Checkpoint::latest_in(&run_dir.root)? else {
        return Ok(None);
    };
    Ok(Checkpoint::load(&path)?.rngs.saved_rollout(id))
}
