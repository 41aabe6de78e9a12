//! Launch's supervision of the run's processes as a state machine without I/O (sans-IO): which child
//! exit is the end of the run, which is a failure, which actor is respawned. `distributed.rs` spawns
//! the processes, feeds [`Event`]s (a stop request, the learner's status, child exits) and performs
//! the [`Action`]s; it asks [`Supervisor::outcome`] after every round whether the run is over.
//!
//! States: *running* (who is still alive, each actor slot's generation, whether a stop was requested,
//! whether the learner reported done, the last heartbeat) and *over* ([`Outcome`]). Events:
//! - [`Event::StopRequested`] (SIGINT or SIGTERM at launch): [`Action::TerminateLearner`] once; the
//!   learner writes a final checkpoint and tells the others to stop.
//! - [`Event::Status`]: a new `beat` is the learner's heartbeat; `done` means training is finished.
//! - [`Event::Exited`]: the learner exiting is clean on success, or with 130 after a stop request;
//!   otherwise [`Failure::LearnerExited`]. The evaluator exiting is a failure unless it succeeded or
//!   was interrupted (130) after the learner ended or a stop was requested. An actor exiting with an
//!   error or a signal while the run goes on is respawned ([`Action::Respawn`], the next generation:
//!   a fresh random stream), at most [`MAX_RESPAWNS`] times per slot; an actor exiting once the run
//!   is ending (it succeeded, the learner is done or gone, a stop was requested, or the run failed)
//!   is not replaced.
//!
//! - [`Event::Stopped`]: whether a child is stopped (SIGSTOP; launch reads its state). A child
//!   stopped for the heartbeat timeout is hung: [`Action::Kill`] it. A hung actor's exit is then
//!   that of a killed actor (respawned); a hung learner or evaluator fails the run
//!   ([`Failure::Hung`]), which stops resumably as their death does.
//!
//! [`Supervisor::outcome`] at `now`: the first failure; [`Failure::LearnerSilent`] when a running
//! learner's beat has not changed for the heartbeat timeout ([`HEARTBEAT_TIMEOUT`] by default); [`Outcome::Done`] when every child has
//! exited; [`Failure::DidNotStop`] when some are still running [`STOP_GRACE`] after the learner ended,
//! except the evaluator of a finished run, which evaluates the final checkpoint for as long as that
//! takes ([`Supervisor::evaluator_at_final_work`]).

use std::process::ExitStatus;
use std::time::{Duration, Instant};

/// Respawns of one actor slot before the run is given up.
pub const MAX_RESPAWNS: u64 = 20;
/// A learner whose status has not changed for this long, or a child stopped for this long, is
/// considered hung (the default of `intentions train --heartbeat-timeout`).
pub const HEARTBEAT_TIMEOUT: Duration = Duration::from_secs(120);
/// How long the others may take to stop after the learner has.
pub const STOP_GRACE: Duration = Duration::from_secs(30);

/// The exit code of a process that ended on SIGINT or SIGTERM after a final checkpoint.
const INTERRUPTED: i32 = 130;

/// Which child process of the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The learner process.
    Learner,
    /// The evaluator process.
    Evaluator,
    /// Actor process `i` (0-based).
    Actor(usize),
}

/// What happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// Launch received SIGINT or SIGTERM.
    StopRequested,
    /// The learner's status: its heartbeat `beat`, and whether training is `done`.
    Status {
        /// The heartbeat, increasing with every status.
        beat: u64,
        /// Training is finished and the final checkpoint is written.
        done: bool,
    },
    /// Whether a running child is stopped (its process state), seen at the event's time.
    Stopped {
        /// Which child.
        child: Role,
        /// It is stopped now.
        stopped: bool,
    },
    /// A child exited.
    Exited {
        /// Which child.
        child: Role,
        /// How it exited.
        status: ExitStatus,
    },
}

