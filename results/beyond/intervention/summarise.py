#!/usr/bin/env python3
"""Summarise the interventions of docs/intervention.md over seeds: summary.md beside this script.

Reads every `SCHEME-SEED-aALPHA/intervene.json` here (written by `intentions evaluate RUN --intervene
--intervene-scale ALPHA --out SCHEME-SEED-aALPHA`) and tabulates, per scheme, α and onset t0, the
pooled effect on "switched" (edit - control) of each seed with its 95 % interval over episodes (as
intervene.json has it), and the mean over seeds with a Student t interval over seeds; the same for
the change of all-covered with the edit and with the control. Standard library only.
"""
import json
import math
import pathlib
import re
import statistics

HERE = pathlib.Path(__file__).resolve().parent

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


def interval(m, lo, hi):
    return f"{m:+.3f} [{lo:+.3f}, {hi:+.3f}]"


def main():
    runs = {}
    for path in sorted(HERE.glob("*-a*/intervene.json")):
        match = re.fullmatch(r"([a-z]+)-(\d+)-a([0-9.]+)", path.parent.name)
        if not match:
            continue
        scheme, seed, alpha = match.group(1), int(match.group(2)), float(match.group(3))
        runs.setdefault((scheme, alpha), {})[seed] = json.loads(path.read_text())
    lines = [
        "# The intervention on h1, over seeds",
        "",
        "Made by `summarise.py` from the `intervene.json` files of this folder (docs/intervention.md).",
        "Per seed: the pooled effect on *switched* (edit − control) with its 95 % interval over",
        "episodes; over seeds: the mean and its 95 % Student t interval over seeds.",
        "",
    ]
    for (scheme, alpha), seeds in sorted(runs.items()):
        first = next(iter(seeds.values()))
        lines += [
            f"## {scheme}, α = {alpha:g}",
            "",
            f"{first['test_episodes']} test and {first['fit_episodes']} fit episodes per seed; "
            f"pooled episodes per seed and onset: "
            + ", ".join(f"seed {s}: {d['summary'][0]['episodes']}" for s, d in sorted(seeds.items()))
            + ".",
            "",
            "| onset t0 | " + " | ".join(f"seed {s}" for s in sorted(seeds)) + " | mean over seeds [95 %] "
            "| switched: edit / control (mean) | all covered change: edit / control (mean) |",
            "|---" * (len(seeds) + 4) + "|",
        ]
        for k, onset in enumerate(first["onsets"]):
            cells = [seeds[s]["summary"][k] for s in sorted(seeds)]
            assert all(c["onset"] == onset for c in cells)
            effects = [c["switched_effect"]["mean"] for c in cells]
            row = [str(onset)]
            row += [interval(c["switched_effect"]["mean"], c["switched_effect"]["low"],
                             c["switched_effect"]["high"]) for c in cells]
            row.append(interval(*over_seeds(effects)))
            edit = statistics.fmean(c["switched_edit"]["mean"] for c in cells)
            control = statistics.fmean(c["switched_control"]["mean"] for c in cells)
            row.append(f"{edit:.3f} / {control:.3f}")
            ce = statistics.fmean(c["covered_change_edit"]["mean"] for c in cells)
            cc = statistics.fmean(c["covered_change_control"]["mean"] for c in cells)
            row.append(f"{ce:+.3f} / {cc:+.3f}")
            lines.append("| " + " | ".join(row) + " |")
        intended = [min(c["edit_reads_as_intended"] for c in d["cells"]) for _, d in sorted(seeds.items())]
        norms = [c["edit_norm"] for d in seeds.values() for c in d["cells"]]
        h1 = [c["h1_norm"] for d in seeds.values() for c in d["cells"]]
        lines += ["", "Lowest share of edited steps read as intended over the cells of each seed: "
                  + ", ".join(f"{x:.2f}" for x in intended)
                  + f"; ‖δ‖ {min(norms):.2f}–{max(norms):.2f} against ‖h1‖ {min(h1):.1f}–{max(h1):.1f}."]
        lines.append("")
    schemes = sorted({scheme for scheme, _ in runs})
    if len(schemes) == 2:
        first, second = schemes[1], schemes[0]
        lines += [f"## {first} against {second}", "",
                  f"The effect on *switched*, {first} − {second}: difference of the means over seeds, "
                  "Welch's 95 % interval and two-sided p.", "",
                  "| α | onset t0 | difference [95 %] | p |", "|---|---|---|---|"]
        for alpha in sorted({a for _, a in runs}):
            a, b = runs.get((first, alpha)), runs.get((second, alpha))
            if not a or not b:
                continue
            for k, onset in enumerate(next(iter(a.values()))["onsets"]):
                xs = [d["summary"][k]["switched_effect"]["mean"] for d in a.values()]
                ys = [d["summary"][k]["switched_effect"]["mean"] for d in b.values()]
                d, lo, hi, p = welch(xs, ys)
                lines.append(f"| {alpha:g} | {onset} | {interval(d, lo, hi)} | {p:.3f} |")
        lines.append("")
    (HERE / "summary.md").write_text("\n".join(lines))


if __name__ == "__main__":
    main()
