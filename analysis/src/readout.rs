//! The linear readout of intentions (reference §3.8, the authors' `accuracy.py`).
//!
//! For every reader agent i, target agent j (i = j included), timestep t and feature set f
//! ∈ {obs, h1, h2, act}, one classifier predicts j's final landmark from i's feature at step t:
//!
//! ```text
//! episodes  S_j = {e : Σ_l final_cover[e, j, l] = 1},   label(e) = argmax_l final_cover[e, j, l]
//! split     a seeded permutation of S_j: the first ⌈0.25·|S_j|⌉ are the test set, the rest train
//! scale     x ← (x − mean_train) / std_train   (population std; a zero std becomes 1)
//! fit       [`Classifier`] (sklearn 0.19.1 softmax regression, f64)
//! record    accuracy[i, j, t, f, 0] = train accuracy,  accuracy[i, j, t, f, 1] = test accuracy
//! ```
//!
//! Every fit draws its split, initialisation and epoch shuffles from its own stream
//! `stream(seed, Readout, fit_index)` with `fit_index = ((i·n + j)·T + t)·4 + f`, so each result is
//! reproducible on its own and independent of the others, as the unseeded originals were.
//! `readout.npz`: `accuracy` f64 [n, n, T, 4, 2], `epochs` i64 [n, n, T, 4], `selected_episodes` i64 [n],
//! `chance` f64 [n] (share of the most frequent label in S_j). A fit without data is NaN. [`fit_cells`]
//! hands out the fitted models themselves (the viewer applies them to the episodes it shows).

use std::path::Path;
use std::time::Instant;

use rng::{Stream, shuffle, stream};

use crate::classifier::{Classifier, ClassifierConfig, Fitted, Samples};
use crate::error::AnalysisError;
use crate::npz::{ArrayData, NamedArray, NpzFile, write_npz};
use crate::probes::{Feature, Probes};

/// What to fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReadoutConfig {
    /// Seed of every fit's stream (`stream(seed, Readout, fit_index)`) [default: 1].
    pub seed: u64,
    /// Share of the selected episodes held out (rounded up), 0.25 in the paper.
    pub test_fraction: f64,
    /// The classifier's settings [default: sklearn 0.19.1's `MLPClassifier(solver='adam')`].
    pub classifier: ClassifierConfig,
    /// Fit only the steps t with t mod k = 0 and the last step (k = this; 1 = every step, the paper's
    /// grid). Cells of the other steps stay NaN: the readouts during training use k = 12.
    pub step_stride: usize,
}

impl Default for ReadoutConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            test_fraction: 0.25,
            classifier: ClassifierConfig::default(),
            step_stride: 1,
        }
    }
}

impl ReadoutConfig {
    /// Whether step `t` of `steps` is fitted.
    pub fn fits_step(&self, t: usize, steps: usize) -> bool {
        t.is_multiple_of(self.step_stride.max(1)) || t + 1 == steps
    }
}

/// Train or test accuracy, the last axis of `accuracy`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Split {
    /// Accuracy on the training episodes.
    Train = 0,
    /// Accuracy on the held-out episodes.
    Test = 1,
}

/// All readout results (layouts in the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Readout {
    /// Agents n (readers and targets).
    pub agents: usize,
    /// Steps T per episode.
    pub steps: usize,
    /// `[n, n, T, 4, 2]`, C order: `[reader i, target j, step t, feature f, split]`; NaN for a fit
    /// without data or a step not fitted.
    pub accuracy: Vec<f64>,
    /// `[n, n, T, 4]`, C order: the epochs each fit ran.
    pub epochs: Vec<i64>,
    /// `[n]`: |S_j|, the episodes in which target j covers exactly one landmark.
    pub selected_episodes: Vec<i64>,
    /// `[n]`: share of the most frequent label in S_j (the accuracy of always guessing it).
    pub chance: Vec<f64>,
    /// Wall-clock seconds of the fits (not saved).
    pub seconds: f64,
}

/// Per-feature standardisation with the training statistics (sklearn `StandardScaler`).
#[derive(Debug, Clone, PartialEq)]
pub struct Standardiser {
    /// Mean of each feature column over the training rows.
    pub mean: Vec<f64>,
    /// Population std of each column (1 where it is 0): `x ← (x − mean) / scale`.
    pub scale: Vec<f64>,
}

