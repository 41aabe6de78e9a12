"""Statistics over seeds for the summaries of results/ (standard library only).

Student t quantiles from the regularised incomplete beta function; Welch's test for two samples, and
for a sample against a published mean ± std of n runs.
"""
import math
import statistics


def betacf(a, b, x):
    """The continued fraction of the incomplete beta function (modified Lentz)."""
    tiny = 1e-300
    c, d = 1.0, 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 300):
        for num in (m * (b - m) * x / ((a + 2 * m - 1) * (a + 2 * m)),
                    -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 2 * m + 1))):
            d = 1.0 + num * d
            d = 1.0 / (d if abs(d) > tiny else tiny)
            c = 1.0 + num / c
            c = c if abs(c) > tiny else tiny
            h *= d * c
        if abs(d * c - 1.0) < 1e-15:
            break
    return h


def t_cdf(t, df):
    """Student's t distribution function, from the regularised incomplete beta function."""
    x = df / (df + t * t)
    a, b = df / 2.0, 0.5
    ln = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    ib = math.exp(ln) * betacf(a, b, x) / a if x < (a + 1) / (a + b + 2) else \
        1.0 - math.exp(ln) * betacf(b, a, 1.0 - x) / b
    return 1.0 - 0.5 * ib if t > 0 else 0.5 * ib


def t_quantile(q, df):
    """t with t_cdf(t, df) = q, by bisection."""
    lo, hi = 0.0, 1e3
    for _ in range(200):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if t_cdf(mid, df) < q else (lo, mid)
    return (lo + hi) / 2


def over_seeds(xs):
    """Mean and the 95 % Student t interval of a sample of seeds."""
    m = statistics.fmean(xs)
    if len(xs) < 2:
        return m, float("nan"), float("nan")
    half = t_quantile(0.975, len(xs) - 1) * statistics.stdev(xs) / math.sqrt(len(xs))
    return m, m - half, m + half


def welch(xs, ys):
    """Difference of the means, its 95 % Welch interval and the two-sided p-value."""
    a, b = statistics.variance(xs) / len(xs), statistics.variance(ys) / len(ys)
    d = statistics.fmean(xs) - statistics.fmean(ys)
    df = (a + b) ** 2 / (a * a / (len(xs) - 1) + b * b / (len(ys) - 1))
    se = math.sqrt(a + b)
    half = t_quantile(0.975, df) * se
    return d, d - half, d + half, 2.0 * (1.0 - t_cdf(abs(d) / se, df))


def welch_published(xs, mean, std, n, population_std=True):
    """Welch's test of a sample against a published mean ± std over n runs (the std turned into
    the sample std first when it is a population std): difference, 95 % interval, two-sided p."""
    var = std * std * (n / (n - 1) if population_std else 1.0)
    a, b = statistics.variance(xs) / len(xs), var / n
    d = statistics.fmean(xs) - mean
    df = (a + b) ** 2 / (a * a / (len(xs) - 1) + b * b / (n - 1))
    se = math.sqrt(a + b)
    half = t_quantile(0.975, df) * se
    return d, d - half, d + half, 2.0 * (1.0 - t_cdf(abs(d) / se, df))
