//! `intentions view`: check the flags, record and fit (`evaluator::view`), write the page atomically.

use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use common::checkpoint::Checkpoint;
use evaluator::edit::EditSpec;
use evaluator::partners::{PartnerSpec, check_for_run};
use evaluator::view::{ViewRequest, view};

use crate::cli::ViewArgs;
use crate::{checkpoint_file, run_dir_of};

/// `intentions view`: checks the flags, loads the run, writes the page atomically.
pub fn run(args: &ViewArgs) -> Result<ExitCode> {
    if args.episodes == 0 {
        bail!("--episodes must be positive");
    }
    if args.readout_episodes < 2 {
        bail!("--readout-episodes must be at least 2 (the readout holds a quarter out)");
    }
    let partners = PartnerSpec::parse_list(&args.partners)
        .with_context(|| format!("--partners {:?}", args.partners))?;
    let intervene_flag = |text: &str| format!("--intervene {text}");
    let intervene = args
        .intervene
        .as_deref()
        .map(|text| {
            EditSpec::parse(text)
                .map(|spec| EditSpec {
                    control: args.intervene_control,
                    ..spec
                })
                .with_context(|| intervene_flag(text))
        })
        .transpose()?;
    check_out(&args.out)?;
    let file = checkpoint_file(&args.run)?;
    let checkpoint = Checkpoint::load(&file)?;
    let env = checkpoint.config.env;
    let partners = check_for_run(&partners, env.n_agents, env.n_landmarks)
        .with_context(|| format!("--partners {:?}", args.partners))?;
    if let (Some(spec), Some(text)) = (&intervene, &args.intervene) {
        spec.check_for_run(&partners, checkpoint.config.train.episode_len)
            .with_context(|| intervene_flag(text))?;
    }
    let probes = run_dir_of(&args.run).join("probes.npz");
    let request = ViewRequest {
        seed: args.seed.unwrap_or(checkpoint.config.train.seed),
        checkpoint_name: file
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        checkpoint: Box::new(checkpoint),
        run_label: args.run.display().to_string(),
        run_probes: probes.is_file().then_some(probes),
        partners,
        episodes: args.episodes,
        readout_episodes: args.readout_episodes,
        intervene,
    };
    let outcome = view(&request)?;
    common::fsutil::write_atomic(&args.out, outcome.html.as_bytes())
        .with_context(|| format!("--out {}", args.out.display()))?;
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
    Ok(ExitCode::SUCCESS)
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
