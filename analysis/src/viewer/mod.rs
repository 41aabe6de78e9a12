//! The episode viewer (`intentions view`): recorded episodes with the linear readout's predictions,
//! as one self-contained HTML page ([`page::render`]).
//!
//! The evaluator records the viewed episodes ([`ViewedEpisodes`]: trajectories, and the features of
//! every slot as a [`Probes`] set) and a training probe set of self-play episodes. [`read_out`] fits
//! the readout cells of §3.8 on the training set with [`fit_cells`] (the same fits, streams and seed as
//! `readout.npz`), and applies each to the viewed episodes: for reader i, target j, feature f, step t,
//!
//! ```text
//! p[e][f][i][j][t][l] = P(final landmark of j = l | standardise(f of reader i at step t of episode e))
//! ```
//!
//! with the cell's training standardisation and classifier (`Fitted::probabilities`). Only the slots
//! of the run's own agents are readers (a scripted partner has no hidden layers); every slot is a
//! target. The readout was fitted on self-play, so for a scripted target it asks whether the reader's
//! features point where the reader's usual partner in that slot would have gone.

pub mod page;

use serde::Serialize;

use crate::probes::{Feature, Probes};
use crate::readout::{ReadoutConfig, fit_cells};

/// The features whose readouts the page can show.
pub const VIEW_FEATURES: [Feature; 3] = [Feature::Obs, Feature::H1, Feature::H2];

/// Who sits in a slot, as the page shows it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct SeatInfo {
    /// `self` for a reader (the run's own agent of the slot); otherwise the partner's kind in the zoo
    /// (`common::partner`): `trained` (another run's agent, or the own run's agent of another slot or
    /// a fixed member), `noisy`, `sheldon`, `nearest` or `random`. The page draws each kind its own way.
    pub kind: String,
    /// The partner as `--partners` wrote it (canonical text of the zoo's spec, indices from 0), e.g.
    /// `self`, `sheldon:0`, `runs/vanilla-2:1`.
    pub spec: String,
    /// What the page prints, e.g. "trained (shared actor)", "Sheldon, always to L1" (landmarks and
    /// agents from 1 on the page).
    pub label: String,
    /// The slot's features can be read out (it is one of the run's agents, in its own slot).
    pub reader: bool,
    /// The landmark a scripted partner heads for (0-based), if it has one.
    pub target: Option<usize>,
}

/// One viewed episode: where everything was.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trajectory {
    /// Landmark positions (fixed for the episode).
    pub landmarks: Vec<[f64; 2]>,
    /// `positions[s][i]`: agent i after s steps (s = 0 is the reset), T + 1 states.
    pub positions: Vec<Vec<[f64; 2]>>,
    /// Landmarks covered at the final state (some agent centre within 0.1).
    pub covered: u32,
    /// Σ_t Σ_i (collisions_i − self) / 2: colliding pairs summed over the steps, as the evaluation counts.
    pub collisions: f64,
}

/// The viewed episodes: trajectories, and every slot's features and final coverage as a probe set
/// (the hidden layers of a scripted slot are zeros and never read).
#[derive(Debug, Clone, PartialEq)]
pub struct ViewedEpisodes {
    /// Who sits in each slot.
    pub seats: Vec<SeatInfo>,
    /// One trajectory per viewed episode.
    pub trajectories: Vec<Trajectory>,
    /// Every slot's obs, h1, h2, act and final coverage, laid out as a probe set.
    pub features: Probes,
    /// The same episodes again with the reader's h1 edited (`--intervene`), if asked for.
    pub intervened: Option<IntervenedEpisodes>,
}

/// The intervention the page shows beside the original episodes (`intentions view --intervene`,
/// docs/viewer.md): from step `onset` on, `reader`'s h1 gets α Q Qᵀ (m_L − h1) with the readout of
/// `target`'s final landmark at that step, L the landmark the reader ends nearest to in the original.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct InterventionInfo {
    /// Reader i, whose h1 is edited (0-based slot).
    pub reader: usize,
    /// Target j, whose readout's subspace is moved.
    pub target: usize,
    /// First edited step t₀.
    pub onset: usize,
    /// α, the edit's scale.
    pub scale: f64,
    /// The equal-norm random control is shown instead of the edit.
    pub control: bool,
}

