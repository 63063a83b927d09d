"""The fast engine on the aerial manipulator, the perfect FDD and attitude missions, against the
Drake diagram (aerialftc.engine vs aerialftc.diagrams.flight).

The discrete MultibodyPlant steps a tree without contact as semi-implicit Euler with the forces
of the step's start: v_{n+1} = v_n + h M(q_n)⁻¹ (τ(x_n) − C(q_n, v_n) v_n + g(q_n)), then
q_{n+1} = q_n + h N(q_n) v_{n+1} (measured here on one step: 1e-12). The engine steps the same
way with M⁻¹(…) from the exact base + arm equations (RNE kernels), so the two agree to
rounding: signals to 1e-9 over the short flights here.
"""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from aerialftc import engine
from aerialftc.diagrams.flight import simulate
from aerialftc.frames import quaternion_rotation
from aerialftc.scenario import load_scenario, scenario_from_mapping
from aerialftc.scenarios import __file__ as _scenarios_init
from aerialftc.systems.clik import ArmKinematics, planar_kinematics_into
from aerialftc.systems.plant import build_multibody
from aerialftc.systems.reference_model import exact_arm_accelerations
from aerialftc.tuning.fast import FastGainTuningProblem
from aerialftc.tuning.problem import GainTuningProblem
from aerialftc.vehicles import CRAZYFLIE_AM, GRAVITY, LARGE_AM


def _cut_to_3s(name: str, yaw_end: float) -> dict:
    """A shipped scenario's table cut to 3 s: an arm cycle from 0.5 s to 2.5 s, a climb to 1 m
    with 0.2 m in X (yaw ``yaw_end`` at 3 s), rotor 3 at 90 % from 1.5 s."""
    path = _scenarios_init.replace("__init__.py", f"{name}.toml")
    with open(path, "rb") as f:
        data = tomllib.load(f)
    data["duration"] = 3.0
    data["mission"]["arm_cycles"] = [[0.5, 2.0]]
    data["mission"]["waypoints"] = [[0.0, 0.0, 0.0, 0.0, 0.0], [3.0, 0.2, 0.0, 1.0, yaw_end]]
    data["faults"] = [{"rotor": 3, "loss": 0.1, "t": 1.5}]
    return data


def _short_sample_mission(**fdd):
    """sample-mission cut to 3 s (:func:`_cut_to_3s`), optionally with a perfect FDD."""
    data = _cut_to_3s("sample-mission", 0.0)
    if fdd:
        data["fdd"] = {"mode": "perfect", **fdd}
    return scenario_from_mapping(data)


@pytest.mark.parametrize("vehicle", [LARGE_AM, CRAZYFLIE_AM], ids=lambda v: v.name)
def test_one_discrete_plant_step_is_semi_implicit_euler_with_the_exact_coupling(vehicle):
    """A random state, rotor-like generalized force and joint torques: one step of the discrete
    MultibodyPlant equals v + h·acc with acc from exact_arm_accelerations (1e-11)."""
    h = 1e-3
    b = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=h), b)
    lay = build_multibody(plant, vehicle)
    diagram = b.Build()
    rng = np.random.default_rng(3)
    n = lay.n_arm
    for _ in range(3):
        ctx = diagram.CreateDefaultContext()
        pc = plant.GetMyMutableContextFromRoot(ctx)
        q = np.zeros(lay.nq)
        q[:4] = rng.normal(size=4)
        q[:4] /= np.linalg.norm(q[:4])
        q[4:7] = rng.normal(size=3)
        q[7:] = rng.uniform(-1, 1, n)
        v = rng.normal(size=lay.nv)
        f_B, t_B, tau = rng.normal(size=3), rng.normal(size=3) * 0.1, rng.normal(size=n) * 0.1
        R = quaternion_rotation(q[:4])
        gen = np.zeros(lay.nv)
        gen[:3], gen[3:6] = R @ t_B, R @ f_B
        plant.SetPositionsAndVelocities(pc, np.r_[q, v])
        plant.get_applied_generalized_force_input_port().FixValue(pc, gen)
        plant.get_actuation_input_port().FixValue(pc, tau)
        sim = Simulator(diagram, ctx)
        sim.Initialize()
        sim.AdvanceTo(h)
        v1 = plant.GetVelocities(pc)
        w_B = R.T @ v[0:3]
        g_B = -GRAVITY * R[2, :]
        acc = exact_arm_accelerations(
            q[7:], v[6:], w_B, f_B + vehicle.m_Q * g_B, t_B, g_B, tau, vehicle
        )
        expected = np.r_[v[0:3] + h * R @ acc[3:6], v[3:6] + h * R @ acc[0:3], v[6:] + h * acc[6:]]
        np.testing.assert_allclose(v1, expected, rtol=0, atol=1e-11)


def _compare(lf, ld, names, atol):
    assert lf.status == ld.status == "completed" and lf.sim_time_s == ld.sim_time_s
    np.testing.assert_array_equal(lf.t, ld.t)
    cols = np.r_[0:12, 18:21]  # accelerations differ by one step (documented in engine.fly)
    np.testing.assert_allclose(lf.signals["state"][:, cols], ld.signals["state"][:, cols],
                               rtol=0, atol=atol)  # fmt: skip
    for name in names:
        np.testing.assert_allclose(lf.signals[name], ld.signals[name], rtol=1e-9, atol=atol,
                                   err_msg=name)  # fmt: skip


def test_arm_flight_agrees_with_the_diagram():
    """LARGE_AM, ISMC_h, an arm cycle through the joint schedule and a rotor fault: pose, arm
    state, joint reference, controls and rotor speeds as the diagram's, to rounding."""
    s = _short_sample_mission()
    lf, ld = engine.fly(s), simulate(s)
    _compare(lf, ld, ("arm_state", "joint_reference", "control", "control_actual",
                      "sliding_surface", "rotor_speed"), 1e-9)  # fmt: skip
    assert np.ptp(lf.signals["arm_state"][:, 0]) > 0.2  # the arm did move


