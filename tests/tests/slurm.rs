//! End-to-end test of `intentions reproduce --slurm` against a real Slurm: tests/slurm/setup.sh
//! installs Debian's slurm-wlm and munge and starts a one-node cluster on localhost (munged,
//! slurmctld, slurmd); a tiny grid is submitted, one task is stopped mid-run, the report job names the
//! missing run, the same command submitted again resumes only that run, and the report's numbers
//! (all but wall times) equal those of the same grid made locally. tests/slurm/teardown.sh stops
//! everything again. Needs root (skipped with a message otherwise).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

use tests::{TempDir, alive, binary, stderr, stdout, wait_for};

/// The cluster of tests/slurm/setup.sh, torn down when dropped (also when the test fails).
struct Cluster {
    state: PathBuf,
}

impl Cluster {
    fn start(state: &Path) -> Self {
        let out = Command::new(script("setup.sh"))
            .arg(state)
            .output()
            .unwrap();
        let cluster = Self {
            state: state.to_owned(),
        };
        assert!(out.status.success(), "setup.sh failed:\n{}", stderr(&out));
        cluster
    }

    /// `PROGRAM ARGS` with this cluster's SLURM_CONF.
    fn run(&self, program: &str, args: &[String]) -> Output {
        Command::new(program)
            .args(args)
            .env("SLURM_CONF", self.state.join("slurm.conf"))
            .output()
            .unwrap()
    }

    /// The jobs and array tasks in the queue, `ID STATE` each.
    fn queue(&self) -> Vec<String> {
        let out = self.run(
            "squeue",
            &["-h".into(), "-r".into(), "-o".into(), "%i %T".into()],
        );
        stdout(&out).lines().map(str::to_owned).collect()
    }

    /// The pids of the daemons, from their pid files.
    fn daemons(&self) -> Vec<u32> {
        ["slurmd.pid", "slurmctld.pid", "munge/munged.pid"]
            .iter()
            .filter_map(|f| std::fs::read_to_string(self.state.join(f)).ok())
            .filter_map(|t| t.trim().parse().ok())
            .collect()
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new(script("teardown.sh"))
            .arg(&self.state)
            .status();
    }
}

fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("slurm")
        .join(name)
}

fn is_root() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("Uid:")).map(str::to_owned))
        .is_some_and(|l| l.split_whitespace().nth(1) == Some("0"))
}

/// summary.csv without its time columns (train_seconds, eval_seconds).
fn numbers_of(out: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| !header[i].ends_with("_seconds"))
        .collect();
    text.lines()
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            keep.iter().map(|&i| v[i]).collect::<Vec<_>>().join(",")
        })
        .collect()
}

/// report.md without the lines that carry wall times, the command line or resume notes.
fn report_of(out: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(out.join("report.md")).unwrap();
    let timed = [
        "Made by",
        "Per run:",
        "The evaluator process's work",
        "Resumed runs:",
    ];
    text.lines()
        .take_while(|l| !l.starts_with("## Missing runs"))
        .filter(|l| !l.is_empty() && !timed.iter().any(|t| l.starts_with(t)))
        .map(str::to_owned)
        .collect()
}

/// Waits (up to `timeout`) until the queue is empty.
fn wait_until_idle(cluster: &Cluster, timeout: Duration) {
    let idle = wait_for(timeout, || cluster.queue().is_empty());
    assert!(idle, "jobs still queued: {:?}", cluster.queue());
}

/// Processes whose command line names `dir` (the jobs' intentions processes).
fn processes_in(dir: &Path) -> Vec<u32> {
    let needle = dir.to_string_lossy().into_owned();
    std::fs::read_dir("/proc")
        .unwrap()
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| {
            std::fs::read(format!("/proc/{pid}/cmdline"))
                .is_ok_and(|c| String::from_utf8_lossy(&c).contains(&needle))
        })
        .filter(|&pid| alive(pid))
        .collect()
}

