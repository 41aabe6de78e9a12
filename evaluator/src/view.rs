//! What `intentions view` does, as a library call: record a few deterministic episodes of a run's
//! agents with the partners of `--partners`, fit the linear readout on the run's self-play probes, and
//! assemble the viewer page (`analysis::viewer`).
//!
//! * **Viewed episodes** start from the resets of stream `Evaluation`, index 3 of the view's seed: a
//!   stream of their own, so they are never episodes the readout was fitted on (probes use index 0).
//!   The run's agents act as in the evaluation (softmax of the logits, the evaluation seating); their
//!   h1 and h2 are the activations of the forward pass that chose the action, as in the probes.
//! * **The readout's training set** is the run's `probes.npz` when it has one (the final probes of
//!   the run, usually 4000 episodes), otherwise a probe set of `readout_episodes` episodes recorded now
//!   with the run's seed. Either way it is self-play, and the fits use the run's seed: with the run's own
//!   probes they are exactly the fits behind its `readout.npz`.

use std::path::PathBuf;
use std::time::Instant;

use analysis::probes::Probes;
use analysis::readout::ReadoutConfig;
use analysis::viewer::page::{PageData, ViewMeta, render};
use analysis::viewer::{SeatInfo, Trajectory, ViewedEpisodes, read_out};
use common::checkpoint::Checkpoint;
use common::config::{AnalysisConfig, Scheme};
use common::env::{ACTION_DIM, EnvConfig, SimpleSpread};
use common::nn::Mlp;
use common::policy::{ActionMode, Policy};
use common::rng::{Stream, stream};
use common::seating::SeatingRule;
use common::sheldon::Sheldon;

use crate::error::EvalError;
use crate::partners::PartnerSpec;
use crate::probes::{
    ProbeConfig, empty_probes, probe_row, record, write_final_cover, write_members, write_row,
};
use crate::session::acting_actors;

/// The index of the viewer's reset stream within `Stream::Evaluation` (0: evaluation and probe
/// resets, 1: their unused noise, 2: ensemble member draws).
pub const VIEW_RESETS: u64 = 3;

/// The defaults of `intentions view`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ViewOptions {
    /// Episodes in the page.
    pub episodes: usize,
    /// Episodes of the readout's probe set when the run has no probes.npz.
    pub readout_episodes: usize,
}

impl Default for ViewOptions {
    fn default() -> Self {
        Self {
            episodes: 20,
            readout_episodes: AnalysisConfig::default().probe_episodes as usize,
        }
    }
}

/// What to record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewConfig {
    /// The environment.
    pub env: EnvConfig,
    /// Episodes to record.
    pub episodes: usize,
    /// Steps per episode.
    pub episode_len: usize,
    /// Seed of the resets (stream `Evaluation`, index [`VIEW_RESETS`]) and member draws.
    pub seed: u64,
    /// How the run's own agents are seated (the evaluation seating).
    pub seating: SeatingRule,
}

/// Runs `config.episodes` deterministic episodes with the run's `actors` (all acting networks, in
/// trainer order) in the slots `partners` marks `self`, and the scripted partners in the others.
pub fn record_view(
    actors: &[Mlp],
    partners: &[PartnerSpec],
    config: &ViewConfig,
    labels: Vec<SeatInfo>,
) -> ViewedEpisodes {
    let env_config = config.env;
    let n = env_config.n_agents;
    assert_eq!(partners.len(), n, "one partner spec per slot");
    let ensemble = config.seating.scheme == Scheme::Ensemble;
    let mut features = empty_probes(
        &env_config,
        config.episodes,
        config.episode_len,
        actors,
        ensemble,
    );
    let dims = features.dims;
    let d = dims.obs_dim;
    let mut trajectories = Vec::with_capacity(config.episodes);
    let mut policy = Policy::new(actors.to_vec());
    let mut env = SimpleSpread::new(env_config);
    let mut reset_rng = stream(config.seed, Stream::Evaluation, VIEW_RESETS);
    let mut no_noise = stream(config.seed, Stream::Evaluation, 1);
    let mut members = crate::evaluate::member_stream(config.seed);
    let mut obs = vec![0.0f32; n * d];
    let mut actions = vec![0.0f32; n * ACTION_DIM];
    let mut cover = vec![false; n * dims.landmarks];
    let self_hits = if env_config.self_collision { n } else { 0 };
    let positions = |env: &SimpleSpread| env.agents().iter().map(|a| a.pos).collect::<Vec<_>>();
    for e in 0..config.episodes {
        env.reset(&mut reset_rng);
        env.observe_all(&mut obs);
        let seating = config.seating.episode(&mut members);
        write_members(&mut features, e, &seating);
        let mut states = vec![positions(&env)];
        let mut collisions = 0.0;
        for t in 0..dims.steps {
            for (i, partner) in partners.iter().enumerate() {
                let row = probe_row(&dims, i, e, t);
                let o = &obs[i * d..(i + 1) * d];
                let a = &mut actions[i * ACTION_DIM..(i + 1) * ACTION_DIM];
                match *partner {
                    PartnerSpec::Trained => {
                        let trainer = seating.trainer[i];
                        policy.act(trainer, o, ActionMode::Mode, &mut no_noise, a);
                        write_row(&mut features, row, o, Some(policy.activations(trainer)), a);
                    }
                    PartnerSpec::Sheldon { landmark } => {
                        Sheldon::new(landmark).act(o, a);
                        write_row(&mut features, row, o, None, a);
                    }
                }
            }
            env.step(&actions);
            env.observe_all(&mut obs);
            let hits: u32 = env.outcome().collisions.iter().sum();
            collisions += f64::from(hits - self_hits as u32) / 2.0;
            states.push(positions(&env));
        }
        write_final_cover(&mut features, e, &env, &mut cover);
        trajectories.push(Trajectory {
            landmarks: env.landmarks().to_vec(),
            positions: states,
            covered: env.outcome().occupied,
            collisions,
        });
    }
    ViewedEpisodes {
        seats: labels,
        trajectories,
        features,
    }
}

