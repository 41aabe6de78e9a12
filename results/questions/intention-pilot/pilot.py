#!/usr/bin/env python3
"""The intention-weight pilot's table and choice (docs/questions.md), from the four grids here.

    python3 results/questions/intention-pilot/pilot.py   # writes summary.md beside it

Rule, fixed before the runs: the largest weight whose mean training reward over the last 10 000
episodes (metrics.csv) is within 10 % of the control's (w = 0).
"""

import csv
import json
import pathlib

HERE = pathlib.Path(__file__).resolve().parent
WEIGHTS = ["0", "0.1", "1", "10"]
WINDOW = 10_000


def row(weight):
    run = HERE / f"w{weight}" / "runs" / "vanilla-6"
    with open(run / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    last = int(rows[-1]["episodes"])
    window = [r for r in rows if int(r["episodes"]) > last - WINDOW]
    reward = sum(float(r["mean_agent_reward"]) for r in window) / len(window)
    summary = json.loads((run / "summary.json").read_text())
    final = summary["evaluation"]
    sheldon = [x for r in final["sheldon"] for x in r]
    others = summary["readout"]["others"]
    return {
        "weight": weight,
        "episodes": last,
        "reward": reward,
        "covered": final["all_covered"],
        "sheldon": sum(sheldon) / len(sheldon),
        "readout_h1": others[1],
    }


def main():
    rows = [row(w) for w in WEIGHTS]
    control = rows[0]["reward"]
    within = [r for r in rows[1:] if r["reward"] >= 1.1 * control]
    chosen = max(within, key=lambda r: float(r["weight"]))["weight"] if within else WEIGHTS[1]
    lines = [
        "# The intention-weight pilot",
        "",
        "Made by `pilot.py` from the four grids of this folder (docs/questions.md): vanilla, seed 6, "
        "50 000 episodes, one grid per weight W in its folder `wW`, made by:",
        "",
        *[
            f"    intentions reproduce --out results/questions/intention-pilot/w{w} --schemes vanilla "
            f"--seeds 1 --first-seed 6 --episodes 50000 --intention-weight {w}"
            for w in WEIGHTS
        ],
        "",
        f"Rule, fixed before the runs: the largest weight whose mean training reward over the last "
        f"{WINDOW} episodes is within 10 % of the control's (w = 0).",
        "",
        "| w | reward, last 10 000 episodes | within 10 % | all covered (final, 4000 episodes) | two Sheldons | h1 readout of the others' landmarks |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        ok = "control" if r["weight"] == "0" else ("yes" if r["reward"] >= 1.1 * control else "no")
        lines.append(
            f"| {r['weight']} | {r['reward']:.2f} | {ok} | {r['covered']:.3f} | "
            f"{r['sheldon']:.3f} | {r['readout_h1']:.3f} |"
        )
    lines += ["", f"**Chosen: w = {chosen}.**", ""]
    (HERE / "summary.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
