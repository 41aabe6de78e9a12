//! The text form of a partner, as `intentions evaluate --partners` and the viewer take it.
//!
//! ```text
//! SPEC       = PARTNER ("," PARTNER)*           one partner per slot, slot 0 first
//! PARTNER    = "self"                           the evaluated run's own agent of this slot
//!            | RUN [":" AGENT]                  agent AGENT of a run directory or checkpoint file
//!                                               (default: the agent of this slot)
//!            | "noisy:" RUN ":" AGENT ":" TAU   that agent with Gumbel-softmax actions at temperature TAU
//!            | "sheldon:" LANDMARK              a Sheldon heading for landmark LANDMARK
//!            | "nearest"                        a scripted agent heading for its nearest landmark
//!            | "random"                         uniform random actions on the simplex
//! RUN        = "self" | a path                  ("self": the evaluated run)
//! AGENT      = INDEX ["." MEMBER]               MEMBER: a fixed ensemble member (else one per episode)
//! ```
//!
//! Indices count from 0, as in the JSON (the text tables print them from 1). A RUN is split off at its
//! last `:`, so a path that contains `:` needs its agent written out (`a:b:0`); a run directory named
//! like a keyword is written as a path (`./random`). Parsing is pure: [`PartnerSpec::parse`] checks the
//! syntax, and [`super::resolve`] loads the checkpoints and checks indices against the runs.

use std::fmt;
use std::path::PathBuf;

/// Which run a trained partner comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RunRef {
    /// The run being evaluated (`self`).
    Own,
    /// A run directory (its newest checkpoint) or a checkpoint file.
    Path(PathBuf),
}

/// An agent of a run: its index and, for the ensemble, optionally one fixed member.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AgentRef {
    /// Agent i of the run (0-based): the network that acts in slot i in the run's evaluation.
    pub agent: usize,
    /// `Some(k)`: always member k; `None`: a member drawn every episode, as the evaluation does.
    pub member: Option<usize>,
}

/// One partner, parsed but not loaded.
#[derive(Debug, Clone, PartialEq)]
pub enum PartnerSpec {
    /// A trained agent acting deterministically (softmax of its logits), as in the evaluation.
    Trained {
        /// The run the agent comes from.
        run: RunRef,
        /// `None`: the agent of the slot the partner sits in.
        agent: Option<AgentRef>,
    },
    /// A trained agent acting with `softmax((logits + g) / tau)`, g ~ Gumbel.
    Noisy {
        /// The run the agent comes from.
        run: RunRef,
        /// The agent (always written out: `noisy:RUN:AGENT:TAU`).
        agent: AgentRef,
        /// The temperature τ, positive and finite (1: the training's exploration noise).
        tau: f32,
    },
    /// A Sheldon with a fixed target landmark.
    Sheldon {
        /// The target landmark, 0-based.
        landmark: usize,
    },
    /// Heads for the landmark nearest to it, re-chosen every step.
    Nearest,
    /// A uniform random point of the action simplex every step.
    Random,
}

