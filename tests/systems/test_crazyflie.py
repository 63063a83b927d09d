"""The Crazyflie firmware structure's equations: 7.1, the PWM fault on 2.86, the cmd ↔ U
conversions, yawThrust, and the four-DoF SMC against the six-DoF kernels; the firmware Mellinger
and the power distribution of both saturation rules against the firmware's own outputs."""

import numpy as np
import pytest

from aerialftc.controllers import preset
from aerialftc.systems.crazyflie import (
    CONTROLLER_WORK,
    DEFAULT_FIRMWARE,
    FIRMWARE_RELEASES,
    POWER_DISTRIBUTION,
    CrazyflieController,
    FirmwareUnits,
    PwmFault,
    PwmToSpeed,
    command_to_control,
    control_to_command,
    crazyflie_controller_step,
    crazyflie_smc_update,
    firmware_commands_into,
    power_distribution,
)
from aerialftc.systems.mellinger import mellinger_gains_cf2
from aerialftc.systems.rotors import RotorFault, mix
from aerialftc.systems.smc import VehicleTerms, initial_state, smc_update
from aerialftc.vehicles import CRAZYFLIE, CRAZYFLIE_AM, GRAVITY


def test_power_distribution_hand_values():
    # eq 7.1 row by row: 40000 ∓ 500 ± 1000 ∓ 500
    pwm, sat = power_distribution([40000.0, 1000.0, -2000.0, 500.0])
    np.testing.assert_allclose(pwm, [38000.0, 41000.0, 41000.0, 40000.0], rtol=0, atol=1e-9)
    assert not sat.any()
    # clipped to the 16-bit register, flagged
    pwm, sat = power_distribution([65000.0, 0.0, 0.0, 1000.0])
    np.testing.assert_allclose(pwm, [64000.0, 65535.0, 64000.0, 65535.0])
    np.testing.assert_array_equal(sat, [False, True, False, True])
    # active FTC: each PWM divided by the estimated effectiveness
    pwm, _ = power_distribution([40000.0, 0.0, 0.0, 0.0], [1.0, 0.8, 1.0, 0.5])
    np.testing.assert_allclose(pwm, [40000.0, 50000.0, 40000.0, 65535.0])


def test_power_distribution_signs_match_the_mixer():
    # positive cmd_φ, cmd_θ, cmd_ψ must give positive U2, U3, U4 of 2.47 (thesis signs)
    base = np.array([41000.0, 0.0, 0.0, 0.0])
    U0 = command_to_control(base, CRAZYFLIE)
    for j in (1, 2, 3):
        cmd = base.copy()
        cmd[j] = 500.0
        dU = command_to_control(cmd, CRAZYFLIE) - U0
        assert dU[j] > 0
        others = [i for i in (1, 2, 3) if i != j]
        np.testing.assert_allclose(dU[others], 0.0, atol=1e-3 * abs(dU[j]))


def test_command_control_round_trip():
    rng = np.random.default_rng(0)
    for v in (CRAZYFLIE, CRAZYFLIE_AM):
        hover = v.pwm_map.pwm(v.hover_omega)
        cmd = np.column_stack(
            [
                rng.uniform(0.8, 1.05, 50) * hover,
                rng.uniform(-3000, 3000, (50, 3)),
            ]
        )
        cmd[:, 0] = np.minimum(cmd[:, 0], 65535 - 7000)  # inside the register: no clipping
        U = command_to_control(cmd, v)
        np.testing.assert_allclose(control_to_command(U, v), cmd, rtol=1e-9, atol=1e-6)
        np.testing.assert_allclose(command_to_control(control_to_command(U, v), v), U, rtol=1e-9)
        # U is 2.47 of the speeds that the inverse of 2.86 gives for the PWM of 7.1
        w = v.pwm_map.omega(cmd @ POWER_DISTRIBUTION.T)
        np.testing.assert_allclose(U, mix(w, v), rtol=1e-12)


