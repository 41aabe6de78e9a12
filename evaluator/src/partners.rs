//! Who sits in each env-agent slot when a run's agents meet other partners: the `--partners` list.
//!
//! A list is one spec per slot, comma-separated, in slot order:
//!
//! ```text
//! self        the run's own agent of that slot, seated as in the evaluation (trainer i; the shared
//!             actor; the ensemble member drawn for the episode)
//! sheldon:L   a Sheldon (`common::sheldon`) heading for landmark L, counted from 1 as in the tables
//! ```
//!
//! e.g. `self,sheldon:1,sheldon:3` for 3 agents. The empty list means `self` in every slot. Parsing
//! is two stages: [`PartnerSpec::parse_list`] checks the text alone (so the command line can refuse a
//! typo at once), [`check_for_run`] checks it against the run (one spec per agent, landmarks that
//! exist). New kinds of partner are a variant of [`PartnerSpec`] with its arm in [`PartnerSpec::parse`],
//! `Display` and [`PartnerSpec::kind`].

use std::fmt;

/// One slot's occupant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PartnerSpec {
    /// The run's own trained agent of that slot.
    Trained,
    /// A scripted agent that always heads for one landmark (0-based here, 1-based in the text).
    Sheldon {
        /// The target landmark, 0-based (`sheldon:1` is landmark 0).
        landmark: usize,
    },
}

/// Why a `--partners` list was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PartnerError {
    /// A spec that is neither `self` nor `sheldon:L` with L a non-negative decimal integer (an
    /// empty spec, another kind, a missing or non-numeric L).
    #[error("unknown partner {spec:?} (expected `self` or `sheldon:L` with L a landmark from 1)")]
    Unknown {
        /// The spec's text, trimmed.
        spec: String,
    },
    /// `sheldon:0`: landmarks in the text count from 1.
    #[error("{spec:?}: landmarks count from 1")]
    LandmarkZero {
        /// The spec's text, trimmed.
        spec: String,
    },
    /// A non-empty list whose length is not the run's agent count.
    #[error("{given} partner specs for a run of {agents} agents: give one per agent")]
    Count {
        /// Specs in the list.
        given: usize,
        /// The run's `n_agents`.
        agents: usize,
    },
    /// A Sheldon's landmark is not one of the run's.
    #[error("{spec}: this run has {landmarks} landmarks")]
    NoSuchLandmark {
        /// The Sheldon at fault (displayed 1-based, as written).
        spec: PartnerSpec,
        /// The run's `n_landmarks`.
        landmarks: usize,
    },
    /// Every slot is a Sheldon: the view would have no trained agent to read out.
    #[error("no trained agent left: at least one slot must be `self`")]
    NoTrained,
}

impl PartnerSpec {
    /// One spec: `self` or `sheldon:L`.
    pub fn parse(text: &str) -> Result<Self, PartnerError> {
        let spec = text.trim();
        let unknown = || PartnerError::Unknown {
            spec: spec.to_owned(),
        };
        if spec == "self" {
            return Ok(Self::Trained);
        }
        let (kind, arg) = spec.split_once(':').ok_or_else(unknown)?;
        match kind {
            "sheldon" => {
                let l: usize = arg.parse().map_err(|_| unknown())?;
                if l == 0 {
                    return Err(PartnerError::LandmarkZero {
                        spec: spec.to_owned(),
                    });
                }
                Ok(Self::Sheldon { landmark: l - 1 })
            }
            _ => Err(unknown()),
        }
    }

    /// A comma list of specs; the empty text is the empty list (every slot `self`).
    pub fn parse_list(text: &str) -> Result<Vec<Self>, PartnerError> {
        if text.trim().is_empty() {
            return Ok(Vec::new());
        }
        text.split(',').map(Self::parse).collect()
    }

    /// The kind's name: `self`, `sheldon`.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Trained => "self",
            Self::Sheldon { .. } => "sheldon",
        }
    }

    /// Whether the slot is one of the run's own agents (with hidden layers to read out).
    pub fn is_trained(&self) -> bool {
        matches!(self, Self::Trained)
    }
}

impl fmt::Display for PartnerSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Trained => write!(f, "self"),
            Self::Sheldon { landmark } => write!(f, "sheldon:{}", landmark + 1),
        }
    }
}

/// The list as it applies to a run of `agents` agents and `landmarks` landmarks: the empty list
/// becomes `self` everywhere; otherwise one spec per agent, landmarks in range, at least one `self`.
pub fn check_for_run(
    specs: &[PartnerSpec],
    agents: usize,
    landmarks: usize,
) -> Result<Vec<PartnerSpec>, PartnerError> {
    if specs.is_empty() {
        return Ok(vec![PartnerSpec::Trained; agents]);
    }
    if specs.len() != agents {
        return Err(PartnerError::Count {
            given: specs.len(),
            agents,
        });
    }
    for &spec in specs {
        if let PartnerSpec::Sheldon { landmark } = spec
            && landmark >= landmarks
        {
            return Err(PartnerError::NoSuchLandmark { spec, landmarks });
        }
    }
    if !specs.iter().any(PartnerSpec::is_trained) {
        return Err(PartnerError::NoTrained);
    }
    Ok(specs.to_vec())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_list_of_self_and_sheldons_parses_slot_by_slot_and_prints_back() {
        let specs = PartnerSpec::parse_list("self, sheldon:1,sheldon:3").unwrap();
        assert_eq!(
            specs,
            [
                PartnerSpec::Trained,
                PartnerSpec::Sheldon { landmark: 0 },
                PartnerSpec::Sheldon { landmark: 2 }
            ]
        );
        let text: Vec<String> = specs.iter().map(ToString::to_string).collect();
        assert_eq!(text.join(","), "self,sheldon:1,sheldon:3");
        assert_eq!(PartnerSpec::parse_list("").unwrap(), []);
    }

    #[test]
    fn malformed_specs_are_refused_with_the_offending_text() {
        for bad in [
            "selff",
            "sheldon",
            "sheldon:",
            "sheldon:x",
            "sheldon:-1",
            "random:1",
            "",
        ] {
            let err = PartnerSpec::parse_list(&format!("self,{bad}")).unwrap_err();
            assert!(
                matches!(&err, PartnerError::Unknown { spec } if spec == bad),
                "{bad}: {err}"
            );
        }
        assert!(matches!(
            PartnerSpec::parse("sheldon:0"),
            Err(PartnerError::LandmarkZero { .. })
        ));
    }

    #[test]
    fn a_list_must_fit_the_run() {
        let trained = PartnerSpec::Trained;
        let sheldon = |l| PartnerSpec::Sheldon { landmark: l };
        assert_eq!(check_for_run(&[], 3, 3).unwrap(), [trained; 3]);
        assert_eq!(
            check_for_run(&[trained, sheldon(0)], 3, 3),
            Err(PartnerError::Count {
                given: 2,
                agents: 3
            })
        );
        let err = check_for_run(&[trained, sheldon(3), sheldon(0)], 3, 3).unwrap_err();
        assert_eq!(err.to_string(), "sheldon:4: this run has 3 landmarks");
        assert_eq!(
            check_for_run(&[sheldon(0), sheldon(1), sheldon(2)], 3, 3),
            Err(PartnerError::NoTrained)
        );
        assert!(check_for_run(&[sheldon(2), trained, sheldon(2)], 3, 3).is_ok());
    }
}