impl Standardiser {
    /// Mean and population std of each column of `rows` (n rows of `dim` values); a zero std gets scale 1.
    pub fn fit<'a>(rows: impl Iterator<Item = &'a [f32]> + Clone, dim: usize) -> Self {
        let mut mean = vec![0.0f64; dim];
        let mut n = 0usize;
        for row in rows.clone() {
            for (m, &x) in mean.iter_mut().zip(row) {
                *m += f64::from(x);
            }
            n += 1;
        }
        for m in &mut mean {
            *m /= n.max(1) as f64;
        }
        let mut var = vec![0.0f64; dim];
        for row in rows {
            for ((v, &m), &x) in var.iter_mut().zip(&mean).zip(row) {
                let d = f64::from(x) - m;
                *v += d * d;
            }
        }
        let scale = var
            .iter()
            .map(|&v| (v / n.max(1) as f64).sqrt())
            .map(|s| if s == 0.0 { 1.0 } else { s })
            .collect();
        Self { mean, scale }
    }

    /// Appends the standardised `row` to `out`.
    pub fn transform_into(&self, row: &[f32], out: &mut Vec<f64>) {
        out.extend(
            row.iter()
                .zip(&self.mean)
                .zip(&self.scale)
                .map(|((&x, &m), &s)| (f64::from(x) - m) / s),
        );
    }
}

/// The episodes in which agent `target` covers exactly one landmark at the end, with that landmark.
pub fn select_episodes(probes: &Probes, target: usize) -> (Vec<usize>, Vec<usize>) {
    let m = probes.dims.landmarks;
    let mut episodes = Vec::new();
    let mut labels = Vec::new();
    for e in 0..probes.dims.episodes {
        let covered: Vec<usize> = (0..m).filter(|&l| probes.covers(e, target, l)).collect();
        if covered.len() == 1 {
            episodes.push(e);
            labels.push(covered[0]);
        }
    }
    (episodes, labels)
}

/// Buffers reused by every fit.
#[derive(Debug)]
struct Workspace {
    classifier: Classifier,
    order: Vec<usize>,
    train_x: Vec<f64>,
    train_y: Vec<usize>,
    test_x: Vec<f64>,
    test_y: Vec<usize>,
}

/// One readout cell: reader `reader`'s feature at step `t` → target `target`'s final landmark.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cell {
    /// The agent whose features are read.
    pub reader: usize,
    /// The agent whose final landmark is predicted.
    pub target: usize,
    /// The step of the episode (0..T).
    pub t: usize,
    /// obs, h1, h2 or act.
    pub feature: Feature,
}

/// One fitted cell: the training standardisation, the classifier, and its accuracies.
#[derive(Debug, Clone, PartialEq)]
pub struct CellFit {
    /// μ and σ of the training rows (`StandardScaler`).
    pub scaler: Standardiser,
    /// The softmax (or logistic) regression: W, b, classes.
    pub model: Fitted,
    /// Accuracy on the training episodes.
    pub train: f64,
    /// Accuracy on the held-out episodes (the readout's number).
    pub test: f64,
}

/// Fits every cell of `probes` that `select` keeps (and [`ReadoutConfig::fits_step`] allows), and hands
/// each fit to `visit`. A cell's fit depends only on the probes, the seed and the cell (its own stream),
/// not on which other cells are selected. Targets with fewer than 2 selected episodes, or too few to
/// leave a training set, are skipped.
pub fn fit_cells(
    probes: &Probes,
    config: &ReadoutConfig,
    select: impl Fn(&Cell) -> bool,
    mut visit: impl FnMut(&Cell, CellFit),
) {
    let n = probes.dims.agents;
    let steps = probes.dims.steps;
    let features = Feature::ALL.len();
    let mut ws = Workspace {
        classifier: Classifier::new(config.classifier),
        order: Vec::new(),
        train_x: Vec::new(),
        train_y: Vec::new(),
        test_x: Vec::new(),
        test_y: Vec::new(),
    };
    for j in 0..n {
        let (episodes, labels) = select_episodes(probes, j);
        let n_test = (config.test_fraction * episodes.len() as f64).ceil() as usize;
        if episodes.len() < 2 || n_test >= episodes.len() {
            continue;
        }
        for i in 0..n {
            for t in (0..steps).filter(|&t| config.fits_step(t, steps)) {
                for (fi, &feature) in Feature::ALL.iter().enumerate() {
                    let cell = Cell {
                        reader: i,
                        target: j,
                        t,
                        feature,
                    };
                    if !select(&cell) {
                        continue;
                    }
                    let fit_index = (((i * n + j) * steps + t) * features + fi) as u64;
                    let mut rng = stream(config.seed, Stream::Readout, fit_index);
                    let fit = fit_one(probes, &cell, &episodes, &labels, n_test, &mut ws, &mut rng);
                    visit(&cell, fit);
                }
            }
        }
    }
}

