//! `intentions view`: check the flags, record and fit (`evaluator::view`), write the page atomically.

use std::process::ExitCode;

use analysis::viewer::SeatInfo;
use anyhow::{Context, Result, bail};
use common::checkpoint::Checkpoint;
use common::partner::{Lineup, OwnRun, PartnerSpec, RunRef, resolve};
use common::run_dir::RunDir;
use evaluator::intervention_edit::EditSpec;
use evaluator::view::{ViewOutcome, ViewRequest, seat_labels, view};

use crate::cli::ViewArgs;
use crate::run_dir_of;

/// `intentions view`: checks the flags, loads the run, writes the page atomically.
pub fn run(args: &ViewArgs) -> Result<ExitCode> {
    if args.episodes == 0 {
        bail!("--episodes must be positive");
    }
    if args.readout_episodes < 2 {
        bail!("--readout-episodes must be at least 2 (the readout holds a quarter out)");
    }
    let intervene = edit_spec(args)?;
    check_out(&args.out)?;
    let file = Checkpoint::file_of(&args.run)?;
    let checkpoint = Checkpoint::load(&file)?;
    let ViewLineup {
        lineup,
        specs,
        seats,
    } = lineup_of(args, &checkpoint)?;
    if let (Some(spec), Some(text)) = (&intervene, &args.intervene) {
        spec.check_for_run(&seats, checkpoint.config.train.episode_len)
            .with_context(|| intervene_flag(text))?;
    }
    let probes = RunDir::new(run_dir_of(&args.run)).probes();
    let request = ViewRequest {
        seed: args.seed.unwrap_or(checkpoint.config.train.seed),
        checkpoint_name: file
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        checkpoint: Box::new(checkpoint),
        run_label: args.run.display().to_string(),
        run_probes: probes.is_file().then_some(probes),
        lineup,
        specs,
        episodes: args.episodes,
        readout_episodes: args.readout_episodes,
        intervene,
    };
    let outcome = view(&request)?;
    common::fsutil::write_atomic(&args.out, outcome.html.as_bytes())
        .with_context(|| format!("--out {}", args.out.display()))?;
    report(args, &outcome);
    Ok(ExitCode::SUCCESS)
}

/// `--intervene TEXT` in the errors that name it.
fn intervene_flag(text: &str) -> String {
    format!("--intervene {text}")
}

/// `--intervene`, parsed, with `--intervene-control`.
fn edit_spec(args: &ViewArgs) -> Result<Option<EditSpec>> {
    args.intervene
        .as_deref()
        .map(|text| {
            EditSpec::parse(text)
                .map(|spec| EditSpec {
                    control: args.intervene_control,
                    ..spec
                })
                .with_context(|| intervene_flag(text))
        })
        .transpose()
}

/// Who plays on the page.
struct ViewLineup {
    /// The resolved lineup, one partner per slot.
    lineup: Lineup,
    /// The partners as given (or `self` in every slot).
    specs: Vec<PartnerSpec>,
    /// Each slot's label and whether the page reads it out.
    seats: Vec<SeatInfo>,
}

/// The lineup of `--partners` (absent: `self` in every slot); refused without a reader (a `self`
/// slot).
fn lineup_of(args: &ViewArgs, checkpoint: &Checkpoint) -> Result<ViewLineup> {
    // the partners were parsed by clap (common::partner::parse_list)
    let specs = match &args.partners {
        Some(list) => list.0.clone(),
        None => {
            let own = PartnerSpec::Trained {
                run: RunRef::Own,
                agent: None,
            };
            vec![own; checkpoint.config.env.n_agents]
        }
    };
    let flag = || {
        let text: Vec<String> = specs.iter().map(ToString::to_string).collect();
        format!("--partners {}", text.join(","))
    };
    let own = OwnRun {
        label: "self",
        checkpoint,
    };
    let lineup = resolve(&specs, Some(own)).with_context(flag)?;
    let seats = seat_labels(&lineup, &specs);
    if !seats.iter().any(|s| s.reader) {
        bail!(
            "{}: no reader: at least one slot must be `self` (the run's own agent of that slot), whose hidden layers the page reads out",
            flag()
        );
    }
    Ok(ViewLineup {
        lineup,
        specs,
        seats,
    })
}

/// What was written, on stderr.
fn report(args: &ViewArgs, outcome: &ViewOutcome) {
    eprintln!(
        "wrote {} ({} KB): {} episodes; readout fitted on {} self-play episodes ({}{}) in {:.1} s",
        args.out.display(),
        outcome.html.len().div_ceil(1024),
        args.episodes,
        outcome.readout_episodes,
        outcome.readout_source,
        if outcome.probe_seconds > 0.0 {
            format!(" in {:.1} s", outcome.probe_seconds)
        } else {
            String::new()
        },
        outcome.readout_seconds,
    );
    if let Some((on, episodes)) = outcome.edited_episodes {
        eprintln!(
            "  --intervene: each episode beside its {} copy; the edit was on in {on} of {episodes} episodes",
            if args.intervene_control {
                "control"
            } else {
                "intervened"
            }
        );
    }
}

/// Refuses an --out that cannot be a file before any work is done.
fn check_out(out: &std::path::Path) -> Result<()> {
    if out.is_dir() {
        bail!(
            "--out {}: is a directory; name the HTML file",
            out.display()
        );
    }
    let parent = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(std::path::Path::new("."));
    if !parent.is_dir() {
        bail!(
            "--out {}: the folder {} does not exist",
            out.display(),
            parent.display()
        );
    }
    Ok(())
}
