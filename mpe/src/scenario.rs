//! Fixture scenarios: a start state and a list of joint actions, replayed through the environment.
//!
//! The input and output formats are those of `tests/fixtures/mpe_paper/README.md`. Input is validated
//! field by field, so a malformed scenario gets an error that names the offending field
//! (`actions[3][1]: expected 5 numbers, found 4`), never a panic.

use serde::Serialize;
use serde_json::Value;

use crate::{ACTION_DIM, EnvConfig, SimpleSpread};

/// What is wrong with a scenario file.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The text is not JSON at all.
    #[error("not valid JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// A field is missing, unknown, or holds a value of the wrong kind, length or range.
    #[error("{field}: {problem}")]
    Field {
        /// The path of the field, as in `actions[3][1]`.
        field: String,
        /// What is wrong with it (`expected 5 numbers, found 4`).
        problem: String,
    },
}

/// A scenario file that cannot be read or is not a valid scenario; the message names the file.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioFileError {
    /// Reading the file failed.
    #[error("{path}: {source}")]
    Io {
        /// The scenario file.
        path: std::path::PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The file was read but is not a valid scenario.
    #[error("{path}: invalid scenario: {source}")]
    Invalid {
        /// The scenario file.
        path: std::path::PathBuf,
        /// What is wrong, and in which field.
        #[source]
        source: ScenarioError,
    },
}

fn bad(field: impl Into<String>, problem: impl Into<String>) -> ScenarioError {
    ScenarioError::Field {
        field: field.into(),
        problem: problem.into(),
    }
}

/// A parsed, validated scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Positions `[x, y]` of the agents at the start, one per agent.
    pub agents: Vec<[f64; 2]>,
    /// Positions `[x, y]` of the landmarks (fixed), one per landmark.
    pub landmarks: Vec<[f64; 2]>,
    /// One entry per step: every agent's 5-vector, concatenated.
    pub actions: Vec<Vec<f64>>,
}

/// One step of the replayed trajectory, in the fixture's key order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayStep {
    /// Each agent's observation after the step, `[n_agents][obs_dim]` (reference §1.5).
    pub obs: Vec<Vec<f64>>,
    /// Each agent's reward for the step (reference §1.6).
    pub reward: Vec<f64>,
    /// Each agent's position `[x, y]` after the step.
    pub pos: Vec<[f64; 2]>,
    /// Each agent's velocity `[x, y]` after the step.
    pub vel: Vec<[f64; 2]>,
    /// Per agent: the agents colliding with it, itself included (benchmark `collisions`, reference
    /// §1.7).
    pub collisions: Vec<u32>,
    /// Σ over landmarks of the distance to the closest agent (benchmark `min_dists`).
    pub min_dists: f64,
    /// Landmarks with an agent centre strictly within 0.1 (benchmark `occupied`).
    pub occupied: u32,
}

/// The replayed trajectory: the start observations and every step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Replay {
    /// Each agent's observation at the start state, `[n_agents][obs_dim]`.
    pub obs0: Vec<Vec<f64>>,
    /// One entry per action of the scenario, in order.
    pub steps: Vec<ReplayStep>,
}

fn number(v: &Value, field: &str) -> Result<f64, ScenarioError> {
    let x = v
        .as_f64()
        .ok_or_else(|| bad(field, format!("expected a number, found {v}")))?;
    if !x.is_finite() {
        return Err(bad(field, "expected a finite number"));
    }
    Ok(x)
}

fn array<'a>(v: &'a Value, field: &str) -> Result<&'a Vec<Value>, ScenarioError> {
    v.as_array()
        .ok_or_else(|| bad(field, format!("expected a list, found {v}")))
}

fn numbers(v: &Value, field: &str, len: usize) -> Result<Vec<f64>, ScenarioError> {
    let items = array(v, field)?;
    if items.len() != len {
        return Err(bad(
            field,
            format!("expected {len} numbers, found {}", items.len()),
        ));
    }
    items
        .iter()
        .enumerate()
        .map(|(i, x)| number(x, &format!("{field}[{i}]")))
        .collect()
}

fn points(v: &Value, field: &str) -> Result<Vec<[f64; 2]>, ScenarioError> {
    let items = array(v, field)?;
    if items.is_empty() {
        return Err(bad(field, "expected at least one [x, y] point"));
    }
    items
        .iter()
        .enumerate()
        .map(|(i, p)| numbers(p, &format!("{field}[{i}]"), 2).map(|xy| [xy[0], xy[1]]))
        .collect()
}

