"""Altitude-and-attitude control mode, the chatter study's tables, and its edge cases."""

import csv
import tomllib

import numpy as np
import pytest

from aerialftc.cli import main
from aerialftc.controllers import preset
from aerialftc.diagrams.flight import simulate
from aerialftc.scenario import ScenarioError, load_scenario, scenario_from_mapping
from aerialftc.schedules import attitude_trajectory
from aerialftc.studies.chatter import (
    INDEX_COLUMNS,
    STUDIES,
    THESIS_STFT,
    dof_indices,
    error_spans,
    pitch_signals,
    write_csv,
)
from aerialftc.systems.smc import VehicleTerms, initial_state, smc_update
from aerialftc.vehicles import CRAZYFLIE

STEP = {
    "vehicle": "CRAZYFLIE",
    "duration": 2.0,
    "controller": {"name": "CSMC", "preset": "table4.1/CSMC_1"},
    "mission": {
        "waypoints": [[0.0, 0.3, -0.2, 1.0, 0.0], [2.0, 0.3, -0.2, 1.0, 0.0]],
        "attitude": [
            [0.0, 1.0, 0.0, 0.0, 0.0],
            [0.5, 1.0, 0.0, 0.0, 0.0],
            [0.6, 1.0, 0.0, 0.1, 0.0],
            [2.0, 1.0, 0.0, 0.1, 0.0],
        ],
    },
}


@pytest.fixture(scope="module")
def step_flight():
    s = scenario_from_mapping(STEP)
    return s, simulate(s)


def test_attitude_mode_tracks_a_pitch_step(step_flight):
    """0 → 0.1 rad in 0.1 s at t = 0.5 s: pitch settles within 2 mrad, Z within 5 mm of 1 m."""
    s, log = step_flight
    assert log.status == "completed"
    theta = log.signals["state"][:, 4]
    late = log.t >= 1.5
    assert np.abs(theta[late] - 0.1).max() < 2e-3
    assert np.abs(theta[log.t < 0.5]).max() < 1e-3  # level before the step
    assert np.abs(log.signals["state"][:, 2] - 1.0).max() < 5e-3
    # X moves: not controlled; positive thesis pitch tilts the thrust towards −X (eq 2.36)
    x = log.signals["state"][:, 0]
    assert x[-1] < 0.3 - 0.05
    # the study's pitch input is U3: pushing nose-up while θ̈_d > 0 (first half of the rise)
    sig = pitch_signals(log, s)
    rise = (log.t > 0.51) & (log.t < 0.54)
    assert sig["u_desired"][rise].min() > 10 * np.abs(log.signals["control"][rise, 3]).max()


def test_attitude_reference_is_the_commanded_attitude(step_flight):
    """The logged φ_d, θ_d are the min-snap command held at the control rate; e_θ = θ − θ_d."""
    s, log = step_flight
    traj = attitude_trajectory(s)
    # the logged value at sample k is the command the update at the previous tick used
    k = np.arange(2, len(log.t))
    expected = np.array([traj.reference_at(t)[1:3] for t in log.t[k - 1]])
    np.testing.assert_allclose(log.signals["attitude_reference"][k], expected, atol=1e-12)
    e = log.tracking_error()
    np.testing.assert_allclose(
        e[:, 4], log.signals["state"][:, 4] - log.signals["attitude_reference"][:, 1], atol=1e-15
    )
    # X, Y uncontrolled: their surfaces read 0; reference X, Y held at the start
    assert np.all(log.signals["sliding_surface"][:, 0:2] == 0.0)
    np.testing.assert_allclose(log.signals["reference"][:, 0:2], [[0.3, -0.2]] * len(log.t))


def test_smc_update_attitude_command_closed_form():
    """CSMC pitch with a command: U3 = I_yy(−k1 sgn s − k2 s − c1 ė + θ̈_d − a3), eq 3.26."""
    g = preset("table4.1/CSMC_1")
    terms = VehicleTerms.from_vehicle(CRAZYFLIE)
    x = np.zeros(21)
    x[2], x[3], x[4], x[5] = 1.0, 0.01, 0.05, 0.0
    x[9], x[10], x[11] = 0.2, -0.1, 0.3  # φ̇, θ̇, ψ̇
    x[0:2] = (5.0, -3.0)  # far from the X, Y reference: must not matter
    ref = np.zeros(12)
    ref[2] = 1.0
    cmd = np.array([0.02, 0.1, 0.0, 0.5, 0.0, 2.0])  # φ_d, θ_d, φ̇_d, θ̇_d, φ̈_d, θ̈_d
    U, s, att, _ = smc_update(
        "CSMC", terms, g, x, ref, initial_state("CSMC", g), 0.002, attitude_command=cmd
    )
    e, e_dot = 0.05 - 0.1, -0.1 - 0.5
    s_th = 2.0 * e + e_dot  # c1 = 2 (Table 4.1 CSMC_1)
    a3 = -(CRAZYFLIE.I_zz - CRAZYFLIE.I_xx) / CRAZYFLIE.I_yy * 0.2 * 0.3
    u3 = CRAZYFLIE.I_yy * (-6.0 * np.sign(s_th) - 25.0 * s_th - 2.0 * e_dot + 2.0 - a3)
    assert s[4] == pytest.approx(s_th, rel=1e-12)
    assert U[2] == pytest.approx(u3, rel=1e-12)
    np.testing.assert_array_equal(att, [0.02, 0.1])
    np.testing.assert_array_equal(s[0:2], [0.0, 0.0])


