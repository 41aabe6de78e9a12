//! Do agents use the intention they carry? An intervention on the first hidden layer
//! (`intentions evaluate RUN --intervene`, docs/intervention.md).
//!
//! A linear readout shows that reader i's h1 holds agent j's final landmark; it does not show that
//! i's policy acts on it. Here the readout's subspace of h1 is set, at every step from an onset t₀ to
//! the end of the episode, to "j goes to the landmark i is going to", and the episode is played on:
//!
//! ```text
//! fit      probes of `fit_episodes` evaluation episodes; per (i, j ≠ i, step s) the readout of j's
//!          final landmark from i's h1 (the same fit as readout.npz's cell), its subspace S and class
//!          means m_L (analysis::intervention_subspace)
//! baseline a test episode (resets from stream Intervention 0, none of them a fit episode), played
//!          deterministically; L_i, L_j = the landmarks nearest to i and j at the end
//! edit     the same reset again; at steps s ≥ t₀, i's h1 ← h1 + Q Qᵀ (m_{L_i} − h1) with the readout
//!          of step s, then the rest of i's forward pass                (only when L_i ≠ L_j)
//! control  the same reset again; at the same steps h1 ← h1 + ‖δ‖ · r, r a uniformly random unit
//!          direction (stream Intervention 1), ‖δ‖ the norm the edit would have had on this state
//! measure  switched = i's nearest landmark at the end ≠ L_i; all covered; collisions; and, as a
//!          check that the edit says what it should, how often the step's readout reads L_i from the
//!          edited h1
//! ```
//!
//! If i avoids the landmark it believes j is heading to, the edit makes i switch more often than the
//! equal-norm control. Every number is a mean over test episodes with its 95 % t-interval; the
//! effect is the paired difference edit − control over the same episodes.

use analysis::readout::ReadoutConfig;
use analysis::stats::Estimate;
use common::policy::Policy;
use common::seating::SeatingRule;
use mpe::{ACTION_DIM, EnvConfig, SimpleSpread};
use nn::Mlp;
use rng::{ProjectRng, Stream, stream};
use serde::Serialize;

use crate::episode_loop::{EpisodeHook, EpisodeLoop, H1Edit, OwnAgents};
use crate::intervention_edit::{Edit, H1Readouts, nearest_landmarks};
use crate::probe_recording::{ProbeConfig, record};

/// What to intervene on.
#[derive(Debug, Clone, PartialEq)]
pub struct InterveneConfig {
    /// The environment.
    pub env: EnvConfig,
    /// Steps per episode (25).
    pub episode_len: usize,
    /// Who acts in each slot (the evaluation seating).
    pub seating: SeatingRule,
    /// Episodes of the probes that fit the readouts and class means (the evaluation's resets of
    /// `seed`, as `--probe` records them).
    pub fit_episodes: usize,
    /// Test episodes per (reader, target, onset) before the L_i ≠ L_j selection.
    pub episodes: usize,
    /// Seed of the fit probes, the readout fits and the test streams.
    pub seed: u64,
    /// First edited steps t₀; every step from t₀ to the end is edited.
    pub onsets: Vec<usize>,
    /// α: the edit is α·δ and the control's norm α·‖δ‖ (1 = exactly the class mean's coordinates;
    /// larger values push past it, a dose–response check).
    pub scale: f64,
}

/// How one played episode ended.
#[derive(Debug, Clone, PartialEq)]
struct EpisodeEnd {
    /// The landmark nearest to each agent at the last step.
    nearest: Vec<usize>,
    all_covered: bool,
    collisions: f64,
}

