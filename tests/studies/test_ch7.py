"""study ch7: the experiment scenarios, the claims as data, the command line; the 120 s hovers
of issue 17 in a slow test."""

import json

import numpy as np
import pytest

from aerialftc.cli import main
from aerialftc.controllers import preset
from aerialftc.scenario import resolve_gains
from aerialftc.studies import claims as cl
from aerialftc.studies.ch7 import SETS, ch7_claims, experiment_scenario, run_ch7
from aerialftc.studies.claims import FAILS, HOLDS, NOT_RUN, PARTLY
from aerialftc.vehicles import CRAZYFLIE, CRAZYFLIE_AM, CRAZYFLIE_AM_F2015, CRAZYFLIE_F2015


def test_thesis_rotors_and_gains():
    exps = {e.id: e for e in SETS["thesis"]}
    assert {k: exps[k].rotor for k in exps} == {
        "7.3.1": 3, "7.3.2": 2, "7.3.3": 2, "7.3.5": 2, "7.4.1": 4, "7.4.2": 1, "7.4.4": 2,
    }  # fmt: skip
    assert exps["7.3.5"].fdd == exps["7.4.4"].fdd == "nn"
    s = experiment_scenario(exps["7.3.3"], "AISMC_p")
    assert s.structure == "crazyflie" and s.fdd == "perfect" and s.vehicle is CRAZYFLIE
    assert s.faults[0].rotor == 2
    np.testing.assert_array_equal(resolve_gains(s).eta_alpha, preset("table7.2/AISMC_p").eta_alpha)
    s = experiment_scenario(exps["7.4.1"], "AISMC_r")
    assert s.vehicle is CRAZYFLIE_AM and s.mission.arm_cycles and s.faults[0].rotor == 4
    np.testing.assert_array_equal(resolve_gains(s).r0_m, preset("table7.3/AISMC_r").r0_m)
    s = experiment_scenario(exps["7.4.2"], "Mellinger")
    assert s.controller == "Mellinger" and s.gains_preset == ""
    inertia = {e.id: e for e in SETS["inertia"]}
    s = experiment_scenario(inertia["hover120-am-f2015"], "AISMC_p")
    assert s.vehicle is CRAZYFLIE_AM_F2015 and s.duration == 120.0


def test_variant_inertias_are_physical_and_the_tables_are_not():
    # a rigid body has I_zz <= I_xx + I_yy (triangle inequality of the principal moments)
    for v in (CRAZYFLIE, CRAZYFLIE_AM):
        assert v.I_zz > v.I_xx + v.I_yy
    for v in (CRAZYFLIE_F2015, CRAZYFLIE_AM_F2015):
        assert v.I_zz <= v.I_xx + v.I_yy
        assert v.gains_vehicle in ("CRAZYFLIE", "CRAZYFLIE_AM")


def _row(exp, ctrl, pos, iae=0.0, ifap=0.0, status="completed"):
    r = {"experiment": exp, "controller": ctrl, "status": status}
    for d in ("X", "Y", "Z", "roll", "pitch", "yaw"):
        r[f"max_e_f_{d}"] = pos
        r[f"IAE_f_{d}"] = iae
        r[f"IFAP_{d}"] = ifap
        r[f"IFAP_all_frames_{d}"] = ifap
    return r


def _verdicts(rows):
    return {c["id"]: c for c in ch7_claims(rows)}