def test_commanded_control_divides_the_pwm_by_the_estimate():
    """Fig 7.3: with an estimate f̂ each PWM of 7.1 is divided by f̂_i before 2.86 and 2.47, so
    the inverse path gives back the commands of the divided PWM, P⁻¹(P·cmd ÷ f̂) (7.1 is
    linear); a uniform f̂ = c is the commands scaled by 1/c."""
    rng = np.random.default_rng(3)
    for v in (CRAZYFLIE, CRAZYFLIE_AM):
        hover = v.pwm_map.pwm(v.hover_omega)
        cmd = np.column_stack([rng.uniform(0.6, 0.75, 20) * hover,
                               rng.uniform(-1500, 1500, (20, 3))])  # fmt: skip
        f_hat = rng.uniform(0.85, 1.0, (20, 4))
        U = command_to_control(cmd, v, f_hat)
        divided = (cmd @ POWER_DISTRIBUTION.T) / f_hat
        np.testing.assert_allclose(control_to_command(U, v),
                                   divided @ np.linalg.inv(POWER_DISTRIBUTION).T,
                                   rtol=1e-9)  # fmt: skip
        np.testing.assert_allclose(command_to_control(cmd, v, np.full(4, 0.9)),
                                   command_to_control(cmd / 0.9, v), rtol=1e-12)  # fmt: skip
        np.testing.assert_array_equal(command_to_control(cmd, v, np.ones(4)),
                                      command_to_control(cmd, v))  # fmt: skip


@pytest.mark.parametrize("vehicle", [CRAZYFLIE, CRAZYFLIE_AM])
def test_firmware_factors(vehicle):
    units = FirmwareUnits.for_vehicle(vehicle)
    hover_pwm = vehicle.pwm_map.pwm(vehicle.hover_omega)
    # massThrust = 132000 of the firmware is the 2.86 map's hover secant within 1 % (thesis numbers)
    weight = vehicle.mass * GRAVITY
    assert abs(hover_pwm / weight / units.mass_thrust - 1.0) < 0.01
    # yawThrust is the slope of U4 against cmd_ψ at hover (finite difference, 7.1 → 2.86 → 2.47)
    d = 20.0
    U_plus = command_to_control([hover_pwm, 0.0, 0.0, d], vehicle)
    U_minus = command_to_control([hover_pwm, 0.0, 0.0, -d], vehicle)
    slope = (U_plus[3] - U_minus[3]) / (2 * d)
    np.testing.assert_allclose(1.0 / units.yaw_thrust, slope, rtol=1e-5)
    with pytest.raises(ValueError, match="yaw_thrust"):
        FirmwareUnits(yaw_thrust=-1.0)


def _eval(system, port_in, value, t, out_port):
    ctx = system.CreateDefaultContext()
    ctx.SetTime(t)
    system.GetInputPort(port_in).FixValue(ctx, value)
    return system.GetOutputPort(out_port).Eval(ctx)


def test_pwm_fault_against_the_map():
    pwm = np.array([40000.0, 41000.0, 42000.0, 43000.0])
    faults = [RotorFault(rotor=2, loss=0.3, t=1.0), RotorFault(rotor=4, loss=0.2, t=1.0, ramp=2.0)]
    block = PwmFault(faults)
    np.testing.assert_allclose(_eval(block, "pwm", pwm, 0.5, "pwm"), pwm)
    out = _eval(block, "pwm", pwm, 2.0, "pwm")  # R2 stepped to 70 %, R4 halfway down its ramp
    np.testing.assert_allclose(out, pwm * [1.0, 0.7, 1.0, 0.9])
    np.testing.assert_allclose(_eval(block, "pwm", pwm, 2.0, "effectiveness"), [1, 0.7, 1, 0.9])
    # the speed the faulty PWM asks for is the increasing root of 2.86: a2 ω² + a1 ω + a0 = PWM
    w = _eval(PwmToSpeed(CRAZYFLIE), "pwm", out, 0.0, "rotor_speed_command")
    a2, a1, a0 = 0.0001164, -0.3556, 2188.0
    expected = (-a1 + np.sqrt(a1 * a1 - 4 * a2 * (a0 - out))) / (2 * a2)
    np.testing.assert_allclose(w, expected, rtol=1e-12)
    np.testing.assert_allclose(a2 * w**2 + a1 * w + a0, out, rtol=1e-12)
    # a 30 % PWM loss is a smaller loss of speed (the map is not proportional)
    w_healthy = CRAZYFLIE.pwm_map.omega(pwm[1])
    assert 0.7 < w[1] / w_healthy < 0.85