/// What launch should do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Send SIGTERM to the learner.
    TerminateLearner,
    /// Kill a hung child (SIGKILL).
    Kill {
        /// Which child.
        child: Role,
    },
    /// Start actor `actor` again as `generation` (it exited with `status`).
    Respawn {
        /// The actor slot (0-based).
        actor: usize,
        /// How many times the slot has been started before (1 for the first respawn): the actor's
        /// `--generation`, so it draws a fresh random stream.
        generation: u64,
        /// How its predecessor exited.
        status: ExitStatus,
    },
}

/// Why the run failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Failure {
    /// The learner exited before the end of training.
    LearnerExited(ExitStatus),
    /// The learner's heartbeat stopped for the heartbeat timeout.
    LearnerSilent,
    /// The learner or the evaluator was stopped for the heartbeat timeout.
    Hung(Role),
    /// The evaluator failed.
    EvaluatorExited(ExitStatus),
    /// An actor slot died [`MAX_RESPAWNS`] times after its first start.
    ActorDiedTooOften {
        /// The actor slot (0-based).
        actor: usize,
    },
    /// Children were still running [`STOP_GRACE`] after the learner ended.
    DidNotStop,
}

/// How the run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Every child exited, none in failure.
    Done,
    /// The run failed for this reason.
    Failed(Failure),
}

/// Launch's supervisor (see the module doc).
#[derive(Debug, Clone)]
pub struct Supervisor {
    generations: Vec<u64>,
    actor_running: Vec<bool>,
    evaluator_running: bool,
    /// When the learner exited.
    learner_ended: Option<Instant>,
    stop_requested: bool,
    done: bool,
    beat: u64,
    last_beat: Instant,
    /// When each child was first seen stopped: the learner, the evaluator, then the actors.
    stopped_since: Vec<Option<Instant>>,
    heartbeat_timeout: Duration,
    failure: Option<Failure>,
}

impl Supervisor {
    /// A run of `actors` actors, the learner and the evaluator, all started at `now`, whose
    /// children are hung after `heartbeat_timeout` of silence or of being stopped.
    pub fn new(actors: usize, now: Instant, heartbeat_timeout: Duration) -> Self {
        Self {
            generations: vec![0; actors],
            actor_running: vec![true; actors],
            evaluator_running: true,
            learner_ended: None,
            stop_requested: false,
            done: false,
            beat: 0,
            last_beat: now,
            stopped_since: vec![None; 2 + actors],
            heartbeat_timeout,
            failure: None,
        }
    }

    /// The heartbeat timeout of the run.
    pub fn heartbeat_timeout(&self) -> Duration {
        self.heartbeat_timeout
    }

    fn slot(child: Role) -> usize {
        match child {
            Role::Learner => 0,
            Role::Evaluator => 1,
            Role::Actor(i) => 2 + i,
        }
    }

    /// A child's process state at `now`: stopped for the heartbeat timeout, it is killed.
    fn on_stopped(&mut self, now: Instant, child: Role, stopped: bool) -> Option<Action> {
        let since = &mut self.stopped_since[Self::slot(child)];
        if !stopped {
            *since = None;
            return None;
        }
        let first = *since.get_or_insert(now);
        if now.duration_since(first) <= self.heartbeat_timeout {
            return None;
        }
        *since = None;
        match child {
            Role::Actor(_) => {}
            Role::Learner | Role::Evaluator => self.fail(Failure::Hung(child)),
        }
        Some(Action::Kill { child })
    }

