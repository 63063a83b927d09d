"""Tests of the Crazyflie-firmware baselines (aerialftc.systems.baselines).

The closed-loop tests integrate a rigid quadrotor written here (thrust along body z, moments
applied directly, Euler's equations; RK4, the control held over each 2 ms period). It is not the
project's plant: it isolates the control laws from rotor lag and the arm.
"""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from aerialftc.frames import PITCH_SIGN, rotation_body_to_world, thesis_from_drake
from aerialftc.systems.baselines import (
    CF2_INERTIA,
    CF2_MASS,
    CF2_MASS_2025,
    MellingerController,
    MellingerGains,
    PidController,
    PidGains,
    attitude_error,
    desired_rotation,
    initial_mellinger_state,
    initial_pid_state,
    mellinger_gains_cf2,
    mellinger_update,
    pid_gains_cf2,
    pid_update,
)
from aerialftc.systems.smc import VehicleTerms
from aerialftc.vehicles import CRAZYFLIE, GRAVITY, LARGE_AM

DT = 1.0 / 500.0
LAWS = {
    "mellinger": (MellingerGains, mellinger_update, initial_mellinger_state, MellingerController),
    "pid": (PidGains, pid_update, initial_pid_state, PidController),
}


def _rot(axis, angle):
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.eye(3)
    R[i, i] = R[j, j] = c
    R[i, j], R[j, i] = -s, s
    return R


def _rpy_from_R(R):
    """Right-handed ZYX roll, pitch, yaw of R."""
    return np.array(
        [
            np.arctan2(R[2, 1], R[2, 2]),
            -np.arcsin(np.clip(R[2, 0], -1, 1)),
            np.arctan2(R[1, 0], R[0, 0]),
        ]
    )


def _thesis_state(p, v, R, w_rh):
    """Thesis ``state`` (..., 21) of rigid bodies (accelerations zero: the laws ignore them)."""
    phi = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    th = -np.arcsin(np.clip(R[..., 2, 0], -1, 1))
    rpy = np.stack([phi, th, np.arctan2(R[..., 1, 0], R[..., 0, 0])], axis=-1)
    p_, q, r = w_rh[..., 0], w_rh[..., 1], w_rh[..., 2]
    a = q * np.sin(phi) + r * np.cos(phi)
    rpy_dot = np.stack(
        [p_ + a * np.tan(th), q * np.cos(phi) - r * np.sin(phi), a / np.cos(th)], axis=-1
    )
    z = np.zeros_like(p)
    return thesis_from_drake(p, rpy, v, rpy_dot, z, z, w_rh)


def _hat(w):
    W = np.zeros(w.shape[:-1] + (3, 3))
    W[..., 0, 1], W[..., 0, 2], W[..., 1, 2] = -w[..., 2], w[..., 1], -w[..., 0]
    return W - np.swapaxes(W, -1, -2)


def _rigid_step(x, U, mass, inertia, h):
    """RK4 step of (p, v, R, ω) (batched) under thesis U (U3 the moment about −y), held over h."""
    tau = U[..., 1:4] * PITCH_SIGN
    gravity = np.array([0.0, 0.0, GRAVITY])

    def f(x):
        _, v, R, w = x
        acc = R[..., :, 2] * (U[..., 0] / mass)[..., None] - gravity
        w_dot = (tau - np.cross(w, inertia * w)) / inertia
        return v, acc, R @ _hat(w), w_dot

    def add(x, k, a):
        return tuple(xi + a * ki for xi, ki in zip(x, k, strict=True))

    k1 = f(x)
    k2 = f(add(x, k1, h / 2))
    k3 = f(add(x, k2, h / 2))
    k4 = f(add(x, k3, h))
    p, v, R, w = (
        xi + h / 6 * (a + 2 * b + 2 * c + d)
        for xi, a, b, c, d in zip(x, k1, k2, k3, k4, strict=True)
    )
    R = 1.5 * R - 0.5 * R @ np.swapaxes(R, -1, -2) @ R  # first-order re-orthonormalisation
    return p, v, R, w


