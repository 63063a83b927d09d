"""Mixer (2.47) and its inverse, rotor lag (2.88), faults (2.48), rotor wrench (2.32-2.46)."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

from aerialftc.systems.rotors import (
    FaultInjector,
    Mixer,
    RotorFault,
    RotorLag,
    effectiveness_at,
    inverse_mix,
    mix,
    mixer_matrix,
    rotor_lag_step,
    rotor_wrench,
)
from aerialftc.vehicles import CRAZYFLIE, LARGE_AM, RPM_TO_RAD_S


@pytest.mark.parametrize("vehicle", [CRAZYFLIE, LARGE_AM])
def test_inverse_mixer_then_mixer_is_identity_on_feasible_inputs(vehicle):
    rng = np.random.default_rng(0)
    w = rng.uniform(0.3, 0.95, size=(200, 4)) * vehicle.omega_max
    U = mix(w, vehicle)
    w_back, sat = inverse_mix(U, vehicle)
    assert not sat.any()
    np.testing.assert_allclose(w_back, w, rtol=1e-10)
    np.testing.assert_allclose(mix(w_back, vehicle), U, rtol=1e-10, atol=1e-15)


def test_infeasible_inputs_saturate_and_say_so():
    v = LARGE_AM
    too_much = np.array([5 * v.mass * 9.81, 0, 0, 0])  # beyond four rotors at omega_max
    w, sat = inverse_mix(too_much, v)
    assert sat.all() and np.allclose(w, v.omega_max)
    negative = np.array([0.1, 5.0, 0, 0])  # a roll moment no positive thrust can give
    w, sat = inverse_mix(negative, v)
    assert sat[:2].all() and np.all(w >= v.omega_min)


def test_mixer_rows_are_the_rotor_moments():
    """Row 2 is the moment about +x of the rotor thrusts at their positions, row 3 about -y."""
    v = LARGE_AM
    M = mixer_matrix(v)
    r = v.rotor_positions
    np.testing.assert_allclose(M[1], v.k * r[:, 1])  # τ_x = Σ y_i F_i
    np.testing.assert_allclose(M[2], v.k * r[:, 0])  # -τ_y = Σ x_i F_i
    np.testing.assert_allclose(M[3], v.c_Q * np.array([-1, 1, -1, 1]))


def test_fault_compensation_divides_speeds():
    v = LARGE_AM
    U = np.array([v.mass * 9.81, 0, 0, 0])
    f_hat = np.array([1.0, 1.0, 0.9, 1.0])
    w, _ = inverse_mix(U, v)
    wc, _ = inverse_mix(U, v, f_hat)
    np.testing.assert_allclose(wc, w / f_hat)
    # through the faulty rotor (2.48) the compensated speeds realise the desired U
    np.testing.assert_allclose(mix(f_hat * wc, v), U, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("direction", ["up", "down"])
def test_rotor_lag_step_response_is_closed_form(direction):
    """A held step command: ω(t) = ω_cmd + (ω0 − ω_cmd) exp(−t/T_c), T_c by direction (2.88)."""
    v = CRAZYFLIE
    w0, wc = (10000.0, 20000.0) if direction == "up" else (20000.0, 10000.0)
    T = v.T_c_up if direction == "up" else v.T_c_down
    b = DiagramBuilder()
    lag = b.AddSystem(RotorLag(v, period=1e-3, initial=np.full(4, w0)))
    cmd = b.AddSystem(ConstantVectorSource(np.full(4, wc)))
    b.Connect(cmd.get_output_port(), lag.GetInputPort("rotor_speed_command"))
    log = b.AddSystem(VectorLogSink(4, 1e-3))
    b.Connect(lag.GetOutputPort("rotor_speed"), log.get_input_port())
    sim = Simulator(b.Build())
    sim.AdvanceTo(0.5)
    data = log.FindLog(sim.get_context())
    t, w = data.sample_times(), data.data()[0]
    # the log at t = k·dt reads the state after k updates of period dt
    expected = wc + (w0 - wc) * np.exp(-t / T)
    np.testing.assert_allclose(w, expected, rtol=1e-12)
    assert abs(w[-1] - wc) < 1e-2 * abs(w0 - wc) or t[-1] < 5 * T
    # the pure function is the same formula for any step length
    np.testing.assert_allclose(
        rotor_lag_step(w0, wc, 0.05, v.T_c_up, v.T_c_down),
        wc + (w0 - wc) * np.exp(-0.05 / T),
        rtol=1e-14,
    )


def test_faults_step_ramp_and_validation():
    faults = [RotorFault(3, 0.1, 2.0), RotorFault(1, 0.5, 1.0, ramp=2.0)]
    f = effectiveness_at(np.array([0.0, 1.999, 2.0, 2.0 + 1e-9, 3.0, 5.0]), faults)
    np.testing.assert_allclose(f[:, 2], [1, 1, 0.9, 0.9, 0.9, 0.9])
    np.testing.assert_allclose(f[:, 0], [1, 1 - 0.5 * 0.4995, 0.75, 0.75, 0.5, 0.5], atol=1e-9)
    assert RotorFault.parse("3:0.1@12") == RotorFault(3, 0.1, 12.0)
    for bad in ["5:0.1@1", "0:0.1@1", "3:1.0@1", "3:-0.1@1", "3:0.1", "x:0.1@1", "3:0.1@-1"]:
        with pytest.raises(ValueError, match="fault"):
            RotorFault.parse(bad)


def test_fault_injector_scales_speeds():
    inj = FaultInjector([RotorFault(3, 0.25, 1.0)])
    ctx = inj.CreateDefaultContext()
    inj.GetInputPort("rotor_speed").FixValue(ctx, np.full(4, 1000.0))
    ctx.SetTime(2.0)
    np.testing.assert_allclose(inj.GetOutputPort("rotor_speed").Eval(ctx), [1000, 1000, 750, 1000])
    np.testing.assert_allclose(inj.GetOutputPort("effectiveness").Eval(ctx), [1, 1, 0.75, 1])


def test_mixer_block_reports_saturation():
    v = LARGE_AM
    m = Mixer(v)
    ctx = m.CreateDefaultContext()
    m.GetInputPort("control").FixValue(ctx, np.array([100.0, 0, 0, 0]))
    np.testing.assert_allclose(m.GetOutputPort("rotor_speed_command").Eval(ctx), v.omega_max)
    np.testing.assert_allclose(m.GetOutputPort("saturated").Eval(ctx), 1.0)


def test_gyroscopic_moment_matches_2_44():
    v = LARGE_AM
    w = np.array([30000.0, 31000.0, 29000.0, 32000.0])
    pqr = np.array([0.4, -0.3, 0.2])
    _, tau = rotor_wrench(w, pqr, v)
    _, tau0 = rotor_wrench(w, np.zeros(3), v)
    wbar = (-w[0] + w[1] - w[2] + w[3]) * RPM_TO_RAD_S
    np.testing.assert_allclose(tau - tau0, v.I_r * np.array([pqr[1] * wbar, -pqr[0] * wbar, 0]))
