"""Farm-coverage missions: planning into a scenario, sample collection, bad mission input."""

import json

import numpy as np
import pytest

from aerialftc.cli import main
from aerialftc.diagrams.flight import simulate
from aerialftc.diagrams.missions import end_effector_world, mission_metrics
from aerialftc.frames import rotation_body_to_world
from aerialftc.scenario import ScenarioError, load_scenario, scenario_from_mapping

SMALL = {
    "vehicle": "LARGE_AM",
    "controller": {"name": "AISMC_ph", "preset": "table6.4/AISMC_ph"},
    "fdd": {"mode": "perfect"},
    "faults": [{"rotor": 3, "loss": 0.1, "t": 5.0}],
    "mission": {
        "type": "coverage",
        "field": "rectangle",
        "width": 8.0,
        "height": 4.0,
        "altitude": 2.0,
        "swath": 2.0,
        "speed": 2.0,
        "yaw_rate": 1.5,
        "samples": [[1.0, 0.5]],
        "hover_time": 4.0,
        "arm_cycle_time": 3.0,
        "ee_target": [0.16, 0.0, 0.0],
        "sample_tolerance": 0.02,
    },
}


def _small(**mission):
    data = json.loads(json.dumps(SMALL))
    data["mission"].update(mission)
    return scenario_from_mapping(data)


def test_farm_coverage_scenario_plans_the_mission():
    s = load_scenario("farm-coverage")
    spec = s.mission.coverage
    assert spec.field.num_vertices == 6
    assert len(spec.hovers) == 4 and len(s.mission.arm_cycles) == 4
    wp = s.mission.waypoints
    np.testing.assert_allclose(wp[0, 1:3], wp[-1, 1:3])  # ends where it started
    assert wp[0, 3] == 0.0 and wp[-1, 3] == 0.0  # take off from and land on the ground
    # every sample point is 0.2 m below the hover point (0.04 m shoulder + 0.16 m reach)
    np.testing.assert_allclose(spec.sample_points[:, 2], spec.altitude - 0.20, atol=1e-12)
    assert s.faults[0].t > spec.hovers[0].t_end  # the fault comes between samples


def test_small_coverage_flight_collects_its_sample():
    s = _small()
    log = simulate(s)
    assert log.status == "completed"
    m = mission_metrics(log, s)
    assert m["samples_planned"] == 1
    assert m["samples_collected"] == 1, m
    assert m["sample_miss_distance_m"][0] < 0.02
    assert m["coverage_fraction"] >= 0.99
    # the end effector's world position from the log, at rest (arm stowed) when the hover
    # starts, is the stowed pose's: DH forward kinematics (L1 c1 + L2 c12, L1 s1 + L2 s12, 0)
    # in O_0 at the stowed angles, through the arm base and the logged body pose
    k = int(np.argmin(np.abs(log.t - s.mission.coverage.hovers[0].t_start)))
    ee = end_effector_world(log, s.vehicle, slice(k, k + 1))[0]
    arm = s.vehicle.arm
    (L1, L2), (q1, q2) = arm.link_lengths, arm.stowed
    p0 = np.array(
        [L1 * np.cos(q1) + L2 * np.cos(q1 + q2), L1 * np.sin(q1) + L2 * np.sin(q1 + q2), 0]
    )
    pose = log.signals["state"][k, :6]
    R = rotation_body_to_world(pose[3:6])
    expected = pose[:3] + R @ (np.asarray(arm.base_offset) + np.asarray(arm.R_B0) @ p0)
    np.testing.assert_allclose(ee, expected, atol=1e-3)  # the servo holds the stowed pose


@pytest.mark.parametrize(
    "mission, needle",
    [
        ({"field": "polygon", "vertices": [[0, 0], [4, 0], [1, 1], [0, 4]]}, "convex"),
        ({"swath": 0.0}, "swath"),
        ({"samples": [[30.0, 0.0]]}, "samples[0]"),
        ({"ee_target": [0.5, 0.0, 0.0]}, "reach"),
    ],
)
def test_bad_mission_input_is_rejected(mission, needle, tmp_path, capsys):
    with pytest.raises(ScenarioError, match=needle.replace("[", r"\[")):
        _small(**mission)
    data = json.loads(json.dumps(SMALL))
    data["mission"].update(mission)
    lines = ["[mission]"]
    for k, v in data["mission"].items():
        lines.append(f"{k} = {json.dumps(v)}")
    path = tmp_path / "bad.toml"
    path.write_text('vehicle = "LARGE_AM"\n' + "\n".join(lines) + "\n")
    assert main(["fly", str(path), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err


def test_thinning_the_flown_track_keeps_its_shape_and_coverage():
    from aerialftc.diagrams.coverage import Field, coverage_fraction
    from aerialftc.diagrams.missions import thin_track

    t = np.linspace(0.0, 1.0, 20001)
    track = np.column_stack([-3.0 + 6.0 * t, 0.5 * np.sin(6.0 * t)])  # 500 Hz-like density
    thin = thin_track(track, 0.05)
    assert len(thin) < len(track) / 50
    np.testing.assert_array_equal(thin[0], track[0])
    np.testing.assert_array_equal(thin[-1], track[-1])
    assert np.all(np.linalg.norm(np.diff(thin[:-1], axis=0), axis=1) > 0.04)
    field = Field.rectangle(8.0, 4.0)
    full = coverage_fraction(field, track[::10], 1.0)
    assert abs(coverage_fraction(field, thin, 1.0) - full) < 2e-3
