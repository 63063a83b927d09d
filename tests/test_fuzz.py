"""Fuzz the command line (hypothesis): scenario files written from scratch and mutated from the
shipped ones, arguments of the subcommands, sysid logs and tuning stores, and the arguments and
input files of ``study ch6|ch7|envelope``, ``report``, ``limit``, ``replay`` and ``fdd
train|eval`` (one class per command; damaged flight directories and FDD datasets included).

Every case runs ``aerialftc.cli.main`` in this process under an alarm and must end in one of:

- exit 2 with exactly one stderr line ``aerialftc: error: ...`` and nothing left in the case's
  folder (no output, no partial directory);
- exit 0 or 1 (a completed / crashed / diverged / failed flight or a finished command) whose
  outputs load again: a run directory with scenario.toml (loads), summary.json (strict JSON, a
  known status), log.npz; every JSON strict; no ``.partial-`` / ``.old-`` directory left;

never an exception out of ``main`` (a traceback), a hang (the alarm), or a file that does not
load again. Flights are kept cheap by ``--duration`` values of a few control steps (or invalid).

The default run takes a small sample of each class (the commands' light cases each carry one
bad option, so they fail before anything flies); ``pytest -m slow tests/test_fuzz.py`` runs
the full set (>= 1,000 cases; the commands' heavy cases mix good and bad values freely). Set
``AERIALFTC_FUZZ_REPORT=FILE`` to write the outcome counts.
"""

from __future__ import annotations

import atexit
import collections
import contextlib
import datetime
import io
import json
import math
import os
import shutil
import signal
import sqlite3
import string
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aerialftc.cli import main
from aerialftc.scenario import SCHEMA, _toml_string, load_scenario, shipped_scenarios

CASE_LIMIT_S = 300  # s per case: past it the case is a hang
STATUSES = {"completed", "crashed", "diverged", "error"}
FAST = {"max_examples": 4}
SLOW = {"max_examples": 220}
COUNTS: collections.Counter = collections.Counter()
ROOT = Path(__file__).resolve().parents[1] / "aerialftc" / "scenarios"


def _report():
    path = os.environ.get("AERIALFTC_FUZZ_REPORT")
    if path and COUNTS:
        Path(path).write_text(json.dumps({f"{k[0]}|{k[1]}": v for k, v in COUNTS.items()}))


atexit.register(_report)


# -- writing TOML (also what the package never writes: nan, datetimes, odd keys) ---------------
def _key(k) -> str:
    k = str(k)
    return k if k and all(c in string.ascii_letters + string.digits + "_-" for c in k) else (
        _toml_string(k)
    )


def _inline(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf
                                            else repr(v))  # fmt: skip
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, datetime.datetime | datetime.date | datetime.time):
        return v.isoformat()
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_inline(x)}" for k, x in v.items()) + "}"
    return "[" + ", ".join(_inline(x) for x in v) + "]"


def toml_text(data: dict) -> str:
    """TOML of a mapping: tables as [name] (one level), arrays of tables as [[name]]."""
    lines, later = [], []
    for k, v in data.items():
        if isinstance(v, dict):
            later.append(f"[{_key(k)}]")
            later += [f"{_key(a)} = {_inline(b)}" for a, b in v.items()]
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for x in v:
                later.append(f"[[{_key(k)}]]")
                later += [f"{_key(a)} = {_inline(b)}" for a, b in x.items()]
        else:
            lines.append(f"{_key(k)} = {_inline(v)}")
    return "\n".join(lines + later) + "\n"


# -- strategies ----------------------------------------------------------------------------------
ALL_KEYS = sorted({k for t in SCHEMA.values() for k in t} | set(SCHEMA) - {""})
SPECIAL = [0, -1, 1, 2, 3, 4, 5, 3.7, 1e-9, 1e-300, 1e9, 1e308, -1e308, 2**63, math.nan,
           math.inf, -math.inf, 0.002, 0.001, 0.05, 12.0, "3", "0.001", "", "ISMC_h", "PID",
           "perfect", "coverage", "hexagon", "spiral", True, False,
           datetime.datetime(1979, 5, 27, 7, 32), datetime.date(2020, 1, 1)]  # fmt: skip
