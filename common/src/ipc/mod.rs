//! The iceoryx2 side shared by every process: nodes, service names and QoS, and the `#[repr(C)]`
//! message headers (see `shared/design/iceoryx2.md` for the recipe and its traps).
//!
//! Every run is its own iceoryx2 *domain*: the config prefix `intentions_<run id>_` starts every file
//! iceoryx2 creates in `/dev/shm` and `/tmp/iceoryx2`, so two runs on one machine never see each other,
//! and [`remove_run_files`] can clear a run's leftovers after a crash. Each service is opened by one
//! function here, with the same QoS in every process.
//!
//! | service | pattern | payload | QoS |
//! |---|---|---|---|
//! | `transitions` | actors → learner | `[f32]` records + [`TransitionBatchV1`] | lossless: no overflow, bounded backpressure |
//! | `weights` | learner → actors, evaluator | `[f32]` actor parameters + [`WeightsV1`] | newest value, history 1 |
//! | `control` | learner → actors | [`ControlV1`] (credits, stop) | newest value, history 1 |
//! | `status` | learner → launch | [`StatusV1`] (counters, heartbeat) | newest value, history 1 |
//! | `actor-events` | actors → learner | event ids [`event::HELLO`]+actor, [`event::DATA`] | |
//! | `learner-events` | learner → everyone | [`event::ACK`], [`event::CONTROL`], [`event::STATUS`] | |
//!
//! Message types carry a layout version in their type name (`intentions::TransitionBatchV1`): a binary
//! of another build refuses to connect (`IncompatibleTypes`) instead of misreading bytes.
#![allow(unsafe_code)] // the ZeroCopySend derive emits `unsafe impl`

use std::path::Path;
use std::time::Duration;

use iceoryx2::node::NodeView;
use iceoryx2::port::backpressure_strategy::BackpressureStrategy;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event as event_factory, publish_subscribe};

/// Most actor processes a run can have.
pub const MAX_ACTORS: usize = 16;
/// Bytes reserved for the serialised rollout random streams of one actor.
pub const RNG_STATE_BYTES: usize = 128;

/// Event ids.
pub mod event {
    /// Actor → learner: "my publisher exists, connect to it" (id = HELLO + actor id).
    pub const HELLO: usize = 1;
    /// Actor → learner: a batch was sent.
    pub const DATA: usize = 100;
    /// Learner → actors: the HELLOs so far are connected.
    pub const ACK: usize = 1;
    /// Learner → everyone: new control values or weights.
    pub const CONTROL: usize = 2;
    /// Learner → launch: new status.
    pub const STATUS: usize = 3;
}

/// The iceoryx2 node type of every process.
pub type IpcNode = Node<ipc::Service>;
pub type TransitionService = publish_subscribe::PortFactory<ipc::Service, [f32], TransitionBatchV1>;
pub type WeightsService = publish_subscribe::PortFactory<ipc::Service, [f32], WeightsV1>;
pub type ControlService = publish_subscribe::PortFactory<ipc::Service, ControlV1, ()>;
pub type StatusService = publish_subscribe::PortFactory<ipc::Service, StatusV1, ()>;
pub type EventService = event_factory::PortFactory<ipc::Service>;
pub type Listener = iceoryx2::port::listener::Listener<ipc::Service>;

/// Summary of the episodes a batch completed (sums; divide by `episodes`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct EpisodeSums {
    pub episodes: u64,
    pub reward: f64,
    pub covered: f64,
    pub collisions: f64,
    pub min_dist: f64,
}

/// Header of a batch of transition records (layout in `common::transition`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("intentions::TransitionBatchV1")]
pub struct TransitionBatchV1 {
    pub actor_id: u32,
    /// Records in the payload.
    pub records: u32,
    /// Floats per record (a check against a mismatched config).
    pub record_len: u32,
    /// Step within its episode of the first record (so record r ends an episode when
    /// `(first_episode_step + r + 1) % episode_len == 0`).
    pub first_episode_step: u32,
    /// The weights version the actor acted with.
    pub weights_version: u64,
    /// Steps this actor has sent in total, this batch included.
    pub actor_steps: u64,
    /// The episodes this batch ended.
    pub episodes: EpisodeSums,
    /// The actor's rollout random streams after this batch (bincode, fixed-width).
    pub rng_state: [u8; RNG_STATE_BYTES],
}

impl Default for TransitionBatchV1 {
    fn default() -> Self {
        Self {
            actor_id: 0,
            records: 0,
            record_len: 0,
            first_episode_step: 0,
            weights_version: 0,
            actor_steps: 0,
            episodes: EpisodeSums::default(),
            rng_state: [0; RNG_STATE_BYTES],
        }
    }
}

/// Header of the actor weights: all actors' parameters concatenated, agent after agent, each in the
/// layout of `common::nn` (W₁, b₁, W₂, b₂, W₃, b₃; each W column-major out × in).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("intentions::WeightsV1")]
pub struct WeightsV1 {
    /// Increases by one with every update round (0 = the initial networks).
    pub version: u64,
    pub update_rounds: u64,
    pub steps: u64,
    pub episodes: u64,
    pub params_per_actor: u64,
}

