//! The paper's findings, each decided by the numbers behind it (the rule of [`super::verdict`]).
//!
//! Every finding names its quantity q, the claim about it, q's mean and 95 % interval over seeds,
//! and the verdict. The claims (reference §4 and the paper's text):
//!
//! ```text
//! coverage at the paper's level   Welch(all covered of scheme s, paper's mean ± std, n = 5)
//! Sheldon coverage at its level   Welch(the 45 Sheldon cells of s, paper's 45 rows)
//! order of the schemes            A − B > 0 for each neighbour pair of the paper's order (Welch)
//! vanilla preferences             preference strength > 0.5 (a favourite taken in most episodes)
//! least-favourite free landmark   covered(favourite free) − covered(least favourite free) > 0
//! shuffle/shared flatten          spread(s) − ½·spread(vanilla) < 0 (Welch)
//! ensemble does not               spread(ensemble) − ½·spread(vanilla) > 0 (Welch)
//! h1 reads the others best        h1 − obs > 0 and h1 − h2 > 0 (per run, others' targets, all t)
//! h1 reads them at t = 0          h1 − obs > 0 at the first step, before anyone moved
//! actions carry ~chance           act − chance within ±0.05
//! ```

use std::fmt::Write as _;

use common::config::Scheme;

use crate::stats::{Estimate, Published, Welch, welch};

use super::paper::{PAPER_RUNS, PAPER_SHELDON_ROWS, paper_bars};
use super::verdict::{Verdict, agreement, difference_text, interval_text, mean_interval, p_text};
use super::{Grid, RunSummary, preference_strength, sheldon_cells, sheldon_spread};

/// The estimate over the runs of a scheme of one number per run.
pub(super) fn estimate(runs: &[&RunSummary], value: impl Fn(&RunSummary) -> f64) -> Estimate {
    Estimate::of(&runs.iter().map(|r| value(r)).collect::<Vec<_>>())
}

/// The trained all-covered estimate of a scheme, against the paper's.
fn coverage_test(grid: &Grid, scheme: Scheme) -> Option<(Estimate, Welch)> {
    let p = paper_bars(scheme)?;
    let ours = estimate(&grid.of(scheme), |r| r.evaluation.all_covered);
    let theirs = Published::from_population(p.trained.0, p.trained.1, PAPER_RUNS);
    Some((ours, welch(&ours, &theirs)))
}

/// The Sheldon coverage of a scheme (its 9 cells per run), against the paper's 45 rows.
fn sheldon_test(grid: &Grid, scheme: Scheme) -> Option<(Estimate, Welch)> {
    let p = paper_bars(scheme)?;
    let ours = Estimate::of(&sheldon_cells(&grid.of(scheme)));
    let theirs = Published::from_population(p.sheldon.0, p.sheldon.1, PAPER_SHELDON_ROWS);
    Some((ours, welch(&ours, &theirs)))
}

/// Every finding, decided.
pub(super) fn findings_section(grid: &Grid) -> String {
    let mut md = String::new();
    let w = &mut md;
    writeln!(w, "## Which of the paper's findings hold here\n").unwrap();
    writeln!(
        w,
        "Decided by the rule at the top; each line gives the quantity, its mean and 95 % interval over seeds, and the verdict.\n"
    )
    .unwrap();
    coverage_findings(w, grid);
    if grid.schemes.contains(&Scheme::Vanilla) {
        sheldon_findings(w, grid);
    }
    readout_findings(w, grid);
    md
}

/// Coverage levels against the paper's, and the order of the schemes.
fn coverage_findings(w: &mut String, grid: &Grid) {
    let levels: Vec<String> = grid
        .schemes
        .iter()
        .filter_map(|s| {
            let (ours, test) = coverage_test(grid, *s)?;
            Some(format!(
                "{s} {} {:.3} vs {:.3} ({})",
                agreement(&test),
                ours.mean,
                paper_bars(*s)?.trained.0,
                p_text(test.p)
            ))
        })
        .collect();
    writeln!(
        w,
        "* *All covered with trained partners, at the paper's level* (Welch against the paper's mean ± std of 5 runs): {}.",
        levels.join("; ")
    )
    .unwrap();
    let levels: Vec<String> = grid
        .schemes
        .iter()
        .filter_map(|s| {
            let (ours, test) = sheldon_test(grid, *s)?;
            Some(format!(
                "{s} {} {:.3} vs {:.3} ({})",
                agreement(&test),
                ours.mean,
                paper_bars(*s)?.sheldon.0,
                p_text(test.p)
            ))
        })
        .collect();
    writeln!(
        w,
        "* *All covered with two Sheldons, at the paper's level* (Welch over the 9 configurations × runs against the paper's 45 rows; the cells of one run are not independent, so these p-values are optimistic): {}.",
        levels.join("; ")
    )
    .unwrap();
    // the paper's order: each neighbour pair, A − B > 0
    let mut order: Vec<Scheme> = grid.schemes.clone();
    order.sort_by(|a, b| {
        let pa = paper_bars(*a).map_or(0.0, |p| p.trained.0);
        let pb = paper_bars(*b).map_or(0.0, |p| p.trained.0);
        pb.total_cmp(&pa)
    });
    if order.len() < 2 {
        return;
    }
    let mut verdicts = Vec::new();
    let mut pairs = Vec::new();
    for pair in order.windows(2) {
        let a = estimate(&grid.of(pair[0]), |r| r.evaluation.all_covered);
        let b = estimate(&grid.of(pair[1]), |r| r.evaluation.all_covered);
        let test = welch(&a, &Published::from(&b));
        let v = Verdict::difference_above(&test, 0.0);
        verdicts.push(v);
        pairs.push(format!(
            "{} − {} = {} {}",
            pair[0],
            pair[1],
            difference_text(&test),
            v.text()
        ));
    }
    writeln!(
        w,
        "* *The schemes keep the paper's order by coverage, {}*: {} — {}.\n",
        order
            .iter()
            .map(|s| s.name())
            .collect::<Vec<_>>()
            .join(" > "),
        Verdict::all(&verdicts).text(),
        pairs.join("; ")
    )
    .unwrap();
}

