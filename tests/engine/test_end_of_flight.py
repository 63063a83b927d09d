"""A flight that the monitor stops: the fast engine logs what the diagram logs, to the last
sample (the diagram's loggers publish at the instant its monitor stops the flight)."""

import numpy as np

from aerialftc import engine
from aerialftc.diagrams.flight import simulate
from aerialftc.scenario import load_scenario
from aerialftc.systems.faults import RotorFault


def test_a_stopped_flight_logs_its_last_sample_in_both_engines():
    # rotor 1 lost at 1 s: the quadrotor tilts past 80° at 1.12 s, a control instant
    sc = load_scenario("quad-tuning").replace(
        faults=(RotorFault(1, kind="total", t=1.0),), duration=2.0
    )
    fast, drake = engine.fly(sc), simulate(sc)
    assert fast.status == drake.status == "diverged"
    assert abs(fast.sim_time_s - drake.sim_time_s) < 1e-12
    np.testing.assert_allclose(fast.t, drake.t, rtol=0, atol=1e-12)
    assert abs(fast.t[-1] - drake.sim_time_s) < 1e-12  # the stopping instant is logged
    for name in ("state", "control", "control_actual", "sliding_surface"):
        a, b = fast.signals[name], drake.signals[name]
        if name == "state":  # pose and rates (the engine docstring: accelerations differ O(h))
            a, b = a[:, :12], b[:, :12]
        assert a.shape == b.shape, name
        scale = np.max(np.abs(b), axis=0) + 1e-12
        assert np.max(np.abs(a - b) / scale) < 1e-9, name
    assert np.all(fast.signals["state"][-1, :3] != 0.0)  # written, not the zeros of an unused row
