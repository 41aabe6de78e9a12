use std::path::PathBuf;

use super::*;
use crate::checkpoint::Checkpoint;
use crate::config::{RunConfig, Scheme};
use crate::testing::small_checkpoint;
use mpe::SimpleSpread;
use rng::{Stream, stream};

fn run_config(scheme: Scheme) -> RunConfig {
    let mut config = RunConfig::default();
    config.train.scheme = scheme;
    config
}

fn streams(n: usize) -> TableStreams {
    TableStreams {
        members: stream(7, Stream::Evaluation, 2),
        noise: (0..n)
            .map(|i| stream(7, Stream::Evaluation, 100 + i as u64))
            .collect(),
    }
}

/// A fresh episode's observations of the default environment, from seed `seed`.
fn observations(seed: u64) -> Vec<f32> {
    let mut env = SimpleSpread::new(EnvConfig::default());
    env.reset(&mut stream(seed, Stream::Evaluation, 0));
    let mut obs = vec![0.0f32; 3 * 18];
    env.observe_all(&mut obs);
    obs
}

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("intentions-partner-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn the_nearest_landmark_is_the_shortest_offset_and_the_first_of_equals() {
    let mut obs = [0.0f32; 18];
    obs[4..10].copy_from_slice(&[0.5, 0.5, -0.2, 0.1, 0.3, 0.0]);
    assert_eq!(nearest(&obs, 3), 1);
    obs[4..10].copy_from_slice(&[0.1, 0.0, 0.0, 0.1, -0.1, 0.0]);
    assert_eq!(nearest(&obs, 3), 0, "all at 0.1: the first");
    let mut a = [0.0f32; 5];
    let mut table = Table::new(
        Lineup {
            runs: vec![],
            seats: vec![Partner::Nearest { landmarks: 3 }; 3],
            env: EnvConfig::default(),
            episode_len: 25,
        },
        streams(3),
    );
    let all = observations(4);
    let mut actions = [0.0f32; 15];
    table.act(&all, &mut actions);
    for i in 0..3 {
        let o = &all[i * 18..(i + 1) * 18];
        Sheldon::new(nearest(o, 3)).act(o, &mut a);
        assert_eq!(&actions[i * 5..(i + 1) * 5], &a, "slot {i}");
    }
}

