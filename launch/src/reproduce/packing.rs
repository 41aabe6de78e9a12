//! How long the runs of a grid take, and how they share the cores.
//!
//! Estimates come from measured per-run times: the finished runs of the grid itself when it has
//! some (same machine, same sizes), else the committed 100 000-episode grid (results/paper/
//! summary.csv: training + final evaluation of every run, scaled to the grid's episodes).
//!
//! Packing: runs in queue order (longest first), each started as soon as as many cores are free as it
//! takes (list scheduling). A run may take two cores, its learner splitting its products over two
//! threads (bit-identical results): that shortens it to about [`TWO_CORE_FACTOR`] of its one-core
//! time, which pays when the longest runs would otherwise leave cores idle at the end. The widths
//! are chosen greedily, longest run first, keeping a second core where it shortens the makespan.

use std::collections::HashMap;

use common::config::Scheme;

/// The committed grid's per-run record: scheme, seed, …, train_seconds, eval_seconds.
const MEASURED_GRID: &str = include_str!("../../../results/paper/summary.csv");

/// Episodes per run of [`MEASURED_GRID`].
const MEASURED_EPISODES: f64 = 100_000.0;

/// A run's time on two cores with two learner threads over its time on one core. Measured: a
/// 100 000-episode vanilla run (seed 1), `taskset -c 0,1 intentions train --transport inproc --cores
/// 0,1 --learner-threads 2` against `taskset -c 0 … --cores 0`, 2-core AMD EPYC (Zen 3, AVX2),
/// 2026-12-18: 434.0 s / 614.3 s = 0.71 (byte-identical final checkpoints).
pub const TWO_CORE_FACTOR: f64 = 0.71;

/// Seconds of one run of each scheme, on one core, for a grid of `episodes` episodes per run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunTimes {
    seconds: HashMap<&'static str, f64>,
}

impl RunTimes {
    /// The committed grid's median per scheme, scaled from 100 000 episodes to `episodes`; a
    /// population run counts as a vanilla run.
    pub fn committed(episodes: u64) -> Self {
        let per_run = medians(parse_summary_csv(MEASURED_GRID));
        let scale = episodes as f64 / MEASURED_EPISODES;
        let mut seconds: HashMap<&'static str, f64> =
            per_run.into_iter().map(|(s, t)| (s, t * scale)).collect();
        if let Some(&vanilla) = seconds.get("vanilla") {
            seconds.entry("population").or_insert(vanilla);
        }
        Self { seconds }
    }

    /// These times, with each scheme that has `measured` runs (seconds on one core) set to their
    /// median, and the schemes without scaled by the measured ones' ratio to the committed grid.
    pub fn with_measured(mut self, measured: &[(Scheme, f64)]) -> Self {
        let mut by: HashMap<&'static str, Vec<f64>> = HashMap::new();
        for &(scheme, t) in measured.iter().filter(|(_, t)| t.is_finite() && *t > 0.0) {
            by.entry(scheme.name()).or_default().push(t);
        }
        let own = medians(
            by.into_iter()
                .flat_map(|(s, ts)| ts.into_iter().map(move |t| (s, t)))
                .collect(),
        );
        let ratios: Vec<f64> = own
            .iter()
            .filter_map(|(s, t)| self.seconds.get(s).map(|c| t / c))
            .collect();
        if let Some(ratio) = median(ratios) {
            for t in self.seconds.values_mut() {
                *t *= ratio;
            }
        }
        self.seconds.extend(own);
        self
    }

    /// Seconds of one run of `scheme` on one core.
    pub fn of(&self, scheme: Scheme) -> f64 {
        let fallback = self.seconds.values().copied().fold(0.0, f64::max);
        self.seconds.get(scheme.name()).copied().unwrap_or(fallback)
    }
}

/// (scheme, train_seconds + eval_seconds) of every row of a summary.csv.
fn parse_summary_csv(text: &str) -> Vec<(&'static str, f64)> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let (Some(s), Some(t), Some(e)) = (col("scheme"), col("train_seconds"), col("eval_seconds"))
    else {
        return Vec::new();
    };
    lines
        .filter_map(|line| {
            let v: Vec<&str> = line.split(',').collect();
            let scheme = super::plan::SCHEMES
                .into_iter()
                .find(|k| Some(&k.name()) == v.get(s))?;
            let seconds = v.get(t)?.parse::<f64>().ok()? + v.get(e)?.parse::<f64>().ok()?;
            Some((scheme.name(), seconds))
        })
        .collect()
}

