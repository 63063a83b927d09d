"""Farm-coverage missions (Ch 6.1, 6.6): a coverage plan with sample stops as a scenario mission,
and the mission metrics of ``summary.json``.

A ``[mission]`` table with ``type = "coverage"`` is turned by :func:`coverage_mission` into the
timed waypoints of :class:`aerialftc.scenario.Mission` plus a :class:`CoverageSpec` that keeps
the field, the plan, the hover stops and the sampling geometry::

    [mission]
    type = "coverage"
    field = "hexagon"          # or "rectangle", or vertices = [[x, y], ...]
    circumradius = 12.0        # m (hexagon); width, height (rectangle); rotation (rad)
    pattern = "back-and-forth" # or "spiral"
    altitude = 3.0             # m
    swath = 4.0                # m, ground swath of the remote-sensing camera
    speed = 1.5                # m/s, peak ground speed of a leg
    yaw_rate = 0.8             # rad/s, peak yaw rate of a turn
    samples = [[x, y], ...]    # plant positions (inside the field)
    hover_time = 5.6           # s per sample stop (Ch 6.2)
    arm_cycle_time = 4.0       # s, extend + hold + retract, centred in the hover
    ee_target = [0.16, 0.0, 0.0]  # m, end-effector target in the arm base frame O_0 (CLIK)
    sample_tolerance = 0.02    # m: a sample is collected when the EE comes this close

The sample point of a stop is where the end effector is meant to be at full extension with the
vehicle exactly on its hover point: hover position + R_z(ψ)·(^B p_0 + ^B R_0 · ee_target).
All the samples are at the same depth below the hovering vehicle (Ch 6.6).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aerialftc.diagrams.coverage import (
    CoveragePlan,
    Field,
    HoverStop,
    back_and_forth,
    coverage_fraction,
    spiral,
)
from aerialftc.diagrams.coverage.plan import DEFAULT_MAX_ACCEL, DEFAULT_MAX_YAW_ACCEL
from aerialftc.frames import POSE, rotation_body_to_world
from aerialftc.vehicles import Vehicle

# field extent / swath: the number of sweep lines, and so the plan and the coverage metric's
# grid, stay bounded (a 12 m hexagon at a 4 m swath is 6)
MAX_COVERAGE_LINES = 300
METRIC_MAX_CELLS = 1000  # grid cells along the field's extent in the coverage metric


@dataclass(frozen=True)
class CoverageSpec:
    """What a coverage mission keeps beyond its waypoints."""

    field: Field
    plan: CoveragePlan
    pattern: str
    altitude: float
    swath: float
    samples: np.ndarray  # (k, 2) ground positions
    hovers: tuple[HoverStop, ...]
    ee_target: tuple[float, float, float]  # m, in O_0
    sample_tolerance: float  # m
    sample_points: np.ndarray  # (k, 3) world positions the EE must reach


def _field(table) -> Field:
    kind = table.get("field", "hexagon")
    rotation = float(table.get("rotation", 0.0))
    center = tuple(table.get("center", (0.0, 0.0)))
    if "vertices" in table:
        return Field(np.asarray(table["vertices"], dtype=float))
    if kind == "hexagon":
        return Field.regular_hexagon(float(table.get("circumradius", 12.0)), center, rotation)
    if kind == "rectangle":
        return Field.rectangle(
            float(table.get("width", 30.0)), float(table.get("height", 20.0)), center, rotation
        )
    if kind == "polygon":
        raise ValueError("field = 'polygon' needs vertices = [[x, y], ...]")
    raise ValueError(f"mission.field must be 'hexagon', 'rectangle' or vertices, got {kind!r}")


def coverage_mission(table: dict, vehicle: Vehicle):
    """(waypoints (m, 5), arm cycles [(t_start, duration)], CoverageSpec) from a mission table."""
    field = _field(table)
    pattern = str(table.get("pattern", "back-and-forth"))
    altitude = float(table.get("altitude", 3.0))
    swath = float(table.get("swath", 4.0))
    if not field.scale / swath <= MAX_COVERAGE_LINES:
        raise ValueError(
            f"swath = {swath:g} m over a field {field.scale:g} m across gives "
            f"{field.scale / swath:.3g} sweep lines; allowed: at most {MAX_COVERAGE_LINES}"
        )
    if pattern == "back-and-forth":
        plan = back_and_forth(field, altitude, swath)
    elif pattern == "spiral":
        plan = spiral(field, altitude, swath)
    else:
        raise ValueError(f"mission.pattern must be 'back-and-forth' or 'spiral', got {pattern!r}")
    samples = np.asarray(table.get("samples", []), dtype=float).reshape(-1, 2)
    hover_time = float(table.get("hover_time", 5.6))
    arm_cycle = float(table.get("arm_cycle_time", min(4.0, hover_time)))
    schedule = plan.to_waypoints(
        float(table.get("speed", 1.5)),
        float(table.get("yaw_rate", 0.8)),
        samples=samples,
        hover_time=hover_time,
        arm_cycle_time=arm_cycle,
        max_accel=float(table.get("max_accel", DEFAULT_MAX_ACCEL)),
        max_yaw_accel=float(table.get("max_yaw_accel", DEFAULT_MAX_YAW_ACCEL)),
    )
    waypoints = np.column_stack([schedule.times, schedule.waypoints])
    ee_target = tuple(float(x) for x in table.get("ee_target", (0.16, 0.0, 0.0)))
    tol = float(table.get("sample_tolerance", 0.02))
    if not tol > 0:
        raise ValueError(f"mission.sample_tolerance must be positive, got {tol!r}")
    points = np.zeros((len(samples), 3))
    if len(samples):
        if vehicle.arm is None:
            raise ValueError(f"mission.samples need an arm; {vehicle.name} has none")
        from aerialftc.systems.arm_motion import check_reachable

        check_reachable(vehicle.arm, ee_target)
        p_B = np.asarray(vehicle.arm.base_offset) + np.asarray(vehicle.arm.R_B0) @ ee_target
        for h in schedule.hovers:
            k = int(np.searchsorted(schedule.times, h.t_start + 1e-9) - 1)
            yaw = schedule.waypoints[max(k, 0), 3]
            R = rotation_body_to_world(np.array([0.0, 0.0, yaw]))
            points[h.sample_index] = np.array([h.xy[0], h.xy[1], altitude]) + R @ p_B
    cycles = [(h.arm_start, h.arm_end - h.arm_start) for h in schedule.hovers]
    spec = CoverageSpec(
        field=field,
        plan=plan,
        pattern=pattern,
        altitude=altitude,
        swath=swath,
        samples=samples,
        hovers=schedule.hovers,
        ee_target=ee_target,
        sample_tolerance=tol,
        sample_points=points,
    )
    return waypoints, cycles, spec


def end_effector_world(log, vehicle: Vehicle, index=slice(None)) -> np.ndarray:
    """(N, 3) world end-effector positions from the logged pose and joint angles."""
    from aerialftc.systems.clik import ArmKinematics

    arm = vehicle.arm
    q = log.signals["arm_state"][index, : arm.n_dof]
    pose = log.signals["state"][index, POSE]
    p0 = ArmKinematics(vehicle).position(q)  # in O_0
    p_B = np.asarray(arm.base_offset) + p0 @ np.asarray(arm.R_B0).T
    R = rotation_body_to_world(pose[:, 3:6])
    return pose[:, 0:3] + np.einsum("nij,nj->ni", R, p_B)


def thin_track(track, step: float) -> np.ndarray:
    """The polyline ``track`` (N, 2) with a point kept every ``step`` metres of arc length.

    The flown track is logged at 500 Hz (mm apart); the coverage metric needs segments only as
    fine as its own grid. The first and last points are always kept.
    """
    track = np.asarray(track, dtype=float)
    if len(track) < 3:
        return track
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(track, axis=0), axis=1))])
    keep = np.flatnonzero(np.diff(np.floor(arc / step), prepend=-1.0) > 0)
    if keep[-1] != len(track) - 1:
        keep = np.append(keep, len(track) - 1)
    return track[keep]


def arm_recovery_record(log, scenario) -> dict:
    """``{"arm_recovery": {...}}`` of a flight with ``[arm_recovery]`` (else empty): the
    threshold and move time, when the arm's move to the recovery posture started (s, None when
    the FDD never reported a loss below the threshold), the rotors it was for and that
    posture (rad), from the logged ``recovery_state`` (:mod:`aerialftc.systems.arm_recovery`)."""
    spec = scenario.arm_recovery
    state = log.signals.get("recovery_state")
    if not spec.active or state is None or not len(state):
        return {}
    n = (state.shape[1] - 3) // 2
    moved = np.flatnonzero(state[:, 0] > 0)
    last = state[moved[-1]] if moved.size else state[-1]  # the last move planned
    diagnosed = int(np.max(state[:, 1]))  # the masks only grow (latched)
    return {"arm_recovery": {
        "threshold": spec.threshold, "move_time_s": spec.move_time,
        "moved_at_s": float(state[moved[0], 2]) if moved.size else None,
        "rotors": [r for r in (1, 2, 3, 4) if int(last[0]) >> (r - 1) & 1],
        "diagnosed": [r for r in (1, 2, 3, 4) if diagnosed >> (r - 1) & 1],
        "posture": [float(x) for x in last[3 + n:]] if moved.size else None,
    }}  # fmt: skip


def reduced_attitude_record(log, scenario, collected: int | None = None) -> dict:
    """With ``[ftc] reduced_attitude``: ``{"reduced_attitude": {...}}`` — the FDD's detection
    and the switch instants (s; null if the switch never fired), the onset of the first fault,
    the switch's delay after it, and over the flight after the onset the peak tilt (deg, of the
    body z axis) and the peak position error (m, from the reference the controller tracked: the
    mission's, or after the switch of a coverage mission the landing's); a coverage mission's
    flight after the switch adds ``{"landing": {...}}``: the mode, the touchdown instant,
    ``distance_to_home_m`` (horizontal, from the take-off point), ``touchdown_speed_m_s``, the
    instants of detection and switch and the ``samples_collected`` (all before the switch)."""
    fs = log.signals.get("ftc_state")
    if fs is None or not scenario.reduced_attitude or not len(log.t):
        return {}
    from aerialftc.systems.ftc_kernel import FTC_STATE_NAMES

    col = {n: i for i, n in enumerate(FTC_STATE_NAMES)}
    last = fs[-1]
    switched = last[col["mode"]] > 0.5
    onset = min((f.t for f in scenario.faults), default=None)
    st, t = log.signals["state"], log.t
    after = t >= (onset if onset is not None else np.inf)
    tilt = np.degrees(np.arccos(np.clip(np.cos(st[:, 3]) * np.cos(st[:, 4]), -1.0, 1.0)))
    landing = scenario.mission.coverage is not None
    ref = log.signals["reference"][:, 0:3]
    if landing and switched:  # after the switch: the landing's reference (the kernel's)
        from aerialftc.systems.ftc_kernel import landing_reference

        ref = ref.copy()
        on = fs[:, col["mode"]] > 0.5
        ref[on] = landing_reference(scenario, last, t[on])
    err = np.linalg.norm(st[:, 0:3] - ref, axis=1)
    rec = {
        "switched": bool(switched),
        "fault_onset_s": onset,
        "detected_s": float(last[col["t_detect"]]) if switched else None,
        "switched_s": float(last[col["t_switch"]]) if switched else None,
        "switch_delay_s": (float(last[col["t_switch"]] - onset)
                           if switched and onset is not None else None),  # fmt: skip
        "weak_pair": ([1, 3] if last[col["mode"]] < 1.5 else [2, 4]) if switched else None,
        "peak_tilt_deg": float(tilt[after].max()) if after.any() else None,
        "peak_position_error_m": (float(np.nanmax(err[after]))
                                  if after.any() and np.isfinite(err[after]).any() else None),
    }  # fmt: skip
    out = {"reduced_attitude": rec}
    if landing and switched:
        # the flight ends at the control instant of the touchdown: its sample is the last
        # logged (the state the switch read; its own record of it was not logged)
        home = scenario.mission.waypoints[0, 1:4]
        landed = log.status == "landed"
        out["landing"] = {
            "mode": scenario.landing,
            "landed": landed,
            "touchdown_s": float(t[-1]) if landed else None,
            "distance_to_home_m": float(np.linalg.norm(st[-1, 0:2] - home[0:2])),
            "touchdown_speed_m_s": float(np.linalg.norm(st[-1, 6:9])) if landed else None,
            "detected_s": rec["detected_s"],
            "switched_s": rec["switched_s"],
            "samples_collected": collected,
        }
    return out


def mission_metrics(log, scenario) -> dict:
    """``coverage_fraction``, ``samples_collected``, ``samples_planned`` and per-sample misses;
    with ``[arm_recovery]`` also :func:`arm_recovery_record`; with ``[ftc] reduced_attitude``
    also :func:`reduced_attitude_record`."""
    spec = scenario.mission.coverage
    if spec is None:
        return {**arm_recovery_record(log, scenario), **reduced_attitude_record(log, scenario)}
    track = thin_track(log.signals["state"][:, 0:2], spec.swath / 40.0)
    # the default grid pitch is swath/20; coarser on a field many swaths across (the grid is
    # then at most METRIC_MAX_CELLS² points)
    pitch = max(spec.swath / 20.0, spec.field.scale / METRIC_MAX_CELLS)
    fraction = coverage_fraction(spec.field, track, spec.swath, pitch) if len(track) > 1 else 0.0
    misses = []
    for h in spec.hovers:
        window = np.flatnonzero((log.t >= h.arm_start) & (log.t <= h.arm_end))
        if not window.size:
            misses.append(None)
            continue
        window = window[:: max(1, window.size // 400)]  # ≤ ~400 poses: ~5 ms apart at 500 Hz
        ee = end_effector_world(log, scenario.vehicle, window)
        misses.append(float(np.linalg.norm(ee - spec.sample_points[h.sample_index], axis=1).min()))
    collected = sum(1 for m in misses if m is not None and m <= spec.sample_tolerance)
    return {
        "coverage_fraction": float(fraction),
        "samples_collected": collected,
        "samples_planned": len(spec.hovers),
        "sample_miss_distance_m": misses,
        **arm_recovery_record(log, scenario),
        **reduced_attitude_record(log, scenario, collected),
    }
