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

from aerialftc.jit import njit
from aerialftc.systems.faults import fault_schedule, loe_effectiveness_into


@njit
def estimate_into(sched, t, delay, noise, period, out):
    """clip(f_e(t − delay) + noise[⌊t / period⌋], 1e-3, 1) into ``out`` (4,) (kernel): the
    perfect FDD's estimate at ``t`` ≥ 0; ``noise`` (n, 4) held per period, the last row after
    its end, no rows for none."""
    loe_effectiveness_into(sched, t - delay, out)
    if noise.shape[0] > 0:
        k = int(min(t / period, noise.shape[0] - 1))
        for i in range(4):
            out[i] += noise[k, i]
    for i in range(4):
        out[i] = min(max(out[i], 1e-3), 1.0)


@njit
def _estimate_batch(sched, times, delay, noise, period, out):
    for i in range(times.size):
        estimate_into(sched, times[i], delay, noise, period, out[i])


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
        self._noise = noise * rng.standard_normal((n, 4)) if noise > 0 else np.zeros((0, 4))
        self.DeclareVectorOutputPort(
            "effectiveness_estimate", 4, self._calc, prerequisites_of_calc={self.time_ticket()}
        )

    def estimate_at(self, t) -> np.ndarray:
        """The estimate at time ``t`` ≥ 0 (a float, or an array of times: (..., 4)):
        clip(f_e(t − delay) + noise, 1e-3, 1), f_e by the fault kernel (:func:`estimate_into`)."""
        times = np.asarray(t, dtype=float)
        flat = np.ascontiguousarray(times.reshape(-1))
        f = np.empty((flat.size, 4))
        _estimate_batch(self._sched, flat, self._delay, self._noise, self._period, f)
        return f[0] if times.ndim == 0 else f.reshape(times.shape + (4,))

    def _calc(self, context, output):
        estimate_into(self._sched, context.get_time(), self._delay, self._noise, self._period,
                      output.get_mutable_value())  # fmt: skip