/// Runs every fit on `probes`.
pub fn readout(probes: &Probes, config: &ReadoutConfig) -> Readout {
    let start = Instant::now();
    let n = probes.dims.agents;
    let steps = probes.dims.steps;
    let features = Feature::ALL.len();
    let mut accuracy = vec![f64::NAN; n * n * steps * features * 2];
    let mut epochs = vec![0i64; n * n * steps * features];
    let mut selected_episodes = vec![0i64; n];
    let mut chance = vec![f64::NAN; n];
    for j in 0..n {
        let (episodes, labels) = select_episodes(probes, j);
        selected_episodes[j] = episodes.len() as i64;
        if !labels.is_empty() {
            let most = (0..probes.dims.landmarks)
                .map(|l| labels.iter().filter(|&&y| y == l).count())
                .max();
            chance[j] = most.unwrap_or(0) as f64 / labels.len() as f64;
        }
    }
    fit_cells(
        probes,
        config,
        |_| true,
        |c, fit| {
            let fi = Feature::ALL
                .iter()
                .position(|&f| f == c.feature)
                .expect("a feature");
            let cell = ((c.reader * n + c.target) * steps + c.t) * features + fi;
            accuracy[cell * 2 + Split::Train as usize] = fit.train;
            accuracy[cell * 2 + Split::Test as usize] = fit.test;
            epochs[cell] = fit.model.epochs as i64;
        },
    );
    Readout {
        agents: n,
        steps,
        accuracy,
        epochs,
        selected_episodes,
        chance,
        seconds: start.elapsed().as_secs_f64(),
    }
}

/// One fit: the cell's reader feature at its step → the labels of the selected episodes.
fn fit_one(
    probes: &Probes,
    cell: &Cell,
    episodes: &[usize],
    labels: &[usize],
    n_test: usize,
    ws: &mut Workspace,
    rng: &mut rng::ProjectRng,
) -> CellFit {
    let view = probes.feature(cell.feature, cell.reader);
    let dim = view.dim;
    let steps = probes.dims.steps;
    let t = cell.t;
    let row = |e: usize| &view.data[(e * steps + t) * dim..(e * steps + t + 1) * dim];
    // train_test_split(test_size=0.25, shuffle=True): a permutation, the first ⌈0.25 n⌉ are the test set
    ws.order.clear();
    ws.order.extend(0..episodes.len());
    shuffle(rng, &mut ws.order);
    let (test_idx, train_idx) = ws.order.split_at(n_test);
    let scaler = Standardiser::fit(train_idx.iter().map(|&k| row(episodes[k])), dim);
    ws.train_x.clear();
    ws.train_y.clear();
    for &k in train_idx {
        scaler.transform_into(row(episodes[k]), &mut ws.train_x);
        ws.train_y.push(labels[k]);
    }
    ws.test_x.clear();
    ws.test_y.clear();
    for &k in test_idx {
        scaler.transform_into(row(episodes[k]), &mut ws.test_x);
        ws.test_y.push(labels[k]);
    }
    let train = Samples {
        x: &ws.train_x,
        labels: &ws.train_y,
        dim,
    };
    let test = Samples {
        x: &ws.test_x,
        labels: &ws.test_y,
        dim,
    };
    let model = ws.classifier.fit(&train, rng);
    CellFit {
        train: model.accuracy(&train),
        test: model.accuracy(&test),
        scaler,
        model,
    }
}

impl CellFit {
    /// The predicted label of a raw feature row (d values, before standardisation).
    pub fn predict_row(&self, row: &[f32]) -> usize {
        let mut x = Vec::with_capacity(row.len());
        self.scaler.transform_into(row, &mut x);
        self.model.predict(&x)
    }

    /// The class directions in raw feature space: `u_k[d] = W[d, k] / σ_d`, one d-vector per output
    /// (K' of them: K for a softmax, 1 for the logistic unit of two classes). The logits change by
    /// `u_k · δ` when a raw row changes by δ.
    pub fn raw_directions(&self) -> Vec<Vec<f64>> {
        let d = self.scaler.scale.len();
        (0..self.model.bias.len())
            .map(|o| {
                self.model.weights[o * d..(o + 1) * d]
                    .iter()
                    .zip(&self.scaler.scale)
                    .map(|(w, s)| w / s)
                    .collect()
            })
            .collect()
    }
}