scalars = (
    st.sampled_from(SPECIAL)
    | st.integers(-(10**20), 10**20)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8)
    | st.booleans()
)
keys = st.sampled_from(ALL_KEYS) | st.text(min_size=1, max_size=8)
values = st.recursive(
    scalars, lambda c: st.lists(c, max_size=6) | st.dictionaries(keys, c, max_size=3),
    max_leaves=12,
)  # fmt: skip
rows5 = st.lists(st.lists(st.floats(-5, 5) | st.sampled_from(SPECIAL), min_size=5, max_size=5),
                 min_size=0, max_size=5)  # fmt: skip


@st.composite
def scratch_scenarios(draw) -> dict:
    """A scenario mapping built key by key from the schema's tables and junk."""
    data = {}
    for table in ("", "controller", "plant", "fdd", "noise", "mission", "tuning"):
        if table and not draw(st.booleans()):
            continue
        names = sorted(SCHEMA[table]) + (sorted(SCHEMA["mission.coverage"]) if table == "mission"
                                         else [])  # fmt: skip
        chosen = draw(st.dictionaries(st.sampled_from(names) | keys, values, max_size=5))
        if table == "mission" and draw(st.booleans()):
            chosen["waypoints"] = draw(rows5)
        if table == "":
            data.update({k: v for k, v in chosen.items() if not isinstance(v, dict)})
        else:
            data[table] = chosen
    for table in ("faults", "disturbances"):
        if draw(st.booleans()):
            names = sorted(SCHEMA[table])
            data[table] = draw(st.lists(st.dictionaries(st.sampled_from(names) | keys, values,
                                                        max_size=5), max_size=3))  # fmt: skip
    return data


SHIPPED = {n: tomllib.loads((ROOT / f"{n}.toml").read_text()) for n in shipped_scenarios()}


def _paths(data, prefix=()):
    for k, v in data.items():
        yield (*prefix, k)
        if isinstance(v, dict):
            yield from _paths(v, (*prefix, k))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for i, x in enumerate(v):
                yield from _paths(x, (*prefix, k, i))


@st.composite
def mutated_scenarios(draw) -> dict:
    """A shipped scenario with one to three keys deleted, misspelt, retyped or rescaled."""
    name = draw(st.sampled_from(sorted(SHIPPED)))
    data = _copy(SHIPPED[name])
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(data))
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = data
        for p in path[:-1]:
            parent = parent[p]
        last = path[-1]
        kind = draw(st.sampled_from(["delete", "typo", "value", "scale", "wrap", "junk"]))
        old = parent[last]
        if kind == "delete":
            del parent[last]
        elif kind == "typo" and isinstance(last, str) and len(last) > 1:
            i = draw(st.integers(0, len(last) - 1))
            parent[last[:i] + last[i + 1 :] + draw(st.sampled_from(["", "s", "x"]))] = parent.pop(
                last
            )
        elif kind == "scale" and isinstance(old, int | float) and not isinstance(old, bool):
            parent[last] = old * draw(st.sampled_from([0, -1, 1e-9, 1e9, 1e300, math.nan, 1.5]))
        elif kind == "wrap":
            parent[last] = draw(st.sampled_from([[old], {"x": old}, str(old)]))
        elif kind == "junk" and isinstance(parent, dict):
            parent[draw(keys)] = draw(values)
        else:
            parent[last] = draw(values)
    return data


