//! `--transport inproc`: the actor and learner libraries wired together in one process, stepped
//! serially. The credits are the learner's lockstep ones ([`Credits`] with
//! [`CreditRule::Lockstep`], the same book the iceoryx2 learner keeps): each batch runs up to the
//! next update boundary, so the acting policy takes the new weights right after each round: the
//! reference loop of reference §2.5, step for step.

use actor::core::ActorCore;
use actor::rollout::Rollout;
use anyhow::Result;
use common::checkpoint::RolloutRngs;
use learner::core::LearnerCore;
use learner::protocol::{CreditRule, Credits};

use crate::progress::{Progress, Signals};
use crate::summary::TrainSummary;

/// Trains until the episode budget is spent or a signal arrives; checkpoints as configured, at the
/// end, and on interruption.
pub fn train(
    mut core: LearnerCore,
    progress: &Progress,
    signals: &Signals,
) -> Result<TrainSummary> {
    let config = core.config().clone();
    let rngs = RolloutRngs::derive(config.train.seed, 0, 0);
    let rollout = Rollout::for_run(&config, rngs, core.take_saved_rollout(0));
    let partners = common::population::partner_actors(&config, &core.run_dir().root)?;
    let mut actor = ActorCore::new(
        0,
        rollout,
        core.learner().actors().cloned().collect(),
        partners,
    );
    let mut params = Vec::new();
    core.actor_params(&mut params);
    actor.set_weights(&params, core.weights_version());
    let mut credits = Credits::new(CreditRule::Lockstep {
        update_every: config.maddpg.update_every,
    });
    credits.connect(0);
    let mut records = Vec::new();
    let mut interrupted = None;
    loop {
        if let Some(signal) = signals.received() {
            core.interrupt()?;
            interrupted = Some(signal);
            break;
        }
        credits.grant(core.learner().steps());
        let allowed = credits.allowance(0, actor.steps());
        records.resize(allowed as usize * actor.record_len(), 0.0);
        let header = actor.produce(&mut records);
        let outcome = core.consume(&header, &records)?;
        credits.consumed(0, header.actor_steps);
        if outcome.rounds > 0 {
            core.actor_params(&mut params);
            actor.set_weights(&params, core.weights_version());
        }
        progress.update(
            core.episodes(),
            core.learner().steps(),
            core.learner().update_rounds(),
            0.0,
            core.recent_reward(),
        );
        if outcome.finished {
            break;
        }
    }
    Ok(TrainSummary {
        episodes: core.episodes(),
        steps: core.learner().steps(),
        update_rounds: core.learner().update_rounds(),
        lag_mean: 0.0,
        lag_max: 0,
        interrupted,
    })
}
