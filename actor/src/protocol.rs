//! The actor's side of the control path as a state machine without I/O (sans-IO, as quinn-proto):
//! waiting for the first weights, the connection handshake, sending within the credits, noticing a
//! dead learner, and the stop. `process.rs` feeds it what arrived ([`Event`]) and asks it what to do
//! next ([`ActorProtocol::poll`]); time enters as `now`, so the tests script whole runs in
//! microseconds.
//!
//! States ([`Phase`]):
//! - *awaiting weights*: [`Action::Wait`] for the learner's first weights ([`Event::Weights`]); after
//!   [`LEARNER_GRACE`] every wait is followed by [`Action::CheckLearner`]; after
//!   [`STARTUP_TIMEOUT`] the actor fails.
//! - *handshake* (`iceoryx2.md` §2.4): [`Action::ForgetEvents`] once, so that an older ACK cannot be
//!   taken for ours, then [`Action::SayHello`] until an ACK arrives ([`Event::Waited`] with `ack`):
//!   any ACK after our HELLO means the learner has connected our publisher. Control messages are not
//!   taken for credits here (they may carry a predecessor's), but their stop flag ends the actor (a
//!   short run can end before a late actor is connected). Liveness and the timeout as above.
//! - *streaming*: [`Action::Produce`] `min(credit − sent, max_batch)` steps while there is credit,
//!   otherwise [`Action::Wait`] for more; a wait with no event at all, when nothing was heard from the
//!   learner for [`LIVENESS_CHECK`], is followed by [`Action::CheckLearner`].
//! - *ended*: [`Action::Stop`] (the stop flag) or [`Action::Fail`] ([`LearnerGone`]), for good.
//!
//! Invariants the tests pin: no step beyond the credit (`sent ≤ credit[id]` of the newest control
//! message received after the ACK), no HELLO before the first weights, a stop is obeyed in every
//! phase after the first weights, a dead learner ends the actor within [`LIVENESS_CHECK`] of silence.

use std::time::{Duration, Instant};

use ipc::ControlV1;

/// How long an actor waits for the learner before it checks whether the learner still lives.
pub const LIVENESS_CHECK: Duration = Duration::from_secs(1);
/// How long an actor waits at start-up before it checks for the learner's node.
pub const LEARNER_GRACE: Duration = Duration::from_secs(10);
/// How long an actor waits for the learner at start-up (first weights, then the handshake).
pub const STARTUP_TIMEOUT: Duration = Duration::from_secs(60);
/// One wait for the first weights.
pub const WEIGHTS_WAIT: Duration = Duration::from_millis(50);
/// One wait for the ACK after a HELLO.
pub const ACK_WAIT: Duration = Duration::from_millis(100);
/// One wait for new credit.
pub const CREDIT_WAIT: Duration = Duration::from_millis(200);

/// Why an actor gave up on the learner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum LearnerGone {
    /// Still no weights [`STARTUP_TIMEOUT`] after start-up, though the learner's node lives.
    #[error("no weights within 60 s of start-up")]
    NoWeights,
    /// While waiting for the first weights, the learner's node is not alive.
    #[error("no live learner node")]
    NoNode,
    /// During the handshake the learner's node is gone: it ended (or died) before connecting this actor.
    #[error("it ended before this actor was connected")]
    EndedBeforeConnected,
    /// Weights arrived but no ACK within [`STARTUP_TIMEOUT`] of start-up.
    #[error("no handshake within 60 s")]
    NoHandshake,
    /// While streaming, nothing was heard for [`LIVENESS_CHECK`] and the learner's node is dead.
    #[error("its node is dead")]
    NodeDead,
    /// A batch could not be delivered (the bounded backpressure gave up, or the connection broke) and
    /// the learner's node is dead (set by `process.rs`, not by the protocol).
    #[error("a batch could not be delivered and its node is dead")]
    Undeliverable,
    /// The weights do not have the shape this run's config gives (set by `process.rs`).
    #[error("weights of another shape: is this the actor of another build or run?")]
    OtherShape,
}

/// Where the actor is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// No weights yet: waiting for the learner's first ones.
    AwaitingWeights,
    /// Weights held; saying HELLO until an ACK shows the learner connected this actor's publisher.
    Handshake,
    /// Connected: producing batches within the credit.
    Streaming,
    /// Stopped or failed, for good.
    Ended,
}

/// What arrived.
// One event at a time passes through the loop (none is stored), so the size of the control
// message in one variant costs nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// Weights (the first ones end the wait for weights).
    Weights,
    /// A control message.
    Control(ControlV1),
    /// A wait ended.
    Waited {
        /// An ACK was among the events.
        ack: bool,
        /// There was any event at all.
        woken: bool,
    },
    /// The answer to [`Action::CheckLearner`].
    LearnerAlive(bool),
}

