//! The edit of an intervention, shared by `intentions evaluate --intervene` ([`crate::intervention_experiment`]) and
//! `intentions view --intervene` ([`crate::view`]): the per-step h1 readouts with their subspaces, and
//! what one edit does to one h1 (docs/intervention.md; the math is `analysis::intervention_subspace`).
//!
//! ```text
//! readouts  per (reader i, target j ≠ i, step s): the readout of j's final landmark from i's h1
//!           (the fit of readout.npz's cell) and its subspace S with the class means m_L
//! edit      at a step s ≥ t₀, on slot i only: h1 ← h1 + α · Q Qᵀ (m_L − h1), Q, m_L of step s's readout
//! control   at the same steps: h1 ← h1 + α · ‖Q Qᵀ (m_L − h1)‖ · r, r a uniformly random unit direction
//! ```
//!
//! A step whose readout was not fitted or has no class mean for L is left unedited; the evaluation
//! measures only the episodes where every edited step has one ([`H1Readouts::usable`]).

pub use analysis::intervention_subspace::nearest_landmarks;
use analysis::intervention_subspace::{ReadoutSubspace, norm, random_direction};
use analysis::probes::{Feature, Probes};
use analysis::readout::{CellFit, ReadoutConfig, fit_cells};
use rng::ProjectRng;

/// The fitted readout of one (reader, target, step) with its subspace.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReadout {
    /// The readout's fit (scaler, classifier, accuracies).
    pub fit: CellFit,
    /// Its subspace of h1 and the class means of its training states.
    pub subspace: ReadoutSubspace,
}

/// The h1 readouts of every (reader, target, step) that was asked for and could be fitted.
#[derive(Debug, Clone, PartialEq)]
pub struct H1Readouts {
    agents: usize,
    steps: usize,
    cells: Vec<Option<StepReadout>>,
}

impl H1Readouts {
    /// Fits the h1 cells `(reader, target, step)` that `wanted` keeps on `probes` (never i = j), with
    /// the readout grid's fits (`fit_cells`: the same selected episodes, split and random stream as
    /// `readout.npz`'s cell), and their subspaces and class means on the same probes.
    pub fn fit(
        probes: &Probes,
        config: &ReadoutConfig,
        wanted: impl Fn(usize, usize, usize) -> bool,
    ) -> Self {
        let (n, steps) = (probes.dims.agents, probes.dims.steps);
        let mut cells: Vec<Option<StepReadout>> = (0..n * n * steps).map(|_| None).collect();
        fit_cells(
            probes,
            config,
            |c| c.feature == Feature::H1 && c.reader != c.target && wanted(c.reader, c.target, c.t),
            |c, fit| {
                let subspace =
                    ReadoutSubspace::new(&fit, probes, Feature::H1, c.reader, c.target, c.t);
                cells[(c.reader * n + c.target) * steps + c.t] =
                    Some(StepReadout { fit, subspace });
            },
        );
        Self {
            agents: n,
            steps,
            cells,
        }
    }

    /// The readout of `target`'s final landmark from `reader`'s h1 at step `s`, if fitted.
    pub fn get(&self, reader: usize, target: usize, s: usize) -> Option<&StepReadout> {
        if reader >= self.agents || target >= self.agents || s >= self.steps {
            return None;
        }
        self.cells[(reader * self.agents + target) * self.steps + s].as_ref()
    }

    /// The readout of step `s` can move `reader`'s h1 toward `landmark` (fitted, with a class mean).
    pub fn can_edit(&self, reader: usize, target: usize, s: usize, landmark: usize) -> bool {
        self.get(reader, target, s).is_some_and(|r| {
            r.subspace
                .class_means
                .get(landmark)
                .is_some_and(Option::is_some)
        })
    }

    /// Every step from `onset` to the end can be edited toward `landmark` (the evaluation measures
    /// only such episodes).
    pub fn usable(&self, reader: usize, target: usize, onset: usize, landmark: usize) -> bool {
        onset < self.steps
            && (onset..self.steps).all(|s| self.can_edit(reader, target, s, landmark))
    }
}

