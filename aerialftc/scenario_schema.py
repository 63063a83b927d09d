"""The scenario schema (:data:`SCHEMA`): every key of every table of a scenario file, with its
type, range, unit and default, and the bounds on sizes. Read by :mod:`aerialftc.scenario`, which
re-exports every name here (``from aerialftc.scenario import SCHEMA`` still works).

A controller's name is a shipped one (:data:`aerialftc.controllers.CONTROLLER_NAMES`,
:data:`BASELINE_NAMES`) or a user controller ``"package.module:factory"``
(:mod:`aerialftc.controllers.user`).
"""

from __future__ import annotations

from dataclasses import dataclass

from aerialftc.controllers import CONTROLLER_NAMES
from aerialftc.controllers.user import is_user_controller
from aerialftc.frames import DOF_NAMES
from aerialftc.schema import (
    ABSENT,
    REQUIRED,
    Key,
    flag,
    integer,
    number,
    rows,
    table,
    tables,
    text,
    texts,
    vector,
)
from aerialftc.systems.crazyflie import DEFAULT_FIRMWARE, FIRMWARE_RELEASES
from aerialftc.systems.faults import FAULT_KINDS
from aerialftc.systems.wind import AIR_DENSITY

BASELINE_NAMES = ("Mellinger", "PID")
FDD_MODES = ("none", "perfect", "nn")
LANDING_MODES = ("home", "in_place")  # where a coverage mission lands after the switch
STRUCTURES = ("six_dof", "crazyflie")  # Ch 3's six-DoF SMC, or the Ch 7 firmware structure
FOUR_DOF_NAMES = ("X", "Y", "Z", "yaw")  # the DoFs the SMC controls in the crazyflie structure


class _ControllerChoices(tuple):
    """The shipped names; ``in`` also holds for a user controller's ``"package.module:factory"``."""

    def __contains__(self, name) -> bool:
        return tuple.__contains__(self, name) or is_user_controller(name)


@dataclass(frozen=True)
class _ControllerKey(Key):
    def allowed(self) -> str:
        return super().allowed() + ", or a user controller 'package.module:factory'"


CONTROLLER_KEY = _ControllerKey(
    "text", "ISMC_h", choices=_ControllerChoices(CONTROLLER_NAMES + BASELINE_NAMES)
)

# -- the schema ------------------------------------------------------------------------------
# Every key of every table, with its type, range, unit and default. To add a key: one line in
# the right table below (e.g. ``"gust": number(0.0, lo=0.0, hi=30.0, unit="m/s")``), then read
# it in scenario_from_mapping from the checked table (``plant["gust"]``). Unknown keys are
# refused with a "did you mean"; see aerialftc.schema for the key kinds.
MAX_DURATION = 3600.0  # s, longest flight
MAX_STEPS = 4_000_000  # duration / controller.period and duration / plant.time_step
MAX_FIELD = 5000.0  # m, largest field extent (circumradius, width, height, |vertex|)
MIN_ARM_CYCLE = 0.05  # s, shortest extend + hold + retract

