#!/usr/bin/env python3
"""The grid's wall time on 2, 4, 8 and 16 cores, packed from the measured per-run times of a
`reproduce` output, as `intentions reproduce` packs it.

    bench/grid-makespan.py [OUT=results/paper] [--cores 2,4,8,16] [--seeds N] [--write docs/performance.md]

Reads OUT/runs/*/summary.json (train_seconds + eval_seconds: a run's training and its final
evaluation, Sheldon grid, probes and readouts, each on one core). With --seeds N, every scheme's
runs are N copies of its mean (a sample grid, bench/grid-time.sh); otherwise the runs themselves.
Packing (launch/src/reproduce/packing.rs): runs in reproduce's queue order (ensemble first, then
vanilla, shuffle, shared), each started when as many cores are free as it takes; a run on two cores
(two learner threads, bit-identical) takes TWO_CORE_FACTOR of its one-core time, read from that file,
and the longest runs take two cores where that ends the grid earlier. Prints a markdown table and,
with --write FILE, puts it between `<!-- grid:begin -->` and `<!-- grid:end -->` of FILE (creating
the file or the block when missing).
"""
import argparse
import json
import re
import statistics
import sys
from datetime import datetime, timezone
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PACKING = REPO / "launch/src/reproduce/packing.rs"
# reproduce's queue: longest scheme first (launch/src/reproduce/plan.rs, relative_cost)
ORDER = ("ensemble", "vanilla", "shuffle", "population", "shared")
BEGIN, END = "<!-- grid:begin -->", "<!-- grid:end -->"


def two_core_factor() -> float:
    match = re.search(r"TWO_CORE_FACTOR: f64 = ([0-9.]+);", PACKING.read_text())
    if not match:
        sys.exit(f"error: {PACKING}: no TWO_CORE_FACTOR")
    return float(match.group(1))


def simulate(durations, widths, cores, factor):
    free = [0.0] * cores
    end = 0.0
    for d, w in zip(durations, widths):
        free.sort()
        w = min(w, cores)
        start = free[w - 1]
        took = d * factor if w >= 2 else d
        for i in range(w):
            free[i] = start + took
        end = max(end, start + took)
    return end


def pack(durations, cores, factor, widen):
    widths = [1] * len(durations)
    best = simulate(durations, widths, cores, factor)
    if widen and cores >= 2:
        for i in sorted(range(len(durations)), key=lambda i: -durations[i]):
            widths[i] = 2
            wider = simulate(durations, widths, cores, factor)
            if wider < best - 1e-9:
                best = wider
            else:
                widths[i] = 1
    return best, sum(1 for w in widths if w == 2)


def runs_of(out: Path, seeds):
    per = {}
    for summary in sorted(out.glob("runs/*/summary.json")):
        s = json.loads(summary.read_text())
        per.setdefault(s["scheme"], []).append((s["seed"], s["train_seconds"] + s["eval_seconds"]))
    if not per:
        sys.exit(f"error: {out}: no runs/*/summary.json (not a finished reproduce output)")
    durations = []
    for scheme in ORDER:
        runs = sorted(per.get(scheme, []))
        if seeds:
            durations += [statistics.mean(t for _, t in runs)] * seeds if runs else []
        else:
            durations += [t for _, t in runs]
    return durations


def table(out: Path, durations, cores_list, factor) -> str:
    total, longest = sum(durations), max(durations)
    lines = [
        f"The grid's wall time on N cores, packed from the per-run times recorded in "
        f"`{out}/runs/*/summary.json` ({len(durations)} runs, {total / 3600:.1f} core-hours, the "
        f"longest run {longest / 60:.0f} min); a run on two cores takes {factor} of its one-core "
        f"time. `bench/grid-makespan.py {out} --write docs/performance.md`, "
        f"{datetime.now(timezone.utc):%Y-%m-%d}.",
        "",
        f"| cores | one core per run | with two-core runs (runs widened) | bound: max(longest × {factor}, core-hours / cores) |",
        "|---:|---:|---:|---:|",
    ]
    for cores in cores_list:
        narrow, _ = pack(durations, cores, factor, False)
        wide, widened = pack(durations, cores, factor, True)
        bound = max(longest * (factor if cores >= 2 else 1), total / cores)
        lines.append(
            f"| {cores} | {narrow / 60:.0f} min | {wide / 60:.0f} min ({widened}) | {bound / 60:.0f} min |"
        )
    return "\n".join(lines) + "\n"


def write_block(path: Path, block: str) -> None:
    text = path.read_text() if path.exists() else "# Performance\n\n"
    new = f"{BEGIN}\n{block}{END}"
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        text = head + new + rest.split(END, 1)[1]
    else:
        text = text.rstrip("\n") + f"\n\n## The grid on N cores\n\n{new}\n"
    path.write_text(text)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, nargs="?", default=Path("results/paper"))
    parser.add_argument("--cores", default="2,4,8,16", help="comma-separated core counts")
    parser.add_argument("--seeds", type=int, default=0, help="pack N runs of every scheme's mean")
    parser.add_argument("--write", type=Path, help="the markdown file whose grid block to replace")
    args = parser.parse_args()
    cores = [int(c) for c in args.cores.split(",") if c]
    if not cores or min(cores) < 1:
        parser.error("--cores: positive core counts, e.g. 2,4,8,16")
    block = table(args.out, runs_of(args.out, args.seeds), cores, two_core_factor())
    print(block, end="")
    if args.write:
        write_block(args.write, block)
        print(f"wrote {args.write}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