/// The numbers of one (reader, target, onset) cell.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cell {
    /// Reader i, whose h1 is edited (0-based slot).
    pub reader: usize,
    /// Target j, whose landmark the edited readout speaks of.
    pub target: usize,
    /// First edited step t₀.
    pub onset: usize,
    /// Test episodes with L_i ≠ L_j and class means for L_i at every edited step (the ones measured).
    pub episodes: usize,
    /// Test accuracy of the readouts used (mean over the edited steps).
    pub readout_accuracy: f64,
    /// Share of edited steps at which the step's readout reads L_i from the edited h1.
    pub edit_reads_as_intended: f64,
    /// Mean ‖δ‖ of the edits (raw h1 units; the mean ‖h1‖ is `h1_norm`).
    pub edit_norm: f64,
    /// Mean ‖h1‖ of the reader at the edited steps of the baseline.
    pub h1_norm: f64,
    /// i ends nearest another landmark than L_i: with the edit, with the control.
    pub switched_edit: Estimate,
    /// The same with the equal-norm random control.
    pub switched_control: Estimate,
    /// Paired difference edit − control of `switched`.
    pub switched_effect: Estimate,
    /// i ends nearest L_j (the landmark j really went to in the baseline), with the edit.
    pub took_targets_landmark_edit: Estimate,
    /// all covered, edit − baseline and control − baseline.
    pub covered_change_edit: Estimate,
    /// all covered, control − baseline.
    pub covered_change_control: Estimate,
    /// collisions per episode, edit − baseline and control − baseline.
    pub collisions_change_edit: Estimate,
    /// collisions per episode, control − baseline.
    pub collisions_change_control: Estimate,
}

/// Pooled over the reader–target pairs of one onset.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OnsetSummary {
    /// First edited step t₀.
    pub onset: usize,
    /// Episodes pooled (all pairs).
    pub episodes: usize,
    /// Switched with the edit, with the control, and the paired effect, over the pooled episodes.
    pub switched_edit: Estimate,
    /// Switched with the control.
    pub switched_control: Estimate,
    /// Paired difference edit − control.
    pub switched_effect: Estimate,
    /// all covered, edit − baseline and control − baseline.
    pub covered_change_edit: Estimate,
    /// all covered, control − baseline.
    pub covered_change_control: Estimate,
}

/// Everything measured (`intervene.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InterventionReport {
    /// Fit and test episodes, seed, onsets and scale α as configured.
    pub fit_episodes: usize,
    /// Test episodes per cell before the L_i ≠ L_j selection.
    pub test_episodes: usize,
    /// Seed of the fits and of the test streams.
    pub seed: u64,
    /// First edited steps t₀.
    pub onsets: Vec<usize>,
    /// α, the edit's scale.
    pub scale: f64,
    /// Per reader, target and onset.
    pub cells: Vec<Cell>,
    /// Per onset, pooled over pairs.
    pub summary: Vec<OnsetSummary>,
}

/// Per-episode outcomes of one cell, before estimation.
#[derive(Default)]
struct CellSamples {
    switched_edit: Vec<f64>,
    switched_control: Vec<f64>,
    took_target: Vec<f64>,
    covered_edit: Vec<f64>,
    covered_control: Vec<f64>,
    collisions_edit: Vec<f64>,
    collisions_control: Vec<f64>,
    reads: (u64, u64),
    edit_norm: (f64, u64),
    h1_norm: (f64, u64),
}

/// One played episode's hook: the own agents act with `edit` applied to their h1; the collisions are
/// summed as the evaluation's tally sums them, and the end is read off the final state.
struct EditedEpisode<'a, 'p, 'e> {
    agents: &'a mut OwnAgents<'p>,
    edit: &'a mut H1Edit<'e>,
    collisions: f64,
    end: Option<EpisodeEnd>,
}

impl EpisodeHook for EditedEpisode<'_, '_, '_> {
    fn act(&mut self, t: usize, obs: &[f32], actions: &mut [f32]) {
        let dim = obs.len() / self.agents.seating.trainer.len();
        for (i, (o, a)) in obs
            .chunks_exact(dim)
            .zip(actions.chunks_exact_mut(ACTION_DIM))
            .enumerate()
        {
            let edit = &mut *self.edit;
            self.agents.act(i, o, a, |h1| edit(t, i, h1));
        }
    }

    fn after_step(&mut self, _lane: usize, _t: usize, env: &SimpleSpread) {
        let config = env.config();
        let self_hits = if config.self_collision {
            config.n_agents as f64
        } else {
            0.0
        };
        let hits: f64 = env.outcome().collisions.iter().map(|&c| f64::from(c)).sum();
        self.collisions += (hits - self_hits) / 2.0;
    }

    fn end(&mut self, _lane: usize, env: &SimpleSpread) {
        let positions: Vec<[f64; 2]> = env.agents().iter().map(|a| a.pos).collect();
        self.end = Some(EpisodeEnd {
            nearest: nearest_landmarks(&positions, env.landmarks()),
            all_covered: env.outcome().occupied as usize == env.config().n_landmarks,
            collisions: self.collisions,
        });
    }
}