/// The preference and Sheldon findings (they compare with vanilla).
fn sheldon_findings(w: &mut String, grid: &Grid) {
    let vanilla = grid.of(Scheme::Vanilla);
    let strength = estimate(&vanilla, |r| preference_strength(&r.evaluation.exactly_one));
    writeln!(
        w,
        "* *Vanilla agents have landmark preferences* (preference strength > 0.5; 1/3 = none; paper run 1: 0.83): {} — {} over {} runs.",
        Verdict::mean_above(&strength, 0.5).text(),
        mean_interval(&strength),
        vanilla.len()
    )
    .unwrap();
    // per run: mean over agents of covered(favourite free landmark) − covered(least favourite)
    let (fav, least): (Vec<f64>, Vec<f64>) = vanilla
        .iter()
        .map(|r| favourite_and_least(r))
        .filter(|(f, l)| f.is_finite() && l.is_finite())
        .unzip();
    let drop: Vec<f64> = fav.iter().zip(&least).map(|(f, l)| f - l).collect();
    let drop = Estimate::of(&drop);
    writeln!(
        w,
        "* *With two Sheldons, coverage drops when the free landmark is the trained agent's least favourite* (covered with the favourite free − with the least favourite free > 0): {} — {:.2} vs {:.2}, drop {} (paper run 1: 0.02–0.05 vs 0.65–0.78).",
        Verdict::mean_above(&drop, 0.0).text(),
        Estimate::of(&least).mean,
        Estimate::of(&fav).mean,
        mean_interval(&drop)
    )
    .unwrap();
    let spread = |s: Scheme| estimate(&grid.of(s), |r| sheldon_spread(&r.evaluation.sheldon));
    let half_vanilla = Published::from(&spread(Scheme::Vanilla)).scaled(0.5);
    for s in [Scheme::Shuffle, Scheme::Shared] {
        if !grid.schemes.contains(&s) {
            writeln!(w, "* *{s} flattens the Sheldon table*: not run.").unwrap();
            continue;
        }
        let ours = spread(s);
        let test = welch(&ours, &half_vanilla);
        writeln!(
            w,
            "* *{s} flattens the Sheldon table* (spread − ½ · vanilla's spread < 0; paper ≈ 0.1 vs ≈ 0.6): {} — spread {:.2} vs vanilla {:.2}; spread − ½ · vanilla's = {}.",
            Verdict::below(test.low, test.high, 0.0).text(),
            ours.mean,
            spread(Scheme::Vanilla).mean,
            difference_text(&test)
        )
        .unwrap();
    }
    if grid.schemes.contains(&Scheme::Ensemble) {
        let ours = spread(Scheme::Ensemble);
        let test = welch(&ours, &half_vanilla);
        writeln!(
            w,
            "* *The ensemble does not flatten it* (spread − ½ · vanilla's spread > 0): {} — spread {:.2} vs vanilla {:.2}; spread − ½ · vanilla's = {}.",
            Verdict::difference_above(&test, 0.0).text(),
            ours.mean,
            spread(Scheme::Vanilla).mean,
            difference_text(&test)
        )
        .unwrap();
    } else {
        writeln!(w, "* *The ensemble does not flatten it*: not run.").unwrap();
    }
}

/// Mean over the run's agents of the Sheldon coverage when the free landmark is the agent's favourite
/// and when it is its least favourite (from its "exactly one" row); NaN without either table.
fn favourite_and_least(r: &RunSummary) -> (f64, f64) {
    let (mut fav, mut least, mut n) = (0.0, 0.0, 0.0);
    for (i, pref) in r.evaluation.exactly_one.iter().enumerate() {
        let (Some(row), true) = (r.evaluation.sheldon.get(i), pref.iter().any(|&p| p > 0.0)) else {
            continue;
        };
        let argmax = (0..pref.len()).max_by(|&a, &b| pref[a].total_cmp(&pref[b]));
        let argmin = (0..pref.len()).min_by(|&a, &b| pref[a].total_cmp(&pref[b]));
        if let (Some(a), Some(b)) = (argmax, argmin) {
            fav += row[a];
            least += row[b];
            n += 1.0;
        }
    }
    if n == 0.0 {
        (f64::NAN, f64::NAN)
    } else {
        (fav / n, least / n)
    }
}

