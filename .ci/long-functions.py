#!/usr/bin/env python3
"""Lists the functions of the workspace's Rust sources longer than a limit (80 lines by default).

    .ci/long-functions.py [--limit N] [CRATE_DIR ...]

A function runs from its `fn` line to the line of its closing brace (found by counting braces
outside strings, chars and comments). Test and example code is left out: `tests/`, `examples/`
and `benches/` folders, `tests.rs` files, `#[cfg(test)]` modules (from the attribute to the end of
the file, where this workspace keeps them), and the SIMD tiles of `SIMD_TILES`. Prints
`LINES path:line name`, longest first; exits 1 when any is found.
"""

import argparse
import pathlib
import re
import sys

# The SIMD register tiles of the products: one straight-line body of intrinsics each, the accepted
# exception (docs/architecture.md).
SIMD_TILES = {"nn/src/kernel.rs": {"tile_avx2", "tile_avx512"}}

FN = re.compile(r"^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(async\s+)?(unsafe\s+)?fn\s+(\w+)")


def code_only(line, state):
    """The line without strings, chars and comments; `state` carries an open block comment."""
    out, i = [], 0
    while i < len(line):
        if state["block"]:
            end = line.find("*/", i)
            if end < 0:
                return "".join(out)
            state["block"], i = False, end + 2
        elif line.startswith("//", i):
            break
        elif line.startswith("/*", i):
            state["block"], i = True, i + 2
        elif line[i] == '"':
            j = i + 1
            while j < len(line) and line[j] != '"':
                j += 2 if line[j] == "\\" else 1
            i = j + 1
        elif re.match(r"'(\\.|[^\\'])'", line[i:]):
            i += len(re.match(r"'(\\.|[^\\'])'", line[i:]).group(0))
        else:
            out.append(line[i])
            i += 1
    return "".join(out)


def functions(path):
    lines = path.read_text().splitlines()
    cut = next((k for k, l in enumerate(lines) if l.strip() == "#[cfg(test)]"), len(lines))
    state = {"block": False}
    code = [code_only(l, state) for l in lines[:cut]]
    for start, line in enumerate(code):
        m = FN.match(line)
        if not m:
            continue
        depth, opened = 0, False
        for end in range(start, len(code)):
            depth += code[end].count("{") - code[end].count("}")
            opened = opened or "{" in code[end]
            if opened and depth <= 0:
                yield end - start + 1, start + 1, m.group(6)
                break
            if not opened and code[end].rstrip().endswith(";"):
                break  # a declaration without a body


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--limit", type=int, default=80)
    parser.add_argument(
        "dirs",
        nargs="*",
        default=["rng", "mpe", "nn", "common", "ipc", "actor", "learner", "evaluator", "analysis", "launch", "python"],
    )
    args = parser.parse_args()
    root = pathlib.Path(__file__).resolve().parent.parent
    found = []
    for d in args.dirs:
        for path in sorted((root / d).rglob("*.rs")):
            rel = path.relative_to(root)
            if {"tests", "examples", "benches", "target"} & set(rel.parts[1:]) or rel.name == "tests.rs":
                continue
            for n, line, name in functions(path):
                if n > args.limit and name not in SIMD_TILES.get(str(rel), ()):
                    found.append((n, f"{rel}:{line}", name))
    for n, where, name in sorted(found, reverse=True):
        print(f"{n:4} {where} {name}")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