/// One intervention: from step `onset` on, `reader`'s h1 is told that `target` goes to `landmark`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edit {
    /// Reader i, whose h1 is edited (0-based slot).
    pub reader: usize,
    /// Target j, whose readout's subspace is moved.
    pub target: usize,
    /// First edited step t₀.
    pub onset: usize,
    /// L, the landmark whose class mean the subspace is moved to.
    pub landmark: usize,
    /// α, the edit's scale.
    pub scale: f64,
}

/// What one edit did to one h1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Applied {
    /// ‖h1‖ before the edit.
    pub h1_norm: f64,
    /// ‖α δ‖, the size of the change.
    pub norm: f64,
    /// The step's readout reads `landmark` from the edited h1.
    pub reads_as_intended: bool,
}

impl Edit {
    /// The edited step's readout when the edit is on at (`step`, `slot`): the reader's slot, a step
    /// from the onset on, and a readout with a class mean for the landmark.
    fn readout<'r>(
        &self,
        readouts: &'r H1Readouts,
        step: usize,
        slot: usize,
    ) -> Option<&'r StepReadout> {
        if slot != self.reader || step < self.onset {
            return None;
        }
        readouts
            .get(self.reader, self.target, step)
            .filter(|_| readouts.can_edit(self.reader, self.target, step, self.landmark))
    }

    /// h1 ← h1 + α Q Qᵀ (m_L − h1) at (`step`, `slot`) when the edit is on there; None (h1 untouched)
    /// otherwise.
    pub fn apply(
        &self,
        readouts: &H1Readouts,
        step: usize,
        slot: usize,
        h1: &mut [f32],
    ) -> Option<Applied> {
        let r = self.readout(readouts, step, slot)?;
        let delta = r.subspace.toward(h1, self.landmark)?;
        let h1_norm = norm(&h1.iter().map(|&x| f64::from(x)).collect::<Vec<_>>());
        for (x, d) in h1.iter_mut().zip(&delta) {
            *x += (self.scale * d) as f32;
        }
        Some(Applied {
            h1_norm,
            norm: self.scale * norm(&delta),
            reads_as_intended: r.fit.predict_row(h1) == self.landmark,
        })
    }

    /// The control: h1 ← h1 + α ‖δ‖ r with r a uniformly random unit direction from `rng`, at the
    /// steps where [`Self::apply`] would edit; the change's norm, or None (h1 untouched).
    pub fn apply_control(
        &self,
        readouts: &H1Readouts,
        step: usize,
        slot: usize,
        h1: &mut [f32],
        rng: &mut ProjectRng,
    ) -> Option<f64> {
        let r = self.readout(readouts, step, slot)?;
        let length = self.scale * norm(&r.subspace.toward(h1, self.landmark)?);
        let delta = random_direction(h1.len(), length, rng);
        for (x, d) in h1.iter_mut().zip(&delta) {
            *x += *d as f32;
        }
        Some(length)
    }
}

/// `intentions view --intervene READER:TARGET:ONSET[:SCALE]`: which edit to show (agents counted from
/// 1 in the text, as the page shows them; 0-based here). The landmark is the one the reader ends
/// nearest to in each original episode, as in the evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EditSpec {
    /// Reader i, whose h1 is edited (0-based slot).
    pub reader: usize,
    /// Target j ≠ i, whose readout's subspace is moved.
    pub target: usize,
    /// First edited step t₀ (0..T).
    pub onset: usize,
    /// α > 0 (1 when not given).
    pub scale: f64,
    /// Show the equal-norm random control instead of the edit.
    pub control: bool,
}

