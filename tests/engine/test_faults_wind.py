"""The stuck fault kinds (lock-in-place, float, hard-over) and wind (mean + Dryden gusts through
the body drag) in the fast engine, against the Drake diagram (aerialftc.engine vs
aerialftc.diagrams.flight).

Both call the same kernels — :func:`aerialftc.systems.faults.apply_faults_into` with the lock /
float latches updated at every plant step (the FaultInjector's discrete update), and
:func:`aerialftc.systems.wind.wind_drag_into` on the same seeded gust table (the WindDrag block)
at the state the discrete plant steps from — so every logged signal agrees to rounding: 1e-9 of
each signal's largest value here, up to the end of the flight, and the status and end time are
the same.
"""

from __future__ import annotations

import numpy as np
import pytest

from aerialftc import engine
from aerialftc.diagrams.flight import simulate
from aerialftc.scenario import load_scenario
from aerialftc.systems.faults import parse_faults
from aerialftc.systems.wind import WindSpec


def _faulted(name, duration, faults, w20=None):
    s = load_scenario(name).replace(duration=duration)
    s = s.replace(faults=tuple(x for f in faults for x in parse_faults(f)))
    if w20 is not None:
        s = s.replace(wind=WindSpec.low_altitude(w20, 1.5, direction=0.5))
    return s


def _agree(s):
    lf, ld = engine.fly(s), simulate(s)
    assert lf.status == ld.status and lf.sim_time_s == pytest.approx(ld.sim_time_s, abs=1e-12)
    assert set(lf.signals) == set(ld.signals) - {"controller_state"}
    for name, got in lf.signals.items():
        want = ld.signals[name]
        if name == "state":  # the accelerations differ by one step (documented in engine.fly)
            got, want = got[:, np.r_[0:12, 18:21]], want[:, np.r_[0:12, 18:21]]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * np.abs(want).max(),
                                   err_msg=name)  # fmt: skip
    return lf


def test_lock_float_hardover_and_wind_agree_with_the_diagram():
    """quad-tuning: rotor 2 locked at 1 s, rotor 4 free-wheeling in 20 ms bursts, rotor 1 at
    ω_max for 10 ms, in MIL-F-8785C gusts of a 6 m/s wind: the quadrotor is lost, at the same
    step, with the same signals up to it."""
    s = _faulted("quad-tuning", 3.0, ["2:lock@1.0", "4:float@1.5,on=0.02,off=0.5",
                                      "1:hardover@1.2,until=1.21"], w20=6.0)  # fmt: skip
    lf = _agree(s)
    eff = lf.signals["effectiveness"]  # effective / lagged speed, as the FaultInjector's port
    during = (lf.t > 1.202) & (lf.t < 1.208)
    assert np.all(eff[during, 0] > 1.0)  # hard-over: above the commanded speed
    assert np.ptp(lf.signals["wind"][:, 0]) > 0.5  # the gusts do blow


def test_lock_with_wind_on_the_arm_agrees_with_the_diagram():
    """sample-mission cut to 3 s (LARGE_AM, the arm through its joint schedule): rotor 2 locks
    over 0.2 s from 1 s in 5 m/s gusts; the flight completes in both engines."""
    s = _faulted("sample-mission", 3.0, ["2:lock@1.0,ramp=0.2"], w20=5.0)
    lf = _agree(s)
    assert lf.status == "completed"


def test_wind_tables_follow_each_particles_seed():
    """A population flown with noise seeds s_b flies particle b in the gusts the diagram draws
    for seed s_b (the scenario's seed): as engine.fly of the scenario with that seed, exactly."""
    s = _faulted("quad-tuning", 1.0, [], w20=6.0)
    from aerialftc.scenario import resolve_gains

    x = engine.simulate_population(s, _stack(resolve_gains(s), 2), seeds=np.array([3, 4]))
    for b, seed in enumerate((3, 4)):
        one = engine.fly(s.replace(seed=seed))
        np.testing.assert_array_equal(x.pose[b], one.signals["state"][:, :6])
    assert np.abs(x.pose[0] - x.pose[1]).max() > 1e-6


def _stack(gains, n):
    from dataclasses import fields, replace

    values = {f.name: getattr(gains, f.name) for f in fields(gains)}
    return replace(gains, **{k: np.tile(np.asarray(v, dtype=float), (n, 1))
                             for k, v in values.items() if np.ndim(v)})  # fmt: skip
