//! End-to-end tests of `intentions reproduce`: each grid cell is trained by the learner, actor and
//! evaluator processes, the evaluator writes the final evaluation, probes and readouts (also during
//! training), a second invocation reuses finished runs, and an interrupt with queued runs ends promptly.

use std::path::Path;
use std::time::{Duration, Instant};

use tests::{TempDir, binary, send_signal, stderr, tiny_grid, wait_for};

/// The tiny grid of these tests: vanilla runs, `jobs` at a time.
fn tiny_vanilla_grid(
    out: &Path,
    seeds: &str,
    episodes: &str,
    jobs: &str,
    probe_every: &str,
) -> Vec<String> {
    let mut args = tiny_grid(out, "vanilla", seeds, episodes, probe_every);
    args.extend(["--jobs".to_owned(), jobs.to_owned()]);
    args
}

#[test]
fn the_grid_is_trained_by_the_processes_and_its_evaluator_writes_every_file() {
    let tmp = TempDir::new("reproduce-grid");
    let out = tmp.path.join("grid");
    let mut args = tiny_vanilla_grid(&out, "2", "2000", "2", "1000");
    // in a log (no terminal), a line per running run every 0.2 s
    args.extend(["--progress-every".to_owned(), "0.2".to_owned()]);
    let run = std::process::Command::new(binary("intentions"))
        .args(&args)
        .output()
        .unwrap();
    let err = stderr(&run);
    assert!(run.status.success(), "{err}");
    let first = err.lines().next().unwrap_or_default();
    assert!(
        first.starts_with("reproduce: 2 runs")
            && first.contains("(every online core), 2 at a time"),
        "{err}"
    );
    let progress: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("/2000 episodes") && l.contains("runs done, about"))
        .collect();
    assert!(
        progress
            .iter()
            .any(|l| l.starts_with("reproduce: vanilla-1 ")),
        "no progress line of vanilla-1:\n{err}"
    );
    for seed in [1, 2] {
        let dir = out.join(format!("runs/vanilla-{seed}"));
        let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
        assert!(config.contains("transport = \"iceoryx2\""), "{config}");
        assert!(config.contains("lockstep = true"), "{config}");
        assert!(config.contains("cores = ["), "{config}");
        let final_eval: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("eval-final.json")).unwrap()).unwrap();
        assert_eq!(final_eval["episodes"], 40);
        assert_eq!(final_eval["sheldon"].as_array().unwrap().len(), 3);
        assert!(dir.join("readout.npz").is_file());
        assert!(dir.join("figures/readout.png").is_file());
        assert!(dir.join("figures/sheldon.png").is_file());
        assert!(dir.join("figures/readout-training.png").is_file());
        // evaluations at every checkpoint mark (1000, 2000), probes + readouts at each probe mark
        let eval_csv = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
        let marks: Vec<&str> = eval_csv
            .lines()
            .skip(1)
            .map(|l| l.split(',').next().unwrap())
            .collect();
        assert_eq!(marks, ["1000", "2000"]);
        let readout_csv = std::fs::read_to_string(dir.join("readout.csv")).unwrap();
        assert!(readout_csv.starts_with("episodes,reader,target,feature,t,"));
        for row in readout_csv.lines().skip(1) {
            let cols: Vec<&str> = row.split(',').collect();
            assert!(["1000", "2000"].contains(&cols[0]), "{row}");
            assert!(["0", "12", "24"].contains(&cols[4]), "{row}");
        }
        let times: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("evaluator.json")).unwrap()).unwrap();
        assert_eq!(times["idle_priority"], true, "one core per run");
        let summary: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
        assert_eq!(summary["transport"], "iceoryx2");
        // probes are deleted after the readout unless --keep-probes
        assert!(!dir.join("probes.npz").exists());
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("vanilla"), "{report}");
    // A second invocation reuses the finished runs: no run is trained again.
    let before = std::fs::metadata(out.join("runs/vanilla-1/eval-final.json"))
        .unwrap()
        .modified()
        .unwrap();
    let again = std::process::Command::new(binary("intentions"))
        .args(&args)
        .output()
        .unwrap();
    assert!(again.status.success(), "{}", stderr(&again));
    let after = std::fs::metadata(out.join("runs/vanilla-1/eval-final.json"))
        .unwrap()
        .modified()
        .unwrap();
    assert_eq!(before, after);
}