/// What the edit did in one intervened episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeEdit {
    /// L, the landmark the reader ended nearest to in the original episode (0-based): the edit tells
    /// the reader "the target goes to L".
    pub landmark: usize,
    /// The landmark the target ended nearest to in the original (equal to `landmark`: an episode the
    /// evaluation leaves out).
    pub target_landmark: usize,
    /// Per step t: ‖the change of h1‖ where the edit was on, None where it was off (before the onset,
    /// or no fitted readout with a class mean for L at t).
    pub norm: Vec<Option<f64>>,
    /// Per step: ‖h1‖ before the change, where it was on.
    pub h1_norm: Vec<Option<f64>>,
    /// Per step: the step's readout reads L from the edited h1 (None where off, and for the control).
    pub reads_as_intended: Vec<Option<bool>>,
}

/// The viewed episodes played again from the same resets with the same partners, with the reader's
/// h1 edited: trajectories and features (h1 as edited, h2 and the actions computed from it).
#[derive(Debug, Clone, PartialEq)]
pub struct IntervenedEpisodes {
    /// The edit.
    pub info: InterventionInfo,
    /// One trajectory per viewed episode.
    pub trajectories: Vec<Trajectory>,
    /// Every slot's features, laid out as a probe set.
    pub features: Probes,
    /// What the edit did, per episode.
    pub edits: Vec<EpisodeEdit>,
}

/// The readout's predictions on the viewed episodes and its accuracies on the training set's held-out
/// episodes. Layouts: `probabilities[(((e · F + f) · n + i) · n + j) · T + t) · L + l]` (f over
/// [`VIEW_FEATURES`]), `test_accuracy[((f · n + i) · n + j) · T + t]`; NaN where no cell was fitted
/// (a non-reader, or a target without enough selected episodes).
#[derive(Debug, Clone, PartialEq)]
pub struct ViewReadout {
    /// n, the agents (readers and targets).
    pub agents: usize,
    /// T, the steps per episode.
    pub steps: usize,
    /// L, the landmarks.
    pub landmarks: usize,
    /// E, the viewed episodes.
    pub episodes: usize,
    /// P(target j ends on landmark l | reader i's feature f at step t), layout above.
    pub probabilities: Vec<f64>,
    /// Held-out accuracy of each fitted cell, layout above.
    pub test_accuracy: Vec<f64>,
    /// Wall-clock seconds of the fits.
    pub seconds: f64,
}

impl ViewReadout {
    /// P(target's final landmark = l) for every l, from `reader`'s `feature` at step `t` of episode `e`.
    pub fn probabilities(
        &self,
        e: usize,
        feature: usize,
        reader: usize,
        target: usize,
        t: usize,
    ) -> &[f64] {
        let (n, f) = (self.agents, VIEW_FEATURES.len());
        let start =
            ((((e * f + feature) * n + reader) * n + target) * self.steps + t) * self.landmarks;
        &self.probabilities[start..start + self.landmarks]
    }

    /// Test accuracy of one cell on the training set's held-out episodes.
    pub fn test_accuracy(&self, feature: usize, reader: usize, target: usize, t: usize) -> f64 {
        let n = self.agents;
        self.test_accuracy[((feature * n + reader) * n + target) * self.steps + t]
    }
}

/// The intention heads' predictions (`nn::linear_head`, docs/schemes.md "The intention objective")
/// on a set of episodes: `probabilities[(((e · n + i) · n + j) · T + t) · L + l]` = P(target j ends
/// on landmark l | reader i's head on its h1 at step t), NaN for j = i and for a slot without a head.
#[derive(Debug, Clone, PartialEq)]
pub struct HeadReadout {
    /// n, the agents.
    pub agents: usize,
    /// T, the steps per episode.
    pub steps: usize,
    /// L, the landmarks.
    pub landmarks: usize,
    /// The predictions, layout above.
    pub probabilities: Vec<f64>,
}

impl HeadReadout {
    /// P(target's final landmark = l) for every l, from `reader`'s head at step `t` of episode `e`.
    pub fn probabilities(&self, e: usize, reader: usize, target: usize, t: usize) -> &[f64] {
        let n = self.agents;
        let start = (((e * n + reader) * n + target) * self.steps + t) * self.landmarks;
        &self.probabilities[start..start + self.landmarks]
    }

    /// Per (reader i, target j, step t) at `((i · n + j) · T + t)`: the share of the episodes whose
    /// target ends on one landmark in which the head names it (NaN where there is no head or no such
    /// episode).
    pub fn accuracy(&self, set: &Probes) -> Vec<f64> {
        let (n, steps) = (self.agents, self.steps);
        let mut out = vec![f64::NAN; n * n * steps];
        for (cell, acc) in out.iter_mut().enumerate() {
            let (i, j, t) = (cell / (n * steps), cell / steps % n, cell % steps);
            let (mut right, mut total) = (0usize, 0usize);
            for e in 0..set.dims.episodes {
                let (p, Some(truth)) = (self.probabilities(e, i, j, t), final_landmark(set, e, j))
                else {
                    continue;
                };
                if p[0].is_nan() {
                    continue;
                }
                let best = (0..p.len()).max_by(|&a, &b| p[a].total_cmp(&p[b])).unwrap();
                right += usize::from(best == truth);
                total += 1;
            }
            if total > 0 {
                *acc = right as f64 / total as f64;
            }
        }
        out
    }
}

