"""The perfect FDD: the true rotor effectiveness, optionally late and noisy.

Output port ``effectiveness_estimate`` (4) = clip(f_e(t − delay) + noise, 1e-3, 1), where f_e is
the loss-of-effectiveness part of the fault schedule (2.48;
:func:`aerialftc.systems.faults.loe_effectiveness_into`: the true f_e of ``loe`` and ``total``
faults, 0 for a floating rotor, 1 for a rotor locked or hard-over — the compensation of eq 3.1
divides speeds by f̂ and has nothing to divide for a rotor stuck at a speed) and the noise is a
seeded Gaussian sequence held for each control period — precomputed at construction, so the
block is stateless and a seed reproduces it. The neural FDD provides the same port.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from aerialftc.systems.faults import fault_schedule, loe_effectiveness_into


class PerfectFdd(LeafSystem):
    def __init__(self, faults, *, delay=0.0, noise=0.0, seed=0, period=0.002, duration=60.0):
        super().__init__()
        if delay < 0 or noise < 0 or period <= 0 or duration <= 0:
            raise ValueError("PerfectFdd needs delay >= 0, noise >= 0, period > 0, duration > 0")
        self._faults = tuple(faults)
        self._sched = fault_schedule(self._faults)
        self._delay = float(delay)
        self._period = float(period)
        n = int(np.ceil(duration / period)) + 2
        rng = np.random.default_rng(seed)
        self._noise = noise * rng.standard_normal((n, 4)) if noise > 0 else None
        self.DeclareVectorOutputPort(
            "effectiveness_estimate", 4, self._calc, prerequisites_of_calc={self.time_ticket()}
        )

    def _calc(self, context, output):
        t = context.get_time()
        f = np.empty(4)
        loe_effectiveness_into(self._sched, t - self._delay, f)
        if self._noise is not None:
            k = min(int(t / self._period), len(self._noise) - 1)
            f = f + self._noise[k]
        output.SetFromVector(np.clip(f, 1e-3, 1.0))