def test_four_dof_smc_matches_the_six_dof_kernels():
    """X, Y, Z, ψ of the Crazyflie SMC are the six-DoF SMC's laws: same surfaces, U4, and
    U_TZ = U1·cos θ cos φ; U_TX, U_TY = m·U_X, m·U_Y reproduce φ_d, θ_d of 3.6–3.7."""
    gains = preset("table7.2/ISMC_h")
    terms = VehicleTerms.from_vehicle(CRAZYFLIE)
    rng = np.random.default_rng(3)
    state = np.zeros(21)
    state[0:3] = rng.normal(0, 0.05, 3) + [0, 0, 1.0]
    state[3:6] = rng.normal(0, 0.05, 3)
    state[6:12] = rng.normal(0, 0.1, 6)
    ref = np.zeros(12)
    ref[2] = 1.0
    ref[3] = 0.1
    st = initial_state("ISMC_h", gains)
    st = st._replace(integral=rng.normal(0, 0.01, 6))
    force, u4, s4, new4 = crazyflie_smc_update("ISMC_h", terms, gains, state, ref, st, 0.002)
    U6, s6, att6, new6 = smc_update("ISMC_h", terms, gains, state, ref, st, 0.002)
    dofs = [0, 1, 2, 5]
    np.testing.assert_allclose(s4[dofs], s6[dofs], rtol=1e-12)
    np.testing.assert_allclose(s4[3:5], 0.0)
    np.testing.assert_allclose(u4, U6[3], rtol=1e-12)
    c = np.cos(state[3]) * np.cos(state[4])
    np.testing.assert_allclose(force[2], U6[0] * c, rtol=1e-12)
    np.testing.assert_allclose(new4.integral[dofs], new6.integral[dofs], rtol=1e-12)
    np.testing.assert_allclose(new4.integral[3:5], st.integral[3:5])  # roll, pitch untouched
    # the force direction asked of the Mellinger is the attitude 3.6–3.7 would ask for
    from aerialftc.systems.smc import virtual_to_attitude

    att = virtual_to_attitude(force[0] / terms.mass, force[1] / terms.mass, U6[0], ref[3],
                              terms.mass)  # fmt: skip
    np.testing.assert_allclose(att, att6, rtol=1e-9)


def test_hover_equilibrium_gives_hover_commands():
    from aerialftc.systems.crazyflie import CrazyflieController

    gains = preset("table7.2/ISMC")
    ctrl = CrazyflieController(CRAZYFLIE, "ISMC", gains)
    ctx = ctrl.CreateDefaultContext()
    state = np.zeros(21)
    state[2] = 1.0
    ref = np.zeros(12)
    ref[2] = 1.0
    ctrl.GetInputPort("state").FixValue(ctx, state)
    ctrl.GetInputPort("reference").FixValue(ctx, ref)
    xd = ctx.get_mutable_discrete_state()
    ctrl.CalcForcedDiscreteVariableUpdate(ctx, xd)
    ctx.SetDiscreteState(xd.get_vector().CopyToVector())
    cmd = ctrl.GetOutputPort("command").Eval(ctx)
    weight = CRAZYFLIE.mass * GRAVITY
    np.testing.assert_allclose(cmd, [132000.0 * weight, 0, 0, 0], atol=1e-6)
    U = ctrl.GetOutputPort("control").Eval(ctx)
    np.testing.assert_allclose(U[0], weight, rtol=0.01)  # massThrust vs the 2.86 map: < 1 %
    np.testing.assert_allclose(U[1:], 0.0, atol=1e-12)


