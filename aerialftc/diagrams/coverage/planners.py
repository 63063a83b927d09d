"""The two coverage planners of Ch 6.1, each closed by a return path to the start (Figs 6.1–6.2).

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
"""

from __future__ import annotations

import math

import numpy as np

from aerialftc.diagrams.coverage.geometry import (
    _REL_TOL,
    Field,
    _dedupe_path,
    _point,
    _positive_finite,
)
from aerialftc.diagrams.coverage.plan import CoveragePlan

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