/// Plays one deterministic episode from the next reset of `resets` with the agents' current seating
/// and `edit` on their h1.
fn play(
    episodes: &mut EpisodeLoop,
    agents: &mut OwnAgents<'_>,
    resets: &mut ProjectRng,
    edit: &mut H1Edit<'_>,
) -> EpisodeEnd {
    let mut hook = EditedEpisode {
        agents,
        edit,
        collisions: 0.0,
        end: None,
    };
    episodes.play(resets, &mut hook);
    hook.end.expect("a played episode ends")
}

/// Runs the intervention on `actors` (the acting networks in trainer order): fit, then the test
/// episodes, then the estimates (module docs).
pub fn intervene(actors: &[Mlp], config: &InterveneConfig) -> InterventionReport {
    let readouts = fit_readouts(actors, config);
    let samples = test_episodes(actors, config, &readouts);
    InterventionReport {
        fit_episodes: config.fit_episodes,
        test_episodes: config.episodes,
        seed: config.seed,
        onsets: config.onsets.clone(),
        scale: config.scale,
        cells: estimate_cells(config, &readouts, &samples),
        summary: summarise_onsets(config, &samples),
    }
}

/// Step 1: the readouts of every (reader, target, step), from probes of the evaluation's resets.
fn fit_readouts(actors: &[Mlp], config: &InterveneConfig) -> H1Readouts {
    let probes = record(
        actors,
        &ProbeConfig {
            env: config.env,
            episodes: config.fit_episodes,
            episode_len: config.episode_len,
            seed: config.seed,
            seating: config.seating,
        },
    );
    let readout_config = ReadoutConfig {
        seed: config.seed,
        ..ReadoutConfig::default()
    };
    H1Readouts::fit(&probes, &readout_config, |_, _, _| true)
}

/// The index of cell (reader i, target j, onset k) in the samples.
fn sample_index(config: &InterveneConfig, i: usize, j: usize, k: usize) -> usize {
    let n = config.env.n_agents;
    (i * n + j) * config.onsets.len() + k
}

/// Step 2: the test episodes. Each is played as the baseline, then, per (reader, target, onset) it
/// qualifies for, with the edit and with the control, all from the same reset and seating.
fn test_episodes(
    actors: &[Mlp],
    config: &InterveneConfig,
    readouts: &H1Readouts,
) -> Vec<CellSamples> {
    let n = config.env.n_agents;
    let mut policy = Policy::new(actors.to_vec());
    let members = stream(config.seed, Stream::Intervention, 2);
    let mut agents = OwnAgents::new(&mut policy, config.seating, members);
    let mut episodes = EpisodeLoop::new(config.env, config.episode_len);
    let mut resets = stream(config.seed, Stream::Intervention, 0);
    let mut control_rng = stream(config.seed, Stream::Intervention, 1);
    let mut samples: Vec<CellSamples> = (0..n * n * config.onsets.len())
        .map(|_| CellSamples::default())
        .collect();
    for _ in 0..config.episodes {
        let reset = resets.clone();
        agents.draw_seating();
        // the baseline takes the reset from `resets`, so the next test episode starts from the next
        let base = play(&mut episodes, &mut agents, &mut resets, &mut |_, _, _| {});
        let mut test = TestEpisode {
            episodes: &mut episodes,
            agents: &mut agents,
            reset: &reset,
            base: &base,
            control_rng: &mut control_rng,
            readouts,
            scale: config.scale,
        };
        for i in 0..n {
            for j in (0..n).filter(|&j| j != i) {
                let (li, lj) = (base.nearest[i], base.nearest[j]);
                if li == lj {
                    continue;
                }
                for (k, &onset) in config.onsets.iter().enumerate() {
                    // every edited step needs a readout with a class mean for L_i
                    if readouts.usable(i, j, onset, li) {
                        test.edit_and_control(
                            i,
                            j,
                            onset,
                            &mut samples[sample_index(config, i, j, k)],
                        );
                    }
                }
            }
        }
    }
    samples
}

/// One test episode's reset, seating and baseline, replayed with edits.
struct TestEpisode<'a, 'p> {
    episodes: &'a mut EpisodeLoop,
    agents: &'a mut OwnAgents<'p>,
    reset: &'a ProjectRng,
    base: &'a EpisodeEnd,
    control_rng: &'a mut ProjectRng,
    readouts: &'a H1Readouts,
    scale: f64,
}