/// The single fit of [`readout`]'s grid for one cell, with its weights (the same selected episodes,
/// split and random stream, so its test accuracy is the grid's); None when the cell is not fitted
/// (too few selected episodes, or a step `config.step_stride` skips).
pub fn fit_readout(
    probes: &Probes,
    feature: Feature,
    reader: usize,
    target: usize,
    t: usize,
    config: &ReadoutConfig,
) -> Option<CellFit> {
    let wanted = Cell {
        reader,
        target,
        t,
        feature,
    };
    let mut out = None;
    fit_cells(probes, config, |c| *c == wanted, |_, fit| out = Some(fit));
    out
}

impl Readout {
    /// Accuracy of one fit.
    pub fn get(&self, reader: usize, target: usize, t: usize, f: Feature, split: Split) -> f64 {
        let fi = Feature::ALL
            .iter()
            .position(|&x| x == f)
            .expect("a feature");
        let cell = ((reader * self.agents + target) * self.steps + t) * Feature::ALL.len() + fi;
        self.accuracy[cell * 2 + split as usize]
    }

    /// Writes `readout.npz`.
    pub fn save(&self, path: &Path) -> Result<(), AnalysisError> {
        let [n, t, f] = [
            self.agents as u64,
            self.steps as u64,
            Feature::ALL.len() as u64,
        ];
        write_npz(
            path,
            &[
                NamedArray {
                    name: "accuracy",
                    shape: vec![n, n, t, f, 2],
                    data: ArrayData::F64(&self.accuracy),
                },
                NamedArray {
                    name: "epochs",
                    shape: vec![n, n, t, f],
                    data: ArrayData::I64(&self.epochs),
                },
                NamedArray {
                    name: "selected_episodes",
                    shape: vec![n],
                    data: ArrayData::I64(&self.selected_episodes),
                },
                NamedArray {
                    name: "chance",
                    shape: vec![n],
                    data: ArrayData::F64(&self.chance),
                },
            ],
        )?;
        Ok(())
    }

    /// Reads a `readout.npz`.
    pub fn load(path: &Path) -> Result<Self, AnalysisError> {
        let mut npz = NpzFile::open(path)?;
        let accuracy = npz.read_shaped::<f64>("accuracy", &[None, None, None, Some(4), Some(2)])?;
        let (n, t) = (accuracy.shape[0], accuracy.shape[2]);
        if accuracy.shape[1] != n {
            return Err(AnalysisError::BadProbes {
                path: path.to_owned(),
                problem: "accuracy is not reader × target".into(),
            });
        }
        let epochs = npz.read_shaped::<i64>("epochs", &[Some(n), Some(n), Some(t), Some(4)])?;
        let selected = npz.read_shaped::<i64>("selected_episodes", &[Some(n)])?;
        let chance = npz.read_shaped::<f64>("chance", &[Some(n)])?;
        Ok(Readout {
            agents: n as usize,
            steps: t as usize,
            accuracy: accuracy.data,
            epochs: epochs.data,
            selected_episodes: selected.data,
            chance: chance.data,
            seconds: 0.0,
        })
    }

