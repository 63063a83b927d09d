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

from aerialftc.systems.faults import _loe_batch, fault_schedule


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

    def estimate_at(self, t) -> np.ndarray:
        """The estimate at time ``t`` (a float, or an array of times: (..., 4)):
        clip(f_e(t − delay) + noise, 1e-3, 1), f_e by the fault kernel."""
        times = np.asarray(t, dtype=float)
        flat = times.reshape(-1)
        f = np.empty((flat.size, 4))
        _loe_batch(self._sched, np.ascontiguousarray(flat - self._delay), f)
        if self._noise is not None:
            k = np.minimum(flat / self._period, len(self._noise) - 1).astype(np.int64)
            f = f + self._noise[k]
        f = np.clip(f, 1e-3, 1.0)
        return f[0] if times.ndim == 0 else f.reshape(times.shape + (4,))

    def _calc(self, context, output):
        output.SetFromVector(self.estimate_at(context.get_time()))
