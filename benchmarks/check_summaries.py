"""Are the flights' numbers unchanged? Every shipped scenario's summary.json against a baseline.

Flies each scenario with the library in this checkout (``aerialftc fly NAME --engine drake``) and
compares every number of its ``summary.json`` (indices, max errors, coverage, sample counts,
sim time, status; not the wall time or the real-time factor) with the same scenario flown by the
library at git ref ``--baseline`` (``git archive`` into a temporary directory, flown in a
subprocess with that directory on ``PYTHONPATH``), or with the summaries already in
``--ref-dir DIR/NAME/summary.json``. Prints the worst relative difference per scenario and exits 1
if any exceeds ``--rtol`` (default 1e-9, issue 14).

Run::

    python benchmarks/check_summaries.py --baseline c4e6239            # all shipped scenarios
    python benchmarks/check_summaries.py --ref-dir /tmp/ref quad-tuning sample-mission
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
IGNORED = {"wall_time_s", "real_time_factor"}


def shipped_scenarios() -> list[str]:
    return sorted(p.stem for p in (REPO / "aerialftc" / "scenarios").glob("*.toml"))


def fly(name: str, pythonpath: Path, out: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(pythonpath))
    cmd = [sys.executable, "-m", "aerialftc.cli", "fly", name, "--out", str(out), "--quiet"]
    subprocess.run(cmd, env=env, check=False, stdout=subprocess.DEVNULL)
    return json.loads((out / "summary.json").read_text())


def leaves(obj, prefix=""):
    """(path, value) of every scalar in a JSON tree."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from leaves(v, f"{prefix}.{k}" if prefix else k)
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from leaves(v, f"{prefix}[{i}]")
    else:
        yield prefix, obj


def compare(new: dict, ref: dict) -> tuple[list[tuple[float, str]], list[str]]:
    """(relative differences, largest first, as (rel, path)), mismatches that are not numbers)."""
    a = dict(leaves(new))
    b = dict(leaves(ref))
    diffs, problems = [], []
    for key in sorted(set(a) | set(b)):
        if key.split(".")[0] in IGNORED:
            continue
        if key not in a or key not in b:
            problems.append(f"{key}: only in {'new' if key in a else 'baseline'}")
            continue
        x, y = a[key], b[key]
        if isinstance(x, bool) or not isinstance(x, int | float) or not isinstance(y, int | float):
            if x != y:
                problems.append(f"{key}: {x!r} != {y!r}")
            continue
        if x == y or (math.isnan(x) and math.isnan(y)):
            continue
        diffs.append((abs(x - y) / max(abs(x), abs(y)), key))
    return sorted(diffs, reverse=True), problems


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenarios", nargs="*")
    p.add_argument("--baseline", default="c4e6239", help="git ref flown for the reference")
    p.add_argument("--ref-dir", help="reference run directories (NAME/summary.json) instead")
    p.add_argument("--rtol", type=float, default=1e-9)
    p.add_argument("--keep", help="keep the run directories under this directory")
    p.add_argument("--show", type=int, default=3, help="largest differences to list")
    a = p.parse_args()
    names = a.scenarios or shipped_scenarios()
    failed = False
    with tempfile.TemporaryDirectory(prefix="check-summaries-") as tmp:
        tmp = Path(a.keep) if a.keep else Path(tmp)
        base = None
        if not a.ref_dir:
            base = tmp / "baseline"
            base.mkdir(parents=True)
            archive = subprocess.Popen(
                ["git", "-C", str(REPO), "archive", a.baseline], stdout=subprocess.PIPE
            )
            subprocess.run(["tar", "-x", "-C", str(base)], stdin=archive.stdout, check=True)
            archive.wait()
        for name in names:
            new = fly(name, REPO, tmp / "new" / name)
            if a.ref_dir:
                ref = json.loads((Path(a.ref_dir) / name / "summary.json").read_text())
            else:
                ref = fly(name, base, tmp / "ref" / name)
            diffs, problems = compare(new, ref)
            worst = diffs[0][0] if diffs else 0.0
            ok = worst <= a.rtol and not problems
            failed |= not ok
            print(f"{name:16} {'ok ' if ok else 'BAD'} worst relative difference {worst:.3g}; "
                  f"{len(diffs)} numbers differ; wall {new['wall_time_s']:.1f} s vs "
                  f"{ref['wall_time_s']:.1f} s", flush=True)  # fmt: skip
            for rel, key in diffs[: a.show]:
                print(f"    {rel:.3g}  {key}")
            for line in problems:
                print(f"    {line}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
