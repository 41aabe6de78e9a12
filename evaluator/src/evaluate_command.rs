//! What `intentions evaluate` does, as a library call: the deterministic evaluation, and on request
//! the Sheldon grid, probe recording and the readout, with their files and figures.
//!
//! With `partners`, only the evaluation runs, of that lineup (`crate::partner_evaluation`).
//!
//! Inputs are a checkpoint (trained actors + run config) or an existing `probes.npz` (readout only).
//! Files go to the output folder: `probes.npz` (when probes are recorded), `readout.npz`,
//! `figures/readout.png`, `figures/sheldon.png`. The readout reuses `OUT/probes.npz` when it exists and
//! probes were not asked for; otherwise it records them first (and writes `probes.npz`).

use std::path::{Path, PathBuf};

use analysis::figures::{figure_path, readout_figure, sheldon_figure};
use analysis::probes::Probes;
use analysis::readout::{ReadoutConfig, readout};
use common::checkpoint::Checkpoint;
use common::partner::{OwnRun, PartnerSpec, resolve};
use common::policy::Policy;
use common::seating::SeatingRule;
use nn::Mlp;
use serde::Serialize;

use crate::error::EvalError;
use crate::evaluate::{EvalConfig, EvalReport, evaluate};
use crate::intervention_experiment::{InterveneConfig, intervene};
use crate::partner_evaluation::evaluate_lineup;
use crate::probe_recording::{ProbeConfig, record};
use crate::sheldon_grid::{SheldonConfig, SheldonTable, sheldon_grid};

/// Where the actors come from.
#[derive(Debug)]
pub enum Source {
    /// A checkpoint: evaluate it, and record probes from it if needed.
    Checkpoint(Box<Checkpoint>),
    /// A recorded probe set: only the readout can run.
    Probes(PathBuf),
}

/// What to do.
#[derive(Debug)]
pub struct Request {
    /// Where the actors (or the recorded probes) come from.
    pub source: Source,
    /// Episodes of the evaluation, of every Sheldon configuration and of the probes.
    pub episodes: u64,
    /// Seed of the evaluation resets and of the readout streams.
    pub seed: u64,
    /// Run the Sheldon grid (reference §3.5): each trained agent with Sheldon partners, every
    /// target pairing.
    pub sheldon: bool,
    /// Record probes.npz (hidden activations and targets, reference §3.7); needs a checkpoint.
    pub probe: bool,
    /// Fit the linear readouts (reference §3.8) on the probes, recorded now or read from
    /// `out/probes.npz`.
    pub readout: bool,
    /// The intervention on h1 (`--intervene`), when asked for.
    pub intervene: Option<InterveneRequest>,
    /// Evaluate this lineup instead of the run's own agents (one partner per slot; `self` is the
    /// checkpoint's run). Not with `sheldon`, `probe` or `readout`, which study the run's own agents.
    pub partners: Option<Vec<PartnerSpec>>,
    /// Folder for the files.
    pub out: PathBuf,
}

/// What `--intervene` asks for (the rest of [`InterveneConfig`] comes from the checkpoint).
#[derive(Debug, Clone, PartialEq)]
pub struct InterveneRequest {
    /// Probe episodes that fit the readouts.
    pub fit_episodes: usize,
    /// Test episodes.
    pub episodes: usize,
    /// First edited steps.
    pub onsets: Vec<usize>,
    /// α, the edit's scale.
    pub scale: f64,
}

impl Default for InterveneRequest {
    fn default() -> Self {
        Self {
            fit_episodes: 4000,
            episodes: 1000,
            onsets: vec![0, 8, 16],
            scale: 1.0,
        }
    }
}

/// The intervention's files and its table.
#[derive(Debug, Clone, Serialize)]
pub struct InterventionSummary {
    /// intervene.json.
    pub path: PathBuf,
    /// figures/intervene.png.
    pub figure: PathBuf,
    /// The printed table.
    #[serde(skip)]
    pub text: String,
}

/// The readout's files and timing.
#[derive(Debug, Clone, Serialize)]
pub struct ReadoutSummary {
    /// readout.npz, the readout's accuracies.
    pub path: PathBuf,
    /// readout.png, its figure.
    pub figure: PathBuf,
    /// Wall-clock seconds of the fits.
    pub seconds: f64,
    /// The readout tables for a person (stdout; not serialised).
    #[serde(skip)]
    pub text: String,
}

