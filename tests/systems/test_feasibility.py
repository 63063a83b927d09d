"""The computed actuator limit against closed forms (aerialftc.systems.feasibility)."""

import math

import numpy as np
import pytest

from aerialftc.systems.feasibility import (
    centre_of_mass,
    feasibility_limit,
    is_feasible,
    peak_load_factor,
    required_wrench,
    thrust_solution,
)
from aerialftc.systems.rotors import inverse_mix
from aerialftc.systems.trajectory import Trajectory
from aerialftc.vehicles import CRAZYFLIE, LARGE_AM, VEHICLES


def _rho(v, n=1.0):
    return math.sqrt(n) * v.hover_omega / v.omega_max


@pytest.mark.parametrize("rotor", [1, 2, 3, 4])
@pytest.mark.parametrize("n", [1.0, 1.2])
def test_symmetric_quadrotor_yaw_held_closed_form(rotor, n):
    # every rotor carries n·m·g/4, so the weak one needs ω_hover·√n/(1 − L) ≤ ω_max
    lim = feasibility_limit(CRAZYFLIE, [rotor], yaw="held", load_factor=n)
    assert lim.loss == pytest.approx(1.0 - _rho(CRAZYFLIE, n), abs=1e-9)
    assert lim.thrust_loss == pytest.approx(1.0 - _rho(CRAZYFLIE, n) ** 2, abs=1e-9)


@pytest.mark.parametrize("k_scale", [1.0, 0.8, 1.3, 2.0])
def test_symmetric_quadrotor_yaw_free_closed_form(k_scale):
    # T1 = T3 = t, T2 = T4 = mg/2 − t: L* = 1 − √(2ρ² − 1), or 1 when 2ρ² ≤ 1
    v = CRAZYFLIE.replace(k=CRAZYFLIE.k * k_scale)
    rho = _rho(v)
    expected = 1.0 if 2 * rho**2 <= 1 else 1.0 - math.sqrt(2 * rho**2 - 1)
    assert feasibility_limit(v, [1], yaw="free").loss == pytest.approx(expected, abs=1e-9)


def test_symmetric_pairs_closed_form():
    rho = _rho(CRAZYFLIE)
    # yaw held: every rotor still carries mg/4, whatever the pair
    for pair in ([1, 2], [1, 3]):
        assert feasibility_limit(CRAZYFLIE, pair).loss == pytest.approx(1 - rho, abs=1e-9)
    # yaw free, diagonal pair: t ≤ f²T_max and mg/2 − t ≤ T_max, as one rotor
    diag = feasibility_limit(CRAZYFLIE, [1, 3], yaw="free").loss
    assert diag == pytest.approx(1 - math.sqrt(2 * rho**2 - 1), abs=1e-9)
    # yaw free, adjacent pair: T1 + T2 = mg/2 with both ≤ f²T_max, so f ≥ ρ
    adj = feasibility_limit(CRAZYFLIE, [1, 2], yaw="free").loss
    assert adj == pytest.approx(1 - rho, abs=1e-9)


@pytest.mark.parametrize("rotor", [1, 2, 3, 4])
def test_offset_centre_of_mass_closed_form(rotor):
    # yaw held with the CoM at (c_x, c_y): T_i = (mg/4)(1 + y_i c_y / l_f² + x_i c_x / l_s²)
    v = LARGE_AM
    c = centre_of_mass(v)
    assert abs(c[0]) > 1e-4  # the stowed arm does move the CoM
    x, y = v.rotor_positions[rotor - 1, :2]
    T = v.mass * 9.81 / 4 * (1 + y * c[1] / v.l_f**2 + x * c[0] / v.l_s**2)
    expected = 1 - math.sqrt(T / (v.k * v.omega_max**2))
    assert feasibility_limit(v, [rotor]).loss == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize("name", list(VEHICLES))
def test_limit_puts_the_weak_rotor_at_omega_max_through_the_mixer(name):
    # the project's own inverse mixer with the eq 3.1 compensation: at the yaw-held limit the
    # weak rotor's command is ω_max, and just past it the command saturates
    v = VEHICLES[name]
    lim = feasibility_limit(v, [2])
    U = required_wrench(v)
    f = np.array([1.0, 1.0 - lim.loss, 1.0, 1.0])
    w, sat = inverse_mix(U, v, f)
    assert w[1] == pytest.approx(v.omega_max, rel=1e-8)
    f[1] -= 1e-6
    assert inverse_mix(U, v, f)[1][1]
    assert not is_feasible(v, [2], lim.loss + 1e-6)


def test_yaw_free_solution_realises_the_wrench():
    U = required_wrench(LARGE_AM)
    f = np.array([0.0, 1.0, 1.0, 1.0])  # rotor 1 gone: feasible only by giving up yaw
    assert thrust_solution(LARGE_AM, U, f, yaw="held") is None
    T = thrust_solution(LARGE_AM, U, f, yaw="free")
    p = LARGE_AM.rotor_positions
    np.testing.assert_allclose([T.sum(), p[:, 1] @ T, p[:, 0] @ T], U[:3], rtol=1e-10, atol=1e-12)
    assert T[0] == pytest.approx(0.0, abs=1e-12) and np.all(T >= -1e-12)
    assert np.all(T <= LARGE_AM.k * LARGE_AM.omega_max**2 * (1 + 1e-12))