def test_perfect_fdd_with_delay_and_noise_agrees_with_the_diagram():
    s = _short_sample_mission(delay=0.05, noise=0.01)
    lf, ld = engine.fly(s), simulate(s)
    _compare(lf, ld, ("effectiveness_estimate", "rotor_command", "control"), 1e-9)
    est = lf.signals["effectiveness_estimate"]
    assert est[lf.t > 1.6, 2].mean() == pytest.approx(0.9, abs=0.01)


def test_attitude_mission_agrees_with_the_diagram():
    """pitch-step (Ch 3.4.5): altitude-and-attitude control, disturbance torque, sensor noise."""
    s = load_scenario("pitch-step").replace(duration=1.0)
    lf, ld = engine.fly(s), simulate(s)
    _compare(lf, ld, ("attitude_reference", "control", "sliding_surface", "reference"), 1e-9)


def test_the_engine_refuses_what_it_cannot_fly_in_one_line():
    s = load_scenario("farm-coverage")
    engine.check_supported(s)  # CLIK, coverage and the perfect FDD: flown
    engine.check_supported(load_scenario("sample-mission").replace(fdd="nn"))  # the shipped net
    with pytest.raises(ValueError, match="^controller") as err:
        engine.check_supported(load_scenario("sample-mission").replace(controller="PID",
                                                                       gains={}, gains_preset=""))
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("vehicle", [LARGE_AM, CRAZYFLIE_AM], ids=lambda v: v.name)
def test_planar_kinematics_kernel_matches_the_multibody_plant(vehicle):
    """The CLIK kernel's closed-form EE position and Jacobian (2.51-2.56) against the
    MultibodyPlant's (ArmKinematics), random joint angles: 1e-12."""
    kin = ArmKinematics(vehicle)
    arm = vehicle.arm
    rng = np.random.default_rng(5)
    p, J = np.empty(3), np.empty((3, arm.n_dof))
    for q in rng.uniform(arm.joint_lower, arm.joint_upper, (5, arm.n_dof)):
        planar_kinematics_into(np.asarray(arm.link_lengths, dtype=float), q, p, J)
        np.testing.assert_allclose(p, kin.position(q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(J, kin.jacobian(q), rtol=0, atol=1e-12)


def _short_am_tuning():
    """am-tuning (CLIK) cut to 3 s (:func:`_cut_to_3s`, an EE cycle, yaw to 0.3 rad)."""
    data = _cut_to_3s("am-tuning", 0.3)
    data["tuning"]["objectives"] = ["IAE", "IACI"]
    return scenario_from_mapping(data)


def test_clik_flight_agrees_with_the_diagram():
    """Task-space arm motion through CLIK (3.93-3.102) on LARGE_AM: arm state, joint reference,
    EE reference and position as the diagram's ClikController gives them, to rounding."""
    s = _short_am_tuning()
    lf, ld = engine.fly(s), simulate(s)
    _compare(lf, ld, ("arm_state", "joint_reference", "ee_reference", "ee_position", "control",
                      "rotor_speed"), 1e-9)  # fmt: skip
    reach = lf.signals["ee_position"][:, 0]
    assert reach.max() - reach.min() > 0.05  # the end effector did travel


def test_fast_tuning_problem_on_the_arm_matches_the_drake_problem():
    """The same decision vectors through both tuning problems on the CLIK scenario: status and
    objectives (1e-6 relative) agree."""
    s = _short_am_tuning()
    fast, drake = FastGainTuningProblem(s), GainTuningProblem(s)
    rng = np.random.default_rng(2)
    X = np.vstack([fast.nominal, fast.nominal * rng.uniform(0.8, 1.25, fast.n_var)])
    X = np.clip(X, fast.xl, fast.xu)
    for x, ev in zip(X, fast.evaluate_population(X), strict=True):
        ref = drake.evaluate_gains(x)
        assert ev.status == ref.status
        np.testing.assert_allclose(ev.F, ref.F, rtol=1e-6, atol=1e-12)


@pytest.mark.slow
def test_farm_coverage_summary_agrees_between_the_engines(tmp_path):
    """fly farm-coverage for 115 s (the first sample stop and the rotor fault at 100 s) with
    each engine: the same run directory, and coverage, samples and every index within 1e-6."""
    import json

    from aerialftc.cli import main

    out = {}
    for eng in ("fast", "drake"):
        d = tmp_path / eng
        main(["fly", "farm-coverage", "--engine", eng, "--duration", "115", "--out", str(d),
              "--quiet"])  # fmt: skip
        out[eng] = json.loads((d / "summary.json").read_text())
    assert sorted(p.name for p in (tmp_path / "fast").iterdir()) == sorted(
        p.name for p in (tmp_path / "drake").iterdir()
    )
    f, d = out["fast"], out["drake"]
    assert f["status"] == d["status"] == "completed"
    assert f["samples_collected"] == d["samples_collected"] >= 1
    assert f["coverage_fraction"] == pytest.approx(d["coverage_fraction"], rel=1e-6)
    np.testing.assert_allclose(
        np.array(f["sample_miss_distance_m"][:1], float),
        np.array(d["sample_miss_distance_m"][:1], float), rtol=1e-6,
    )  # fmt: skip
    for dof, idx in d["indices"].items():
        for k, v in idx.items():
            if v is not None:
                assert f["indices"][dof][k] == pytest.approx(v, rel=1e-6, abs=1e-12), (dof, k)