fn medians(rows: Vec<(&'static str, f64)>) -> HashMap<&'static str, f64> {
    let mut by: HashMap<&'static str, Vec<f64>> = HashMap::new();
    for (s, t) in rows {
        by.entry(s).or_default().push(t);
    }
    by.into_iter()
        .filter_map(|(s, ts)| median(ts).map(|m| (s, m)))
        .collect()
}

fn median(mut xs: Vec<f64>) -> Option<f64> {
    if xs.is_empty() {
        return None;
    }
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    Some(if n % 2 == 1 {
        xs[n / 2]
    } else {
        (xs[n / 2 - 1] + xs[n / 2]) / 2.0
    })
}

/// How the runs of a queue share the cores: each run's cores (1 or 2), and the estimated end of all.
#[derive(Debug, Clone, PartialEq)]
pub struct Packing {
    /// Cores of each run, in queue order.
    pub widths: Vec<usize>,
    /// Estimated seconds until the last run ends.
    pub makespan: f64,
}

/// Packs runs of one-core `durations` (queue order) onto `cores` cores already busy for
/// `busy` seconds each (empty: all free); with `widen`, the longest runs take two cores where that
/// ends the grid earlier.
pub fn pack(durations: &[f64], cores: usize, busy: &[f64], widen: bool) -> Packing {
    let mut widths = vec![1; durations.len()];
    let mut makespan = simulate(durations, &widths, cores, busy);
    if widen && cores >= 2 {
        let mut order: Vec<usize> = (0..durations.len()).collect();
        order.sort_by(|&a, &b| durations[b].total_cmp(&durations[a]));
        for i in order {
            widths[i] = 2;
            let wider = simulate(durations, &widths, cores, busy);
            if wider < makespan - 1e-9 {
                makespan = wider;
            } else {
                widths[i] = 1;
            }
        }
    }
    Packing { widths, makespan }
}

/// The end of list scheduling: run `i` starts when `widths[i]` cores are free, on the ones free
/// first, and takes `durations[i]` (× [`TWO_CORE_FACTOR`] on two cores).
pub fn simulate(durations: &[f64], widths: &[usize], cores: usize, busy: &[f64]) -> f64 {
    let mut free: Vec<f64> = (0..cores.max(1))
        .map(|c| busy.get(c).copied().unwrap_or(0.0))
        .collect();
    let mut end = free.iter().copied().fold(0.0, f64::max);
    for (&d, &w) in durations.iter().zip(widths) {
        free.sort_by(f64::total_cmp);
        let w = w.min(free.len());
        let start = free[w - 1];
        let took = if w >= 2 { d * TWO_CORE_FACTOR } else { d };
        for f in &mut free[..w] {
            *f = start + took;
        }
        end = end.max(start + took);
    }
    end
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_committed_grid_gives_every_scheme_a_time_with_ensemble_the_longest() {
        let t = RunTimes::committed(100_000);
        for s in super::super::plan::SCHEMES {
            assert!(t.of(s) > 0.0, "{s:?}");
        }
        assert!(t.of(Scheme::Ensemble) > 2.0 * t.of(Scheme::Vanilla));
        assert!(t.of(Scheme::Shared) < t.of(Scheme::Vanilla));
        let half = RunTimes::committed(50_000);
        assert!((half.of(Scheme::Vanilla) * 2.0 - t.of(Scheme::Vanilla)).abs() < 1e-6);
    }

    #[test]
    fn measured_runs_replace_their_schemes_time_and_rescale_the_others() {
        let t = RunTimes::committed(100_000);
        let v = t.of(Scheme::Vanilla);
        let m = t.with_measured(&[(Scheme::Vanilla, v / 4.0), (Scheme::Vanilla, f64::NAN)]);
        assert!((m.of(Scheme::Vanilla) - v / 4.0).abs() < 1e-6);
        let e = RunTimes::committed(100_000).of(Scheme::Ensemble);
        assert!((m.of(Scheme::Ensemble) - e / 4.0).abs() < 1e-6);
    }

    #[test]
    fn equal_runs_on_two_cores_end_after_half_their_sum_and_are_not_widened() {
        let p = pack(&[10.0; 4], 2, &[], true);
        assert_eq!(p.widths, vec![1; 4]);
        assert!((p.makespan - 20.0).abs() < 1e-9);
    }

    #[test]
    fn a_long_run_beside_short_ones_takes_a_second_core_when_it_would_end_last() {
        // one core-hungry run and few short ones on four cores: the long run alone sets the end
        let durations = [100.0, 10.0, 10.0, 10.0];
        let narrow = pack(&durations, 4, &[], false);
        assert!((narrow.makespan - 100.0).abs() < 1e-9);
        let wide = pack(&durations, 4, &[], true);
        assert_eq!(wide.widths[0], 2, "{wide:?}");
        assert!((wide.makespan - 100.0 * TWO_CORE_FACTOR).abs() < 1e-9);
    }

    #[test]
    fn busy_cores_delay_the_queue() {
        let p = pack(&[10.0], 2, &[5.0, 30.0], false);
        assert!((p.makespan - 30.0).abs() < 1e-9);
        let q = pack(&[10.0, 10.0], 2, &[5.0, 30.0], false);
        assert!((q.makespan - 30.0).abs() < 1e-9);
    }
}
