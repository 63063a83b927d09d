"""``study ch6``: Table 6.1 budgets, the am-tuning scenario, the claims, resume, bad input."""

from __future__ import annotations

import csv
import json
import math
import sqlite3

import numpy as np
import pytest

from aerialftc.cli import main
from aerialftc.controllers import CONTROLLER_NAMES
from aerialftc.scenario import load_scenario
from aerialftc.studies.ch6 import StudySettings, ch6_claims, run_study, table61_generations
from aerialftc.studies.claims import (
    CH6_DOFS,
    CH6_SPECS,
    FAILS,
    HOLDS,
    NOT_RUN,
    PARTLY,
    all_claims,
    ch6_comparisons,
)
from aerialftc.tuning.problem import GainTuningProblem

# a 0.8 s flight with everything the study needs: an arm cycle through CLIK, a fault at 0.4 s
TINY = """
name = "am-tiny"
vehicle = "LARGE_AM"
duration = 0.8
[controller]
name = "ISMC_h"
[[faults]]
rotor = 3
loss = 0.10
t = 0.4
[tuning]
objectives = ["IAE_n", "IAE_f", "IACI", "IFAP"]
initial_spread = 3.0
[mission]
waypoints = [[0.0, 0.0, 0.0, 0.0, 0.0], [0.8, 0.0, 0.0, 0.3, 0.0]]
ee_target = [%s]
arm_cycles = [[0.1, 0.6]]
"""


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "am-tiny.toml"
    path.write_text(TINY % "0.16, 0.0, 0.0")
    return path


def test_table_6_1_generations_by_gains_per_dof():
    # Table 6.1: 3 gains per DoF → 80 generations, … 8 → 130
    expected = {
        "CSMC": 80, "ISMC": 90, "ISMC_h": 100, "ISMC_b": 100, "AISMC_p": 110, "AISMC_ph": 120,
        "AISMC_r": 120, "AISMC_rh": 130, "CSTSMC": 80, "ACSTSMC_t": 100,
    }  # fmt: skip
    assert {c: table61_generations(c) for c in CONTROLLER_NAMES} == expected
    assert StudySettings().budget("AISMC_rh") == (20, 130)
    # 20 × Σ generations per mode: the ~40,000 evaluations of the issue for both modes
    assert 2 * 20 * sum(expected.values()) == 41_200


def test_am_tuning_scenario_is_the_ch6_2_flight():
    s = load_scenario("am-tuning")
    assert s.vehicle.name == "LARGE_AM" and s.vehicle.arm.n_dof == 2
    assert [(f.rotor, f.loss, f.ramp) for f in s.faults] == [(3, 0.10, 0.0)]  # abrupt, Fig 6.7
    assert s.faults[0].t > s.duration / 2  # in the second half
    assert s.mission.ee_target and len(s.mission.arm_cycles) == 1  # CLIK in task space
    wp = s.mission.waypoints
    # the arm cycle lies in the hover above the sample (X leg done, yaw not started)
    c = s.mission.arm_cycles[0]
    hover = wp[(wp[:, 1] == 3.0) & (wp[:, 4] == 0.0)]
    assert hover[0, 0] <= c.t_start and c.t_start + c.duration <= hover[-1, 0]
    assert hover[-1, 0] - hover[0, 0] == pytest.approx(5.6)  # Ch 6.2: a 5.6 s hover
    assert wp[-1, 3] == 0.0 and np.ptp(wp[:, 4]) == pytest.approx(math.pi / 2)  # lands; yaws
    p = GainTuningProblem(s, "AISMC_rh")
    assert p.n_obj == 24 and p.obj_labels[:4] == ["IAE_n_X", "IAE_f_X", "IACI_X", "IFAP_X"]
    assert p.n_var == 8 * 6


