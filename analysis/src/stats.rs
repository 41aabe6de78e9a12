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
//! Welch's interval of the difference x̄₁ − x̄₂ ± t₀.₉₇₅(ν) · √(s₁²/n₁ + s₂²/n₂) is what a claim
//! "scheme A > scheme B" is judged by (crate::report::verdict).
//!
//! The paper reports mean ± *population* std over 5 runs (reference §4.3, `Barplots.ipynb` uses
//! numpy's default ddof = 0); [`Published::from_population`] turns it into the sample std, s =
//! σ·√(n/(n − 1)). The t distribution is statrs' (regularised incomplete beta function).

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};

/// Confidence level of every interval.
pub const LEVEL: f64 = 0.95;

/// Mean, sample std and the 95 % t-interval of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// Finite values in the sample.
    pub n: usize,
    /// Their mean (NaN for n = 0).
    #[serde(deserialize_with = "nan_as_null::one")]
    pub mean: f64,
    /// Sample standard deviation (n − 1); NaN for n < 2.
    #[serde(deserialize_with = "nan_as_null::one")]
    pub std: f64,
    /// Lower end of the 95 % t-interval of the mean; NaN for n < 2.
    #[serde(deserialize_with = "nan_as_null::one")]
    pub low: f64,
    /// Upper end of that interval; NaN for n < 2.
    #[serde(deserialize_with = "nan_as_null::one")]
    pub high: f64,
}

/// JSON writes a NaN (a readout of too few episodes, a test without two runs a side) as `null`;
/// these read it back as NaN.
pub(crate) mod nan_as_null {
    use serde::{Deserialize, Deserializer};

    /// Four numbers.
    pub fn four<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 4], D::Error> {
        let v = <[Option<f64>; 4]>::deserialize(d)?;
        Ok(v.map(|x| x.unwrap_or(f64::NAN)))
    }

    /// One number.
    pub fn one<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }

    /// Any number of numbers.
    pub fn many<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        let v = Vec::<Option<f64>>::deserialize(d)?;
        Ok(v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
    }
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

/// A published value: mean ± sample std over `n` runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Published {
    /// The mean over the runs.
    pub mean: f64,
    /// Sample standard deviation (n − 1).
    pub std: f64,
    /// Runs the mean is over.
    pub n: usize,
}

impl Published {
    /// A mean ± population std (ddof = 0) over `n` runs, as the paper prints them.
    pub fn from_population(mean: f64, population_std: f64, n: usize) -> Self {
        let n_f = n as f64;
        Self {
            mean,
            std: population_std * (n_f / (n_f - 1.0)).sqrt(),
            n,
        }
    }

    /// The same sample scaled by `k` (mean and std times k), for claims like "A < ½·B".
    pub fn scaled(&self, k: f64) -> Self {
        Self {
            mean: self.mean * k,
            std: self.std * k.abs(),
            n: self.n,
        }
    }
}

impl From<&Estimate> for Published {
    fn from(e: &Estimate) -> Self {
        Self {
            mean: e.mean,
            std: e.std,
            n: e.n,
        }
    }
}

/// Welch's unequal-variance t-test of our estimate against a published mean ± std.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Welch {
    /// x̄₁ − x̄₂.
    pub difference: f64,
    /// Lower end of the 95 % Welch interval of the difference.
    pub low: f64,
    /// Upper end of that interval.
    pub high: f64,
    /// The t statistic, difference / its standard error.
    pub t: f64,
    /// Welch–Satterthwaite degrees of freedom.
    pub df: f64,
    /// Two-sided p-value.
    pub p: f64,
}

/// Welch's test of `ours` against `theirs` (NaN when either side has fewer than 2 runs; without
/// spread on either side the difference is exact: a zero-width interval, p = 0, or 1 when equal).
pub fn welch(ours: &Estimate, theirs: &Published) -> Welch {
    let nan = Welch {
        difference: ours.mean - theirs.mean,
        low: f64::NAN,
        high: f64::NAN,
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
        // no spread on either side: the difference is known exactly
        let d = ours.mean - theirs.mean;
        return Welch {
            low: d,
            high: d,
            t: if d == 0.0 {
                0.0
            } else {
                d.signum() * f64::INFINITY
            },
            df: f64::INFINITY,
            p: if d == 0.0 { 1.0 } else { 0.0 },
            ..nan
        };
    }
    let t = (ours.mean - theirs.mean) / (a + b).sqrt();
    let df =
        (a + b).powi(2) / (a.powi(2) / (ours.n - 1) as f64 + b.powi(2) / (theirs.n - 1) as f64);
    let dist = StudentsT::new(0.0, 1.0, df).expect("positive degrees of freedom");
    let difference = ours.mean - theirs.mean;
    let half = dist.inverse_cdf(0.5 + LEVEL / 2.0) * (a + b).sqrt();
    Welch {
        difference,
        low: difference - half,
        high: difference + half,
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
    fn welch_matches_scipy_on_vanilla_against_the_paper_s_numbers() {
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
        // scipy 1.17.1: −0.032 ∓ stats.t.ppf(0.975, 7.895577638882055) · √(0.11²/5 + 0.098²/5)
        assert!((w.difference + 0.032).abs() < 1e-12);
        assert!((w.low + 0.1842809661736771).abs() < 1e-9, "{w:?}");
        assert!((w.high - 0.12028096617367709).abs() < 1e-9, "{w:?}");
    }

    /// numpy: std([0.479, 0.698, 0.414, 0.599, 0.569]) = 0.09817… (ddof 0), ddof 1 = 0.10976…
    #[test]
    fn the_papers_population_std_becomes_the_sample_std() {
        let p = Published::from_population(0.552, 0.09817, 5);
        assert!((p.std - 0.10976).abs() < 1e-4, "{p:?}");
        let half = p.scaled(0.5);
        assert_eq!((half.mean, half.std, half.n), (0.276, p.std / 2.0, 5));
    }

    #[test]
    fn two_samples_without_spread_differ_exactly() {
        let e = Estimate::of(&[0.3, 0.3]);
        let w = welch(
            &e,
            &Published {
                mean: 0.1,
                std: 0.0,
                n: 3,
            },
        );
        assert!(
            (w.low - 0.2).abs() < 1e-12 && (w.high - 0.2).abs() < 1e-12,
            "{w:?}"
        );
        assert_eq!(w.p, 0.0);
        assert_eq!(welch(&e, &Published::from(&e)).p, 1.0);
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