def test_claim_rules():
    """The Chapter 7 rules of aerialftc.studies.claims (part "ch7") on hand-made flight rows."""
    rows = [
        _row("7.3.2", "AISMC_p", 0.05, iae=1.0), _row("7.3.3", "AISMC_p", 0.02),
        _row("7.3.2", "AISMC_r", 0.04, iae=1.0), _row("7.3.3", "AISMC_r", 0.05),
        _row("7.3.2", "Mellinger", 0.06, iae=2.0), _row("7.3.3", "Mellinger", 0.01),
        _row("7.3.1", "ISMC", 0.0, ifap=3.0), _row("7.3.1", "ISMC_h", 0.0, ifap=1.0),
        _row("7.3.5", "AISMC_p", 0.03, iae=0.5), _row("7.3.5", "Mellinger", 0.2, iae=0.4),
    ]  # fmt: skip
    v = _verdicts(rows)
    assert set(v) == {c.id for c in cl.all_claims() if c.part == "ch7"}
    # perfect FDD better for 2 of 3 controllers (AISMC_r: 0.05 > 0.04): at least half, partly
    assert v["ch7-perfect-beats-passive"]["status"] == PARTLY
    assert "AISMC_r 0.05 vs 0.04 m" in v["ch7-perfect-beats-passive"]["measured"]
    assert v["ch7-aismc-beat-mellinger"]["status"] == HOLDS  # 1.0 + 1.0 + 1.0 < 2.0 · 3
    assert v["ch7-ismc-h-chatter"]["status"] == HOLDS  # IFAP pitch 1 < 3
    assert v["ch7-nn-aismc-beat-mellinger"]["status"] == FAILS  # 1.5 > 1.2
    # AISMC_p 0.03 < 0.05 but Mellinger 0.2 > 0.06: one of two, half, partly
    assert v["ch7-nn-beats-passive"]["status"] == PARTLY
    assert v["ch7-perfect-beats-nn"]["status"] == HOLDS  # 0.02 < 0.03, 0.01 < 2
    assert v["ch7-am-perfect-beats-passive"]["status"] == NOT_RUN  # 7.4 not flown
    assert all(c["seeds"] == [c["status"]] for c in v.values())
    json.dumps(list(v.values()))  # plain data


def test_claim_rules_crashed_flights_lose():
    """A flight that did not complete loses its comparison: never wins, never vanishes."""
    rows = [
        _row("7.3.2", "AISMC_p", 0.05, iae=1.0), _row("7.3.3", "AISMC_p", 0.0, status="crashed"),
        _row("7.3.1", "ISMC", 0.0, ifap=3.0), _row("7.3.1", "ISMC_h", None, ifap=None,
                                                     status="crashed"),
        _row("7.3.2", "Mellinger", 0.06, iae=2.0, status="diverged"),
        _row("7.3.2", "AISMC_r", 0.0, iae=None, status="crashed"),
    ]  # fmt: skip
    v = _verdicts(rows)
    assert v["ch7-perfect-beats-passive"]["status"] == FAILS  # the crashed active flight lost
    assert "AISMC_p inf vs 0.05 m" in v["ch7-perfect-beats-passive"]["measured"]
    # a crashed ISMC_h never "has less chattering" (its missing IFAP is not 0)
    assert v["ch7-ismc-h-chatter"]["status"] == FAILS
    assert "ISMC_h failed" in v["ch7-ismc-h-chatter"]["measured"]
    # AISMC_p beats a diverged Mellinger, the crashed AISMC_r loses even so: one of two
    assert v["ch7-aismc-beat-mellinger"]["status"] == PARTLY
    rows[2] = _row("7.3.1", "ISMC", 0.0, status="crashed")
    rows[3] = _row("7.3.1", "ISMC_h", 0.1, ifap=5.0)
    assert _verdicts(rows)["ch7-ismc-h-chatter"]["status"] == HOLDS  # the ISMC crashed


def test_claim_rules_nothing_flown_after_the_fault_is_not_run():
    """Flights that end before the fault (max_e_f and IAE_f None): every claim not run, with
    the reason, never "does not hold" nor "holds"."""
    rows = [_row(e, c, None, iae=None, ifap=0.0) for e, c in (
        ("7.3.1", "ISMC"), ("7.3.1", "ISMC_h"), ("7.3.2", "AISMC_p"), ("7.3.2", "Mellinger"),
        ("7.3.3", "AISMC_p"), ("7.3.3", "Mellinger"), ("7.3.5", "AISMC_p"),
        ("7.3.5", "Mellinger"), ("7.4.1", "AISMC_p"), ("7.4.2", "AISMC_p"), ("7.4.4", "AISMC_p"))]
    v = _verdicts(rows)
    assert {c["status"] for c in v.values()} == {NOT_RUN}, v
    assert "nothing flown after the fault" in v["ch7-perfect-beats-passive"]["measured"]
    assert "not both flown past the fault" in v["ch7-ismc-h-chatter"]["measured"]


