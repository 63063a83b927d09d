"""The held perfect FDD (one-shot events before each change) against the time-evaluated one:
the same estimate at every plant step, read before and after the step's updates."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import VectorLogSink, ZeroOrderHold

from aerialftc.fdd.perfect import HeldPerfectFdd, PerfectFdd, make_perfect_fdd
from aerialftc.systems.faults import RotorFault

FAULTS = (RotorFault(3, 0.1, 0.2005), RotorFault(1, 0.25, 0.3, until=0.45),
          RotorFault(2, kind="total", t=0.0), RotorFault(4, kind="lock", t=0.1))  # fmt: skip


# an onset whose switching instant lies 4e-13 s past a plant instant (inside 1e-12·b of it)
NEAR_GRID = (RotorFault(3, 0.1, 0.2 + 1e-9 + 4e-13), RotorFault(1, 0.2, 0.35))


@pytest.mark.parametrize("faults, delay", [(FAULTS, 0.0), (FAULTS, 0.0123), (FAULTS, 0.05),
                                           (NEAR_GRID, 0.0)])  # fmt: skip
def test_held_estimate_is_the_perfect_fdds_at_every_step(faults, delay):
    h = 1e-3
    b = DiagramBuilder()
    logs = []
    for fdd in (HeldPerfectFdd(faults, delay=delay, time_step=h), PerfectFdd(faults, delay=delay)):
        src = b.AddSystem(fdd)
        sampler = b.AddSystem(ZeroOrderHold(h, 4))  # the value an update at t_k reads
        b.Connect(src.GetOutputPort("effectiveness_estimate"), sampler.get_input_port())
        for port in (src.GetOutputPort("effectiveness_estimate"), sampler.get_output_port()):
            sink = b.AddSystem(VectorLogSink(4, h))  # published after the step's updates
            b.Connect(port, sink.get_input_port())
            logs.append(sink)
    diagram = b.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(0.6)
    ctx = sim.get_context()
    held, held_pre, ref, ref_pre = (s.FindLog(ctx).data() for s in logs)
    np.testing.assert_array_equal(held, ref)
    np.testing.assert_array_equal(held_pre, ref_pre)
    assert len(np.unique(ref.T, axis=0)) >= 3  # the changes were crossed
    assert held.shape[1] == 601


def test_make_perfect_fdd_picks_the_held_one_where_it_applies():
    assert isinstance(make_perfect_fdd(FAULTS), HeldPerfectFdd)
    assert isinstance(make_perfect_fdd(FAULTS, noise=0.01), PerfectFdd)
    assert isinstance(make_perfect_fdd(FAULTS, time_step=0.0), PerfectFdd)
    ramp = (RotorFault(1, 0.2, 1.0, ramp=0.5),)
    assert isinstance(make_perfect_fdd(ramp), PerfectFdd)
    with pytest.raises(ValueError, match="abrupt"):
        HeldPerfectFdd(ramp)
