//! The intention objective in the learner: the head learns labels its inputs determine, the update
//! stays bit-identical across thread counts with it, and without it nothing of the update changes.

use common::config::{IntentionConfig, RunConfig};
use common::testing::random_record;
use common::transition::TransitionLayout;
use learner::Learner;
use nn::Activations;
use rng::{ProjectRng, Stream, stream};

/// A record whose agents all see agent 0's observation and all end on landmark argmax(o₀[0..3])
/// (so every trainer's h₁ can tell every other agent's final landmark).
fn determined_record(layout: &TransitionLayout, rng: &mut ProjectRng, record: &mut [f32]) {
    random_record(layout, rng, record);
    let d = layout.obs_dim;
    let obs = layout.obs();
    let first: Vec<f32> = record[obs.start..obs.start + d].to_vec();
    for j in 1..layout.n_agents {
        record[obs.start + j * d..obs.start + (j + 1) * d].copy_from_slice(&first);
    }
    record[layout.trainer()].fill(0.0);
    let label = (0..3)
        .max_by(|&a, &b| first[a].total_cmp(&first[b]))
        .unwrap();
    record[layout.final_landmarks()].fill(label as f32);
}

fn intention_learner(seed: u64, batch: usize, transitions: usize) -> (Learner, ProjectRng) {
    let mut config = RunConfig::default();
    config.train.seed = seed;
    config.maddpg.batch_size = batch;
    config.intention = Some(IntentionConfig { weight: 1.0 });
    let mut learner = Learner::new(config.clone());
    let layout = TransitionLayout::for_run(&config);
    let mut rng = stream(seed, Stream::Replay, 78);
    let mut record = vec![0.0f32; layout.len()];
    for _ in 0..transitions {
        determined_record(&layout, &mut rng, &mut record);
        learner.push_only(&record);
    }
    (learner, rng)
}

/// The share of fresh records on which trainer k's head names every other agent's final landmark.
fn head_accuracy(learner: &Learner, rng: &mut ProjectRng, records: usize) -> f64 {
    let layout = TransitionLayout::for_run(learner.config());
    let mut record = vec![0.0f32; layout.len()];
    let (mut right, mut total) = (0usize, 0usize);
    for _ in 0..records {
        determined_record(&layout, rng, &mut record);
        let label = record[layout.final_landmarks().start] as usize;
        for (k, agent) in learner.agents().iter().enumerate() {
            let obs = &record[layout.obs().start + k * layout.obs_dim..][..layout.obs_dim];
            let mut act = Activations::new(agent.actor.shape(), 1);
            let x = nalgebra::DMatrix::from_column_slice(layout.obs_dim, 1, obs);
            agent.actor.forward(&x, &mut act);
            let head = &agent.intention.as_ref().expect("a head").head;
            let mut p = vec![0.0; head.shape().outputs()];
            head.probabilities(act.h1.as_slice(), &mut p);
            for group in p.chunks_exact(3) {
                let best = (0..3)
                    .max_by(|&a, &b| group[a].total_cmp(&group[b]))
                    .unwrap();
                right += usize::from(best == label);
                total += 1;
            }
        }
    }
    right as f64 / total as f64
}

#[test]
fn the_head_learns_final_landmarks_that_its_hidden_layer_determines() {
    let (mut learner, mut rng) = intention_learner(2, 256, 3000);
    let before = head_accuracy(&learner, &mut rng, 200);
    for _ in 0..150 {
        for t in learner.update_round().trainers {
            assert!(t.actor_loss.is_finite(), "{t:?}");
        }
    }
    let after = head_accuracy(&learner, &mut rng, 200);
    eprintln!("head accuracy {before:.3} → {after:.3}");
    assert!(before < 0.5, "a zero head is at chance: {before}");
    assert!(after > 0.8, "the head did not learn: {before} → {after}");
}

#[test]
fn intention_rounds_over_two_threads_leave_every_bit_as_one_thread_does() {
    let run = |threads: usize| {
        let (mut learner, _) = intention_learner(5, 1024, 3000);
        learner.set_threads(threads, &[]);
        let stats: Vec<_> = (0..3).map(|_| learner.update_round()).collect();
        (learner.checkpoint(0, &[]), stats)
    };
    let (one, one_stats) = run(1);
    let (two, two_stats) = run(2);
    assert_eq!(one.agents, two.agents);
    assert_eq!(one_stats, two_stats);
    let head = one.agents[0].intention.as_ref().unwrap();
    assert!(
        head.head.params().iter().any(|&p| p != 0.0),
        "the head moved"
    );
}