def test_peak_load_factor_of_a_vertical_step():
    traj = Trajectory.from_waypoints([0.0, 2.0], [[0, 0, 0, 0], [0, 0, 1, 0]])
    a_max = np.max(np.abs(traj.reference(np.linspace(0, 2, 20001))[:, 10]))
    assert peak_load_factor(traj, step=1e-4) == pytest.approx(1 + a_max / 9.81, rel=1e-6)


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="rotors"):
        feasibility_limit(CRAZYFLIE, [5])
    with pytest.raises(ValueError, match="rotors"):
        feasibility_limit(CRAZYFLIE, [1, 1])
    with pytest.raises(ValueError, match="loss"):
        is_feasible(CRAZYFLIE, [1], 1.5)
    with pytest.raises(ValueError, match="yaw"):
        feasibility_limit(CRAZYFLIE, [1], yaw="spin")
    with pytest.raises(ValueError, match="load_factor"):
        required_wrench(CRAZYFLIE, load_factor=-1.0)
    with pytest.raises(ValueError, match="joint limits"):
        centre_of_mass(LARGE_AM, [5.0, 0.0])
    with pytest.raises(ValueError, match="no arm"):
        centre_of_mass(CRAZYFLIE, [0.1])


def test_recovery_posture_moves_the_centre_of_mass_away_from_the_weak_rotor():
    """LARGE_AM, front rotor 1 (x = +l_s) weak: the best posture lays the arm straight back
    (q = (π/2, 0): link 1 along −x_B, link 2 continuing it), the largest backward shift of the
    centre of mass, c_x = −(m1 L1/2 + m2 (L1 + L2/2)) / m."""
    from aerialftc.systems.feasibility import recovery_posture, weak_rotor_share

    v, arm = LARGE_AM, LARGE_AM.arm
    q, lim = recovery_posture(v, [1])
    assert np.all(q >= np.array(arm.joint_lower)) and np.all(q <= np.array(arm.joint_upper))
    m1, m2 = arm.link_masses
    L1, L2 = arm.link_lengths
    c_x = -(m1 * L1 / 2 + m2 * (L1 + L2 / 2)) / v.mass
    assert centre_of_mass(v, q)[0] == pytest.approx(c_x, abs=1e-6)
    T1 = weak_rotor_share(v, [1], q)
    assert T1 < weak_rotor_share(v, [1], None)  # lower than with the arm stowed
    assert T1 == pytest.approx(v.mass * 9.81 / 4 * (1 + v.l_s * c_x / v.l_s**2), rel=1e-6)
    assert lim.loss == pytest.approx(1 - math.sqrt(T1 / (v.k * v.omega_max**2)), abs=1e-9)
    assert lim.loss > feasibility_limit(v, [1]).loss + 0.04  # 31.6 % → 36.2 %
    # no posture of a finer grid does better
    grid = np.stack(np.meshgrid(np.linspace(arm.joint_lower[0], arm.joint_upper[0], 61),
                                np.linspace(arm.joint_lower[1], arm.joint_upper[1], 61),
                                indexing="ij"), axis=-1).reshape(-1, 2)  # fmt: skip
    assert min(weak_rotor_share(v, [1], g) for g in grid) >= T1 * (1 - 1e-9)
    with pytest.raises(ValueError, match="no arm"):
        recovery_posture(CRAZYFLIE, [1])


def test_pwm_fault_limit_is_the_closed_form_of_the_pwm_map():
    """A PWM fault (Ch 7.3) on a symmetric quadrotor, yaw held: each rotor must still reach the
    hover speed, i.e. PWM_desired = PWM(ω_hover)/(1 − L) ≤ PWM_max, so L* = 1 − PWM(ω_h)/PWM_max
    (2.86 at hover); and a PWM loss L leaves the speed ω((1 − L)·PWM_max)."""
    from aerialftc.systems.feasibility import pwm_loss_effectiveness
    from aerialftc.vehicles import pwm_to_speed, speed_to_pwm

    v = CRAZYFLIE
    a2, a1, a0 = v.pwm_map.quadratic
    expected = 1.0 - speed_to_pwm(v.hover_omega, a2, a1, a0) / v.pwm_map.pwm_max
    lim = feasibility_limit(v, [3], level="pwm")
    assert lim.loss == pytest.approx(expected, abs=1e-9)
    assert lim.level == "pwm"
    # at the limit the faulted rotor's top speed is the hover speed: thrust loss 1 − ρ²
    assert lim.thrust_loss == pytest.approx(1 - _rho(v) ** 2, abs=1e-8)
    f = pwm_loss_effectiveness(v, 0.2)
    assert f * v.omega_max == pytest.approx(pwm_to_speed(0.8 * v.pwm_map.pwm_max, a2, a1, a0))
    assert pwm_loss_effectiveness(v, 0.0) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="level"):
        feasibility_limit(v, [3], level="volts")
