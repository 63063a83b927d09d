"""The four tutorials of docs/tutorials/ run to the end (each asserts what it shows), and the
docs' example module is where the docs say. ``.ci/run`` runs the same scripts directly."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TUTORIALS = sorted((ROOT / "docs" / "tutorials").glob("t[0-9]_*.py"))


def test_four_tutorials_and_the_example_module():
    assert [p.name[:2] for p in TUTORIALS] == ["t1", "t2", "t3", "t4"]
    assert (ROOT / "docs" / "tutorials" / "mymod.py").is_file()
    for p in TUTORIALS:  # jupytext percent scripts: a header and cells
        text = p.read_text()
        assert text.startswith("# ---\n# jupyter:") and "# %% [markdown]" in text, p.name


@pytest.mark.slow
@pytest.mark.parametrize("script", TUTORIALS, ids=[p.stem for p in TUTORIALS])
def test_tutorial_runs(script, tmp_path):
    env = {**os.environ, "MPLBACKEND": "Agg", "TMPDIR": str(tmp_path)}
    done = subprocess.run([sys.executable, str(script)], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=900)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