/// Why a partner's text is not a partner. Every variant names the whole partner and the part that is
/// wrong.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SpecError {
    /// A partner is blank: an empty or whitespace-only text, or nothing between two commas (or
    /// before the first, after the last) of a list.
    #[error("partner {index} of `{list}` is empty")]
    Empty {
        /// The whole list as given (for a single partner, its trimmed text).
        list: String,
        /// The blank partner's position in the list, 0-based (0 for a single partner).
        index: usize,
    },
    /// The RUN before an agent's `:` is empty, as in `:1` or `noisy::0:1`.
    #[error("partner `{spec}`: the run is missing")]
    MissingRun {
        /// The partner's text, trimmed.
        spec: String,
    },
    /// The AGENT after the RUN's last `:` is not `INDEX` or `INDEX.MEMBER` in decimal digits (a
    /// sign, a letter, an empty part or a second `.` all land here).
    #[error("partner `{spec}`: agent `{part}` is not an index (0, 1, …) or index.member (0.2)")]
    BadAgent {
        /// The partner's text, trimmed.
        spec: String,
        /// The agent part as written.
        part: String,
    },
    /// The L of `sheldon:L` is not a landmark index in decimal digits.
    #[error("partner `{spec}`: landmark `{part}` is not an index (0, 1, …)")]
    BadLandmark {
        /// The partner's text, trimmed.
        spec: String,
        /// The landmark part as written.
        part: String,
    },
    /// The TAU of `noisy:RUN:AGENT:TAU` does not parse as an `f32`, or is zero, negative, infinite
    /// or NaN.
    #[error("partner `{spec}`: tau `{part}` is not a positive finite number")]
    BadTau {
        /// The partner's text, trimmed.
        spec: String,
        /// The tau part as written.
        part: String,
    },
    /// A `noisy:` partner with fewer than three `:`-separated parts after the keyword.
    #[error(
        "partner `{spec}`: a noisy partner is noisy:RUN:AGENT:TAU, e.g. noisy:runs/vanilla-1:0:0.5"
    )]
    NoisyShape {
        /// The partner's text, trimmed.
        spec: String,
    },
    /// `random:…` or `nearest:…`: a keyword that takes no argument was given one.
    #[error("partner `{spec}`: `{part}` takes no argument")]
    NoArgument {
        /// The partner's text, trimmed.
        spec: String,
        /// The keyword (`random` or `nearest`).
        part: String,
    },
}

impl PartnerSpec {
    /// Parses one partner (no list; see [`parse_list`]).
    pub fn parse(text: &str) -> Result<Self, SpecError> {
        let spec = text.trim();
        let owned = || spec.to_string();
        match spec {
            "" => {
                return Err(SpecError::Empty {
                    list: owned(),
                    index: 0,
                });
            }
            "random" => return Ok(Self::Random),
            "nearest" => return Ok(Self::Nearest),
            "self" => {
                return Ok(Self::Trained {
                    run: RunRef::Own,
                    agent: None,
                });
            }
            _ => {}
        }
        for keyword in ["random", "nearest"] {
            if spec.starts_with(&format!("{keyword}:")) {
                return Err(SpecError::NoArgument {
                    spec: owned(),
                    part: keyword.into(),
                });
            }
        }
        if let Some(part) = spec.strip_prefix("sheldon:") {
            let landmark = index(part).ok_or_else(|| SpecError::BadLandmark {
                spec: owned(),
                part: part.into(),
            })?;
            return Ok(Self::Sheldon { landmark });
        }
        if let Some(rest) = spec.strip_prefix("noisy:") {
            let shape = || SpecError::NoisyShape { spec: owned() };
            let (rest, tau_part) = rest.rsplit_once(':').ok_or_else(shape)?;
            let (run_part, agent_part) = rest.rsplit_once(':').ok_or_else(shape)?;
            let run = run_ref(run_part).ok_or_else(|| SpecError::MissingRun { spec: owned() })?;
            let agent = agent_ref(agent_part).ok_or_else(|| SpecError::BadAgent {
                spec: owned(),
                part: agent_part.into(),
            })?;
            let tau = tau_part
                .parse::<f32>()
                .ok()
                .filter(|t| t.is_finite() && *t > 0.0)
                .ok_or_else(|| SpecError::BadTau {
                    spec: owned(),
                    part: tau_part.into(),
                })?;
            return Ok(Self::Noisy { run, agent, tau });
        }
        match spec.rsplit_once(':') {
            Some((run_part, agent_part)) => {
                let run =
                    run_ref(run_part).ok_or_else(|| SpecError::MissingRun { spec: owned() })?;
                let agent = agent_ref(agent_part).ok_or_else(|| SpecError::BadAgent {
                    spec: owned(),
                    part: agent_part.into(),
                })?;
                Ok(Self::Trained {
                    run,
                    agent: Some(agent),
                })
            }
            None => Ok(Self::Trained {
                run: RunRef::Path(PathBuf::from(spec)),
                agent: None,
            }),
        }
    }
}