/// How each slot is shown.
pub fn seat_labels(partners: &[PartnerSpec], scheme: Scheme) -> Vec<SeatInfo> {
    partners
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let label = match p {
                PartnerSpec::Trained => match scheme {
                    Scheme::Vanilla | Scheme::Shuffle => format!("trained (trainer {})", i + 1),
                    Scheme::Shared => "trained (the shared actor)".to_owned(),
                    Scheme::Ensemble => "trained (an ensemble member drawn per episode)".to_owned(),
                },
                PartnerSpec::Sheldon { landmark } => {
                    format!("Sheldon, always to L{}", landmark + 1)
                }
            };
            SeatInfo {
                kind: p.kind().to_owned(),
                label,
                reader: p.is_trained(),
                target: match p {
                    PartnerSpec::Sheldon { landmark } => Some(*landmark),
                    PartnerSpec::Trained => None,
                },
            }
        })
        .collect()
}

/// What to view.
#[derive(Debug)]
pub struct ViewRequest {
    /// The run's checkpoint (its actors and config).
    pub checkpoint: Box<Checkpoint>,
    /// The checkpoint's file name, for the page.
    pub checkpoint_name: String,
    /// The run as the user named it, for the page.
    pub run_label: String,
    /// The run's probes.npz, if it has one.
    pub run_probes: Option<PathBuf>,
    /// One spec per slot, checked against the run (`partners::check_for_run`).
    pub partners: Vec<PartnerSpec>,
    /// Episodes on the page (`--episodes`).
    pub episodes: usize,
    /// Seed of the viewed episodes' resets (`--seed`).
    pub seed: u64,
    /// Probe episodes to fit the readout on when the run has no probes.npz (`--readout-episodes`).
    pub readout_episodes: usize,
}

/// The page and how it was made.
#[derive(Debug, Clone)]
pub struct ViewOutcome {
    /// The self-contained page.
    pub html: String,
    /// Where the readout's training probes came from.
    pub readout_source: String,
    /// Episodes of those probes.
    pub readout_episodes: usize,
    /// Seconds of the readout fits.
    pub readout_seconds: f64,
    /// Seconds to record the readout's probes (0 when the run's probes.npz was read).
    pub probe_seconds: f64,
}

/// Records, fits and renders (module docs).
pub fn view(request: &ViewRequest) -> Result<ViewOutcome, EvalError> {
    let run = &request.checkpoint.config;
    let actors = acting_actors(&request.checkpoint);
    let seating = SeatingRule::evaluation(run);
    let labels = seat_labels(&request.partners, run.train.scheme);
    let config = ViewConfig {
        env: run.env,
        episodes: request.episodes,
        episode_len: run.train.episode_len,
        seed: request.seed,
        seating,
    };
    let viewed = record_view(&actors, &request.partners, &config, labels);
    let (training, source, probe_seconds) = match &request.run_probes {
        Some(path) => (
            load_matching(path, &viewed.features)?,
            path.display().to_string(),
            0.0,
        ),
        None => {
            let started = Instant::now();
            let probe_config = ProbeConfig {
                env: run.env,
                episodes: request.readout_episodes,
                episode_len: run.train.episode_len,
                seed: run.train.seed,
                seating,
            };
            let probes = record(&actors, &probe_config);
            let seconds = started.elapsed().as_secs_f64();
            (probes, "recorded now".to_owned(), seconds)
        }
    };
    let readers: Vec<usize> = (0..run.env.n_agents)
        .filter(|&i| request.partners[i].is_trained())
        .collect();
    let readout_config = ReadoutConfig {
        seed: run.train.seed,
        ..ReadoutConfig::default()
    };
    let readout = read_out(&training, &viewed.features, &readers, &readout_config);
    let partners: Vec<String> = request.partners.iter().map(ToString::to_string).collect();
    let meta = ViewMeta {
        run: request.run_label.clone(),
        checkpoint: request.checkpoint_name.clone(),
        scheme: format!("{:?}", run.train.scheme).to_lowercase(),
        trained_episodes: request.checkpoint.progress.episodes,
        seed: request.seed,
        partners: partners.join(","),
        readout_source: source.clone(),
        readout_episodes: training.dims.episodes,
        readout_seconds: readout.seconds,
        version: env!("CARGO_PKG_VERSION").to_owned(),
    };
    let html = render(&PageData::new(&meta, &viewed, &readout));
    Ok(ViewOutcome {
        html,
        readout_source: source,
        readout_episodes: training.dims.episodes,
        readout_seconds: readout.seconds,
        probe_seconds,
    })
}

