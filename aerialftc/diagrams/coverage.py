"""Farm-coverage path planning (Ch 6.1) and the coverage metric, as pure plane geometry.

Two patterns for a convex field, both closed by a return path to the start (Figs 6.1–6.2):

* :func:`back_and_forth` — Di Franco & Buttazzo [178]: long parallel lines joined by short
  connectors. The lines run parallel to the edge that gives the field its minimum width, which
  makes the lines as few as possible (fewest turns). The first and last lines lie half a swath
  inside the boundary and the spacing is at most one swath. With the default
  ``return_path="interleaved"`` the outbound sweep flies every other line and the inbound sweep
  the lines in between, so the vehicle ends one line away from the start and comes home without
  flying back over covered ground (the line count is made even for that, which is what the
  thesis means by spacing "ensuring that a return path can be generated").
* :func:`spiral` — Cabreira et al. [176, 177]: loops along inward offsets of the field, one
  loop spacing apart, until the offset polygon vanishes; then a straight return to the start.
  For a convex polygon, moving every edge inward and re-intersecting (here: clipping by the
  shifted half-planes) is the exact inward offset.

The motion primitives are the thesis's (Ch 6.1–6.2): take off, fly a straight line heading along
it, yaw in place at a vertex, fly on, land. :meth:`CoveragePlan.to_waypoints` turns a plan into
(times, X Y Z ψ) waypoints for :meth:`aerialftc.systems.trajectory.Trajectory.from_waypoints`,
whose rest-to-rest minimum-snap segments (eqs 3.2–3.3) join them; a sample location becomes a
hover stop (the arm cycle happens during the hover, 5.6 s in Ch 6.2).

:func:`coverage_fraction` is the fraction of the field's area within half a swath of a flown
ground track.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

# peak speed of a rest-to-rest 7th-order minimum-snap segment over its mean speed:
# d/ds (35 s⁴ − 84 s⁵ + 70 s⁶ − 20 s⁷) at s = 1/2 is 35/16 (eq 3.3)
MINSNAP_PEAK_FACTOR = 35.0 / 16.0
SAMPLE_HOVER_TIME = 5.6  # s, hover above a sample while the arm extends and retracts (Ch 6.2)
_REL_TOL = 1e-9  # geometric tolerance relative to the field's size


# -- small geometry helpers ----------------------------------------------------------------------


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _wrap_angle(a):
    """Angle in [−π, π)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def _signed_area(v: np.ndarray) -> float:
    return 0.5 * float(np.sum(_cross(v, np.roll(v, -1, axis=0))))


def _segments_intersect(p1, p2, q1, q2, tol: float) -> bool:
    """Whether closed segments p1p2 and q1q2 share a point (touching counts)."""

    def orient(a, b, c):
        val = float(_cross(b - a, c - a))
        return 0 if abs(val) <= tol else (1 if val > 0 else -1)

    def on_segment(a, b, c):  # c collinear with ab: inside its bounding box?
        return (
            min(a[0], b[0]) - tol <= c[0] <= max(a[0], b[0]) + tol
            and min(a[1], b[1]) - tol <= c[1] <= max(a[1], b[1]) + tol
        )

    o1, o2 = orient(p1, p2, q1), orient(p1, p2, q2)
    o3, o4 = orient(q1, q2, p1), orient(q1, q2, p2)
    if o1 != o2 and o3 != o4 and 0 not in (o1, o2, o3, o4):
        return True
    return (
        (o1 == 0 and on_segment(p1, p2, q1))
        or (o2 == 0 and on_segment(p1, p2, q2))
        or (o3 == 0 and on_segment(q1, q2, p1))
        or (o4 == 0 and on_segment(q1, q2, p2))
    )


def _clip_halfplane(poly: np.ndarray, normal, offset: float) -> np.ndarray:
    """Sutherland–Hodgman: the part of convex ``poly`` (k, 2) with normal·x ≤ offset."""
    if len(poly) == 0:
        return poly
    s = poly @ normal - offset
    out = []
    for i in range(len(poly)):
        j = (i + 1) % len(poly)
        if s[i] <= 0.0:
            out.append(poly[i])
        if (s[i] < 0.0 < s[j]) or (s[j] < 0.0 < s[i]):
            t = s[i] / (s[i] - s[j])
            out.append(poly[i] + t * (poly[j] - poly[i]))
    return np.array(out).reshape(-1, 2)