def test_rerun_reuses_only_flights_of_the_same_settings(tmp_path, capsys):
    """A rerun into the same folder reuses a flight only when its settings_key matches:
    another --duration flies again (the old 0.5 s rows were reused before issue 25)."""
    def lines():
        return (tmp_path / "flights.jsonl").read_text().count("\n")

    rows = run_ch7(tmp_path, duration=0.3, controllers=["ISMC_h"])
    assert [(r["experiment"], r["duration"]) for r in rows] == [("7.3.1", 0.3)]
    assert rows[0]["max_e_f_Z"] is None and rows[0]["IAE_f_Z"] is None  # the fault is at 15 s
    assert "1 to fly" in capsys.readouterr().out and lines() == 1
    again = run_ch7(tmp_path, duration=0.3, controllers=["ISMC_h"])
    assert again == rows and lines() == 1
    assert "1 flights reused, 0 to fly" in capsys.readouterr().out
    other = run_ch7(tmp_path, duration=0.4, controllers=["ISMC_h"])
    assert other[0]["duration"] == 0.4 and lines() == 2
    assert "with other settings before: flown again" in capsys.readouterr().out
    claims = json.loads((tmp_path / "claims.json").read_text())
    assert {c["status"] for c in claims} == {NOT_RUN}


@pytest.mark.parametrize("argv", [["--workers", "0"], ["--duration", "-1"], ["--set", "nope"]])
def test_bad_arguments_exit_2(argv, tmp_path, capsys):
    try:
        rc = main(["study", "ch7", "--out", str(tmp_path), *argv])
    except SystemExit as stop:  # argparse's own errors
        rc = stop.code
    assert rc == 2
    assert capsys.readouterr().err.count("\n") == 1


@pytest.mark.slow
def test_hover120_every_controller_holds(tmp_path):
    """Issue 17: with the Crazyflie structure, every controller of 7.3 and Mellinger hold a
    120 s hover with the R3 fault (Table 7.2), and the 7.4 controllers the AM's with the arm
    moving (Table 7.3). About half an hour on 2 cores."""
    rows = run_ch7(tmp_path, ("hover120",), workers=2, progress=False)
    assert len(rows) == 10
    for r in rows:
        assert r["status"] == "completed", r
        assert max(r[f"max_e_f_{d}"] for d in ("X", "Y", "Z")) < 0.25, r


def test_report_part_small_budget(tmp_path):
    """The "ch7" part of ``aerialftc report`` on one short flight: its table, figure and the
    Chapter 7 claims (not run where a comparison was not flown); the quick budget and the
    shipped neural FDDs decide reuse."""
    from aerialftc.studies.report_parts import PARTS, Budget

    part = next(p for p in PARTS if p.name == "ch7")
    quick, full = part.settings(True), part.settings(False)
    assert quick["duration"] < 30.0 and full["duration"] is None
    assert all(quick["fdd_models"].values())  # both shipped models hashed
    settings = {**quick, "duration": 1.5, "t_fault": 1.0, "controllers": ["ISMC_h"]}
    res = part.run(tmp_path, settings, Budget(log=lambda s: None))
    assert [(r["experiment"], r["controller"], r["status"]) for r in res["rows"]] == [
        ("7.3.1", "ISMC_h", "completed")
    ]
    table = res["tables"][0]
    row = dict(zip(table["columns"], table["rows"][0], strict=True))
    assert 0.0 < row["max_position_error_m"] < 0.05  # 0.5 s after a 20 % PWM loss on R3
    assert res["figures"] == ["7.3.1_errors.png"] and (tmp_path / "7.3.1_errors.png").is_file()
    assert {c["status"] for c in res["claims"]} == {NOT_RUN}
    json.dumps(res)
