"""`aerialftc limit`: the table of the computed actuator limit."""

import csv
import math

import pytest

from aerialftc.cli import main
from aerialftc.studies.envelope import fault_sets, limit_rows, pair_kind
from aerialftc.vehicles import CRAZYFLIE


def test_limit_command_prints_the_closed_form(capsys, tmp_path):
    out = tmp_path / "limit.csv"
    assert main(["limit", "CRAZYFLIE", "--yaw", "held", "--csv", str(out)]) == 0
    text = capsys.readouterr().out
    expected = 100 * (1 - CRAZYFLIE.hover_omega / CRAZYFLIE.omega_max)
    assert f"{expected:.1f} %" in text
    rows = list(csv.DictReader(out.open()))
    assert [r["rotors"] for r in rows] == ["1", "2", "3", "4"]
    assert float(rows[0]["speed_loss_yaw_held"]) == pytest.approx(expected / 100, abs=1e-9)


def test_pairs_and_kinds():
    sets = fault_sets(pairs=True)
    assert len(sets) == 10
    assert pair_kind((1, 3)) == "diagonal" and pair_kind((1, 4)) == "adjacent"
    rows = limit_rows([CRAZYFLIE], [(1, 2)], yaw_modes=("free",))
    rho = CRAZYFLIE.hover_omega / CRAZYFLIE.omega_max
    assert rows[0]["speed_loss_yaw_free"] == pytest.approx(1 - rho, abs=1e-9)
    assert math.isclose(rows[0]["hover_speed_fraction"], rho)


