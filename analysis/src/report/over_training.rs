//! Beyond the paper: does reading the others' targets appear before or after coverage rises?
//!
//! From each run's `eval.csv` (the evaluator's deterministic evaluations, every 1000 episodes) and
//! `readout.csv` (its readouts during training, every `--probe-every` episodes):
//!
//! ```text
//! coverage(e)   all covered at mark e (eval.csv; mean of 3 neighbouring marks against the noise of
//!               400 episodes)
//! reading(e)    accuracy of the h1 readout of the others' final landmark at t = 0 minus chance
//!               (readout.csv, mean over reader ≠ target pairs)
//! half-time     the first mark at which a curve reaches half of its final value (the mean of its
//!               last 3 marks), for coverage and for reading
//! lead          half-time(coverage) − half-time(reading), in episodes: > 0 when reading comes first
//! ```
//! The lead's resolution is the readout's mark spacing (10 000 episodes by default).

use std::fmt::Write as _;
use std::path::Path;

use common::config::Scheme;

use crate::error::AnalysisError;
use crate::figures::{Line, figure_path, line_chart, training_readout_points};
use crate::probes::Feature;
use crate::stats::Estimate;

use super::Grid;
use super::verdict::{Verdict, interval_text};

/// One run's two curves over training episodes.
#[derive(Debug, Clone, PartialEq, Default)]
pub(super) struct TrainingCurves {
    /// (episodes, all covered), smoothed over 3 neighbouring marks.
    pub coverage: Vec<(f64, f64)>,
    /// (episodes, h1 accuracy on others' targets at t = 0 minus chance).
    pub reading: Vec<(f64, f64)>,
}

impl TrainingCurves {
    /// The curves of the run in `run_dir`; empty curves when its files are missing (runs made before
    /// the evaluator recorded them).
    pub fn read(run_dir: &Path) -> Result<Self, AnalysisError> {
        let dir = common::run_dir::RunDir::new(run_dir);
        let coverage = smooth3(&eval_coverage(&dir.eval_csv())?);
        let csv = dir.readout_csv();
        let reading = if csv.is_file() {
            training_readout_points(&csv)?
                .into_iter()
                .filter(|p| p.feature == Feature::H1 && p.t == 0)
                .map(|p| (p.episodes as f64, p.accuracy - p.chance))
                .collect()
        } else {
            Vec::new()
        };
        Ok(Self { coverage, reading })
    }

    /// half-time(coverage) − half-time(reading); None when either curve has none.
    pub fn lead(&self) -> Option<f64> {
        Some(half_time(&self.coverage)? - half_time(&self.reading)?)
    }
}

/// (episodes, all_covered) of eval.csv, read by column name; empty when the file is missing.
fn eval_coverage(path: &Path) -> Result<Vec<(f64, f64)>, AnalysisError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(source) => {
            return Err(AnalysisError::Io {
                path: path.to_owned(),
                source,
            });
        }
    };
    let bad = |problem: String| AnalysisError::BadProbes {
        path: path.to_owned(),
        problem,
    };
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| bad(format!("no column {name}")))
    };
    let (e, c) = (col("episodes")?, col("all_covered")?);
    lines
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            let v: Vec<&str> = l.split(',').collect();
            let num = |k: usize| {
                v.get(k)
                    .and_then(|x| x.parse::<f64>().ok())
                    .ok_or_else(|| bad(format!("line {}: column {} is not a number", i + 2, k + 1)))
            };
            Ok((num(e)?, num(c)?))
        })
        .collect()
}

/// The centred mean of 3 neighbouring points (2 at the ends).
fn smooth3(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    (0..points.len())
        .map(|i| {
            let lo = i.saturating_sub(1);
            let hi = (i + 2).min(points.len());
            let ys = &points[lo..hi];
            (
                points[i].0,
                ys.iter().map(|p| p.1).sum::<f64>() / ys.len() as f64,
            )
        })
        .collect()
}

/// The first x at which y reaches half of the curve's final value (mean of its last 3 points);
/// None for an empty curve or a final value ≤ 0 (nothing rose).
pub(super) fn half_time(points: &[(f64, f64)]) -> Option<f64> {
    let tail = &points[points.len().saturating_sub(3)..];
    if tail.is_empty() {
        return None;
    }
    let last = tail.iter().map(|p| p.1).sum::<f64>() / tail.len() as f64;
    if last <= 0.0 {
        return None;
    }
    points.iter().find(|p| p.1 >= 0.5 * last).map(|p| p.0)
}