# -- the firmware's own outputs ----------------------------------------------------------------
# Worked cases: bitcraze/crazyflie-firmware's controller_mellinger.c and
# power_distribution_quadrotor.c of release 2022.09 and of commit 2a18fc29 (2026.08), compiled
# unchanged (float32, gcc) and driven with these inputs; the numbers below are what they output.
# The firmware's control->yaw is −cmd_ψ here (its yaw sign, so that 7.1's rows are its m1..m4);
# its roll, pitch, yaw are int16 (truncated), its motors integers: the tolerances are the
# firmware's integer truncation (≤ 1 count per command, ≤ 4 PWM per motor).
RELEASES = ("2022.09", "2026.08")
# (thrust, roll, pitch, control->yaw) → motors m1..m4 of 2022.09 and of 2026.08
FIRMWARE_POWER_DISTRIBUTION = [
    ((70000, 20000, 0, 0), (60000, 60000, 65535, 65535), (45535, 45535, 65535, 65535)),
    ((70000, 0, 0, 0), (65535, 65535, 65535, 65535), (65535, 65535, 65535, 65535)),
    ((-500, 3000, 0, 0), (0, 0, 1000, 1000), (0, 0, 1000, 1000)),
    ((30000, 20000, -10000, 5000), (20000, 20000, 50000, 30000), (20000, 20000, 50000, 30000)),
    ((60000, -8000, 6000, -7000), (60000, 65535, 46000, 65535), (57535, 65535, 43535, 63535)),
    ((64000, 0, 4000, 3000), (65535, 59000, 65000, 63000), (65535, 55535, 61535, 59535)),
    ((2000, 9000, -7000, 0), (0, 1000, 10000, 3000), (0, 1000, 10000, 3000)),
    ((90000, -32000, 32000, 32000), (65535, 58000, 65535, 58000), (65535, 0, 1535, 0)),
]


def _project_command(fw_control):
    thrust, roll, pitch, yaw = fw_control
    return np.array([thrust, roll, pitch, -yaw], dtype=float)


def test_worked_example_thrust_70000_roll_20000_gives_each_releases_motors():
    """Issue 26's example: no clip before the mixing; 2022.09 clips each motor (the default),
    2026.08 takes the largest overshoot (14,465) off all four."""
    cmd = [70000.0, 20000.0, 0.0, 0.0]
    np.testing.assert_array_equal(power_distribution(cmd)[0], [60000, 60000, 65535, 65535])
    np.testing.assert_array_equal(power_distribution(cmd, saturation="reduce")[0],
                                  [45535, 45535, 65535, 65535])  # fmt: skip
    units = FirmwareUnits.for_vehicle(CRAZYFLIE_AM)
    assert units.saturation == "clip" and FIRMWARE_RELEASES[DEFAULT_FIRMWARE] == "clip"
    assert FirmwareUnits.for_vehicle(CRAZYFLIE_AM, "2026.08").saturation == "reduce"
    # the command keeps massThrust·thrust above the register: 70000 PWM from 0.530 N
    out = np.empty(4)
    firmware_commands_into(70000.0 / 132000.0, 0.0, 0.0, 0.0, 1.0, units.as_array(), out)
    assert out[0] == pytest.approx(70000.0, abs=1e-6)


@pytest.mark.parametrize("control, motors_2022, motors_2026", FIRMWARE_POWER_DISTRIBUTION)
def test_power_distribution_equals_the_firmwares_under_both_rules(control, motors_2022,
                                                                  motors_2026):  # fmt: skip
    cmd = _project_command(control)
    for rule, motors in (("clip", motors_2022), ("reduce", motors_2026)):
        pwm, sat = power_distribution(cmd, saturation=rule)
        np.testing.assert_allclose(pwm, motors, rtol=0, atol=4.0, err_msg=rule)
        raw = POWER_DISTRIBUTION @ cmd
        assert sat.tolist() == [abs(p - r) > 1e-9 for p, r in zip(pwm, raw, strict=True)]


def _firmware_mellinger(release="2022.09"):
    """The whole firmware Mellinger on CRAZYFLIE_AM as the firmware computes it: the firmware's
    gains, its raw D quotient (d_filter_hz = inf), the vehicle's mass as its mass parameter."""
    ctrl = CrazyflieController(
        CRAZYFLIE_AM, "Mellinger", release=release,
        attitude_gains=mellinger_gains_cf2().replace(d_filter_hz=np.inf),
    )  # fmt: skip
    return ctrl, ctrl.kernel_arrays()


