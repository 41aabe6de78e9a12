//! How the report decides: one rule for every finding, stated once at the top of the report.
//!
//! ```text
//! claim "q > c"          holds         when the 95 % interval of q lies above c
//!                        does not hold when it lies below c
//!                        undecided     when it contains c (or there is no interval: one run)
//! claim "|q| < c"        holds         when the interval lies inside (−c, c)
//!                        does not hold when it lies outside it
//!                        undecided     otherwise
//! value vs the paper's   matches       when Welch's two-sided p ≥ 0.05
//!                        differs       when p < 0.05
//! ```
//! q is a mean over seeds (Student's t interval, [`crate::stats::Estimate`]) or a difference of two
//! means (Welch's interval, [`crate::stats::Welch`]).

use crate::stats::{Estimate, Welch};

/// The significance level of every test.
pub const ALPHA: f64 = 0.05;

/// The rule, as the report prints it.
pub const RULE: &str = "**How the findings are decided.** Every number is a mean over the seeds of a scheme, with its sample std and its 95 % interval (Student's t over seeds; for a difference of two schemes, Welch's interval). A claim \"q > c\" **holds** when the whole 95 % interval of q lies above c, **does not hold** when it lies below c, and is **undecided** when the interval contains c (with one run there is no interval). A claim \"q ≈ c within ±d\" holds when the interval lies inside c ± d and does not hold when it lies outside. A number beside one of the paper's (reference §4.3, mean ± std over its 5 runs) **matches** when Welch's two-sided test gives p ≥ 0.05 and **differs** when p < 0.05; the paper's population std (numpy's default) is turned into the sample std first. With 5 seeds a side, \"matches\" means only that a difference could not be shown.";

/// The verdict on one claim.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// The interval lies on the claimed side (or inside the tolerance).
    Holds,
    /// The interval lies on the other side (or outside the tolerance).
    DoesNotHold,
    /// The interval contains the bound, or there is no interval (one run).
    Undecided,
}

impl Verdict {
    /// The claim "q > c" from the 95 % interval [low, high] of q.
    pub fn above(low: f64, high: f64, c: f64) -> Self {
        if low > c {
            Verdict::Holds
        } else if high < c {
            Verdict::DoesNotHold
        } else {
            Verdict::Undecided
        }
    }

    /// The claim "q < c".
    pub fn below(low: f64, high: f64, c: f64) -> Self {
        Self::above(-high, -low, -c)
    }

    /// The claim "c − d < q < c + d" (equivalence within ±d).
    pub fn within(low: f64, high: f64, c: f64, d: f64) -> Self {
        if low > c - d && high < c + d {
            Verdict::Holds
        } else if high < c - d || low > c + d {
            Verdict::DoesNotHold
        } else {
            Verdict::Undecided
        }
    }

    /// "q > c" for the mean over seeds.
    pub fn mean_above(e: &Estimate, c: f64) -> Self {
        Self::above(e.low, e.high, c)
    }

    /// "A − B > c" for Welch's interval of the difference.
    pub fn difference_above(w: &Welch, c: f64) -> Self {
        Self::above(w.low, w.high, c)
    }

    /// Bold, for the report.
    pub fn text(self) -> &'static str {
        match self {
            Verdict::Holds => "**holds**",
            Verdict::DoesNotHold => "**does not hold**",
            Verdict::Undecided => "**undecided**",
        }
    }

    /// The verdict on "every one of these claims", in the same three values: it holds when all hold,
    /// does not hold when any does not, and is undecided otherwise.
    pub fn all(verdicts: &[Verdict]) -> Self {
        if verdicts.contains(&Verdict::DoesNotHold) {
            Verdict::DoesNotHold
        } else if verdicts.iter().all(|v| *v == Verdict::Holds) {
            Verdict::Holds
        } else {
            Verdict::Undecided
        }
    }
}

/// A number beside the paper's: does a Welch test tell them apart?
pub fn agreement(w: &Welch) -> &'static str {
    if !w.p.is_finite() {
        "not tested (one run)"
    } else if w.p < ALPHA {
        "**differs**"
    } else {
        "**matches**"
    }
}

/// `p = 0.64` (or `p < 0.001`), `–` without a test.
pub fn p_text(p: f64) -> String {
    if !p.is_finite() {
        "–".into()
    } else if p < 0.001 {
        "p < 0.001".into()
    } else {
        format!("p = {p:.3}")
    }
}

/// `[0.384, 0.656]`, or `no interval` for one run.
pub fn interval_text(low: f64, high: f64) -> String {
    if low.is_finite() && high.is_finite() {
        format!("[{low:.3}, {high:.3}]")
    } else {
        "no interval".into()
    }
}

/// `0.520 [0.384, 0.656]`; `0.520 no interval` for one run, `–` for none.
pub fn mean_interval(e: &Estimate) -> String {
    if e.mean.is_finite() {
        format!("{:.3} {}", e.mean, interval_text(e.low, e.high))
    } else {
        "–".into()
    }
}

/// The difference of a Welch test with its interval: `+0.032 [-0.042, 0.106]` ("–" when a side
/// had no finite value).
pub fn difference_text(w: &Welch) -> String {
    if w.difference.is_finite() {
        format!("{:+.3} {}", w.difference, interval_text(w.low, w.high))
    } else {
        "–".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_claim_holds_only_when_the_whole_interval_is_on_its_side() {
        assert_eq!(Verdict::above(0.1, 0.3, 0.0), Verdict::Holds);
        assert_eq!(Verdict::above(-0.1, 0.3, 0.0), Verdict::Undecided);
        assert_eq!(Verdict::above(-0.3, -0.1, 0.0), Verdict::DoesNotHold);
        assert_eq!(Verdict::below(-0.3, -0.1, 0.0), Verdict::Holds);
        assert_eq!(Verdict::below(0.1, 0.3, 0.0), Verdict::DoesNotHold);
        // one run: no interval, no decision
        assert_eq!(Verdict::above(f64::NAN, f64::NAN, 0.0), Verdict::Undecided);
    }

    #[test]
    fn equivalence_needs_the_interval_inside_the_band() {
        assert_eq!(Verdict::within(-0.02, 0.03, 0.0, 0.05), Verdict::Holds);
        assert_eq!(Verdict::within(-0.02, 0.08, 0.0, 0.05), Verdict::Undecided);
        assert_eq!(Verdict::within(0.06, 0.08, 0.0, 0.05), Verdict::DoesNotHold);
    }

    #[test]
    fn all_of_several_claims_is_decided_by_the_weakest() {
        use Verdict::*;
        assert_eq!(Verdict::all(&[Holds, Holds]), Holds);
        assert_eq!(Verdict::all(&[Holds, Undecided]), Undecided);
        assert_eq!(Verdict::all(&[Undecided, DoesNotHold]), DoesNotHold);
    }

    #[test]
    fn p_values_print_with_three_decimals_and_a_floor() {
        assert_eq!(p_text(0.6404), "p = 0.640");
        assert_eq!(p_text(0.0001), "p < 0.001");
        assert_eq!(p_text(f64::NAN), "–");
    }
}
