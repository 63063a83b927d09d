"""study ch7: the experiment scenarios, the claims as data, the command line; the 120 s hovers
of issue 17 in a slow test."""

import json

import numpy as np
import pytest

from aerialftc.cli import main
from aerialftc.controllers import preset
from aerialftc.scenario import resolve_gains
from aerialftc.studies.ch7 import CLAIMS, SETS, evaluate_claims, experiment_scenario, run_ch7
from aerialftc.vehicles import CRAZYFLIE, CRAZYFLIE_AM, CRAZYFLIE_AM_F2015, CRAZYFLIE_F2015


def test_thesis_rotors_and_gains():
    exps = {e.id: e for e in SETS["thesis"]}
    assert {k: exps[k].rotor for k in exps} == {
        "7.3.1": 3, "7.3.2": 2, "7.3.3": 2, "7.4.1": 4, "7.4.2": 1,
    }  # fmt: skip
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


def _row(exp, ctrl, pos, iae=0.0, ifap=0.0):
    r = {"experiment": exp, "controller": ctrl}
    for d in ("X", "Y", "Z", "roll", "pitch", "yaw"):
        r[f"max_e_f_{d}"] = pos
        r[f"IAE_f_{d}"] = iae
        r[f"IFAP_{d}"] = ifap
    return r


def test_claims_are_data_and_evaluated():
    rows = [
        _row("7.3.2", "AISMC_p", 0.05, iae=1.0), _row("7.3.3", "AISMC_p", 0.02),
        _row("7.3.2", "AISMC_r", 0.04, iae=1.0), _row("7.3.3", "AISMC_r", 0.05),
        _row("7.3.2", "Mellinger", 0.06, iae=2.0),
        _row("7.3.1", "ISMC", 0.0, ifap=3.0), _row("7.3.1", "ISMC_h", 0.0, ifap=1.0),
    ]  # fmt: skip
    claims = {c["id"]: c for c in evaluate_claims(rows)}
    assert set(claims) == {c["id"] for c in CLAIMS}
    assert claims["7.3.6-active-beats-passive"]["holds"] is False  # AISMC_r: 0.05 > 0.04
    assert claims["7.3.2-aismc-beat-mellinger"]["holds"] is True
    assert claims["7.3.1-ismc-h-less-chattering"]["holds"] is True
    assert claims["7.4.5-active-beats-passive"]["holds"] is None  # not flown
    json.dumps(list(claims.values()))  # plain data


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
