#!/usr/bin/env python3
"""The paper's grid (4 schemes × 5 seeds) on two cores, from the per-run times of a `reproduce` output.

    bench/grid-makespan.py OUT [--cores 2]

Reads OUT/runs/*/summary.json (train_seconds + eval_seconds: the run's training and its final
evaluation, Sheldon grid, probes and readouts, as `reproduce` reports them), takes each scheme's mean
over the runs present, and packs 5 runs of every scheme the way `reproduce` queues them: ensemble
first, then vanilla, shuffle and shared (launch/src/reproduce.rs, longest first), each run starting
on the first free core. Prints the per-run times, the sum (core-seconds) and the makespan.
"""
import argparse
import json
import statistics
import sys
from pathlib import Path

ORDER = ("ensemble", "vanilla", "shuffle", "shared")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="a `reproduce` output folder")
    parser.add_argument("--cores", type=int, default=2)
    parser.add_argument("--seeds", type=int, default=5, help="seeds per scheme of the grid packed")
    args = parser.parse_args()
    per: dict[str, list[float]] = {}
    for summary in sorted(args.out.glob("runs/*/summary.json")):
        s = json.loads(summary.read_text())
        per.setdefault(s["scheme"], []).append(s["train_seconds"] + s["eval_seconds"])
    missing = [s for s in ORDER if s not in per]
    if missing:
        print(f"error: {args.out}: no finished run of {', '.join(missing)}", file=sys.stderr)
        return 1
    for scheme in ORDER:
        times = ", ".join(f"{t:.0f}" for t in per[scheme])
        print(f"{scheme:<9} {times} s a run (training + final evaluation)")
    mean = {scheme: statistics.mean(per[scheme]) for scheme in ORDER}
    free = [0.0] * args.cores
    for scheme in ORDER:
        for _ in range(args.seeds):
            i = free.index(min(free))
            free[i] += mean[scheme]
    total = args.seeds * sum(mean.values())
    print(
        f"grid of {args.seeds} seeds × 4 schemes: {total:.0f} core-seconds; on {args.cores} cores "
        f"{max(free):.0f} s = {max(free) / 60:.1f} min (perfect packing {total / args.cores / 60:.1f} min)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
