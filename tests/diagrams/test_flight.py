"""The passive-FTC diagram end to end: hover, the fault's timing, statuses, the fly command."""

import json
import math

import numpy as np
import pytest

from aerialftc.cli import main
from aerialftc.diagrams.flight import FlightLog, simulate
from aerialftc.scenario import ScenarioError, load_scenario, scenario_from_mapping
from aerialftc.systems.rotors import RotorFault

HOVER = {
    "vehicle": "CRAZYFLIE",
    "duration": 6.0,
    "controller": {"name": "ISMC_h"},
    "mission": {"waypoints": [[0.0, 0.0, 0.0, 1.0, 0.0], [6.0, 0.0, 0.0, 1.0, 0.0]]},
}


def _hover(**changes):
    data = json.loads(json.dumps(HOVER))
    data.update(changes)
    return scenario_from_mapping(data)


@pytest.fixture(scope="module")
def sample_mission_short():
    """The first 25 s of sample-mission: take-off, X legs, arm cycle, yaw, fault at 23 s."""
    s = load_scenario("sample-mission").replace(duration=25.0)
    return s, simulate(s)


@pytest.mark.parametrize("vehicle", ["CRAZYFLIE", "LARGE_AM"])
def test_ismc_holds_hover_within_1mm_after_5s(vehicle):
    """Started 2 cm and 0.05 rad off, brought to the hover point in 1.5 s, then held."""
    waypoints = [[0.0, 0.02, -0.02, 0.98, 0.05], [1.5, 0.0, 0.0, 1.0, 0.0], [8.0, 0, 0, 1.0, 0]]
    s = _hover(vehicle=vehicle, mission={"waypoints": waypoints}, duration=8.0)
    log = simulate(s)
    assert log.status == "completed"
    late = log.t >= 5.0
    err = log.signals["state"][late, :3] - [0.0, 0.0, 1.0]
    assert np.abs(err).max() < 1e-3


def test_sample_mission_fault_lands_on_time(sample_mission_short):
    s, log = sample_mission_short
    assert log.status == "completed"
    f3 = log.signals["effectiveness"][:, 2]
    k = np.argmax(f3 < 1.0)
    assert log.t[k] == pytest.approx(23.0, abs=s.control_period)
    assert f3[k:].min() == pytest.approx(0.9) and f3[:k].min() == 1.0
    assert np.all(log.signals["effectiveness"][:, [0, 1, 3]] == 1.0)
    # the airframe sees the loss: at the fault sample the speeds are continuous, so rotor 3's
    # thrust k(f ω)² drops to 0.81 of itself and the actual U1 by 0.19 of rotor 3's share
    w, U = log.signals["rotor_speed"], log.signals["control_actual"]
    share3 = w[k - 1, 2] ** 2 / np.sum(w[k - 1] ** 2)
    assert U[k, 0] == pytest.approx(U[k - 1, 0] * (1 - 0.19 * share3), rel=2e-3)
    # the controller answers: once settled in hover again (before the Y leg at 24.5 s) the
    # airframe needs the pre-fault effective speeds, so rotor 3 spins 1/0.9 faster and the
    # others return to where they were (measured: within 0.4 %)
    before = w[(log.t >= 22.0) & (log.t < 22.9)].mean(axis=0)
    after = w[(log.t >= 24.0) & (log.t < 24.45)].mean(axis=0)
    np.testing.assert_allclose(after[2], before[2] / 0.9, rtol=0.01)
    np.testing.assert_allclose(after[[0, 1, 3]], before[[0, 1, 3]], rtol=0.01)


def test_sample_mission_tracks_the_reference(sample_mission_short):
    s, log = sample_mission_short
    e = np.abs(log.tracking_error())
    assert e[:, :3].max() < 0.05  # within 5 cm everywhere, arm cycle and fault included
    arm = log.signals["arm_state"]
    ref = log.signals["joint_reference"]
    mid = np.argmin(np.abs(log.t - 11.8))  # middle of the first arm hold
    np.testing.assert_allclose(arm[mid, :2], s.mission.arm_target, atol=0.05)
    assert np.abs(arm[:, :2] - ref[:, :2]).max() < 0.2


def test_a_hopeless_flight_ends_with_a_status():
    """A 90 % loss on one rotor of the Crazyflie in hover cannot be flown: status, no exception."""
    s = _hover().replace(faults=(RotorFault(1, 0.9, 1.0),))
    log = simulate(s)
    assert log.status in ("crashed", "diverged")
    assert log.sim_time_s < s.duration
    assert np.all(np.isfinite(log.signals["state"]))


def test_flight_log_round_trip(tmp_path, sample_mission_short):
    _, log = sample_mission_short
    log.save(tmp_path / "log.npz")
    back = FlightLog.load(tmp_path / "log.npz")
    assert back.status == log.status
    np.testing.assert_array_equal(back.signals["state"], log.signals["state"])


