//! The actor process: step the environment with the newest weights it holds and publish batches of
//! transitions to the learner, within the credits the learner grants.
//!
//! Start-up: wait for the first weights, then the connection handshake of `iceoryx2.md` §2.4 (HELLO
//! until the learner's control message marks this actor connected), so that no batch is sent before the
//! learner's subscriber is attached. Then: take the newest weights and credits; produce at most
//! `credit − sent` steps; send them (lossless; a send that cannot be delivered for 2 s means the learner
//! is gone); wait for new credit when there is none.

use std::path::Path;
use std::time::{Duration, Instant};

use common::checkpoint::{Checkpoint, RolloutRngs};
use common::config::ConfigFile;
use common::error::CommonError;
use common::ipc::{self, ControlV1, IpcContext, IpcError, event};
use common::nn::Mlp;
use common::run_dir::RunDir;
use common::seating::{Seating, SeatingRule};
use iceoryx2::prelude::*;

use crate::core::ActorCore;
use crate::rollout::Rollout;

/// Which actor to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ActorArgs {
    pub actor_id: u32,
    /// How many times this actor slot has been started before (0 = first): a respawned actor draws
    /// from a fresh stream.
    pub generation: u64,
    /// Continue the rollout streams saved in the newest checkpoint (on `--resume`).
    pub resume: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum ActorError {
    #[error(transparent)]
    Common(#[from] CommonError),
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error("the learner is gone ({0})")]
    LearnerGone(String),
}

/// How the actor ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActorExit {
    /// The learner said stop.
    Stopped,
    /// SIGINT or SIGTERM.
    Interrupted,
}

/// How long an actor waits for the learner before it checks whether the learner still lives.
const LIVENESS_CHECK: Duration = Duration::from_secs(1);
/// How long an actor waits at start-up for the learner's node to appear.
const LEARNER_GRACE: Duration = Duration::from_secs(10);
/// How long an actor waits for the learner at start-up.
const STARTUP_TIMEOUT: Duration = Duration::from_secs(60);

