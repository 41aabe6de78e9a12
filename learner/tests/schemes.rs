//! The update rounds of the training schemes (reference §3.2–3.4) on random data.

use common::config::{RunConfig, Scheme, SharedUpdates, ShuffleOrdering};
use common::seating::Seating;
use common::testing::random_record;
use common::transition::TransitionLayout;
use learner::Learner;
use rng::{Stream, below, shuffle, stream};

fn config(scheme: Scheme) -> RunConfig {
    let mut config = RunConfig::default();
    config.train.scheme = scheme;
    config.train.seed = 5;
    config.maddpg.batch_size = 64;
    config.maddpg.hidden = 16;
    config
}

/// `transitions` random records observed one by one (no schedule: `push_only` plus the order of
/// `observe` is what matters, so records go through `observe` with an unreachable `min_replay`).
/// `permute`: each record's trainer ids are a random permutation (else the identity).
fn fill(learner: &mut Learner, transitions: usize, permute: bool) {
    let layout = TransitionLayout::new(&learner.config().env);
    let mut rng = stream(9, Stream::Replay, 77);
    let mut record = vec![0.0f32; layout.len()];
    for _ in 0..transitions {
        random_record(&layout, &mut rng, &mut record);
        let mut trainer: Vec<usize> = (0..3).collect();
        let mut next = trainer.clone();
        if permute {
            shuffle(&mut rng, &mut trainer);
            shuffle(&mut rng, &mut next);
        }
        Seating {
            trainer,
            member: vec![0; 3],
        }
        .write(&mut record[layout.seating()]);
        Seating {
            trainer: next,
            member: vec![0; 3],
        }
        .write(&mut record[layout.next_seating()]);
        assert!(learner.observe(&record).is_none());
    }
}

fn learner(config: RunConfig, transitions: usize, permute: bool) -> Learner {
    let mut config = config;
    config.maddpg.min_replay = usize::MAX;
    let mut learner = Learner::new(config);
    fill(&mut learner, transitions, permute);
    learner
}

#[test]
fn the_clean_shuffle_with_identity_seatings_updates_exactly_as_vanilla() {
    let mut vanilla = learner(config(Scheme::Vanilla), 500, false);
    let mut clean = config(Scheme::Shuffle);
    clean.scheme_options.shuffle_ordering = ShuffleOrdering::Clean;
    let mut clean = learner(clean, 500, false);
    let mut published = learner(config(Scheme::Shuffle), 500, false);
    for _ in 0..3 {
        assert_eq!(vanilla.update_round(), clean.update_round());
        published.update_round();
    }
    assert_eq!(vanilla.agents(), clean.agents());
    assert_eq!(
        vanilla.agents(),
        published.agents(),
        "σ = identity: both orderings are vanilla"
    );
}

#[test]
fn the_published_and_clean_shuffle_orderings_differ_when_trainers_move() {
    let mut clean = config(Scheme::Shuffle);
    clean.scheme_options.shuffle_ordering = ShuffleOrdering::Clean;
    let mut clean = learner(clean, 500, true);
    let mut published = learner(config(Scheme::Shuffle), 500, true);
    let mut vanilla = learner(config(Scheme::Vanilla), 500, true);
    clean.update_round();
    published.update_round();
    vanilla.update_round();
    assert_ne!(clean.agents(), published.agents());
    assert_ne!(
        clean.agents(),
        vanilla.agents(),
        "clean reads each trainer's own buffer, not env order"
    );
}

#[test]
fn shared_once_updates_exactly_one_actor_and_critic_per_round() {
    let mut shared = learner(config(Scheme::Shared), 500, false);
    assert_eq!(shared.agents().len(), 1);
    assert_eq!(shared.actors().count(), 1);
    for round in 1..=3 {
        assert_eq!(shared.update_round().trainers.len(), 1);
        let a = &shared.agents()[0];
        assert_eq!((a.actor_opt.steps(), a.critic_opt.steps()), (round, round));
    }
}

#[test]
fn shared_all_trains_one_set_of_networks_with_three_adam_states() {
    let mut c = config(Scheme::Shared);
    c.scheme_options.shared_updates = SharedUpdates::All;
    let mut shared = learner(c, 500, false);
    assert_eq!(shared.agents().len(), 3);
    assert_eq!(shared.actors().count(), 1);
    let round = shared.update_round();
    assert_eq!(round.trainers.len(), 3);
    let agents = shared.agents();
    for a in agents {
        assert_eq!(a.actor.params(), agents[0].actor.params());
        assert_eq!(a.target_critic.params(), agents[0].target_critic.params());
        assert_eq!(a.critic_opt.steps(), 1);
    }
    assert_ne!(
        agents[0].critic_opt, agents[1].critic_opt,
        "each trainer its own moments"
    );
}

#[test]
fn the_ensemble_updates_nine_trainers_with_target_members_from_their_seeded_stream() {
    let run = || {
        let mut ensemble = learner(config(Scheme::Ensemble), 500, false);
        assert_eq!(ensemble.agents().len(), 9);
        assert_eq!(ensemble.update_round().trainers.len(), 9);
        ensemble
    };
    let (a, b) = (run(), run());
    assert_eq!(a.agents(), b.agents());
    for agent in a.agents() {
        assert_eq!(agent.actor_opt.steps(), 1);
    }
    // 9 updates × 3 target members, drawn in (i, k, j) order
    let mut expected = stream(5, Stream::TargetMembers, 0);
    for _ in 0..27 {
        below(&mut expected, 3);
    }
    assert_eq!(a.checkpoint(0, &[]).rngs.target_members, expected);
}

#[test]
fn the_rounds_of_every_scheme_over_two_threads_leave_every_bit_as_one_thread_does() {
    // wide enough that the gathers, the passes, Adam and Polyak all split
    for (scheme, permute) in [
        (Scheme::Vanilla, false),
        (Scheme::Shuffle, true),
        (Scheme::Shared, false),
        (Scheme::Ensemble, true),
    ] {
        let run = |threads: usize| {
            let mut c = config(scheme);
            (c.maddpg.batch_size, c.maddpg.hidden) = (256, 64);
            let mut learner = learner(c, 1000, permute);
            learner.set_threads(threads, &[]);
            let stats: Vec<_> = (0..2).map(|_| learner.update_round()).collect();
            (learner.checkpoint(0, &[]), stats)
        };
        let ((one, one_stats), (two, two_stats)) = (run(1), run(2));
        assert_eq!(one.agents, two.agents, "{scheme:?}");
        assert_eq!(one.rngs, two.rngs, "{scheme:?}");
        assert_eq!(one_stats, two_stats, "{scheme:?}");
    }
}