#[test]
fn random_actions_are_uniform_on_the_simplex_and_replay_from_their_stream() {
    let mut rng = stream(1, Stream::Evaluation, 100);
    let mut mean = [0.0f64; 5];
    let mut below_fifth = 0;
    let draws = 20_000;
    for _ in 0..draws {
        let mut a = [0.0f32; 5];
        random_simplex(&mut rng, &mut a);
        assert!(a.iter().all(|&x| x > 0.0));
        assert!((a.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        for k in 0..5 {
            mean[k] += f64::from(a[k]) / draws as f64;
        }
        below_fifth += usize::from(a[0] < 0.2);
    }
    // Dirichlet(1,…,1): each coordinate has mean 1/5 and P(a_0 < 1/5) = 1 − (4/5)^4 = 0.5904.
    assert!(mean.iter().all(|m| (m - 0.2).abs() < 0.005), "{mean:?}");
    let share = below_fifth as f64 / draws as f64;
    assert!((share - 0.5904).abs() < 0.015, "{share}");
    let (mut x, mut y) = ([0.0f32; 5], [0.0f32; 5]);
    random_simplex(&mut stream(2, Stream::Evaluation, 100), &mut x);
    random_simplex(&mut stream(2, Stream::Evaluation, 100), &mut y);
    assert_eq!(x, y);
}

#[test]
fn a_noisy_partner_at_temperature_one_acts_as_the_training_exploration_bit_for_bit() {
    let checkpoint = small_checkpoint(run_config(Scheme::Vanilla), 8, 2);
    let run = SeatedRun::from_checkpoint("a", &checkpoint);
    let seat = |agent| TrainedSeat {
        run: 0,
        agent,
        member: None,
    };
    let lineup = Lineup {
        seats: (0..3)
            .map(|i| Partner::Noisy {
                seat: seat(i),
                tau: 1.0,
            })
            .collect(),
        env: run.env,
        episode_len: 25,
        runs: vec![run.clone()],
    };
    let mut table = Table::new(lineup, streams(3));
    table.begin_episode();
    let obs = observations(5);
    let mut actions = [0.0f32; 15];
    table.act(&obs, &mut actions);
    let mut policy = Policy::new(run.actors.clone());
    for i in 0..3 {
        let mut rng = streams(3).noise[i].clone();
        let mut a = [0.0f32; 5];
        policy.act(
            i,
            &obs[i * 18..(i + 1) * 18],
            ActionMode::Sample,
            &mut rng,
            &mut a,
        );
        assert_eq!(&actions[i * 5..(i + 1) * 5], &a, "slot {i}");
    }
}

#[test]
fn a_low_temperature_is_nearly_one_hot_and_a_high_one_nearly_uniform() {
    let checkpoint = small_checkpoint(run_config(Scheme::Vanilla), 8, 3);
    let run = SeatedRun::from_checkpoint("a", &checkpoint);
    // 3 slots × 40 observations per temperature, each slot with fresh noise.
    let play = |tau: f32| {
        let seat = TrainedSeat {
            run: 0,
            agent: 0,
            member: None,
        };
        let lineup = Lineup {
            seats: vec![Partner::Noisy { seat, tau }; 3],
            env: run.env,
            episode_len: 25,
            runs: vec![run.clone()],
        };
        let mut table = Table::new(lineup, streams(3));
        let mut all = Vec::new();
        for seed in 0..40 {
            let mut actions = [0.0f32; 15];
            table.act(&observations(seed), &mut actions);
            all.extend_from_slice(&actions);
        }
        all
    };
    let peaked = play(0.01)
        .chunks(5)
        .filter(|a| a.iter().copied().fold(0.0, f32::max) > 0.99)
        .count();
    assert!(peaked >= 110, "{peaked} of 120 actions nearly one-hot");
    for a in play(1000.0).chunks(5) {
        assert!(a.iter().all(|&x| (x - 0.2).abs() < 0.01), "{a:?}");
    }
}

#[test]
fn an_ensemble_agent_uses_the_member_drawn_for_it_or_the_fixed_one() {
    let checkpoint = small_checkpoint(run_config(Scheme::Ensemble), 8, 4);
    let run = SeatedRun::from_checkpoint("e", &checkpoint);
    assert_eq!(run.actors.len(), 9);
    let drawn = Lineup::own(run.clone());
    let mut fixed = drawn.clone();
    fixed.seats[1] = Partner::Trained(TrainedSeat {
        run: 0,
        agent: 1,
        member: Some(2),
    });
    let mut policy = Policy::new(run.actors.clone());
    let (mut t_drawn, mut t_fixed) = (Table::new(drawn, streams(3)), Table::new(fixed, streams(3)));
    let mut members = streams(3).members;
    let obs = observations(7);
    let mut no_noise = stream(0, Stream::Evaluation, 1);
    for _ in 0..20 {
        t_drawn.begin_episode();
        t_fixed.begin_episode();
        let seating = run.rule.episode(&mut members);
        let (mut a, mut b) = ([0.0f32; 15], [0.0f32; 15]);
        t_drawn.act(&obs, &mut a);
        t_fixed.act(&obs, &mut b);
        for i in 0..3 {
            let trainer = if i == 1 { 5 } else { seating.trainer[i] };
            let mut expected = [0.0f32; 5];
            policy.act(
                seating.trainer[i],
                &obs[i * 18..(i + 1) * 18],
                ActionMode::Mode,
                &mut no_noise,
                &mut expected,
            );
            assert_eq!(&a[i * 5..(i + 1) * 5], &expected, "drawn, slot {i}");
            policy.act(
                trainer,
                &obs[i * 18..(i + 1) * 18],
                ActionMode::Mode,
                &mut no_noise,
                &mut expected,
            );
            assert_eq!(&b[i * 5..(i + 1) * 5], &expected, "fixed, slot {i}");
        }
    }
}

#[test]
fn self_and_defaults_seat_the_own_agent_of_each_slot() {
    let checkpoint = small_checkpoint(run_config(Scheme::Shared), 8, 5);
    let own = OwnRun {
        label: "own",
        checkpoint: &checkpoint,
    };
    let specs = parse_list("self,self:0,nearest").unwrap();
    let lineup = resolve(&specs, Some(own)).unwrap();
    assert_eq!(lineup.runs.len(), 1);
    assert_eq!(lineup.runs[0].actors.len(), 1, "shared: one network");
    let seat = |agent| {
        Partner::Trained(TrainedSeat {
            run: 0,
            agent,
            member: None,
        })
    };
    assert_eq!(lineup.seats[0], seat(0));
    assert_eq!(lineup.seats[1], seat(0));
    assert_eq!(lineup.seats[2], Partner::Nearest { landmarks: 3 });
}

#[test]
fn a_run_named_twice_is_loaded_once_and_its_agents_default_to_their_slots() {
    let dir = temp_dir("twice");
    let checkpoint = small_checkpoint(run_config(Scheme::Vanilla), 8, 6);
    let run = dir.join("run");
    std::fs::create_dir_all(run.join("checkpoints")).unwrap();
    let file = run.join("checkpoints").join(Checkpoint::file_name(10));
    checkpoint.save(&file).unwrap();
    let list = format!("{r},{f}:0,{r}/", r = run.display(), f = file.display());
    let lineup = resolve(&parse_list(&list).unwrap(), None).unwrap();
    assert_eq!(
        lineup.runs.len(),
        1,
        "the directory and its newest file are one run"
    );
    let agents: Vec<usize> = lineup
        .seats
        .iter()
        .map(|p| match p {
            Partner::Trained(s) => s.agent,
            other => panic!("{other:?}"),
        })
        .collect();
    assert_eq!(agents, vec![0, 0, 2]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn scripted_partners_alone_play_the_default_environment() {
    let lineup = resolve(&parse_list("sheldon:0,random,nearest").unwrap(), None).unwrap();
    assert_eq!(lineup.env, EnvConfig::default());
    assert_eq!(lineup.seats[0], Partner::Sheldon(Sheldon::new(0)));
}

#[test]
fn every_resolve_error_names_the_partner_at_fault() {
    let dir = temp_dir("errors");
    let vanilla = small_checkpoint(run_config(Scheme::Vanilla), 8, 8);
    let ensemble = small_checkpoint(run_config(Scheme::Ensemble), 8, 9);
    let mut four = run_config(Scheme::Vanilla);
    four.env.n_agents = 4;
    four.env.n_landmarks = 4;
    let four = small_checkpoint(four, 8, 10);
    for (name, c) in [("ens", &ensemble), ("four", &four)] {
        let d = dir.join(name).join("checkpoints");
        std::fs::create_dir_all(&d).unwrap();
        c.save(&d.join(Checkpoint::file_name(10))).unwrap();
    }
    std::fs::create_dir_all(dir.join("empty")).unwrap();
    let garbage = dir.join("garbage.bin");
    std::fs::write(&garbage, b"not a checkpoint").unwrap();
    let own = OwnRun {
        label: "own",
        checkpoint: &vanilla,
    };
    let p = |name: &str| dir.join(name).display().to_string();
    let cases: Vec<(String, Option<OwnRun<'_>>, &str)> = vec![
        ("self,self".into(), Some(own), "2 partners for 3 slots"),
        (
            "self,self,self".into(),
            None,
            "partner `self`: `self` names the evaluated run",
        ),
        (
            "self,self:3,self".into(),
            Some(own),
            "partner `self:3`: agent 3 is out of range",
        ),
        (
            "self,self:1.0,self".into(),
            Some(own),
            "partner `self:1.0`: a member (.0) names an ensemble member, and this run is vanilla",
        ),
        (
            format!("self,{}:1.3,self", p("ens")),
            Some(own),
            "member 3 is out of range (the ensemble has members 0..3)",
        ),
        (
            "sheldon:3,self,self".into(),
            Some(own),
            "partner `sheldon:3`: landmark 3 is out of range",
        ),
        (
            "self,shelden,self".into(),
            Some(own),
            "partner `shelden`: shelden: no such run directory or checkpoint file (partners are self",
        ),
        (
            format!("self,{},self", p("missing")),
            Some(own),
            "no such run directory or checkpoint file",
        ),
        (
            format!("self,{},self", p("empty")),
            Some(own),
            "no checkpoint in",
        ),
        (
            format!("self,{},self", garbage.display()),
            Some(own),
            "garbage.bin",
        ),
        (
            format!("self,{}:1,self", p("four")),
            Some(own),
            "the run has 4 agents and 4 landmarks, the lineup 3 and 3",
        ),
        (
            format!("noisy:{}:5:0.5,self,self", p("ens")),
            Some(own),
            "agent 5 is out of range",
        ),
    ];
    for (list, own, needle) in cases {
        let specs = parse_list(&list).unwrap();
        let e = resolve(&specs, own).unwrap_err().to_string();
        assert!(e.contains(needle), "{list}: {e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
