//! The transport: the iceoryx2 side shared by every process (nodes, service names and QoS, the
//! `#[repr(C)]` message headers) and what the `main` of every process does around its work
//! ([`process`]) (see `shared/design/iceoryx2.md` for the recipe and its traps).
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
//!
//! The module is split by what changes together: [`messages`] (the `#[repr(C)]` layouts and event
//! ids), [`services`] (one opener per service, with its QoS), [`domain`] (nodes, the run's domain and
//! its files), [`error`] (the typed iceoryx2 failures). Everything is re-exported here, so
//! `ipc::X` names every item.

pub mod domain;
pub mod error;
pub mod messages;
pub mod process;
pub mod services;

pub use domain::*;
pub use error::*;
pub use messages::*;
pub use services::*;
