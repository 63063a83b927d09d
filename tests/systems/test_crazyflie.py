"""The Crazyflie firmware structure's equations: 7.1, the PWM fault on 2.86, the cmd ↔ U
conversions, yawThrust, and the four-DoF SMC against the six-DoF kernels."""

import numpy as np
import pytest

from aerialftc.controllers import preset
from aerialftc.systems.crazyflie import (
    POWER_DISTRIBUTION,
    FirmwareUnits,
    PwmFault,
    PwmToSpeed,
    command_to_control,
    control_to_command,
    crazyflie_smc_update,
    power_distribution,
)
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