# -- the claims ----------------------------------------------------------------------------------
def _rows(values: dict, status: dict | None = None) -> list[dict]:
    """Rows {controller, mode, status, "IAE_f_X": v, ...} from {(controller, mode): v}, every
    DoF/index; ``status`` overrides a row's status ("completed" by default)."""
    labels = [f"{i}_{d}" for i in ("IAE_f", "IFAP", "IACI") for d in CH6_DOFS]
    status = status or {}
    return [{"controller": c, "mode": m, "status": status.get((c, m), "completed")}
            | dict.fromkeys(labels, v) for (c, m), v in values.items()]  # fmt: skip


def _claim(claim_id):
    return next(c for c in all_claims() if c.id == claim_id)


def _res(*seeds):
    """The part's results: one seed per rows list, the rows as both fronts and Drake flights."""
    return {"ch6": {"seeds": [{"seed": k, "front_rows": r, "drake_rows": r}
                              for k, r in enumerate(seeds)]}}  # fmt: skip


_ALL = {(c, m): 1.0 for c in CONTROLLER_NAMES for m in ("passive", "active")}


def test_integral_rule_compares_what_6_3_1_and_6_4_1_compare():
    """ISMC against CSMC only: all six DoFs passive (6.3.1), Z only active (6.4.1); the other
    integral controllers are rows beyond the thesis that decide nothing."""
    integral = _claim("ch6-integral-iae-f")
    assert integral.part == "ch6" and {c.id for c in ch6_claims()} == set(CH6_SPECS)
    assert len(CH6_SPECS["ch6-integral-iae-f"].comparisons()) == 6 + 1
    values = _ALL | {("CSMC", "passive"): 2.0, ("CSMC", "active"): 2.0}
    v = integral.verdict(_res(_rows(values)))
    assert v.status == HOLDS and v.measured.startswith("IAE_f lower in 7/7"), v.measured
    assert v.seeds == (HOLDS,)
    # a wider comparison failing (ISMC_b above CSMC) changes nothing: beyond the thesis
    rows = _rows(values | {("ISMC_b", "passive"): 3.0})
    v = integral.verdict(_res(rows))
    assert v.status == HOLDS
    beyond = next(e for e in v.evidence if e.label.startswith("beyond the thesis"))
    assert not beyond.decides and beyond.status == PARTLY
    # CSMC lower in active Z: 6 of 7, partly; CSMC lower everywhere: does not hold
    assert integral.verdict(_res(_rows(values | {("CSMC", "active"): 0.5}))).status == PARTLY
    both = values | {("CSMC", "active"): 0.5, ("CSMC", "passive"): 0.5}
    assert integral.verdict(_res(_rows(both))).status == FAILS
    # not run: no part, no rows, or the two controllers not tuned
    assert integral.verdict({}).status == NOT_RUN
    assert integral.verdict(_res([])).status == NOT_RUN
    only = _rows({k: v for k, v in values.items() if k[0] not in ("ISMC", "CSMC")})
    assert integral.verdict(_res(only)).status == NOT_RUN
    # the ISMC's run crashed everywhere (an empty front): it loses, never vanishes
    crashed = _rows(values, {("ISMC", "passive"): "no front", ("ISMC", "active"): "no front"})
    v = integral.verdict(_res(crashed))
    assert v.status == FAILS and "0/7" in v.measured
    # ... and a crashed CSMC loses to a measured ISMC
    crashed = _rows(values | {("CSMC", "passive"): 0.1, ("CSMC", "active"): 0.1},
                    {("CSMC", "passive"): "crashed", ("CSMC", "active"): "crashed"})
    assert integral.verdict(_res(crashed)).status == HOLDS