/// [`HeadReadout`] of the episodes of `set`: `head_of(e, i)` is the head of the network that acted
/// in slot i of episode e (None for a slot without one: a partner, or a run without the objective).
pub fn head_read_out<'h>(
    set: &Probes,
    head_of: impl Fn(usize, usize) -> Option<&'h nn::linear_head::LinearHead>,
) -> HeadReadout {
    let d = set.dims;
    let (n, steps, m) = (d.agents, d.steps, d.landmarks);
    let mut probabilities = vec![f64::NAN; d.episodes * n * n * steps * m];
    let mut p = Vec::new();
    for e in 0..d.episodes {
        for i in 0..n {
            let Some(head) = head_of(e, i) else {
                continue;
            };
            p.resize(head.shape().outputs(), 0.0);
            let h1 = set.feature(Feature::H1, i);
            for t in 0..steps {
                let row = (e * steps + t) * h1.dim;
                head.probabilities(&h1.data[row..row + h1.dim], &mut p);
                // the head's groups are the others of i in env order
                for (g, j) in (0..n).filter(|&j| j != i).enumerate() {
                    let at = (((e * n + i) * n + j) * steps + t) * m;
                    for l in 0..m {
                        probabilities[at + l] = f64::from(p[g * m + l]);
                    }
                }
            }
        }
    }
    HeadReadout {
        agents: n,
        steps,
        landmarks: m,
        probabilities,
    }
}

/// Fits the readout cells of the `readers` on `training` and applies them to `viewed` (layouts in the
/// module docs). Both sets must have the same agents, steps and feature sizes.
pub fn read_out(
    training: &Probes,
    viewed: &Probes,
    readers: &[usize],
    config: &ReadoutConfig,
) -> ViewReadout {
    read_out_each(training, &[viewed], readers, config)
        .pop()
        .expect("one set in, one readout out")
}

/// [`read_out`] for several viewed sets with one fit per cell (the original episodes and their
/// intervened copies): one [`ViewReadout`] per set, in order, each with the fits' total seconds.
pub fn read_out_each(
    training: &Probes,
    viewed: &[&Probes],
    readers: &[usize],
    config: &ReadoutConfig,
) -> Vec<ViewReadout> {
    let start = std::time::Instant::now();
    let a = training.dims;
    for set in viewed {
        let b = set.dims;
        assert!(
            (a.agents, a.steps, a.obs_dim, a.hidden, a.landmarks)
                == (b.agents, b.steps, b.obs_dim, b.hidden, b.landmarks),
            "the viewed episodes have the training probes' shapes"
        );
    }
    let (n, steps, m) = (a.agents, a.steps, a.landmarks);
    let f_count = VIEW_FEATURES.len();
    let mut out: Vec<ViewReadout> = viewed
        .iter()
        .map(|set| ViewReadout {
            agents: n,
            steps,
            landmarks: m,
            episodes: set.dims.episodes,
            probabilities: vec![f64::NAN; set.dims.episodes * f_count * n * n * steps * m],
            test_accuracy: vec![f64::NAN; f_count * n * n * steps],
            seconds: 0.0,
        })
        .collect();
    let feature_index = |f: Feature| VIEW_FEATURES.iter().position(|&v| v == f);
    let mut x = Vec::new();
    let mut p = vec![0.0; m];
    fit_cells(
        training,
        config,
        |c| readers.contains(&c.reader) && feature_index(c.feature).is_some(),
        |c, fit| {
            let f = feature_index(c.feature).expect("selected above");
            let (i, j, t) = (c.reader, c.target, c.t);
            for (set, out) in viewed.iter().zip(out.iter_mut()) {
                out.test_accuracy[((f * n + i) * n + j) * steps + t] = fit.test;
                let view = set.feature(c.feature, i);
                let dim = view.dim;
                for e in 0..set.dims.episodes {
                    let row = (e * steps + t) * dim;
                    x.clear();
                    fit.scaler
                        .transform_into(&view.data[row..row + dim], &mut x);
                    fit.model.probabilities(&x, &mut p);
                    let at = ((((e * f_count + f) * n + i) * n + j) * steps + t) * m;
                    out.probabilities[at..at + m].copy_from_slice(&p);
                }
            }
        },
    );
    let seconds = start.elapsed().as_secs_f64();
    for o in &mut out {
        o.seconds = seconds;
    }
    out
}

