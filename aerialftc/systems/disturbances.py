"""Disturbances and sensor noise: the uncertainty blocks of Chs 4.5 and 5.4.

* :class:`DisturbanceSource` — output ``disturbance`` (6): a body-frame force F_D (N) and torque
  τ_D (N·m) of eq 2.18, the sum of the windows active at time t (constant inside each window);
  a C++ zero-order-hold table of :func:`disturbance_at` (it is read every plant step).
* :class:`SensorNoise` — input ``state`` (21, thesis coordinates), output ``state`` plus
  uniform bounded noise, a fresh draw each sample period (held between), seeded and precomputed
  so the block is stateless and a seed reproduces the run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from aerialftc.frames import STATE_SIZE
from aerialftc.jit import njit


@dataclass(frozen=True)
class DisturbanceWindow:
    """A constant body-frame wrench from ``t_start`` to ``t_end`` (s)."""

    t_start: float
    t_end: float
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)  # N, body frame
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)  # N·m, body frame

    def __post_init__(self):
        if not (math.isfinite(self.t_start) and self.t_start >= 0 and self.t_end > self.t_start):
            raise ValueError(
                f"disturbance window needs 0 <= t_start < t_end, got {self.t_start}, {self.t_end}"
            )
        for name in ("force", "torque"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ValueError(f"disturbance {name} must be three finite numbers, got {v!r}")


def disturbance_at(t, windows) -> np.ndarray:
    """The 6-vector [F_D, τ_D] at time t (sum of the active windows); (..., 6) for an array."""
    if isinstance(t, float | int):  # the per-step path
        d = np.zeros(6)
        for w in windows:
            if w.t_start <= t < w.t_end:
                d[:3] += w.force
                d[3:] += w.torque
        return d
    t = np.asarray(t, dtype=float)
    d = np.zeros(t.shape + (6,))
    for w in windows:
        on = (w.t_start <= t) & (t < w.t_end)
        d[on, :3] += w.force
        d[on, 3:] += w.torque
    return d


def disturbance_table(windows) -> tuple[np.ndarray, np.ndarray]:
    """(breaks (m,), values (m, 6)): :func:`disturbance_at` is ``values[i]`` from ``breaks[i]``
    until the next break (the window edges, t_start ≤ t < t_end), each row computed by
    :func:`disturbance_at` itself at its break; the last row holds for ever."""
    from aerialftc.systems.faults import table_breaks

    breaks = table_breaks([w.t_start for w in windows] + [w.t_end for w in windows])
    values = np.array([disturbance_at(float(b), windows) for b in breaks])
    return np.array(breaks), values


class DisturbanceSource(Diagram):
    """Output ``disturbance`` (6): :func:`disturbance_at` of ``windows`` at the context's time.

    The rotor forces read it every plant step, so it is Drake's C++ ``TrajectorySource``
    (subsystem ``table``) on a zero-order hold of :func:`disturbance_table`: a breakpoint counts
    from its own instant (t ≥ t_start), the windows' rule, and each value is the function's own
    sum, so the output is :func:`disturbance_at`'s number at every t.
    """

    def __init__(self, windows):
        super().__init__()
        self._windows = tuple(windows)
        breaks, values = disturbance_table(self._windows)
        b = DiagramBuilder()
        table = b.AddNamedSystem(
            "table", TrajectorySource(PiecewisePolynomial.ZeroOrderHold(breaks, values.T))
        )
        b.ExportOutput(table.get_output_port(), "disturbance")
        b.BuildInto(self)

    @property
    def windows(self):
        return self._windows


@dataclass(frozen=True)
class NoiseBounds:
    """Half-widths of uniform noise on the 21-element state (aerialftc.frames layout).

    ``position`` (m), ``angle`` (rad), ``velocity`` (m/s), ``rate`` (rad/s), ``accel`` (m/s²)
    and ``angular_accel`` (rad/s²); the body rates take ``rate``.
    """

    position: float = 0.0
    angle: float = 0.0
    velocity: float = 0.0
    rate: float = 0.0
    accel: float = 0.0
    angular_accel: float = 0.0

    def __post_init__(self):
        for name, value in self.__dict__.items():
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"noise.{name} must be a finite bound >= 0, got {value!r}")

    @property
    def vector(self) -> np.ndarray:
        b = np.empty(STATE_SIZE)
        b[0:3], b[3:6] = self.position, self.angle
        b[6:9], b[9:12] = self.velocity, self.rate
        b[12:15], b[15:18] = self.accel, self.angular_accel
        b[18:21] = self.rate
        return b

    @property
    def active(self) -> bool:
        return bool(np.any(self.vector > 0))


def noise_table(bounds: NoiseBounds, *, seed=0, period=0.002, duration=60.0) -> np.ndarray:
    """(n, 21) uniform noise U(−b, b) on the ``state``, one row per ``period``, from ``seed``.

    Row :func:`noise_index` (t) is added at time t; n covers ``duration`` with two rows to spare.
    """
    if not (period > 0 and duration > 0):
        raise ValueError("sensor noise needs period > 0 and duration > 0")
    n = int(np.ceil(duration / period)) + 2
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.0, 1.0, (n, STATE_SIZE)) * bounds.vector


@njit
def noise_index(t: float, period: float, n: int) -> int:
    """Row of a :func:`noise_table` of ``n`` rows in use at time ``t`` (held over each period)."""
    return min(int(t / period + 1e-9), n - 1)


class SensorNoise(LeafSystem):
    """``state`` → ``state`` + U(−b, b), drawn once per ``period`` from a seeded table."""

    def __init__(self, bounds: NoiseBounds, *, seed=0, period=0.002, duration=60.0):
        super().__init__()
        self._table = noise_table(bounds, seed=seed, period=period, duration=duration)
        self._period = float(period)
        self._in = self.DeclareVectorInputPort("state", STATE_SIZE)
        self.DeclareVectorOutputPort("state", STATE_SIZE, self._calc)

    def _calc(self, context, output):
        k = noise_index(context.get_time(), self._period, len(self._table))
        output.SetFromVector(self._in.Eval(context) + self._table[k])