/// The section and one figure per scheme (`figures/reading-vs-coverage-SCHEME.png`).
pub(super) fn over_training_section(out: &Path, grid: &Grid) -> Result<String, AnalysisError> {
    let mut md = String::new();
    let w = &mut md;
    let mut rows = Vec::new();
    for s in &grid.schemes {
        let curves: Vec<(u64, TrainingCurves)> = grid
            .of(*s)
            .iter()
            .map(|r| Ok((r.seed, TrainingCurves::read(&r.run_dir)?)))
            .collect::<Result<_, AnalysisError>>()?;
        if curves.iter().all(|(_, c)| c.reading.is_empty()) {
            continue;
        }
        rows.push((*s, curves));
    }
    if rows.is_empty() {
        return Ok(md);
    }
    writeln!(
        w,
        "## Beyond the paper: does reading appear before coverage?\n"
    )
    .unwrap();
    writeln!(w, "The evaluator process recorded, during training, the deterministic coverage every 1000 episodes (eval.csv, 400 episodes each) and the readout every 10 000 episodes (readout.csv, 1000 probe episodes each). Reading = accuracy of the h1 readout of the others' final landmark at t = 0 minus chance; half-time = first mark at which a curve reaches half of its final value (mean of its last 3 marks); lead = half-time of coverage − half-time of reading (> 0: reading first). Claim: lead > 0.\n").unwrap();
    writeln!(w, "| scheme | half-time coverage (per seed) | half-time reading (per seed) | lead: mean (episodes) | 95 % interval | reading first |").unwrap();
    writeln!(w, "|---|---|---|---|---|---|").unwrap();
    for (s, curves) in &rows {
        let fmt = |x: Option<f64>| x.map_or("–".to_string(), |v| format!("{:.0}k", v / 1000.0));
        let cov: Vec<String> = curves
            .iter()
            .map(|(_, c)| fmt(half_time(&c.coverage)))
            .collect();
        let read: Vec<String> = curves
            .iter()
            .map(|(_, c)| fmt(half_time(&c.reading)))
            .collect();
        let leads: Vec<f64> = curves.iter().filter_map(|(_, c)| c.lead()).collect();
        let lead = Estimate::of(&leads);
        let interval = if lead.low.is_finite() {
            format!("[{:+.1}k, {:+.1}k]", lead.low / 1000.0, lead.high / 1000.0)
        } else {
            interval_text(lead.low, lead.high)
        };
        writeln!(
            w,
            "| {s} | {} | {} | {:+.1}k | {interval} | {} |",
            cov.join(", "),
            read.join(", "),
            lead.mean / 1000.0,
            Verdict::mean_above(&lead, 0.0).text()
        )
        .unwrap();
        figure(out, *s, curves)?;
    }
    writeln!(w).unwrap();
    for (s, _) in &rows {
        writeln!(
            w,
            "![reading vs coverage, {s}](figures/reading-vs-coverage-{s}.png)"
        )
        .unwrap();
    }
    writeln!(w).unwrap();
    Ok(md)
}

/// Both curves of every seed of a scheme, as fractions of their final values, on one chart.
fn figure(
    out: &Path,
    scheme: Scheme,
    curves: &[(u64, TrainingCurves)],
) -> Result<(), AnalysisError> {
    let mean_over_seeds = |pick: fn(&TrainingCurves) -> &Vec<(f64, f64)>| -> Vec<(f64, f64)> {
        let len = curves.iter().map(|(_, c)| pick(c).len()).min().unwrap_or(0);
        (0..len)
            .map(|i| {
                let x = pick(&curves[0].1)[i].0;
                let y = curves.iter().map(|(_, c)| pick(c)[i].1).sum::<f64>() / curves.len() as f64;
                (x, y)
            })
            .collect()
    };
    let lines = vec![
        Line {
            name: "all covered (eval, smoothed)".into(),
            points: mean_over_seeds(|c| &c.coverage),
        },
        Line {
            name: "h1 reads others' target at t=0 (− chance)".into(),
            points: mean_over_seeds(|c| &c.reading),
        },
    ];
    line_chart(
        &format!("{scheme}: reading vs coverage over training (mean over seeds)"),
        "training episodes",
        "fraction / accuracy above chance",
        &lines,
        &figure_path(out, &format!("reading-vs-coverage-{scheme}.png"))?,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_half_time_is_the_first_mark_at_half_the_final_value() {
        let curve = [
            (1.0, 0.0),
            (2.0, 0.1),
            (3.0, 0.29),
            (4.0, 0.3),
            (5.0, 0.6),
            (6.0, 0.6),
            (7.0, 0.6),
        ];
        // half of the final 0.6 is 0.3, first reached at 4
        assert_eq!(half_time(&curve), Some(4.0));
        let flat = [(1.0, 0.0), (2.0, 0.0), (3.0, 0.0)];
        assert_eq!(half_time(&flat), None);
        assert_eq!(half_time(&[]), None);
    }

    #[test]
    fn smoothing_averages_three_neighbours_and_two_at_the_ends() {
        let s = smooth3(&[(1.0, 0.0), (2.0, 0.3), (3.0, 0.6)]);
        assert_eq!(s[0], (1.0, 0.15));
        assert!((s[1].1 - 0.3).abs() < 1e-12);
        assert!((s[2].1 - 0.45).abs() < 1e-12);
    }

    #[test]
    fn the_lead_is_positive_when_reading_rises_first() {
        let c = TrainingCurves {
            coverage: vec![
                (10.0, 0.0),
                (20.0, 0.0),
                (30.0, 0.5),
                (40.0, 0.5),
                (50.0, 0.5),
            ],
            reading: vec![(10.0, 0.4), (20.0, 0.4), (30.0, 0.4)],
        };
        assert_eq!(c.lead(), Some(20.0));
    }

    #[test]
    fn eval_csv_is_read_by_column_name_and_a_missing_file_is_no_curve() {
        let dir =
            std::env::temp_dir().join(format!("intentions-overtraining-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("eval.csv"),
            "episodes,steps,weights_version,eval_episodes,all_covered,collisions_per_episode,mean_min_dist\n1000,25000,0,400,0.1000,0.2,0.6\n2000,50000,9,400,0.3000,0.2,0.5\n",
        )
        .unwrap();
        assert_eq!(
            eval_coverage(&dir.join("eval.csv")).unwrap(),
            [(1000.0, 0.1), (2000.0, 0.3)]
        );
        assert!(eval_coverage(&dir.join("missing.csv")).unwrap().is_empty());
        std::fs::write(dir.join("eval.csv"), "episodes,x\n1,2\n").unwrap();
        assert!(
            eval_coverage(&dir.join("eval.csv"))
                .unwrap_err()
                .to_string()
                .contains("all_covered")
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
