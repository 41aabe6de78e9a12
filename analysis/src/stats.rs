//! The statistics behind every finding of the report: a mean over seeds with its 95 % interval, and
//! Welch's test against the paper's mean ± std.
//!
//! ```text
//! mean, std   x̄ = Σx/n,  s = √(Σ(x − x̄)²/(n − 1))           (sample std, as numpy's ddof=1)
//! interval    x̄ ± t₀.₉₇₅(n − 1) · s/√n                        (Student's t, two-sided 95 %)
//! Welch       t = (x̄₁ − x̄₂)/√(s₁²/n₁ + s₂²/n₂)
//!             ν = (s₁²/n₁ + s₂²/n₂)² / ((s₁²/n₁)²/(n₁ − 1) + (s₂²/n₂)²/(n₂ − 1))
//!             p = 2 · (1 − F_ν(|t|))                            (two-sided)
//! ```
//! The paper reports mean ± std over 5 runs (spec §4.3); its std is taken as the sample std of n = 5.
//! The t distribution is statrs' (regularised incomplete beta function).

use serde::Serialize;
use statrs::distribution::{ContinuousCDF, StudentsT};

/// Confidence level of every interval.
pub const LEVEL: f64 = 0.95;

/// Mean, sample std and the 95 % t-interval of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    pub n: usize,
    pub mean: f64,
    /// Sample standard deviation (n − 1); NaN for n < 2.
    pub std: f64,
    /// The 95 % interval of the mean; NaN for n < 2.
    pub low: f64,
    pub high: f64,
}

impl Estimate {
    /// The estimate of `xs` (non-finite values are left out).
    pub fn of(xs: &[f64]) -> Self {
        let xs: Vec<f64> = xs.iter().copied().filter(|x| x.is_finite()).collect();
        let n = xs.len();
        let mean = if n == 0 {
            f64::NAN
        } else {
            xs.iter().sum::<f64>() / n as f64
        };
        if n < 2 {
            return Self {
                n,
                mean,
                std: f64::NAN,
                low: f64::NAN,
                high: f64::NAN,
            };
        }
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        let std = var.sqrt();
        let half = t_quantile(n - 1) * std / (n as f64).sqrt();
        Self {
            n,
            mean,
            std,
            low: mean - half,
            high: mean + half,
        }
    }

    /// Whether the whole interval lies above `x` (the mean is larger than `x`, at 95 %).
    pub fn above(&self, x: f64) -> bool {
        self.low > x
    }

    /// Whether the whole interval lies below `x`.
    pub fn below(&self, x: f64) -> bool {
        self.high < x
    }

    /// `0.520 ± 0.110 [0.384, 0.656]`.
    pub fn to_text(&self) -> String {
        if self.std.is_finite() {
            format!(
                "{:.3} ± {:.3} [{:.3}, {:.3}]",
                self.mean, self.std, self.low, self.high
            )
        } else {
            format!("{:.3}", self.mean)
        }
    }
}

/// The quantile t₀.₉₇₅ of Student's t with `df` degrees of freedom.
fn t_quantile(df: usize) -> f64 {
    StudentsT::new(0.0, 1.0, df as f64)
        .expect("positive degrees of freedom")
        .inverse_cdf(0.5 + LEVEL / 2.0)
}

/// A published value: mean ± std over `n` runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Published {
    pub mean: f64,
    pub std: f64,
    pub n: usize,
}

/// Welch's unequal-variance t-test of our estimate against a published mean ± std.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Welch {
    pub t: f64,
    pub df: f64,
    /// Two-sided p-value.
    pub p: f64,
}

/// Welch's test of `ours` against `theirs` (NaN when either side has fewer than 2 runs or no spread).
pub fn welch(ours: &Estimate, theirs: &Published) -> Welch {
    let nan = Welch {
        t: f64::NAN,
        df: f64::NAN,
        p: f64::NAN,
    };
    if ours.n < 2 || theirs.n < 2 {
        return nan;
    }
    let a = ours.std.powi(2) / ours.n as f64;
    let b = theirs.std.powi(2) / theirs.n as f64;
    if a + b <= 0.0 {
        return nan;
    }
    let t = (ours.mean - theirs.mean) / (a + b).sqrt();
    let df =
        (a + b).powi(2) / (a.powi(2) / (ours.n - 1) as f64 + b.powi(2) / (theirs.n - 1) as f64);
    let dist = StudentsT::new(0.0, 1.0, df).expect("positive degrees of freedom");
    Welch {
        t,
        df,
        p: 2.0 * (1.0 - dist.cdf(t.abs())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// scipy 1.17.1: `stats.t.ppf(0.975, 4)` = 2.7764451051977934; numpy `std(ddof=1)` = 0.12283240614756351.
    #[test]
    fn the_interval_of_five_runs_uses_t_at_four_degrees_of_freedom() {
        let e = Estimate::of(&[0.707, 0.535, 0.405, 0.542, 0.413]);
        assert!((e.mean - 0.5204).abs() < 1e-12);
        let std = 0.12283240614756351;
        assert!((e.std - std).abs() < 1e-12);
        let half = 2.7764451051977934 * std / 5f64.sqrt();
        assert!((e.high - e.mean - half).abs() < 1e-9, "{e:?}");
        assert!((e.mean - e.low - half).abs() < 1e-9);
    }

    /// scipy 1.11: `stats.ttest_ind_from_stats(0.52, 0.11, 5, 0.552, 0.098, 5, equal_var=False)`
    /// = (t = −0.4855, p = 0.6405), ν = 7.89.
    #[test]
    fn welch_matches_scipy_on_the_issue_s_vanilla_numbers() {
        let ours = Estimate {
            n: 5,
            mean: 0.52,
            std: 0.11,
            low: f64::NAN,
            high: f64::NAN,
        };
        let w = welch(
            &ours,
            &Published {
                mean: 0.552,
                std: 0.098,
                n: 5,
            },
        );
        assert!((w.t + 0.48569662997147434).abs() < 1e-12, "{w:?}");
        assert!((w.df - 7.895577638882055).abs() < 1e-9, "{w:?}");
        assert!((w.p - 0.6403733012084984).abs() < 1e-9, "{w:?}");
    }

    #[test]
    fn one_run_has_a_mean_but_no_interval_and_no_test() {
        let e = Estimate::of(&[0.4, f64::NAN]);
        assert_eq!(e.n, 1);
        assert_eq!(e.mean, 0.4);
        assert!(e.low.is_nan() && !e.above(0.0) && !e.below(1.0));
        let w = welch(
            &e,
            &Published {
                mean: 0.5,
                std: 0.1,
                n: 5,
            },
        );
        assert!(w.p.is_nan());
    }
}