/// Where a target ended: the one landmark it covers at the final state, or None (none or several).
pub fn final_landmark(probes: &Probes, episode: usize, target: usize) -> Option<usize> {
    let m = probes.dims.landmarks;
    let mut covered = (0..m).filter(|&l| probes.covers(episode, target, l));
    match (covered.next(), covered.next()) {
        (Some(l), None) => Some(l),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::probes::ProbeDims;
    use crate::readout::{Split, readout};
    use rng::{Stream, stream, uniform_f64};

    /// 2 agents, 3 landmarks, 2 steps: agent 0's final landmark is one-hot in both agents' h1 at step 1.
    fn probes(episodes: usize, seed: u64) -> Probes {
        let dims = ProbeDims {
            agents: 2,
            episodes,
            steps: 2,
            obs_dim: 3,
            hidden: 4,
            landmarks: 3,
        };
        let mut rng = stream(seed, Stream::Readout, 777);
        let rows = 2 * episodes * 2;
        let mut u = |k: usize| -> Vec<f32> {
            (0..k)
                .map(|_| uniform_f64(&mut rng, -1.0, 1.0) as f32)
                .collect()
        };
        let mut p = Probes {
            dims,
            obs: u(rows * 3),
            h1: u(rows * 4),
            h2: u(rows * 4),
            act: u(rows * 5),
            final_cover: vec![0; episodes * 2 * 3],
            member: None,
        };
        for e in 0..episodes {
            let l0 = (e * 7 + seed as usize) % 3;
            p.final_cover[e * 6 + l0] = 1;
            p.final_cover[e * 6 + 3 + (e % 3)] = 1;
            for reader in 0..2 {
                let row = (reader * episodes + e) * 2 + 1;
                for k in 0..3 {
                    p.h1[row * 4 + k] = if k == l0 { 1.0 } else { 0.0 };
                }
            }
        }
        p
    }

    #[test]
    fn the_viewed_predictions_come_from_the_fits_of_readout_npz_and_find_a_readable_target() {
        let training = probes(1200, 1);
        let viewed = probes(6, 2);
        let config = ReadoutConfig::default();
        let view = read_out(&training, &viewed, &[1], &config);
        let full = readout(&training, &config);
        let h1 = VIEW_FEATURES
            .iter()
            .position(|&f| f == Feature::H1)
            .unwrap();
        for t in 0..2 {
            assert_eq!(
                view.test_accuracy(h1, 1, 0, t),
                full.get(1, 0, t, Feature::H1, Split::Test),
                "the same fit as the readout's"
            );
            assert!(view.test_accuracy(h1, 0, 0, t).is_nan(), "not a reader");
        }
        for e in 0..6 {
            let truth = final_landmark(&viewed, e, 0).unwrap();
            let p = view.probabilities(e, h1, 1, 0, 1);
            assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-9);
            // (sklearn's small Adam steps leave the fit far from saturated: argmax and a majority)
            let best = (0..3).max_by(|&a, &b| p[a].total_cmp(&p[b])).unwrap();
            assert!(
                best == truth && p[truth] > 0.5,
                "episode {e}: {p:?}, truth {truth}"
            );
            assert!(view.probabilities(e, h1, 0, 0, 1)[0].is_nan());
        }
    }

    #[test]
    fn a_final_landmark_is_the_single_covered_one() {
        let mut p = probes(3, 1);
        p.final_cover[0..3].copy_from_slice(&[0, 1, 0]);
        p.final_cover[6..9].copy_from_slice(&[1, 1, 0]);
        p.final_cover[12..15].copy_from_slice(&[0, 0, 0]);
        assert_eq!(final_landmark(&p, 0, 0), Some(1));
        assert_eq!(final_landmark(&p, 1, 0), None);
        assert_eq!(final_landmark(&p, 2, 0), None);
    }
    #[test]
    fn one_fit_per_cell_reads_out_several_viewed_sets_as_each_alone() {
        let training = probes(400, 1);
        let (a, b) = (probes(4, 2), probes(3, 5));
        let config = ReadoutConfig::default();
        let both = read_out_each(&training, &[&a, &b], &[0, 1], &config);
        for (set, out) in [&a, &b].into_iter().zip(&both) {
            let alone = read_out(&training, set, &[0, 1], &config);
            let bits = |r: &ViewReadout| {
                r.probabilities
                    .iter()
                    .map(|p| p.to_bits())
                    .collect::<Vec<_>>()
            };
            assert_eq!(bits(out), bits(&alone));
            assert_eq!(out.episodes, set.dims.episodes);
        }
    }
}
