"""Outputs: strict JSON, --out checked before anything is written, run directories written whole
(a rerun replaces, a failing later step or Ctrl-C keeps what was flown)."""

import json
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from aerialftc.cli import main
from aerialftc.outputs import check_out_dir, json_text, safe_name, staged_dir


def _strict_load(text):
    def refuse(name):
        raise ValueError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def test_strict_json_writes_null_and_says_why():
    obj = {"a": math.nan, "b": [1.0, -math.inf, np.float64(2.5)], "c": {"d": np.inf}, "e": 3}
    data = _strict_load(json_text(obj))
    assert data["a"] is None and data["b"] == [1.0, None, 2.5] and data["c"]["d"] is None
    assert data["nonfinite"] == {"a": "nan", "b[1]": "-inf", "c.d": "inf"}
    assert data["e"] == 3
    assert "nonfinite" not in _strict_load(json_text({"x": 1.0}))


def _file(d):
    (d / "f").write_text("x")
    return d / "f"


def _users_folder(d):
    (d / "u").mkdir()
    (d / "u" / "thesis.pdf").write_text("x")
    return d / "u"


@pytest.mark.parametrize(
    "make, needle",
    [
        (lambda d: "", "is empty"),
        (_file, "is a file"),
        (lambda d: _file(d) / "sub", "which is a file"),
        (_users_folder, "not a run"),
    ],
    ids=["empty", "a file", "under a file", "a user's folder"],
)
def test_bad_out_is_refused_and_nothing_is_written(make, needle, tmp_path, capsys):
    out = make(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    rc = main(["fly", "quad-tuning", "--engine", "fast", "--duration", "0.1", "--quiet",
               "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and needle in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == before


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_unwritable_out_is_refused(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(ValueError, match="not writable"):
            check_out_dir(locked / "run")
    finally:
        locked.chmod(0o700)


def test_default_run_directory_stays_inside_runs():
    assert "/" not in safe_name("../../etc/x") and ".." not in safe_name("../../etc/x")
    assert safe_name("") == "run"


def test_staged_dir_is_moved_whole_and_replaces_an_old_run(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "summary.json").write_text("{}")
    (out / "stale.png").write_text("old")
    with staged_dir(out) as tmp:
        assert tmp != out and tmp.parent == out.parent
        (tmp / "summary.json").write_text('{"new": 1}')
        assert (out / "stale.png").exists()  # the old run is intact until the new one is whole
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no partial or old directory left


def test_rerun_replaces_the_old_run_directory(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["--duration", "0.1", "--quiet", "--out", str(out)]
    assert main(["fly", "sample-mission", *argv]) == 0
    assert (out / "arm.png").is_file()
    assert main(["fly", "quad-tuning", "--engine", "fast", *argv]) == 0
    assert not (out / "arm.png").exists()  # no plot of the previous flight
    assert _strict_load((out / "summary.json").read_text())["scenario"] == "quad-tuning"


def test_a_failing_later_step_keeps_the_flight_and_records_the_failure(
    tmp_path, capsys, monkeypatch
):
    import aerialftc.diagrams.report as report

    def broken_plots(*args, **kwargs):  # as the coverage grid on a 1.6 km field used to fail
        raise ValueError("resolution 0.0025 m gives too many grid points for this field")

    monkeypatch.setattr(report, "write_plots", broken_plots)
    out = tmp_path / "run"
    rc = main(["fly", "quad-tuning", "--engine", "fast", "--duration", "0.2", "--quiet",
               "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1
    assert err == [err[0]] and err[0].startswith("aerialftc: error: plots failed")
    summary = _strict_load((out / "summary.json").read_text())
    assert summary["status"] == "completed"
    assert summary["failures"] == {"plots": "ValueError: resolution 0.0025 m gives too many "
                                             "grid points for this field"}  # fmt: skip
    assert (out / "log.npz").is_file() and (out / "scenario.toml").is_file()


def test_ctrl_c_writes_what_was_flown_with_status_interrupted(tmp_path):
    # farm-coverage (382 s of flight); the signal is sent once the progress bar shows flown
    # time, so that it lands in the flight and not in the first compile of the kernels
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    proc = subprocess.Popen(
        [sys.executable, "-m", "aerialftc.cli", "fly", "farm-coverage", "--out", str(out)],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        # a shell's background job ignores SIGINT and its children inherit that: give the
        # command the terminal's default, as a user's Ctrl-C finds it
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    chunks: list[str] = []
    reader = threading.Thread(
        target=lambda: chunks.extend(iter(lambda: proc.stderr.read(64), "")), daemon=True
    )
    reader.start()
    deadline = time.monotonic() + 240
    while not re.search(r"[1-9][0-9.]*/382", "".join(chunks)):  # tqdm: flown/total sim s
        assert proc.poll() is None and time.monotonic() < deadline, "".join(chunks)
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=240)
    reader.join(timeout=10)
    err = "".join(chunks)
    assert proc.returncode == 130, err
    summary = _strict_load((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    assert 0.0 < summary["sim_time_s"] < 380.0
    assert (out / "log.npz").is_file() and (out / "tracking_error.png").is_file()
    assert "Traceback" not in err