def _step(ctrl, args, xd, x, r):
    out = np.empty_like(xd)
    crazyflie_controller_step(False, *args, xd, x, r, 0.002, out, np.empty(CONTROLLER_WORK))
    return out


def _thesis_state(pos=(0.0, 0.0, 1.0), ang=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0),
                  rates=(0.0, 0.0, 0.0)):  # fmt: skip
    x = np.zeros(21)
    x[0:3], x[3:6], x[6:9], x[18:21] = pos, ang, vel, rates
    return x


def _reference(pos=(0.0, 0.0, 1.0, 0.0), vel=(0.0, 0.0, 0.0, 0.0), acc=(0.0, 0.0, 0.0, 0.0)):
    r = np.zeros(12)
    r[0:4], r[4:8], r[8:12] = pos, vel, acc
    return r


def _firmware_integrals(ctrl, xd):
    """The firmware's i_error_x, y, z and i_error_m_x, y, z of this state: it integrates
    p_d − p (here p − p_d) and −eR_fw with eR_fw = 2·e_R (no ½) and its y in the firmware's
    flipped pitch."""
    p, a = xd[ctrl.state_slice("pos_integral")], xd[ctrl.state_slice("att_integral")]
    return np.concatenate([-p, [-2.0 * a[0], 2.0 * a[1], -2.0 * a[2]]])


def _assert_firmware_step(ctrl, xd, control, integrals, where=""):
    cmd = xd[ctrl.state_slice("command")]
    np.testing.assert_allclose(cmd, _project_command(control), rtol=0, atol=1.0, err_msg=where)
    np.testing.assert_allclose(_firmware_integrals(ctrl, xd), integrals, rtol=0, atol=1e-6,
                               err_msg=where)  # fmt: skip


# CRAZYFLIE_AM (hover 55,889 PWM), one step from the initial state: the inputs (thesis state and
# reference), the firmware's (thrust, roll, pitch, yaw), its six integrals, its motors in each
# release (identical commands in both releases: only the saturation rule differs)
FIRMWARE_STEPS = {
    "level": (
        dict(pos=(0.05, -0.03, 1.02), ang=(0.02, -0.01, 0.1), vel=(0.1, 0.05, 0.05),
             rates=(0.1, -0.05, 0.02)),
        dict(pos=(0.0, 0.0, 1.0, 0.2), vel=(0.2, 0.0, 0.1, 0.1), acc=(0.5, -0.2, -3.0, 0.0)),
        (38178.15, -10135, -2560, -13025),
        (-1e-4, 6e-5, -4e-5, 5.328071e-05, -2.445913e-04, 4.021625e-04),
        (28940, 57550, 21366, 44856), (28940, 57550, 21366, 44856),
    ),
    "above the register (no clip before the mixing)": (
        dict(pos=(0.0, 0.0, 0.5), ang=(0.3, 0.0, 0.0), vel=(0.0, 0.0, -1.0)),
        dict(acc=(0.0, 0.0, 2.0, 0.0)),
        (193541.22, -32000, 0, 0),
        (0.0, 0.0, 1e-3, -1.182081e-3, 0.0, 0.0),
        (65535, 65535, 65535, 65535), (65535, 65535, 33535, 33535),
    ),
    "inverted (thrust < 0: moments 0, integrals reset)": (
        dict(ang=(3.0, 0.1, 0.5), rates=(2.0, -1.0, 0.5)),
        dict(),
        (-55053.02, 0, 0, 0),
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        (0, 0, 0, 0), (0, 0, 0, 0),
    ),
    "first step with rates (the D term's jump from 0)": (
        dict(rates=(0.3, -0.2, 0.1)),
        dict(),
        (55888.75, -32000, 24000, 1200),
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        (65535, 58688, 29088, 50688), (65535, 39135, 9535, 31135),
    ),
}  # fmt: skip


@pytest.mark.parametrize("case", list(FIRMWARE_STEPS))
@pytest.mark.parametrize("release", RELEASES)
def test_one_step_of_the_firmware_mellinger_equals_the_firmwares(case, release):
    xs, rs, control, integrals, motors_2022, motors_2026 = FIRMWARE_STEPS[case]
    ctrl, args = _firmware_mellinger(release)
    xd = _step(ctrl, args, ctrl.initial_state(), _thesis_state(**xs), _reference(**rs))
    _assert_firmware_step(ctrl, xd, control, integrals)
    motors = motors_2022 if release == "2022.09" else motors_2026
    pwm, _ = power_distribution(xd[ctrl.state_slice("command")],
                                saturation=ctrl.units.saturation)  # fmt: skip
    np.testing.assert_allclose(pwm, motors, rtol=0, atol=4.0)