/// The run's probes.npz, if its shapes are those of the checkpoint's episodes.
fn load_matching(path: &std::path::Path, viewed: &Probes) -> Result<Probes, EvalError> {
    let probes = Probes::load(path)?;
    let (a, b) = (probes.dims, viewed.dims);
    if (a.agents, a.steps, a.obs_dim, a.hidden, a.landmarks)
        != (b.agents, b.steps, b.obs_dim, b.hidden, b.landmarks)
    {
        return Err(EvalError::BadProbes {
            path: path.to_owned(),
            problem: format!(
                "recorded with other shapes than the checkpoint's agents ({} agents, {} steps, {} observations, {} hidden units, {} landmarks; the checkpoint has {}, {}, {}, {}, {})",
                a.agents,
                a.steps,
                a.obs_dim,
                a.hidden,
                a.landmarks,
                b.agents,
                b.steps,
                b.obs_dim,
                b.hidden,
                b.landmarks
            ),
        });
    }
    Ok(probes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use analysis::probes::Feature;
    use common::nn::Activations;
    use common::testing::{actor_shape, glorot_actors};
    use nalgebra::DMatrix;

    fn config(episodes: usize) -> ViewConfig {
        ViewConfig {
            env: EnvConfig::default(),
            episodes,
            episode_len: 25,
            seed: 4,
            seating: SeatingRule::vanilla(3),
        }
    }

    #[test]
    fn a_viewed_episode_replays_in_the_environment_and_its_readers_features_are_their_forward_pass()
    {
        let actors = glorot_actors(3, actor_shape(16), &mut stream(9, Stream::Init, 0));
        let partners = [
            PartnerSpec::Trained,
            PartnerSpec::Sheldon { landmark: 2 },
            PartnerSpec::Trained,
        ];
        let labels = seat_labels(&partners, Scheme::Vanilla);
        let viewed = record_view(&actors, &partners, &config(3), labels);
        assert_eq!(viewed.trajectories.len(), 3);
        assert_eq!(
            viewed.seats.iter().map(|s| s.reader).collect::<Vec<_>>(),
            [true, false, true]
        );
        let p = &viewed.features;
        // replay episode 1 from its reset with the recorded actions
        let tr = &viewed.trajectories[1];
        let mut env = SimpleSpread::new(EnvConfig::default());
        env.set_state(
            &[tr.positions[0][0], tr.positions[0][1], tr.positions[0][2]],
            &tr.landmarks,
        );
        let act = |i| p.feature(Feature::Act, i);
        for t in 0..25 {
            let mut actions = Vec::new();
            for i in 0..3 {
                actions.extend_from_slice(&act(i).data[(25 + t) * 5..(25 + t + 1) * 5]);
            }
            env.step(&actions);
            let now: Vec<[f64; 2]> = env.agents().iter().map(|a| a.pos).collect();
            assert_eq!(now, tr.positions[t + 1], "step {t}");
        }
        assert_eq!(env.outcome().occupied, tr.covered);
        // the readers' h1 is their actor's forward pass; the Sheldon's stays zero
        let mut forward = Activations::new(actors[0].shape(), 1);
        for i in [0, 2] {
            let row = 25 + 7;
            let obs = &p.feature(Feature::Obs, i).data[row * 18..(row + 1) * 18];
            actors[i].forward(&DMatrix::from_column_slice(18, 1, obs), &mut forward);
            assert_eq!(
                forward.h1.as_slice(),
                &p.feature(Feature::H1, i).data[row * 16..(row + 1) * 16]
            );
        }
        assert!(p.feature(Feature::H1, 1).data.iter().all(|&x| x == 0.0));
    }

    #[test]
    fn viewed_episodes_do_not_start_from_the_evaluation_resets() {
        let actors = glorot_actors(3, actor_shape(8), &mut stream(9, Stream::Init, 0));
        let partners = [PartnerSpec::Trained; 3];
        let viewed = record_view(
            &actors,
            &partners,
            &config(2),
            seat_labels(&partners, Scheme::Vanilla),
        );
        let probes = record(
            &actors,
            &ProbeConfig {
                env: EnvConfig::default(),
                episodes: 2,
                episode_len: 25,
                seed: 4,
                seating: SeatingRule::vanilla(3),
            },
        );
        let reset_obs = &probes.feature(Feature::Obs, 0).data[2..4];
        let viewed_start = viewed.trajectories[0].positions[0][0];
        assert_ne!(
            [viewed_start[0] as f32, viewed_start[1] as f32],
            [reset_obs[0], reset_obs[1]]
        );
    }
}
