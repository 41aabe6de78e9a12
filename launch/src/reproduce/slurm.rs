//! The grid on other schedulers: `--plan` prints one plain command per unfinished run, `--slurm`
//! writes (and `--submit` submits) a Slurm job array of them and a dependent job that writes the
//! report (docs/cluster.md).
//!
//! Each command is `intentions reproduce … --cell SCHEME-SEED`: the run of that cell exactly as the
//! local scheduler makes it (train, or resume an interrupted run; evaluate; `summary.json`), on the
//! cores the task was given. A second submission of the same command plans again from the run
//! directories, so only what is unfinished is submitted, and interrupted runs resume.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use anyhow::{Context, Result, bail};
use common::config::Scheme;

use super::packing::RunTimes;
use super::plan::{Cell, Phase, Plan, PlannedRun, RunStatus};
use crate::cli::ReproduceArgs;

/// `sbatch` options of ours that the user's `--slurm=…` options replace.
const ESTIMATED: [(&str, &[&str]); 3] = [
    ("time", &["--time", "-t"]),
    ("mem", &["--mem", "--mem-per-cpu", "--mem-per-gpu"]),
    ("cpus", &["--cpus-per-task", "-c"]),
];

/// Seconds before its time limit a task is told to stop (SIGTERM to its batch shell), so that its
/// run writes a final checkpoint and resumes exactly when submitted again.
const STOP_MARGIN_SECONDS: u64 = 300;

/// The grid's flags again, for a `--cell` or `--report-only` command of the same grid.
pub fn grid_flags(args: &ReproduceArgs) -> Vec<String> {
    let schemes: Vec<&str> = args
        .schemes
        .iter()
        .map(|&s| Scheme::from(s).name())
        .collect();
    let mut a: Vec<String> = vec![
        "--out".into(),
        args.out.to_string_lossy().into_owned(),
        "--schemes".into(),
        schemes.join(","),
        "--seeds".into(),
        args.seeds.to_string(),
        "--episodes".into(),
        args.episodes.to_string(),
        "--eval-episodes".into(),
        args.eval_episodes.to_string(),
        "--probe-every".into(),
        args.probe_every.to_string(),
        "--probe-episodes".into(),
        args.probe_episodes.to_string(),
        "--transport".into(),
        clap::ValueEnum::to_possible_value(&args.transport)
            .map(|v| v.get_name().to_owned())
            .unwrap_or_default(),
        "--actors".into(),
        args.actors.to_string(),
    ];
    if args.no_lockstep {
        a.push("--no-lockstep".into());
    }
    if args.keep_probes {
        a.push("--keep-probes".into());
    }
    if args.shuffle_every != crate::cli::EveryArg::Episode {
        let every = common::config::SwitchEvery::from(args.shuffle_every);
        a.extend(["--shuffle-every".into(), every.name().into()]);
    }
    if args.intention_weight != 0.0 {
        a.extend([
            "--intention-weight".into(),
            args.intention_weight.to_string(),
        ]);
    }
    if args.schemes.contains(&crate::cli::SchemeArg::Population) {
        let seeds: Vec<String> = args.population_seeds.iter().map(u64::to_string).collect();
        a.extend(["--population-seeds".into(), seeds.join(",")]);
        a.extend([
            "--population-learners".into(),
            args.population_learners.to_string(),
        ]);
    }
    if let Some(held_out) = &args.held_out {
        a.extend(["--held-out".into(), held_out.to_string_lossy().into_owned()]);
    }
    if let Some(population) = &args.population_grid {
        a.extend([
            "--population-grid".into(),
            population.to_string_lossy().into_owned(),
        ]);
    }
    a.extend(args.sizes.to_args());
    a
}

/// One shell word: as it is when it is plain, else in single quotes.
fn shell_word(word: &str) -> String {
    let plain = !word.is_empty()
        && word
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=,:+@%".contains(c));
    if plain {
        word.to_owned()
    } else {
        format!("'{}'", word.replace('\'', r"'\''"))
    }
}

