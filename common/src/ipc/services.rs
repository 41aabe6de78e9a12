//! One function per service, opening it with the same QoS in every process (the table in the module
//! docs of [`crate::ipc`]).

use std::time::Duration;

use iceoryx2::port::backpressure_strategy::BackpressureStrategy;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event as event_factory, publish_subscribe};

use super::domain::IpcNode;
use super::messages::{ControlV1, MAX_ACTORS, StatusV1, TransitionBatchV1, WeightsV1};
use super::{IpcContext, IpcError};

/// The `transitions` service: `[f32]` payload of `records × record_len` floats, row-major, with a
/// [`TransitionBatchV1`] header.
pub type TransitionService = publish_subscribe::PortFactory<ipc::Service, [f32], TransitionBatchV1>;
/// The `weights` service: `[f32]` payload of every acting network's parameters, with a [`WeightsV1`]
/// header.
pub type WeightsService = publish_subscribe::PortFactory<ipc::Service, [f32], WeightsV1>;
/// The `control` service: one [`ControlV1`] per sample.
pub type ControlService = publish_subscribe::PortFactory<ipc::Service, ControlV1, ()>;
/// The `status` service: one [`StatusV1`] per sample.
pub type StatusService = publish_subscribe::PortFactory<ipc::Service, StatusV1, ()>;
/// An event service (`actor-events` or `learner-events`): event ids of [`super::messages::event`].
pub type EventService = event_factory::PortFactory<ipc::Service>;
/// The listener port of an event service, as the processes hold it.
pub type Listener = iceoryx2::port::listener::Listener<ipc::Service>;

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