def _fly(law, vehicles, references, x0, duration):
    """Batched closed loop of the pure law on rigid bodies; returns thesis states (T, B, 21), U."""
    gains_type, update, init, _ = LAWS[law]
    per = [gains_type.for_vehicle(v) for v in vehicles]
    gains = gains_type(
        **{
            f: np.stack([getattr(g, f) for g in per])
            for f in (fl.name for fl in dataclasses.fields(gains_type))
        }
    )
    terms = VehicleTerms(
        np.array([v.mass for v in vehicles]),
        np.array([v.I_xx for v in vehicles]),
        np.array([v.I_yy for v in vehicles]),
        np.array([v.I_zz for v in vehicles]),
    )
    inertia = np.array([[v.I_xx, v.I_yy, v.I_zz] for v in vehicles])
    x = x0
    cs = init((len(vehicles),))
    states, controls = [], []
    for _ in range(int(round(duration / DT))):
        s = _thesis_state(*x)
        U, _, _, cs = update(gains, terms, s, references, cs, DT)
        states.append(s)
        controls.append(U)
        x = _rigid_step(x, U, terms.mass, inertia, DT)
    return np.array(states), np.array(controls)


def _hover_state(z=1.0, **offsets):
    s = np.zeros(21)
    s[2] = z
    for i, val in offsets.items():
        s[int(i[1:])] = val
    return s


def _ref(x=0.0, y=0.0, z=1.0, yaw=0.0):
    r = np.zeros(12)
    r[0:4] = [x, y, z, yaw]
    return r