/// What the actor should do next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Wait for events up to this long, then report [`Event::Waited`].
    Wait(Duration),
    /// Discard the events pending on the learner-events listener.
    ForgetEvents,
    /// Notify HELLO, then wait for events up to `wait` and report [`Event::Waited`].
    SayHello {
        /// How long to wait for events after the HELLO.
        wait: Duration,
    },
    /// Ask whether the learner's node lives and report [`Event::LearnerAlive`].
    CheckLearner,
    /// Take the newest weights, produce this many steps and send them as one batch.
    Produce {
        /// Steps to produce: `min(credit − sent, max_batch)`, at least 1.
        steps: u64,
    },
    /// The learner said stop.
    Stop,
    /// The learner is gone.
    Fail(LearnerGone),
}

/// The actor's control path (see the module doc).
#[derive(Debug, Clone)]
pub struct ActorProtocol {
    id: usize,
    max_batch: u64,
    phase: Phase,
    /// When the current start-up phase began.
    since: Instant,
    last_heard: Instant,
    /// The newest control message received after the ACK.
    ctrl: ControlV1,
    forgot: bool,
    /// A liveness check is due.
    check: bool,
    end: Option<Action>,
}

impl ActorProtocol {
    /// Actor `id`, started at `now`, sending batches of at most `max_batch` steps.
    pub fn new(id: usize, max_batch: u64, now: Instant) -> Self {
        Self {
            id,
            max_batch,
            phase: Phase::AwaitingWeights,
            since: now,
            last_heard: now,
            ctrl: ControlV1::default(),
            forgot: false,
            check: false,
            end: None,
        }
    }

    /// Where the actor is.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Feeds what arrived at `now`.
    pub fn on_event(&mut self, now: Instant, event: Event) {
        match (self.phase, event) {
            (Phase::Ended, _) => {}
            (Phase::AwaitingWeights, Event::Weights) => {
                self.phase = Phase::Handshake;
                self.since = now;
                self.check = false;
            }
            (Phase::Handshake, Event::Control(ctrl)) => {
                if ctrl.stop == 1 {
                    self.end(Action::Stop);
                }
            }
            (Phase::Handshake, Event::Waited { ack: true, .. }) => {
                self.phase = Phase::Streaming;
                self.last_heard = now;
            }
            (Phase::AwaitingWeights | Phase::Handshake, Event::Waited { .. }) => {
                self.check = now.duration_since(self.since) > LEARNER_GRACE;
            }
            (Phase::AwaitingWeights | Phase::Handshake, Event::LearnerAlive(alive)) => {
                self.check = false;
                if !alive {
                    self.end(Action::Fail(if self.phase == Phase::Handshake {
                        LearnerGone::EndedBeforeConnected
                    } else {
                        LearnerGone::NoNode
                    }));
                }
            }
            (Phase::Streaming, Event::Weights) => self.last_heard = now,
            (Phase::Streaming, Event::Control(ctrl)) => {
                self.ctrl = ctrl;
                self.last_heard = now;
            }
            (Phase::Streaming, Event::Waited { woken, .. }) => {
                self.check = !woken && now.duration_since(self.last_heard) > LIVENESS_CHECK;
            }
            (Phase::Streaming, Event::LearnerAlive(alive)) => {
                self.check = false;
                self.last_heard = now;
                if !alive {
                    self.end(Action::Fail(LearnerGone::NodeDead));
                }
            }
            (Phase::AwaitingWeights, Event::Control(_)) | (Phase::Handshake, Event::Weights) => {}
        }
    }

    /// What to do next, at `now`, for an actor that has sent `sent` steps.
    pub fn poll(&mut self, now: Instant, sent: u64) -> Action {
        if let Some(end) = self.end {
            return end;
        }
        let waited = now.duration_since(self.since);
        match self.phase {
            Phase::AwaitingWeights | Phase::Handshake => {
                if self.phase == Phase::Handshake && !self.forgot {
                    self.forgot = true;
                    return Action::ForgetEvents;
                }
                if self.check {
                    return Action::CheckLearner;
                }
                if waited > STARTUP_TIMEOUT {
                    return self.end(Action::Fail(if self.phase == Phase::Handshake {
                        LearnerGone::NoHandshake
                    } else {
                        LearnerGone::NoWeights
                    }));
                }
                if self.phase == Phase::Handshake {
                    Action::SayHello { wait: ACK_WAIT }
                } else {
                    Action::Wait(WEIGHTS_WAIT)
                }
            }
            Phase::Streaming => {
                if self.ctrl.stop == 1 {
                    return self.end(Action::Stop);
                }
                let allowed = self.ctrl.credit[self.id].saturating_sub(sent);
                if allowed > 0 {
                    Action::Produce {
                        steps: allowed.min(self.max_batch),
                    }
                } else if self.check {
                    Action::CheckLearner
                } else {
                    Action::Wait(CREDIT_WAIT)
                }
            }
            Phase::Ended => unreachable!("an ended actor has its end action"),
        }
    }