/// The readout findings, per scheme (others' targets: reader ≠ target).
fn readout_findings(w: &mut String, grid: &Grid) {
    for s in &grid.schemes {
        let rs = grid.of(*s);
        let o = |f: usize| estimate(&rs, |r| r.readout.others[f]);
        let h1_obs = estimate(&rs, |r| r.readout.others[1] - r.readout.others[0]);
        let h1_h2 = estimate(&rs, |r| r.readout.others[1] - r.readout.others[2]);
        writeln!(
            w,
            "* *{s}: hidden layer 1 reads the others' targets better than the observation and than layer 2* (h1 − obs > 0 and h1 − h2 > 0, mean over steps and pairs): {} — h1 {:.2}, obs {:.2}, h2 {:.2}; h1 − obs {}, h1 − h2 {}.",
            Verdict::all(&[Verdict::mean_above(&h1_obs, 0.0), Verdict::mean_above(&h1_h2, 0.0)]).text(),
            o(1).mean,
            o(0).mean,
            o(2).mean,
            mean_interval(&h1_obs),
            mean_interval(&h1_h2)
        )
        .unwrap();
        let first = estimate(&rs, |r| {
            r.readout.others_first[1] - r.readout.others_first[0]
        });
        writeln!(
            w,
            "* *{s}: h1 already reads the others' targets at t = 0, before anyone moved* (h1 − obs > 0 at the first step; paper shuffle run 1: h1 0.53–0.64, obs 0.38–0.46): {} — h1 {:.2}, obs {:.2}; h1 − obs {}.",
            Verdict::mean_above(&first, 0.0).text(),
            estimate(&rs, |r| r.readout.others_first[1]).mean,
            estimate(&rs, |r| r.readout.others_first[0]).mean,
            mean_interval(&first)
        )
        .unwrap();
        let act = estimate(&rs, |r| r.readout.others[3] - r.readout.chance);
        writeln!(
            w,
            "* *{s}: the actions carry about chance information on the others' targets* (act − chance within ±0.05): {} — act {:.2}, chance {:.2}; act − chance {}.",
            Verdict::within(act.low, act.high, 0.0, 0.05).text(),
            o(3).mean,
            estimate(&rs, |r| r.readout.chance).mean,
            mean_interval(&act)
        )
        .unwrap();
    }
    writeln!(w).unwrap();
}

/// The statistics table of the coverage section: per scheme and quantity, our mean ± std and interval
/// beside the paper's, with the test.
pub(super) fn coverage_table(grid: &Grid) -> String {
    let mut md = String::new();
    let w = &mut md;
    writeln!(
        w,
        "| scheme | quantity | here: mean ± std | 95 % interval | paper | test |"
    )
    .unwrap();
    writeln!(w, "|---|---|---|---|---|---|").unwrap();
    for s in &grid.schemes {
        let rs = grid.of(*s);
        let Some(p) = paper_bars(*s) else { continue };
        let row = |w: &mut String, quantity: &str, e: &Estimate, paper: String, test: String| {
            writeln!(
                w,
                "| {s} | {quantity} | {:.3} ± {:.3} | {} | {paper} | {test} |",
                e.mean,
                e.std,
                interval_text(e.low, e.high)
            )
            .unwrap();
        };
        if let Some((ours, test)) = coverage_test(grid, *s) {
            let paper = format!("{:.3} ± {:.3}", p.trained.0, p.trained.1);
            let t = format!("{} ({})", agreement(&test), p_text(test.p));
            row(w, "all covered, trained partners", &ours, paper, t);
        }
        if let Some((ours, test)) = sheldon_test(grid, *s) {
            let paper = format!("{:.3} ± {:.3}", p.sheldon.0, p.sheldon.1);
            let t = format!("{} ({})", agreement(&test), p_text(test.p));
            row(w, "all covered, two Sheldons (cells)", &ours, paper, t);
        }
        // the paper gives means only: is its value inside our interval?
        let inside = |e: &Estimate, x: f64| {
            if !e.low.is_finite() {
                "–".to_string()
            } else if e.low <= x && x <= e.high {
                "inside our interval".to_string()
            } else {
                "outside our interval".to_string()
            }
        };
        let coll = estimate(&rs, |r| r.evaluation.collisions_per_episode);
        row(
            w,
            "collisions per episode",
            &coll,
            format!("{:.2}", p.collisions),
            inside(&coll, p.collisions),
        );
        let dist = estimate(&rs, |r| r.evaluation.mean_min_dist);
        row(
            w,
            "mean min distance",
            &dist,
            format!("{:.3}", p.min_dist),
            inside(&dist, p.min_dist),
        );
    }
    md
}
