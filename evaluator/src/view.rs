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
//! * **With `--intervene`** ([`EditSpec`]) every viewed episode is played again from the same reset
//!   with the same seating and partners, the reader's h1 edited from the onset on by
//!   `evaluate --intervene`'s edit ([`crate::edit`]), with the h1 readouts of the (reader, target) pair
//!   fitted on the same training probes; the readout is applied to both plays.

use std::path::PathBuf;
use std::time::Instant;

use analysis::probes::Probes;
use analysis::readout::ReadoutConfig;
use analysis::viewer::page::{PageData, ViewMeta, render};
use analysis::viewer::{
    EpisodeEdit, IntervenedEpisodes, InterventionInfo, SeatInfo, Trajectory, ViewedEpisodes,
    read_out_each,
};
use common::checkpoint::Checkpoint;
use common::config::{AnalysisConfig, Scheme};
use common::env::{ACTION_DIM, EnvConfig, SimpleSpread};
use common::nn::Mlp;
use common::policy::{ActionMode, Policy};
use common::rng::{ProjectRng, Stream, stream};
use common::seating::{Seating, SeatingRule};
use common::sheldon::Sheldon;

use crate::edit::{Edit, EditSpec, H1Readouts, nearest_landmarks};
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

/// The intervention to record beside the original episodes: the spec and the h1 readouts it edits
/// with ([`H1Readouts::fit`] on the readout's training probes).
#[derive(Debug, Clone, Copy)]
pub struct ViewIntervention<'a> {
    /// Reader, target, onset, scale and whether to show the control.
    pub spec: EditSpec,
    /// The readouts of the (reader, target) pair from the onset on.
    pub readouts: &'a H1Readouts,
}

/// The per-step record of one intervened episode, filled by the edit.
fn empty_edit(steps: usize, landmark: usize, target_landmark: usize) -> EpisodeEdit {
    EpisodeEdit {
        landmark,
        target_landmark,
        norm: vec![None; steps],
        h1_norm: vec![None; steps],
        reads_as_intended: vec![None; steps],
    }
}

/// The run's agents and the partners, and the buffers one episode plays with.
struct Player<'a> {
    policy: Policy,
    env: SimpleSpread,
    partners: &'a [PartnerSpec],
    obs: Vec<f32>,
    actions: Vec<f32>,
    cover: Vec<bool>,
}

impl Player<'_> {
    /// Plays episode `e` from `reset` with `seating`, writing its features into row `e` of
    /// `features`; `edit(step, slot, h1)` may change a trained slot's h1 before the rest of its forward
    /// pass (the features keep the edited h1).
    fn play(
        &mut self,
        reset: &mut ProjectRng,
        seating: &Seating,
        features: &mut Probes,
        e: usize,
        edit: &mut dyn FnMut(usize, usize, &mut [f32]),
    ) -> Trajectory {
        let dims = features.dims;
        let (n, d) = (dims.agents, dims.obs_dim);
        let env_config = *self.env.config();
        let self_hits = if env_config.self_collision { n } else { 0 };
        // deterministic actions draw no noise
        let mut no_noise = stream(0, Stream::Evaluation, 1);
        let positions = |env: &SimpleSpread| env.agents().iter().map(|a| a.pos).collect::<Vec<_>>();
        self.env.reset(reset);
        self.env.observe_all(&mut self.obs);
        write_members(features, e, seating);
        let mut states = vec![positions(&self.env)];
        let mut collisions = 0.0;
        for t in 0..dims.steps {
            for (i, partner) in self.partners.iter().enumerate() {
                let row = probe_row(&dims, i, e, t);
                let o = &self.obs[i * d..(i + 1) * d];
                let a = &mut self.actions[i * ACTION_DIM..(i + 1) * ACTION_DIM];
                match *partner {
                    PartnerSpec::Trained => {
                        let trainer = seating.trainer[i];
                        self.policy.act_with_h1(
                            trainer,
                            o,
                            ActionMode::Mode,
                            &mut no_noise,
                            a,
                            |h1| edit(t, i, h1),
                        );
                        write_row(features, row, o, Some(self.policy.activations(trainer)), a);
                    }
                    PartnerSpec::Sheldon { landmark } => {
                        Sheldon::new(landmark).act(o, a);
                        write_row(features, row, o, None, a);
                    }
                }
            }
            self.env.step(&self.actions);
            self.env.observe_all(&mut self.obs);
            let hits: u32 = self.env.outcome().collisions.iter().sum();
            collisions += f64::from(hits - self_hits as u32) / 2.0;
            states.push(positions(&self.env));
        }
        write_final_cover(features, e, &self.env, &mut self.cover);
        Trajectory {
            landmarks: self.env.landmarks().to_vec(),
            positions: states,
            covered: self.env.outcome().occupied,
            collisions,
        }
    }
}