def test_surface_without_sign_change_gives_zero_stft_chattering(tmp_path):
    """s > 0 throughout: P̄ undefined → IFAP = IAP = ISP = IFSP = 0; the rest still computed."""
    t = np.arange(1000) / 500.0
    u = 1e-4 * np.sign(np.sin(2 * np.pi * 100.0 * t))  # chattering-like input
    e = np.full_like(t, 0.1)
    s = 1.0 + t
    values = dof_indices(t, e, u, s)
    for k in ("IFAP", "IAP", "ISP", "IFSP"):
        assert values[k] == 0.0
    assert values["IAE"] == pytest.approx(0.1 * t[-1], rel=1e-12)  # ∫ 0.1 dt
    assert values["IFAFA"] > 0.0 and values["IFACO"] > 0.0
    path = write_csv(tmp_path / "x.csv", [{"controller": "flat", **values}], INDEX_COLUMNS)
    rows = list(csv.reader(path.open()))
    assert tuple(rows[0]) == INDEX_COLUMNS
    assert float(rows[1][INDEX_COLUMNS.index("IFAP")]) == 0.0
    with pytest.raises(ValueError, match="shorter than the STFT window"):
        dof_indices(t[: THESIS_STFT.size - 1], e[:44], u[:44], s[:44])


def test_study_cli_writes_indices_csv_on_a_short_run(tmp_path):
    out = tmp_path / "chatter"
    rc = main(
        ["study", "chatter", "--duration", "0.5", "--out", str(out), "--no-figures", "--quiet"]
    )
    assert rc == 0
    with (out / "indices.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0].keys()) == INDEX_COLUMNS
    assert [r["controller"] for r in rows] == [c.label for c in STUDIES["pitch-chatter"]]
    for r in rows:
        assert all(np.isfinite(float(r[k])) for k in INDEX_COLUMNS[1:])
    md = (out / "indices.md").read_text().splitlines()
    assert md[2] == "| " + " | ".join(INDEX_COLUMNS) + " |" and len(md) == 4 + len(rows)
    # each flight's scenario reproduces it: the preset is recorded, the pitch gains differ
    toml = tomllib.loads((out / "runs" / "CSMC_3" / "scenario.toml").read_text())
    assert toml["controller"]["preset"] == "table4.1/CSMC_3"
    # claims.json: the Chapter 4 claims decided on these flights; no window study: not run
    import json

    claims = {c["id"]: c for c in json.loads((out / "claims.json").read_text())}
    assert set(claims) == {"ch4-ifap-order", "ch4-ifap-halves", "ch4-window",
                           "ch4-lowest-error", "ch4-control-effort"}  # fmt: skip
    assert claims["ch4-window"]["status"] == "not run"
    assert all(c["seeds"] == [c["status"]] for c in claims.values())


def test_study_cli_bad_arguments_exit_2(capsys):
    assert main(["study", "chatter", "--duration", "-1", "--quiet"]) == 2
    assert main(["study", "chatter", "--scenario", "sample-mission", "--quiet"]) == 2
    assert "mission.attitude" in capsys.readouterr().err


def test_scenarios_load_with_presets_and_round_trip():
    s = load_scenario("pitch-chatter")
    g = s.gains_preset and preset(s.gains_preset)
    assert s.control_period == 0.002 and s.mission.attitude.shape[1] == 5
    assert s.disturbances[0].t_start == 6.0 and s.noise.active
    again = scenario_from_mapping(tomllib.loads(s.to_toml()))
    np.testing.assert_array_equal(again.mission.attitude, s.mission.attitude)
    assert again.gains_preset == "table4.1/CSMC_1"
    np.testing.assert_array_equal(g.k1, [0, 0, 0, 0, 6, 0])  # Table 4.1 / 3.2, as printed
    assert [n for n, _, _ in error_spans(s, 12.0)] == ["trajectory", "disturbance"]
    assert load_scenario("pitch-step").mission.attitude[-1, 3] == 0.1


def test_preset_errors_and_scenario_gains_still_bound_checked():
    with pytest.raises(ScenarioError, match="is for CSMC, not ISMC"):
        scenario_from_mapping({**STEP, "controller": {"name": "ISMC", "preset": "table4.1/CSMC_0"}})
    with pytest.raises(ScenarioError, match="unknown controller.preset"):
        scenario_from_mapping({**STEP, "controller": {"name": "CSMC", "preset": "table9/X"}})
    ctrl = {"name": "CSMC", "preset": "table4.1/CSMC_0", "gains": {"k1": [0.0] * 6}}
    with pytest.raises(ScenarioError, match="k1_X = 0 outside its bounds"):
        scenario_from_mapping({**STEP, "controller": ctrl})
