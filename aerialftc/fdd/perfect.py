"""The perfect FDD: the true rotor effectiveness, optionally late and noisy.

Output port ``effectiveness_estimate`` (4) = clip(f_e(t − delay) + noise, 1e-3, 1), where f_e is
the loss-of-effectiveness part of the fault schedule (2.48;
:func:`aerialftc.systems.faults.loe_effectiveness_into`: the true f_e of ``loe`` and ``total``
faults, 0 for a floating rotor, 1 for a rotor locked or hard-over — the compensation of eq 3.1
divides speeds by f̂ and has nothing to divide for a rotor stuck at a speed) and the noise is a
seeded Gaussian sequence held for each control period — precomputed at construction, so the
block is stateless and a seed reproduces it. The neural FDD provides the same port.

:func:`make_perfect_fdd` gives, for a discrete plant, abrupt faults and no noise (the estimate
is then piecewise constant: it changes at a few instants), :class:`HeldPerfectFdd`: the same
estimate at every plant step, held as discrete state that one-shot events rewrite just before
each change, read through Drake's state output port — no Python call per read, and the mixer's
compensation, which reads it every plant step, is then recomputed only when U or f̂ changes.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import LeafSystem

from aerialftc.jit import njit
from aerialftc.systems.faults import TIME_TOLERANCE, fault_schedule, loe_effectiveness_into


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


def _delayed_threshold(edge: float, delay: float) -> float:
    """The smallest float t with (t − delay) + TIME_TOLERANCE ≥ ``edge`` in floating point:
    where :func:`estimate_into` (through the fault windows) counts ``edge`` as passed."""

    def passed(t):
        return (t - delay) + TIME_TOLERANCE >= edge

    t = edge + delay - TIME_TOLERANCE
    while passed(t):
        t = math.nextafter(t, -math.inf)
    while not passed(t):
        t = math.nextafter(t, math.inf)
    return t


def held_estimate_changes(faults, delay=0.0):
    """(f̂ at t = 0, [(b, f̂ from b on), …] for b > 0 in increasing order) of the noiseless
    perfect FDD of abrupt (``ramp`` = 0), non-intermittent ``faults``, each value
    :func:`estimate_into` itself at its instant; None for any other schedule (the estimate is
    then not piecewise constant, or its pieces are not these)."""
    faults = tuple(faults)
    if any(f.ramp != 0.0 or f.on != 0.0 for f in faults):
        return None
    sched = fault_schedule(faults)
    no_noise = np.zeros((0, 4))
    edges = {f.t for f in faults} | {f.until for f in faults if math.isfinite(f.until)}
    breaks = sorted({_delayed_threshold(e, float(delay)) for e in edges})

    def at(t):
        out = np.empty(4)
        estimate_into(sched, t, float(delay), no_noise, 1.0, out)
        return out

    return at(0.0), [(b, at(b)) for b in breaks if b > 0.0]


class HeldPerfectFdd(LeafSystem):
    """The noiseless perfect FDD of abrupt faults for a discrete plant of step ``time_step``:
    output ``effectiveness_estimate`` (4) — :class:`PerfectFdd`'s number at every plant step —
    as Drake's state output port of a held discrete state (initially f̂(0)). For each change
    at b (:func:`held_estimate_changes`) a one-shot event at b − ε (ε = min(1e-12·max(1, b),
    b/2, time_step/4, half the gap from the last plant instant before b)) writes the new
    value: the plant steps before b see the old value, those from b on the new one, as with
    PerfectFdd (the simulator takes one extra step at b − ε, where nothing but this event
    happens)."""

    def __init__(self, faults, *, delay=0.0, time_step=1e-3):
        super().__init__()
        if delay < 0 or not time_step > 0:
            raise ValueError("HeldPerfectFdd needs delay >= 0 and time_step > 0")
        changes = held_estimate_changes(faults, delay)
        if changes is None:
            raise ValueError("HeldPerfectFdd takes abrupt, non-intermittent faults; use "
                             "PerfectFdd (make_perfect_fdd) for the others")  # fmt: skip
        self._faults = tuple(faults)
        self._sched = fault_schedule(self._faults)
        self._delay = float(delay)
        initial, self._changes = changes
        self._xd = self.DeclareDiscreteState(initial)
        for b, value in self._changes:
            below = math.floor(b / time_step) * time_step  # the last plant instant before b
            if below >= b:
                below -= time_step
            # an instant in [b − ε, b) would see the new value a step early: stay above it
            eps = min(1e-12 * max(1.0, b), 0.5 * b, 0.25 * time_step, 0.5 * (b - below))
            self.DeclarePeriodicDiscreteUpdateEvent(1e12, b - eps, self._writer(value))
        self.DeclareStateOutputPort("effectiveness_estimate", self._xd)

    def _writer(self, value):
        value = np.array(value, dtype=float)

        def write(context, discrete_state):
            discrete_state.get_mutable_vector(self._xd).SetFromVector(value)

        return write

    def estimate_at(self, t) -> np.ndarray:
        """As :meth:`PerfectFdd.estimate_at` (the kernel, no noise)."""
        times = np.asarray(t, dtype=float)
        flat = np.ascontiguousarray(times.reshape(-1))
        f = np.empty((flat.size, 4))
        _estimate_batch(self._sched, flat, self._delay, np.zeros((0, 4)), 1.0, f)
        return f[0] if times.ndim == 0 else f.reshape(times.shape + (4,))


def make_perfect_fdd(faults, *, delay=0.0, noise=0.0, seed=0, period=0.002, duration=60.0,
                     time_step=1e-3):  # fmt: skip
    """:class:`HeldPerfectFdd` where it applies (``time_step`` > 0, ``noise`` = 0, abrupt
    non-intermittent faults), else :class:`PerfectFdd`; the same port and numbers either way."""
    if time_step > 0 and noise == 0 and held_estimate_changes(faults, delay) is not None:
        return HeldPerfectFdd(faults, delay=delay, time_step=time_step)
    return PerfectFdd(faults, delay=delay, noise=noise, seed=seed, period=period,
                      duration=duration)  # fmt: skip