/// Runs `config.episodes` deterministic episodes with the run's `actors` (all acting networks, in
/// trainer order) in the slots `partners` marks `self`, and the scripted partners in the others. With
/// an `intervention`, each episode is played a second time from the same reset with the same seating
/// and partners, the reader's h1 edited as `evaluate --intervene` edits it ([`Edit::apply`]; the
/// control draws its directions from stream `Intervention` 1 of the view's seed).
pub fn record_view(
    actors: &[Mlp],
    partners: &[PartnerSpec],
    config: &ViewConfig,
    labels: Vec<SeatInfo>,
    intervention: Option<ViewIntervention<'_>>,
) -> ViewedEpisodes {
    let env_config = config.env;
    let n = env_config.n_agents;
    assert_eq!(partners.len(), n, "one partner spec per slot");
    let ensemble = config.seating.scheme == Scheme::Ensemble;
    let empty = || {
        empty_probes(
            &env_config,
            config.episodes,
            config.episode_len,
            actors,
            ensemble,
        )
    };
    let mut features = empty();
    let dims = features.dims;
    let mut player = Player {
        policy: Policy::new(actors.to_vec()),
        env: SimpleSpread::new(env_config),
        partners,
        obs: vec![0.0f32; n * dims.obs_dim],
        actions: vec![0.0f32; n * ACTION_DIM],
        cover: vec![false; n * dims.landmarks],
    };
    let mut reset_rng = stream(config.seed, Stream::Evaluation, VIEW_RESETS);
    let mut members = crate::evaluate::member_stream(config.seed);
    let mut control_rng = stream(config.seed, Stream::Intervention, 1);
    let mut trajectories = Vec::with_capacity(config.episodes);
    let mut intervened = intervention.map(|iv| IntervenedEpisodes {
        info: InterventionInfo {
            reader: iv.spec.reader,
            target: iv.spec.target,
            onset: iv.spec.onset,
            scale: iv.spec.scale,
            control: iv.spec.control,
        },
        trajectories: Vec::with_capacity(config.episodes),
        features: empty(),
        edits: Vec::with_capacity(config.episodes),
    });
    for e in 0..config.episodes {
        let mut same_reset = reset_rng.clone();
        let seating = config.seating.episode(&mut members);
        let original = player.play(
            &mut reset_rng,
            &seating,
            &mut features,
            e,
            &mut |_, _, _| {},
        );
        if let (Some(iv), Some(out)) = (intervention, intervened.as_mut()) {
            let spec = iv.spec;
            let nearest = nearest_landmarks(
                original.positions.last().expect("states"),
                &original.landmarks,
            );
            let edit = Edit {
                reader: spec.reader,
                target: spec.target,
                onset: spec.onset,
                landmark: nearest[spec.reader],
                scale: spec.scale,
            };
            let mut record = empty_edit(dims.steps, edit.landmark, nearest[spec.target]);
            let played = player.play(
                &mut same_reset,
                &seating,
                &mut out.features,
                e,
                &mut |s, slot, h1| {
                    if spec.control {
                        if let Some(length) =
                            edit.apply_control(iv.readouts, s, slot, h1, &mut control_rng)
                        {
                            record.norm[s] = Some(length);
                        }
                    } else if let Some(applied) = edit.apply(iv.readouts, s, slot, h1) {
                        record.norm[s] = Some(applied.norm);
                        record.h1_norm[s] = Some(applied.h1_norm);
                        record.reads_as_intended[s] = Some(applied.reads_as_intended);
                    }
                },
            );
            out.trajectories.push(played);
            out.edits.push(record);
        }
        trajectories.push(original);
    }
    ViewedEpisodes {
        seats: labels,
        trajectories,
        features,
        intervened,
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
    /// The edit to show beside every episode (`--intervene`), checked against the run
    /// ([`EditSpec::check_for_run`]).
    pub intervene: Option<EditSpec>,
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
    /// Episodes of the intervention whose edit was on at some step, and the episodes (`--intervene`).
    pub edited_episodes: Option<(usize, usize)>,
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
    let (training, source, probe_seconds) = match &request.run_probes {
        Some(path) => (
            load_matching(path, &actors, &config)?,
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
    let readout_config = ReadoutConfig {
        seed: run.train.seed,
        ..ReadoutConfig::default()
    };
    // the edit's readouts: the same fits as the panel's h1 cells of the (reader, target) pair
    let edit_readouts = request.intervene.map(|spec| {
        H1Readouts::fit(&training, &readout_config, |i, j, s| {
            (i, j) == (spec.reader, spec.target) && s >= spec.onset
        })
    });
    let intervention = request
        .intervene
        .zip(edit_readouts.as_ref())
        .map(|(spec, readouts)| ViewIntervention { spec, readouts });
    let viewed = record_view(&actors, &request.partners, &config, labels, intervention);
    let readers: Vec<usize> = (0..run.env.n_agents)
        .filter(|&i| request.partners[i].is_trained())
        .collect();
    let mut sets = vec![&viewed.features];
    sets.extend(viewed.intervened.as_ref().map(|iv| &iv.features));
    let readouts = read_out_each(&training, &sets, &readers, &readout_config);
    let readout = &readouts[0];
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
    let html = render(&PageData::new(&meta, &viewed, &readouts));
    let edited_episodes = viewed.intervened.as_ref().map(|iv| {
        let on = iv
            .edits
            .iter()
            .filter(|e| e.norm.iter().any(Option::is_some))
            .count();
        (on, iv.edits.len())
    });
    Ok(ViewOutcome {
        html,
        readout_source: source,
        readout_episodes: training.dims.episodes,
        readout_seconds: readout.seconds,
        probe_seconds,
        edited_episodes,
    })
}

/// The run's probes.npz, if its shapes are those of the checkpoint's episodes.
fn load_matching(
    path: &std::path::Path,
    actors: &[Mlp],
    config: &ViewConfig,
) -> Result<Probes, EvalError> {
    let probes = Probes::load(path)?;
    let ensemble = config.seating.scheme == Scheme::Ensemble;
    let viewed = empty_probes(&config.env, 1, config.episode_len, actors, ensemble);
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
    use analysis::readout::ReadoutConfig;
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
        let viewed = record_view(&actors, &partners, &config(3), labels, None);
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
            None,
        );
        let probes = crate::probes::vanilla_probes(&actors, 2, 4);
        let reset_obs = &probes.feature(Feature::Obs, 0).data[2..4];
        let viewed_start = viewed.trajectories[0].positions[0][0];
        assert_ne!(
            [viewed_start[0] as f32, viewed_start[1] as f32],
            [reset_obs[0], reset_obs[1]]
        );
    }
    #[test]
    fn an_intervened_copy_starts_from_the_same_reset_and_parts_from_the_original_after_the_onset() {
        let actors = glorot_actors(3, actor_shape(16), &mut stream(9, Stream::Init, 0));
        let partners = [
            PartnerSpec::Trained,
            PartnerSpec::Trained,
            PartnerSpec::Sheldon { landmark: 1 },
        ];
        let training = crate::probes::vanilla_probes(&actors, 200, 7);
        let readout_config = ReadoutConfig {
            seed: 7,
            ..ReadoutConfig::default()
        };
        let onset = 5;
        let readouts = H1Readouts::fit(&training, &readout_config, |i, j, s| {
            (i, j) == (0, 2) && s >= onset
        });
        let spec = EditSpec {
            reader: 0,
            target: 2,
            onset,
            scale: 30.0,
            control: false,
        };
        let labels = seat_labels(&partners, Scheme::Vanilla);
        let intervention = ViewIntervention {
            spec,
            readouts: &readouts,
        };
        let viewed = record_view(
            &actors,
            &partners,
            &config(4),
            labels.clone(),
            Some(intervention),
        );
        let plain = record_view(&actors, &partners, &config(4), labels.clone(), None);
        assert_eq!(
            plain.trajectories, viewed.trajectories,
            "the original is as without"
        );
        let iv = viewed.intervened.as_ref().unwrap();
        let mut parted = 0;
        for (e, (a, b)) in viewed.trajectories.iter().zip(&iv.trajectories).enumerate() {
            assert_eq!(a.landmarks, b.landmarks, "the same reset");
            assert_eq!(a.positions[..=onset], b.positions[..=onset], "episode {e}");
            let edit = &iv.edits[e];
            let nearest = nearest_landmarks(a.positions.last().unwrap(), &a.landmarks);
            assert_eq!(edit.landmark, nearest[0]);
            assert!(edit.norm[..onset].iter().all(Option::is_none));
            parted += usize::from(a.positions[onset + 1..] != b.positions[onset + 1..]);
            // the recorded h1 is the edited one: it moved by the recorded norm
            let (h_a, h_b) = (
                iv.features.feature(Feature::H1, 0),
                viewed.features.feature(Feature::H1, 0),
            );
            let row = (e * 25 + onset) * 16;
            let moved: Vec<f64> = (row..row + 16)
                .map(|k| f64::from(h_a.data[k] - h_b.data[k]))
                .collect();
            let norm = analysis::intervention::norm(&moved);
            match edit.norm[onset] {
                Some(n) => assert!((norm - n).abs() < 1e-3 * n.max(1.0), "{norm} vs {n}"),
                None => assert_eq!(norm, 0.0),
            }
        }
        assert!(
            parted > 0,
            "a large edit changes some episode after the onset"
        );
        // the control: the same steps, the same norms, random directions
        let control = record_view(
            &actors,
            &partners,
            &config(4),
            labels,
            Some(ViewIntervention {
                spec: EditSpec {
                    control: true,
                    ..spec
                },
                readouts: &readouts,
            }),
        );
        let c = control.intervened.unwrap();
        for (e, edit) in c.edits.iter().enumerate() {
            assert_eq!(
                edit.norm[onset].is_some(),
                iv.edits[e].norm[onset].is_some()
            );
            assert!(edit.reads_as_intended.iter().all(Option::is_none));
        }
    }
}