/// Why an `--intervene` spec was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EditSpecError {
    /// Not `READER:TARGET:ONSET[:SCALE]` with whole numbers and a number.
    #[error(
        "{text:?}: expected READER:TARGET:ONSET[:SCALE], agents counted from 1, a step and a positive scale (e.g. 1:2:5 or 1:2:0:4)"
    )]
    Format {
        /// The text given.
        text: String,
    },
    /// An agent numbered 0.
    #[error("{text:?}: agents count from 1")]
    AgentZero {
        /// The text given.
        text: String,
    },
    /// The reader is its own target (the readout has no such cell).
    #[error("reader and target are both agent {agent}: the reader's own landmark is not edited")]
    SameAgent {
        /// The agent (1-based).
        agent: usize,
    },
    /// A scale that is not a positive finite number.
    #[error("scale {scale}: must be positive")]
    Scale {
        /// The scale given.
        scale: f64,
    },
    /// An agent the run does not have.
    #[error("agent {agent}: this run has {agents} agents")]
    NoSuchAgent {
        /// The agent (1-based).
        agent: usize,
        /// Agents of the run.
        agents: usize,
    },
    /// The reader's slot is a partner, not the run's own agent of the slot: no h1 of the run to edit.
    #[error(
        "agent {agent} is `{partner}` (--partners), which is no reader: the reader's slot must be `self`"
    )]
    ScriptedReader {
        /// The agent (1-based).
        agent: usize,
        /// Its partner spec.
        partner: String,
    },
    /// An onset at or after the last step.
    #[error("onset {onset}: the episodes have {steps} steps (0..{last})")]
    Onset {
        /// The onset given.
        onset: usize,
        /// Steps per episode.
        steps: usize,
        /// The last step.
        last: usize,
    },
}

impl EditSpec {
    /// Parses `READER:TARGET:ONSET[:SCALE]` (the text alone; [`Self::check_for_run`] checks the run).
    pub fn parse(text: &str) -> Result<Self, EditSpecError> {
        let format = || EditSpecError::Format {
            text: text.to_owned(),
        };
        let parts: Vec<&str> = text.trim().split(':').map(str::trim).collect();
        if !(3..=4).contains(&parts.len()) {
            return Err(format());
        }
        let whole = |p: &str| p.parse::<usize>().map_err(|_| format());
        let (reader, target, onset) = (whole(parts[0])?, whole(parts[1])?, whole(parts[2])?);
        let scale = match parts.get(3) {
            Some(p) => p.parse::<f64>().map_err(|_| format())?,
            None => 1.0,
        };
        if reader == 0 || target == 0 {
            return Err(EditSpecError::AgentZero {
                text: text.to_owned(),
            });
        }
        if reader == target {
            return Err(EditSpecError::SameAgent { agent: reader });
        }
        if !(scale.is_finite() && scale > 0.0) {
            return Err(EditSpecError::Scale { scale });
        }
        Ok(Self {
            reader: reader - 1,
            target: target - 1,
            onset,
            scale,
            control: false,
        })
    }