pub fn run(run_dir: &Path, args: ActorArgs) -> Result<ActorExit, ActorError> {
    let run_dir = RunDir::new(run_dir);
    let file = ConfigFile::load(&run_dir.config())?;
    let (run, deploy) = (&file.run, &file.deploy);
    let id = args.actor_id as usize;
    let node = ipc::node(&deploy.run_id, &format!("actor-{id}"))?;
    let transitions = ipc::open_transitions(&node)?;
    let weights_service = ipc::open_weights(&node)?;
    let control_service = ipc::open_control(&node)?;
    let actor_events = ipc::open_actor_events(&node)?;
    let learner_events = ipc::open_learner_events(&node)?;
    let record_len = common::transition::TransitionLayout::new(&run.env).len();
    let max_batch = deploy.max_ahead_steps(run) as usize;
    let publisher = transitions
        .publisher_builder()
        .initial_max_slice_len(max_batch * record_len)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .backpressure_strategy(ipc::TRANSITION_BACKPRESSURE)
        .set_backpressure_handler(ipc::bounded_backpressure)
        .create()
        .ipc("transitions publisher")?;
    let weights = weights_service
        .subscriber_builder()
        .create()
        .ipc("weights subscriber")?;
    let control = control_service
        .subscriber_builder()
        .create()
        .ipc("control subscriber")?;
    let notifier = actor_events
        .notifier_builder()
        .create()
        .ipc("actor-events notifier")?;
    let listener = learner_events
        .listener_builder()
        .create()
        .ipc("learner-events listener")?;

    let learner_gone = |what: &str| ActorError::LearnerGone(what.to_owned());

    // 1. The first weights (history 1: the learner's newest).
    let started = Instant::now();
    let first = loop {
        if node.wait(Duration::ZERO).is_err() {
            return Ok(ActorExit::Interrupted);
        }
        if let Some(sample) = weights.receive().ipc("receive weights")? {
            break (*sample.user_header(), sample.payload().to_vec());
        }
        if started.elapsed() > STARTUP_TIMEOUT {
            return Err(learner_gone("no weights within 60 s of start-up"));
        }
        if started.elapsed() > LEARNER_GRACE && !ipc::node_alive(&deploy.run_id, "learner") {
            return Err(learner_gone("no live learner node"));
        }
        wait_ids(&listener, Duration::from_millis(50));
    };
    let shapes = learner_shapes(run);
    let per = first.0.params_per_actor as usize;
    if per != shapes.n_params() || first.1.len() != per * common::seating::n_acting(run) {
        return Err(learner_gone(
            "weights of another shape: is this the actor of another build or run?",
        ));
    }
    let actors: Vec<Mlp> = first
        .1
        .chunks_exact(per)
        .map(|p| Mlp::from_params(shapes, p.to_vec()))
        .collect();
    let saved = if args.resume {
        saved_rollout(&run_dir, id)?
    } else {
        None
    };
    let (rngs, seating) = match saved {
        Some((rngs, seating)) => (rngs, seating),
        None => (
            RolloutRngs::derive(run.train.seed, id as u64, args.generation),
            None,
        ),
    };
    let rule = SeatingRule::training(run);
    let rollout = Rollout::new(run.env, run.train.episode_len, rngs, rule, seating);
    let mut core = ActorCore::new(args.actor_id, rollout, actors);
    core.set_weights(&first.1, first.0.version);

    // 2. Handshake (iceoryx2.md §2.4): HELLO until an ACK arrives that was sent after our HELLO. The
    //    learner connects every publisher that exists when it handles a HELLO, so any such ACK means
    //    ours is attached. Pending events are drained first, so an older ACK cannot be mistaken.
    let _ = listener.try_wait(|_| {});
    let started = Instant::now();
    loop {
        if node.wait(Duration::ZERO).is_err() {
            return Ok(ActorExit::Interrupted);
        }
        notifier
            .notify_with_custom_event_id(EventId::new(event::HELLO + id))
            .ipc("hello")?;
        if wait_ids(&listener, Duration::from_millis(100)).contains(&event::ACK) {
            break;
        }
        // A short run can end before a late actor is connected: stop with it, do not wait it out.
        while let Some(sample) = control.receive().ipc("receive control")? {
            if sample.payload().stop == 1 {
                return Ok(ActorExit::Stopped);
            }
        }
        if started.elapsed() > LEARNER_GRACE && !ipc::node_alive(&deploy.run_id, "learner") {
            return Err(learner_gone("it ended before this actor was connected"));
        }
        if started.elapsed() > STARTUP_TIMEOUT {
            return Err(learner_gone("no handshake within 60 s"));
        }
    }
    // The learner sends this actor's fresh credits before the ACK.
    let mut ctrl = ControlV1::default();
    while let Some(sample) = control.receive().ipc("receive control")? {
        ctrl = *sample.payload();
    }

    // 3. Stream.
    let mut stats = TransportStats::default();
    let mut last_heard = Instant::now();
    loop {
        if node.wait(Duration::ZERO).is_err() {
            stats.report(id, core.steps());
            return Ok(ActorExit::Interrupted);
        }
        while let Some(sample) = weights.receive().ipc("receive weights")? {
            let header = *sample.user_header();
            if header.version > core.weights_version() {
                core.set_weights(sample.payload(), header.version);
            }
            last_heard = Instant::now();
        }
        while let Some(sample) = control.receive().ipc("receive control")? {
            ctrl = *sample.payload();
            last_heard = Instant::now();
        }
        if ctrl.stop == 1 {
            stats.report(id, core.steps());
            return Ok(ActorExit::Stopped);
        }
        let allowed = ctrl.credit[id].saturating_sub(core.steps()) as usize;
        if allowed == 0 {
            if wait_ids(&listener, Duration::from_millis(200)).is_empty()
                && last_heard.elapsed() > LIVENESS_CHECK
            {
                if !ipc::node_alive(&deploy.run_id, "learner") {
                    return Err(learner_gone("its node is dead"));
                }
                last_heard = Instant::now();
            }
            continue;
        }
        // New weights may have arrived together with the credit: the control message is sent after
        // the weights, so draining weights again here makes a lockstep actor act on the newest ones.
        while let Some(sample) = weights.receive().ipc("receive weights")? {
            let header = *sample.user_header();
            if header.version > core.weights_version() {
                core.set_weights(sample.payload(), header.version);
            }
        }
        // Zero-copy: the rollout writes its records straight into the loaned shared-memory slice.
        let t0 = Instant::now();
        let mut sample = publisher
            .loan_slice(allowed.min(max_batch) * record_len)
            .ipc("loan transitions")?;
        let t1 = Instant::now();
        let header = core.produce(sample.payload_mut());
        let t2 = Instant::now();
        *sample.user_header_mut() = header;
        if let Err(e) = sample.send() {
            if !ipc::node_alive(&deploy.run_id, "learner") {
                return Err(learner_gone(
                    "a batch could not be delivered and its node is dead",
                ));
            }
            return Err(ActorError::Ipc(IpcError {
                what: "send transitions".into(),
                detail: format!("{e:?}"),
            }));
        }
        notifier
            .notify_with_custom_event_id(EventId::new(event::DATA))
            .ipc("notify data")?;
        stats.batches += 1;
        stats.producing += t2 - t1;
        stats.transport += (t1 - t0) + t2.elapsed();
    }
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

/// The event ids that arrive within `timeout` (none when interrupted: the caller's `node.wait` sees it).
fn wait_ids(listener: &ipc::Listener, timeout: Duration) -> Vec<usize> {
    let mut ids = Vec::new();
    let _ = listener.timed_wait(|activation| ids.push(activation.id.as_value()), timeout);
    ids
}

fn learner_shapes(run: &common::config::RunConfig) -> common::nn::MlpShape {
    common::nn::MlpShape {
        input: run.env.obs_dim(),
        hidden: run.maddpg.hidden,
        output: common::env::ACTION_DIM,
    }
}

/// The rollout streams of actor `id` in the newest checkpoint, and its pending seating, if it has them.
fn saved_rollout(
    run_dir: &RunDir,
    id: usize,
) -> Result<Option<(RolloutRngs, Option<Seating>)>, CommonError> {
    let Some(path) = Checkpoint::latest_in(&run_dir.root)? else {
        return Ok(None);
    };
    let rngs = Checkpoint::load(&path)?.rngs;
    Ok(rngs
        .rollouts
        .get(id)
        .cloned()
        .map(|r| (r, rngs.seatings.get(id).cloned())))
}
