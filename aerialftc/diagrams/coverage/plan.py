"""A coverage plan: the closed path at altitude and its timed waypoints with sample hovers.

The motion primitives are the thesis's (Ch 6.1–6.2): take off, fly a straight line heading along
it, yaw in place at a vertex, fly on, land. :meth:`CoveragePlan.to_waypoints` turns a plan into
(times, X Y Z ψ) waypoints for :meth:`aerialftc.systems.trajectory.Trajectory.from_waypoints`,
whose rest-to-rest minimum-snap segments (eqs 3.2–3.3) join them; a sample location becomes a
hover stop (the arm cycle happens during the hover, 5.6 s in Ch 6.2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from aerialftc.diagrams.coverage.geometry import _REL_TOL, Field, _positive_finite, _wrap_angle

# peak speed of a rest-to-rest 7th-order minimum-snap segment over its mean speed:
# d/ds (35 s⁴ − 84 s⁵ + 70 s⁶ − 20 s⁷) at s = 1/2 is 35/16 (eq 3.3)
MINSNAP_PEAK_FACTOR = 35.0 / 16.0
# peak |acceleration| of that segment over d/T²: max |d²/ds² (35 s⁴ − 84 s⁵ + 70 s⁶ − 20 s⁷)|,
# at s* = (5 − √5)/10 where the jerk 840 s (1 − 6 s + 10 s² − 5 s³) vanishes (≈ 7.51)
_S_PEAK_ACC = (5.0 - math.sqrt(5.0)) / 10.0
MINSNAP_ACCEL_FACTOR = (
    420.0 * _S_PEAK_ACC**2 - 1680.0 * _S_PEAK_ACC**3 + 2100.0 * _S_PEAK_ACC**4
    - 840.0 * _S_PEAK_ACC**5
)  # fmt: skip
DEFAULT_MAX_ACCEL = 1.0  # m/s², peak acceleration of a leg (short detours to a sample)
DEFAULT_MAX_YAW_ACCEL = 1.0  # rad/s², peak yaw acceleration of a turn


def segment_duration(distance: float, peak_rate: float, peak_accel: float) -> float:
    """Duration of a rest-to-rest minimum-snap segment (eq 3.3) over ``distance`` whose peak
    rate is at most ``peak_rate`` and peak acceleration at most ``peak_accel``:
    max(35/16·d/v, √(7.51·d/a)). The rate bound alone gives a short hop (a sample 3.5 cm off
    the path) a few tens of ms and accelerations of 65 m/s², which the attitude limits cannot
    follow."""
    d = abs(float(distance))
    by_rate = MINSNAP_PEAK_FACTOR * d / peak_rate
    return max(by_rate, math.sqrt(MINSNAP_ACCEL_FACTOR * d / peak_accel))


SAMPLE_HOVER_TIME = 5.6  # s, hover above a sample while the arm extends and retracts (Ch 6.2)


# -- plan ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class HoverStop:
    """A hover above a sample: the vehicle holds ``xy`` at altitude from ``t_start`` to ``t_end``
    (s); the arm cycle runs from ``arm_start`` to ``arm_end``, centred in the hover."""

    sample_index: int
    xy: tuple[float, float]  # m
    t_start: float  # s
    t_end: float  # s
    arm_start: float  # s
    arm_end: float  # s


class CoverageSchedule(NamedTuple):
    """Output of :meth:`CoveragePlan.to_waypoints`."""

    times: np.ndarray  # (m,) s, strictly increasing
    waypoints: np.ndarray  # (m, 4): X, Y, Z (m), ψ (rad, unwrapped)
    hovers: tuple[HoverStop, ...]  # one per sample, in flight order

    def trajectory(self, *, continuous: bool = False):
        """The minimum-snap :class:`~aerialftc.systems.trajectory.Trajectory` through the
        waypoints (rest-to-rest segments unless ``continuous``)."""
        from aerialftc.systems.trajectory import Trajectory  # noqa: PLC0415 (pydrake is heavy)

        return Trajectory.from_waypoints(self.times, self.waypoints, continuous=continuous)


def leg_headings(ground: np.ndarray) -> np.ndarray:
    """Heading ψ (rad) of each leg of a polyline (n, 2) → (n − 1,), unwrapped so that each turn
    is the shortest one (|Δψ| ≤ π). ψ is measured from +X towards +Y (eq 2.11)."""
    d = np.diff(np.asarray(ground, float), axis=0)
    raw = np.arctan2(d[:, 1], d[:, 0])
    if raw.size == 0:
        return raw
    turns = _wrap_angle(np.diff(raw))
    return raw[0] + np.concatenate([[0.0], np.cumsum(turns)])


@dataclass(frozen=True, eq=False)
class CoveragePlan:
    """A closed coverage path over a field at constant altitude.

    Attributes
    ----------
    field : Field
    pattern : str
        ``"back_and_forth"`` or ``"spiral"``.
    ground : numpy.ndarray, shape (n, 2)
        Path vertices (m), starting and ending at the start point; consecutive vertices differ.
    altitude : float
        Flight altitude Z (m).
    swath : float
        Sensor swath width on the ground (m).
    """

    field: Field
    pattern: str
    ground: np.ndarray
    altitude: float
    swath: float

    def __post_init__(self):
        g = np.array(self.ground, dtype=float)
        if g.ndim != 2 or g.shape[1] != 2 or len(g) < 2 or not np.all(np.isfinite(g)):
            raise ValueError(
                f"CoveragePlan.ground must be finite with shape (n >= 2, 2), got {g.shape}"
            )
        _positive_finite(self.altitude, "altitude")
        _positive_finite(self.swath, "swath")
        g.flags.writeable = False
        object.__setattr__(self, "ground", g)

    @property
    def start(self) -> np.ndarray:
        return self.ground[0].copy()

    @property
    def yaw(self) -> np.ndarray:
        """Heading (rad) of each leg (n − 1,), unwrapped (shortest turns)."""
        return leg_headings(self.ground)

    @property
    def leg_lengths(self) -> np.ndarray:
        return np.linalg.norm(np.diff(self.ground, axis=0), axis=1)

    @property
    def length(self) -> float:
        """Total ground-track length (m), return path included."""
        return float(np.sum(self.leg_lengths))

    def with_samples(self, samples) -> tuple[np.ndarray, list[int]]:
        """The ground path with a detour to each sample, and the vertex index of each sample.

        Each sample (inside the field, else :class:`ValueError` naming it) is reached from the
        point of the path closest to it: the leg is split there, the vehicle flies to the sample,
        hovers, flies back and goes on. A sample on the path is a stop without a detour.
        Returns the new vertices (k, 2) and, for ``samples[i]``, the index of its hover vertex.
        """
        s = np.asarray(samples, dtype=float).reshape(-1, 2) if len(samples) else np.zeros((0, 2))
        if not np.all(np.isfinite(s)):
            raise ValueError("samples must be finite (x, y) points")
        outside = np.flatnonzero(~self.field.contains(s))
        if outside.size:
            i = int(outside[0])
            raise ValueError(f"samples[{i}] = ({s[i, 0]:g}, {s[i, 1]:g}) lies outside the field")
        a, b = self.ground[:-1], self.ground[1:]
        tol = _REL_TOL * self.field.scale * 10.0
        # closest point of every leg to every sample (k samples, m legs)
        ab = b - a
        t = np.einsum("kmj,mj->km", s[:, None] - a[None], ab) / np.einsum("mj,mj->m", ab, ab)
        t = np.clip(t, 0.0, 1.0)
        foot = a[None] + t[..., None] * ab[None]
        dist = np.linalg.norm(foot - s[:, None], axis=2)
        leg = np.argmin(dist, axis=1)
        entries: list[tuple[np.ndarray, int | None]] = []  # (point, sample index at a hover)
        for m in range(len(a)):
            entries.append((a[m], None))
            on_leg = [i for i in range(len(s)) if leg[i] == m]
            for i in sorted(on_leg, key=lambda i: t[i, m]):
                f = foot[i, m]
                entries += [(f, None), (s[i], i), (f, None)]
        entries.append((self.ground[-1], None))
        points: list[np.ndarray] = []
        stop_index = [0] * len(s)
        for p, i in entries:  # merge coincident points, keeping the hover marks
            if not points or np.linalg.norm(p - points[-1]) > tol:
                points.append(p)
            if i is not None:
                stop_index[i] = len(points) - 1
        return np.array(points), stop_index

    def to_waypoints(
        self,
        speed: float,
        yaw_rate: float,
        t0: float = 0.0,
        samples=(),
        hover_time: float = SAMPLE_HOVER_TIME,
        arm_cycle_time: float | None = None,
        *,
        takeoff: bool = True,
        land: bool = True,
        climb_speed: float | None = None,
        max_accel: float = DEFAULT_MAX_ACCEL,
        max_yaw_accel: float = DEFAULT_MAX_YAW_ACCEL,
    ) -> CoverageSchedule:
        """Timed (X, Y, Z, ψ) waypoints of the mission, rest-to-rest between each pair.

        The sequence follows the thesis's primitives (Ch 6.1–6.2): take off vertically at the
        start (heading along the first leg), then for each leg fly the straight line at constant
        heading and at each vertex yaw in place to the next leg's heading (an arrival waypoint
        and a yaw waypoint at the same position); at a sample vertex hover for ``hover_time``
        (a repeated waypoint) before yawing on; after the return leg land at the start.

        Durations make the peak speed of each rest-to-rest minimum-snap segment (eq 3.3) equal
        the limit unless its peak acceleration would then exceed its own limit
        (:func:`segment_duration`): a distance d takes max(35/16·d/speed, √(7.51·d/max_accel)),
        a turn Δψ the same with yaw_rate and max_yaw_accel.

        Parameters
        ----------
        speed : float
            Peak ground speed along a line (m/s).
        yaw_rate : float
            Peak yaw rate in a turn (rad/s).
        t0 : float
            Time of the first waypoint (s).
        samples : array_like, shape (k, 2)
            Sample locations (m) inside the field; see :meth:`with_samples`.
        hover_time : float
            Hover duration above each sample (s), 5.6 s in Ch 6.2.
        arm_cycle_time : float, optional
            Length of the arm's extend-and-retract cycle (s), ≤ ``hover_time``; defaults to
            ``hover_time``. It is centred in the hover.
        takeoff, land : bool
            Start from / end on the ground (Z = 0) at the start point.
        climb_speed : float, optional
            Peak vertical speed for take-off and landing (m/s); defaults to ``speed``.
        max_accel, max_yaw_accel : float
            Peak acceleration of a segment (m/s², also take-off and landing) and of a turn
            (rad/s²); 1.0 each.

        Returns
        -------
        CoverageSchedule
            ``times`` (m,), ``waypoints`` (m, 4) for ``Trajectory.from_waypoints``, and one
            :class:`HoverStop` per sample.
        """
        v = _positive_finite(speed, "speed")
        w = _positive_finite(yaw_rate, "yaw_rate")
        vz = v if climb_speed is None else _positive_finite(climb_speed, "climb_speed")
        acc = _positive_finite(max_accel, "max_accel")
        yaw_acc = _positive_finite(max_yaw_accel, "max_yaw_accel")
        if not math.isfinite(t0):
            raise ValueError(f"t0 must be finite, got {t0!r}")
        has_samples = len(samples) > 0
        hover = _positive_finite(hover_time, "hover_time") if has_samples else 0.0
        arm = hover if arm_cycle_time is None else float(arm_cycle_time)
        if has_samples and not (0.0 < arm <= hover):
            raise ValueError(
                f"arm_cycle_time must be in (0, hover_time = {hover:g}], got {arm_cycle_time!r}"
            )
        ground, stop_index = self.with_samples(samples)
        stop_at = {k: i for i, k in enumerate(stop_index)}
        psi = leg_headings(ground)
        z = self.altitude
        times, poses = [float(t0)], []
        hovers: list[HoverStop | None] = [None] * len(stop_index)

        def add(pose, duration):
            times.append(times[-1] + duration)
            poses.append(pose)

        x0, y0 = ground[0]
        if takeoff:
            poses.append((x0, y0, 0.0, psi[0]))
            add((x0, y0, z, psi[0]), segment_duration(z, vz, acc))
        else:
            poses.append((x0, y0, z, psi[0]))
        for k in range(len(ground)):
            x, y = ground[k]
            if k > 0:
                d = float(np.linalg.norm(ground[k] - ground[k - 1]))
                add((x, y, z, psi[k - 1]), segment_duration(d, v, acc))  # the straight line
            heading = psi[max(k - 1, 0)]
            if k in stop_at:
                i = stop_at[k]
                t_start = times[-1]
                add((x, y, z, heading), hover)  # a repeated waypoint is a hover
                mid = 0.5 * (t_start + times[-1])
                hovers[i] = HoverStop(
                    i, (float(x), float(y)), float(t_start), float(times[-1]),
                    float(mid - arm / 2), float(mid + arm / 2),
                )  # fmt: skip
            if 0 < k < len(psi) and abs(psi[k] - psi[k - 1]) > 1e-12:  # yaw in place
                add((x, y, z, psi[k]), segment_duration(psi[k] - psi[k - 1], w, yaw_acc))
        if land:
            x, y, _, last = poses[-1]
            add((x, y, 0.0, last), segment_duration(z, vz, acc))
        order = sorted(range(len(hovers)), key=lambda i: hovers[i].t_start)
        return CoverageSchedule(
            np.array(times), np.array(poses, dtype=float), tuple(hovers[i] for i in order)
        )