    /// Feeds an event that happened at `now`; returns what to do.
    pub fn on_event(&mut self, now: Instant, event: Event) -> Option<Action> {
        match event {
            Event::StopRequested => {
                if self.stop_requested {
                    return None;
                }
                self.stop_requested = true;
                return Some(Action::TerminateLearner);
            }
            Event::Status { beat, done } => {
                if beat != self.beat {
                    self.beat = beat;
                    self.last_beat = now;
                }
                self.done = done;
            }
            Event::Stopped { child, stopped } => return self.on_stopped(now, child, stopped),
            Event::Exited {
                child: Role::Learner,
                status,
            } => {
                if self.learner_ended.is_none() {
                    self.learner_ended = Some(now);
                    let clean = status.success()
                        || (self.stop_requested && status.code() == Some(INTERRUPTED));
                    if !clean {
                        self.fail(Failure::LearnerExited(status));
                    }
                    // The learner exits 0 only when the episode budget is spent, also when its
                    // last status was not received.
                    if status.success() && !self.stop_requested {
                        self.done = true;
                    }
                }
            }
            Event::Exited {
                child: Role::Evaluator,
                status,
            } => {
                if self.evaluator_running {
                    self.evaluator_running = false;
                    let expected = self.learner_ended.is_some() || self.stop_requested;
                    let interrupted = expected && status.code() == Some(INTERRUPTED);
                    if !status.success() && !interrupted {
                        self.fail(Failure::EvaluatorExited(status));
                    }
                }
            }
            Event::Exited {
                child: Role::Actor(actor),
                status,
            } => return self.actor_exited(actor, status),
        }
        None
    }

    fn actor_exited(&mut self, actor: usize, status: ExitStatus) -> Option<Action> {
        if !std::mem::replace(&mut self.actor_running[actor], false) {
            return None;
        }
        // exit 0 means the learner said stop; only a failed or killed actor is replaced
        let stopping = status.success()
            || self.done
            || self.learner_ended.is_some()
            || self.stop_requested
            || self.failure.is_some();
        if stopping {
            return None;
        }
        if self.generations[actor] >= MAX_RESPAWNS {
            self.fail(Failure::ActorDiedTooOften { actor });
            return None;
        }
        self.generations[actor] += 1;
        self.actor_running[actor] = true;
        Some(Action::Respawn {
            actor,
            generation: self.generations[actor],
            status,
        })
    }

    /// Whether the run is over at `now`, and how.
    pub fn outcome(&mut self, now: Instant) -> Option<Outcome> {
        if self.learner_ended.is_none()
            && now.duration_since(self.last_beat) > self.heartbeat_timeout
        {
            self.fail(Failure::LearnerSilent);
        }
        if let Some(failure) = self.failure {
            return Some(Outcome::Failed(failure));
        }
        let all_exited = self.learner_ended.is_some()
            && !self.evaluator_running
            && !self.actor_running.iter().any(|&r| r);
        if all_exited {
            return Some(Outcome::Done);
        }
        // After training finished (not stopped) the evaluator evaluates the final checkpoint: the
        // Sheldon grid, probes and readouts take minutes at the paper's sizes, so only the actors, and an
        // evaluator told to stop, are held to the grace period.
        let lingering = self.actor_running.iter().any(|&r| r)
            || (self.evaluator_running && !self.evaluator_at_final_work());
        if lingering
            && self
                .learner_ended
                .is_some_and(|t| now.duration_since(t) > STOP_GRACE)
        {
            self.fail(Failure::DidNotStop);
            return Some(Outcome::Failed(Failure::DidNotStop));
        }
        None
    }

    /// Whether the evaluator is still busy with the final evaluation of a finished run (the learner
    /// ended cleanly after reporting done, and no stop was requested).
    pub fn evaluator_at_final_work(&self) -> bool {
        self.evaluator_running
            && self.done
            && !self.stop_requested
            && self.learner_ended.is_some()
            && self.failure.is_none()
    }

    /// The first failure is the one reported.
    fn fail(&mut self, failure: Failure) {
        self.failure.get_or_insert(failure);
    }
}

#[cfg(test)]
mod tests {
    use std::os::unix::process::ExitStatusExt;

    use super::*;

    fn code(c: i32) -> ExitStatus {
        ExitStatus::from_raw(c << 8)
    }

    fn killed() -> ExitStatus {
        ExitStatus::from_raw(9)
    }