def _dedupe_closed(points: np.ndarray, tol: float) -> np.ndarray:
    """Drop consecutive (cyclic) points closer than ``tol``."""
    keep = []
    for p in points:
        if not keep or np.linalg.norm(p - keep[-1]) > tol:
            keep.append(p)
    while len(keep) > 1 and np.linalg.norm(keep[0] - keep[-1]) <= tol:
        keep.pop()
    return np.array(keep).reshape(-1, 2)


def _dedupe_path(points: np.ndarray, tol: float) -> np.ndarray:
    keep = []
    for p in points:
        if not keep or np.linalg.norm(p - keep[-1]) > tol:
            keep.append(p)
    return np.array(keep).reshape(-1, 2)


def _positive_finite(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {value!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return v


def _point(value, name: str) -> np.ndarray:
    p = np.asarray(value, dtype=float)
    if p.shape != (2,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{name} must be a finite (x, y) pair, got {value!r}")
    return p


# -- field ---------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Field:
    """A convex field polygon in the ground plane (m).

    Parameters
    ----------
    vertices : array_like, shape (n, 2)
        Corners in either orientation. They are normalised to counter-clockwise order with
        repeated and collinear vertices removed. A field that is not a simple convex polygon with
        positive area raises :class:`ValueError`.
    """

    vertices: np.ndarray

    def __post_init__(self):
        v = np.asarray(self.vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
            raise ValueError(f"Field.vertices must have shape (n >= 3, 2), got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError("Field.vertices must be finite")
        scale = float(np.max(np.ptp(v, axis=0)))
        if scale <= 0.0:
            raise ValueError("Field.vertices are all the same point (zero area)")
        tol = _REL_TOL * scale
        v = _dedupe_closed(v, tol)
        n = len(v)
        for i in range(n):  # non-adjacent edges must not meet
            for j in range(i + 2, n):
                if i == 0 and j == n - 1:
                    continue
                if _segments_intersect(v[i], v[(i + 1) % n], v[j], v[(j + 1) % n], tol):
                    raise ValueError(
                        f"Field.vertices form a self-intersecting polygon (edges {i} and {j} meet)"
                    )
        centred = v - v.mean(axis=0)
        if np.linalg.svd(centred, compute_uv=False)[-1] <= tol * math.sqrt(n):
            raise ValueError("Field.vertices enclose zero area (all on one line)")
        # drop collinear vertices; one where the boundary doubles back is a degenerate spike
        prev, nxt = np.roll(v, 1, axis=0), np.roll(v, -1, axis=0)
        turn = _cross(v - prev, nxt - v) / (
            np.linalg.norm(v - prev, axis=1) * np.linalg.norm(nxt - v, axis=1)
        )
        straight = np.abs(turn) <= _REL_TOL
        if np.any(straight & (np.einsum("ij,ij->i", v - prev, nxt - v) < 0.0)):
            raise ValueError("Field.vertices form a self-intersecting polygon (it doubles back)")
        v, turn = v[~straight], turn[~straight]
        area = _signed_area(v) if len(v) >= 3 else 0.0
        if len(v) < 3 or abs(area) <= _REL_TOL * scale**2:
            raise ValueError("Field.vertices enclose zero area (degenerate polygon)")
        if area < 0.0:
            v, turn = v[::-1].copy(), -turn[::-1]
        if np.any(turn < 0.0):
            raise ValueError("Field.vertices must form a convex polygon (a corner turns inward)")
        v.flags.writeable = False
        object.__setattr__(self, "vertices", v)

    # -- construction ----------------------------------------------------------------------------

    @classmethod
    def regular_hexagon(cls, circumradius: float, center=(0.0, 0.0), rotation: float = 0.0):
        """Regular hexagon with the given circumradius (m), centre and rotation (rad) of its
        first vertex from +X (the thesis's Figs 6.1–6.2 use a hexagonal field)."""
        return cls.regular_polygon(6, circumradius, center, rotation)

    @classmethod
    def regular_polygon(cls, n: int, circumradius: float, center=(0.0, 0.0), rotation=0.0):
        """Regular ``n``-gon (n ≥ 3) with the given circumradius (m), centre and rotation (rad)."""
        if int(n) != n or n < 3:
            raise ValueError(f"n must be an integer >= 3, got {n!r}")
        r = _positive_finite(circumradius, "circumradius")
        c = _point(center, "center")
        a = float(rotation) + 2.0 * np.pi * np.arange(int(n)) / int(n)
        return cls(c + r * np.stack([np.cos(a), np.sin(a)], axis=1))

    @classmethod
    def rectangle(cls, width: float, height: float, center=(0.0, 0.0), rotation: float = 0.0):
        """Rectangle ``width`` × ``height`` (m) about ``center``, rotated by ``rotation`` (rad)."""
        w = _positive_finite(width, "width")
        h = _positive_finite(height, "height")
        c = _point(center, "center")
        local = 0.5 * np.array([[-w, -h], [w, -h], [w, h], [-w, h]])
        cr, sr = math.cos(rotation), math.sin(rotation)
        return cls(c + local @ np.array([[cr, sr], [-sr, cr]]))

    # -- geometry --------------------------------------------------------------------------------

    @property
    def num_vertices(self) -> int:
        return len(self.vertices)

    @property
    def scale(self) -> float:
        """Largest extent of the bounding box (m)."""
        return float(np.max(np.ptp(self.vertices, axis=0)))

    @property
    def area(self) -> float:
        """Area (m²), shoelace formula."""
        return _signed_area(self.vertices)

    @property
    def perimeter(self) -> float:
        return float(
            np.sum(np.linalg.norm(np.diff(self.vertices, axis=0, append=self.vertices[:1]), axis=1))
        )

    @property
    def halfplanes(self) -> tuple[np.ndarray, np.ndarray]:
        """Outward unit normals (n, 2) and offsets (n,): inside is normals @ x ≤ offsets."""
        e = np.roll(self.vertices, -1, axis=0) - self.vertices
        normals = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.linalg.norm(e, axis=1)[:, None]
        return normals, np.einsum("ij,ij->i", normals, self.vertices)

    def contains(self, points, tol: float | None = None):
        """Whether each point (…, 2) lies in the closed field, within ``tol`` m (default a
        relative 1e-9 of the field's size); a bool for one point, else a bool array (…,)."""
        p = np.asarray(points, dtype=float)
        tol = _REL_TOL * self.scale if tol is None else float(tol)
        inside = self.boundary_distance(p) >= -tol
        return bool(inside) if p.ndim == 1 else inside

    def boundary_distance(self, points) -> np.ndarray:
        """Signed distance (m) from each point (…, 2) to the nearest edge line: positive inside.
        For a convex polygon this is the distance to the boundary for inside points."""
        p = np.asarray(points, dtype=float)
        normals, offsets = self.halfplanes
        return np.min(offsets - p @ normals.T, axis=-1)

    def min_width(self) -> tuple[float, int]:
        """Minimum width (m) and the edge that attains it (rotating calipers: for a convex
        polygon the narrowest strip has one side flush with an edge)."""
        normals, offsets = self.halfplanes
        depth = offsets[:, None] - normals @ self.vertices.T  # (edges, vertices) ≥ 0
        widths = depth.max(axis=1)
        k = int(np.argmin(widths))
        return float(widths[k]), k

    def inset(self, distance: float) -> np.ndarray:
        """Vertices (k, 2) of the inward offset by ``distance`` (m), counter-clockwise; empty
        (0, 2) when the offset vanishes. Exact for a convex polygon: every edge moves inward and
        the shifted half-planes are intersected; k is < n when edges vanish, 1 or 2 where the
        offset is a point or a segment."""
        poly = self.vertices.copy()
        normals, offsets = self.halfplanes
        for nrm, off in zip(normals, offsets - distance, strict=True):
            poly = _clip_halfplane(poly, nrm, off)
        return _dedupe_closed(poly, _REL_TOL * self.scale * 10.0)

    def clip_line(self, point, direction) -> tuple[float, float] | None:
        """Parameters t0 ≤ t1 of the chord point + t·direction inside the field (Cyrus–Beck),
        or None when the line misses it."""
        p, u = np.asarray(point, float), np.asarray(direction, float)
        normals, offsets = self.halfplanes
        t0, t1 = -np.inf, np.inf
        for nrm, off in zip(normals, offsets, strict=True):
            den, num = float(nrm @ u), float(off - nrm @ p)
            if abs(den) < 1e-15:
                if num < 0.0:
                    return None
            elif den > 0.0:
                t1 = min(t1, num / den)
            else:
                t0 = max(t0, num / den)
        return (t0, t1) if t0 <= t1 else None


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
    ) -> CoverageSchedule:
        """Timed (X, Y, Z, ψ) waypoints of the mission, rest-to-rest between each pair.

        The sequence follows the thesis's primitives (Ch 6.1–6.2): take off vertically at the
        start (heading along the first leg), then for each leg fly the straight line at constant
        heading and at each vertex yaw in place to the next leg's heading (an arrival waypoint
        and a yaw waypoint at the same position); at a sample vertex hover for ``hover_time``
        (a repeated waypoint) before yawing on; after the return leg land at the start.

        Durations make the peak speed of each rest-to-rest minimum-snap segment (eq 3.3) equal
        the limit: a distance d takes ``MINSNAP_PEAK_FACTOR·d/speed``, a turn Δψ takes
        ``MINSNAP_PEAK_FACTOR·|Δψ|/yaw_rate``.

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

        Returns
        -------
        CoverageSchedule
            ``times`` (m,), ``waypoints`` (m, 4) for ``Trajectory.from_waypoints``, and one
            :class:`HoverStop` per sample.
        """
        v = _positive_finite(speed, "speed")
        w = _positive_finite(yaw_rate, "yaw_rate")
        vz = v if climb_speed is None else _positive_finite(climb_speed, "climb_speed")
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
            add((x0, y0, z, psi[0]), MINSNAP_PEAK_FACTOR * z / vz)
        else:
            poses.append((x0, y0, z, psi[0]))
        for k in range(len(ground)):
            x, y = ground[k]
            if k > 0:
                d = float(np.linalg.norm(ground[k] - ground[k - 1]))
                add((x, y, z, psi[k - 1]), MINSNAP_PEAK_FACTOR * d / v)  # fly the straight line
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
                add((x, y, z, psi[k]), MINSNAP_PEAK_FACTOR * abs(psi[k] - psi[k - 1]) / w)
        if land:
            x, y, _, last = poses[-1]
            add((x, y, 0.0, last), MINSNAP_PEAK_FACTOR * z / vz)
        order = sorted(range(len(hovers)), key=lambda i: hovers[i].t_start)
        return CoverageSchedule(
            np.array(times), np.array(poses, dtype=float), tuple(hovers[i] for i in order)
        )


# -- planners ------------------------------------------------------------------------------------


def _check_mission(field: Field, altitude, swath) -> tuple[float, float, float]:
    if not isinstance(field, Field):
        raise ValueError(f"field must be a Field, got {type(field).__name__}")
    h = _positive_finite(altitude, "altitude")
    s = _positive_finite(swath, "swath")
    width, _ = field.min_width()
    if s > width * (1.0 + _REL_TOL):
        raise ValueError(f"swath {s:g} m is larger than the field's minimum width {width:g} m")
    return h, s, width


def _check_start(field: Field, start) -> np.ndarray | None:
    if start is None:
        return None
    p = _point(start, "start")
    if not field.contains(p):
        raise ValueError(f"start ({p[0]:g}, {p[1]:g}) lies outside the field")
    return p


def _close_path(points: list[np.ndarray], start: np.ndarray | None, tol: float) -> np.ndarray:
    """Prepend the start (if given) and append the return leg to it."""
    path = list(points)
    if start is not None:
        path = [start] + path
    path.append(path[0])
    path = _dedupe_path(np.array(path), tol)
    if len(path) < 2:
        raise ValueError("swath is too wide for this field: the path reduces to a single point")
    return path


def back_and_forth(
    field: Field,
    altitude: float,
    swath: float,
    *,
    start=None,
    direction: float | None = None,
    end_inset: float = 0.0,
    return_path: str = "interleaved",
) -> CoveragePlan:
    """Back-and-forth coverage with a return path (Di Franco & Buttazzo [178], Fig 6.2).

    Parameters
    ----------
    field : Field
    altitude : float
        Flight altitude (m).
    swath : float
        Ground swath width (m); at most the field's minimum width.
    start : (x, y), optional
        Take-off and landing point inside the field. The pattern starts at the end of the first
        or last line nearest to it. Default: the first line's start, half a swath from the
        field's narrowest-width edge, at the line's end.
    direction : float, optional
        Heading (rad) of the sweep lines. Default: parallel to the edge that attains the field's
        minimum width (fewest lines and turns).
    end_inset : float
        Distance (m) the lines stop short of the boundary along their direction. Default 0:
        with a round swath (the :func:`coverage_fraction` metric) the line ends must reach the
        boundary for the corners to be covered.
    return_path : {"interleaved", "direct"}
        ``"interleaved"``: out along lines 0, 2, 4, … and back along the odd lines, with an even
        line count, so the path ends one line from the start. ``"direct"``: lines in order with
        a straight return leg from the last line.
    """
    h, s, width = _check_mission(field, altitude, swath)
    p_start = _check_start(field, start)
    if return_path not in ("interleaved", "direct"):
        raise ValueError(f"return_path must be 'interleaved' or 'direct', got {return_path!r}")
    if not (math.isfinite(end_inset) and end_inset >= 0.0):
        raise ValueError(f"end_inset must be finite and non-negative, got {end_inset!r}")
    normals, offsets = field.halfplanes
    if direction is None:
        _, edge = field.min_width()
        cross_dir = -normals[edge]  # inward normal of the narrowest-width edge
    else:
        if not math.isfinite(direction):
            raise ValueError(f"direction must be finite, got {direction!r}")
        cross_dir = np.array([-math.sin(direction), math.cos(direction)])
    along = np.array([cross_dir[1], -cross_dir[0]])
    proj = field.vertices @ cross_dir
    lo, hi = float(proj.min()), float(proj.max())
    extent = hi - lo
    if s > extent * (1.0 + _REL_TOL):
        raise ValueError(
            f"swath {s:g} m is larger than the field's width {extent:g} m across the lines"
        )
    # line count: spacing ≤ swath, first and last half a swath inside
    n_lines = 1 if extent - s <= _REL_TOL * field.scale else math.ceil((extent - s) / s - 1e-9) + 1
    if return_path == "interleaved" and n_lines % 2:
        n_lines += 1
    offsets_across = (
        np.array([0.5 * extent]) if n_lines == 1 else np.linspace(s / 2, extent - s / 2, n_lines)
    ) + lo
    lines = []
    for c in offsets_across:
        base = c * cross_dir
        chord = field.clip_line(base, along)
        if chord is None:
            continue
        t0, t1 = chord
        if t1 - t0 > 2.0 * end_inset:
            t0, t1 = t0 + end_inset, t1 - end_inset
        else:
            t0 = t1 = 0.5 * (t0 + t1)
        lines.append((base + t0 * along, base + t1 * along))
    order = list(range(len(lines)))
    if return_path == "interleaved":
        order = order[0::2] + order[1::2][::-1]

    def sweep(reverse_lines: bool, flip: bool) -> list[np.ndarray]:
        seq = [len(lines) - 1 - i for i in order] if reverse_lines else order
        pts = []
        for j, i in enumerate(seq):
            a, b = lines[i]
            if (j % 2 == 1) != flip:
                a, b = b, a
            pts += [a, b]
        return pts

    candidates = [sweep(r, f) for r in (False, True) for f in (False, True)]
    if p_start is None:
        pts = candidates[0]
    else:
        pts = min(candidates, key=lambda c: float(np.linalg.norm(c[0] - p_start)))
    tol = _REL_TOL * field.scale * 10.0
    return CoveragePlan(field, "back_and_forth", _close_path(pts, p_start, tol), h, s)


def spiral(
    field: Field,
    altitude: float,
    swath: float,
    *,
    start=None,
    spacing: float | None = None,
    clockwise: bool = False,
) -> CoveragePlan:
    """Inward spiral coverage (Cabreira et al. [176, 177], Fig 6.1) with a return to the start.

    Loop k follows the field's inward offset by swath/2 + k·spacing; each loop is flown
    closed, then a short connector moves in to the next loop's corner nearest the previous
    corner. When the next offset vanishes a final loop at half a swath further in (if anything
    is left there) covers the centre; a straight leg returns to the start.

    Parameters
    ----------
    spacing : float, optional
        Distance (m) between loops, at most the swath. Default
        ``swath·(1 + sin(α_min/2))/2`` with α_min the field's smallest interior angle: the
        spacing at which the corners of the inner offset (which stay sharp) are still within
        half a swath of a loop. ``spacing=swath`` is one swath per loop and leaves small
        uncovered triangles at the corners.
    start : (x, y), optional
        Take-off and landing point inside the field; the spiral starts at the outer loop's
        corner nearest to it. Default: the outer loop's corner nearest the field's first vertex.
    clockwise : bool
        Direction of the loops (default counter-clockwise).
    """
    h, s, _ = _check_mission(field, altitude, swath)
    p_start = _check_start(field, start)
    v = field.vertices
    e_in, e_out = v - np.roll(v, 1, axis=0), np.roll(v, -1, axis=0) - v
    cos_int = -np.einsum("ij,ij->i", e_in, e_out) / (
        np.linalg.norm(e_in, axis=1) * np.linalg.norm(e_out, axis=1)
    )
    alpha_min = float(np.min(np.arccos(np.clip(cos_int, -1.0, 1.0))))
    if spacing is None:
        step = 0.5 * s * (1.0 + math.sin(0.5 * alpha_min))
    else:
        step = _positive_finite(spacing, "spacing")
        if step > s * (1.0 + _REL_TOL):
            raise ValueError(f"spacing {step:g} m must not exceed the swath {s:g} m")
    depth = 0.5 * s
    loop = field.inset(depth)
    if len(loop) == 0:
        raise ValueError(f"swath {s:g} m is larger than twice the field's inradius (no spiral)")
    loops = []
    while len(loop):
        loops.append(loop)
        nxt = field.inset(depth + step)
        if len(nxt) == 0:
            # what is left inside this loop is narrower than one spacing: a last loop half a
            # swath further in (if anything is there) brings it within half a swath
            core = field.inset(depth + 0.5 * s)
            if len(core):
                loops.append(core)
            break
        depth, loop = depth + step, nxt
    anchor = v[0] if p_start is None else p_start
    pts: list[np.ndarray] = []
    for loop in loops:
        ring = loop[::-1] if clockwise else loop
        ring = np.roll(ring, -int(np.argmin(np.linalg.norm(ring - anchor, axis=1))), axis=0)
        pts += list(ring)
        if len(ring) >= 2:
            pts.append(ring[0])  # close the loop (a segment is flown there and back)
        anchor = ring[0]
    tol = _REL_TOL * field.scale * 10.0
    return CoveragePlan(field, "spiral", _close_path(pts, p_start, tol), h, s)


# -- metric --------------------------------------------------------------------------------------


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from each point (k, 2) to the nearest of segments a[i]b[i] (m, 2) → (k,)."""
    ab = b - a
    len2 = np.einsum("mj,mj->m", ab, ab)
    len2 = np.where(len2 > 0.0, len2, 1.0)
    ap = points[:, None, :] - a[None]
    t = np.clip(np.einsum("kmj,mj->km", ap, ab) / len2, 0.0, 1.0)
    d = ap - t[..., None] * ab[None]
    return np.sqrt(np.min(np.einsum("kmj,kmj->km", d, d), axis=1))


def coverage_fraction(field: Field, ground_track, swath: float, resolution: float | None = None):
    """Fraction of the field's area within swath/2 of the ground track (a polyline).

    The field is sampled at the centres of a square grid of pitch ``resolution`` (default
    swath/20) and each sample's distance to the nearest track segment is computed exactly
    (vectorised, in chunks). The result is the midpoint-rule estimate of the covered area over
    the field's area; its error is of order resolution × (length of the boundary of the covered
    region inside the field) / area, e.g. about 1e-3 for a 4 m swath at the default pitch over a
    40 m field, and it converges as the pitch shrinks.

    Parameters
    ----------
    field : Field
    ground_track : array_like, shape (n, 2)
        Flown (or planned) ground positions (m); n = 1 is a point.
    swath : float
        Swath width (m).
    resolution : float, optional
        Grid pitch (m).
    """
    if not isinstance(field, Field):
        raise ValueError(f"field must be a Field, got {type(field).__name__}")
    s = _positive_finite(swath, "swath")
    h = s / 20.0 if resolution is None else _positive_finite(resolution, "resolution")
    track = np.asarray(ground_track, dtype=float)
    if track.ndim != 2 or track.shape[1] < 2 or len(track) < 1:
        raise ValueError(f"ground_track must have shape (n >= 1, 2), got {track.shape}")
    track = track[:, :2]
    if not np.all(np.isfinite(track)):
        raise ValueError("ground_track must be finite")
    lo, hi = field.vertices.min(axis=0), field.vertices.max(axis=0)
    n_cells = np.ceil((hi - lo) / h).astype(int)
    if np.prod(n_cells) > 5e7:
        raise ValueError(f"resolution {h:g} m gives too many grid points for this field")
    xs = lo[0] + (np.arange(n_cells[0]) + 0.5) * (hi[0] - lo[0]) / n_cells[0]
    ys = lo[1] + (np.arange(n_cells[1]) + 0.5) * (hi[1] - lo[1]) / n_cells[1]
    grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
    grid = grid[field.boundary_distance(grid) >= 0.0]
    if len(grid) == 0:
        raise ValueError(f"resolution {h:g} m is too coarse for the field")
    a = track[:-1] if len(track) > 1 else track
    b = track[1:] if len(track) > 1 else track
    radius = 0.5 * s * (1.0 + _REL_TOL)  # a point at exactly s/2 (lattice-aligned) counts
    covered = 0
    chunk = max(1, int(2e6 // max(len(a), 1)))
    for k in range(0, len(grid), chunk):
        covered += int(np.count_nonzero(_segment_distance(grid[k : k + chunk], a, b) <= radius))
    return covered / len(grid)


# -- plotting ------------------------------------------------------------------------------------


def plot_plan(ax, field: Field, plan: CoveragePlan | None = None, samples=(), flown=None):
    """Top view (Fig 6.22) on matplotlib axes ``ax``: the field, the planned path with its start,
    the sample locations and optionally a flown track (k, ≥2). Returns ``ax``."""
    v = np.vstack([field.vertices, field.vertices[:1]])
    ax.fill(v[:, 0], v[:, 1], color="tab:green", alpha=0.15, label="field")
    ax.plot(v[:, 0], v[:, 1], color="tab:green", lw=1.0)
    if plan is not None:
        g = plan.ground
        ax.plot(g[:, 0], g[:, 1], "-", color="tab:blue", lw=1.2, label=f"{plan.pattern} path")
        mid = 0.5 * (g[1:] + g[:-1])
        d = np.diff(g, axis=0)
        d = 0.03 * field.scale * d / np.linalg.norm(d, axis=1)[:, None]
        ax.quiver(
            mid[:, 0], mid[:, 1], d[:, 0], d[:, 1], angles="xy", scale_units="xy", scale=1.0,
            color="tab:blue", width=0.004,
        )  # fmt: skip
        ax.plot(*g[0], "o", color="k", ms=7, label="start")
    if flown is not None:
        f = np.asarray(flown, dtype=float)
        ax.plot(f[:, 0], f[:, 1], "--", color="tab:orange", lw=1.0, label="flown")
    s = np.asarray(samples, dtype=float).reshape(-1, 2) if len(samples) else None
    if s is not None:
        ax.plot(s[:, 0], s[:, 1], "x", color="tab:red", ms=8, mew=2, label="samples")
    ax.set_aspect("equal")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.legend(loc="best", fontsize="small")
    return ax


__all__ = [
    "MINSNAP_PEAK_FACTOR",
    "SAMPLE_HOVER_TIME",
    "CoveragePlan",
    "CoverageSchedule",
    "Field",
    "HoverStop",
    "back_and_forth",
    "coverage_fraction",
    "leg_headings",
    "plot_plan",
    "spiral",
]