def test_continuous_adaptive_and_active_rules_on_the_thesis_dofs():
    """6.3.2's DoFs for the adaptive continuous pairs (X, Z, roll, pitch, yaw), IACI on Z,
    roll, pitch, yaw, 6.5's two controllers across modes; each on all four outcomes."""
    cont = _claim("ch6-continuous-ifap")
    low = {k: 0.5 for k in _ALL if k[0] in ("ISMC_h", "ISMC_b", "AISMC_rh", "AISMC_ph")}
    assert cont.verdict(_res(_rows(_ALL | low))).status == HOLDS
    # passive Y of the adaptive pairs is beyond the thesis: a higher Y IFAP decides nothing
    rows = _rows(_ALL | low)
    for r in rows:
        if r["mode"] == "passive" and r["controller"] in ("AISMC_rh", "AISMC_ph"):
            r["IFAP_Y"] = 9.0
    assert cont.verdict(_res(rows)).status == HOLDS
    active = {k: v for k, v in low.items() if k[1] == "active"}  # 24 of 46 comparisons
    assert cont.verdict(_res(_rows(_ALL | active))).status == PARTLY
    passive = {k: v for k, v in low.items() if k[1] == "passive"}  # 22 of 46
    assert cont.verdict(_res(_rows(_ALL | passive))).status == FAILS
    assert cont.verdict(_res(_rows(_ALL))).status == FAILS  # equal is not lower
    assert cont.verdict(_res(_rows({("CSMC", "passive"): 1.0}))).status == NOT_RUN
    adaptive = _claim("ch6-adaptive-iaci")
    rows = _rows(_ALL)
    for r in rows:
        if r["controller"] in ("ISMC", "ISMC_h"):
            r.update({"IACI_Z": 2.0, "IACI_roll": 2.0, "IACI_pitch": 2.0, "IACI_yaw": 2.0})
    v = adaptive.verdict(_res(rows))
    assert v.status == HOLDS and "32/32" in v.measured  # X and Y do not count
    assert adaptive.verdict(_res(_rows(_ALL))).status == FAILS
    assert adaptive.verdict(_res(_rows({("CSMC", "active"): 1.0}))).status == NOT_RUN
    active = _claim("ch6-active-iae-f")
    assert len(CH6_SPECS["ch6-active-iae-f"].comparisons()) == 2 * 6  # AISMC_rh, AISMC_ph
    better = {(c, "active"): 0.5 for c in ("AISMC_rh", "AISMC_ph")}
    assert active.verdict(_res(_rows(_ALL | better))).status == HOLDS
    one = {("AISMC_rh", "active"): 0.5}
    assert active.verdict(_res(_rows(_ALL | one))).status == PARTLY
    assert active.verdict(_res(_rows(_ALL))).status == FAILS
    crashed = _rows(_ALL | better, {("AISMC_ph", "active"): "crashed",
                                    ("AISMC_rh", "active"): "no front"})  # fmt: skip
    assert active.verdict(_res(crashed)).status == FAILS
    assert active.verdict(_res(_rows({("CSMC", "active"): 1.0}))).status == NOT_RUN


def test_claims_over_seeds_are_k_of_n_and_drake_is_evidence():
    """'holds in k of N' by the fixed rule (more than half); the picked members' Drake
    flights are a second row that decides nothing, a crashed pick counts there."""
    integral = _claim("ch6-integral-iae-f")
    good = _rows(_ALL | {("CSMC", "passive"): 2.0, ("CSMC", "active"): 2.0})
    bad = _rows(_ALL | {("CSMC", "passive"): 0.5, ("CSMC", "active"): 0.5})
    v = integral.verdict(_res(good, good, bad))
    assert v.status == HOLDS and v.seeds == (HOLDS, HOLDS, FAILS)
    assert v.measured.startswith("holds in 2 of 3")
    assert integral.verdict(_res(good, bad)).status == PARTLY
    assert integral.verdict(_res(bad, bad, good)).status == FAILS
    # fronts hold; the picked ISMC crashed in Drake: the Drake row says so, the claim holds
    crashed = _rows(_ALL | {("CSMC", "passive"): 2.0, ("CSMC", "active"): 2.0},
                    {("ISMC", "passive"): "crashed", ("ISMC", "active"): "crashed"})
    res = {"ch6": {"seeds": [{"seed": 0, "front_rows": good, "drake_rows": crashed}]}}
    v = integral.verdict(res)
    assert v.status == HOLDS
    drake = next(e for e in v.evidence if e.label.startswith("picked members flown in Drake"))
    assert drake.status == FAILS and not drake.decides