impl Scenario {
    /// Reads and validates a scenario file; every error names the file (and the field at fault).
    pub fn load(path: &std::path::Path) -> Result<Self, ScenarioFileError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioFileError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::from_json(&text).map_err(|source| ScenarioFileError::Invalid {
            path: path.to_owned(),
            source,
        })
    }

    /// Parses and validates a scenario from JSON text.
    pub fn from_json(text: &str) -> Result<Self, ScenarioError> {
        let root: Value = serde_json::from_str(text)?;
        let object = root
            .as_object()
            .ok_or_else(|| bad("(top level)", "expected an object"))?;
        for key in object.keys() {
            if !matches!(key.as_str(), "agents" | "landmarks" | "actions") {
                return Err(bad(
                    key.as_str(),
                    "unknown field (expected agents, landmarks, actions)",
                ));
            }
        }
        let get = |key: &str| object.get(key).ok_or_else(|| bad(key, "missing"));
        let agents = points(get("agents")?, "agents")?;
        let landmarks = points(get("landmarks")?, "landmarks")?;
        let steps = array(get("actions")?, "actions")?;
        let mut actions = Vec::with_capacity(steps.len());
        for (t, step) in steps.iter().enumerate() {
            let field = format!("actions[{t}]");
            let per_agent = array(step, &field)?;
            if per_agent.len() != agents.len() {
                return Err(bad(
                    field,
                    format!(
                        "expected one action per agent ({}), found {}",
                        agents.len(),
                        per_agent.len()
                    ),
                ));
            }
            let mut joint = Vec::with_capacity(agents.len() * ACTION_DIM);
            for (i, a) in per_agent.iter().enumerate() {
                joint.extend(numbers(a, &format!("actions[{t}][{i}]"), ACTION_DIM)?);
            }
            actions.push(joint);
        }
        Ok(Self {
            agents,
            landmarks,
            actions,
        })
    }

    /// The paper's environment with this scenario's numbers of agents and landmarks.
    pub fn env_config(&self) -> EnvConfig {
        EnvConfig {
            n_agents: self.agents.len(),
            n_landmarks: self.landmarks.len(),
            ..EnvConfig::default()
        }
    }

    /// Runs the scenario through the environment.
    pub fn replay(&self) -> Replay {
        let config = self.env_config();
        let mut env = SimpleSpread::new(config);
        env.set_state(&self.agents, &self.landmarks);
        let observe = |env: &SimpleSpread| {
            (0..config.n_agents)
                .map(|i| {
                    let mut o = vec![0.0f64; config.obs_dim()];
                    env.observe(i, &mut o);
                    o
                })
                .collect::<Vec<_>>()
        };
        let obs0 = observe(&env);
        let steps = self
            .actions
            .iter()
            .map(|joint| {
                env.step(joint);
                let out = env.outcome();
                ReplayStep {
                    obs: observe(&env),
                    reward: out.rewards.clone(),
                    pos: env.agents().iter().map(|a| a.pos).collect(),
                    vel: env.agents().iter().map(|a| a.vel).collect(),
                    collisions: out.collisions.clone(),
                    min_dists: out.min_dists,
                    occupied: out.occupied,
                }
            })
            .collect();
        Replay { obs0, steps }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        Scenario::from_json(text).unwrap_err().to_string()
    }

    #[test]
    fn malformed_scenarios_name_the_field_at_fault() {
        assert!(err("{").starts_with("not valid JSON"));
        assert_eq!(
            err(r#"{"agents": [[0,0]], "landmarks": [[1,1]]}"#),
            "actions: missing"
        );
        assert_eq!(
            err(r#"{"agents": [[0,0]], "landmarks": [[1,1]], "actions": [[[0,0,0,0]]]}"#),
            "actions[0][0]: expected 5 numbers, found 4"
        );
        assert_eq!(
            err(r#"{"agents": [[0,"a"]], "landmarks": [[1,1]], "actions": []}"#),
            "agents[0][1]: expected a number, found \"a\""
        );
        assert_eq!(
            err(r#"{"agents": [[0,0],[1,1]], "landmarks": [[1,1]], "actions": [[[0,0,0,0,0]]]}"#),
            "actions[0]: expected one action per agent (2), found 1"
        );
        // Infinity and NaN cannot be written in JSON at all; serde_json rejects them with a position.
        assert!(
            err(r#"{"agents": [[0,1e999]], "landmarks": [[1,1]], "actions": []}"#)
                .contains("out of range")
        );
        assert!(
            err(r#"{"agents": [[0,NaN]], "landmarks": [[1,1]], "actions": []}"#)
                .starts_with("not valid JSON")
        );
        assert_eq!(
            err(r#"{"agents": [[0,0]], "landmarks": [[1,1]], "actions": [], "x": 1}"#),
            "x: unknown field (expected agents, landmarks, actions)"
        );
    }
}