    /// Checks the spec against a run whose slots are `seats` (`crate::view::seat_labels`) and `steps`
    /// steps per episode: agents that exist, a reader that is one of the run's own agents in its own
    /// slot (`SeatInfo::reader`), an onset before the last step.
    pub fn check_for_run(
        &self,
        seats: &[analysis::viewer::SeatInfo],
        steps: usize,
    ) -> Result<(), EditSpecError> {
        let agents = seats.len();
        for agent in [self.reader, self.target] {
            if agent >= agents {
                return Err(EditSpecError::NoSuchAgent {
                    agent: agent + 1,
                    agents,
                });
            }
        }
        if !seats[self.reader].reader {
            return Err(EditSpecError::ScriptedReader {
                agent: self.reader + 1,
                partner: seats[self.reader].spec.clone(),
            });
        }
        if self.onset >= steps {
            return Err(EditSpecError::Onset {
                onset: self.onset,
                steps,
                last: steps.saturating_sub(1),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use analysis::readout::fit_readout;
    use common::testing::{actor_shape, glorot_actors};
    use rng::{Stream, stream};

    fn probes() -> Probes {
        let actors = glorot_actors(3, actor_shape(16), &mut stream(5, Stream::Init, 0));
        crate::probe_recording::vanilla_probes(&actors, 200, 7)
    }

    #[test]
    fn the_readouts_are_the_single_fits_and_the_edit_is_off_outside_its_slot_and_steps() {
        let probes = probes();
        let config = ReadoutConfig {
            seed: 7,
            ..ReadoutConfig::default()
        };
        let readouts = H1Readouts::fit(&probes, &config, |i, j, s| (i, j) == (0, 1) && s >= 20);
        assert!(readouts.get(0, 1, 19).is_none() && readouts.get(1, 0, 22).is_none());
        let fitted = readouts.get(0, 1, 22).expect("a fitted cell");
        let single = fit_readout(&probes, Feature::H1, 0, 1, 22, &config).unwrap();
        assert_eq!(fitted.fit, single);
        let landmark = (0..3)
            .find(|&l| readouts.can_edit(0, 1, 22, l))
            .expect("a class mean");
        let edit = Edit {
            reader: 0,
            target: 1,
            onset: 21,
            landmark,
            scale: 1.0,
        };
        let h = probes.feature(Feature::H1, 0).data[(22) * 16..23 * 16].to_vec();
        for (step, slot) in [(22, 1), (20, 0)] {
            let mut h1 = h.clone();
            assert!(edit.apply(&readouts, step, slot, &mut h1).is_none());
            assert_eq!(h1, h);
        }
        let mut h1 = h.clone();
        let applied = edit.apply(&readouts, 22, 0, &mut h1).expect("on");
        assert!(applied.reads_as_intended, "{applied:?}");
        let changed: Vec<f64> = h1.iter().zip(&h).map(|(a, b)| f64::from(a - b)).collect();
        assert!((norm(&changed) - applied.norm).abs() < 1e-4);
        let mut c = h.clone();
        let length = edit
            .apply_control(
                &readouts,
                22,
                0,
                &mut c,
                &mut stream(1, Stream::Intervention, 1),
            )
            .unwrap();
        assert!(
            (length - applied.norm).abs() < 1e-12,
            "an equal-norm control"
        );
    }

    #[test]
    fn an_intervene_spec_parses_with_agents_from_1_and_scale_1_by_default() {
        let spec = EditSpec::parse("1:3:5").unwrap();
        assert_eq!((spec.reader, spec.target, spec.onset), (0, 2, 5));
        assert_eq!(spec.scale, 1.0);
        assert_eq!(EditSpec::parse(" 2:1:0:4.5 ").unwrap().scale, 4.5);
        for bad in [
            "",
            "1:2",
            "1:2:3:4:5",
            "a:2:3",
            "1:2:-1",
            "1:2:3:x",
            "1,2,3",
        ] {
            assert!(
                matches!(EditSpec::parse(bad), Err(EditSpecError::Format { .. })),
                "{bad:?}"
            );
        }
        assert!(matches!(
            EditSpec::parse("0:2:3"),
            Err(EditSpecError::AgentZero { .. })
        ));
        assert_eq!(
            EditSpec::parse("2:2:3"),
            Err(EditSpecError::SameAgent { agent: 2 })
        );
        for bad in ["1:2:3:0", "1:2:3:-1", "1:2:3:inf", "1:2:3:NaN"] {
            assert!(
                matches!(EditSpec::parse(bad), Err(EditSpecError::Scale { .. })),
                "{bad:?}"
            );
        }
    }

    #[test]
    fn an_intervene_spec_must_fit_the_run() {
        use analysis::viewer::SeatInfo;
        let seat = |spec: &str, reader| SeatInfo {
            kind: if reader { "self" } else { "sheldon" }.into(),
            spec: spec.into(),
            label: String::new(),
            reader,
            target: None,
        };
        let partners = [
            seat("self", true),
            seat("sheldon:0", false),
            seat("self", true),
        ];
        assert!(
            EditSpec::parse("1:2:24")
                .unwrap()
                .check_for_run(&partners, 25)
                .is_ok()
        );
        let err = |text: &str| {
            EditSpec::parse(text)
                .unwrap()
                .check_for_run(&partners, 25)
                .unwrap_err()
                .to_string()
        };
        assert_eq!(err("1:4:0"), "agent 4: this run has 3 agents");
        assert!(err("2:1:0").contains("`sheldon:0`"), "{}", err("2:1:0"));
        assert_eq!(
            err("1:3:25"),
            "onset 25: the episodes have 25 steps (0..24)"
        );
    }
}
