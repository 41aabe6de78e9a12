//! What `intentions view` does, as a library call: record a few deterministic episodes of a run's
//! agents with the partners of `--partners` (the partner zoo's specs, `common::partner`, as
//! `intentions evaluate --partners` takes them), fit the linear readout on the run's self-play probes,
//! and assemble the viewer page (`analysis::viewer`).
//!
//! * **Viewed episodes** start from the resets of stream `Evaluation`, index 3 of the view's seed: a
//!   stream of their own, so they are never episodes the readout was fitted on (probes use index 0).
//! * **Readers and targets.** A slot whose partner is the viewed run's own agent of that slot (`self`,
//!   or `self:i` in slot i; [`is_reader`]) is a reader: it acts as in the evaluation (softmax of the
//!   logits, the evaluation seating), and its h1 and h2 are the activations of the forward pass that
//!   chose the action, as in the probes. Every other partner (another run's agent, the own run's agent
//!   of another slot or a fixed member, `noisy:…`, `sheldon:L`, `nearest`, `random`) acts through the
//!   zoo's `Table` with the streams of `evaluate --partners` for the view's seed
//!   (`crate::partner_evaluation::table_streams`: member draws `Evaluation` 2, slot i's noise `Evaluation` 100 + i)
//!   and is only a target of the readout.
//! * **The readout's training set** is the run's `probes.npz` when it has one (the final probes of
//!   the run, usually 4000 episodes), otherwise a probe set of `readout_episodes` episodes recorded now
//!   with the run's seed. Either way it is self-play, and the fits use the run's seed: with the run's own
//!   probes they are exactly the fits behind its `readout.npz`.
//! * **With `--intervene`** ([`EditSpec`]) every viewed episode is played again from the same reset
//!   with the same seating and partners (the partners' noise streams replayed from the same state),
//!   the reader's h1 edited from the onset on by
//!   `evaluate --intervene`'s edit ([`crate::intervention_edit`]), with the h1 readouts of the (reader, target) pair
//!   fitted on the same training probes; the readout is applied to both plays.

use std::path::PathBuf;
use std::time::Instant;

use analysis::probes::Probes;
use analysis::readout::ReadoutConfig;
use analysis::viewer::page::{HeadPanel, PageData, ViewMeta, render};
use analysis::viewer::{
    EpisodeEdit, HeadReadout, IntervenedEpisodes, InterventionInfo, SeatInfo, Trajectory,
    ViewedEpisodes, head_read_out, read_out_each,
};
use common::checkpoint::Checkpoint;
use common::config::{AnalysisConfig, Scheme};
use common::partner::{Lineup, Partner, PartnerSpec, Table, TrainedSeat};
use common::policy::Policy;
use common::seating::SeatingRule;
use mpe::{ACTION_DIM, EnvConfig, SimpleSpread};
use nn::Mlp;
use rng::{ProjectRng, Stream, stream};

use crate::episode_loop::{EpisodeHook, EpisodeLoop, H1Edit, OwnAgents};
use crate::error::EvalError;
use crate::evaluate::member_stream;
use crate::evaluate_command::acting_actors;
use crate::intervention_edit::{Edit, EditSpec, H1Readouts, nearest_landmarks};
use crate::partner_evaluation::table_streams;
use crate::probe_recording::{
    ProbeConfig, empty_probes, probe_row, record, write_final_cover, write_members, write_row,
};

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

/// Whether slot `slot` of `lineup` is a reader: the viewed run's (run 0's) own agent of that slot,
/// seated as the evaluation seats it (`self`, or `self:i` in slot i; not a fixed ensemble member).
pub fn is_reader(lineup: &Lineup, slot: usize) -> bool {
    matches!(
        lineup.seats[slot],
        Partner::Trained(TrainedSeat { run: 0, agent, member: None }) if agent == slot
    )
}

