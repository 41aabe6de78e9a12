//! The progress bar of `intentions train` and the signals that stop it.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};

/// SIGINT and SIGTERM, caught so that the run can stop cleanly.
#[derive(Debug, Clone)]
pub struct Signals {
    int: Arc<AtomicBool>,
    term: Arc<AtomicBool>,
}

/// Which signal stopped the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopSignal {
    /// SIGINT (Ctrl-C at the terminal).
    Interrupt,
    /// SIGTERM.
    Terminate,
}

impl StopSignal {
    /// The conventional exit code: 128 + signal number.
    pub fn exit_code(self) -> u8 {
        match self {
            StopSignal::Interrupt => 130,
            StopSignal::Terminate => 143,
        }
    }
}

impl Signals {
    /// Registers the SIGINT and SIGTERM flags (the process then no longer dies of them).
    pub fn install() -> std::io::Result<Self> {
        let signals = Self {
            int: Arc::default(),
            term: Arc::default(),
        };
        signal_hook::flag::register(signal_hook::consts::SIGINT, Arc::clone(&signals.int))?;
        signal_hook::flag::register(signal_hook::consts::SIGTERM, Arc::clone(&signals.term))?;
        Ok(signals)
    }

    /// From now on SIGINT and SIGTERM end the process at once, as if no handler were installed: for
    /// a phase with nothing to stop cleanly (the reports, whose files are written whole at the end
    /// and remade by the same command).
    pub fn end_at_once(&self) -> std::io::Result<()> {
        let now = Arc::new(AtomicBool::new(true));
        signal_hook::flag::register_conditional_default(
            signal_hook::consts::SIGINT,
            Arc::clone(&now),
        )?;
        signal_hook::flag::register_conditional_default(signal_hook::consts::SIGTERM, now)?;
        Ok(())
    }

    /// The stop signal received so far, if any (SIGINT when both arrived).
    pub fn received(&self) -> Option<StopSignal> {
        if self.int.load(Ordering::Relaxed) {
            Some(StopSignal::Interrupt)
        } else if self.term.load(Ordering::Relaxed) {
            Some(StopSignal::Terminate)
        } else {
            None
        }
    }
}

/// One aggregated progress bar: episodes, environment steps/s, updates/s, policy lag, recent reward, ETA.
#[derive(Debug)]
pub struct Progress {
    bar: ProgressBar,
    started: Instant,
    start_steps: std::cell::Cell<Option<(u64, u64)>>,
    last_draw: std::cell::Cell<Instant>,
}

impl Progress {
    /// A bar for a run of `episodes` episodes; hidden (messages go to stderr) when not `visible`.
    pub fn new(episodes: u64, visible: bool) -> Self {
        let bar = if visible {
            ProgressBar::new(episodes)
        } else {
            ProgressBar::hidden()
        };
        bar.set_style(
            ProgressStyle::with_template("{bar:30} {pos}/{len} episodes  {msg}  ETA {eta}")
                .expect("a valid template")
                .progress_chars("=> "),
        );
        Self {
            bar,
            started: Instant::now(),
            start_steps: Default::default(),
            last_draw: std::cell::Cell::new(Instant::now()),
        }
    }

    /// Updates the bar (redrawn at most 10 times a second).
    pub fn update(&self, episodes: u64, steps: u64, rounds: u64, lag_mean: f64, reward: f64) {
        if self.start_steps.get().is_none() {
            self.start_steps.set(Some((steps, rounds)));
        }
        if self.last_draw.get().elapsed().as_millis() < 100 {
            return;
        }
        self.last_draw.set(Instant::now());
        let (s0, r0) = self.start_steps.get().unwrap_or_default();
        let secs = self.started.elapsed().as_secs_f64().max(1e-9);
        self.bar.set_position(episodes);
        self.bar.set_message(format!(
            "{:.0} steps/s  {:.1} updates/s  lag {:.2}  reward {:.1}",
            steps.saturating_sub(s0) as f64 / secs,
            rounds.saturating_sub(r0) as f64 / secs,
            lag_mean,
            reward
        ));
    }

    /// A message for the person at the terminal, above the bar (or plainly on stderr without one).
    pub fn println(&self, line: &str) {
        if self.bar.is_hidden() {
            eprintln!("{line}");
        } else {
            self.bar.println(line);
        }
    }

    /// Clears the bar from the terminal.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
