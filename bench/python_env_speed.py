#!/usr/bin/env python3
"""Environment steps per second from Python, intentions against mpe2's simple_spread_v3 (run by
bench/python-env.sh, which pins it to one core).

One environment step is one joint step of the 3 agents; E worlds stepped by one call count E steps.
Actions are drawn beforehand (uniform in [0, 1), continuous), so only the environments are timed;
resets are included (every 25 steps, as in training). Rows:

* intentions VecEnv, E = 1, 64, 1024 worlds per call (next-step auto-reset);
* intentions parallel_env, the PettingZoo API (dicts in and out), one world;
* mpe2 simple_spread_v3 parallel_env, E = 1, 64, 1024 environments stepped in a Python loop
  (mpe2 has no vectorised environment; the rate per step does not depend on E).

Each row is timed for --seconds, --repeats times; the best run is reported.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import subprocess
import sys
import time

import numpy as np

import intentions

EP_LEN = 25
BEGIN, END = "<!-- python-bench:begin -->", "<!-- python-bench:end -->"


def timed(step, seconds: float) -> tuple[float, float]:
    """Calls ``step()`` for about ``seconds``; returns the environment steps per wall-clock second
    and per CPU second of this process (the second is what a quiet core gives, when others share it)."""
    done, start, cpu_start = 0, time.perf_counter(), time.process_time()
    while True:
        done += step()
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return done / elapsed, done / max(time.process_time() - cpu_start, 1e-9)


def vec_env(worlds: int):
    env = intentions.VecEnv(worlds, seed=0, max_cycles=EP_LEN)
    env.reset(seed=0)
    pool = np.random.default_rng(0).random((16, worlds, 3, 5), dtype=np.float32)
    state = {"t": 0}

    def step() -> int:
        env.step(pool[state["t"] & 15])
        state["t"] += 1
        return worlds

    return step


def parallel(make):
    env = make()
    env.reset(seed=0)
    agents = list(env.possible_agents)
    pool = np.random.default_rng(0).random((1024, len(agents), 5), dtype=np.float32)
    state = {"t": 0}

    def step() -> int:
        row = pool[state["t"] & 1023]
        env.step({a: row[i] for i, a in enumerate(agents)})
        state["t"] += 1
        if not env.agents:
            env.reset()
        return 1

    return step


def mpe2_env():
    from mpe2 import simple_spread_v3

    return simple_spread_v3.parallel_env(N=3, max_cycles=EP_LEN, continuous_actions=True)


def mpe2_loop(worlds: int):
    steps = [parallel(mpe2_env) for _ in range(worlds)]

    def step() -> int:
        for s in steps:
            s()
        return worlds

    return step


def best(make, seconds: float, repeats: int) -> tuple[float, float]:
    """The best wall-clock and the best CPU-time rate of ``repeats`` timings."""
    step = make()
    runs = [timed(step, seconds) for _ in range(repeats)]
    return max(r[0] for r in runs), max(r[1] for r in runs)


def cpu() -> tuple[str, str]:
    model = "unknown CPU"
    try:
        for line in subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
    except OSError:
        pass
    flags = open("/proc/cpuinfo").read() if os.path.exists("/proc/cpuinfo") else ""
    isa = "AVX-512" if " avx512f" in flags else "AVX2+FMA" if " avx2" in flags and " fma" in flags else "x86-64 baseline"
    return model, f"{platform.machine()} {isa}"


def table(args, rows: list[tuple[str, int, tuple[float, float], tuple[float, float]]]) -> str:
    model, isa = cpu()
    date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    load = os.getloadavg()[0]
    lines = [
        BEGIN,
        f"`bench/python-env.sh --core {args.core} --seconds {args.seconds}`; {model}, {isa}; {date}; "
        f"one core, Python {platform.python_version()}, load average {load:.2f} at the start. "
        "Steps per second of wall-clock time and per CPU second of the benchmark process; the ratio "
        "is intentions / mpe2 per CPU second.",
        "",
        "| environment | worlds per call | intentions steps/s (wall) | intentions steps/CPU-s "
        "| mpe2 simple_spread_v3 steps/s (wall) | mpe2 steps/CPU-s | ratio |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for name, worlds, ours, theirs in rows:
        lines.append(
            f"| {name} | {worlds} | {ours[0]:,.0f} | {ours[1]:,.0f} | {theirs[0]:,.0f} | {theirs[1]:,.0f} "
            f"| {ours[1] / theirs[1]:,.0f}× |"
        )
    lines.append(END)
    return "\n".join(lines)


def write(path: str, block: str) -> None:
    text = open(path).read() if os.path.exists(path) else ""
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        text = head + block + rest.split(END, 1)[1]
    else:
        text = (text.rstrip("\n") + "\n\n" if text.strip() else "") + block + "\n"
    with open(path, "w") as f:
        f.write(text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--core", type=int, default=0)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    mpe2_one = best(lambda: parallel(mpe2_env), args.seconds, args.repeats)
    rows = [("PettingZoo parallel_env (dicts)", 1, best(lambda: parallel(intentions.parallel_env), args.seconds, args.repeats), mpe2_one)]
    for worlds in (1, 64, 1024):
        ours = best(lambda: vec_env(worlds), args.seconds, args.repeats)
        theirs = mpe2_one if worlds == 1 else best(lambda: mpe2_loop(worlds), args.seconds, 1)
        rows.append(("VecEnv (arrays)", worlds, ours, theirs))
        print(f"{worlds:5d} worlds: intentions {ours[1]:,.0f}, mpe2 {theirs[1]:,.0f} steps/CPU-s", file=sys.stderr)
    block = table(args, rows)
    print(block)
    if args.out:
        write(args.out, block)


if __name__ == "__main__":
    main()