impl TestEpisode<'_, '_> {
    /// Plays the episode with reader i's h1 told from `onset` on that j goes to L_i, then with the
    /// equal-norm control, and adds both outcomes to `cell`.
    fn edit_and_control(&mut self, i: usize, j: usize, onset: usize, cell: &mut CellSamples) {
        let (li, lj) = (self.base.nearest[i], self.base.nearest[j]);
        let edit = Edit {
            reader: i,
            target: j,
            onset,
            landmark: li,
            scale: self.scale,
        };
        let readouts = self.readouts;
        // this episode's sums, added to the cell's after it (the cell sums per-episode sums)
        let mut reads = (0u64, 0u64);
        let mut edit_norm = (0.0, 0u64);
        let mut h1_norm = (0.0, 0u64);
        let edited = play(
            self.episodes,
            self.agents,
            &mut self.reset.clone(),
            &mut |s, slot, h1| {
                if let Some(applied) = edit.apply(readouts, s, slot, h1) {
                    h1_norm.0 += applied.h1_norm;
                    h1_norm.1 += 1;
                    edit_norm.0 += applied.norm;
                    edit_norm.1 += 1;
                    reads.1 += 1;
                    reads.0 += u64::from(applied.reads_as_intended);
                }
            },
        );
        let control_rng = &mut *self.control_rng;
        let control = play(
            self.episodes,
            self.agents,
            &mut self.reset.clone(),
            &mut |s, slot, h1| {
                edit.apply_control(readouts, s, slot, h1, control_rng);
            },
        );
        let base = self.base;
        let switched = |e: &EpisodeEnd| f64::from(u8::from(e.nearest[i] != li));
        let covered = |e: &EpisodeEnd| f64::from(u8::from(e.all_covered));
        cell.switched_edit.push(switched(&edited));
        cell.switched_control.push(switched(&control));
        cell.took_target
            .push(f64::from(u8::from(edited.nearest[i] == lj)));
        cell.covered_edit.push(covered(&edited) - covered(base));
        cell.covered_control.push(covered(&control) - covered(base));
        cell.collisions_edit
            .push(edited.collisions - base.collisions);
        cell.collisions_control
            .push(control.collisions - base.collisions);
        cell.reads.0 += reads.0;
        cell.reads.1 += reads.1;
        cell.edit_norm.0 += edit_norm.0;
        cell.edit_norm.1 += edit_norm.1;
        cell.h1_norm.0 += h1_norm.0;
        cell.h1_norm.1 += h1_norm.1;
    }
}

/// Step 3: the estimates of every (reader, target, onset) cell.
fn estimate_cells(
    config: &InterveneConfig,
    readouts: &H1Readouts,
    samples: &[CellSamples],
) -> Vec<Cell> {
    let (n, steps) = (config.env.n_agents, config.episode_len);
    let ratio = |(a, b): (f64, u64)| if b == 0 { f64::NAN } else { a / b as f64 };
    let mut cells = Vec::new();
    for i in 0..n {
        for j in (0..n).filter(|&j| j != i) {
            for (k, &onset) in config.onsets.iter().enumerate() {
                let c = &samples[sample_index(config, i, j, k)];
                let accuracy: Vec<f64> = (onset.min(steps)..steps)
                    .filter_map(|s| readouts.get(i, j, s).map(|r| r.fit.test))
                    .collect();
                cells.push(Cell {
                    reader: i,
                    target: j,
                    onset,
                    episodes: c.switched_edit.len(),
                    readout_accuracy: Estimate::of(&accuracy).mean,
                    edit_reads_as_intended: ratio((c.reads.0 as f64, c.reads.1)),
                    edit_norm: ratio(c.edit_norm),
                    h1_norm: ratio(c.h1_norm),
                    switched_edit: Estimate::of(&c.switched_edit),
                    switched_control: Estimate::of(&c.switched_control),
                    switched_effect: Estimate::of(&paired(&c.switched_edit, &c.switched_control)),
                    took_targets_landmark_edit: Estimate::of(&c.took_target),
                    covered_change_edit: Estimate::of(&c.covered_edit),
                    covered_change_control: Estimate::of(&c.covered_control),
                    collisions_change_edit: Estimate::of(&c.collisions_edit),
                    collisions_change_control: Estimate::of(&c.collisions_control),
                });
            }
        }
    }
    cells
}