    fn exited(child: Role, status: ExitStatus) -> Event {
        Event::Exited { child, status }
    }

    #[test]
    fn an_actor_killed_mid_run_is_respawned_as_the_next_generation() {
        let t0 = Instant::now();
        let mut s = Supervisor::new(3, t0, HEARTBEAT_TIMEOUT);
        assert_eq!(
            s.on_event(t0, exited(Role::Actor(1), killed())),
            Some(Action::Respawn {
                actor: 1,
                generation: 1,
                status: killed()
            })
        );
        assert_eq!(
            s.on_event(t0, exited(Role::Actor(1), code(1))),
            Some(Action::Respawn {
                actor: 1,
                generation: 2,
                status: code(1)
            })
        );
        assert_eq!(s.outcome(t0), None);
    }

    #[test]
    fn an_actor_that_exits_cleanly_is_not_respawned() {
        let t0 = Instant::now();
        let mut s = Supervisor::new(1, t0, HEARTBEAT_TIMEOUT);
        assert_eq!(s.on_event(t0, exited(Role::Actor(0), code(0))), None);
    }

    #[test]
    fn an_actor_dying_once_the_learner_reported_done_is_not_respawned() {
        let t0 = Instant::now();
        let mut s = Supervisor::new(1, t0, HEARTBEAT_TIMEOUT);
        s.on_event(
            t0,
            Event::Status {
                beat: 1,
                done: true,
            },
        );
        assert_eq!(s.on_event(t0, exited(Role::Actor(0), code(1))), None);
    }

    #[test]
    fn an_actor_dying_after_the_learner_exited_cleanly_is_not_respawned() {
        let t0 = Instant::now();
        let mut s = Supervisor::new(1, t0, HEARTBEAT_TIMEOUT);
        // the learner's done status may never have been read
        s.on_event(t0, exited(Role::Learner, code(0)));
        assert_eq!(s.on_event(t0, exited(Role::Actor(0), killed())), None);
    }

    #[test]
    fn a_learner_death_fails_the_run_and_no_actor_is_respawned_after_it() {
        let t0 = Instant::now();
        let mut s = Supervisor::new(2, t0, HEARTBEAT_TIMEOUT);
        s.on_event(t0, exited(Role::Learner, killed()));
        assert_eq!(s.on_event(t0, exited(Role::Actor(0), code(1))), None);
        assert_eq!(
            s.outcome(t0),
            Some(Outcome::Failed(Failure::LearnerExited(killed())))
        );
    }

    #[test]
    fn a_stop_request_terminates_the_learner_once_and_the_interrupted_run_ends_cleanly() {
        let t0 = Instant::now();
        let mut s = Supervisor::new(2, t0, HEARTBEAT_TIMEOUT);
        assert_eq!(
            s.on_event(t0, Event::StopRequested),
            Some(Action::TerminateLearner)
        );
        assert_eq!(s.on_event(t0, Event::StopRequested), None);
        s.on_event(t0, exited(Role::Learner, code(INTERRUPTED)));
        assert_eq!(s.outcome(t0), None, "the others are still running");
        s.on_event(t0, exited(Role::Evaluator, code(INTERRUPTED)));
        assert_eq!(
            s.on_event(t0, exited(Role::Actor(0), code(INTERRUPTED))),
            None
        );
        s.on_event(t0, exited(Role::Actor(1), code(0)));
        assert_eq!(s.outcome(t0), Some(Outcome::Done));
    }

    #[test]
    fn a_learner_exiting_interrupted_without_a_stop_request_fails_the_run() {
        let t0 = Instant::now();
        let mut s = Supervisor::new(1, t0, HEARTBEAT_TIMEOUT);
        s.on_event(t0, exited(Role::Learner, code(INTERRUPTED)));
        assert_eq!(
            s.outcome(t0),
            Some(Outcome::Failed(Failure::LearnerExited(code(INTERRUPTED))))
        );
    }

