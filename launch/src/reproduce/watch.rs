//! The grid's progress. On a terminal: a line per running run (scheme, seed, episodes, rate, its
//! ETA) and one for the grid (runs done, time left), redrawn by indicatif as `intentions train`
//! draws its bar. In a log (stderr not a terminal): a line per running run every `--progress-every`
//! seconds. A run's episodes are the last row of its `metrics.csv` (a row every 1000 episodes by
//! default); its rate is measured from the rows seen while it runs.

use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use common::run_dir::RunDir;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

use super::packing::{self, RunTimes};
use super::plan::Cell;

/// How progress is shown.
#[derive(Debug)]
enum Display {
    /// Bars on the terminal.
    Terminal(MultiProgress),
    /// Lines on stderr every `every`.
    Log { every: Duration, last: Instant },
}

/// A run being trained, as the watcher sees it.
#[derive(Debug)]
struct Running {
    cell: Cell,
    dir: RunDir,
    cores: usize,
    /// (when, episodes) of the first row seen, to measure the rate from.
    first: Option<(Instant, u64)>,
    /// Episodes of the newest row.
    episodes: u64,
    /// Episodes per second since `first`.
    rate: Option<f64>,
    bar: Option<ProgressBar>,
}

/// The runs of the grid still to come (for the grid's time left).
#[derive(Debug, Clone, Copy)]
pub struct Queued {
    /// Its cell.
    pub cell: Cell,
    /// Its estimated seconds on one core.
    pub seconds: f64,
}

/// What the watcher holds between ticks.
#[derive(Debug)]
struct State {
    running: Vec<Running>,
    queued: Vec<Queued>,
    done: usize,
}

/// The progress of a grid of `total` runs of `episodes` episodes on `cores` cores.
#[derive(Debug)]
pub struct GridWatch {
    display: Mutex<Display>,
    state: Mutex<State>,
    grid_bar: Option<ProgressBar>,
    total: usize,
    episodes: u64,
    cores: usize,
    times: RunTimes,
}

impl GridWatch {
    /// Bars when stderr is a terminal, else a line per run every `every`.
    pub fn new(
        total: usize,
        episodes: u64,
        cores: usize,
        times: RunTimes,
        every: Duration,
    ) -> Self {
        let display = if std::io::stderr().is_terminal() {
            Display::Terminal(MultiProgress::with_draw_target(ProgressDrawTarget::stderr()))
        } else {
            Display::Log {
                every,
                last: Instant::now(),
            }
        };
        let grid_bar = match &display {
            Display::Terminal(multi) => {
                let bar = multi.add(ProgressBar::new(total as u64));
                bar.set_style(style("grid {bar:20} {pos}/{len} runs  {msg}"));
                Some(bar)
            }
            Display::Log { .. } => None,
        };
        Self {
            display: Mutex::new(display),
            state: Mutex::new(State {
                running: Vec::new(),
                queued: Vec::new(),
                done: 0,
            }),
            grid_bar,
            total,
            episodes,
            cores,
            times,
        }
    }

    /// The runs still queued (replacing the earlier list).
    pub fn set_queue(&self, queued: Vec<Queued>) {
        self.state.lock().unwrap().queued = queued;
    }

    /// `cell` starts in `dir` on `cores` cores.
    pub fn started(&self, cell: Cell, dir: &RunDir, cores: usize) {
        let bar = match &*self.display.lock().unwrap() {
            Display::Terminal(multi) => {
                let bar = multi.insert_from_back(1, ProgressBar::new(self.episodes));
                bar.set_style(style("{prefix:<12} {bar:30} {pos}/{len} episodes  {msg}"));
                bar.set_prefix(cell.to_string());
                Some(bar)
            }
            Display::Log { .. } => None,
        };
        let mut state = self.state.lock().unwrap();
        state.queued.retain(|q| q.cell != cell);
        state.running.push(Running {
            cell,
            dir: dir.clone(),
            cores,
            first: None,
            episodes: 0,
            rate: None,
            bar,
        });
    }

    /// `cell` ended (finished or not); `line` is printed above the bars (or plainly).
    pub fn ended(&self, cell: Cell, finished: bool, line: &str) {
        let mut state = self.state.lock().unwrap();
        if let Some(i) = state.running.iter().position(|r| r.cell == cell)
            && let Some(bar) = state.running.remove(i).bar
        {
            bar.finish_and_clear();
        }
        state.done += usize::from(finished);
        drop(state);
        self.println(line);
    }