/// Parses a comma-separated list, one partner per slot.
pub fn parse_list(list: &str) -> Result<Vec<PartnerSpec>, SpecError> {
    list.split(',')
        .enumerate()
        .map(|(index, part)| {
            if part.trim().is_empty() {
                return Err(SpecError::Empty {
                    list: list.to_string(),
                    index,
                });
            }
            PartnerSpec::parse(part)
        })
        .collect()
}

fn index(part: &str) -> Option<usize> {
    if part.is_empty() || !part.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    part.parse().ok()
}

fn agent_ref(part: &str) -> Option<AgentRef> {
    match part.split_once('.') {
        Some((agent, member)) => Some(AgentRef {
            agent: index(agent)?,
            member: Some(index(member)?),
        }),
        None => Some(AgentRef {
            agent: index(part)?,
            member: None,
        }),
    }
}

fn run_ref(part: &str) -> Option<RunRef> {
    match part {
        "" => None,
        "self" => Some(RunRef::Own),
        path => Some(RunRef::Path(PathBuf::from(path))),
    }
}

impl fmt::Display for RunRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Own => f.write_str("self"),
            Self::Path(p) => write!(f, "{}", p.display()),
        }
    }
}

impl fmt::Display for AgentRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.member {
            Some(k) => write!(f, "{}.{k}", self.agent),
            None => write!(f, "{}", self.agent),
        }
    }
}