/// Credits and the stop flag.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("intentions::ControlV1")]
pub struct ControlV1 {
    /// `credit[i]`: total steps actor i may have sent.
    pub credit: [u64; MAX_ACTORS],
    /// Actor i's connection was acknowledged (`connected[i] == 1`).
    pub connected: [u32; MAX_ACTORS],
    /// The newest weights version.
    pub weights_version: u64,
    /// 1 = stop now.
    pub stop: u32,
    pub _pad: u32,
}

/// What the learner reports to launch (also its heartbeat).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("intentions::StatusV1")]
pub struct StatusV1 {
    pub episodes: u64,
    pub target_episodes: u64,
    pub steps: u64,
    pub update_rounds: u64,
    pub weights_version: u64,
    pub lag_mean: f64,
    pub lag_max: u64,
    pub recent_reward: f64,
    /// Increases with every status message.
    pub beat: u64,
    /// 1 = training is finished and the final checkpoint is written.
    pub done: u32,
    pub _pad: u32,
}

/// An iceoryx2 failure, with what was being done.
#[derive(Debug, thiserror::Error)]
#[error("iceoryx2: {what}: {detail}")]
pub struct IpcError {
    pub what: String,
    pub detail: String,
}

/// Attaches context to an iceoryx2 error.
pub trait IpcContext<T> {
    fn ipc(self, what: &str) -> Result<T, IpcError>;
}

impl<T, E: std::fmt::Debug> IpcContext<T> for Result<T, E> {
    fn ipc(self, what: &str) -> Result<T, IpcError> {
        self.map_err(|e| IpcError {
            what: what.to_owned(),
            detail: format!("{e:?}"),
        })
    }
}

/// The file-name prefix of a run's iceoryx2 domain.
pub fn domain_prefix(run_id: &str) -> String {
    format!("intentions_{run_id}_")
}

/// The iceoryx2 config of a run: defaults (no config-file lookup, no warning) with the run's prefix.
pub fn run_config(run_id: &str) -> Result<Config, IpcError> {
    let mut config = Config::default();
    config.global.prefix =
        FileName::new(domain_prefix(run_id).as_bytes()).ipc("run id as a file prefix")?;
    Ok(config)
}

/// The node of process `name` in run `run_id`. Installs iceoryx2's SIGINT/SIGTERM handler at once
/// (iceoryx2 installs it lazily on the first wait), so `node.wait` reports a termination request.
pub fn node(run_id: &str, name: &str) -> Result<IpcNode, IpcError> {
    let node = build_node(run_id, name, SignalHandlingMode::HandleTerminationRequests)?;
    let _ = node.wait(Duration::ZERO);
    Ok(node)
}

/// A node that leaves the signals alone (launch tells SIGINT from SIGTERM itself).
pub fn node_without_signal_handling(run_id: &str, name: &str) -> Result<IpcNode, IpcError> {
    build_node(run_id, name, SignalHandlingMode::Disabled)
}

fn build_node(run_id: &str, name: &str, signals: SignalHandlingMode) -> Result<IpcNode, IpcError> {
    set_log_level_from_env_or(LogLevel::Error);
    let config = run_config(run_id)?;
    NodeBuilder::new()
        .name(&NodeName::new(name).ipc("node name")?)
        .config(&config)
        .signal_handling_mode(signals)
        .create::<ipc::Service>()
        .ipc("create node")
}

fn name(s: &str) -> Result<ServiceName, IpcError> {
    ServiceName::new(&format!("intentions/{s}")).ipc("service name")
}

/// Lossless transitions, actors → learner. `max_floats` sizes the first segment; it grows if needed.
pub fn open_transitions(node: &IpcNode) -> Result<TransitionService, IpcError> {
    node.service_builder(&name("transitions")?)
        .publish_subscribe::<[f32]>()
        .user_header::<TransitionBatchV1>()
        .max_publishers(MAX_ACTORS)
        .max_subscribers(2)
        .max_nodes(2 * MAX_ACTORS + 8)
        .subscriber_max_buffer_size(8)
        .subscriber_max_borrowed_samples(2)
        .history_size(0)
        .enable_safe_overflow(false)
        .open_or_create()
        .ipc("open the transitions service")
}

/// How long a send may wait for a full learner buffer before it gives up (a dead learner).
pub const SEND_TIMEOUT: Duration = Duration::from_secs(2);

/// A bounded-backpressure handler: retry while the learner is slow, fail after [`SEND_TIMEOUT`].
pub fn bounded_backpressure(info: &BackpressureInfo) -> BackpressureAction {
    if info.elapsed_time > SEND_TIMEOUT {
        BackpressureAction::DiscardDataAndFail
    } else {
        BackpressureAction::Retry
    }
}

