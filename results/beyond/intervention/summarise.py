#!/usr/bin/env python3
"""Summarise the interventions of docs/intervention.md over seeds: summary.md beside this script.

Reads every `SCHEME-SEED-aALPHA/intervene.json` here (written by `intentions evaluate RUN --intervene
--intervene-scale ALPHA --out SCHEME-SEED-aALPHA`) and tabulates, per scheme, α and onset t0, the
pooled effect on "switched" (edit - control) of each seed with its 95 % interval over episodes (as
intervene.json has it), and the mean over seeds with a Student t interval over seeds; the same for
the change of all-covered with the edit and with the control. Standard library only.
"""
import json
import pathlib
import re
import statistics
import sys

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))
from stats import over_seeds, welch  # noqa: E402  (results/stats.py)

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