# -- at the reference: hover thrust, zero moments -------------------------------------------------
@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("vehicle", [LARGE_AM, CRAZYFLIE], ids=lambda v: v.name)
def test_at_the_reference_outputs_hover_thrust_and_zero_moments(law, vehicle):
    gains_type, update, init, _ = LAWS[law]
    U, e, att, _ = update(
        gains_type.for_vehicle(vehicle),
        VehicleTerms.from_vehicle(vehicle),
        _hover_state(),
        _ref(),
        init(),
        DT,
    )
    np.testing.assert_allclose(U, [vehicle.mass * GRAVITY, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(e, np.zeros(6), atol=1e-12)
    np.testing.assert_allclose(att, np.zeros(2), atol=1e-12)


# -- restoring moments in the thesis convention --------------------------------------------------
@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize(
    "index, u_index, sign",
    [
        (3, 1, -1.0),  # φ > 0 → U2 < 0 (φ̈ ≈ U2/I_xx, 3.13)
        (4, 2, -1.0),  # θ_thesis > 0 → U3 < 0 (θ̈ ≈ U3/I_yy, 3.13)
        (5, 3, -1.0),  # ψ > 0 → U4 < 0
        (21, 1, -1.0),  # p > 0 → U2 < 0 (rate damping)
        (22, 2, -1.0),  # q_thesis > 0 → U3 < 0
        (23, 3, -1.0),  # r > 0 → U4 < 0
    ],
)
def test_small_attitude_or_rate_error_gives_a_restoring_thesis_moment(law, index, u_index, sign):
    gains_type, update, init, _ = LAWS[law]
    s = _hover_state()
    if index < 21:
        s[index] = 0.02  # rad
    else:
        s[18 + index - 21] = 0.05  # rad/s, thesis body rate
        s[6 + 3 + index - 21] = 0.05  # the matching Euler rate at level attitude
    U, *_ = update(
        gains_type.for_vehicle(LARGE_AM),
        VehicleTerms.from_vehicle(LARGE_AM),
        s,
        _ref(),
        init(),
        DT,
    )
    assert sign * U[u_index] > 0
    others = [k for k in (1, 2, 3) if k != u_index]
    # the other moments are at least 100× smaller (decoupled at hover)
    assert np.all(np.abs(U[others]) < 1e-2 * abs(U[u_index]))


def test_thesis_pitch_restoring_moment_drives_theta_back():
    """U3 < 0 for θ_thesis > 0 really decelerates θ_thesis on the rigid body (frames.py)."""
    terms = VehicleTerms.from_vehicle(LARGE_AM)
    s = _hover_state(**{"s4": 0.05})
    U, *_ = mellinger_update(
        MellingerGains.for_vehicle(LARGE_AM), terms, s, _ref(), initial_mellinger_state(), DT
    )
    R = rotation_body_to_world(s[3:6])
    x = (s[0:3], np.zeros(3), R, np.zeros(3))
    for _ in range(5):
        x = _rigid_step(
            x, U, LARGE_AM.mass, np.array([LARGE_AM.I_xx, LARGE_AM.I_yy, LARGE_AM.I_zz]), DT
        )
    theta_thesis = -_rpy_from_R(x[2])[1]
    assert theta_thesis < 0.05


# -- SO(3) attitude error ------------------------------------------------------------------------
def test_attitude_error_zero_at_the_desired_rotation():
    R = _rot(2, 0.7) @ _rot(1, -0.3) @ _rot(0, 0.2)
    np.testing.assert_allclose(attitude_error(R, R), np.zeros(3), atol=1e-15)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_attitude_error_of_a_small_rotation_is_its_rotation_vector(axis):
    """R = R_d·exp(a·ê_i): e_R = ½ vee(R_dᵀR − RᵀR_d) = sin(a)·e_i, so ≈ a·e_i (error < a³/6)."""
    a = 1e-2
    R_d = _rot(2, 0.4) @ _rot(0, 0.1)
    e = attitude_error(R_d, R_d @ _rot(axis, a))
    expected = np.zeros(3)
    expected[axis] = np.sin(a)
    np.testing.assert_allclose(e, expected, atol=1e-15)
    assert abs(e[axis] - a) < a**3 / 6 + 1e-15


def test_desired_rotation_aligns_z_with_the_force_and_keeps_the_yaw_heading():
    F = np.array([[0.3, -0.2, 9.0], [0.0, 0.0, 5.0]])
    yaw = np.array([0.5, -1.0])
    R_d = desired_rotation(F, yaw)
    np.testing.assert_allclose(R_d[..., :, 2], F / np.linalg.norm(F, axis=-1, keepdims=True))
    np.testing.assert_allclose(
        R_d @ np.swapaxes(R_d, -1, -2), np.broadcast_to(np.eye(3), R_d.shape), atol=1e-14
    )
    np.testing.assert_allclose(R_d[1], _rot(2, -1.0), atol=1e-14)  # vertical F: pure yaw
    # y_d = z_d × x_c/|·| is orthogonal to the heading x_c = (cos ψ, sin ψ, 0), x_d in their plane
    x_c = np.array([np.cos(0.5), np.sin(0.5), 0.0])
    assert abs(R_d[0, :, 1] @ x_c) < 1e-14
    assert R_d[0, :, 0] @ x_c > 0.99


# -- gains ---------------------------------------------------------------------------------------
def test_gain_conversion_gives_the_firmware_natural_frequencies_on_every_vehicle():
    """Per unit mass / inertia the gains are the CF's: ω_n² = kp/m, ω_n² = k_R/I (closed forms)."""
    cf = mellinger_gains_cf2()
    # position: kp_xy = 0.4 N/m on 0.027 kg; roll: 2·70000·(0.046/√2)/(2·132000) N·m/rad on I_xx
    np.testing.assert_allclose(cf.kp[0] / CF2_MASS, 0.4 / 0.027)
    kR_phys = 2 * 70000 * 0.046 / np.sqrt(2) / (2 * 132000)
    np.testing.assert_allclose(cf.kR[0], kR_phys)
    np.testing.assert_allclose(np.sqrt(cf.kR[0] / CF2_INERTIA[0]), 32.2, rtol=2e-3)
    for v in (LARGE_AM, CRAZYFLIE):
        g = MellingerGains.for_vehicle(v)
        inertia = np.array([v.I_xx, v.I_yy, v.I_zz])
        np.testing.assert_allclose(g.kp / v.mass, cf.kp / CF2_MASS)
        np.testing.assert_allclose(g.kd / v.mass, cf.kd / CF2_MASS)
        np.testing.assert_allclose(g.kR / inertia, cf.kR / CF2_INERTIA)
        np.testing.assert_allclose(g.kw / inertia, cf.kw / CF2_INERTIA)
        p = PidGains.for_vehicle(v)
        np.testing.assert_allclose(p.kp_rate / inertia, pid_gains_cf2().kp_rate / CF2_INERTIA)
        np.testing.assert_allclose(p.kp_vel[2] / v.mass, pid_gains_cf2().kp_vel[2] / CF2_MASS)
        np.testing.assert_allclose(p.kp_vel[:2], np.deg2rad(25.0))  # tilt per m/s: kinematic
    # rate loop: 250 per °/s → 106 s⁻¹ per unit inertia on the CF
    np.testing.assert_allclose(pid_gains_cf2().kp_rate[0] / CF2_INERTIA[0], 106.4, rtol=2e-3)


@pytest.mark.parametrize(
    "gains_type, field, value",
    [
        (MellingerGains, "kp", [-0.1, 0.4, 1.25]),
        (MellingerGains, "kR", [np.nan, 1.0, 1.0]),
        (MellingerGains, "kd", [0.2, 0.2]),
        (MellingerGains, "d_filter_hz", -1.0),
        (PidGains, "kp_rate", [1.0, -1.0, 1.0]),
        (PidGains, "ki_att", [np.nan, 0.0, 0.0]),
        (PidGains, "max_tilt", 2.0),
        (PidGains, "thrust_min", np.inf),
    ],
)
def test_bad_gains_raise_value_error_naming_the_field(gains_type, field, value):
    good = gains_type.for_vehicle(LARGE_AM)
    with pytest.raises(ValueError, match=field):
        good.replace(**{field: value})


def test_wrong_gains_type_and_period_raise():
    with pytest.raises(ValueError, match="MellingerGains"):
        MellingerController(LARGE_AM, PidGains.for_vehicle(LARGE_AM))
    with pytest.raises(ValueError, match="period"):
        PidController(LARGE_AM, period=0.0)


# -- Drake shell ---------------------------------------------------------------------------------
@pytest.mark.parametrize("law", LAWS)
def test_leaf_system_ports_no_feedthrough_and_update_equals_the_pure_function(law):
    gains_type, update, init, system_type = LAWS[law]
    ctrl = system_type(LARGE_AM)
    assert ctrl.GetInputPort("state").size() == 21
    assert ctrl.GetInputPort("reference").size() == 12
    assert ctrl.GetOutputPort("control").size() == 4
    assert ctrl.GetOutputPort("sliding_surface").size() == 6
    assert ctrl.GetOutputPort("attitude_reference").size() == 2
    names = ctrl.controller_state_names()
    assert ctrl.GetOutputPort("controller_state").size() == len(names)
    assert names[:4] == ["U_U1", "U_U2", "U_U3", "U_U4"] and names[-1] == "started"
    assert not ctrl.HasAnyDirectFeedthrough()

    ctx = ctrl.CreateDefaultContext()
    rng = np.random.default_rng(3)
    s = _hover_state() + 0.05 * rng.standard_normal(21)
    r = _ref(x=0.3, yaw=0.1)
    ctrl.GetInputPort("state").FixValue(ctx, s)
    ctrl.GetInputPort("reference").FixValue(ctx, r)
    np.testing.assert_allclose(
        ctrl.GetOutputPort("control").Eval(ctx), [LARGE_AM.mass * GRAVITY, 0, 0, 0]
    )
    Simulator(ctrl, ctx).AdvanceTo(1.5 * DT)  # updates at t = 0 and t = DT
    terms = VehicleTerms.from_vehicle(LARGE_AM)
    cs = init()
    for _ in range(2):
        U, e, att, cs = update(ctrl.gains, terms, s, r, cs, DT)
    np.testing.assert_allclose(ctrl.GetOutputPort("control").Eval(ctx), U, rtol=1e-12)
    np.testing.assert_allclose(ctrl.GetOutputPort("sliding_surface").Eval(ctx), e, rtol=1e-12)
    np.testing.assert_allclose(ctrl.GetOutputPort("attitude_reference").Eval(ctx), att)
    xs = ctrl.GetOutputPort("controller_state").Eval(ctx)
    np.testing.assert_allclose(xs[ctrl.state_slice("pos_integral")], cs.pos_integral)
    np.testing.assert_allclose(xs[ctrl.state_slice("prev_rate_error")], cs.prev_rate_error)


@pytest.mark.parametrize("law", LAWS)
def test_pure_functions_are_batched(law):
    gains_type, update, init, _ = LAWS[law]
    rng = np.random.default_rng(0)
    s = _hover_state() + 0.05 * rng.standard_normal((5, 21))
    r = np.tile(_ref(x=0.5), (5, 1))
    g = gains_type.for_vehicle(CRAZYFLIE)
    terms = VehicleTerms.from_vehicle(CRAZYFLIE)
    Ub, eb, ab, _ = update(g, terms, s, r, init((5,)), DT)
    for i in range(5):
        U, e, a, _ = update(g, terms, s[i], r[i], init(), DT)
        np.testing.assert_allclose(Ub[i], U, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(eb[i], e, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(ab[i], a, rtol=1e-12, atol=1e-15)


# -- closed loop on the rigid body ---------------------------------------------------------------
VEHICLES = (LARGE_AM, CRAZYFLIE)
DURATION = 6.0


@pytest.fixture(scope="module", params=list(LAWS))
def flights(request):
    """Per law, one batched run: each vehicle from a disturbed hover, and after a 1 m X step."""
    vehicles = VEHICLES + VEHICLES
    refs = np.array([_ref()] * 2 + [_ref(x=1.0)] * 2)
    R0 = _rot(0, 0.1) @ _rot(1, -0.1)
    x0 = (
        np.array([[0.1, -0.1, 0.9]] * 2 + [[0.0, 0.0, 1.0]] * 2),
        np.array([[0.2, 0.0, -0.1]] * 2 + [[0.0, 0.0, 0.0]] * 2),
        np.array([R0] * 2 + [np.eye(3)] * 2),
        np.array([[0.3, -0.2, 0.1]] * 2 + [[0.0, 0.0, 0.0]] * 2),
    )
    states, controls = _fly(request.param, vehicles, refs, x0, DURATION)
    return request.param, states, controls


@pytest.mark.parametrize("i", [0, 1], ids=[v.name for v in VEHICLES])
def test_closed_loop_recovers_hover_from_a_disturbed_start(flights, i):
    _, states, controls = flights
    final = states[-1, i]
    np.testing.assert_allclose(final[0:3], [0, 0, 1], atol=0.02)
    np.testing.assert_allclose(final[3:6], 0, atol=0.01)
    np.testing.assert_allclose(final[6:12], 0, atol=0.02)
    assert np.all(np.isfinite(controls[:, i]))


@pytest.mark.parametrize("i", [0, 1], ids=[v.name for v in VEHICLES])
def test_closed_loop_settles_after_a_1m_x_step_within_5s(flights, i):
    _, states, controls = flights
    x = states[:, 2 + i]
    after = np.arange(len(x)) * DT >= 5.0
    assert np.all(np.abs(x[after, 0] - 1.0) < 0.05)  # X within 5 cm
    assert np.all(np.abs(x[after, 1:3] - [0, 1]) < 0.05)  # Y, Z within 5 cm
    assert np.all(np.abs(x[after, 3:6]) < 0.02)  # level, heading held
    assert np.max(x[:, 0]) < 1.3  # overshoot below 30 %
    assert np.all(np.isfinite(controls[:, 2 + i]))


@pytest.mark.parametrize("i", [0, 2], ids=["hover", "step"])
def test_scaled_gains_give_both_vehicles_the_same_closed_loop(flights, i):
    """Force gains ∝ m and moment gains ∝ I make the position response vehicle-independent.

    Only the gyroscopic term ω × Iω (inertia ratios differ) separates the two runs.
    """
    _, states, _ = flights
    np.testing.assert_allclose(states[:, i, 0:3], states[:, i + 1, 0:3], atol=2e-3)


@pytest.mark.parametrize("law", LAWS)
def test_raw_rate_derivative_diverges_without_lag_and_the_filter_keeps_it_stable(law):
    """Rate-D loop gain kd/I > 1 (1.48 Mellinger, 1.06 PID): the raw quotient is unstable."""
    gains_type, update, init, _ = LAWS[law]
    terms = VehicleTerms.from_vehicle(LARGE_AM)
    inertia = np.array([LARGE_AM.I_xx, LARGE_AM.I_yy, LARGE_AM.I_zz])
    base = gains_type.for_vehicle(LARGE_AM)
    kd_field = "kd_omega" if law == "mellinger" else "kd_rate"
    assert getattr(base, kd_field)[0] / LARGE_AM.I_xx > 1.0
    peaks = {}
    for cutoff in (np.inf, 30.0):
        g = base.replace(d_filter_hz=cutoff)
        x = (np.array([0, 0, 1.0]), np.zeros(3), _rot(0, 0.05), np.zeros(3))
        cs = init()
        peak = 0.0
        with np.errstate(all="ignore"):
            for _ in range(250):  # 0.5 s
                U, _, _, cs = update(g, terms, _thesis_state(*x), _ref(), cs, DT)
                x = _rigid_step(x, U, LARGE_AM.mass, inertia, DT)
                peak = max(peak, float(np.nan_to_num(np.abs(x[3]).max(), nan=np.inf)))
        peaks[cutoff] = peak
    assert peaks[np.inf] > 10.0  # rad/s: diverging
    assert peaks[30.0] < 1.0


# -- the firmware's behaviour at thrust ≤ 0 and on the first step ----------------------------------
def test_thrust_at_or_below_zero_zeroes_the_moments_and_resets_every_integral():
    """controllerMellingerReset (every release 2018.10-2026.08): upside down, F·z_B < 0, so the
    moments are 0 and ∫e_p, ∫e_R go back to 0 whatever they held; U1 is 0."""
    g = MellingerGains.for_vehicle(CRAZYFLIE)
    held = initial_mellinger_state()._replace(
        pos_integral=np.array([0.1, -0.2, 0.3]), att_integral=np.array([0.05, -0.04, 0.2])
    )
    upside_down = _hover_state(s3=np.pi - 0.2, s18=1.0, s19=-2.0)
    U, _, _, new = mellinger_update(g, VehicleTerms.from_vehicle(CRAZYFLIE), upside_down, _ref(),
                                    held, DT)  # fmt: skip
    np.testing.assert_array_equal(U, [0.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(new.pos_integral, 0.0)
    np.testing.assert_array_equal(new.att_integral, 0.0)
    # right side up the same integrals are advanced and kept
    U, _, _, new = mellinger_update(g, VehicleTerms.from_vehicle(CRAZYFLIE), _hover_state(z=0.9),
                                    _ref(), held, DT)  # fmt: skip
    assert U[0] > 0
    np.testing.assert_allclose(new.pos_integral, held.pos_integral + DT * np.array([0, 0, -0.1]))
    np.testing.assert_allclose(new.att_integral, held.att_integral, atol=DT * 0.05)  # + dt·e_R


def test_the_first_update_sees_the_d_term_jump_from_a_zero_previous_rate():
    """The firmware's previous rate starts at 0 (a static 0, 'd part initialized'), so its first
    D term is kd_omega·(e_ω − 0)/dt: with the filter, a·e_ω/dt (a = dt·ω_c/(1 + dt·ω_c));
    ``started = 0`` gives 0 instead."""
    g = MellingerGains.for_vehicle(CRAZYFLIE)
    vt = VehicleTerms.from_vehicle(CRAZYFLIE)
    rates = np.array([0.3, -0.2, 0.1])  # thesis p, q, r
    x = _hover_state(s18=rates[0], s19=rates[1], s20=rates[2])
    U1, *_, st1 = mellinger_update(g, vt, x, _ref(), initial_mellinger_state(), DT)
    U0, *_, st0 = mellinger_update(g, vt, x, _ref(), initial_mellinger_state(started=0.0), DT)
    wc_dt = 2 * np.pi * float(g.d_filter_hz) * DT
    e_w = rates * PITCH_SIGN  # right-handed, ω_d = 0
    np.testing.assert_allclose(st1.rate_error_derivative, wc_dt / (1 + wc_dt) * e_w / DT)
    np.testing.assert_array_equal(st0.rate_error_derivative, 0.0)
    jump = -g.kd_omega * st1.rate_error_derivative * PITCH_SIGN  # thesis signs
    np.testing.assert_allclose(U1[1:] - U0[1:], jump, rtol=1e-12)
    ctrl = MellingerController(CRAZYFLIE)  # the Drake shell starts as the firmware does
    ctx = ctrl.CreateDefaultContext()
    started = ctrl.state_slice("started")
    assert ctx.get_discrete_state(0).value()[started][0] == 1.0


def test_gain_scaling_by_mass_is_a_stated_option_with_its_reference_mass():
    """for_vehicle scales kp, kd, ki by m/m_ref (the firmware does not: mellinger_gains_cf2 are
    its numbers on every airframe); m_ref 0.027 kg by default, 0.029 kg for 2025.09 on."""
    fw = mellinger_gains_cf2()
    for m_ref in (CF2_MASS, CF2_MASS_2025):
        g = MellingerGains.for_vehicle(CRAZYFLIE, reference_mass=m_ref)
        for f in ("kp", "kd", "ki"):
            np.testing.assert_allclose(getattr(g, f), getattr(fw, f) * CRAZYFLIE.mass / m_ref)
    np.testing.assert_allclose(fw.ki, [0.05, 0.05, 0.05])  # ki_xy = ki_z = 0.05 in every release
    with pytest.raises(ValueError, match="reference_mass must be positive"):
        MellingerGains.for_vehicle(CRAZYFLIE, reference_mass=0.0)