def _copy(x):
    if isinstance(x, dict):
        return {k: _copy(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_copy(v) for v in x]
    return x


DURATIONS = ["0.02", "0.004", "1e-9", "0", "-1", "nan", "inf", "1e308", "abc", ""]


# -- running one case ----------------------------------------------------------------------------
class Hang(Exception):
    pass


def _alarm(signum, frame):
    raise Hang(f"case ran past {CASE_LIMIT_S} s")


def run_case(cls: str, argv: list[str], case: Path, inputs: set[str]) -> tuple[int, str]:
    """Run main(argv); check the outcome rules; count it. Returns (rc, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(CASE_LIMIT_S)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = main(argv)
            except SystemExit as exit_:  # argparse
                rc = exit_.code if isinstance(exit_.code, int) else 2
    except Hang:
        COUNTS[cls, "hang"] += 1
        raise AssertionError(f"hang: {argv}") from None
    except BaseException as exc:
        COUNTS[cls, "traceback"] += 1
        raise AssertionError(f"{type(exc).__name__} escaped main for {argv}: {exc}") from exc
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    text = err.getvalue()
    lines = text.strip().splitlines()
    if rc == 2:
        COUNTS[cls, "rejected (exit 2)"] += 1
        assert len(lines) == 1 and lines[0].startswith("aerialftc: error:"), (argv, text)
        left = sorted(p.name for p in case.iterdir() if p.name not in inputs)
        assert not left, f"a rejected command left {left}: {argv} ({lines[0]})"
    else:
        assert rc in (0, 1), (rc, argv, text)
        assert "Traceback" not in text, text
        for line in lines:
            assert line.startswith("aerialftc: error:") or "%" in line or "it/s" in line, text
        COUNTS[cls, "ran (exit 0)" if rc == 0 else "ran, failed (exit 1)"] += 1
    check_outputs(case, inputs)
    return rc, text


def check_outputs(case: Path, inputs=()) -> None:
    """Every output under ``case`` loads again; no partial or old directory is left (the inputs,
    which a case may have damaged on purpose, are not checked)."""
    for p in case.rglob("*"):
        assert ".partial-" not in p.name and ".old-" not in p.name, p
        if p.relative_to(case).parts[0] in inputs:
            continue
        if p.name == "summary.json":
            summary = _strict(p)
            assert summary["status"] in STATUSES | {"interrupted"}, summary["status"]
            assert (p.parent / "scenario.toml").is_file() and (p.parent / "log.npz").is_file()
            load_scenario(p.parent / "scenario.toml")
            with np.load(p.parent / "log.npz", allow_pickle=False) as f:
                assert "t" in f.files or len(f.files)
        elif p.suffix == ".json" and p.is_file() and "input" not in p.name:
            _strict(p)
        elif p.name == "gains.toml" or (p.suffix == ".toml" and p.parent.name.startswith("out")):
            load_scenario(p)


def _strict(path: Path):
    def refuse(name):
        raise AssertionError(f"{path}: non-standard JSON constant {name}")

    return json.loads(path.read_text(), parse_constant=refuse)


def _case_dir(tmp_path_factory, cls) -> Path:
    return tmp_path_factory.mktemp(cls.replace(" ", "-"), numbered=True)


SETTINGS = dict(deadline=None, derandomize=True, database=None,
                suppress_health_check=list(HealthCheck))  # fmt: skip


def _fly_argv(path, draw, case):
    argv = ["fly", str(path), "--quiet", "--duration", draw(st.sampled_from(DURATIONS[:3]))]
    if draw(st.booleans()):
        argv += ["--engine", "fast"]
    return argv + ["--out", str(case / "out")]


# -- the classes -----------------------------------------------------------------------------------
def _scenario_case(tmp_path_factory, cls, data, draw, raw_edit=None):
    case = _case_dir(tmp_path_factory, cls)
    text = toml_text(data)
    if raw_edit is not None:
        text = raw_edit(text)
    path = case / "input.toml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    run_case(cls, _fly_argv(path, draw, case), case, {"input.toml"})
    shutil.rmtree(case, ignore_errors=True)


def _scratch(tmp_path_factory, data):
    _scenario_case(tmp_path_factory, "scenario from scratch", data.draw(scratch_scenarios()),
                   data.draw)  # fmt: skip


def _mutated(tmp_path_factory, data):
    draw = data.draw
    if draw(st.integers(0, 4)) == 0:  # a raw text edit: a line dropped, doubled or garbled
        name = draw(st.sampled_from(sorted(SHIPPED)))
        lines = (ROOT / f"{name}.toml").read_text().splitlines()
        i = draw(st.integers(0, len(lines) - 1))
        how = draw(st.sampled_from(["drop", "double", "garble"]))
        if how == "drop":
            del lines[i]
        elif how == "double":
            lines.insert(i, lines[i])
        else:
            lines[i] = lines[i][: len(lines[i]) // 2] + draw(st.sampled_from(["=", "[", '"', "{"]))
        _scenario_case(tmp_path_factory, "scenario mutated", {}, draw,
                       raw_edit=lambda _t: "\n".join(lines) + "\n")  # fmt: skip
        return
    _scenario_case(tmp_path_factory, "scenario mutated", draw(mutated_scenarios()), draw)


def _opt(draw, name, pool):
    return [name, draw(st.sampled_from(pool))] if draw(st.booleans()) else []


BAD_PATHS = ["", "missing.csv", "afile/sub", "afile"]


@pytest.fixture(scope="module")
def fixtures(tmp_path_factory):
    """Inputs flown or generated once: sysid logs, a small tuning run."""
    d = tmp_path_factory.mktemp("fixtures")
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["sysid", "generate", "rotor", "--out", str(d / "rotor.csv")]) == 0
        assert main(["sysid", "generate", "flight", "--duration", "3",
                     "--out", str(d / "flight.csv")]) == 0  # fmt: skip
        assert main(["tune", "quad-tuning", "--pop", "2", "--gens", "1", "--engine", "fast",
                     "--quiet", "--out", str(d / "run")]) in (0, 1)  # fmt: skip
    return d


def _args(tmp_path_factory, fixtures, data):
    """Arguments of a subcommand drawn from pools of valid and invalid values."""
    draw = data.draw
    case = _case_dir(tmp_path_factory, "arguments")
    (case / "afile").write_text("x")
    num = ["1", "2", "0", "-1", "nan", "inf", "1e308", "abc", "", "3.5"]
    out = draw(st.sampled_from(["out", "out", "out", "afile", "afile/sub", ""]))
    out = str(case / out) if out else ""
    cmd = draw(st.sampled_from(["fly", "sysid rotor", "sysid flight", "sysid generate",
                                "study chatter", "study controllers", "tune", "pick",
                                "fdd generate"]))  # fmt: skip
    argv = cmd.split()
    if cmd == "fly":
        argv += [draw(st.sampled_from(sorted(SHIPPED) + ["nope", str(case / "afile")])),
                 "--quiet", "--duration", draw(st.sampled_from(DURATIONS))]  # fmt: skip
        argv += _opt(draw, "--controller", ["ISMC_h", "PID", "CSMC", "nope", ""])
        argv += _opt(draw, "--fdd", ["none", "perfect", "nn", "bad"])
        argv += _opt(draw, "--fault", ["3:0.1@0.01", "5:0.1@1", "3:1.5@1", "x", "3:nan@1"])
        argv += _opt(draw, "--seed", num)
        argv += _opt(draw, "--engine", ["fast", "drake", "x"])
        argv += ["--out", out]
    elif cmd in ("sysid rotor", "sysid flight"):
        kind = cmd.split()[1]
        log = draw(st.sampled_from([str(fixtures / f"{kind}.csv"), *BAD_PATHS]))
        argv += [log, "--out", out + ".json" if out else ""]
        if kind == "flight":
            argv += _opt(draw, "--mass", ["0.03", *num]) + _opt(draw, "--arm-length", num)
            argv += _opt(draw, "--rotor", [str(case / "afile"), "missing.json"])
            if "--mass" not in argv:
                argv += ["--mass", "0.03"]
        else:
            argv += _opt(draw, "--degree", ["1", "2", "3", "x"])
        argv += _opt(draw, "--plot", [str(case / "plots"), str(case / "afile")])
    elif cmd == "sysid generate":
        # an empty --out stays empty (refused), not ".csv": a file in the working directory
        argv += [draw(st.sampled_from(["rotor", "flight", "x"])), "--out",
                 out + ".csv" if out else ""]  # fmt: skip
        argv += _opt(draw, "--vehicle", ["CRAZYFLIE", "LARGE_AM", "nope"])
        argv += _opt(draw, "--seed", num) + _opt(draw, "--duration", ["1", "2", *num])
    elif cmd.startswith("study"):
        argv += ["--duration", draw(st.sampled_from(DURATIONS)), "--out", out]
        if cmd == "study chatter":
            argv += ["--no-figures", "--quiet"]
            argv += _opt(draw, "--scenario", ["pitch-step", "pitch-chatter", "quad-tuning", "x"])
        else:
            argv += ["--workers", draw(st.sampled_from(["1", "1", "0", "-1", "x"]))]
            argv += ["--controllers", draw(st.sampled_from(["ISMC_h", "PID", "nope"]))]
            argv += _opt(draw, "--scenario", ["sample-mission", "quad-tuning", "x"])
    elif cmd == "tune":
        argv += [draw(st.sampled_from(["quad-tuning", "sample-mission", "x"])), "--quiet",
                 "--engine", "fast", "--out", out,
                 "--pop", draw(st.sampled_from(["1", "2", "0", "-1", "x"])),
                 "--gens", draw(st.sampled_from(["1", "0", "x"]))]  # fmt: skip
        argv += _opt(draw, "--initial-spread", ["3", "0.5", "nan", "inf", "x"])
        argv += _opt(draw, "--algorithm", ["mopso", "nsga2", "x"])
        argv += _opt(draw, "--controller", ["ISMC_b", "ISMC_h", "PID", "x"])
        argv += _opt(draw, "--seed", num)
    elif cmd == "pick":
        argv += [draw(st.sampled_from([str(fixtures / "run"), str(case / "afile"), "missing"]))]
        argv += _opt(draw, "--method", ["thesis", "weighted", "x"])
        argv += _opt(draw, "--weight", ["IAE_Z=1", "IAE_Z=nan", "IAE_Z=-1", "IAE_Z=inf", "x=1",
                                        "IAE_Z"])  # fmt: skip
        argv += _opt(draw, "--keep", ["0.25", "0", "2", "nan"])
        argv += ["--out", out + ".toml" if out else ""]
    else:  # fdd generate
        argv += ["--out", out + ".npz" if out else "", "--stride", "10",
                 "--flights", draw(st.sampled_from(["1", "0", "-1", "x"])),
                 "--duration", draw(st.sampled_from(["0.05", *num]))]  # fmt: skip
        argv += _opt(draw, "--fault-free", ["0", "1", "-1"])
        argv += _opt(draw, "--max-loss", ["0.3", "1.5", "nan"])
        argv += _opt(draw, "--scenario", ["sample-mission", "quad-tuning", "x"])
    run_case("arguments", argv, case, {"afile"})
    shutil.rmtree(case, ignore_errors=True)


TOKENS = ["nan", "inf", "-inf", "", "abc", "1e304", "-1", "0", "1e-300", "65536", "1e9", "☃"]


def _sysid_log(tmp_path_factory, fixtures, data):
    """A generated sysid log with rows dropped, cells replaced, columns renamed, bytes garbled."""
    draw = data.draw
    case = _case_dir(tmp_path_factory, "sysid log")
    kind = draw(st.sampled_from(["rotor", "flight"]))
    lines = (fixtures / f"{kind}.csv").read_text().splitlines()
    for _ in range(draw(st.integers(1, 4))):
        if len(lines) < 2:  # truncated to a header or to nothing: that is the case
            break
        how = draw(st.sampled_from(["cell", "column", "rows", "truncate", "bytes", "scale"]))
        if how == "cell":
            i = draw(st.integers(1, len(lines) - 1))
            cells = lines[i].split(",")
            cells[draw(st.integers(0, len(cells) - 1))] = draw(st.sampled_from(TOKENS))
            lines[i] = ",".join(cells)
        elif how == "column":
            head = lines[0].split(",")
            j = draw(st.integers(0, len(head) - 1))
            head[j] = draw(st.sampled_from(["", head[j] + "x", head[0]]))
            lines[0] = ",".join(head)
        elif how == "rows":
            a = draw(st.integers(1, len(lines) - 1))
            del lines[a : a + draw(st.integers(1, len(lines)))]
        elif how == "truncate":
            lines = lines[: draw(st.integers(0, 12))]
        elif how == "scale":  # one column scaled
            head = lines[0].split(",")
            j = draw(st.integers(0, len(head) - 1))
            f = draw(st.sampled_from([1e300, 1e-300, -1.0, 0.0]))
            for i in range(1, len(lines)):
                cells = lines[i].split(",")
                with contextlib.suppress(ValueError, IndexError):
                    cells[j] = repr(float(cells[j]) * f)
                lines[i] = ",".join(cells)
    payload = ("\n".join(lines) + "\n").encode()
    if draw(st.integers(0, 5)) == 0:
        payload = payload[: len(payload) // 2] + draw(st.binary(min_size=1, max_size=20))
    (case / "input.csv").write_bytes(payload)
    argv = ["sysid", kind, str(case / "input.csv"), "--out", str(case / "out.json")]
    if kind == "flight":
        argv += ["--mass", "0.03"]
    run_case("sysid log", argv, case, {"input.csv"})
    shutil.rmtree(case, ignore_errors=True)


def _store(tmp_path_factory, fixtures, data):
    """A finished tuning run with its store, run.json or checkpoint damaged; resume and pick."""
    draw = data.draw
    case = _case_dir(tmp_path_factory, "tuning store")
    run = case / "run"
    shutil.copytree(fixtures / "run", run)
    target = draw(st.sampled_from(["evaluations.sqlite", "run.json", "checkpoint.pkl",
                                   "scenario.toml", "front.csv"]))  # fmt: skip
    path = run / target
    how = draw(st.sampled_from(["bytes", "truncate", "delete", "json", "sql"]))
    if how == "bytes" and path.exists():
        blob = bytearray(path.read_bytes())
        for _ in range(draw(st.integers(1, 20))):
            if blob:
                blob[draw(st.integers(0, len(blob) - 1))] = draw(st.integers(0, 255))
        path.write_bytes(bytes(blob))
    elif how == "truncate" and path.exists():
        path.write_bytes(path.read_bytes()[: draw(st.integers(0, 64))])
    elif how == "delete":
        path.unlink(missing_ok=True)
    elif how == "json" and target == "run.json":
        settings_ = json.loads(path.read_text())
        settings_[draw(st.sampled_from(sorted(settings_)))] = draw(values)
        path.write_text(json.dumps(settings_, default=str))
    elif how == "sql" and target == "evaluations.sqlite":
        db = sqlite3.connect(path)
        db.execute(draw(st.sampled_from(["DROP TABLE evaluations", "DROP TABLE meta",
                                         "UPDATE evaluations SET x = 'junk'",
                                         "UPDATE evaluations SET f = '[1e999]'"])))  # fmt: skip
        db.commit()
        db.close()
    argv = (["tune", "--resume", str(run), "--quiet"] if draw(st.booleans())
            else ["pick", str(run), "--out", str(case / "gains.toml")])  # fmt: skip
    inputs = {"run"}
    run_case("tuning store", argv, case, inputs)
    shutil.rmtree(case, ignore_errors=True)


# -- the study, report, limit, replay and fdd train/eval commands --------------------------------
# Each option is (flag, good values, bad values); None as a value leaves the option out, a flag
# without values is a switch. A light case (the default run) draws one option from its bad
# values and the others from their good ones, so it fails before anything flies; a heavy case
# (the slow set) draws each option from its bad values one time in six, and commands whose good
# values fly only briefly (limit, envelope, replay, fdd) may then run. ch6, ch7 and report
# always get one bad option: their smallest valid run tunes or flies for minutes.
UNREACHABLE = "tcp://127.0.0.1:1"


def _command_specs(case: Path, fx: Path) -> dict:
    out, bad_out = [str(case / "out")], [str(case / "afile"), str(case / "afile/sub"), ""]
    num_bad = ["0", "-1", "nan", "inf", "x", ""]
    return {
        "limit": (["limit"], [
            (None, ["CRAZYFLIE", "all", "LARGE_AM"], ["nope", ""]),
            ("--rotor", [None, "1", "4"], ["0", "5", "x"]),
            ("--pairs", [None, True], []),
            ("--yaw", [None, "held", "free", "both"], ["x"]),
            ("--load-factor", [None, "1", "1.1"], ["1e308", "2.5", *num_bad]),
            ("--scenario", [None, "cf-hover-fault"], ["nope", str(case / "afile")]),
            ("--pwm", [None, True], []),
            ("--csv", [None, str(case / "out.csv")], bad_out + [str(case)]),
        ], True),
        "study envelope": (["study", "envelope", "--no-pairs", "--quiet"], [
            (None, ["cf-hover-fault"], ["nope", str(case / "afile")]),
            ("--duration", ["0.02", "0.04"], ["1e-9", *num_bad]),
            ("--losses", ["0", "0,0.3"], ["", "1.5", "0.1,0.1", ",", "nan", "x"]),
            ("--rotors", ["1", "2"], ["1.7", "1,1", "", "5"]),
            ("--onsets", ["0.01"], ["5", "-1", "", "nan"]),
            ("--fdd", [None, "none", "perfect"], ["bad", "none,none", ""]),
            ("--engine", [None, "fast", "auto"], ["x"]),
            ("--arm-posture", [None, "scenario"], ["stowed", "x", "", "scenario,scenario"]),
            ("--workers", [None, "1"], ["0", "-1", "x"]),
            ("--scheduler", [None], [UNREACHABLE]),
            ("--wind", [None, "0"], ["-1", "nan", "200"]),
            ("--out", out, bad_out),
        ], True),
        "study ch6": (["study", "ch6", "--quick", "--quiet"], [
            ("--scenario", [None, "am-tuning"], ["nope", str(case / "afile")]),
            ("--controllers", [None, "CSMC"], ["SMC_X", ""]),
            ("--modes", [None, "passive"], ["hybrid"]),
            ("--pop", [None, "2"], ["0", "-1", "x"]),
            ("--gens", [None, "1"], ["0", "x"]),
            ("--seed", [None, "0"], ["-1", "x"]),
            ("--workers", [None, "1"], ["0", "x"]),
            ("--scheduler", [None], [UNREACHABLE]),
            ("--out", out, bad_out),
        ], False),
        "study ch7": (["study", "ch7", "--quiet"], [
            ("--set", [None, "thesis"], ["x"]),
            ("--duration", [None, "0.02"], num_bad),
            ("--workers", [None, "1"], ["0", "-1", "x"]),
            ("--out", out, bad_out),
        ], False),
        "report": (["report", "--quick"], [
            ("--only", [None, "ch2-sysid"], ["nope", ""]),
            ("--workers", [None, "1"], ["0", "-1", "x"]),
            ("--scheduler", [None], [UNREACHABLE]),
            ("--out", out, bad_out),
        ], False),
        "replay": (["replay", "--no-wait"], [
            (None, [str(fx / "flight")], [str(case / "damaged"), str(case / "afile"),
                                          str(case / "missing"), str(case)]),
            ("--html", [None, str(case / "out.html")], [str(case / "afile/sub"), str(case)]),
            ("--from", [None, "0"], ["nan", "1", "x"]),  # the fixture's flight lasts 0.02 s
            ("--to", [None, "0.01", "5"], ["-1", "inf", ""]),
        ], True),
        "fdd train+eval": (["fdd"], [
            (None, ["train", "eval"], ["x"]),
            ("--data", [str(fx / "train.npz")], [str(case / "damaged.npz"),
                                                 str(case / "afile"), str(case / "missing")]),
            ("--test", [None, str(fx / "test.npz")], [str(case / "damaged.npz"),
                                                     str(fx / "train.npz")]),
            ("--structures", ["bank"], ["x", ""]),
            ("--networks", ["feedforward"], ["x", ""]),
            ("--algorithm", ["adam"], ["x"]),
            ("--epochs", ["1"], ["0", "-1", "x"]),
            ("--hidden", ["3", "3,2"], ["0", "", "x", "3,-1"]),
            ("--alpha", [None, "0.02"], ["0", "2", "nan"]),
            ("--out", [str(case / "out")], bad_out),
        ], True),
    }


def _damage(draw, src: Path, dst: Path) -> None:
    """``dst``: a copy of ``src`` (file or run directory) with one file truncated, garbled or
    deleted."""
    if src.is_dir():
        shutil.copytree(src, dst)
        files = sorted(p for p in dst.iterdir() if p.is_file())
        target = draw(st.sampled_from(files))
    else:
        shutil.copyfile(src, dst)
        target = dst
    how = draw(st.sampled_from(["truncate", "garble", "delete"]))
    blob = target.read_bytes()
    if how == "truncate":
        target.write_bytes(blob[: draw(st.integers(0, max(len(blob) - 1, 0)))])
    elif how == "garble":
        i = draw(st.integers(0, max(len(blob) - 1, 0)))
        target.write_bytes(blob[:i] + draw(st.binary(min_size=1, max_size=16)) + blob[i + 8 :])
    else:
        target.unlink()


@pytest.fixture(scope="module")
def command_fixtures(tmp_path_factory):
    """A tiny flight to replay and two tiny FDD datasets (other seeds) to train and score."""
    d = tmp_path_factory.mktemp("command-fixtures")
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["fly", "cf-hover-fault", "--duration", "0.02", "--engine", "fast",
                     "--quiet", "--out", str(d / "flight")]) == 0  # fmt: skip
        for name, seed in (("train", "1"), ("test", "2")):
            assert main(["fdd", "generate", "--flights", "2", "--fault-free", "1", "--duration",
                         "1.1", "--stride", "10", "--seed", seed,
                         "--out", str(d / f"{name}.npz")]) == 0  # fmt: skip
    return d


def _commands(tmp_path_factory, fx, data, *, heavy: bool):
    draw = data.draw
    specs = _command_specs(Path("CASE"), fx)
    cls = draw(st.sampled_from(sorted(specs)))
    case = _case_dir(tmp_path_factory, cls)
    (case / "afile").write_text("x")
    head, options, may_run = _command_specs(case, fx)[cls]
    if cls == "replay":
        _damage(draw, fx / "flight", case / "damaged")
    if cls == "fdd train+eval":
        _damage(draw, fx / "train.npz", case / "damaged.npz")
    forced = None
    if not (heavy and may_run):  # one option from its bad values: a failure before any flight
        forced = draw(st.sampled_from([i for i, (_, _, bad) in enumerate(options) if bad]))
    argv = list(head)
    for i, (flag, good, bad) in enumerate(options):
        # heavy: a bad value one time in six per option, so that some cases are valid throughout
        wrong = i == forced or (heavy and bool(bad) and draw(st.integers(0, 5)) == 0)
        pool = bad if wrong else good
        value = draw(st.sampled_from(pool))
        if value is None:
            continue
        if flag == "--algorithm" and "eval" in argv:
            flag = "--algorithms"
        elif flag in ("--structures", "--networks") and "train" in argv:
            flag = flag.rstrip("s")
        if flag == "--data" and "eval" in argv:
            flag = "--train"
        if flag is None:
            argv.append(value)
        elif value is True:
            argv.append(flag)
        else:
            argv += [flag, value]
    run_case(cls, argv, case, {"afile", "damaged", "damaged.npz"})
    shutil.rmtree(case, ignore_errors=True)


# -- the tests: a fast sample in the default set, the full count in the slow set -------------------
def _make(fn, size, *, fixture=True, slow=False):
    if fixture:

        @settings(**SETTINGS, **size)
        @given(data=st.data())
        def test(tmp_path_factory, fixtures, data):
            fn(tmp_path_factory, fixtures, data)
    else:

        @settings(**SETTINGS, **size)
        @given(data=st.data())
        def test(tmp_path_factory, data):
            fn(tmp_path_factory, data)

    return pytest.mark.slow(test) if slow else test


test_scenarios_from_scratch = _make(_scratch, FAST, fixture=False)
test_scenarios_mutated = _make(_mutated, FAST, fixture=False)
test_arguments = _make(_args, FAST)
test_sysid_logs = _make(_sysid_log, FAST)
test_tuning_stores = _make(_store, FAST)


@settings(**SETTINGS, max_examples=14)
@given(data=st.data())
def test_commands(tmp_path_factory, command_fixtures, data):
    """study ch6/ch7/envelope, report, limit, replay, fdd train/eval: light cases."""
    _commands(tmp_path_factory, command_fixtures, data, heavy=False)


@pytest.mark.slow
@settings(**SETTINGS, max_examples=300)
@given(data=st.data())
def test_slow_commands(tmp_path_factory, command_fixtures, data):
    """The same commands, heavy cases: any mix of good and bad values (short runs included)."""
    _commands(tmp_path_factory, command_fixtures, data, heavy=True)

test_slow_scenarios_from_scratch = _make(_scratch, SLOW, fixture=False, slow=True)
test_slow_scenarios_mutated = _make(_mutated, {"max_examples": 260}, fixture=False, slow=True)
test_slow_arguments = _make(_args, SLOW, slow=True)
test_slow_sysid_logs = _make(_sysid_log, {"max_examples": 160}, slow=True)
test_slow_tuning_stores = _make(_store, {"max_examples": 150}, slow=True)