/// The canonical text of a partner: [`PartnerSpec::parse`] reads it back to the same value.
impl fmt::Display for PartnerSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Trained {
                run: RunRef::Own,
                agent: None,
            } => f.write_str("self"),
            Self::Trained { run, agent: None } => write!(f, "{run}"),
            Self::Trained {
                run,
                agent: Some(a),
            } => write!(f, "{run}:{a}"),
            Self::Noisy { run, agent, tau } => write!(f, "noisy:{run}:{agent}:{tau}"),
            Self::Sheldon { landmark } => write!(f, "sheldon:{landmark}"),
            Self::Nearest => f.write_str("nearest"),
            Self::Random => f.write_str("random"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path(p: &str) -> RunRef {
        RunRef::Path(PathBuf::from(p))
    }

    fn agent(agent: usize, member: Option<usize>) -> AgentRef {
        AgentRef { agent, member }
    }

    #[test]
    fn every_kind_of_partner_parses_to_its_value() {
        let cases = [
            (
                "self",
                PartnerSpec::Trained {
                    run: RunRef::Own,
                    agent: None,
                },
            ),
            (
                "self:2",
                PartnerSpec::Trained {
                    run: RunRef::Own,
                    agent: Some(agent(2, None)),
                },
            ),
            (
                "runs/vanilla-1",
                PartnerSpec::Trained {
                    run: path("runs/vanilla-1"),
                    agent: None,
                },
            ),
            (
                "runs/ensemble-2:1.2",
                PartnerSpec::Trained {
                    run: path("runs/ensemble-2"),
                    agent: Some(agent(1, Some(2))),
                },
            ),
            (
                "runs/x/checkpoints/ckpt-000001000.bin:0",
                PartnerSpec::Trained {
                    run: path("runs/x/checkpoints/ckpt-000001000.bin"),
                    agent: Some(agent(0, None)),
                },
            ),
            (
                "noisy:runs/a:1:0.5",
                PartnerSpec::Noisy {
                    run: path("runs/a"),
                    agent: agent(1, None),
                    tau: 0.5,
                },
            ),
            (
                "noisy:self:0.1:2",
                PartnerSpec::Noisy {
                    run: RunRef::Own,
                    agent: agent(0, Some(1)),
                    tau: 2.0,
                },
            ),
            ("sheldon:2", PartnerSpec::Sheldon { landmark: 2 }),
            (" nearest ", PartnerSpec::Nearest),
            ("random", PartnerSpec::Random),
            (
                "./random",
                PartnerSpec::Trained {
                    run: path("./random"),
                    agent: None,
                },
            ),
        ];
        for (text, expected) in cases {
            assert_eq!(PartnerSpec::parse(text), Ok(expected.clone()), "{text}");
            let again = PartnerSpec::parse(&expected.to_string());
            assert_eq!(again, Ok(expected), "the display of {text} reads back");
        }
    }

    #[test]
    fn a_list_has_one_partner_per_slot_in_order() {
        let list = parse_list("self,sheldon:0,noisy:self:2:1").unwrap();
        assert_eq!(list.len(), 3);
        assert_eq!(list[1], PartnerSpec::Sheldon { landmark: 0 });
        assert!(matches!(list[2], PartnerSpec::Noisy { tau, .. } if tau == 1.0));
    }

    #[test]
    fn an_empty_partner_names_its_position_in_the_list() {
        let e = parse_list("self,,random").unwrap_err();
        assert_eq!(
            e,
            SpecError::Empty {
                list: "self,,random".into(),
                index: 1
            }
        );
        assert!(e.to_string().contains("partner 1 of `self,,random`"), "{e}");
        assert!(matches!(
            PartnerSpec::parse("  "),
            Err(SpecError::Empty { .. })
        ));
    }

    #[test]
    fn a_bad_agent_is_named() {
        for (text, part) in [
            ("runs/a:x", "x"),
            ("runs/a:-1", "-1"),
            ("runs/a:", ""),
            ("runs/a:1.", "1."),
            ("runs/a:1.2.3", "1.2.3"),
            ("noisy:runs/a:one:0.5", "one"),
        ] {
            let e = PartnerSpec::parse(text).unwrap_err();
            assert_eq!(
                e,
                SpecError::BadAgent {
                    spec: text.into(),
                    part: part.into()
                },
                "{text}"
            );
            assert!(e.to_string().contains(&format!("agent `{part}`")), "{e}");
        }
    }

    #[test]
    fn a_bad_landmark_is_named() {
        for (text, part) in [("sheldon:", ""), ("sheldon:L1", "L1"), ("sheldon:-2", "-2")] {
            let e = PartnerSpec::parse(text).unwrap_err();
            assert_eq!(
                e,
                SpecError::BadLandmark {
                    spec: text.into(),
                    part: part.into()
                }
            );
            assert!(e.to_string().contains(&format!("landmark `{part}`")), "{e}");
        }
    }

    #[test]
    fn a_tau_that_is_not_positive_and_finite_is_named() {
        for tau in ["0", "-0.5", "abc", "inf", "NaN", ""] {
            let text = format!("noisy:runs/a:0:{tau}");
            let e = PartnerSpec::parse(&text).unwrap_err();
            assert_eq!(
                e,
                SpecError::BadTau {
                    spec: text.clone(),
                    part: tau.into()
                }
            );
            assert!(e.to_string().contains(&format!("tau `{tau}`")), "{e}");
        }
    }

    #[test]
    fn a_noisy_partner_needs_run_agent_and_tau() {
        for text in ["noisy:runs/a", "noisy:0.5", "noisy:"] {
            let e = PartnerSpec::parse(text).unwrap_err();
            assert_eq!(e, SpecError::NoisyShape { spec: text.into() }, "{text}");
            assert!(e.to_string().contains("noisy:RUN:AGENT:TAU"));
        }
        assert_eq!(
            PartnerSpec::parse("noisy::0:1"),
            Err(SpecError::MissingRun {
                spec: "noisy::0:1".into()
            })
        );
    }

    #[test]
    fn a_missing_run_and_arguments_to_keywords_are_named() {
        assert_eq!(
            PartnerSpec::parse(":1"),
            Err(SpecError::MissingRun { spec: ":1".into() })
        );
        let e = PartnerSpec::parse("random:3").unwrap_err();
        assert_eq!(
            e,
            SpecError::NoArgument {
                spec: "random:3".into(),
                part: "random".into()
            }
        );
        assert!(e.to_string().contains("`random` takes no argument"));
        assert!(matches!(
            PartnerSpec::parse("nearest:0"),
            Err(SpecError::NoArgument { .. })
        ));
    }
}