# A tumble: roll through inverted and back (φ = 0.4·k rad at step k, rates (20, 0.5, 0.2) rad/s,
# at (0.02, −0.01, 0.95) m moving (0.1, 0, −0.2) m/s, ψ = 0.1, θ = 0.05; hover reference at 1 m),
# 2022.09's output at each step: (thrust, roll, pitch, yaw) and 10⁴ × (i_error_x, y, z,
# i_error_m_x, y, z) (m·s, rad·s).
FIRMWARE_TUMBLE = [
    (74787.2, -32000, -32000, 14323, -0.4, 0.2, 1, -0.480207, -0.0364491, -3.97433),
    (68535.8, -32000, -7416, 13860, -0.8, 0.4, 2, -16.4596, 0.701592, -7.7942),
    (51463.8, -32000, -5130, 12528, -1.2, 0.6, 3, -45.4155, 2.09283, -11.1702),
    (26266.3, -32000, -3630, 10539, -1.6, 0.8, 4, -82.7762, 3.91283, -13.883),
    (-3078.58, 0, 0, 0, 0, 0, 0, 0, 0, 0),
    (-31935.8, 0, 0, 0, 0, 0, 0, 0, 0, 0),
    (-55751.8, 0, 0, 0, 0, 0, 0, 0, 0, 0),
    (-70765.9, 0, 0, 0, 0, 0, 0, 0, 0, 0),
    (-74607.5, 0, 0, 0, 0, 0, 0, 0, 0, 0),
    (-66670.2, 0, 0, 0, 0, 0, 0, 0, 0, 0),
    (-48207.2, 0, 0, 0, 0, 0, 0, 0, 0, 0),
    (-22133.4, 0, 0, 0, 0, 0, 0, 0, 0, 0),
    (7434.88, -32000, -17036, 8864, -0.4, 0.2, 1, 39.7031, -2.01038, -2.1547),
    (35829.8, -32000, -16260, 11138, -0.8, 0.4, 2, 74.7263, -3.79908, -5.06734),
    (58568.3, -32000, -14512, 12973, -1.2, 0.6, 3, 99.5401, -5.08841, -8.59178),
    (72060.5, -32000, -12068, 14081, -1.6, 0.8, 4, 110.227, -5.67953, -12.4852),
]  # fmt: skip


def test_a_tumble_resets_every_integral_as_the_firmware():
    ctrl, args = _firmware_mellinger()
    xd = ctrl.initial_state()
    for k, row in enumerate(FIRMWARE_TUMBLE):
        x = _thesis_state(pos=(0.02, -0.01, 0.95), ang=(0.4 * k, 0.05, 0.1), vel=(0.1, 0.0, -0.2),
                          rates=(20.0, 0.5, 0.2))  # fmt: skip
        xd = _step(ctrl, args, xd, x, _reference())
        _assert_firmware_step(ctrl, xd, row[:4], np.array(row[4:]) * 1e-4, where=f"step {k}")
        if row[0] <= 0:  # after thrust ≤ 0 every integral is exactly 0
            assert not _firmware_integrals(ctrl, xd).any()
            np.testing.assert_array_equal(xd[ctrl.state_slice("command")][1:], 0.0)


def test_release_names_and_rules_are_checked():
    with pytest.raises(ValueError, match="firmware release '2023.01'"):
        FirmwareUnits.for_vehicle(CRAZYFLIE, "2023.01")
    with pytest.raises(ValueError, match="saturation 'cap'"):
        power_distribution([40000.0, 0.0, 0.0, 0.0], saturation="cap")
    with pytest.raises(ValueError, match="attitude_gains must be MellingerGains"):
        CrazyflieController(CRAZYFLIE, "Mellinger", attitude_gains={"kR": 1.0})