def test_reaching_law_evidence_on_the_same_gains():
    """The same-gain rows (ISMC's gains with sgn, tanh, sat) are an evidence row of
    ch6-continuous-ifap; a crashed continuous flight loses."""
    from aerialftc.studies.claims import reaching_law_evidence

    def row(law, v, status="completed"):
        return {"mode": "passive", "seed_index": 0, "controller": law, "status": status,
                **{f"IFAP_{d}": v for d in CH6_DOFS}}  # fmt: skip

    e = reaching_law_evidence([row("ISMC", 2.0), row("ISMC_h", 1.0), row("ISMC_b", 1.0)])
    assert e.status == HOLDS and not e.decides and "ISMC_h passive seed 0 6/6" in e.measured
    e = reaching_law_evidence([row("ISMC", 2.0), row("ISMC_h", 1.0), row("ISMC_b", 3.0)])
    assert e.status == PARTLY
    e = reaching_law_evidence([row("ISMC", 2.0), row("ISMC_h", 0.0, "crashed")])
    assert e.status == FAILS
    assert reaching_law_evidence([row("ISMC", 2.0)]).status == NOT_RUN
    res = _res(_rows(_ALL))
    res["ch6"]["reaching_laws"] = [row("ISMC", 2.0), row("ISMC_h", 1.0)]
    v = _claim("ch6-continuous-ifap").verdict(res)
    assert any(ev.label.startswith("reaching law alone") for ev in v.evidence)
    assert v.status == FAILS  # the evidence row decides nothing


def test_claim_comparisons_skip_missing_and_non_finite_numbers():
    spec = CH6_SPECS["ch6-active-iae-f"]
    rows = [
        {"controller": "AISMC_ph", "mode": "active", "IAE_f_X": 1.0, "IAE_f_Y": float("nan"),
         "IAE_f_Z": 3.0},
        {"controller": "AISMC_ph", "mode": "passive", "IAE_f_X": 2.0, "IAE_f_Y": 1.0,
         "IAE_f_Z": 1.0},
    ]  # fmt: skip
    comps = ch6_comparisons(spec, rows)
    assert len(comps) == 2 * 6  # every controller and DoF is asked for
    measured = {c["dof"]: c["holds"] for c in comps if c["holds"] is not None}
    assert measured == {"X": True, "Z": False}  # Y not finite, roll.. missing, others not run
    v = _claim("ch6-active-iae-f").verdict({"ch6": {"seeds": [{"front_rows": rows}]}})
    assert v.status == PARTLY
    assert v.measured == ("IAE_f lower in 1/2 (10 not run) (AISMC_rh active<passive 0/0 "
                          "(6 not run); AISMC_ph active<passive 1/2 (4 not run))")


# -- the study ---------------------------------------------------------------------------------
def _count(db) -> int:
    with sqlite3.connect(f"file:{db}?mode=ro", uri=True) as con:
        return con.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0]