fn command(exe: &str, words: &[String]) -> String {
    std::iter::once(shell_word(exe))
        .chain(words.iter().map(|w| shell_word(w)))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The `intentions` executable, by its full path (a cluster's tasks need not have it on PATH).
fn executable() -> String {
    std::env::current_exe()
        .map(|p| p.to_string_lossy().into_owned())
        .unwrap_or_else(|_| "intentions".into())
}

/// `--plan`: one command per unfinished run (the population runs after the others), then the
/// report's; comments say what each run's directory holds.
pub fn plain_commands(args: &ReproduceArgs, plan: &Plan) -> String {
    let exe = executable();
    let flags = grid_flags(args);
    let mut text = String::new();
    for phase in [Phase::First, Phase::Population] {
        let runs: Vec<&PlannedRun> = plan.unfinished().filter(|r| r.phase == phase).collect();
        if phase == Phase::Population && !runs.is_empty() {
            text += "# after every command above has finished (the population's partners):\n";
        }
        for run in runs {
            let mut words = vec!["reproduce".to_owned()];
            words.extend(flags.iter().cloned());
            words.extend(["--cell".into(), run.cell.to_string()]);
            writeln!(
                text,
                "{}  # {}",
                command(&exe, &words),
                run.status.describe()
            )
            .unwrap();
        }
    }
    let mut words = vec!["reproduce".to_owned()];
    words.extend(flags);
    words.push("--report-only".into());
    writeln!(text, "{}", command(&exe, &words)).unwrap();
    text
}

/// What the Slurm scripts request of every task.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskRequest {
    /// `--time` in minutes.
    pub minutes: u64,
    /// `--mem` in GiB.
    pub mem_gib: u64,
    /// `--cpus-per-task`.
    pub cpus: usize,
}

/// The request of tasks of `runs`: time from the longest run's estimate (twice it, and ten minutes
/// more), memory from the replay buffer a run fills (twice its size, and 1 GiB for the processes), one CPU (the local grid's one core per run).
pub fn task_request(args: &ReproduceArgs, runs: &[&PlannedRun], times: &RunTimes) -> TaskRequest {
    let longest = runs
        .iter()
        .map(|r| times.of(r.cell.scheme))
        .fold(0.0, f64::max);
    let minutes = ((2.0 * longest + 600.0) / 60.0).ceil() as u64;
    let run = common::config::RunConfig::default();
    let record = common::transition::TransitionLayout::new(&run.env).len() * 4;
    let transitions = run
        .maddpg
        .replay_capacity
        .min((args.episodes as usize).saturating_mul(run.train.episode_len));
    let replay = (transitions * record) as f64;
    let mem_gib = 1 + (2.0 * replay / (1u64 << 30) as f64).ceil() as u64;
    TaskRequest {
        minutes,
        mem_gib,
        cpus: 1,
    }
}

/// The array script of `runs` and the report's script, in `OUT/slurm/`.
#[derive(Debug)]
pub struct Scripts {
    /// `OUT/slurm/grid.sbatch`: one array task per run.
    pub grid: PathBuf,
    /// `OUT/slurm/report.sbatch`: `--report-only`, after the array.
    pub report: PathBuf,
}

/// `--slurm[=OPTIONS]`: writes the scripts of the unfinished runs and, with `--submit`, submits them
/// (the report's job depending on the array's).
pub fn write_and_submit(
    args: &ReproduceArgs,
    plan: &Plan,
    options: &str,
    times: &RunTimes,
) -> Result<ExitCode> {
    let user: Vec<String> = options.split_whitespace().map(str::to_owned).collect();
    let phases = to_submit(plan);
    let dir = args.out.join("slurm");
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut scripts = Vec::new();
    for (k, runs) in phases.iter().enumerate() {
        let name = if k == 0 {
            "grid".to_owned()
        } else {
            "population".to_owned()
        };
        let request = task_request(args, runs, times);
        let path = dir.join(format!("{name}.sbatch"));
        let text = array_script(args, runs, &request, &user, &name);
        std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
        eprintln!(
            "reproduce: {} ({} runs: {}; each {} CPU, {} min, {} GiB unless --slurm sets them)",
            path.display(),
            runs.len(),
            runs.iter()
                .map(|r| r.cell.to_string())
                .collect::<Vec<_>>()
                .join(" "),
            request.cpus,
            request.minutes,
            request.mem_gib
        );
        scripts.push(path);
    }
    let report = dir.join("report.sbatch");
    std::fs::write(&report, report_script(args, &user))
        .with_context(|| format!("cannot write {}", report.display()))?;
    eprintln!("reproduce: {}", report.display());
    if !args.submit {
        eprintln!(
            "reproduce: submit with --submit (or sbatch each array, then the report with --dependency=afterany:ARRAY_IDS)"
        );
        return Ok(ExitCode::SUCCESS);
    }
    submit(&scripts, &report)?;
    Ok(ExitCode::SUCCESS)
}

/// The unfinished runs by phase, without the ones training now (said so on stderr).
fn to_submit(plan: &Plan) -> Vec<Vec<&PlannedRun>> {
    let training: Vec<&PlannedRun> = plan
        .unfinished()
        .filter(|r| r.status == RunStatus::Training)
        .collect();
    for run in &training {
        eprintln!(
            "reproduce: {} trains now ({} is locked): not submitted again",
            run.cell,
            run.dir.lock_file().display()
        );
    }
    let mut phases: Vec<Vec<&PlannedRun>> = Vec::new();
    for phase in [Phase::First, Phase::Population] {
        let runs: Vec<&PlannedRun> = plan
            .unfinished()
            .filter(|r| r.phase == phase && r.status != RunStatus::Training)
            .collect();
        if !runs.is_empty() {
            phases.push(runs);
        }
    }
    phases
}

/// Submits the arrays in order (the population's after the first's) and the report after all.
fn submit(arrays: &[PathBuf], report: &Path) -> Result<()> {
    let mut ids: Vec<String> = Vec::new();
    for script in arrays {
        let mut extra = Vec::new();
        if let Some(previous) = ids.last() {
            extra.push(format!("--dependency=afterany:{previous}"));
        }
        let id = sbatch(script, &extra)?;
        eprintln!("reproduce: submitted {} as job {id}", script.display());
        ids.push(id);
    }
    let mut extra = Vec::new();
    if !ids.is_empty() {
        extra.push(format!("--dependency=afterany:{}", ids.join(":")));
    }
    let id = sbatch(report, &extra)?;
    eprintln!("reproduce: submitted {} as job {id}", report.display());
    println!(
        "{}",
        ids.iter()
            .chain([&id])
            .cloned()
            .collect::<Vec<_>>()
            .join(" ")
    );
    Ok(())
}

/// `sbatch --parsable EXTRA SCRIPT`: the job id.
fn sbatch(script: &Path, extra: &[String]) -> Result<String> {
    let out = Command::new("sbatch")
        .arg("--parsable")
        .args(extra)
        .arg(script)
        .output()
        .context("cannot run sbatch (is Slurm installed and on PATH?)")?;
    if !out.status.success() {
        bail!(
            "sbatch {} failed ({}): {}",
            script.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let text = String::from_utf8_lossy(&out.stdout);
    // `--parsable` prints `ID` or `ID;CLUSTER`
    let id = text.trim().split(';').next().unwrap_or_default().to_owned();
    if id.is_empty() {
        bail!("sbatch {} printed no job id", script.display());
    }
    Ok(id)
}

/// `#SBATCH` lines: ours unless the user's options set the same thing, then the user's.
fn directives(ours: &[(&str, String)], user: &[String]) -> String {
    let sets = |names: &[&str]| {
        user.iter().any(|u| {
            names.iter().any(|n| {
                u == n || u.starts_with(&format!("{n}=")) || (n.len() == 2 && u.starts_with(n))
            })
        })
    };
    let mut text = String::new();
    for (key, line) in ours {
        let replaced = ESTIMATED
            .iter()
            .find(|(k, _)| k == key)
            .is_some_and(|(_, names)| sets(names));
        if !replaced {
            writeln!(text, "#SBATCH {line}").unwrap();
        }
    }
    for u in user {
        writeln!(text, "#SBATCH {u}").unwrap();
    }
    text
}

/// The array script: task k runs cell k; its output (first line: the cell) in `OUT/slurm/`.
fn array_script(
    args: &ReproduceArgs,
    runs: &[&PlannedRun],
    request: &TaskRequest,
    user: &[String],
    name: &str,
) -> String {
    let slurm = args.out.join("slurm");
    let stop = STOP_MARGIN_SECONDS.min(request.minutes * 60 / 4);
    let ours = [
        ("", format!("--job-name=intentions-{name}")),
        ("", format!("--array=0-{}", runs.len() - 1)),
        ("cpus", format!("--cpus-per-task={}", request.cpus)),
        ("time", format!("--time={}", request.minutes)),
        ("mem", format!("--mem={}G", request.mem_gib)),
        (
            "",
            format!(
                "--output={}",
                slurm.join(format!("{name}-%A_%a.out")).display()
            ),
        ),
        ("", format!("--signal=B:TERM@{stop}")),
    ];
    let cells: Vec<String> = runs.iter().map(|r| r.cell.to_string()).collect();
    let mut words = vec!["reproduce".to_owned()];
    words.extend(grid_flags(args));
    format!(
        "#!/bin/bash\n\
         # The unfinished runs of the grid in {out}, one array task each (intentions reproduce --slurm).\n\
         # A task trains (or resumes) and evaluates its run; SIGTERM makes it write a final checkpoint.\n\
         {directives}\
         cells=({cells})\n\
         cell=${{cells[$SLURM_ARRAY_TASK_ID]}}\n\
         echo \"$cell: task $SLURM_ARRAY_TASK_ID of job $SLURM_ARRAY_JOB_ID on $(hostname), run directory {runs}/$cell\"\n\
         exec {command} --cell \"$cell\"\n",
        out = args.out.display(),
        directives = directives(&ours, user),
        cells = cells.join(" "),
        runs = args.out.join("runs").display(),
        command = command(&executable(), &words),
    )
}

/// The report's script: `--report-only` of the same grid.
fn report_script(args: &ReproduceArgs, user: &[String]) -> String {
    let slurm = args.out.join("slurm");
    let ours = [
        ("", "--job-name=intentions-report".to_owned()),
        ("cpus", "--cpus-per-task=1".to_owned()),
        ("time", "--time=60".to_owned()),
        ("mem", "--mem=4G".to_owned()),
        (
            "",
            format!("--output={}", slurm.join("report-%j.out").display()),
        ),
    ];
    let mut words = vec!["reproduce".to_owned()];
    words.extend(grid_flags(args));
    words.push("--report-only".into());
    format!(
        "#!/bin/bash\n\
         # The report of the finished runs of the grid in {out}, naming the missing ones.\n\
         {directives}\
         exec {command}\n",
        out = args.out.display(),
        directives = directives(&ours, user),
        command = command(&executable(), &words),
    )
}

/// ` (log OUT/slurm/grid-7_1.out: LAST LINE)` for the newest task output of `cell`, if any.
pub fn log_hint(args: &ReproduceArgs, cell: Cell) -> String {
    let Ok(entries) = std::fs::read_dir(args.out.join("slurm")) else {
        return String::new();
    };
    let prefix = format!("{cell}: ");
    let newest = entries
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with(".out"))
        .filter_map(|e| {
            let text = std::fs::read_to_string(e.path()).ok()?;
            if !text.starts_with(&prefix) {
                return None;
            }
            let modified = e.metadata().ok()?.modified().ok()?;
            Some((modified, e.path(), text))
        })
        .max_by_key(|(m, _, _)| *m);
    match newest {
        Some((_, path, text)) => {
            let last = text
                .lines()
                .rev()
                .find(|l| !l.trim().is_empty())
                .unwrap_or_default();
            format!("; log {}: {}", path.display(), last.trim())
        }
        None => String::new(),
    }
}