    #[test]
    fn an_actor_slot_is_given_up_after_its_last_allowed_respawn() {
        let t0 = Instant::now();
        let mut s = Supervisor::new(1, t0, HEARTBEAT_TIMEOUT);
        for generation in 1..=MAX_RESPAWNS {
            let action = s.on_event(t0, exited(Role::Actor(0), killed()));
            assert!(
                matches!(action, Some(Action::Respawn { generation: g, .. }) if g == generation)
            );
        }
        assert_eq!(s.on_event(t0, exited(Role::Actor(0), killed())), None);
        assert_eq!(
            s.outcome(t0),
            Some(Outcome::Failed(Failure::ActorDiedTooOften { actor: 0 }))
        );
    }

    #[test]
    fn a_learner_whose_heartbeat_stops_fails_the_run_after_the_timeout_and_a_beat_resets_it() {
        let t0 = Instant::now();
        let mut s = Supervisor::new(1, t0, HEARTBEAT_TIMEOUT);
        let t1 = t0 + HEARTBEAT_TIMEOUT - Duration::from_secs(1);
        s.on_event(
            t1,
            Event::Status {
                beat: 7,
                done: false,
            },
        );
        s.on_event(
            t1 + Duration::from_secs(100),
            Event::Status {
                beat: 7,
                done: false,
            },
        );
        assert_eq!(
            s.outcome(t0 + HEARTBEAT_TIMEOUT + Duration::from_secs(1)),
            None
        );
        assert_eq!(
            s.outcome(t1 + HEARTBEAT_TIMEOUT + Duration::from_secs(1)),
            Some(Outcome::Failed(Failure::LearnerSilent)),
            "the same beat again is no heartbeat"
        );
    }

    #[test]
    fn children_still_running_after_the_grace_that_follows_the_learners_end_fail_the_run() {
        let t0 = Instant::now();
        let mut s = Supervisor::new(1, t0, HEARTBEAT_TIMEOUT);
        s.on_event(
            t0,
            Event::Status {
                beat: 1,
                done: true,
            },
        );
        s.on_event(t0, exited(Role::Learner, code(0)));
        s.on_event(t0, exited(Role::Evaluator, code(0)));
        assert_eq!(s.outcome(t0 + STOP_GRACE / 2), None);
        assert_eq!(
            s.outcome(t0 + STOP_GRACE * 2),
            Some(Outcome::Failed(Failure::DidNotStop))
        );
    }

    #[test]
    fn the_evaluator_of_a_finished_run_may_work_past_the_grace_but_not_after_a_stop() {
        let t0 = Instant::now();
        let mut s = Supervisor::new(1, t0, HEARTBEAT_TIMEOUT);
        s.on_event(
            t0,
            Event::Status {
                beat: 1,
                done: true,
            },
        );
        s.on_event(t0, exited(Role::Actor(0), code(0)));
        s.on_event(t0, exited(Role::Learner, code(0)));
        assert!(s.evaluator_at_final_work());
        assert_eq!(s.outcome(t0 + STOP_GRACE * 10), None);
        s.on_event(t0 + STOP_GRACE * 10, exited(Role::Evaluator, code(0)));
        assert_eq!(s.outcome(t0 + STOP_GRACE * 10), Some(Outcome::Done));

        let mut stopped = Supervisor::new(1, t0, HEARTBEAT_TIMEOUT);
        stopped.on_event(t0, Event::StopRequested);
        stopped.on_event(
            t0,
            Event::Status {
                beat: 1,
                done: true,
            },
        );
        stopped.on_event(t0, exited(Role::Actor(0), code(0)));
        stopped.on_event(t0, exited(Role::Learner, code(INTERRUPTED)));
        assert!(!stopped.evaluator_at_final_work());
        assert_eq!(
            stopped.outcome(t0 + STOP_GRACE * 2),
            Some(Outcome::Failed(Failure::DidNotStop))
        );
    }