/// Everything produced. Serialised as one JSON object: the evaluation's keys, plus `sheldon` (rows per
/// trained agent), `sheldon_figure`, `probes` and `readout` when they were produced.
#[derive(Debug, Clone, Serialize)]
pub struct Outcome {
    /// The lineup evaluated, one partner per slot (`--partners`), in canonical form.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub partners: Option<Vec<String>>,
    /// The deterministic evaluation (none when the source is a probe file).
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub report: Option<EvalReport>,
    /// The Sheldon grid, serialised as its rows of fractions covered.
    #[serde(skip_serializing_if = "Option::is_none", serialize_with = "rows")]
    pub sheldon: Option<SheldonTable>,
    /// sheldon.png, when the grid ran.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sheldon_figure: Option<PathBuf>,
    /// probes.npz, when probes were recorded.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub probes: Option<PathBuf>,
    /// The readout's files, when it ran.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub readout: Option<ReadoutSummary>,
    /// The intervention's files, when `--intervene` ran.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub intervention: Option<InterventionSummary>,
}

fn rows<S: serde::Serializer>(table: &Option<SheldonTable>, s: S) -> Result<S::Ok, S::Error> {
    match table {
        Some(t) => t.covered.serialize(s),
        None => s.serialize_none(),
    }
}

/// The actor networks of a checkpoint that act, in trainer order (shared: the one shared actor).
pub fn acting_actors(checkpoint: &Checkpoint) -> Vec<Mlp> {
    let n = common::seating::n_acting(&checkpoint.config);
    checkpoint
        .agents
        .iter()
        .take(n)
        .map(|a| a.actor.clone())
        .collect()
}

/// Runs `request`: checks it, then the evaluation and what else it asks for, then the readout.
pub fn run(request: &Request) -> Result<Outcome, EvalError> {
    check_request(request)?;
    let mut outcome = Outcome {
        partners: None,
        report: None,
        sheldon: None,
        sheldon_figure: None,
        probes: None,
        readout: None,
        intervention: None,
    };
    let probes = match &request.source {
        Source::Probes(path) => Some(Probes::load(path)?),
        Source::Checkpoint(checkpoint) => {
            if let Some(specs) = &request.partners {
                let own = OwnRun {
                    label: "self",
                    checkpoint,
                };
                let lineup = resolve(specs, Some(own))?;
                outcome.partners = Some(specs.iter().map(ToString::to_string).collect());
                outcome.report = Some(evaluate_lineup(lineup, request.episodes, request.seed));
                return Ok(outcome);
            }
            study(request, checkpoint, &mut outcome)?
        }
    };
    if request.readout {
        let probes = probes
            .as_ref()
            .expect("probes were loaded or recorded above");
        outcome.readout = Some(read_out(request, probes)?);
    }
    Ok(outcome)
}

/// Refuses the requests whose parts do not go together, and makes the output folder when files will
/// be written.
fn check_request(request: &Request) -> Result<(), EvalError> {
    if request.partners.is_some()
        && (request.sheldon || request.probe || request.readout || request.intervene.is_some())
    {
        return Err(EvalError::Request(
            "--partners evaluates a lineup; --sheldon, --probe, --readout and --intervene study the run's own agents: run them separately".into(),
        ));
    }
    let needs_out =
        request.probe || request.readout || request.sheldon || request.intervene.is_some();
    if needs_out {
        std::fs::create_dir_all(&request.out).map_err(|source| EvalError::Io {
            path: request.out.clone(),
            source,
        })?;
    }
    if let Source::Probes(path) = &request.source
        && (request.sheldon || request.probe || request.intervene.is_some())
    {
        return Err(EvalError::BadProbes {
            path: path.clone(),
            problem: "a probe file can only be read out (--readout); --sheldon, --probe and --intervene need a checkpoint".into(),
        });
    }
    Ok(())
}

/// The run's own agents: the evaluation, and the Sheldon grid, probes and intervention when asked
/// for. Returns the probes the readout will read (recorded now or `out/probes.npz`), if any.
fn study(
    request: &Request,
    checkpoint: &Checkpoint,
    outcome: &mut Outcome,
) -> Result<Option<Probes>, EvalError> {
    let env = checkpoint.config.env;
    let episode_len = checkpoint.config.train.episode_len;
    let actors = acting_actors(checkpoint);
    let seating = SeatingRule::evaluation(&checkpoint.config);
    let config = EvalConfig {
        env,
        episodes: request.episodes,
        episode_len,
        seed: request.seed,
        seating,
    };
    outcome.report = Some(evaluate(&mut Policy::new(actors.clone()), &config));
    if request.sheldon {
        let config = SheldonConfig {
            env,
            episodes: request.episodes,
            episode_len,
            seed: request.seed,
            seating,
        };
        let table = sheldon_grid(&actors, &config)?;
        let figure = figure_path(&request.out, "sheldon.png")?;
        sheldon_figure(&table, &figure)?;
        outcome.sheldon = Some(table);
        outcome.sheldon_figure = Some(figure);
    }
    let probes = probes_for_readout(request, &actors, &config, outcome)?;
    if let Some(ask) = &request.intervene {
        let config = InterveneConfig {
            env,
            episode_len,
            seating,
            fit_episodes: ask.fit_episodes,
            episodes: ask.episodes,
            seed: request.seed,
            onsets: ask.onsets.clone(),
            scale: ask.scale,
        };
        outcome.intervention = Some(run_intervention(request, &actors, &config)?);
    }
    Ok(probes)
}