#[test]
fn an_interrupt_with_queued_runs_ends_reproduce_promptly_after_the_running_one_saved() {
    let tmp = TempDir::new("reproduce-interrupt");
    let out = tmp.path.join("grid");
    // one job, three runs long enough to be interrupted in the first
    let args = tiny_vanilla_grid(&out, "3", "50000", "1", "0");
    // (no probes during training: the run is interrupted long before its end)
    let mut child = std::process::Command::new(binary("intentions"))
        .args(&args)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let first = out.join("runs/vanilla-1/checkpoints");
    let checkpoint_written = wait_for(Duration::from_secs(120), || {
        std::fs::read_dir(&first).is_ok_and(|d| {
            d.filter_map(Result::ok)
                .any(|e| e.file_name().to_string_lossy().ends_with(".bin"))
        })
    });
    assert!(checkpoint_written, "the first run never checkpointed");
    let sent = Instant::now();
    send_signal(child.id(), "INT");
    let exited = wait_for(Duration::from_secs(30), || {
        child.try_wait().ok().flatten().is_some()
    });
    assert!(exited, "reproduce did not exit after SIGINT");
    let status = child.wait().unwrap();
    let took = sent.elapsed();
    assert_eq!(status.code(), Some(130), "exit status {status}");
    assert!(took < Duration::from_secs(20), "took {took:?}");
    // The queued runs were not started; the interrupted one left a checkpoint to resume from.
    assert!(!out.join("runs/vanilla-2").exists());
    assert!(!out.join("runs/vanilla-3").exists());
    assert!(first.read_dir().unwrap().count() > 0);
}

#[test]
fn the_plan_prints_a_command_per_unfinished_run_and_the_report_only_names_what_is_missing() {
    let tmp = TempDir::new("reproduce-plan");
    let out = tmp.path.join("grid");
    let mut args = tiny_grid(&out, "vanilla,shared", "2", "2000", "0");
    args.push("--plan".into());
    let plan = std::process::Command::new(binary("intentions"))
        .args(&args)
        .output()
        .unwrap();
    assert!(plan.status.success(), "{}", stderr(&plan));
    let text = String::from_utf8_lossy(&plan.stdout).into_owned();
    let cells: Vec<&str> = text
        .lines()
        .filter_map(|l| l.split(" --cell ").nth(1))
        .map(|rest| rest.split_whitespace().next().unwrap())
        .collect();
    // longest first: vanilla before shared
    assert_eq!(
        cells,
        ["vanilla-1", "vanilla-2", "shared-1", "shared-2"],
        "{text}"
    );
    assert!(
        text.lines()
            .all(|l| !l.contains("--cell") || l.ends_with("# not started")),
        "{text}"
    );
    assert!(
        text.lines().last().unwrap().ends_with("--report-only"),
        "{text}"
    );
    assert!(!out.exists(), "--plan writes nothing");

    let mut report = tiny_grid(&out, "vanilla,shared", "2", "2000", "0");
    report.push("--report-only".into());
    let none = std::process::Command::new(binary("intentions"))
        .args(&report)
        .output()
        .unwrap();
    tests::assert_clean_failure(&none, "no finished run of this grid yet");
    assert!(
        stderr(&none).contains("vanilla-1: not started"),
        "{}",
        stderr(&none)
    );
}

#[test]
fn on_a_terminal_reproduce_draws_a_bar_per_running_run_and_one_for_the_grid() {
    if std::process::Command::new("script")
        .arg("--version")
        .output()
        .is_err()
    {
        eprintln!("skipped: util-linux `script` (a pseudo-terminal) is not installed");
        return;
    }
    let tmp = TempDir::new("reproduce-tty");
    let out = tmp.path.join("grid");
    let args = tiny_vanilla_grid(&out, "1", "3000", "1", "0");
    let line: Vec<String> = std::iter::once(binary("intentions").to_string_lossy().into_owned())
        .chain(args)
        .collect();
    // `script` runs the command with a pseudo-terminal as its stdin, stdout and stderr
    let run = std::process::Command::new("script")
        .args(["-qfec", &line.join(" "), "/dev/null"])
        .output()
        .unwrap();
    let shown = String::from_utf8_lossy(&run.stdout).into_owned();
    assert!(run.status.success(), "{shown}");
    assert!(
        shown.contains("vanilla-1") && shown.contains("/3000 episodes"),
        "{shown}"
    );
    assert!(
        shown.contains("grid ") && shown.contains("0/1 runs"),
        "{shown}"
    );
    assert!(shown.contains("[1/1] vanilla-1: trained"), "{shown}");
}