SCHEMA: dict[str, dict] = {
    "": {  # top level
        "name": text(ABSENT),
        "description": text(ABSENT),
        "vehicle": text("LARGE_AM"),
        "duration": number(ABSENT, gt=0.0, hi=MAX_DURATION, unit="s"),
        "seed": integer(0, lo=0, hi=2**31 - 1),
        "controller": table(),
        "plant": table(),
        "fdd": table(),
        "faults": tables(),
        "disturbances": tables(),
        "noise": table(),
        "wind": table(),
        "arm_recovery": table(),
        "ftc": table(),
        "mission": table(default=REQUIRED),
        "tuning": table(),
    },
    "controller": {
        "name": CONTROLLER_KEY,
        "structure": text("six_dof", choices=STRUCTURES),
        "period": number(0.002, lo=1e-4, hi=0.1, unit="s"),
        "preset": text(""),
        "firmware": text(DEFAULT_FIRMWARE, choices=tuple(FIRMWARE_RELEASES)),  # motor saturation
        "gains": table(),  # keys: the controller's fields (controllers.controller_spec)
    },
    "controller.gains": {},  # filled per controller: vector(n=6) of each field
    "plant": {
        "time_step": number(0.001, lo=1e-5, hi=0.05, also=(0.0,), unit="s"),  # 0 = continuous
        # the body's yaw damping (Vehicle.yaw_drag); default: on with ftc.reduced_attitude
        "body_drag": flag(ABSENT),
    },
    "ftc": {  # aerialftc.systems.reduced_attitude: past the yaw-held limit (issue 28)
        "reduced_attitude": flag(False),  # switch to the relaxed hover on the FDD's estimate
        "landing": text("home", choices=LANDING_MODES),  # after the switch in a coverage mission
        # the held arm's joint angles the switch's thresholds are for (the yaw-held limit
        # moves with the centre of mass; the arm is stowed at the switch); absent: stowed
        "arm_posture": vector(ABSENT, lo=-10.0, hi=10.0, unit="rad", min_len=1, max_len=12),
    },
    "fdd": {
        "mode": text("none", choices=FDD_MODES),
        "delay": number(0.0, lo=0.0, hi=MAX_DURATION, unit="s"),
        "noise": number(0.0, lo=0.0, hi=1.0),
        "model": text(""),
    },
    "faults": {
        "rotor": integer(REQUIRED, lo=1, hi=4),
        "loss": number(ABSENT, lo=0.0, lt=1.0),  # required for kind = "loe"
        "t": number(REQUIRED, lo=0.0, hi=1e9, unit="s"),
        "ramp": number(0.0, lo=0.0, hi=1e9, unit="s"),
        "kind": text("loe", choices=FAULT_KINDS),
        "until": number(ABSENT, lo=0.0, hi=1e9, unit="s"),
        "on": number(0.0, lo=0.0, hi=1e9, unit="s"),
        "off": number(0.0, lo=0.0, hi=1e9, unit="s"),
    },
    "disturbances": {
        "t_start": number(REQUIRED, lo=-1e9, hi=1e9, unit="s"),
        "t_end": number(REQUIRED, lo=-1e9, hi=1e9, unit="s"),
        "force": vector([0.0, 0.0, 0.0], n=3, lo=-1e6, hi=1e6, unit="N"),
        "torque": vector([0.0, 0.0, 0.0], n=3, lo=-1e6, hi=1e6, unit="N·m"),
    },
    "arm_recovery": {  # aerialftc.systems.arm_recovery: off unless a threshold is given
        "threshold": number(ABSENT, gt=0.0, lt=1.0),  # of the FDD's effectiveness estimate
        "move_time": number(1.5, gt=0.0, hi=MAX_DURATION, unit="s"),
    },
    "noise": {
        k: number(0.0, lo=0.0, hi=1e3, unit=u)
        for k, u in (
            ("position", "m"),
            ("angle", "rad"),
            ("velocity", "m/s"),
            ("rate", "rad/s"),
            ("accel", "m/s²"),
            ("angular_accel", "rad/s²"),
        )
    },  # fmt: skip
    "wind": {  # aerialftc.systems.wind.WindSpec: w20 (+ height, direction) or mean/sigma/scale
        "mean": vector(ABSENT, n=3, lo=-100.0, hi=100.0, unit="m/s"),
        "sigma": vector(ABSENT, n=3, lo=0.0, hi=50.0, unit="m/s"),
        "scale": vector(ABSENT, n=3, gt=0.0, hi=1e5, unit="m"),
        "airspeed": number(0.0, lo=0.0, hi=200.0, unit="m/s"),  # 0 = the mean wind speed
        "drag_area": vector(ABSENT, n=3, lo=0.0, hi=100.0, unit="m²"),
        "density": number(AIR_DENSITY, gt=0.0, hi=10.0, unit="kg/m³"),
        "seed": integer(ABSENT, lo=0, hi=2**31 - 1),
        "w20": number(ABSENT, lo=0.0, hi=100.0, unit="m/s"),
        "height": number(ABSENT, gt=0.0, hi=1e4, unit="m"),
        "direction": number(ABSENT, lo=-100.0, hi=100.0, unit="rad"),
    },
    "mission": {  # waypoint missions; type = "coverage" uses "mission.coverage"
        "type": text("waypoints", choices=("waypoints", "coverage")),
        "waypoints": rows(REQUIRED, width=5, lo=-1e6, hi=1e6, min_len=2),
        "arm_target": vector(ABSENT, lo=-10.0, hi=10.0, unit="rad", min_len=1, max_len=12),
        "arm_cycles": rows(ABSENT, width=2, lo=0.0, hi=1e6, unit="s", max_len=10_000),
        "attitude": rows(ABSENT, width=5, lo=-1e6, hi=1e6, min_len=2),
        "ee_target": vector(ABSENT, n=3, lo=-100.0, hi=100.0, unit="m"),
    },
    "mission.coverage": {  # aerialftc.diagrams.missions.coverage_mission
        "type": text("coverage", choices=("coverage",)),
        "field": text("hexagon", choices=("hexagon", "rectangle", "polygon")),  # polygon: vertices
        "vertices": rows(
            ABSENT, width=2, lo=-MAX_FIELD, hi=MAX_FIELD, unit="m", min_len=3, max_len=1000
        ),  # fmt: skip
        "circumradius": number(12.0, gt=0.0, hi=MAX_FIELD, unit="m"),
        "width": number(30.0, gt=0.0, hi=MAX_FIELD, unit="m"),
        "height": number(20.0, gt=0.0, hi=MAX_FIELD, unit="m"),
        "rotation": number(0.0, lo=-100.0, hi=100.0, unit="rad"),
        "center": vector([0.0, 0.0], n=2, lo=-MAX_FIELD, hi=MAX_FIELD, unit="m"),
        "pattern": text("back-and-forth", choices=("back-and-forth", "spiral")),
        "altitude": number(3.0, gt=0.0, hi=1000.0, unit="m"),
        "swath": number(4.0, gt=0.0, hi=MAX_FIELD, unit="m"),
        "speed": number(1.5, gt=0.0, hi=50.0, unit="m/s"),
        "yaw_rate": number(0.8, gt=0.0, hi=20.0, unit="rad/s"),
        "max_accel": number(1.0, gt=0.0, hi=100.0, unit="m/s²"),  # coverage.plan.segment_duration
        "max_yaw_accel": number(1.0, gt=0.0, hi=100.0, unit="rad/s²"),
        "samples": rows([], width=2, lo=-MAX_FIELD, hi=MAX_FIELD, unit="m", max_len=1000),
        "hover_time": number(5.6, gt=0.0, hi=MAX_DURATION, unit="s"),
        "arm_cycle_time": number(ABSENT, gt=0.0, hi=MAX_DURATION, unit="s"),
        "ee_target": vector([0.16, 0.0, 0.0], n=3, lo=-100.0, hi=100.0, unit="m"),
        "sample_tolerance": number(0.02, gt=0.0, hi=100.0, unit="m"),
    },
    "tuning": {  # read by aerialftc.tuning.problem (its TUNING_KEYS)
        "objectives": texts(ABSENT, min_len=1),
        "dofs": texts(ABSENT, choices=DOF_NAMES, min_len=1, max_len=len(DOF_NAMES)),
        "algorithm": text(ABSENT),
        "pop": integer(ABSENT, lo=1, hi=100_000),
        "gens": integer(ABSENT, lo=1, hi=1_000_000),
        "seed": integer(ABSENT, lo=0, hi=2**31 - 1),
        "initial_spread": number(ABSENT, lo=1.0, hi=1e6),
        "seeds": integer(ABSENT, lo=1, hi=1000),
    },
}
GAIN_KEY = vector(n=len(DOF_NAMES), lo=-1e9, hi=1e9, doc="per DoF: X, Y, Z, roll, pitch, yaw")
GAIN_KEY_4DOF = vector(
    n=len(FOUR_DOF_NAMES),
    lo=-1e9,
    hi=1e9,
    doc="per DoF: X, Y, Z, yaw (structure 'crazyflie': roll and pitch are the Mellinger's)",
)