/// Step 3, pooled: per onset, the episodes of every reader–target pair together.
fn summarise_onsets(config: &InterveneConfig, samples: &[CellSamples]) -> Vec<OnsetSummary> {
    let n = config.env.n_agents;
    let n_onsets = config.onsets.len();
    config
        .onsets
        .iter()
        .enumerate()
        .map(|(k, &onset)| {
            let pooled = |pick: fn(&CellSamples) -> &Vec<f64>| -> Vec<f64> {
                (0..n * n)
                    .flat_map(|p| pick(&samples[p * n_onsets + k]).iter().copied())
                    .collect()
            };
            let (edit, control) = (
                pooled(|c| &c.switched_edit),
                pooled(|c| &c.switched_control),
            );
            OnsetSummary {
                onset,
                episodes: edit.len(),
                switched_edit: Estimate::of(&edit),
                switched_control: Estimate::of(&control),
                switched_effect: Estimate::of(&paired(&edit, &control)),
                covered_change_edit: Estimate::of(&pooled(|c| &c.covered_edit)),
                covered_change_control: Estimate::of(&pooled(|c| &c.covered_control)),
            }
        })
        .collect()
}

/// a − b element-wise.
fn paired(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x - y).collect()
}

impl InterventionReport {
    /// `figures/intervene.png`: per reader → target pair, how often the reader switched landmark with
    /// the edit (solid) and with the equal-norm control (light), per onset, with 95 % intervals.
    pub fn figure(&self, path: &std::path::Path) -> Result<(), analysis::AnalysisError> {
        use analysis::figures::{Bar, BarGroup, bar_chart_with};
        let mut pairs: Vec<(usize, usize)> =
            self.cells.iter().map(|c| (c.reader, c.target)).collect();
        pairs.dedup();
        let half = |e: &Estimate| {
            if e.high.is_finite() {
                (e.high - e.low) / 2.0
            } else {
                0.0
            }
        };
        let bar = |e: &Estimate| Bar {
            mean: if e.mean.is_finite() { e.mean } else { 0.0 },
            std: half(e),
        };
        let groups: Vec<BarGroup> = pairs
            .iter()
            .map(|&(i, j)| BarGroup {
                label: format!("{} reads {}", i + 1, j + 1),
                bars: self
                    .cells
                    .iter()
                    .filter(|c| (c.reader, c.target) == (i, j))
                    .flat_map(|c| [bar(&c.switched_edit), bar(&c.switched_control)])
                    .collect(),
            })
            .collect();
        let names: Vec<String> = self
            .onsets
            .iter()
            .flat_map(|t| {
                [
                    format!("edit from t = {t}"),
                    format!("control from t = {t}"),
                ]
            })
            .collect();
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        bar_chart_with(
            "Reader switches landmark when told the target goes to its landmark (95 % interval)",
            "fraction of episodes the reader switched",
            &names,
            &groups,
            path,
        )
    }

