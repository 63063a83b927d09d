"""Farm-coverage path planning (Ch 6.1) and the coverage metric, as pure plane geometry.

Two patterns for a convex field, both closed by a return path to the start (Figs 6.1–6.2):
:func:`back_and_forth` (Di Franco & Buttazzo [178]) and :func:`spiral` (Cabreira et al.
[176, 177]). :meth:`CoveragePlan.to_waypoints` turns a plan into timed (X Y Z ψ) waypoints with
a hover stop per sample. :func:`coverage_fraction` is the fraction of the field's area within
half a swath of a flown ground track.

The package is split along its seams; everything public is re-exported here:

* :mod:`~aerialftc.diagrams.coverage.geometry` — polygon helpers and the convex :class:`Field`;
* :mod:`~aerialftc.diagrams.coverage.plan` — :class:`CoveragePlan`, its waypoints and hovers;
* :mod:`~aerialftc.diagrams.coverage.planners` — the back-and-forth and spiral planners;
* :mod:`~aerialftc.diagrams.coverage.metric` — the coverage metric and the top-view plot.
"""

from aerialftc.diagrams.coverage.geometry import Field
from aerialftc.diagrams.coverage.metric import coverage_fraction, plot_plan
from aerialftc.diagrams.coverage.plan import (
    MINSNAP_ACCEL_FACTOR,
    MINSNAP_PEAK_FACTOR,
    SAMPLE_HOVER_TIME,
    CoveragePlan,
    CoverageSchedule,
    HoverStop,
    leg_headings,
    segment_duration,
)
from aerialftc.diagrams.coverage.planners import back_and_forth, spiral

__all__ = [
    "MINSNAP_ACCEL_FACTOR",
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
    "segment_duration",
    "spiral",
]