    /// A line for the person watching, above the bars on a terminal.
    pub fn println(&self, line: &str) {
        match &*self.display.lock().unwrap() {
            Display::Terminal(multi) => {
                let _ = multi.println(line);
            }
            Display::Log { .. } => eprintln!("{line}"),
        }
    }

    /// Reads every running run's progress and shows it (on a terminal at once, in a log when the
    /// interval has passed).
    pub fn tick(&self) {
        let mut state = self.state.lock().unwrap();
        for run in state.running.iter_mut() {
            sample(run);
        }
        let left = self.time_left(&state);
        let mut display = self.display.lock().unwrap();
        match &mut *display {
            Display::Terminal(_) => {
                for run in &state.running {
                    if let Some(bar) = &run.bar {
                        bar.set_position(run.episodes);
                        bar.set_message(rate_and_eta(run, self.episodes));
                    }
                }
                if let Some(bar) = &self.grid_bar {
                    bar.set_position(state.done as u64);
                    bar.set_message(format!("about {} left", duration(left)));
                }
            }
            Display::Log { every, last } => {
                if last.elapsed() < *every {
                    return;
                }
                *last = Instant::now();
                let mut runs: Vec<&Running> = state.running.iter().collect();
                runs.sort_by_key(|r| r.cell.to_string());
                for run in runs {
                    eprintln!(
                        "reproduce: {} {}/{} episodes, {}; grid {}/{} runs done, about {} left",
                        run.cell,
                        run.episodes,
                        self.episodes,
                        rate_and_eta(run, self.episodes),
                        state.done,
                        self.total,
                        duration(left)
                    );
                }
            }
        }
    }

    /// The grid's time left: the running runs' from their measured rates, the queued ones' from the
    /// measured per-run times, packed on the cores.
    fn time_left(&self, state: &State) -> f64 {
        let mut busy: Vec<f64> = Vec::new();
        for run in &state.running {
            let left = match run.rate {
                Some(rate) if rate > 0.0 => {
                    self.episodes.saturating_sub(run.episodes) as f64 / rate
                }
                _ if run.cores >= 2 => self.times.of(run.cell.scheme) * packing::TWO_CORE_FACTOR,
                _ => self.times.of(run.cell.scheme),
            };
            busy.extend(std::iter::repeat_n(left, run.cores));
        }
        let durations: Vec<f64> = state.queued.iter().map(|q| q.seconds).collect();
        packing::pack(&durations, self.cores, &busy, false).makespan
    }

    /// Clears the bars.
    pub fn finish(&self) {
        if let Some(bar) = &self.grid_bar {
            bar.finish_and_clear();
        }
    }
}

/// Takes the newest metrics.csv row of `run` and updates its rate.
fn sample(run: &mut Running) {
    let Some(episodes) = last_episodes(&run.dir) else {
        return;
    };
    let now = Instant::now();
    match run.first {
        None => run.first = Some((now, episodes)),
        Some((t0, e0)) if episodes > e0 => {
            run.rate =
                Some((episodes - e0) as f64 / now.duration_since(t0).as_secs_f64().max(1e-3));
        }
        Some(_) => {}
    }
    run.episodes = episodes;
}

/// The episode count of the last row of a run's metrics.csv.
fn last_episodes(dir: &RunDir) -> Option<u64> {
    let text = std::fs::read_to_string(dir.metrics()).ok()?;
    text.lines().last()?.split(',').next()?.parse().ok()
}

/// `180 episodes/s, ETA 8 min`, or `measuring` before two rows were seen.
fn rate_and_eta(run: &Running, episodes: u64) -> String {
    match run.rate {
        _ if run.episodes >= episodes => "final evaluation".into(),
        Some(rate) => format!(
            "{rate:.1} episodes/s, ETA {}",
            duration(episodes.saturating_sub(run.episodes) as f64 / rate)
        ),
        None => "measuring the rate".into(),
    }
}

/// `45 s`, `12 min`, `3.4 h`.
pub fn duration(seconds: f64) -> String {
    if !seconds.is_finite() {
        "?".into()
    } else if seconds < 90.0 {
        format!("{seconds:.0} s")
    } else if seconds < 5400.0 {
        format!("{:.0} min", seconds / 60.0)
    } else {
        format!("{:.1} h", seconds / 3600.0)
    }
}

fn style(template: &str) -> ProgressStyle {
    ProgressStyle::with_template(template)
        .expect("a valid template")
        .progress_chars("=> ")
}