/// The run's agents (for the readers) and the loop the viewed episodes play in.
struct Player<'p> {
    agents: OwnAgents<'p>,
    readers: Vec<bool>,
    episodes: EpisodeLoop,
    cover: Vec<bool>,
}

/// What an intervened copy replays of its original episode: the table and the reset as they were at
/// its start, and the control's stream.
struct Replay<'a> {
    table: &'a mut Table,
    reset: &'a mut ProjectRng,
    control_rng: &'a mut ProjectRng,
}

impl Player<'_> {
    /// Plays episode `e` again from the original's `replay`, the reader's h1 edited toward the
    /// landmark it ended nearest to in `original`, and adds the copy and its edits to `out`.
    fn play_intervened(
        &mut self,
        iv: ViewIntervention<'_>,
        original: &Trajectory,
        replay: Replay<'_>,
        out: &mut IntervenedEpisodes,
        e: usize,
    ) {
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
        let steps = out.features.dims.steps;
        let mut record = empty_edit(steps, edit.landmark, nearest[spec.target]);
        let control_rng = replay.control_rng;
        let played = self.play(
            replay.table,
            replay.reset,
            &mut out.features,
            e,
            &mut |s, slot, h1| {
                if spec.control {
                    if let Some(length) = edit.apply_control(iv.readouts, s, slot, h1, control_rng)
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

    /// Plays episode `e` from `reset` with the agents' seating for the readers and `table` for the
    /// other slots, writing its features into row `e` of `features`; `edit(step, slot, h1)` may change
    /// a reader's h1 before the rest of its forward pass (the features keep the edited h1).
    fn play(
        &mut self,
        table: &mut Table,
        reset: &mut ProjectRng,
        features: &mut Probes,
        e: usize,
        edit: &mut H1Edit<'_>,
    ) -> Trajectory {
        let mut hook = ViewedEpisode {
            agents: &mut self.agents,
            readers: &self.readers,
            table,
            features,
            e,
            edit,
            cover: &mut self.cover,
            states: Vec::new(),
            collisions: 0.0,
            trajectory: None,
        };
        self.episodes.play(reset, &mut hook);
        hook.trajectory.expect("a played episode ends")
    }
}

/// One viewed episode's hook: the table acts for every slot, the readers' actions are replaced by
/// their own (edited) forward pass, and every slot's features and the positions are recorded.
struct ViewedEpisode<'a, 'p, 'e> {
    agents: &'a mut OwnAgents<'p>,
    readers: &'a [bool],
    table: &'a mut Table,
    features: &'a mut Probes,
    e: usize,
    edit: &'a mut H1Edit<'e>,
    cover: &'a mut Vec<bool>,
    states: Vec<Vec<[f64; 2]>>,
    collisions: f64,
    trajectory: Option<Trajectory>,
}

/// Every agent's position.
fn positions(env: &SimpleSpread) -> Vec<[f64; 2]> {
    env.agents().iter().map(|a| a.pos).collect()
}

impl EpisodeHook for ViewedEpisode<'_, '_, '_> {
    fn begin(&mut self, _lane: usize, env: &SimpleSpread) {
        write_members(self.features, self.e, &self.agents.seating);
        self.states.push(positions(env));
    }

    fn act(&mut self, t: usize, obs: &[f32], actions: &mut [f32]) {
        let dims = self.features.dims;
        // every slot's action from the zoo; the readers' are replaced by their own (edited)
        // forward pass, which the table's run 0 would have computed unedited
        self.table.act(obs, actions);
        for (i, (o, a)) in obs
            .chunks_exact(dims.obs_dim)
            .zip(actions.chunks_exact_mut(ACTION_DIM))
            .enumerate()
        {
            let row = probe_row(&dims, i, self.e, t);
            if self.readers[i] {
                let edit = &mut *self.edit;
                self.agents.act(i, o, a, |h1| edit(t, i, h1));
                write_row(self.features, row, o, Some(self.agents.activations(i)), a);
            } else {
                write_row(self.features, row, o, None, a);
            }
        }
    }

    fn after_step(&mut self, _lane: usize, _t: usize, env: &SimpleSpread) {
        let config = env.config();
        let self_hits = if config.self_collision {
            config.n_agents
        } else {
            0
        };
        let hits: u32 = env.outcome().collisions.iter().sum();
        self.collisions += f64::from(hits - self_hits as u32) / 2.0;
        self.states.push(positions(env));
    }

    fn end(&mut self, _lane: usize, env: &SimpleSpread) {
        write_final_cover(self.features, self.e, env, self.cover);
        self.trajectory = Some(Trajectory {
            landmarks: env.landmarks().to_vec(),
            positions: std::mem::take(&mut self.states),
            covered: env.outcome().occupied,
            collisions: self.collisions,
        });
    }
}

/// Runs `config.episodes` episodes of `lineup`, whose run 0 is the viewed run: its acting networks
/// (`lineup.runs[0].actors`) act deterministically in the reader slots ([`is_reader`]), and the zoo's
/// [`Table`] acts in the others, with the streams of `evaluate --partners` for `config.seed`. With an
/// `intervention`, each episode is played a second time from the same reset with the same seating and
/// partner streams, the reader's h1 edited as `evaluate --intervene` edits it ([`Edit::apply`]; the
/// control draws its directions from stream `Intervention` 1 of the view's seed).
///
/// Panics unless the lineup plays `config.env` and has runs.
pub fn record_view(
    lineup: &Lineup,
    config: &ViewConfig,
    labels: Vec<SeatInfo>,
    intervention: Option<ViewIntervention<'_>>,
) -> ViewedEpisodes {
    let env_config = config.env;
    let n = env_config.n_agents;
    assert_eq!(
        lineup.env, env_config,
        "the lineup plays the viewed environment"
    );
    let actors = &lineup.runs.first().expect("run 0 is the viewed run").actors;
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
    let mut policy = Policy::new(actors.to_vec());
    let mut player = Player {
        // the same member stream as the table's: run 0's draws in the table are the readers' seating
        agents: OwnAgents::new(&mut policy, config.seating, member_stream(config.seed)),
        readers: (0..n).map(|i| is_reader(lineup, i)).collect(),
        episodes: EpisodeLoop::new(env_config, config.episode_len),
        cover: vec![false; n * dims.landmarks],
    };
    let mut reset_rng = stream(config.seed, Stream::Evaluation, VIEW_RESETS);
    let mut table = Table::new(lineup.clone(), table_streams(config.seed, n));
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
        player.agents.draw_seating();
        table.begin_episode();
        let mut same_table = intervention.is_some().then(|| table.clone());
        let original = player.play(
            &mut table,
            &mut reset_rng,
            &mut features,
            e,
            &mut |_, _, _| {},
        );
        if let (Some(iv), Some(out), Some(same_table)) =
            (intervention, intervened.as_mut(), same_table.as_mut())
        {
            let replay = Replay {
                table: same_table,
                reset: &mut same_reset,
                control_rng: &mut control_rng,
            };
            player.play_intervened(iv, &original, replay, out, e);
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

/// How each slot of `lineup` is shown; `specs` are the partners it was resolved from (one per slot,
/// for their text). A reader is `self`; every other partner keeps its zoo kind (`trained` for a
/// trained agent that is no reader, `noisy`, `sheldon`, `nearest`, `random`).
pub fn seat_labels(lineup: &Lineup, specs: &[PartnerSpec]) -> Vec<SeatInfo> {
    assert_eq!(specs.len(), lineup.seats.len(), "one spec per slot");
    let scheme = lineup.runs.first().map(|r| r.scheme);
    let agent_of = |seat: &TrainedSeat| {
        let member = seat
            .member
            .map(|k| format!(", member {k}"))
            .unwrap_or_default();
        format!(
            "agent {} of {}{member}",
            seat.agent, lineup.runs[seat.run].label
        )
    };
    lineup
        .seats
        .iter()
        .zip(specs)
        .enumerate()
        .map(|(i, (partner, spec))| {
            let reader = is_reader(lineup, i);
            let (kind, label, target) = match partner {
                Partner::Trained(_) if reader => {
                    let label = match scheme {
                        Some(Scheme::Shared) => "trained (the shared actor)".to_owned(),
                        Some(Scheme::Ensemble) => {
                            "trained (an ensemble member drawn per episode)".to_owned()
                        }
                        _ => format!("trained (trainer {})", i + 1),
                    };
                    ("self", label, None)
                }
                Partner::Trained(seat) => (
                    "trained",
                    format!("trained partner: {}", agent_of(seat)),
                    None,
                ),
                Partner::Noisy { seat, tau } => (
                    "noisy",
                    format!(
                        "noisy partner: {}, Gumbel-softmax at τ = {tau}",
                        agent_of(seat)
                    ),
                    None,
                ),
                Partner::Sheldon(sheldon) => (
                    "sheldon",
                    format!("Sheldon, always to L{}", sheldon.target + 1),
                    Some(sheldon.target),
                ),
                Partner::Nearest { .. } => (
                    "nearest",
                    "scripted, to its nearest landmark (re-chosen every step)".to_owned(),
                    None,
                ),
                Partner::Random => (
                    "random",
                    "random actions (uniform on the simplex)".to_owned(),
                    None,
                ),
            };
            SeatInfo {
                kind: kind.to_owned(),
                spec: spec.to_string(),
                label,
                reader,
                target,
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
    /// Who sits in each slot: `--partners` resolved with the checkpoint as run 0
    /// (`common::partner::resolve`).
    pub lineup: Lineup,
    /// The specs the lineup was resolved from, one per slot (for the page's labels).
    pub specs: Vec<PartnerSpec>,
    /// Episodes on the page (`--episodes`).
    pub episodes: usize,
    /// Seed of the viewed episodes' resets (`--seed`).
    pub seed: u64,
    /// Probe episodes to fit the readout on when the run has no probes.npz (`--readout-episodes`).
    pub readout_episodes: usize,
    /// The edit to show beside every episode (`--intervene`), checked against the run and the seats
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

/// The intention heads' predictions on the viewed sets (readers only) and their accuracy on the
/// self-play `training` probes, or None for a run without the objective. The head of slot i in
/// episode e is that of the network the evaluation seating put there (ensemble: the episode's member).
fn head_readouts(
    checkpoint: &Checkpoint,
    seating: &SeatingRule,
    viewed: &ViewedEpisodes,
    training: &Probes,
) -> Option<(Vec<HeadReadout>, Vec<f64>)> {
    checkpoint.config.intention?;
    let fixed = seating.fixed();
    let n = fixed.trainer.len();
    let head_in = |set: &Probes, e: usize, i: usize| {
        let member = set.member.as_ref().map_or(0, |m| usize::from(m[e * n + i]));
        let network = fixed.trainer[i] + member;
        checkpoint.agents[network]
            .intention
            .as_ref()
            .map(|h| &h.head)
    };
    let mut sets = vec![&viewed.features];
    sets.extend(viewed.intervened.as_ref().map(|iv| &iv.features));
    let readouts = sets
        .iter()
        .map(|set| {
            head_read_out(set, |e, i| {
                viewed.seats[i].reader.then(|| head_in(set, e, i)).flatten()
            })
        })
        .collect();
    let accuracy = head_read_out(training, |e, i| head_in(training, e, i)).accuracy(training);
    Some((readouts, accuracy))
}

/// Records, fits and renders (module docs).
pub fn view(request: &ViewRequest) -> Result<ViewOutcome, EvalError> {
    let run = &request.checkpoint.config;
    let actors = acting_actors(&request.checkpoint);
    let seating = SeatingRule::evaluation(run);
    let labels = seat_labels(&request.lineup, &request.specs);
    let config = ViewConfig {
        env: run.env,
        episodes: request.episodes,
        episode_len: run.train.episode_len,
        seed: request.seed,
        seating,
    };
    let TrainingProbes {
        probes: training,
        source,
        seconds: probe_seconds,
    } = training_probes(request, &actors, &config)?;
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
    let viewed = record_view(&request.lineup, &config, labels, intervention);
    let readers: Vec<usize> = (0..run.env.n_agents)
        .filter(|&i| viewed.seats[i].reader)
        .collect();
    let mut sets = vec![&viewed.features];
    sets.extend(viewed.intervened.as_ref().map(|iv| &iv.features));
    let readouts = read_out_each(&training, &sets, &readers, &readout_config);
    let readout = &readouts[0];
    let heads = head_readouts(&request.checkpoint, &seating, &viewed, &training);
    let partners: Vec<String> = request.specs.iter().map(ToString::to_string).collect();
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
    let panel = heads
        .as_ref()
        .map(|(readouts, accuracy)| HeadPanel { readouts, accuracy });
    let html = render(&PageData::new(&meta, &viewed, &readouts, panel));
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

/// The readout's training probes and where they came from.
struct TrainingProbes {
    probes: Probes,
    /// The probes.npz read, or "recorded now".
    source: String,
    /// Seconds to record them (0 when read).
    seconds: f64,
}

/// The run's probes.npz when it has one, otherwise `request.readout_episodes` episodes recorded now
/// with the run's seed (module docs).
fn training_probes(
    request: &ViewRequest,
    actors: &[Mlp],
    config: &ViewConfig,
) -> Result<TrainingProbes, EvalError> {
    let run = &request.checkpoint.config;
    if let Some(path) = &request.run_probes {
        return Ok(TrainingProbes {
            probes: load_matching(path, actors, config)?,
            source: path.display().to_string(),
            seconds: 0.0,
        });
    }
    let started = Instant::now();
    let probe_config = ProbeConfig {
        env: run.env,
        episodes: request.readout_episodes,
        episode_len: run.train.episode_len,
        seed: run.train.seed,
        seating: config.seating,
    };
    let probes = record(actors, &probe_config);
    Ok(TrainingProbes {
        probes,
        source: "recorded now".to_owned(),
        seconds: started.elapsed().as_secs_f64(),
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
    use common::testing::{actor_shape, glorot_actors};
    use nalgebra::DMatrix;
    use nn::Activations;

    /// A vanilla run of `actors` with `seats` (parsed as `--partners`), resolved as the viewer does.
    fn resolved(actors: &[Mlp], seats: &str) -> (Lineup, Vec<PartnerSpec>) {
        let own = common::partner::SeatedRun {
            label: "self".into(),
            scheme: Scheme::Vanilla,
            actors: actors.to_vec(),
            rule: SeatingRule::vanilla(3),
            env: EnvConfig::default(),
            episode_len: 25,
        };
        let specs = common::partner::parse_list(seats).unwrap();
        let mut lineup = Lineup::own(own);
        for (slot, spec) in specs.iter().enumerate() {
            lineup.seats[slot] = match spec {
                PartnerSpec::Trained { agent: None, .. } => lineup.seats[slot],
                PartnerSpec::Trained { agent: Some(a), .. } => Partner::Trained(TrainedSeat {
                    run: 0,
                    agent: a.agent,
                    member: a.member,
                }),
                PartnerSpec::Sheldon { landmark } => {
                    Partner::Sheldon(mpe::sheldon_partner::Sheldon::new(*landmark))
                }
                PartnerSpec::Nearest => Partner::Nearest { landmarks: 3 },
                PartnerSpec::Random => Partner::Random,
                PartnerSpec::Noisy { agent, tau, .. } => Partner::Noisy {
                    seat: TrainedSeat {
                        run: 0,
                        agent: agent.agent,
                        member: None,
                    },
                    tau: *tau,
                },
            };
        }
        (lineup, specs)
    }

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
        let (lineup, specs) = resolved(&actors, "self,sheldon:2,self");
        let labels = seat_labels(&lineup, &specs);
        let viewed = record_view(&lineup, &config(3), labels, None);
        assert_eq!(viewed.trajectories.len(), 3);
        assert_eq!(
            viewed.seats.iter().map(|s| s.reader).collect::<Vec<_>>(),
            [true, false, true]
        );
        assert_eq!(viewed.seats[1].spec, "sheldon:2");
        assert_eq!(viewed.seats[1].target, Some(2));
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
        let (lineup, specs) = resolved(&actors, "self,self,self");
        let viewed = record_view(&lineup, &config(2), seat_labels(&lineup, &specs), None);
        let probes = crate::probe_recording::vanilla_probes(&actors, 2, 4);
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
        let (lineup, specs) = resolved(&actors, "self,self,sheldon:1");
        let training = crate::probe_recording::vanilla_probes(&actors, 200, 7);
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
        let labels = seat_labels(&lineup, &specs);
        let intervention = ViewIntervention {
            spec,
            readouts: &readouts,
        };
        let viewed = record_view(&lineup, &config(4), labels.clone(), Some(intervention));
        let plain = record_view(&lineup, &config(4), labels.clone(), None);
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
            let norm = analysis::intervention_subspace::norm(&moved);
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
            &lineup,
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

    #[test]
    fn every_other_partner_acts_through_the_zoo_table_and_is_only_a_target() {
        let actors = glorot_actors(3, actor_shape(8), &mut stream(9, Stream::Init, 0));
        let (lineup, specs) = resolved(&actors, "self,nearest,random");
        let seats = seat_labels(&lineup, &specs);
        let kinds: Vec<&str> = seats.iter().map(|s| s.kind.as_str()).collect();
        assert_eq!(kinds, ["self", "nearest", "random"]);
        assert_eq!(seats[2].spec, "random");
        let viewed = record_view(&lineup, &config(2), seats.clone(), None);
        let p = &viewed.features;
        // the zoo's table, with the streams of `evaluate --partners` for the view's seed, acts for
        // every slot; the reader's actions are the same deterministic forward pass
        let mut table = Table::new(lineup.clone(), table_streams(4, 3));
        let mut env = SimpleSpread::new(EnvConfig::default());
        let mut actions = vec![0.0f32; 15];
        for (e, tr) in viewed.trajectories.iter().enumerate() {
            table.begin_episode();
            env.set_state(
                &[tr.positions[0][0], tr.positions[0][1], tr.positions[0][2]],
                &tr.landmarks,
            );
            for t in 0..25 {
                let row = e * 25 + t;
                let mut obs = Vec::new();
                for i in 0..3 {
                    obs.extend_from_slice(
                        &p.feature(Feature::Obs, i).data[row * 18..(row + 1) * 18],
                    );
                }
                table.act(&obs, &mut actions);
                for i in 0..3 {
                    assert_eq!(
                        &actions[i * 5..(i + 1) * 5],
                        &p.feature(Feature::Act, i).data[row * 5..(row + 1) * 5],
                        "episode {e} step {t} slot {i}"
                    );
                }
                env.step(&actions);
            }
            assert_eq!(env.agents()[2].pos, tr.positions[25][2]);
        }
        for i in [1, 2] {
            assert!(p.feature(Feature::H1, i).data.iter().all(|&x| x == 0.0));
        }
        // the own run's agent of another slot is a target, not a reader
        let (lineup, specs) = resolved(&actors, "self,self:0,noisy:self:2:0.5");
        let seats = seat_labels(&lineup, &specs);
        assert_eq!(
            seats
                .iter()
                .map(|s| (s.kind.as_str(), s.reader))
                .collect::<Vec<_>>(),
            [("self", true), ("trained", false), ("noisy", false)]
        );
        assert_eq!(seats[2].spec, "noisy:self:2:0.5");
    }
}
