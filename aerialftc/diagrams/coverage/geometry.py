"""Plane geometry for farm coverage: small polygon helpers and the convex :class:`Field`."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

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