/// Records probes (written to `out/probes.npz`) when `--probe` asks for them or the readout needs
/// them and `out/probes.npz` does not exist; reads that file when the readout can reuse it.
fn probes_for_readout(
    request: &Request,
    actors: &[Mlp],
    eval: &EvalConfig,
    outcome: &mut Outcome,
) -> Result<Option<Probes>, EvalError> {
    let probes_path = request.out.join("probes.npz");
    let reuse = request.readout && !request.probe && probes_path.is_file();
    if request.probe || (request.readout && !reuse) {
        let config = ProbeConfig {
            env: eval.env,
            episodes: request.episodes as usize,
            episode_len: eval.episode_len,
            seed: request.seed,
            seating: eval.seating,
        };
        let recorded = record(actors, &config);
        recorded.save(&probes_path)?;
        outcome.probes = Some(probes_path);
        Ok(Some(recorded))
    } else if reuse {
        Ok(Some(Probes::load(&probes_path)?))
    } else {
        Ok(None)
    }
}

/// The intervention, written to `out/intervene.json` and `out/figures/intervene.png`.
fn run_intervention(
    request: &Request,
    actors: &[Mlp],
    config: &InterveneConfig,
) -> Result<InterventionSummary, EvalError> {
    let report = intervene(actors, config);
    let path = request.out.join("intervene.json");
    let json = serde_json::to_string_pretty(&report).expect("a report always serialises");
    common::fsutil::write_atomic(&path, json.as_bytes())?;
    let figure = figure_path(&request.out, "intervene.png")?;
    report.figure(&figure)?;
    Ok(InterventionSummary {
        path,
        figure,
        text: report.to_text(),
    })
}

/// The readout of `probes`, written to `out/readout.npz` and `out/figures/readout.png`.
fn read_out(request: &Request, probes: &Probes) -> Result<ReadoutSummary, EvalError> {
    let result = readout(
        probes,
        &ReadoutConfig {
            seed: request.seed,
            ..ReadoutConfig::default()
        },
    );
    let path = request.out.join("readout.npz");
    result.save(&path)?;
    let figure = figure_path(&request.out, "readout.png")?;
    readout_figure(&result, &figure)?;
    Ok(ReadoutSummary {
        path,
        figure,
        seconds: result.seconds,
        text: result.to_text(),
    })
}

impl Outcome {
    /// Tables for a person (stdout); the files written are listed by [`Self::files`].
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        if let Some(partners) = &self.partners {
            s.push_str(&format!(
                "partners                {}\n",
                partners.join(", ")
            ));
        }
        if let Some(report) = &self.report {
            s.push_str(&report.to_text());
        }
        if let Some(table) = &self.sheldon {
            s.push_str(&table.to_text());
        }
        if let Some(r) = &self.readout {
            s.push_str(&r.text);
        }
        if let Some(i) = &self.intervention {
            s.push_str(&i.text);
        }
        s
    }

    /// The outcome with the paths of its files relative to `dir` where they are inside it: what a run
    /// directory's eval-final.json holds, so that the folder can move.
    pub fn relative_to(mut self, dir: &Path) -> Self {
        let inside = |p: &mut PathBuf| {
            if let Ok(rel) = p.strip_prefix(dir) {
                *p = rel.to_owned();
            }
        };
        self.sheldon_figure.iter_mut().for_each(inside);
        self.probes.iter_mut().for_each(inside);
        if let Some(r) = &mut self.readout {
            inside(&mut r.path);
            inside(&mut r.figure);
        }
        if let Some(i) = &mut self.intervention {
            inside(&mut i.path);
            inside(&mut i.figure);
        }
        self
    }

    /// The files written.
    pub fn files(&self) -> Vec<&Path> {
        let mut files = Vec::new();
        files.extend(self.sheldon_figure.as_deref());
        files.extend(self.probes.as_deref());
        if let Some(r) = &self.readout {
            files.push(r.path.as_path());
            files.push(r.figure.as_path());
        }
        if let Some(i) = &self.intervention {
            files.push(i.path.as_path());
            files.push(i.figure.as_path());
        }
        files
    }
}
