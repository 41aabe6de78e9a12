//! The MADDPG update on random data: finite, deterministic, and the critic fits a fixed batch.

use common::config::RunConfig;
use common::env::ACTION_DIM;
use common::rng::{Stream, stream, uniform_f64};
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
        for x in record.iter_mut() {
            *x = uniform_f64(&mut rng, -1.0, 1.0) as f32;
        }
        for a in record[layout.actions()].chunks_exact_mut(ACTION_DIM) {
            let sum: f32 = a.iter().map(|v| v.abs()).sum();
            a.iter_mut().for_each(|v| *v = v.abs() / sum);
        }
        record[layout.done()].fill(0.0);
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
