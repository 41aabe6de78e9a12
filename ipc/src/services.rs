//! One function per service, opening it with the same QoS in every process (the table in the module
//! docs of [`crate`]).

use std::time::Duration;

use iceoryx2::port::backpressure_strategy::BackpressureStrategy;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::{EventCreateError, EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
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

/// How long opening a service retries while another process creates or removes it.
pub const OPEN_RETRY: Duration = Duration::from_secs(10);

/// Runs `open` until it succeeds, fails for good, or [`OPEN_RETRY`] has passed: a service another
/// process is still creating (its creation can outlast iceoryx2's timeout on a loaded machine, which
/// reports `HangsInCreation`), or one it is removing (the learner's at the end of a run), is a
/// transient state, not an error.
fn open_retrying<T, E>(
    mut open: impl FnMut() -> Result<T, E>,
    transient: impl Fn(&E) -> bool,
) -> Result<T, E> {
    let start = std::time::Instant::now();
    loop {
        match open() {
            Err(e) if transient(&e) && start.elapsed() < OPEN_RETRY => {
                std::thread::sleep(Duration::from_millis(20));
            }
            result => return result,
        }
    }
}

fn pubsub_transient(e: &PublishSubscribeOpenOrCreateError) -> bool {
    use PublishSubscribeOpenOrCreateError as E;
    matches!(
        e,
        E::SystemInFlux
            | E::PublishSubscribeOpenError(
                PublishSubscribeOpenError::HangsInCreation
                    | PublishSubscribeOpenError::IsMarkedForDestruction
            )
            | E::PublishSubscribeCreateError(
                PublishSubscribeCreateError::HangsInCreation
                    | PublishSubscribeCreateError::IsBeingCreatedByAnotherInstance
                    | PublishSubscribeCreateError::AlreadyExists
            )
    )
}

fn event_transient(e: &EventOpenOrCreateError) -> bool {
    matches!(
        e,
        EventOpenOrCreateError::SystemInFlux
            | EventOpenOrCreateError::EventOpenError(
                EventOpenError::HangsInCreation | EventOpenError::IsMarkedForDestruction
            )
            | EventOpenOrCreateError::EventCreateError(
                EventCreateError::IsBeingCreatedByAnotherInstance | EventCreateError::AlreadyExists
            )
    )
}

fn name(s: &str) -> Result<ServiceName, IpcError> {
    ServiceName::new(&format!("intentions/{s}")).ipc("service name")
}

/// Lossless transitions, actors → learner. `max_floats` sizes the first segment; it grows if needed.
pub fn open_transitions(node: &IpcNode) -> Result<TransitionService, IpcError> {
    let name = name("transitions")?;
    open_retrying(
        || {
            node.service_builder(&name)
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
        },
        pubsub_transient,
    )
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
    let name = name("weights")?;
    open_retrying(
        || {
            node.service_builder(&name)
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
        },
        pubsub_transient,
    )
    .ipc("open the weights service")
}

/// A fixed-size "newest value" service (history 1, the newest sample overwrites an unread one), one
/// publisher: the QoS of control and status.
fn open_newest_value<T: std::fmt::Debug + ZeroCopySend + 'static>(
    node: &IpcNode,
    service: &str,
    max_subscribers: usize,
) -> Result<publish_subscribe::PortFactory<ipc::Service, T, ()>, IpcError> {
    let name = name(service)?;
    open_retrying(
        || {
            node.service_builder(&name)
                .publish_subscribe::<T>()
                .max_publishers(1)
                .max_subscribers(max_subscribers)
                .max_nodes(2 * MAX_ACTORS + 8)
                .history_size(1)
                .subscriber_max_buffer_size(1)
                .subscriber_max_borrowed_samples(1)
                .enable_safe_overflow(true)
                .open_or_create()
        },
        pubsub_transient,
    )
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
    let name = name(service)?;
    open_retrying(
        || {
            node.service_builder(&name)
                .event()
                .max_notifiers(2 * MAX_ACTORS + 4)
                .max_listeners(2 * MAX_ACTORS + 4)
                .max_nodes(2 * MAX_ACTORS + 8)
                .event_id_max_value(255)
                .open_or_create()
        },
        event_transient,
    )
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
