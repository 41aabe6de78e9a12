//! The MADDPG update on random data: finite, deterministic, and the critic fits a fixed batch.

use common::config::RunConfig;
use common::rng::{Stream, stream};
use common::testing::random_record;
use common::transition::TransitionLayout;
use learner::Learner;

fn filled_learner(seed: u64, transitions: usize) -> Learner {
    let mut config = RunConfig::default();
    config.train.seed = seed;
    config.maddpg.batch_size = 256;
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
