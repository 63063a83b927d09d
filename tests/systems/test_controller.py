"""Tests of the SlidingModeController LeafSystem (aerialftc.systems.controller)."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from aerialftc.controllers import CONTROLLER_NAMES, default_gains, preset
from aerialftc.systems.controller import SlidingModeController
from aerialftc.vehicles import CRAZYFLIE, GRAVITY, LARGE_AM

DT = 1.0 / 500.0


def _fixed(ctrl, z=0.9, z_ref=1.0):
    ctx = ctrl.CreateDefaultContext()
    x = np.zeros(21)
    x[2] = z
    r = np.zeros(12)
    r[2] = z_ref
    ctrl.GetInputPort("state").FixValue(ctx, x)
    ctrl.GetInputPort("reference").FixValue(ctx, r)
    return ctx


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_ports_sizes_names_and_no_feedthrough(name):
    ctrl = SlidingModeController(LARGE_AM, name)
    assert ctrl.GetInputPort("state").size() == 21
    assert ctrl.GetInputPort("reference").size() == 12
    sizes = {
        p: ctrl.GetOutputPort(p).size()
        for p in ("control", "sliding_surface", "attitude_reference", "controller_state")
    }
    assert sizes["control"] == 4 and sizes["sliding_surface"] == 6
    assert sizes["attitude_reference"] == 2
    assert sizes["controller_state"] == len(ctrl.controller_state_names())
    assert not ctrl.HasAnyDirectFeedthrough()
    ctx = _fixed(ctrl)
    # before the first update the held control is hover thrust
    np.testing.assert_allclose(
        ctrl.GetOutputPort("control").Eval(ctx), [LARGE_AM.mass * GRAVITY, 0, 0, 0]
    )


def test_state_blocks_follow_the_structure():
    names = SlidingModeController(LARGE_AM, "AISMC_rh").controller_state_names()
    assert names[:4] == ["U_U1", "U_U2", "U_U3", "U_U4"]
    assert "integral_X" in names and "r0_yaw" in names and "r1_pitch" in names
    assert not any(n.startswith("alpha") or n.startswith("u_b") for n in names)
    names = SlidingModeController(LARGE_AM, "CSTSMC").controller_state_names()
    assert "u_b_Z" in names and not any(n.startswith("integral") for n in names)


def test_simulated_updates_integrate_and_hold_closed_form_output():
    """Six periodic updates (t = 0, …, 0.010 s) of ISMC with a constant 0.1 m height error."""
    ctrl = SlidingModeController(LARGE_AM, "ISMC")
    g = ctrl.gains
    ctx = _fixed(ctrl)
    Simulator(ctrl, ctx).AdvanceTo(0.011)
    xs = ctrl.GetOutputPort("controller_state").Eval(ctx)
    integral = xs[ctrl.state_slice("integral")]
    assert integral[2] == pytest.approx(-0.1 * 6 * DT, rel=1e-12)  # forward Euler ∫e
    # the held U is the one computed at the 6th update, with ∫e of five steps (3.30, 3.31)
    s_z = g.c1[2] * -0.1 + g.c2[2] * (-0.1 * 5 * DT)
    u1 = LARGE_AM.mass * (-g.k1[2] * np.sign(s_z) - g.k2[2] * s_z - g.c2[2] * -0.1 + GRAVITY)
    np.testing.assert_allclose(ctrl.GetOutputPort("sliding_surface").Eval(ctx)[2], s_z, rtol=1e-12)
    np.testing.assert_allclose(
        ctrl.GetOutputPort("control").Eval(ctx), [u1, 0, 0, 0], rtol=1e-12, atol=1e-12
    )


def test_cloned_contexts_are_independent():
    ctrl = SlidingModeController(LARGE_AM, "AISMC_p")
    ctx = _fixed(ctrl)
    clone = ctx.Clone()
    Simulator(ctrl, ctx).AdvanceTo(0.05)
    before = ctrl.GetOutputPort("controller_state").Eval(clone)
    np.testing.assert_allclose(before[ctrl.state_slice("U")], [LARGE_AM.mass * GRAVITY, 0, 0, 0])
    alpha = ctrl.GetOutputPort("controller_state").Eval(ctx)[ctrl.state_slice("alpha")]
    np.testing.assert_allclose(before[ctrl.state_slice("alpha")], ctrl.gains.alpha_i)
    assert not np.allclose(alpha, ctrl.gains.alpha_i)


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="unknown controller"):
        SlidingModeController(LARGE_AM, "ismc")
    with pytest.raises(ValueError, match="ISMCGains"):
        SlidingModeController(LARGE_AM, "ISMC", default_gains("ISMC_h"))
    with pytest.raises(ValueError, match="period"):
        SlidingModeController(LARGE_AM, "ISMC", period=0.0)
    with pytest.raises(ValueError, match="no default gains"):
        SlidingModeController(CRAZYFLIE, "CSTSMC")
    # a Crazyflie preset builds
    SlidingModeController(CRAZYFLIE, "ISMC_h", preset("table7.2/ISMC_h"))