#[test]
fn a_per_step_shuffle_grid_trains_with_step_and_refuses_to_continue_as_another_variant() {
    let tmp = TempDir::new("reproduce-shuffle-step");
    let out = tmp.path.join("grid");
    let mut args = tiny_grid(&out, "shuffle", "1", "200", "0");
    args.extend([
        "--shuffle-every".into(),
        "step".into(),
        "--jobs".into(),
        "1".into(),
    ]);
    let plan = std::process::Command::new(binary("intentions"))
        .args(args.iter().chain(&["--plan".to_owned()]))
        .output()
        .unwrap();
    assert!(plan.status.success(), "{}", stderr(&plan));
    let cell = String::from_utf8_lossy(&plan.stdout).into_owned();
    assert!(
        cell.lines()
            .next()
            .unwrap()
            .contains("--shuffle-every step"),
        "a cluster task trains the same variant: {cell}"
    );
    let run = std::process::Command::new(binary("intentions"))
        .args(&args)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", stderr(&run));
    let config_path = out.join("runs/shuffle-1/config.toml");
    let config = std::fs::read_to_string(&config_path).unwrap();
    assert!(config.contains("shuffle_every = \"step\""), "{config}");

    // the same folder as a per-episode grid: refused before anything is touched
    let summary = std::fs::read(out.join("runs/shuffle-1/summary.json")).unwrap();
    let episode = tiny_grid(&out, "shuffle", "1", "200", "0");
    let refused = std::process::Command::new(binary("intentions"))
        .args(&episode)
        .output()
        .unwrap();
    tests::assert_clean_failure(
        &refused,
        "trained with --shuffle-every step, this grid asks for --shuffle-every episode",
    );
    assert!(
        stderr(&refused).contains("runs/shuffle-1"),
        "{}",
        stderr(&refused)
    );
    assert_eq!(std::fs::read_to_string(&config_path).unwrap(), config);
    assert_eq!(
        std::fs::read(out.join("runs/shuffle-1/summary.json")).unwrap(),
        summary
    );
}

/// `--intention-weight` reaches every run of the grid and its cluster tasks, `--first-seed` moves the
/// seeds, and a grid of another weight is refused on the same folder.
#[test]
fn an_intention_grid_trains_its_weight_from_its_first_seed_and_refuses_another_weight() {
    let tmp = TempDir::new("reproduce-intention");
    let out = tmp.path.join("grid");
    let mut args = tiny_grid(&out, "vanilla", "1", "200", "0");
    args.extend(
        [
            "--intention-weight",
            "0.5",
            "--first-seed",
            "6",
            "--jobs",
            "1",
        ]
        .map(String::from),
    );
    let plan = std::process::Command::new(binary("intentions"))
        .args(args.iter().chain(&["--plan".to_owned()]))
        .output()
        .unwrap();
    assert!(plan.status.success(), "{}", stderr(&plan));
    let cell = String::from_utf8_lossy(&plan.stdout).into_owned();
    let first = cell.lines().next().unwrap();
    assert!(
        first.contains("--intention-weight 0.5") && first.contains("--cell vanilla-6"),
        "a cluster task trains the same run: {cell}"
    );
    let run = std::process::Command::new(binary("intentions"))
        .args(&args)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", stderr(&run));
    let config_path = out.join("runs/vanilla-6/config.toml");
    let config = std::fs::read_to_string(&config_path).unwrap();
    assert!(config.contains("[run.intention]\nweight = 0.5"), "{config}");
    let without = tiny_grid(&out, "vanilla", "1", "200", "0")
        .into_iter()
        .chain(["--first-seed".to_owned(), "6".to_owned()])
        .collect::<Vec<_>>();
    let refused = std::process::Command::new(binary("intentions"))
        .args(&without)
        .output()
        .unwrap();
    tests::assert_clean_failure(
        &refused,
        "trained with --intention-weight 0.5, this grid asks for --intention-weight 0",
    );
    assert_eq!(std::fs::read_to_string(&config_path).unwrap(), config);
    for bad in ["-1", "nan"] {
        let mut args = tiny_grid(&tmp.path.join("bad"), "vanilla", "1", "200", "0");
        args.extend(["--intention-weight".to_owned(), bad.to_owned()]);
        let out = std::process::Command::new(binary("intentions"))
            .args(&args)
            .output()
            .unwrap();
        tests::assert_clean_failure(&out, "--intention-weight");
        assert!(!tmp.path.join("bad").exists(), "nothing written for {bad}");
    }
}

