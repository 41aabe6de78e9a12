//! The iceoryx2 failures of a process, typed: [`IpcError`] names what was being done and keeps the
//! iceoryx2 error value in an [`IpcFailure`], so a caller can react to one variant (an undeliverable
//! send, a lost connection) and print the rest.
//!
//! Every iceoryx2 operation has its own error enum; [`IpcFailure`] has one variant per operation this
//! workspace performs, and a `From` impl for each, so `result.ipc("what")` ([`IpcContext`]) works on
//! any of them.

use iceoryx2::node::NodeCreationFailure;
use iceoryx2::port::listener::ListenerCreateError;
use iceoryx2::port::notifier::{NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::update_connections::ConnectionFailure;
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::prelude::SemanticStringError;
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::service_name::ServiceNameError;

/// An iceoryx2 failure, with what was being done (`what`, e.g. `"open the weights service"`).
///
/// Displayed on one line as `iceoryx2: {what}: {failure}`. The failure is a field, not the error's
/// `source()`: the message already contains it, and a chain printer (`anyhow`'s `{:#}`) would
/// otherwise print it twice.
#[derive(Debug, thiserror::Error)]
#[error("iceoryx2: {what}: {failure}")]
pub struct IpcError {
    /// What the process was doing, in a few words (the argument of [`IpcContext::ipc`]).
    pub what: String,
    /// The iceoryx2 error value, to match on.
    pub failure: IpcFailure,
}

/// The iceoryx2 error of one operation, by operation. Each variant holds iceoryx2's own error enum
/// (iceoryx2 0.10) and displays as it does (`SendError::UnableToDeliver`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum IpcFailure {
    /// A file or node name was rejected (`FileName::new`, `NodeName::new`): an invalid character
    /// such as `/`, or too long.
    #[error(transparent)]
    Name(#[from] SemanticStringError),
    /// A service name was rejected (`ServiceName::new`): empty, or too long.
    #[error(transparent)]
    ServiceName(#[from] ServiceNameError),
    /// The node could not be created (`NodeBuilder::create`).
    #[error(transparent)]
    Node(#[from] NodeCreationFailure),
    /// A publish-subscribe service could not be opened or created; `IncompatibleTypes` inside means
    /// a binary of another build (another message layout version) created it.
    #[error(transparent)]
    OpenPubSub(#[from] PublishSubscribeOpenOrCreateError),
    /// An event service could not be opened or created.
    #[error(transparent)]
    OpenEvent(#[from] EventOpenOrCreateError),
    /// A publisher could not be created (too many publishers, no data segment).
    #[error(transparent)]
    CreatePublisher(#[from] PublisherCreateError),
    /// A subscriber could not be created (too many subscribers, a buffer the service does not offer).
    #[error(transparent)]
    CreateSubscriber(#[from] SubscriberCreateError),
    /// A notifier could not be created.
    #[error(transparent)]
    CreateNotifier(#[from] NotifierCreateError),
    /// A listener could not be created.
    #[error(transparent)]
    CreateListener(#[from] ListenerCreateError),
    /// A port could not connect to its counterparts (`update_connections`): a connection could not
    /// be established or a sender's data segment could not be mapped.
    #[error(transparent)]
    Connect(#[from] ConnectionFailure),
    /// A subscriber could not receive: too many samples borrowed, or a failed connection to a
    /// publisher.
    #[error(transparent)]
    Receive(#[from] ReceiveError),
    /// A publisher could not loan a sample: its data segment is full (`OutOfMemory`), too many loans,
    /// or a slice larger than the port allows.
    #[error(transparent)]
    Loan(#[from] LoanError),
    /// A sample could not be sent; `UnableToDeliver` is a backpressure handler that gave up on a full
    /// receiver (see [`super::bounded_backpressure`]).
    #[error(transparent)]
    Send(#[from] SendError),
    /// A notification could not be sent (an event id above the service's maximum, a missed deadline).
    #[error(transparent)]
    Notify(#[from] NotifierNotifyError),
}

/// Attaches what was being done to an iceoryx2 error: `result.ipc("send weights")?`.
pub trait IpcContext<T> {
    /// The result, with its error turned into an [`IpcError`] that says `what` was being done.
    fn ipc(self, what: &str) -> Result<T, IpcError>;
}

impl<T, E: Into<IpcFailure>> IpcContext<T> for Result<T, E> {
    fn ipc(self, what: &str) -> Result<T, IpcError> {
        self.map_err(|e| IpcError {
            what: what.to_owned(),
            failure: e.into(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{node, run_config};

    #[test]
    fn a_run_id_with_a_slash_is_a_name_failure_that_says_what_was_being_done() {
        let err = run_config("a/b").unwrap_err();
        assert_eq!(
            err.failure,
            IpcFailure::Name(SemanticStringError::InvalidContent)
        );
        assert_eq!(err.what, "run id as a file prefix");
        assert_eq!(
            err.to_string(),
            "iceoryx2: run id as a file prefix: SemanticStringError::InvalidContent"
        );
        // the node of such a run fails the same way, before iceoryx2 creates anything
        let err = node("a/b", "learner").unwrap_err();
        assert!(matches!(err.failure, IpcFailure::Name(_)), "{err}");
    }

    #[test]
    fn a_too_long_service_name_is_a_service_name_failure() {
        let err = iceoryx2::prelude::ServiceName::new(&"x".repeat(1000))
            .ipc("service name")
            .unwrap_err();
        assert_eq!(
            err.failure,
            IpcFailure::ServiceName(ServiceNameError::ExceedsMaximumLength)
        );
        assert!(
            err.to_string().starts_with("iceoryx2: service name: "),
            "{err}"
        );
    }
}