@pytest.mark.parametrize(
    "argv",
    [
        ["limit", "NOPE"],
        ["limit", "CRAZYFLIE", "--rotor", "7"],
        ["limit", "CRAZYFLIE", "--posture", "0.1"],
        ["limit", "LARGE_AM", "--posture", "9", "0"],
        ["limit", "CRAZYFLIE", "--load-factor", "-2"],
        ["limit", "CRAZYFLIE", "--scenario", "sample-mission"],
    ],
)
def test_bad_arguments_exit_2_with_one_line(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("aerialftc: error:")


def test_envelope_study_against_the_limit(tmp_path, capsys):
    """A Crazyflie hover, rotor 2 and the pair 1+3 at 0 %, 10 % and 55 % speed loss (fast
    engine): no fault flies; 55 % lies beyond even the yaw-free limit (48.2 %), where no rotor
    speeds can give the hover wrench at all, so it cannot survive."""
    import json

    from aerialftc.systems.feasibility import feasibility_limit

    scenario = tmp_path / "hover.toml"
    scenario.write_text(
        'name = "cf-hover"\nvehicle = "CRAZYFLIE"\nduration = 3.0\n[controller]\n'
        'name = "ISMC_h"\n[mission]\nwaypoints = [[0.0, 0.0, 0.0, 1.0, 0.0], '
        "[3.0, 0.0, 0.0, 1.0, 0.0]]\n"
    )
    out = tmp_path / "env"
    argv = ["study", "envelope", str(scenario), "--rotors", "2", "--losses", "0,0.1,0.55",
            "--onsets", "1.0", "--engine", "fast", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    rows = list(csv.DictReader((out / "envelope.csv").open()))
    assert len(rows) == 3 + 6 * 3  # rotor 2, and every pair, at each loss
    by = {(r["rotors"], float(r["loss"])): r for r in rows}
    assert by[("2", 0.0)]["survived"] == "True" and by[("2", 0.0)]["engine"] == "fast"
    assert by[("2", 0.55)]["survived"] == "False"
    assert by[("1+3", 0.55)]["survived"] == "False"
    summary = json.loads((out / "envelope.json").read_text())
    b2 = next(b for b in summary["boundaries"] if b["rotors"] == "2")
    assert b2["limit_yaw_held"] == pytest.approx(feasibility_limit(CRAZYFLIE, [2]).loss)
    assert b2["survived_up_to"] in (0.0, 0.1)
    by_set = {b["rotors"]: b for b in summary["boundaries"]}
    assert by_set["1+3"]["kind"] == "diagonal" and by_set["1+2"]["kind"] == "adjacent"
    # yaw held, every rotor's thrust is fixed by the wrench: a pair has a single rotor's limit
    assert by_set["1+3"]["limit_hover_yaw_held"] == pytest.approx(b2["limit_hover_yaw_held"])
    assert by_set["1+3"]["onset"] == 1.0 and by_set["1+3"]["first_failed"] <= 0.55
    assert (out / "envelope_onset_1.png").is_file()
    # claims.json as every study writes it: a Crazyflie hover is not what the envelope claims
    # are measured on (am-hover-fault), so each is not run and says why, never "does not hold"
    claims = json.loads((out / "claims.json").read_text())
    assert {c["id"] for c in claims} == {"envelope-hover-gap", "envelope-arm-recovery",
                                         "envelope-arm-reactive", "envelope-total-loss"}
    assert all(c["status"] == "not run" and "cf-hover" in c["measured"] for c in claims)
    assert main(["study", "envelope", str(scenario), "--fdd", "psychic"]) == 2
    assert "--fdd" in capsys.readouterr().err
    assert main(["study", "envelope", str(scenario), "--wind", "-3"]) == 2
    assert "--wind" in capsys.readouterr().err


def test_envelope_workers_after_a_fast_flight_give_the_same_rows(tmp_path):
    """--workers 2 in a process whose fast engine already ran (numba's OpenMP threads up): a
    forked pool was killed by GNU OpenMP (the full report's envelope part failed so); the pool
    is spawned, and the rows are those of one process."""
    scenario = tmp_path / "hover.toml"
    scenario.write_text(
        'name = "cf-hover"\nvehicle = "CRAZYFLIE"\nduration = 2.0\n[controller]\n'
        'name = "ISMC_h"\n[mission]\nwaypoints = [[0.0, 0.0, 0.0, 1.0, 0.0], '
        "[2.0, 0.0, 0.0, 1.0, 0.0]]\n"
    )
    rows = {}
    for workers in ("1", "2"):
        out = tmp_path / f"env{workers}"
        argv = ["study", "envelope", str(scenario), "--rotors", "2", "--losses", "0,0.3",
                "--onsets", "1.0", "--no-pairs", "--engine", "fast", "--workers", workers,
                "--out", str(out), "--quiet"]  # fmt: skip
        assert main(argv) == 0
        rows[workers] = [{k: v for k, v in r.items() if "wall" not in k}
                         for r in csv.DictReader((out / "envelope.csv").open())]  # fmt: skip
    assert len(rows["1"]) == 2 and rows["2"] == rows["1"]


def test_flight_limits_of_a_hover_are_the_closed_form_and_a_mission_bounds_them():
    """In hover the post-fault limit is the hover one, 1 − ω_hover/ω_max for the Crazyflie;
    on sample-mission the rest of the flight (legs, arm cycles) can only lower it: no higher
    than the limit at any of its instants (load factor and arm posture there)."""
    import numpy as np

    from aerialftc.scenario import load_scenario
    from aerialftc.schedules import mission_trajectory
    from aerialftc.studies.envelope import arm_posture_at, flight_limits
    from aerialftc.systems.feasibility import feasibility_limit, load_factors
    from aerialftc.vehicles import LARGE_AM

    cf = load_scenario("cf-hover-fault").replace(structure="six_dof", gains={}, gains_preset="")
    lim = flight_limits(cf, (2,), 15.0)
    rho = CRAZYFLIE.hover_omega / CRAZYFLIE.omega_max
    assert lim["hover_held"] == pytest.approx(1 - rho, abs=1e-9)
    assert lim["flight_held"] == pytest.approx(1 - rho, abs=1e-5)
    assert lim["load_factor"] == pytest.approx(1.0, abs=1e-9)

    s = load_scenario("sample-mission")
    lim = flight_limits(s, (1,), 23.0)
    assert lim["hover_held"] == pytest.approx(feasibility_limit(LARGE_AM, [1]).loss, abs=1e-9)
    t = np.arange(23.0, s.duration, 0.01)
    n = load_factors(mission_trajectory(s), t)
    assert lim["load_factor"] == pytest.approx(n.max(), rel=1e-9)
    assert lim["flight_held"] < lim["hover_held"]
    for i in (int(np.argmax(n)), 700, 1500):  # the peak, a leg, the second arm cycle
        q = arm_posture_at(s, float(t[i]))
        bound = feasibility_limit(LARGE_AM, [1], load_factor=float(n[i]), arm_q=q).loss
        assert lim["flight_held"] <= bound + 1e-6


def test_held_posture_and_its_limit():
    """--arm-posture recovery: the arm reaches the posture that unloads the faulted rotor by two
    thirds of the flight and holds it; the limit there is recovery_posture's."""
    import numpy as np

    from aerialftc.scenario import load_scenario
    from aerialftc.studies.envelope import (
        EnvelopeCase,
        arm_posture_at,
        case_scenario,
        held_from,
        study_limits,
    )
    from aerialftc.systems.feasibility import recovery_posture
    from aerialftc.vehicles import LARGE_AM

    s = load_scenario("am-hover-fault")
    assert held_from(s) == pytest.approx(8.0)
    case = EnvelopeCase("perfect", (1,), 0.3, 9.0, "recovery")
    flown = case_scenario(s, case)
    q, lim = recovery_posture(LARGE_AM, (1,))
    for t in (8.0, 9.0, 12.0):
        np.testing.assert_allclose(arm_posture_at(flown, t), q, atol=1e-12)
    np.testing.assert_allclose(arm_posture_at(flown, 0.0), LARGE_AM.arm.stowed)
    limits = study_limits(s, [case, EnvelopeCase("perfect", (1,), 0.3, 9.0)])
    assert limits[("recovery", "1", 9.0)]["hover_held"] == pytest.approx(lim.loss, abs=1e-9)
    assert limits[("scenario", "1", 9.0)]["hover_held"] < lim.loss
    with pytest.raises(ValueError, match="onsets after 8"):
        case_scenario(s, EnvelopeCase("none", (1,), 0.3, 5.0, "recovery"))


def test_reactive_cases_and_their_limit():
    """--arm-posture reactive: the FDD-triggered recovery in the flown scenario (not with the
    FDD none), and the limit drawn for it is the recovery posture's, from the onset on."""
    from aerialftc.scenario import load_scenario
    from aerialftc.studies.envelope import case_scenario, envelope_cases, study_limits
    from aerialftc.systems.arm_recovery import ArmRecoverySpec
    from aerialftc.systems.feasibility import recovery_posture
    from aerialftc.vehicles import LARGE_AM

    cases = envelope_cases(("none", "perfect"), (1,), (0.3,), (9.0,), pairs=False,
                           postures=("scenario", "reactive"), recovery_threshold=0.85,
                           recovery_time=0.8)  # fmt: skip
    assert [(c.fdd, c.posture) for c in cases] == [("none", "scenario"), ("perfect", "scenario"),
                                                   ("perfect", "reactive")]  # fmt: skip
    s = load_scenario("am-hover-fault")
    flown = case_scenario(s, cases[-1])
    assert flown.arm_recovery == ArmRecoverySpec(0.85, 0.8) and flown.fdd == "perfect"
    assert flown.mission == s.mission  # the mission's arm until the FDD reports
    limits = study_limits(s, cases)
    lim = recovery_posture(LARGE_AM, (1,))[1]
    assert limits[("reactive", "1", 9.0)]["hover_held"] == pytest.approx(lim.loss, abs=1e-9)


def _rotor1_hover_rows(tmp_path, loss: float, postures: str) -> dict:
    """posture → row of ``study envelope am-hover-fault`` with the perfect FDD, rotor 1 at
    ``loss``, the ``postures`` side by side (fast engine)."""
    from aerialftc.studies.envelope import read_rows

    out = tmp_path / "env"
    argv = ["study", "envelope", "am-hover-fault", "--fdd", "perfect", "--rotors", "1",
            "--losses", str(loss), "--no-pairs", "--arm-posture", postures,
            "--engine", "fast", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    return {r["posture"]: r for r in read_rows(out / "envelope.csv")}


def test_the_reactive_arm_flies_past_the_stowed_limit(tmp_path):
    """AISMC_ph, perfect FDD, rotor 1 at 32 % speed loss in hover: beyond the stowed arm's
    yaw-held limit (31.6 %). The stowed vehicle fails; with the arm moved when the FDD reports
    the loss (threshold 0.9, 1.5 s move) it completes within 0.2 m (fast engine)."""
    rows = _rotor1_hover_rows(tmp_path, 0.32, "scenario,reactive")
    assert not rows["scenario"]["survived"]
    assert rows["reactive"]["survived"]
    # the row says when the arm moved and for which rotors: at the onset (no delay), rotor 1
    assert rows["reactive"]["arm_moved_at"] == pytest.approx(9.0, abs=1e-9)
    assert rows["reactive"]["arm_rotors"] == "1" and rows["scenario"]["arm_rotors"] == ""
    assert rows["scenario"]["arm_moved_at"] is None
    # the shipped scenario is what the envelope claims are measured on: its claims.json
    # decides those it flew (rotor 1 fails at 32 %: the 2 pp goal does not hold on this grid)
    # and leaves the rest not run (no recovery posture, no reduced-attitude flight)
    import json

    claims = {c["id"]: c for c in json.loads((tmp_path / "env" / "claims.json").read_text())}
    assert claims["envelope-hover-gap"]["status"] == "does not hold"
    assert "rotor 1 none vs 31.6 %" in claims["envelope-hover-gap"]["measured"]
    assert claims["envelope-arm-recovery"]["status"] == "not run"
    assert claims["envelope-total-loss"]["status"] == "not run"
    # a flight that diverges still names the rotors its arm moved for (rotor 1 at 35 %)
    from aerialftc.scenario import load_scenario
    from aerialftc.studies.envelope import EnvelopeCase, fly_case

    row = fly_case(load_scenario("am-hover-fault"),
                   EnvelopeCase("perfect", (1,), 0.35, 9.0, "reactive"), "fast")  # fmt: skip
    assert row["status"] == "diverged" and row["arm_rotors"] == "1"


@pytest.mark.parametrize(
    "extra",
    [["--arm-posture", "sideways"], ["--arm-posture", "9;0"], ["--arm-posture", "recovery",
     "--onsets", "3"], ["--preset", "table6.4/AISMC_rh"], ["--preset", "nope"],
     ["--arm-posture", "reactive"], ["--arm-posture", "reactive", "--fdd", "perfect",
     "--recovery-threshold", "1.5"], ["--arm-posture", "reactive", "--fdd", "perfect",
     "--recovery-time", "0"]],
)  # fmt: skip
def test_envelope_bad_postures_and_presets_exit_2(extra, capsys):
    assert main(["study", "envelope", "am-hover-fault", "--no-pairs", *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("aerialftc: error:")


@pytest.mark.slow
def test_the_recovery_posture_flies_past_the_stowed_limit(tmp_path):
    """AISMC_ph with the perfect FDD, rotor 1 at 34 % speed loss in hover: beyond the stowed
    arm's yaw-held limit (31.6 %), inside the recovery posture's (36.2 %). Flown: the stowed
    vehicle does not survive it, the posed one does (fast engine)."""
    rows = _rotor1_hover_rows(tmp_path, 0.34, "stowed,recovery")
    assert not rows["stowed"]["survived"]
    assert rows["recovery"]["survived"]


def _boundary(fdd, posture, rotors, survived, limit):
    return {"fdd": fdd, "posture": posture, "rotors": rotors, "kind": "single",
            "survived_up_to": survived, "limit_hover_yaw_held": limit,
            "gap_hover_pp": None if survived is None else 100 * (limit - survived)}  # fmt: skip


def test_envelope_claim_rules():
    """The 2 pp goal and the arm's recovery claim on hand-made boundaries that hold and not."""
    from aerialftc.studies import claims as cl

    def res(*rows):
        return {"hover": {"boundaries": list(rows)}}

    gap, arm = cl.decide_envelope_gap, cl.decide_envelope_arm
    ok = res(_boundary("perfect", "scenario", "1", 0.31, 0.316),
             _boundary("perfect", "scenario", "2", 0.29, 0.303),
             _boundary("none", "scenario", "2", 0.10, 0.303),  # passive: not what decides
             _boundary("perfect", "recovery", "1", 0.36, 0.362),
             _boundary("perfect", "recovery", "2", 0.33, 0.341))  # fmt: skip
    assert gap(ok).status == cl.HOLDS and arm(ok).status == cl.HOLDS
    assert "31.0 % vs 31.6 %" in gap(ok).measured
    beyond = res(_boundary("perfect", "scenario", "1", 0.35, 0.316))  # past the limit: within
    assert gap(beyond).status == cl.HOLDS
    half = res(_boundary("perfect", "scenario", "1", 0.31, 0.316),
               _boundary("perfect", "scenario", "2", 0.25, 0.303),
               _boundary("perfect", "recovery", "1", 0.31, 0.362),
               _boundary("perfect", "recovery", "2", 0.34, 0.341))  # fmt: skip
    assert gap(half).status == cl.PARTLY and arm(half).status == cl.PARTLY
    bad = res(_boundary("perfect", "scenario", "1", None, 0.316),
              _boundary("perfect", "recovery", "1", 0.30, 0.362))  # fmt: skip
    assert gap(bad).status == cl.FAILS and arm(bad).status == cl.FAILS
    # no rows: not run, never "does not hold"; nor without the hover part at all
    assert gap(res()).status == cl.NOT_RUN and arm(res()).status == cl.NOT_RUN
    assert gap({}).status == cl.NOT_RUN and arm({"total": {"boundaries": []}}).status == cl.NOT_RUN
    # the arm moved on the FDD's report: its own rows decide, the held posture's do not
    reactive = cl.decide_envelope_arm_reactive
    moved = res(_boundary("perfect", "scenario", "1", 0.31, 0.316),
                _boundary("perfect", "scenario", "2", 0.30, 0.303),
                _boundary("perfect", "recovery", "1", 0.30, 0.362),
                _boundary("perfect", "reactive", "1", 0.32, 0.362),
                _boundary("perfect", "reactive", "2", 0.30, 0.341))  # fmt: skip
    assert reactive(moved).status == cl.PARTLY and arm(moved).status == cl.FAILS
    assert "rotor 1 31.0 % → 32.0 %" in reactive(moved).measured
    assert reactive(ok).status == cl.NOT_RUN  # no reactive rows flown


def test_wind_limit_balances_the_mean_drag():
    """With a mean wind of w along X the hovering vehicle must also hold ½ ρ (C_d A)_x w²
    against it: the thrust is m·g·√(1 + (F/mg)²), and the limit is the one at that load."""
    from aerialftc.scenario import load_scenario
    from aerialftc.studies.envelope import flight_limits, study_scenario
    from aerialftc.systems.feasibility import feasibility_limit
    from aerialftc.vehicles import GRAVITY, LARGE_AM

    s = study_scenario(load_scenario("am-hover-fault"), wind=10.0)
    w = s.wind
    F = 0.5 * w.density * w.drag_areas(LARGE_AM)[0] * 10.0**2
    n = math.sqrt(1.0 + (F / (LARGE_AM.mass * GRAVITY)) ** 2)
    lim = flight_limits(s, (1,), 9.0)
    assert lim["hover_load_factor"] == pytest.approx(n, rel=1e-12)
    assert lim["load_factor"] == pytest.approx(n, rel=1e-9)
    assert lim["hover_held"] == pytest.approx(
        feasibility_limit(LARGE_AM, [1], load_factor=n).loss, abs=1e-9)
    assert lim["hover_held"] < feasibility_limit(LARGE_AM, [1]).loss


def test_report_part_runs_the_envelope(tmp_path):
    """The report's envelope part on a two-flight budget: its table holds the computed limit
    and the claims read its results; 55 % lies past even the yaw-free limit of rotor 2."""
    from aerialftc.studies import claims as cl
    from aerialftc.studies.report_parts import PART_NAMES, Budget, _envelope_settings, _run_envelope
    from aerialftc.systems.feasibility import feasibility_limit
    from aerialftc.vehicles import CRAZYFLIE, LARGE_AM

    assert "envelope" in PART_NAMES
    s = _envelope_settings(True)
    assert s["mission"] is None and s["hover"]["scenario"] == "am-hover-fault"
    s["hover"].update(fdd=["perfect"], rotors=[2], losses=[0.0, 0.55], postures=["scenario"])
    # issue 28's part: rotor 1 lost (100 %) past the switch, against its yaw-free limit, 100 %
    assert s["total"]["reduced_attitude"] and s["total"]["duration"] == 30.0
    s["total"].update(rotors=[1], losses=[0.0, 1.0])
    # the Crazyflies' parts (cf-relaxed-hover, cfam-relaxed-hover as shipped): one rotor each,
    # within 3 pp of its yaw-free limit (48.2 %, 13.8 %)
    assert s["total_cf"]["scenario"] == "cf-relaxed-hover"
    s["total_cf"].update(rotors=[2], losses=[0.0, 0.455])
    s["total_cfam"].update(rotors=[1], losses=[0.0, 0.12])
    res = _run_envelope(tmp_path, s, Budget(quick=True, log=lambda m: None))
    (b,) = res["hover"]["boundaries"]
    assert b["survived_up_to"] == 0.0 and b["first_failed"] == 0.55
    assert b["limit_hover_yaw_held"] == pytest.approx(feasibility_limit(LARGE_AM, [2]).loss)
    assert res["figures"] == ["hover/envelope_onset_9.png", "total/envelope_onset_9.png",
                              "total_cf/envelope_onset_9.png", "total_cfam/envelope_onset_9.png"]
    assert all((tmp_path / f).is_file() for f in res["figures"])
    verdict = cl.decide_envelope_gap(res)
    assert verdict.status == cl.FAILS and "rotor 2 0.0 % vs 30.3 %" in verdict.measured
    (t,) = res["total"]["boundaries"]
    assert t["survived_up_to"] == 1.0 and t["limit_hover_yaw_free"] == pytest.approx(1.0)
    (c,) = res["total_cf"]["boundaries"]
    assert c["survived_up_to"] == 0.455 and c["limit_hover_yaw_free"] == pytest.approx(
        feasibility_limit(CRAZYFLIE, [2], yaw="free").loss)  # fmt: skip
    verdict = cl.decide_envelope_total_loss(res)
    assert verdict.status == cl.HOLDS
    assert all(f"{v}:" in verdict.measured for v in ("LARGE_AM", "CRAZYFLIE", "CRAZYFLIE_AM"))


def test_envelope_total_loss_rule():
    """Issue 28's 3 pp goal against the yaw-free limit, on hand-made boundaries of the
    reduced-attitude part (``res["total"]``): within 3 pp (or beyond the limit) holds, half
    partly, none does not hold; no such part is not run; the passive or nn rows do not decide."""
    from aerialftc.studies import claims as cl

    def row(fdd, rotors, survived, free):
        return {"fdd": fdd, "posture": "scenario", "rotors": rotors, "survived_up_to": survived,
                "limit_hover_yaw_free": free}  # fmt: skip

    rule = cl.decide_envelope_total_loss
    ok = {"total": {"boundaries": [row("perfect", "1", 1.0, 1.0), row("perfect", "2", 0.85, 0.865),
                                   row("perfect", "1+3", 0.9, 0.865), row("nn", "2", 0.3, 0.865)]}}
    assert rule(ok).status == cl.HOLDS and "85.0 % vs 86.5 %" in rule(ok).measured
    half = {"total": {"boundaries": [row("perfect", "1", 1.0, 1.0),
                                     row("perfect", "2", 0.8, 0.865)]}}  # fmt: skip
    assert rule(half).status == cl.PARTLY
    bad = {"total": {"boundaries": [row("perfect", "1", None, 1.0),
                                    row("perfect", "2", 0.5, 0.865)]}}  # fmt: skip
    assert rule(bad).status == cl.FAILS
    assert rule({}).status == cl.NOT_RUN
    assert rule({"total": {"boundaries": [row("nn", "1", 1.0, 1.0)]}}).status == cl.NOT_RUN
    # every vehicle's part decides: the Crazyflies' (total_cf, total_cfam) beside LARGE_AM's
    cf = {"vehicle": "CRAZYFLIE", "boundaries": [row("perfect", "2", 0.455, 0.482)]}
    both = {**ok, "total_cf": cf}
    assert rule(both).status == cl.HOLDS and "CRAZYFLIE: rotors 2 45.5 % vs 48.2 %" in \
        rule(both).measured  # fmt: skip
    short = {**ok, "total_cf": {**cf, "boundaries": [row("perfect", "2", 0.445, 0.482)]}}
    assert rule(short).status == cl.PARTLY  # 3.7 pp short on one of four fault sets
    assert rule({"total_cf": cf}).status == cl.HOLDS  # a study of one vehicle decides on it
    assert "envelope-total-loss" in {c.id for c in cl.ENVELOPE_CLAIMS}
