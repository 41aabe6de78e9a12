"""Blocks of docs/performance.md that belong to one kind of CPU.

A benchmark script that measures this CPU writes its table between
`<!-- NAME:begin KIND -->` and `<!-- NAME:end KIND -->`, KIND being `cpu_kind()`: a run replaces the
block of its own kind and adds a block for a kind not measured before, after the other kinds'
blocks of NAME, so that one CPU's figures never overwrite another's.
"""
import os
import re


def _field(name: str) -> str:
    """Field `name` of the first CPU of /proc/cpuinfo ("unknown" where it has none)."""
    first = open("/proc/cpuinfo").read().split("\n\n", 1)[0]
    match = re.search(rf"^{name}\s*:\s*(.*)$", first, re.M)
    return match.group(1).strip() if match else "unknown"


def vector_flags() -> str:
    """The CPU's vector flags that choose the products' paths, e.g. `avx2 fma`."""
    flags = _field("flags").split()
    return " ".join(f for f in ("avx512f", "avx2", "fma") if f in flags) or "no avx2/avx512"


def cpu_kind() -> str:
    """The model name, family, model and vector flags of the first CPU of /proc/cpuinfo, e.g.
    `AMD EPYC, family 25 model 1, avx2 fma`."""
    name, family, model = _field("model name"), _field("cpu family"), _field("model")
    return f"{name}, family {family} model {model}, {vector_flags()}"


def put_block(doc: str, name: str, kind: str, lines: list) -> None:
    """Writes `lines`, headed by `### KIND`, as the block NAME/KIND of `doc` (created if missing)."""
    begin, end = f"<!-- {name}:begin {kind} -->", f"<!-- {name}:end {kind} -->"
    block = "\n".join([begin, f"### {kind}", "", *lines, end])
    text = open(doc).read() if os.path.exists(doc) else "# Performance\n\n"
    own = re.compile(re.escape(begin) + ".*?" + re.escape(end), re.S)
    ends = list(re.finditer(rf"<!-- {re.escape(name)}:end [^>]*-->", text))
    if own.search(text):
        text = own.sub(lambda _: block, text)
    elif ends:
        at = ends[-1].end()
        text = text[:at] + "\n\n" + block + text[at:]
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    os.makedirs(os.path.dirname(doc) or ".", exist_ok=True)
    open(doc, "w").write(text)