    /// Test accuracy at the first and last step, per reader × target and feature, for a person.
    pub fn to_text(&self) -> String {
        let last = self.steps - 1;
        let mut s = format!(
            "Readout: test accuracy of target's final landmark from reader's features at t = 0 → t = {last}\n"
        );
        s.push_str("reader target  episodes chance ");
        for f in Feature::ALL {
            s.push_str(&format!("  {:>11}", f.name()));
        }
        s.push('\n');
        for i in 0..self.agents {
            for j in 0..self.agents {
                s.push_str(&format!(
                    "{:>6} {:>6}  {:>8} {:>6.2} ",
                    i + 1,
                    j + 1,
                    self.selected_episodes[j],
                    self.chance[j]
                ));
                for f in Feature::ALL {
                    let (a, b) = (
                        self.get(i, j, 0, f, Split::Test),
                        self.get(i, j, last, f, Split::Test),
                    );
                    s.push_str(&format!("  {a:.2} → {b:.2}"));
                }
                s.push('\n');
            }
        }
        s.push_str(&format!("({:.1} s)\n", self.seconds));
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::probes::ProbeDims;

    #[test]
    fn standardising_uses_the_population_std_and_leaves_constant_columns_unscaled() {
        let rows: [&[f32]; 4] = [
            &[1.0, 0.0, 5.0],
            &[2.0, 0.0, 5.0],
            &[3.0, 0.0, 5.0],
            &[4.0, 0.0, 5.0],
        ];
        let s = Standardiser::fit(rows.iter().copied(), 3);
        assert_eq!(s.mean, [2.5, 0.0, 5.0]);
        assert!(
            (s.scale[0] - 1.25f64.sqrt()).abs() < 1e-15,
            "population std, not n − 1"
        );
        assert_eq!(&s.scale[1..], &[1.0, 1.0]);
        let mut out = Vec::new();
        s.transform_into(&[4.0, 0.0, 7.0], &mut out);
        assert!((out[0] - 1.5 / 1.25f64.sqrt()).abs() < 1e-12);
        assert_eq!(&out[1..], &[0.0, 2.0], "a constant column is only centred");
    }

    /// Synthetic probes: 2 agents, `episodes` episodes, 2 steps, 3 landmarks. Agent 0's final landmark
    /// is written one-hot into everyone's h1 at step 1 (and nothing else carries it); agent 1 ends on a
    /// random landmark no feature knows, and covers two landmarks in every tenth episode.
    fn synthetic(episodes: usize) -> Probes {
        let dims = ProbeDims {
            agents: 2,
            episodes,
            steps: 2,
            obs_dim: 4,
            hidden: 6,
            landmarks: 3,
        };
        let mut rng = stream(11, Stream::Readout, 12345);
        let mut u = || rng::uniform_f64(&mut rng, -1.0, 1.0) as f32;
        let rows = dims.agents * dims.episodes * dims.steps;
        let mut p = Probes {
            dims,
            obs: (0..rows * 4).map(|_| u()).collect(),
            h1: (0..rows * 6).map(|_| u()).collect(),
            h2: (0..rows * 6).map(|_| u()).collect(),
            act: (0..rows * 5).map(|_| u()).collect(),
            final_cover: vec![0; episodes * 2 * 3],
            member: None,
        };
        for e in 0..episodes {
            let l0 = e % 3;
            let l1 = ((u() + 1.0) * 1.5).min(2.0) as usize;
            p.final_cover[(e * 2) * 3 + l0] = 1;
            p.final_cover[(e * 2 + 1) * 3 + l1] = 1;
            if e % 10 == 0 {
                p.final_cover[(e * 2 + 1) * 3 + (l1 + 1) % 3] = 1;
            }
            for reader in 0..2 {
                let row = (reader * episodes + e) * 2 + 1;
                for k in 0..3 {
                    p.h1[row * 6 + k] = if k == l0 { 1.0 } else { 0.0 };
                }
                p.h1[row * 6 + 5] = 0.0; // a constant column
            }
        }
        p
    }

    #[test]
    fn a_readable_target_is_read_almost_perfectly_and_a_random_one_at_chance() {
        // 2400 episodes: 1800 training samples, 9 Adam steps per epoch (sklearn's steps are ≤ 1e-3)
        let probes = synthetic(2400);
        let r = readout(&probes, &ReadoutConfig::default());
        assert_eq!(r.selected_episodes, [2400, 2160]);
        assert_eq!(r.accuracy.len(), 2 * 2 * 2 * 4 * 2);
        for reader in 0..2 {
            let own = r.get(reader, 0, 1, Feature::H1, Split::Test);
            assert!(own > 0.97, "reader {reader}: {own}");
            let noise = r.get(reader, 0, 0, Feature::H1, Split::Test);
            assert!((noise - 1.0 / 3.0).abs() < 0.06, "{noise}");
            let other = r.get(reader, 1, 1, Feature::H1, Split::Test);
            assert!((other - 1.0 / 3.0).abs() < 0.06, "{other}");
        }
        assert!(r.epochs.iter().all(|&e| (1..=200).contains(&e)));
        assert!(r.to_text().contains("h2"));
    }

    #[test]
    fn the_readout_is_reproducible_and_survives_an_npz_round_trip() {
        let probes = synthetic(120);
        let config = ReadoutConfig {
            seed: 3,
            ..ReadoutConfig::default()
        };
        let a = readout(&probes, &config);
        let b = readout(&probes, &config);
        assert_eq!(a.accuracy, b.accuracy);
        let c = readout(&probes, &ReadoutConfig { seed: 4, ..config });
        assert_ne!(a.accuracy, c.accuracy, "the seed matters");
        let dir = std::env::temp_dir().join(format!("intentions-readout-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        a.save(&dir.join("readout.npz")).unwrap();
        let back = Readout::load(&dir.join("readout.npz")).unwrap();
        assert_eq!((back.agents, back.steps), (2, 2));
        assert_eq!(back.epochs, a.epochs);
        assert!(
            back.accuracy
                .iter()
                .zip(&a.accuracy)
                .all(|(x, y)| x == y || (x.is_nan() && y.is_nan()))
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
