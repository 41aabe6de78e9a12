"""The example of docs/python.md runs as written."""

import re
import subprocess
import sys

from conftest import REPO


def test_the_example_in_docs_python_md_runs_as_written():
    text = (REPO / "docs" / "python.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) == 1
    done = subprocess.run([sys.executable, "-c", blocks[0]], cwd=REPO, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "h1 of the episode: (25, 3, 128)" in done.stdout
    accuracy, chance = map(float, re.search(r"readout accuracy ([\d.]+), chance ([\d.]+)", done.stdout).groups())
    assert 0.0 <= chance <= 1.0 and 0.0 <= accuracy <= 1.0
