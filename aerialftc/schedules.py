"""Scenario → the references and schedules both engines fly (DESIGN.md's "missions" module).

The Drake diagram (:mod:`aerialftc.diagrams.flight`) and the fast engine
(:mod:`aerialftc.engine`) fly the same scenario; what each needs from it that is a function of
time only is built here, once, below both of them:

* :func:`mission_trajectory` — the X, Y, Z, ψ min-snap reference (Ch 3.3.1);
* :func:`attitude_trajectory` — the (Z, φ, θ, ψ) reference of an altitude-and-attitude mission
  (Ch 3.4.5, 4.5), or None;
* :func:`arm_windows` — the arm cycles as (t_start, ArmMotion): task space through CLIK when the
  mission has an ``ee_target``, else joint space to ``arm_target``.

The monitor's limits and the duration rule both engines share are in
:mod:`aerialftc.systems.monitor`.

The fast engine samples these (and the fault, disturbance and FDD schedules of
:mod:`aerialftc.engine.uncertainty`) into tables at the plant and control instants.
"""

from __future__ import annotations

from aerialftc.scenario import Scenario
from aerialftc.systems.trajectory import Trajectory


def mission_trajectory(scenario: Scenario) -> Trajectory:
    """The X, Y, Z, ψ reference: rest-to-rest min-snap segments between the waypoints."""
    wp = scenario.mission.waypoints
    return Trajectory.from_waypoints(wp[:, 0], wp[:, 1:])


def attitude_trajectory(scenario: Scenario) -> Trajectory | None:
    """Altitude-and-attitude missions (Ch 3.4.5, 4.5): min-snap (Z, φ, θ, ψ), else None."""
    att = scenario.mission.attitude
    return None if att is None else Trajectory.from_waypoints(att[:, 0], att[:, 1:])


def arm_windows(scenario: Scenario) -> list:
    """(t_start, ArmMotion) per arm cycle: extend over 40 %, hold 20 %, retract over 40 %.

    Task space through CLIK when the mission has an ``ee_target``, else joint space to
    ``arm_target``.
    """
    from aerialftc.systems.arm_motion import arm_joint_motion, arm_sampling_motion

    m, v = scenario.mission, scenario.vehicle
    out = []
    for c in m.arm_cycles:
        d = c.duration
        if m.ee_target:
            motion = arm_sampling_motion(v, m.ee_target, 0.4 * d, 0.2 * d, 0.4 * d)
        else:
            motion = arm_joint_motion(v, m.arm_target, 0.4 * d, 0.2 * d, 0.4 * d)
        out.append((c.t_start, motion))
    return out


__all__ = ["arm_windows", "attitude_trajectory", "mission_trajectory"]