def test_fly_writes_the_run_directory(tmp_path):
    out = tmp_path / "run"
    rc = main(
        [
            "fly",
            "sample-mission",
            "--duration",
            "3",
            "--fault",
            "3:0.1@1.5",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert rc == 0
    for name in (
        "scenario.toml",
        "summary.json",
        "log.npz",
        "tracking_error.png",
        "control_inputs.png",
        "rotors.png",
        "path.png",
        "arm.png",
    ):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed"
    assert summary["faults"] == [{"rotor": 3, "loss": 0.1, "t": 1.5}]
    for dof in ("X", "Y", "Z", "roll", "pitch", "yaw"):
        d = summary["indices"][dof]
        assert set(d) >= {"IAE_n", "IAE_f", "ITAE", "IACI", "IFAP"}
        assert math.isfinite(d["IAE_n"]) and math.isfinite(d["IAE_f"])
    # the resolved scenario flies again as written
    again = load_scenario(out / "scenario.toml")
    assert again.faults == (RotorFault(3, 0.1, 1.5),)


BAD_TOML = {
    "unknown controller": ('[controller]\nname = "SMC_X"\n', "[controller] name = 'SMC_X'"),
    "negative mass": None,  # via the dataclass, below
    "gain outside bounds": (
        '[controller]\nname = "ISMC_h"\n[controller.gains]\nk1 = [1e9, 1, 1, 1, 1, 1]\n',
        "k1",
    ),
    "malformed TOML": ("duration = = 3\n", "malformed TOML"),
    "fault on rotor 5": ("[[faults]]\nrotor = 5\nloss = 0.1\nt = 1.0\n", "rotor"),
    "loss outside [0, 1)": ("[[faults]]\nrotor = 3\nloss = 1.0\nt = 1.0\n", "loss"),
}
MISSION = "[mission]\nwaypoints = [[0, 0, 0, 1, 0], [2, 0, 0, 1, 0]]\n"


@pytest.mark.parametrize("case", [k for k, v in BAD_TOML.items() if v])
def test_bad_scenarios_exit_2_with_one_line(case, tmp_path, capsys):
    text, needle = BAD_TOML[case]
    path = tmp_path / "bad.toml"
    path.write_text(text + ("" if "mission" in text or "malformed" in case else MISSION))
    rc = main(["fly", str(path), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and err.startswith("aerialftc: error:")
    assert needle in err


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--controller", "NOPE"], "--controller = 'NOPE' is not allowed"),
        (["--duration", "inf"], "--duration = inf is not finite"),
        (["--fault", "5:0.1@2"], "rotor"),
        (["--fault", "3:1.5@2"], "loss"),
        (["--fault", "garbage"], "ROTOR:LOSS@T"),
        (["--seed", "-1"], "seed"),
        (["--fdd", "nn", "--fdd-model", "/no/such/model.npz"], "not found"),
    ],
)
def test_bad_command_line_exits_2(argv, needle, tmp_path, capsys):
    rc = main(["fly", "sample-mission", *argv, "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and needle in err and len(err.splitlines()) == 1


def test_unknown_scenario_and_negative_mass_refused(capsys):
    assert main(["fly", "no-such-scenario", "--quiet"]) == 2
    assert "unknown scenario" in capsys.readouterr().err
    from aerialftc.vehicles import LARGE_AM

    with pytest.raises(ValueError, match="m_Q"):
        LARGE_AM.replace(m_Q=-1.0)
    with pytest.raises(ScenarioError, match="vehicle"):
        scenario_from_mapping({**HOVER, "vehicle": "BLIMP"})


def test_ctrl_c_in_one_advance_to_ends_interrupted():
    """Without a progress bar a flight is one Simulator.AdvanceTo (no chunks); Ctrl-C inside
    it (SIGINT to this process, from a timer thread, 1.5 s into a 382 s flight) still ends the
    flight with status ``interrupted`` and returns what was flown."""
    import os
    import signal
    import threading

    from aerialftc.diagrams.flight import make_ftc_diagram

    scenario = load_scenario("farm-coverage")
    # the kernels compiled (a fresh checkout) or loaded first, so that 1.5 s falls in the flight
    # itself, not in Initialize (CI's fresh environment was interrupted at t = 0 so)
    simulate(make_ftc_diagram(scenario.replace(duration=0.2)))
    built = make_ftc_diagram(scenario)
    # Python's own SIGINT handler, as a user's terminal gives it (a shell's background job,
    # and so a suite run in one, starts with SIGINT ignored)
    handler = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(1.5, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        log = simulate(built, stop_on_interrupt=True)
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, handler)
    assert log.status == "interrupted", log.message
    assert 0.0 < log.sim_time_s < scenario.duration - 1.0
    assert len(log.t) == len(log.signals["state"]) > 0


def test_indices_of_a_diverged_log_end_before_its_non_finite_row():
    """A diverged flight's last logged row can hold the non-finite command that diverged it:
    summary.json's indices are then those of the rows before it (they raised "u contains
    non-finite values", which stopped a whole envelope study), equal to the indices of the log
    cut there."""
    from aerialftc import engine
    from aerialftc.diagrams.report import flight_indices

    s = _hover(duration=2.0)
    log = engine.fly(s)
    cut = {k: np.array(v[:-1]) for k, v in log.signals.items()}
    bad = {k: np.array(v) for k, v in log.signals.items()}
    for name in ("control", "control_actual"):
        bad[name][-1] = np.nan
    ref = flight_indices(FlightLog(log.t[:-1], cut, "diverged", "", log.t[-2], 0.0), s)
    got = flight_indices(FlightLog(log.t, bad, "diverged", "", log.t[-1], 0.0), s)
    assert got == ref and all(math.isfinite(v) for v in got[0]["Z"].values() if v is not None)
