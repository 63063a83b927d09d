"""The coverage metric (fraction of the field within half a swath of a flown track) and the top
view plot (Fig 6.22)."""

from __future__ import annotations

import numpy as np

from aerialftc.diagrams.coverage.geometry import _REL_TOL, Field, _positive_finite
from aerialftc.diagrams.coverage.plan import CoveragePlan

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
