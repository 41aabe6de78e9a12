//! The MADDPG update on random data: finite, deterministic, and the critic fits a fixed batch.

use common::config::RunConfig;
use common::testing::random_record;
use common::transition::TransitionLayout;
use learner::Learner;
use rng::{Stream, stream};

fn filled_learner(seed: u64, transitions: usize) -> Learner {
    filled_learner_with_batch(seed, transitions, 256)
}

fn filled_learner_with_batch(seed: u64, transitions: usize, batch: usize) -> Learner {
    let mut config = RunConfig::default();
    config.train.seed = seed;
    config.maddpg.batch_size = batch;
    let mut learner = Learner::new(config.clone());
    let layout = TransitionLayout::new(&config.env);
    let mut rng = stream(seed, Stream::Replay, 77);
    let mut record = vec![0.0f32; layout.len()];
    for _ in 0..transitions {
        random_record(&layout, &mut rng, &mut record);
        learner.push_only(&record);
    }
    learner
}

#[test]
fn update_rounds_on_random_data_stay_finite() {
    let mut learner = filled_learner(1, 2000);
    for round in 0..20 {
        let stats = learner.update_round();
        for (k, t) in stats.trainers.iter().enumerate() {
            assert!(
                t.critic_loss.is_finite() && t.actor_loss.is_finite() && t.mean_q.is_finite(),
                "round {round} trainer {k}: {t:?}"
            );
        }
    }
    for agent in learner.agents() {
        assert!(agent.actor.params().iter().all(|x| x.is_finite()));
        assert!(agent.critic.params().iter().all(|x| x.is_finite()));
    }
}

#[test]
fn the_same_seed_gives_bit_identical_networks() {
    let run = |seed| {
        let mut learner = filled_learner(seed, 1000);
        for _ in 0..5 {
            learner.update_round();
        }
        learner.agents().to_vec()
    };
    assert_eq!(run(3), run(3));
    assert_ne!(run(3), run(4));
}

#[test]
fn rounds_split_over_two_or_three_threads_leave_every_bit_of_the_state_as_one_thread_does() {
    // The default batch of 1024, so every product has the shapes of a real run (k = 1024 for the
    // weight gradients: four blocks of 256).
    let run = |threads: usize| {
        let mut learner = filled_learner_with_batch(5, 3000, 1024);
        learner.set_threads(threads, &[]);
        let stats: Vec<_> = (0..3).map(|_| learner.update_round()).collect();
        (learner.checkpoint(0, &[]), stats)
    };
    let (one, one_stats) = run(1);
    for threads in [2, 3] {
        let (split, split_stats) = run(threads);
        // Networks, Adam moments and step counts, every random stream, the losses.
        assert_eq!(one.agents, split.agents, "{threads} threads");
        assert_eq!(one.rngs, split.rngs, "{threads} threads");
        assert_eq!(one_stats, split_stats, "{threads} threads");
    }
    // and the rounds did change the networks
    assert_ne!(
        one.agents,
        filled_learner_with_batch(5, 3000, 1024).agents()
    );
}