def test_interrupted_study_resumes_and_reuses_finished_runs(tiny, tmp_path):
    out = tmp_path / "study"
    settings = StudySettings(
        scenario=str(tiny), controllers=("CSMC", "ISMC"), modes=("passive",), pop=2, gens=2,
        engine="fast", quick=True,  # tuned by the fast engine; quick: no plots of each flight
    )  # fmt: skip

    def interrupt_in_ismc(line):  # Ctrl-C once ISMC's first generation is checkpointed
        if line.startswith("ISMC passive: gen 1/2"):
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_study(settings, out, log=interrupt_in_ismc)
    first, second = out / "tuning" / "CSMC-passive", out / "tuning" / "ISMC-passive"
    assert json.loads((first / "run.json").read_text())["engine"] == "fast"  # tuned fast
    assert (first / "history.csv").is_file() and not (second / "history.csv").exists()
    assert _count(first / "evaluations.sqlite") == 4 and _count(second / "evaluations.sqlite") == 2
    stamp = (first / "evaluations.sqlite").stat().st_mtime_ns, (first / "front.csv").read_text()

    tables = run_study(settings, out)
    states = {(r.controller, r.state, r.n_flown) for r in tables["records"]}
    assert states == {("CSMC", "reused", 0), ("ISMC", "resumed", 2)}  # only generation 2 flown
    assert (first / "evaluations.sqlite").stat().st_mtime_ns == stamp[0]
    assert (first / "front.csv").read_text() == stamp[1]
    assert _count(second / "evaluations.sqlite") == 4
    rows = list(csv.DictReader(open(out / "comparison.csv")))
    assert [(r["controller"], r["mode"]) for r in rows] == [
        ("CSMC", "passive"),
        ("ISMC", "passive"),
    ]
    for r in rows:  # the picked member flown through Drake reproduces its tuning objectives
        # Δ engine: the fast engine's tuning objectives of the picked member against the same
        # gains flown through the Drake diagram (two engines, one model: ~1e-9 or better)
        assert r["status"] == "completed" and float(r["max_rel_diff_engine"]) < 1e-9
        flight = out / "flights" / f"{r['controller']}-passive"
        summary = json.loads((flight / "summary.json").read_text())
        assert summary["controller"] == r["controller"] and summary["fdd"] == "none"
        assert float(r["IAE_f_Z"]) == summary["objectives"]["IAE_f_Z"] > 0
    claims = json.loads((out / "claims.json").read_text())
    assert [c["id"] for c in claims] == [c.id for c in ch6_claims()]
    assert all(c["seeds"] == [c["status"]] for c in claims)  # one seed
    # ISMC against CSMC on the six DoFs of 6.3.1 (passive only here: 6.4.1's Z not run),
    # decided on the fronts' minima; the Drake flights are a second row
    fronts = {r["controller"]: r for r in csv.DictReader(open(out / "fronts.csv"))}
    held = sum(float(fronts["ISMC"][f"IAE_f_{d}"]) < float(fronts["CSMC"][f"IAE_f_{d}"])
               for d in CH6_DOFS)  # fmt: skip
    assert claims[0]["measured"] == (f"IAE_f lower in {held}/6 (1 not run) (ISMC<CSMC passive "
                                     f"{held}/6; ISMC<CSMC active 0/0 (1 not run))")
    assert claims[0]["status"] == (PARTLY if held >= 3 else FAILS)  # one not run: never holds
    drake = next(e for e in claims[0]["evidence"] if e["label"].startswith("picked members"))
    held = sum(float(rows[1][f"IAE_f_{d}"]) < float(rows[0][f"IAE_f_{d}"]) for d in CH6_DOFS)
    assert f"ISMC<CSMC passive {held}/6" in drake["measured"] and not drake["decides"]
    assert claims[1]["status"] == NOT_RUN  # no continuous controller in this study
    gains = list(csv.DictReader(open(out / "gains.csv")))
    assert {(g["controller"], g["gain"]) for g in gains} >= {("ISMC", "c2"), ("CSMC", "k1")}
    for name in ("comparison.md", "gains.md", "claims.md", "fig6_IAE_f.png", "fig6_fronts.png"):
        assert (out / name).stat().st_size > 0

    # a third call flies nothing: every run and flight is reused
    flight = out / "flights" / "ISMC-passive" / "summary.json"
    mtime = flight.stat().st_mtime_ns
    again = run_study(settings, out)
    assert all(r.state == "reused" for r in again["records"]) and flight.stat().st_mtime_ns == mtime
    # another budget in the same directory is refused, in one line, exit 2
    argv = ["study", "ch6", "--scenario", str(tiny), "--controllers", "CSMC", "ISMC"]
    argv += ["--modes", "passive", "--quick", "--pop", "3", "--gens", "2", "--out", str(out)]
    assert main(argv) == 2


