"""Minimum-snap reference trajectories (Ch 3.3.1) and the ``TrajectorySource`` LeafSystem.

Each segment minimises the integrated squared snap (eq 3.2 with n = 4), whose solution is a
7th-order polynomial (eq 3.3) fixed by position, velocity, acceleration and jerk at both ends.
The thesis's point-to-point motion primitives are rest-to-rest segments (zero velocity,
acceleration and jerk at each waypoint); a repeated waypoint is a hover segment. A joint
multi-segment minimum-snap option solves for the interior velocities, accelerations and jerks
(the unconstrained QP of Richter, Bry and Roy), giving derivatives continuous up to the 6th order.

The four channels are X, Y, Z (m) and ψ (rad). ψ is interpolated as given, without wrapping, so
a waypoint list that crosses ±π should unwrap its yaw first.

System
------
``TrajectorySource(trajectory)``: no inputs, no state; one output port ``reference`` (12) laid out
as :data:`aerialftc.frames.REF_POS` / ``REF_VEL`` / ``REF_ACC``, computed from the context's time.
Before the first and after the last knot the reference holds the end point with zero derivatives.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from aerialftc.frames import REF_ACC, REF_POS, REF_VEL, REFERENCE_SIZE
from aerialftc.jit import njit

N_COEFFS = 8  # 7th-order polynomial, eq 3.3
N_CHANNELS = 4  # X, Y, Z, ψ
_BC_ORDER = 4  # position, velocity, acceleration, jerk at each end


def _falling(k: int, m: int) -> int:
    """k·(k−1)···(k−m+1): the factor of d^m/ds^m s^k = falling(k, m)·s^(k−m)."""
    return math.perm(k, m) if k >= m else 0


# Normalised time s = t/T ∈ [0, 1]. With e_k = c_k·T^k, the end conditions on e_4..e_7 are
# Σ_j falling(4+j, m)·e_(4+j) = rhs_m (m = 0..3); _END_INV solves them.
_END_MATRIX = np.array([[_falling(4 + j, m) for j in range(4)] for m in range(_BC_ORDER)], float)
_END_INV = np.linalg.inv(_END_MATRIX)
# d^m/ds^m of s^k at s = 0 and s = 1 (rows m = 0..3 at s=0, then at s=1): boundary map e → BCs
_BC_MATRIX = np.array(
    [[_falling(k, m) if k == m else 0 for k in range(N_COEFFS)] for m in range(_BC_ORDER)]
    + [[_falling(k, m) for k in range(N_COEFFS)] for m in range(_BC_ORDER)],
    float,
)
# ∫_0^1 (d⁴/ds⁴ s^i)(d⁴/ds⁴ s^j) ds, the snap Gram matrix of the normalised monomials
_SNAP_GRAM = np.array(
    [
        [
            _falling(i, 4) * _falling(j, 4) / (i + j - 7) if i >= 4 and j >= 4 else 0.0
            for j in range(N_COEFFS)
        ]
        for i in range(N_COEFFS)
    ]
)
# snap cost of a unit-duration segment as a quadratic form in its 8 boundary derivatives
_BC_INV = np.linalg.inv(_BC_MATRIX)
_BC_SNAP_COST = _BC_INV.T @ _SNAP_GRAM @ _BC_INV


# -- pure functions ------------------------------------------------------------------------------


def _finite_array(value, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return arr


def minsnap_segment(p0, p1, duration, v0=0.0, v1=0.0, a0=0.0, a1=0.0, j0=0.0, j1=0.0):
    """Coefficients of the minimum-snap segment between two boundary states (eqs 3.2–3.3).

    Solves the 7th-order boundary-value problem x(0) = p0, ẋ(0) = v0, ẍ(0) = a0, x⃛(0) = j0 and
    the same at t = duration with p1, v1, a1, j1.

    Parameters
    ----------
    p0, p1, v0, v1, a0, a1, j0, j1 : array_like
        Boundary position, velocity, acceleration and jerk; all broadcast together (a leading
        batch axis, or any shape).
    duration : array_like
        Segment duration T > 0 (s), broadcast with the boundary values.

    Returns
    -------
    numpy.ndarray
        Shape ``broadcast_shape + (8,)``: c_0..c_7 of x(τ) = Σ c_k τ^k, τ = t − t_start (eq 3.3).

    Examples
    --------
    >>> c = minsnap_segment(0.0, 1.0, 2.0)
    >>> round(float(eval_poly(c, 2.0)), 9), abs(round(float(eval_poly(c, 2.0, deriv=1)), 9))
    (1.0, 0.0)
    """
    names = ("p0", "p1", "duration", "v0", "v1", "a0", "a1", "j0", "j1")
    args = {
        n: _finite_array(v, n)
        for n, v in zip(names, (p0, p1, duration, v0, v1, a0, a1, j0, j1), strict=True)
    }
    if np.any(args["duration"] <= 0.0):
        raise ValueError(f"duration must be positive, got {duration!r}")
    p0, p1, T, v0, v1, a0, a1, j0, j1 = np.broadcast_arrays(*args.values())
    # first four normalised coefficients from the start state: e_k = x^(k)(0)·T^k / k!
    e0, e1, e2, e3 = p0, v0 * T, a0 * T**2 / 2.0, j0 * T**3 / 6.0
    head = np.stack([e0, e1, e2, e3], axis=-1)
    end = np.stack([p1, v1 * T, a1 * T**2, j1 * T**3], axis=-1)  # x^(m)(1) in s, = T^m x^(m)(T)
    head_at_end = head @ _BC_MATRIX[_BC_ORDER:, :_BC_ORDER].T
    tail = (end - head_at_end) @ _END_INV.T
    e = np.concatenate([head, tail], axis=-1)
    return e / T[..., None] ** np.arange(N_COEFFS)


def poly_derivative(coeffs, deriv: int = 1) -> np.ndarray:
    """Coefficients (ascending powers, last axis) of the ``deriv``-th derivative; same length,
    zero-padded at the high powers so that batches keep one shape."""
    c = np.asarray(coeffs, dtype=float)
    if deriv < 0:
        raise ValueError(f"deriv must be non-negative, got {deriv!r}")
    n = c.shape[-1]
    out = np.zeros_like(c)
    if deriv < n:
        factors = np.array([_falling(k, deriv) for k in range(deriv, n)], float)
        out[..., : n - deriv] = c[..., deriv:] * factors
    return out


def eval_poly(coeffs, tau, deriv: int = 0) -> np.ndarray:
    """The ``deriv``-th derivative of Σ c_k τ^k by Horner's rule.

    Parameters
    ----------
    coeffs : array_like, shape (..., n)
        Ascending-power coefficients on the last axis.
    tau : array_like
        Local time(s), broadcast with ``coeffs.shape[:-1]``.
    deriv : int
        Derivative order (0 = value).
    """
    c = poly_derivative(coeffs, deriv)
    tau = np.asarray(tau, dtype=float)
    result = np.broadcast_to(c[..., -1], np.broadcast_shapes(c.shape[:-1], tau.shape)).copy()
    for k in range(c.shape[-1] - 2, -1, -1):
        result = result * tau + c[..., k]
    return result


@njit
def eval_segment_into(coeffs, rate_coeffs, tau, out):
    """One segment's value and rate at the scalar local time ``tau`` into ``out`` (2k: the k
    values, then the k rates), kernel: :func:`eval_poly` of ``coeffs`` (k, n) and of
    ``rate_coeffs`` (``poly_derivative(coeffs, 1)``) for one time, Horner's rule from the
    highest power in the same order, so the same numbers to the bit (its one-sample side: the
    per-step path of the arm's sources)."""
    k, n = coeffs.shape
    for i in range(k):
        p = coeffs[i, n - 1]
        v = rate_coeffs[i, n - 1]
        for j in range(n - 2, -1, -1):
            p = p * tau + coeffs[i, j]
            v = v * tau + rate_coeffs[i, j]
        out[i] = p
        out[k + i] = v


def snap_cost(coeffs, duration) -> np.ndarray:
    """∫_0^T (d⁴x/dt⁴)² dt for x(τ) = Σ c_k τ^k of any degree, analytically (the cost of eq 3.2).

    ``coeffs`` has shape (..., n); ``duration`` broadcasts with ``coeffs.shape[:-1]``.
    """
    s = poly_derivative(coeffs, 4)
    n = s.shape[-1]
    T = np.asarray(duration, dtype=float)[..., None, None]
    power = np.arange(n)[:, None] + np.arange(n)[None, :] + 1.0
    gram = T**power / power  # ∫_0^T τ^(i+j) dτ
    return np.einsum("...i,...ij,...j->...", s, gram, s)


def _interior_derivatives(times: np.ndarray, waypoints: np.ndarray) -> np.ndarray:
    """Knot derivatives (n, 4 orders, channels) of the joint minimum-snap trajectory.

    Rest at the two ends; interior velocity, acceleration and jerk minimise the summed snap cost
    of all segments, which is quadratic in the knot derivatives (unconstrained QP).
    """
    n = times.size
    durations = np.diff(times)
    t_ref = durations.mean()  # nondimensional time keeps the T^-7 weights near 1
    tau = durations / t_ref
    q = np.zeros((_BC_ORDER * n, _BC_ORDER * n))
    for k, T in enumerate(tau):
        scale = np.tile(T ** np.arange(_BC_ORDER), 2)
        block = _BC_SNAP_COST * np.outer(scale, scale) / T**7
        idx = slice(_BC_ORDER * k, _BC_ORDER * (k + 2))
        q[idx, idx] += block
    knot = np.zeros((_BC_ORDER * n, waypoints.shape[1]))
    knot[::_BC_ORDER] = waypoints
    free = np.zeros(_BC_ORDER * n, bool)
    free[_BC_ORDER : _BC_ORDER * (n - 1)] = True
    free[::_BC_ORDER] = False
    fixed = ~free
    knot[free] = np.linalg.solve(q[np.ix_(free, free)], -q[np.ix_(free, fixed)] @ knot[fixed])
    derivs = knot.reshape(n, _BC_ORDER, -1)
    return derivs / (t_ref ** np.arange(_BC_ORDER))[None, :, None]


# -- trajectory ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Waypoint:
    """A pose the reference passes through at ``time`` (s): position (m) and yaw ψ (rad)."""

    time: float  # s
    x: float  # m
    y: float  # m
    z: float  # m
    yaw: float = 0.0  # rad

    def __post_init__(self):
        for name in ("time", "x", "y", "z", "yaw"):
            if not np.isfinite(getattr(self, name)):
                raise ValueError(f"Waypoint.{name} must be finite, got {getattr(self, name)!r}")

    @property
    def pose(self) -> np.ndarray:
        """(X, Y, Z, ψ)."""
        return np.array([self.x, self.y, self.z, self.yaw])


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Piecewise 7th-order polynomial reference in X, Y, Z, ψ.

    Attributes
    ----------
    knot_times : numpy.ndarray, shape (m + 1,)
        Segment boundaries (s), strictly increasing.
    coeffs : numpy.ndarray, shape (m, 4, 8)
        Per segment and channel, c_0..c_7 in the local time τ = t − knot_times[k] (eq 3.3).
    """

    knot_times: np.ndarray
    coeffs: np.ndarray
    _table: np.ndarray = field(init=False, repr=False)  # (m, 12, 8): reference rows per segment
    _knots: tuple = field(init=False, repr=False)
    _knot_array: np.ndarray = field(init=False, repr=False)
    _start_ref: np.ndarray = field(init=False, repr=False)
    _end_ref: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        knots = _finite_array(self.knot_times, "knot_times")
        coeffs = _finite_array(self.coeffs, "coeffs")
        if knots.ndim != 1 or knots.size < 2:
            raise ValueError(f"knot_times must be 1-D with at least 2 entries, got {knots.shape}")
        if np.any(np.diff(knots) <= 0.0):
            raise ValueError("knot_times must be strictly increasing")
        if coeffs.shape != (knots.size - 1, N_CHANNELS, N_COEFFS):
            raise ValueError(
                f"coeffs must have shape {(knots.size - 1, N_CHANNELS, N_COEFFS)}, "
                f"got {coeffs.shape}"
            )
        knots, coeffs = knots.copy(), coeffs.copy()
        knots.flags.writeable = False
        coeffs.flags.writeable = False
        table = np.empty((coeffs.shape[0], REFERENCE_SIZE, N_COEFFS))  # reference rows by segment
        for rows, order in ((REF_POS, 0), (REF_VEL, 1), (REF_ACC, 2)):
            table[:, rows] = poly_derivative(coeffs, order)
        end_pos = eval_poly(coeffs[-1], knots[-1] - knots[-2])
        start_ref, end_ref = np.zeros(REFERENCE_SIZE), np.zeros(REFERENCE_SIZE)
        start_ref[REF_POS], end_ref[REF_POS] = coeffs[0, :, 0], end_pos
        for name, value in (
            ("knot_times", knots),
            ("coeffs", coeffs),
            ("_table", table),
            ("_knots", tuple(knots.tolist())),
            ("_knot_array", np.ascontiguousarray(knots, dtype=float)),
            ("_start_ref", start_ref),
            ("_end_ref", end_ref),
        ):
            object.__setattr__(self, name, value)

    # -- construction ----------------------------------------------------------------------------

    @classmethod
    def from_waypoints(cls, times, waypoints, *, continuous: bool = False) -> Trajectory:
        """Minimum-snap trajectory through ``waypoints`` (n, 4: X, Y, Z, ψ) at ``times`` (n,).

        With ``continuous=False`` every segment is rest-to-rest (the thesis's point-to-point
        motion primitives: zero velocity, acceleration and jerk at each waypoint). With
        ``continuous=True`` it is the joint minimum-snap trajectory: rest at the first and last
        waypoint, interior velocities, accelerations and jerks chosen to minimise total ∫ snap²,
        so the derivatives are continuous up to the 6th order.
        """
        t = _finite_array(times, "times")
        w = _finite_array(waypoints, "waypoints")
        if t.ndim != 1 or t.size < 2:
            raise ValueError(f"times must be 1-D with at least 2 entries, got shape {t.shape}")
        if np.any(np.diff(t) <= 0.0):
            raise ValueError("times must be strictly increasing")
        if w.shape != (t.size, N_CHANNELS):
            raise ValueError(f"waypoints must have shape {(t.size, N_CHANNELS)}, got {w.shape}")
        durations = np.diff(t)[:, None]  # (m, 1) broadcasts over channels
        if continuous:
            d = _interior_derivatives(t, w)  # (n, 4 orders, 4 channels)
            coeffs = minsnap_segment(
                d[:-1, 0], d[1:, 0], durations, d[:-1, 1], d[1:, 1], d[:-1, 2], d[1:, 2],
                d[:-1, 3], d[1:, 3],
            )  # fmt: skip
        else:
            coeffs = minsnap_segment(w[:-1], w[1:], durations)
        return cls(t, coeffs)

    @classmethod
    def from_waypoint_list(
        cls, waypoints: Sequence[Waypoint], *, continuous: bool = False
    ) -> Trajectory:
        """:meth:`from_waypoints` from a sequence of :class:`Waypoint`."""
        if len(waypoints) < 2 or not all(isinstance(w, Waypoint) for w in waypoints):
            raise ValueError("waypoints must be a sequence of at least 2 Waypoint objects")
        times = [w.time for w in waypoints]
        return cls.from_waypoints(times, [w.pose for w in waypoints], continuous=continuous)

    @classmethod
    def hover(cls, point, duration: float, start_time: float = 0.0) -> Trajectory:
        """Hold ``point`` (X, Y, Z, ψ) for ``duration`` seconds from ``start_time``."""
        p = _finite_array(point, "point")
        if p.shape != (N_CHANNELS,):
            raise ValueError(f"point must have shape (4,), got {p.shape}")
        if not (np.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be positive and finite, got {duration!r}")
        return cls.from_waypoints([start_time, start_time + duration], [p, p])

    @staticmethod
    def concatenate(trajectories: Sequence[Trajectory], atol: float = 1e-9) -> Trajectory:
        """Trajectories back to back: each one after the first is shifted in time to start where
        the previous one ends, and must start at the position where that one ends (``atol``)."""
        if len(trajectories) == 0 or not all(isinstance(t, Trajectory) for t in trajectories):
            raise ValueError("trajectories must be a non-empty sequence of Trajectory")
        knots, coeffs = [trajectories[0].knot_times], [trajectories[0].coeffs]
        prev = trajectories[0]
        for i, traj in enumerate(trajectories[1:], start=1):
            gap = traj.start_pose - prev.end_pose
            if np.max(np.abs(gap)) > atol:
                raise ValueError(
                    f"trajectories[{i}] starts at {traj.start_pose} but trajectories[{i - 1}] "
                    f"ends at {prev.end_pose}"
                )
            shift = knots[-1][-1] - traj.start_time
            knots.append(traj.knot_times[1:] + shift)
            coeffs.append(traj.coeffs)
            prev = traj
        return Trajectory(np.concatenate(knots), np.concatenate(coeffs))

    def shifted(self, dt: float) -> Trajectory:
        """The same trajectory ``dt`` seconds later."""
        if not np.isfinite(dt):
            raise ValueError(f"dt must be finite, got {dt!r}")
        return Trajectory(self.knot_times + dt, self.coeffs)

    # -- properties ------------------------------------------------------------------------------

    @property
    def start_time(self) -> float:
        return self._knots[0]

    @property
    def end_time(self) -> float:
        return self._knots[-1]

    @property
    def duration(self) -> float:
        return self._knots[-1] - self._knots[0]

    @property
    def num_segments(self) -> int:
        return self.coeffs.shape[0]

    @property
    def start_pose(self) -> np.ndarray:
        return self._start_ref[REF_POS].copy()

    @property
    def end_pose(self) -> np.ndarray:
        return self._end_ref[REF_POS].copy()

    # -- evaluation ------------------------------------------------------------------------------

    def _locate(self, t):
        t = _finite_array(t, "t")
        flat = t.reshape(-1)
        clipped = np.clip(flat, self._knots[0], self._knots[-1])
        k = np.searchsorted(self.knot_times, clipped, side="right") - 1
        k = np.clip(k, 0, self.num_segments - 1)
        outside = (flat < self._knots[0]) | (flat > self._knots[-1])
        return t.shape, k, clipped - self.knot_times[k], outside

    def derivative(self, t, order: int) -> np.ndarray:
        """``order``-th time derivative of (X, Y, Z, ψ) at times ``t``: shape ``t.shape + (4,)``."""
        shape, k, tau, outside = self._locate(t)
        out = eval_poly(self.coeffs[k], tau[:, None], order)
        if order > 0:
            out[outside] = 0.0  # held end point
        return out.reshape(shape + (N_CHANNELS,))

    def reference(self, t) -> np.ndarray:
        """The 12-element ``reference`` (frames.REF_*) at times ``t``: shape ``t.shape + (12,)``.

        Before the start and after the end the end point is held with zero derivatives.
        """
        shape, k, tau, outside = self._locate(t)
        powers = tau[:, None] ** np.arange(N_COEFFS)
        out = np.einsum("nij,nj->ni", self._table[k], powers)
        out[outside, REF_VEL] = 0.0  # held end point
        out[outside, REF_ACC] = 0.0
        return out.reshape(shape + (REFERENCE_SIZE,))

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration of (X, Y, Z, ψ), each ``t.shape + (4,)``.

        Before the start and after the end the end point is held with zero derivatives.
        """
        ref = self.reference(t)
        return ref[..., REF_POS], ref[..., REF_VEL], ref[..., REF_ACC]

    def jerk(self, t) -> np.ndarray:
        return self.derivative(t, 3)

    def snap(self, t) -> np.ndarray:
        return self.derivative(t, 4)

    def reference_at(self, t: float) -> np.ndarray:
        """:meth:`reference` for one scalar time, the per-control-step fast path (12,)
        (:func:`reference_into`; the fast engine samples the same kernel,
        :meth:`reference_table`)."""
        out = np.empty(REFERENCE_SIZE)
        reference_into(self._table, self._knot_array, self._start_ref, self._end_ref,
                       float(t), out)  # fmt: skip
        return out

    def reference_table(self, times) -> np.ndarray:
        """(len(times), 12) :meth:`reference_at` at each of ``times`` (one compiled loop)."""
        times = np.ascontiguousarray(times, dtype=float).reshape(-1)
        out = np.empty((times.size, REFERENCE_SIZE))
        _reference_rows(self._table, self._knot_array, self._start_ref, self._end_ref, times, out)
        return out


@njit
def reference_into(table, knots, start_ref, end_ref, t, out):
    """The 12-element reference at time ``t`` (kernel): segment k's rows ``table[k]`` (12, 8)
    times the powers (1, τ, …, τ⁷) of the local time τ = t − knots[k] (eq 3.3 and its
    derivatives); before the first knot ``start_ref``, after the last ``end_ref``."""
    n = knots.shape[0]
    if t < knots[0]:
        out[:] = start_ref
        return
    if t > knots[n - 1]:
        out[:] = end_ref
        return
    k = np.searchsorted(knots, t, side="right") - 1
    k = min(k, n - 2)
    tau = t - knots[k]
    tau2 = tau * tau
    tau4 = tau2 * tau2
    p = (1.0, tau, tau2, tau2 * tau, tau4, tau4 * tau, tau4 * tau2, tau4 * tau2 * tau)
    for r in range(out.shape[0]):
        v = 0.0
        for c in range(8):
            v += table[k, r, c] * p[c]
        out[r] = v


@njit
def _reference_rows(table, knots, start_ref, end_ref, times, out):
    for i in range(times.shape[0]):
        reference_into(table, knots, start_ref, end_ref, times[i], out[i])


# -- Drake system --------------------------------------------------------------------------------


class TrajectorySource(LeafSystem):
    """Outputs the 12-element ``reference`` (X, Y, Z, ψ | rates | accelerations) at context time.

    Ports
    -----
    reference (output, 12): frames.REF_POS / REF_VEL / REF_ACC. No inputs, no state.
    """

    def __init__(self, trajectory: Trajectory):
        super().__init__()
        if not isinstance(trajectory, Trajectory):
            raise ValueError(f"trajectory must be a Trajectory, got {type(trajectory).__name__}")
        self._trajectory = trajectory
        self._reference = self.DeclareVectorOutputPort(
            "reference",
            REFERENCE_SIZE,
            self._calc_reference,
            prerequisites_of_calc={self.time_ticket()},  # depends on time only
        )

    @property
    def trajectory(self) -> Trajectory:
        return self._trajectory

    def _calc_reference(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._trajectory.reference_at(context.get_time()))


__all__ = [
    "Trajectory",
    "TrajectorySource",
    "Waypoint",
    "eval_poly",
    "minsnap_segment",
    "poly_derivative",
    "snap_cost",
]