    #[test]
    fn the_evaluator_failing_fails_the_run_but_interrupted_after_the_learner_it_does_not() {
        let t0 = Instant::now();
        let mut s = Supervisor::new(1, t0, HEARTBEAT_TIMEOUT);
        s.on_event(t0, exited(Role::Evaluator, code(INTERRUPTED)));
        assert_eq!(
            s.outcome(t0),
            Some(Outcome::Failed(Failure::EvaluatorExited(code(INTERRUPTED))))
        );
        let mut s = Supervisor::new(1, t0, HEARTBEAT_TIMEOUT);
        s.on_event(t0, exited(Role::Learner, code(0)));
        s.on_event(t0, exited(Role::Evaluator, code(INTERRUPTED)));
        s.on_event(t0, exited(Role::Actor(0), code(0)));
        assert_eq!(s.outcome(t0), Some(Outcome::Done));
    }

    fn stopped(child: Role, stopped: bool) -> Event {
        Event::Stopped { child, stopped }
    }

    #[test]
    fn an_actor_stopped_for_the_heartbeat_timeout_is_killed_and_then_respawned() {
        let t0 = Instant::now();
        let timeout = Duration::from_secs(5);
        let mut s = Supervisor::new(2, t0, timeout);
        assert_eq!(s.on_event(t0, stopped(Role::Actor(1), true)), None);
        assert_eq!(
            s.on_event(t0 + timeout, stopped(Role::Actor(1), true)),
            None
        );
        let late = t0 + timeout + Duration::from_millis(1);
        assert_eq!(
            s.on_event(late, stopped(Role::Actor(1), true)),
            Some(Action::Kill {
                child: Role::Actor(1)
            })
        );
        let beat = Event::Status {
            beat: 1,
            done: false,
        };
        s.on_event(late, beat);
        assert_eq!(s.outcome(late), None, "a hung actor does not fail the run");
        assert!(matches!(
            s.on_event(late, exited(Role::Actor(1), killed())),
            Some(Action::Respawn {
                actor: 1,
                generation: 1,
                ..
            })
        ));
    }

    #[test]
    fn a_child_that_runs_again_before_the_timeout_is_not_hung() {
        let t0 = Instant::now();
        let timeout = Duration::from_secs(5);
        let mut s = Supervisor::new(1, t0, timeout);
        s.on_event(t0, stopped(Role::Actor(0), true));
        s.on_event(t0 + Duration::from_secs(4), stopped(Role::Actor(0), false));
        // stopped again: the clock starts again
        s.on_event(t0 + Duration::from_secs(6), stopped(Role::Actor(0), true));
        assert_eq!(
            s.on_event(t0 + Duration::from_secs(10), stopped(Role::Actor(0), true)),
            None
        );
    }

    #[test]
    fn a_hung_learner_or_evaluator_is_killed_and_fails_the_run_naming_it() {
        let t0 = Instant::now();
        let timeout = Duration::from_secs(5);
        let late = t0 + timeout * 2;
        for child in [Role::Learner, Role::Evaluator] {
            let mut s = Supervisor::new(1, t0, timeout);
            s.on_event(t0, stopped(child, true));
            s.on_event(
                late,
                Event::Status {
                    beat: 1,
                    done: false,
                },
            );
            assert_eq!(
                s.on_event(late, stopped(child, true)),
                Some(Action::Kill { child })
            );
            assert_eq!(s.outcome(late), Some(Outcome::Failed(Failure::Hung(child))));
        }
    }

    #[test]
    fn the_learners_silence_is_judged_by_the_runs_heartbeat_timeout() {
        let t0 = Instant::now();
        let mut s = Supervisor::new(1, t0, Duration::from_secs(3));
        assert_eq!(s.outcome(t0 + Duration::from_secs(3)), None);
        assert_eq!(
            s.outcome(t0 + Duration::from_millis(3001)),
            Some(Outcome::Failed(Failure::LearnerSilent))
        );
    }
}