def test_runs_spread_over_workers_give_the_sequential_study(tiny, tmp_path):
    """--workers 2 tunes the runs side by side, one process (one numba thread) each: every
    run is the run the sequential study makes (same seed, same kernels per particle), so the
    fronts are the same to the bit, and the records come back in the study's order."""
    settings = StudySettings(
        scenario=str(tiny), controllers=("CSMC", "ISMC"), modes=("passive",), pop=4, gens=2,
        engine="fast", quick=True, seeds=2,
    )  # fmt: skip
    one = run_study(settings, tmp_path / "one")
    two = run_study(settings, tmp_path / "two", workers=2)
    assert [r.key for r in two["records"]] == [r.key for r in one["records"]]
    assert all(r.state == "tuned" for r in two["records"])
    for r in one["records"]:
        a = (tmp_path / "one" / "tuning" / r.key / "front.csv").read_text()
        assert a == (tmp_path / "two" / "tuning" / r.key / "front.csv").read_text()
    progress = json.loads((tmp_path / "two" / "progress.json").read_text())
    assert sorted(progress) == sorted(r.key for r in one["records"])


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--controllers", "CSMC", "SMC_X"], "unknown controller 'SMC_X'"),
        (["--modes", "hybrid"], "unknown mode 'hybrid'"),
        (["--workers", "0"], "--workers must be >= 1"),
        (["--seeds", "0"], "--seeds must be >= 1"),
    ],
)
def test_bad_arguments_give_one_line_and_exit_2(extra, message, tmp_path, capsys):
    assert main(["study", "ch6", "--out", str(tmp_path / "s"), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "s").exists()


def test_unreachable_end_effector_target_gives_one_line_and_exit_2(tmp_path, capsys):
    path = tmp_path / "far.toml"
    path.write_text(TINY % "0.5, 0.0, 0.0")  # L1 + L2 = 0.18 m
    assert main(["study", "ch6", "--scenario", str(path), "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert "out of reach" in err and err.count("\n") == 1


def test_a_scenario_without_a_fault_cannot_be_tuned_on_iae_f(tmp_path, capsys):
    path = tmp_path / "nofault.toml"
    text = (TINY % "0.16, 0.0, 0.0").replace("[[faults]]\nrotor = 3\nloss = 0.10\nt = 0.4\n", "")
    path.write_text(text)
    assert main(["study", "ch6", "--scenario", str(path), "--out", str(tmp_path / "s")]) == 2
    assert "_n / _f need a fault" in capsys.readouterr().err


@pytest.mark.slow
def test_quick_study_end_to_end(tmp_path):
    """``study ch6 --quick``: all ten SMCs, passive and active, tuned, picked, flown, decided."""
    out = tmp_path / "ch6"
    code = main(["study", "ch6", "--quick", "--workers", "2", "--out", str(out), "--quiet"])
    rows = list(csv.DictReader(open(out / "comparison.csv")))
    assert len(rows) == 20 and {r["controller"] for r in rows} == set(CONTROLLER_NAMES)
    assert code == (0 if all(r["status"] == "completed" for r in rows) else 1)
    for r in rows:
        run = out / "tuning" / f"{r['controller']}-{r['mode']}"
        assert json.loads((run / "run.json").read_text())["pop"] == 8
        history = list(csv.DictReader(open(run / "history.csv")))
        assert int(history[-1]["n_eval"]) == 8 * 3
        if r["status"] == "completed":  # the Drake flight reproduces the tuning engine's numbers
            assert float(r["max_rel_diff_engine"]) < 1e-3
    claims = {c["id"]: c for c in json.loads((out / "claims.json").read_text())}
    assert set(claims) == set(CH6_SPECS)
    # every controller tuned in both modes: every claim measured on the fronts, one seed
    assert all(c["status"] != NOT_RUN and len(c["seeds"]) == 1 for c in claims.values())
    assert any(e["label"].startswith("reaching law alone")
               for e in claims["ch6-continuous-ifap"]["evidence"])  # fmt: skip
    laws = list(csv.DictReader(open(out / "reaching_laws.csv")))
    assert {(r["mode"], r["controller"]) for r in laws} == {
        (m, c) for m in ("passive", "active") for c in ("ISMC", "ISMC_h", "ISMC_b")}
    gains = list(csv.DictReader(open(out / "gains.csv")))
    assert {g["mode"] for g in gains if g["controller"] == "AISMC_ph"} >= {"Table 6.4"}