    /// A table for a person.
    pub fn to_text(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        writeln!(
            s,
            "intervention on h1 ({} fit episodes, {} test episodes, scale {}): set the readout of agent j's target to \"L_i\" from step t0 on",
            self.fit_episodes, self.test_episodes, self.scale
        )
        .unwrap();
        writeln!(s, "  t0  episodes  switched: edit    control   effect (95 % interval)   covered change: edit / control").unwrap();
        for o in &self.summary {
            writeln!(
                s,
                "  {:>2}  {:>8}  {:>14.3}  {:>7.3}   {:+.3} [{:+.3}, {:+.3}]     {:+.3} / {:+.3}",
                o.onset,
                o.episodes,
                o.switched_edit.mean,
                o.switched_control.mean,
                o.switched_effect.mean,
                o.switched_effect.low,
                o.switched_effect.high,
                o.covered_change_edit.mean,
                o.covered_change_control.mean
            )
            .unwrap();
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use analysis::intervention_subspace::ReadoutSubspace;
    use analysis::probes::Feature;
    use analysis::readout::fit_readout;
    use common::testing::{actor_shape, glorot_actors};

    fn config(seed: u64) -> InterveneConfig {
        InterveneConfig {
            env: EnvConfig::default(),
            episode_len: 25,
            seating: SeatingRule::vanilla(3),
            fit_episodes: 60,
            episodes: 12,
            seed,
            onsets: vec![0, 20],
            scale: 1.0,
        }
    }

    #[test]
    fn an_empty_edit_plays_the_episode_of_the_plain_forward_pass() {
        let actors = glorot_actors(3, actor_shape(16), &mut stream(5, Stream::Init, 0));
        let mut policy = Policy::new(actors.clone());
        let mut agents = OwnAgents::new(
            &mut policy,
            SeatingRule::vanilla(3),
            stream(2, Stream::Intervention, 2),
        );
        let mut episodes = EpisodeLoop::new(EnvConfig::default(), 25);
        let reset = stream(2, Stream::Intervention, 0);
        let mut play_from_reset =
            |edit: &mut H1Edit<'_>| play(&mut episodes, &mut agents, &mut reset.clone(), edit);
        let a = play_from_reset(&mut |_, _, _| {});
        let b = play_from_reset(&mut |_, _, _| {});
        assert_eq!(a, b);
        // a large edit of agent 0's h1 changes where agent 0 ends
        let c = play_from_reset(&mut |_, i, h1| {
            if i == 0 {
                for (k, x) in h1.iter_mut().enumerate() {
                    *x += if k % 2 == 0 { 50.0 } else { -50.0 };
                }
            }
        });
        assert_ne!(a, c);
    }

    #[test]
    fn the_single_fit_is_the_readout_grids_cell_and_its_edit_reads_as_the_other_landmark() {
        let actors = glorot_actors(3, actor_shape(16), &mut stream(5, Stream::Init, 0));
        let probes = crate::probe_recording::vanilla_probes(&actors, 200, 7);
        let config = ReadoutConfig {
            seed: 7,
            step_stride: 24,
            ..ReadoutConfig::default()
        };
        let grid = analysis::readout::readout(&probes, &config);
        let mut checked = 0;
        for (i, j, t) in [(0, 1, 0), (1, 2, 24), (2, 0, 24)] {
            let Some(fit) = fit_readout(&probes, Feature::H1, i, j, t, &config) else {
                continue;
            };
            let cell = grid.get(i, j, t, Feature::H1, analysis::readout::Split::Test);
            assert_eq!(fit.test.to_bits(), cell.to_bits(), "({i}, {j}, {t})");
            // moving a state to a class mean in the readout's subspace makes the readout read that class
            let subspace = ReadoutSubspace::new(&fit, &probes, Feature::H1, i, j, t);
            let h = &probes.feature(Feature::H1, i).data[t * 16..(t + 1) * 16];
            for &l in &fit.model.classes {
                let Some(delta) = subspace.toward(h, l) else {
                    continue;
                };
                let edited: Vec<f32> = h.iter().zip(&delta).map(|(&x, &d)| x + d as f32).collect();
                let mean = subspace.class_means[l].as_ref().unwrap();
                let mean32: Vec<f32> = mean.iter().map(|&x| x as f32).collect();
                // the edited state and the class mean have the same readout logits, so the same label
                assert_eq!(fit.predict_row(&edited), fit.predict_row(&mean32));
                checked += 1;
            }
        }
        assert!(checked > 0, "at least one fit was checked");
    }

    #[test]
    fn the_report_has_a_cell_per_pair_and_onset_and_is_deterministic() {
        let actors = glorot_actors(3, actor_shape(16), &mut stream(5, Stream::Init, 0));
        let a = intervene(&actors, &config(3));
        assert_eq!(a.cells.len(), 6 * 2);
        assert_eq!(a.summary.len(), 2);
        let b = intervene(&actors, &config(3));
        // (NaN cells are not equal to themselves: compare the JSON, where they are null)
        let json = |r: &InterventionReport| serde_json::to_string(r).unwrap();
        assert_eq!(json(&a), json(&b));
        assert!(
            a.cells.iter().any(|c| c.episodes > 0),
            "some episodes are measured"
        );
        for c in &a.cells {
            assert!(c.episodes <= 12);
            // the paired effect is the difference of the two means
            if c.episodes > 0 {
                let d = c.switched_edit.mean - c.switched_control.mean;
                assert!((c.switched_effect.mean - d).abs() < 1e-12);
            }
        }
    }
}