/// The strategy paired with [`bounded_backpressure`].
pub const TRANSITION_BACKPRESSURE: BackpressureStrategy = BackpressureStrategy::RetryUntilDelivered;

/// Newest actor weights, learner → actors and evaluator.
pub fn open_weights(node: &IpcNode) -> Result<WeightsService, IpcError> {
    node.service_builder(&name("weights")?)
        .publish_subscribe::<[f32]>()
        .user_header::<WeightsV1>()
        .max_publishers(1)
        .max_subscribers(2 * MAX_ACTORS + 4)
        .max_nodes(2 * MAX_ACTORS + 8)
        .history_size(1)
        .subscriber_max_buffer_size(1)
        .subscriber_max_borrowed_samples(1)
        .enable_safe_overflow(true)
        .open_or_create()
        .ipc("open the weights service")
}

/// A fixed-size "newest value" service (history 1, the newest sample overwrites an unread one), one
/// publisher: the QoS of control and status.
fn open_newest_value<T: std::fmt::Debug + ZeroCopySend + 'static>(
    node: &IpcNode,
    service: &str,
    max_subscribers: usize,
) -> Result<publish_subscribe::PortFactory<ipc::Service, T, ()>, IpcError> {
    node.service_builder(&name(service)?)
        .publish_subscribe::<T>()
        .max_publishers(1)
        .max_subscribers(max_subscribers)
        .max_nodes(2 * MAX_ACTORS + 8)
        .history_size(1)
        .subscriber_max_buffer_size(1)
        .subscriber_max_borrowed_samples(1)
        .enable_safe_overflow(true)
        .open_or_create()
        .ipc(&format!("open the {service} service"))
}

/// Newest control values, learner → actors.
pub fn open_control(node: &IpcNode) -> Result<ControlService, IpcError> {
    open_newest_value(node, "control", 2 * MAX_ACTORS + 4)
}

/// Newest learner status, learner → launch.
pub fn open_status(node: &IpcNode) -> Result<StatusService, IpcError> {
    open_newest_value(node, "status", 4)
}

fn open_events(node: &IpcNode, service: &str) -> Result<EventService, IpcError> {
    node.service_builder(&name(service)?)
        .event()
        .max_notifiers(2 * MAX_ACTORS + 4)
        .max_listeners(2 * MAX_ACTORS + 4)
        .max_nodes(2 * MAX_ACTORS + 8)
        .event_id_max_value(255)
        .open_or_create()
        .ipc("open an event service")
}

/// Actors → learner events.
pub fn open_actor_events(node: &IpcNode) -> Result<EventService, IpcError> {
    open_events(node, "actor-events")
}

/// Learner → everyone events.
pub fn open_learner_events(node: &IpcNode) -> Result<EventService, IpcError> {
    open_events(node, "learner-events")
}

/// Whether a live node named `name` exists in the run's domain (dead ones are cleaned up on the way).
pub fn node_alive(run_id: &str, name: &str) -> bool {
    let Ok(config) = run_config(run_id) else {
        return false;
    };
    let mut alive = false;
    let _ = IpcNode::list(&config, |state| {
        match state {
            NodeState::Alive(view) => {
                if view
                    .details()
                    .as_ref()
                    .is_some_and(|d| d.name().as_str() == name)
                {
                    alive = true;
                }
            }
            NodeState::Dead(view) => {
                let _ = view.try_remove_stale_resources();
            }
            _ => {}
        }
        CallbackProgression::Continue
    });
    alive
}

/// Where iceoryx2 0.10 puts the files of a domain (default config).
const DOMAIN_DIRS: [&str; 4] = [
    "/dev/shm",
    "/tmp/iceoryx2",
    "/tmp/iceoryx2/nodes",
    "/tmp/iceoryx2/services",
];

/// Removes every file of the run's domain from `/dev/shm` and `/tmp/iceoryx2` (sockets included).
/// Only for a domain no live process uses: launch calls it after all children have exited.
pub fn remove_run_files(run_id: &str) -> usize {
    let prefix = domain_prefix(run_id);
    let mut removed = 0;
    for dir in DOMAIN_DIRS {
        removed += remove_prefixed(Path::new(dir), &prefix);
    }
    removed
}

fn remove_prefixed(dir: &Path, prefix: &str) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut removed = 0;
    for entry in entries.flatten() {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if !name.starts_with(prefix) {
            continue;
        }
        let path = entry.path();
        let ok = if path.is_dir() {
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        };
        if ok.is_ok() {
            removed += 1;
        }
    }
    removed
}

/// The files of a run's domain still present (for tests and diagnostics).
pub fn run_files(run_id: &str) -> Vec<String> {
    let prefix = domain_prefix(run_id);
    let mut found = Vec::new();
    for dir in DOMAIN_DIRS {
        if let Ok(entries) = std::fs::read_dir(dir) {
            for entry in entries.flatten() {
                let name = entry.file_name().to_string_lossy().into_owned();
                if name.starts_with(&prefix) {
                    found.push(format!("{dir}/{name}"));
                }
            }
        }
    }
    found
}