/// `--held-out REF` on a grid without the population scheme appends the comparison with REF's runs
/// of the same scheme to the report, from every run's final checkpoint.
#[test]
fn a_grid_with_a_held_out_reference_gets_a_comparison_section_and_compare_json() {
    let tmp = TempDir::new("reproduce-compare");
    let reference = tmp.path.join("reference");
    let run = |args: &[String]| {
        let out = std::process::Command::new(binary("intentions"))
            .args(args)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", stderr(&out));
    };
    run(&tiny_grid(&reference, "vanilla", "2", "200", "0"));
    let grid = tmp.path.join("grid");
    let mut args = tiny_grid(&grid, "vanilla", "2", "200", "0");
    args.extend([
        "--intention-weight".to_owned(),
        "1".to_owned(),
        "--held-out".to_owned(),
        reference.to_string_lossy().into_owned(),
    ]);
    run(&args);
    let report = std::fs::read_to_string(grid.join("report.md")).unwrap();
    assert!(
        report.contains("### vanilla: the intention objective, w = 1 against the reference"),
        "{report}"
    );
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(grid.join("compare.json")).unwrap()).unwrap();
    let runs = json["runs"].as_array().unwrap();
    let groups: Vec<&str> = runs.iter().map(|r| r["group"].as_str().unwrap()).collect();
    assert_eq!(groups, ["grid", "grid", "reference", "reference"]);
    for r in runs {
        let cross = r["cross_held_out"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&cross), "{r}");
        let spread = r["sheldon_spread"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&spread), "{r}");
    }
    // Ctrl-C while the finished grid's comparison is measured again ends at once and leaves the
    // last report and compare.json as they were
    let (report_before, json_before) = (
        std::fs::read(grid.join("report.md")).unwrap(),
        std::fs::read(grid.join("compare.json")).unwrap(),
    );
    interrupt_when(&args, "reproduce: comparing");
    assert_eq!(
        std::fs::read(grid.join("report.md")).unwrap(),
        report_before
    );
    assert_eq!(
        std::fs::read(grid.join("compare.json")).unwrap(),
        json_before
    );
    // a reference grid without two vanilla runs is refused naming it
    let lone = tmp.path.join("lone");
    run(&tiny_grid(&lone, "vanilla", "1", "200", "0"));
    let mut args = tiny_grid(&grid, "vanilla", "2", "200", "0");
    args.extend([
        "--intention-weight".to_owned(),
        "1".to_owned(),
        "--held-out".to_owned(),
        lone.to_string_lossy().into_owned(),
    ]);
    let out = std::process::Command::new(binary("intentions"))
        .args(&args)
        .output()
        .unwrap();
    tests::assert_clean_failure(&out, "at least two vanilla runs");
}

/// Runs `intentions ARGS`, sends SIGINT as soon as a line of its stderr starts with `line`, and
/// checks that it dies of the signal within 10 s.
fn interrupt_when(args: &[String], line: &str) {
    use std::io::BufRead as _;
    use std::os::unix::process::ExitStatusExt as _;
    let mut child = std::process::Command::new(binary("intentions"))
        .args(args)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(child.stderr.take().unwrap()).lines();
    let seen = lines
        .by_ref()
        .map_while(Result::ok)
        .any(|l| l.starts_with(line));
    assert!(seen, "no line {line:?}");
    send_signal(child.id(), "INT");
    std::thread::spawn(move || lines.for_each(drop));
    let exited = wait_for(Duration::from_secs(10), || {
        child.try_wait().ok().flatten().is_some()
    });
    assert!(exited, "still running 10 s after SIGINT");
    let status = child.wait().unwrap();
    assert_eq!(status.signal(), Some(2), "exit status {status}");
}
