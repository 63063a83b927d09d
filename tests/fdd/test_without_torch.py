"""Without PyTorch (the optional ``train`` extra): every module but the three training ones
imports, flights with the shipped neural FDDs run (six-DoF and Crazyflie firmware structure),
``fdd generate`` works, and ``fdd train`` / ``fdd eval`` / ``fdd ship`` say in one line what to
install (exit 2) and leave nothing behind.

The checks run in one subprocess whose first import finder refuses ``torch``, so any
``import torch`` fails there and these tests run (and can fail) whether or not torch is installed.
"""

import json
import subprocess
import sys

import pytest

NEED_TORCH = {"aerialftc.fdd.networks", "aerialftc.fdd.training", "aerialftc.fdd.evaluate"}
SCRIPT = """
import contextlib, importlib, io, json, pkgutil, sys


class NoTorch:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] == "torch":
            raise ModuleNotFoundError(f"No module named {name!r} (blocked)", name=name)


sys.meta_path.insert(0, NoTorch())
import aerialftc
from aerialftc.cli import main

failed = []
for m in pkgutil.walk_packages(aerialftc.__path__, "aerialftc."):
    try:
        importlib.import_module(m.name)
    except ImportError as err:  # only torch counts (optional extras such as dask do not)
        if (err.name or "").split(".")[0] == "torch":
            failed.append(m.name)
runs = []
for argv in json.loads(sys.argv[1]):
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = main(argv)
    runs.append([rc, err.getvalue()])
print(json.dumps({"failed": failed, "runs": runs}))
"""
COMMANDS = {
    "fly": ["fly", "sample-mission", "--fdd", "nn", "--duration", "1.0", "--out", "run"],
    "fly-cf": ["fly", "cf-hover-fault", "--fdd", "nn", "--duration", "1.0", "--out", "run-cf"],
    "generate": [
        "fdd",
        "generate",
        "--out",
        "d.npz",
        "--flights",
        "1",
        "--fault-free",
        "0",
        "--duration",
        "1.5",
    ],  # fmt: skip
    "train": ["fdd", "train", "--data", "d.npz", "--out", "m.npz"],
    "eval": ["fdd", "eval", "--out", "ev"],
    "ship": ["fdd", "ship", "CRAZYFLIE", "--out", "s.npz"],
    "ship-detector": ["fdd", "ship-detector", "LARGE_AM", "--out", "s.npz"],
}


@pytest.fixture(scope="module")
def no_torch(tmp_path_factory):
    cwd = tmp_path_factory.mktemp("no_torch")
    r = subprocess.run(
        [sys.executable, "-c", SCRIPT, json.dumps(list(COMMANDS.values()))],
        cwd=cwd, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    return cwd, out["failed"], dict(zip(COMMANDS, out["runs"], strict=True))


def test_only_the_training_modules_need_torch(no_torch):
    _, failed, _ = no_torch
    assert set(failed) == NEED_TORCH


def test_flight_with_the_shipped_neural_fdd_and_generate(no_torch):
    cwd, _, runs = no_torch
    for name, run in (("fly", "run"), ("fly-cf", "run-cf")):  # six-DoF and firmware structure
        assert runs[name][0] == 0, runs[name][1]
        assert json.loads((cwd / run / "summary.json").read_text())["status"] == "completed"
    assert runs["generate"][0] == 0, runs["generate"][1]
    assert (cwd / "d.npz").is_file()


@pytest.mark.parametrize("command", ["train", "eval", "ship", "ship-detector"])
def test_training_commands_say_what_to_install(no_torch, command):
    cwd, _, runs = no_torch
    rc, err = runs[command]
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("aerialftc: error: ")
    assert "pip install 'aerialftc[train]'" in lines[0]
    assert not any((cwd / f).exists() for f in ("m.npz", "ev", "s.npz"))
