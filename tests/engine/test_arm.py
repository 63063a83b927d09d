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
from aerialftc.systems.plant import build_multibody
from aerialftc.systems.reference_model import exact_arm_accelerations
from aerialftc.vehicles import CRAZYFLIE_AM, GRAVITY, LARGE_AM


def _short_sample_mission(**fdd):
    """sample-mission cut to 3 s: an arm cycle from 0.5 s to 2.5 s, rotor 3 at 90 % from 1.5 s."""
    path = _scenarios_init.replace("__init__.py", "sample-mission.toml")
    with open(path, "rb") as f:
        data = tomllib.load(f)
    data["duration"] = 3.0
    data["mission"]["arm_cycles"] = [[0.5, 2.0]]
    data["mission"]["waypoints"] = [[0.0, 0.0, 0.0, 0.0, 0.0], [3.0, 0.2, 0.0, 1.0, 0.0]]
    data["faults"] = [{"rotor": 3, "loss": 0.1, "t": 1.5}]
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
    with pytest.raises(ValueError, match="^mission.ee_target") as err:
        engine.check_supported(s)
    assert "\n" not in str(err.value)
    with pytest.raises(ValueError, match="^fdd"):
        engine.check_supported(load_scenario("sample-mission").replace(fdd="nn"))