    fn end(&mut self, action: Action) -> Action {
        self.phase = Phase::Ended;
        self.end = Some(action);
        action
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ID: usize = 2;
    const MAX_BATCH: u64 = 100;

    fn control(credit: u64, stop: bool) -> ControlV1 {
        let mut c = ControlV1 {
            stop: u32::from(stop),
            ..ControlV1::default()
        };
        c.credit[ID] = credit;
        c.connected[ID] = 1;
        c
    }

    fn quiet() -> Event {
        Event::Waited {
            ack: false,
            woken: false,
        }
    }

    /// An actor through the handshake at `t0` (first weights, forget, HELLO, ACK).
    fn streaming(t0: Instant) -> ActorProtocol {
        let mut p = ActorProtocol::new(ID, MAX_BATCH, t0);
        p.on_event(t0, Event::Weights);
        assert_eq!(p.poll(t0, 0), Action::ForgetEvents);
        assert_eq!(p.poll(t0, 0), Action::SayHello { wait: ACK_WAIT });
        p.on_event(
            t0,
            Event::Waited {
                ack: true,
                woken: true,
            },
        );
        assert_eq!(p.phase(), Phase::Streaming);
        p
    }

    #[test]
    fn the_actor_says_hello_only_after_the_first_weights_and_after_forgetting_older_events() {
        let t0 = Instant::now();
        let mut p = ActorProtocol::new(ID, MAX_BATCH, t0);
        assert_eq!(p.poll(t0, 0), Action::Wait(WEIGHTS_WAIT));
        p.on_event(t0, Event::Control(control(100, false)));
        p.on_event(t0, quiet());
        assert_eq!(p.poll(t0, 0), Action::Wait(WEIGHTS_WAIT));
        p.on_event(t0, Event::Weights);
        assert_eq!(p.poll(t0, 0), Action::ForgetEvents);
        assert_eq!(p.poll(t0, 0), Action::SayHello { wait: ACK_WAIT });
        p.on_event(t0, quiet());
        assert_eq!(
            p.poll(t0, 0),
            Action::SayHello { wait: ACK_WAIT },
            "again until an ACK"
        );
    }

    #[test]
    fn a_stop_during_the_handshake_stops_the_actor_for_good() {
        let t0 = Instant::now();
        let mut p = ActorProtocol::new(ID, MAX_BATCH, t0);
        p.on_event(t0, Event::Weights);
        p.poll(t0, 0);
        p.poll(t0, 0);
        p.on_event(t0, quiet());
        p.on_event(t0, Event::Control(control(0, true)));
        assert_eq!(p.poll(t0, 0), Action::Stop);
        p.on_event(
            t0,
            Event::Waited {
                ack: true,
                woken: true,
            },
        );
        assert_eq!(p.poll(t0, 0), Action::Stop);
    }

    #[test]
    fn credits_seen_before_the_ack_are_not_taken_for_this_actors() {
        let t0 = Instant::now();
        let mut p = ActorProtocol::new(ID, MAX_BATCH, t0);
        p.on_event(t0, Event::Weights);
        p.poll(t0, 0);
        p.poll(t0, 0);
        // a predecessor's credit, still in the newest control message
        p.on_event(t0, Event::Control(control(500, false)));
        p.on_event(
            t0,
            Event::Waited {
                ack: true,
                woken: true,
            },
        );
        assert_eq!(p.poll(t0, 0), Action::Wait(CREDIT_WAIT));
        p.on_event(t0, Event::Control(control(30, false)));
        assert_eq!(p.poll(t0, 0), Action::Produce { steps: 30 });
    }

    #[test]
    fn the_actor_sends_at_most_its_credit_in_batches_of_at_most_max_batch() {
        let t0 = Instant::now();
        let mut p = streaming(t0);
        p.on_event(t0, Event::Control(control(250, false)));
        assert_eq!(p.poll(t0, 0), Action::Produce { steps: 100 });
        assert_eq!(p.poll(t0, 200), Action::Produce { steps: 50 });
        assert_eq!(p.poll(t0, 250), Action::Wait(CREDIT_WAIT));
    }

    #[test]
    fn the_stop_flag_ends_a_streaming_actor_even_with_credit_left() {
        let t0 = Instant::now();
        let mut p = streaming(t0);
        p.on_event(t0, Event::Control(control(250, true)));
        assert_eq!(p.poll(t0, 0), Action::Stop);
    }

    #[test]
    fn a_learner_death_while_the_actor_waits_for_credit_ends_it_after_a_second_of_silence() {
        let t0 = Instant::now();
        let mut p = streaming(t0);
        p.on_event(t0, Event::Control(control(100, false)));
        assert_eq!(p.poll(t0, 100), Action::Wait(CREDIT_WAIT));
        p.on_event(t0 + LIVENESS_CHECK / 2, quiet());
        assert_eq!(
            p.poll(t0, 100),
            Action::Wait(CREDIT_WAIT),
            "not silent long enough"
        );
        p.on_event(t0 + LIVENESS_CHECK * 2, quiet());
        assert_eq!(p.poll(t0, 100), Action::CheckLearner);
        p.on_event(t0 + LIVENESS_CHECK * 2, Event::LearnerAlive(false));
        assert_eq!(p.poll(t0, 100), Action::Fail(LearnerGone::NodeDead));
    }

    #[test]
    fn a_live_but_quiet_learner_is_checked_at_most_once_per_second_of_silence() {
        let t0 = Instant::now();
        let mut p = streaming(t0);
        let t1 = t0 + LIVENESS_CHECK * 2;
        p.on_event(t1, quiet());
        assert_eq!(p.poll(t1, 0), Action::CheckLearner);
        p.on_event(t1, Event::LearnerAlive(true));
        assert_eq!(p.poll(t1, 0), Action::Wait(CREDIT_WAIT));
        p.on_event(t1 + LIVENESS_CHECK / 2, quiet());
        assert_eq!(p.poll(t1, 0), Action::Wait(CREDIT_WAIT));
    }

    #[test]
    fn messages_from_the_learner_and_events_count_as_signs_of_life() {
        let t0 = Instant::now();
        let mut p = streaming(t0);
        p.on_event(t0 + LIVENESS_CHECK, Event::Weights);
        p.on_event(t0 + LIVENESS_CHECK * 3 / 2, quiet());
        assert_eq!(
            p.poll(t0, 0),
            Action::Wait(CREDIT_WAIT),
            "weights half a second ago"
        );
        let woken = Event::Waited {
            ack: false,
            woken: true,
        };
        p.on_event(t0 + LIVENESS_CHECK * 5, woken);
        assert_eq!(
            p.poll(t0, 0),
            Action::Wait(CREDIT_WAIT),
            "a wait that saw an event"
        );
    }

    #[test]
    fn an_actor_without_weights_checks_for_the_learner_after_the_grace_and_gives_up_at_the_timeout()
    {
        let t0 = Instant::now();
        let mut p = ActorProtocol::new(ID, MAX_BATCH, t0);
        p.on_event(t0 + LEARNER_GRACE / 2, quiet());
        assert_eq!(
            p.poll(t0 + LEARNER_GRACE / 2, 0),
            Action::Wait(WEIGHTS_WAIT)
        );
        let late = t0 + LEARNER_GRACE + WEIGHTS_WAIT;
        p.on_event(late, quiet());
        assert_eq!(p.poll(late, 0), Action::CheckLearner);
        p.on_event(late, Event::LearnerAlive(true));
        assert_eq!(p.poll(late, 0), Action::Wait(WEIGHTS_WAIT));
        let end = t0 + STARTUP_TIMEOUT + WEIGHTS_WAIT;
        assert_eq!(p.poll(end, 0), Action::Fail(LearnerGone::NoWeights));
    }

    #[test]
    fn a_learner_death_during_the_handshake_ends_the_actor_after_the_grace() {
        let t0 = Instant::now();
        let mut p = ActorProtocol::new(ID, MAX_BATCH, t0);
        let t1 = t0 + Duration::from_secs(1);
        p.on_event(t1, Event::Weights);
        p.poll(t1, 0);
        p.on_event(t1 + LEARNER_GRACE / 2, quiet());
        assert_eq!(p.poll(t1, 0), Action::SayHello { wait: ACK_WAIT });
        p.on_event(t1 + LEARNER_GRACE + ACK_WAIT, quiet());
        assert_eq!(p.poll(t1, 0), Action::CheckLearner);
        p.on_event(t1 + LEARNER_GRACE + ACK_WAIT, Event::LearnerAlive(false));
        assert_eq!(
            p.poll(t1, 0),
            Action::Fail(LearnerGone::EndedBeforeConnected)
        );
    }
}
