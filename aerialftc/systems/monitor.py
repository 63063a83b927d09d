"""The divergence monitor: when a flight ends early, and with which status (both engines).

A flight ends at the plant step whose state is non-finite (``diverged``), whose body is more
than :data:`CRASH_DEPTH` below the ground (``crashed``) or whose body z axis is tilted more
than :data:`MAX_TILT` from the vertical (``diverged``). :func:`plant_state_status` is the one
check: the Drake diagram's simulator monitor calls it on the MultibodyPlant's state vector and
the fast engine's step loop on the same layout of its own state, so the two engines stop a
flight at the same step with the same status and message.

The tilt is that of the body z axis, cos(tilt) = R₃₃ = 1 − 2(q_x² + q_y²)/|q|² of the
quaternion (= cos φ·cos θ of the ZYX angles; the quaternion form needs no angles and holds past
90° of roll or pitch).

:func:`plant_steps` is the other rule the engines share: how many plant steps a flight of a
given duration takes.
"""

from __future__ import annotations

import numpy as np

from aerialftc.jit import loop_njit

CRASH_DEPTH = 0.2  # m below the ground (Z = 0) that counts as a crash
MAX_TILT = np.deg2rad(80.0)  # rad, tilt of the body z axis beyond which a flight has diverged
COS_MAX_TILT = float(np.cos(MAX_TILT))

# by plant_state_status code; 4, "landed", is the reduced-attitude FTC's touchdown after an
# emergency return (aerialftc.systems.reduced_attitude), not a plant-state condition
STATUS_NAMES = ("completed", "diverged", "crashed", "diverged", "landed")
STATUS_MESSAGES = (
    "",
    "diverged: non-finite plant state",
    "crashed: below the ground",
    "diverged: tilt beyond 80 degrees",
    "landed: touchdown after the emergency return",
)
LANDED = 4

# a duration within this many plant steps below a step instant ends at that instant (the
# floating-point quotient of an on-grid duration, e.g. 0.3 / 0.001 = 299.99999999999994)
_STEP_SLACK = 1e-6


@loop_njit
def plant_state_status(x, crash_depth, cos_max_tilt):
    """0 for a healthy plant state ``x``, else 1 non-finite, 2 below the ground (crash), 3
    tilted beyond the limit (kernel; the index into :data:`STATUS_NAMES`).

    ``x`` is the MultibodyPlant's state layout: the floating body's quaternion (w, x, y, z),
    its world position, then any further positions and velocities (every entry is checked for
    finiteness; only the quaternion and the height are read otherwise).
    """
    total = 0.0
    for i in range(x.shape[0]):
        total += x[i]
    if not np.isfinite(total):
        return 1
    if x[6] < -crash_depth:
        return 2
    qx, qy = x[1], x[2]
    qq = x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[3] * x[3]
    if 1.0 - 2.0 * (qx * qx + qy * qy) / max(qq, 1e-12) < cos_max_tilt:
        return 3
    return 0


def plant_steps(duration: float, time_step: float) -> int:
    """The plant steps a flight of ``duration`` takes, in both engines: to the last plant
    instant at or before ``duration`` (a duration off the step grid ends at the step before
    it; the control-rate log then holds the control instants up to that instant).

    Example
    -------
    >>> plant_steps(0.3, 0.001), plant_steps(0.3015, 0.001)
    (300, 301)
    """
    return int(np.floor(duration / time_step + _STEP_SLACK))


def flight_end(duration: float, time_step: float) -> float:
    """The time a flight of ``duration`` ends at: ``plant_steps · time_step`` for a discrete
    plant, ``duration`` for a continuous one (``time_step`` 0)."""
    if time_step > 0:
        return plant_steps(duration, time_step) * float(time_step)
    return float(duration)


__all__ = [
    "COS_MAX_TILT",
    "CRASH_DEPTH",
    "MAX_TILT",
    "STATUS_MESSAGES",
    "STATUS_NAMES",
    "flight_end",
    "plant_state_status",
    "plant_steps",
]