#[test]
fn a_grid_stopped_on_slurm_and_submitted_again_reports_the_numbers_of_the_local_grid() {
    if !is_root() {
        eprintln!(
            "skipped: the Slurm test installs and starts slurm-wlm and munge, which needs root"
        );
        return;
    }
    let tmp = TempDir::new("slurm");
    // 2 schemes × 2 seeds × 2000 episodes, probes during training at 1000; networks and batches
    // large enough that a run lasts a few seconds, to be stopped between its checkpoints
    let sizes = [
        "--hidden",
        "64",
        "--batch-size",
        "256",
        "--min-replay",
        "6400",
    ];
    let grid = |out: &Path| tests::grid(out, "vanilla,shared", "2", "2000", "1000", &sizes);
    let local = tmp.path.join("local");
    let made = Command::new(binary("intentions"))
        .args(grid(&local))
        .output()
        .unwrap();
    assert!(made.status.success(), "{}", stderr(&made));

    let cluster = Cluster::start(&tmp.path.join("cluster"));
    let out = tmp.path.join("grid");
    let mut submit = grid(&out);
    submit.extend(["--slurm".into(), "--submit".into()]);
    let exe = binary("intentions").to_string_lossy().into_owned();
    let first = cluster.run(&exe, &submit);
    assert!(first.status.success(), "{}", stderr(&first));
    let ids: Vec<String> = stdout(&first)
        .split_whitespace()
        .map(str::to_owned)
        .collect();
    assert_eq!(ids.len(), 2, "the array and the report: {}", stdout(&first));
    let script = std::fs::read_to_string(out.join("slurm/grid.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --array=0-3"), "{script}");

    // Stop one task mid-run, as its time limit would (SIGTERM to the task's batch shell).
    let stopped = out.join("runs/vanilla-1");
    let mid_run = wait_for(Duration::from_secs(300), || {
        stopped.join("checkpoints/ckpt-000001000.bin").is_file()
    });
    assert!(mid_run, "vanilla-1 never reached its first checkpoint");
    // vanilla-1 is the array's first task (the plan's order: longest scheme first, seed order)
    assert!(script.contains("cells=(vanilla-1 "), "{script}");
    let task = format!("{}_0", ids[0]);
    let cancel = cluster.run(
        "scancel",
        &["--batch".into(), "--signal=TERM".into(), task.clone()],
    );
    // (scancel's exit status is not 0 for a signal to an array task's batch shell; what counts is
    // that the run stopped, checked below)
    let scancel_said = format!("{}{}", stderr(&cancel), stdout(&cancel));
    wait_until_idle(&cluster, Duration::from_secs(600));
    assert!(
        !stopped.join("checkpoints/ckpt-000002000.bin").exists(),
        "vanilla-1 finished before it was stopped (scancel {task}: {scancel_said})"
    );
    // The report job ran after the array and named the missing run.
    let partial = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        partial.contains("## Missing runs")
            && partial.contains("vanilla-1: interrupted at episode"),
        "{partial}"
    );

    // The same command again: only the interrupted run is submitted, and it resumes exactly.
    let again = cluster.run(&exe, &submit);
    assert!(again.status.success(), "{}", stderr(&again));
    let script = std::fs::read_to_string(out.join("slurm/grid.sbatch")).unwrap();
    assert!(
        script.contains("#SBATCH --array=0-0") && script.contains("cells=(vanilla-1)"),
        "{script}"
    );
    wait_until_idle(&cluster, Duration::from_secs(600));
    let resumes = std::fs::read_to_string(stopped.join("resumes.csv")).unwrap();
    assert!(
        resumes.lines().nth(1).is_some_and(|l| l.contains(",1,")),
        "{resumes}"
    );
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(!report.contains("## Missing runs"), "{report}");
    assert_eq!(numbers_of(&out), numbers_of(&local));
    assert_eq!(report_of(&out), report_of(&local));

    let daemons = cluster.daemons();
    assert_eq!(daemons.len(), 3, "{daemons:?}");
    drop(cluster);
    let gone = wait_for(Duration::from_secs(30), || {
        daemons.iter().all(|&p| !alive(p)) && processes_in(&out).is_empty()
    });
    assert!(
        gone,
        "left running: daemons {daemons:?}, processes {:?}",
        processes_in(&out)
    );
}
