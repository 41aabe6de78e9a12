#!/usr/bin/env python3
"""The shuffle scheme with the clean update ordering against the published one: summary.md here.

Reads `runs/shuffle-clean-SEED/eval-final.json` and `eval.csv` of this folder (made by `intentions
train --scheme shuffle --shuffle-ordering clean`, the grid's other flags) and the same files of
`../paper/runs/shuffle-SEED` (the published ordering, reference §3.2), and tabulates per seed and over
seeds (mean, sample std, 95 % Student t interval): all covered with trained partners, with two
Sheldons (the mean of the 9 Sheldon configurations), the Sheldon spread (mean over the trained
agent's rows of best − worst free landmark), collisions, mean minimum distance, and all covered
over the last 20 000 episodes of training (eval.csv, 400 episodes every 1000). Then Welch's test of
clean − published, and of each against the paper's shuffle (0.430 ± 0.076 over 5 runs, its std a
population std). Standard library only.
"""
import csv
import json
import pathlib
import statistics
import sys

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from stats import over_seeds, welch, welch_published  # noqa: E402  (results/stats.py)

PAPER_SHUFFLE = (0.430, 0.076, 5)
PAPER_SHUFFLE_SHELDONS = 0.404


def p_value(p):
    return "< 0.001" if p < 0.001 else f"{p:.3f}"


def run_numbers(run):
    final = json.loads((run / "eval-final.json").read_text())
    rows = final["sheldon"]
    cells = [x for row in rows for x in row]
    with open(run / "eval.csv") as f:
        late = [float(r["all_covered"]) for r in csv.DictReader(f) if int(r["episodes"]) > 80000]
    return {
        "all covered": final["all_covered"],
        "two Sheldons": statistics.fmean(cells),
        "Sheldon spread": statistics.fmean(max(r) - min(r) for r in rows),
        "collisions / episode": final["collisions_per_episode"],
        "mean min distance": final["mean_min_dist"],
        "all covered, training 80–100k": statistics.fmean(late),
    }


def runs(folder, prefix):
    found = {}
    for run in sorted(folder.glob(f"{prefix}-*")):
        if (run / "eval-final.json").exists():
            found[int(run.name.rsplit("-", 1)[1])] = run_numbers(run)
    return found


def main():
    orderings = {
        "clean": runs(HERE / "runs", "shuffle-clean"),
        "published": runs(HERE.parent / "paper" / "runs", "shuffle"),
    }
    quantities = list(next(iter(orderings["clean"].values())).keys())
    lines = [
        "# Shuffle: the clean update ordering against the published one",
        "",
        "Made by `summarise.py` from the runs of this folder (clean) and of results/paper (published),",
        "100 000 episodes each, final evaluation 4000 episodes. Over seeds: mean ± sample std and the",
        "95 % Student t interval; differences: Welch's 95 % interval and two-sided p.",
        "",
    ]
    for name, seeds in orderings.items():
        lines += [f"## {name} ordering", "",
                  "| quantity | " + " | ".join(f"seed {s}" for s in seeds) + " | mean ± std | 95 % interval |",
                  "|---" * (len(seeds) + 3) + "|"]
        for q in quantities:
            xs = [seeds[s][q] for s in seeds]
            m, lo, hi = over_seeds(xs)
            lines.append(f"| {q} | " + " | ".join(f"{x:.3f}" for x in xs)
                         + f" | {m:.3f} ± {statistics.stdev(xs):.3f} | [{lo:.3f}, {hi:.3f}] |")
        lines.append("")
    lines += ["## clean − published", "", "| quantity | difference [95 %] | p |", "|---|---|---|"]
    for q in quantities:
        d, lo, hi, p = welch([v[q] for v in orderings["clean"].values()],
                             [v[q] for v in orderings["published"].values()])
        lines.append(f"| {q} | {d:+.3f} [{lo:+.3f}, {hi:+.3f}] | {p_value(p)} |")
    lines += ["", "## against the paper's shuffle", "",
              f"All covered with trained partners, the paper: {PAPER_SHUFFLE[0]:.3f} ± {PAPER_SHUFFLE[1]:.3f} "
              f"over {PAPER_SHUFFLE[2]} runs (two Sheldons: {PAPER_SHUFFLE_SHELDONS:.3f}).", "",
              "| ordering | ours − paper [95 %] | p |", "|---|---|---|"]
    for name, seeds in orderings.items():
        d, lo, hi, p = welch_published([v["all covered"] for v in seeds.values()], *PAPER_SHUFFLE)
        lines.append(f"| {name} | {d:+.3f} [{lo:+.3f}, {hi:+.3f}] | {p_value(p)} |")
    lines.append("")
    (HERE / "summary.md").write_text("\n".join(lines))


if __name__ == "__main__":
    main()
