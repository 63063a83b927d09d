"""Scenarios: TOML files naming the vehicle, mission, controller and gains, faults, FDD, duration.

A scenario is loaded into a frozen :class:`Scenario` and validated on load; every error is a
``ScenarioError`` (a ValueError) with one line naming the file, the table, the key, the bad value
and what is allowed. Every table is checked against :data:`SCHEMA` (aerialftc.schema: types,
ranges, units, defaults, choices; unknown keys refused with a "did you mean") before anything is
built, and sizes are bounded (:data:`MAX_DURATION`, :data:`MAX_STEPS`, the field limits).

Adding a key is one line in :data:`SCHEMA`, in its table, e.g. in ``"plant"``::

    "gust": number(0.0, lo=0.0, hi=30.0, unit="m/s"),

then read the checked value in :func:`scenario_from_mapping` (``plant["gust"]``: present, of
its type and in range; the default when the file leaves it out) and write it in
:meth:`Scenario.to_toml`. A new table is a new entry of :data:`SCHEMA` plus one ``table()`` line
in its top level (``""``). Shipped scenarios live in
``aerialftc/scenarios/*.toml``; :func:`load_scenario` accepts a shipped name or a path.

Layout (all sections but ``mission`` optional)::

    name = "sample-mission"
    vehicle = "LARGE_AM"
    duration = 40.0            # s
    seed = 0
    [controller]
    name = "ISMC_h"
    structure = "six_dof"      # or "crazyflie": the firmware structure of Ch 7 (Figs 7.2, 7.3):
                               # SMC on X, Y, Z, yaw + Mellinger roll/pitch, commands → PWM
                               # (7.1) → speed (2.86); gain lists then have 4 entries
                               # (X, Y, Z, yaw) and faults scale a rotor's desired PWM
    period = 0.002             # s
    firmware = "2022.09"       # crazyflie structure: the firmware release (or "2026.08")
    preset = ""                # optional thesis gain set (controllers.PRESETS), e.g.
                               # "table4.1/CSMC_1": the base instead of the defaults, taken as
                               # printed (outside the tuning bounds where the thesis is)
    [controller.gains]         # per-DoF lists (X, Y, Z, roll, pitch, yaw); missing → defaults
    k1 = [...]
    [plant]
    time_step = 0.001          # s; 0 = continuous
    [fdd]
    mode = "none"              # none | perfect
    delay = 0.0                # s, perfect FDD detection delay
    noise = 0.0                # std of the perfect FDD's estimation noise
    [[faults]]
    rotor = 3
    loss = 0.1
    t = 14.0
    ramp = 0.0                 # s, 0 = abrupt
    kind = "loe"               # loe | total | float | lock | hardover (systems.faults)
    until = 20.0               # s, optional end (default: permanent)
    on = 0.5                   # s, optional: intermittent, on for `on` s of every on + off
    off = 1.0                  # s
    [[disturbances]]           # constant body-frame wrench windows (eq 2.18 F_D, τ_D)
    t_start = 6.0
    t_end = 12.0
    force = [0.0, 0.0, 0.0]    # N
    torque = [0.0, 1e-4, 0.0]  # N·m
    [wind]                     # mean wind + Dryden turbulence through body drag (systems.wind)
    w20 = 5.0                  # m/s at 20 ft: MIL-F-8785C low altitude (also height, direction)
                               # or mean = [..] (m/s, world), sigma = [..] (m/s), scale = [..] (m)
                               # also airspeed (m/s), drag_area = [..] (m², C_d A), density, seed
    [arm_recovery]             # the arm as a recovery actuator (systems.arm_recovery)
    threshold = 0.8            # move the arm when the FDD's estimate of a rotor drops below
                               # (default: off; needs fdd perfect or nn and an arm)
    move_time = 1.5            # s, the min-snap move to the recovery posture (and, under
                               # [ftc] reduced_attitude, back to stowed at the switch)
    [noise]                    # uniform bounded sensor noise on the state the controller sees
    position = 0.0             # m; also angle (rad), velocity (m/s), rate (rad/s),
                               # accel (m/s²), angular_accel (rad/s²)
    [ftc]                      # past the yaw-held limit (systems.reduced_attitude, issue 28)
    reduced_attitude = false   # switch to the relaxed hover on the FDD's estimate
    landing = "home"           # after the switch, a coverage mission lands: home | in_place
    arm_posture = [q1, q2]     # rad, the held arm posture the switch's thresholds are for;
                               # the arm is stowed at the switch (default: stowed throughout)
    [mission]
    waypoints = [[t, X, Y, Z, yaw], ...]      # rest-to-rest min-snap segments between them
    arm_target = [q1, q2]                     # rad, joint angles at full extension
    arm_cycles = [[t_start, duration], ...]   # extend-and-retract cycles
    attitude = [[t, Z, roll, pitch, yaw], ...] # altitude-and-attitude control (X, Y free)
    [tuning]                   # read by aerialftc.tuning (see tuning.problem.TUNING_KEYS)
    objectives = ["IAE", "ISCI", "IFAP"]      # per DoF; suffix _n / _f: before / after a fault
    algorithm = "mopso"                       # also pop, gens, seed, initial_spread, dofs
    seeds = 1                  # > 1: each gain set flies with noise seeds seed … seed+seeds−1
                               # and its objectives are their mean (needs [noise] or fdd.noise)
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from aerialftc.controllers import (
    CONTROLLER_NAMES,
    controller_spec,
    field_bounds,
    gains_from_mapping,
)
from aerialftc.controllers.user import declared_gains, is_user_controller, user_gains
from aerialftc.frames import DOF_NAMES
from aerialftc.scenario_schema import (  # noqa: F401 - re-exported
    BASELINE_NAMES,
    FDD_MODES,
    FOUR_DOF_NAMES,
    GAIN_KEY,
    GAIN_KEY_4DOF,
    MAX_DURATION,
    MAX_FIELD,
    MAX_STEPS,
    MIN_ARM_CYCLE,
    SCHEMA,
    STRUCTURES,
)
from aerialftc.schema import (
    SchemaError,
    check_table,
    check_tables,
    check_value,
    number,
    short,
)
from aerialftc.systems.arm_recovery import ArmRecoverySpec
from aerialftc.systems.crazyflie import DEFAULT_FIRMWARE
from aerialftc.systems.disturbances import DisturbanceWindow, NoiseBounds
from aerialftc.systems.faults import RotorFault
from aerialftc.systems.wind import WindSpec, wind_as_mapping, wind_from_mapping
from aerialftc.vehicles import Vehicle, vehicle_by_name


class ScenarioError(SchemaError):
    """A scenario that cannot be flown; the message is one line naming the field."""


@dataclass(frozen=True)
class ArmCycle:
    t_start: float  # s
    duration: float  # s, extend + hold + retract


@dataclass(frozen=True)
class Mission:
    waypoints: np.ndarray  # (n, 5): t, X, Y, Z, ψ
    arm_target: tuple[float, ...] = ()
    arm_cycles: tuple[ArmCycle, ...] = ()
    # (m, 5): t, Z, φ, θ, ψ — altitude-and-attitude control (Ch 2.6.3, 3.4.5, 4.5): when given,
    # the controller takes φ_d, θ_d from here instead of the X-Y cascade
    attitude: np.ndarray | None = None
    # end-effector target in the arm base frame O_0 (m): arm cycles run CLIK in task space
    ee_target: tuple[float, ...] = ()
    # farm-coverage missions (aerialftc.diagrams.missions): the plan, the stops, the table
    coverage: object = None
    table: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Scenario:
    name: str
    vehicle: Vehicle
    mission: Mission
    duration: float
    controller: str = "ISMC_h"
    structure: str = "six_dof"  # or "crazyflie" (STRUCTURES)
    firmware: str = DEFAULT_FIRMWARE  # the crazyflie structure's release (FIRMWARE_RELEASES)
    gains: dict = field(default_factory=dict)
    gains_preset: str = ""  # key of controllers.PRESETS used as the base of the gains
    control_period: float = 0.002
    time_step: float = 0.001
    fdd: str = "none"
    fdd_delay: float = 0.0
    fdd_noise: float = 0.0
    fdd_model: str = ""  # path of a neural FDD model (.npz); "" = the shipped one
    faults: tuple[RotorFault, ...] = ()
    disturbances: tuple[DisturbanceWindow, ...] = ()
    noise: NoiseBounds = NoiseBounds()
    wind: WindSpec = WindSpec()
    arm_recovery: ArmRecoverySpec = ArmRecoverySpec()  # off unless a threshold is given
    # issue 28: the switch to the reduced-attitude controller (systems.reduced_attitude), the
    # plant's yaw damping (Vehicle.yaw_drag; not in the thesis's model) and where a coverage
    # mission lands after the switch ("home" or "in_place")
    reduced_attitude: bool = False
    body_drag: bool = False
    landing: str = "home"
    # the held arm posture (joint angles, rad) the switch's thresholds are for ([ftc]
    # arm_posture; () = the stowed arm): a held posture moves the yaw-held limit
    # (feasibility_limit with arm_q); at the switch the arm is stowed ([arm_recovery] move_time)
    ftc_arm_posture: tuple[float, ...] = ()
    seed: int = 0
    source: str = ""
    # raw [tuning] table (objectives, algorithm settings), read by aerialftc.tuning
    tuning: dict = field(default_factory=dict)

    def replace(self, **changes) -> Scenario:
        """A copy with some fields changed, validated again."""
        new = dataclasses.replace(self, **changes)
        validate(new)
        return new

    def to_toml(self) -> str:
        """The resolved scenario as TOML text (written beside every run)."""
        lines = [
            f"name = {_toml_value(self.name)}",
            f"vehicle = {_toml_value(self.vehicle.name)}",
            f"duration = {self.duration!r}",
            f"seed = {self.seed}",
            "",
            "[controller]",
            f"name = {_toml_value(self.controller)}",
            f"structure = {_toml_value(self.structure)}",
            f"period = {self.control_period!r}",
            *([f"preset = {_toml_value(self.gains_preset)}"] if self.gains_preset else []),
            *(
                [f"firmware = {_toml_value(self.firmware)}"]
                if self.firmware != DEFAULT_FIRMWARE
                else []
            ),  # fmt: skip
        ]
        if self.gains:
            lines.append("[controller.gains]")
            for key, value in self.gains.items():
                lines.append(f"{key} = {_toml_list(value)}")
        lines += [
            "",
            "[plant]",
            f"time_step = {self.time_step!r}",
            *(["body_drag = true"] if self.body_drag else []),
            "",
            "[fdd]",
            f"mode = {_toml_value(self.fdd)}",
            f"delay = {self.fdd_delay!r}",
            f"noise = {self.fdd_noise!r}",
            *([f"model = {_toml_value(self.fdd_model)}"] if self.fdd_model else []),
        ]
        for fault in self.faults:
            lines += ["", "[[faults]]"] + [f"{k} = {v!r}" for k, v in fault.as_dict().items()]
        for d in self.disturbances:
            lines += [
                "",
                "[[disturbances]]",
                f"t_start = {d.t_start!r}",
                f"t_end = {d.t_end!r}",
                f"force = {_toml_list(d.force)}",
                f"torque = {_toml_list(d.torque)}",
            ]
        if self.wind.active:
            lines += ["", "[wind]"] + [
                f"{k} = {_toml_list(v)}" if isinstance(v, list | float) else f"{k} = {v!r}"
                for k, v in wind_as_mapping(self.wind).items()
            ]
        if self.arm_recovery.active:
            lines += ["", "[arm_recovery]"] + [
                f"{k} = {v!r}" for k, v in self.arm_recovery.as_dict().items()
            ]
        if self.reduced_attitude or self.landing != "home" or self.ftc_arm_posture:
            lines += ["", "[ftc]", f"reduced_attitude = {str(self.reduced_attitude).lower()}",
                      f"landing = {_toml_value(self.landing)}"]  # fmt: skip
            if self.ftc_arm_posture:
                lines.append(f"arm_posture = {_toml_list(list(self.ftc_arm_posture))}")
        if self.noise.active:
            lines += ["", "[noise]"] + [f"{k} = {v!r}" for k, v in self.noise.__dict__.items()]
        lines += ["", "[mission]"]
        if self.mission.coverage is not None:  # the planner re-derives the waypoints
            lines += [f"{k} = {_toml_value(v)}" for k, v in self.mission.table.items()]
        else:
            lines.append("waypoints = [")
            lines += [f"  {_toml_list(row)}," for row in self.mission.waypoints]
            lines.append("]")
            if self.mission.ee_target:
                lines.append(f"ee_target = {_toml_list(self.mission.ee_target)}")
            if self.mission.arm_target:
                lines.append(f"arm_target = {_toml_list(self.mission.arm_target)}")
            if self.mission.arm_cycles:
                cycles = [[c.t_start, c.duration] for c in self.mission.arm_cycles]
                lines.append(f"arm_cycles = {_toml_list(cycles)}")
        if self.mission.attitude is not None:
            lines.append("attitude = [")
            lines += [f"  {_toml_list(row)}," for row in self.mission.attitude]
            lines.append("]")
        if self.tuning:  # strings, integers, floats and lists of them (SCHEMA["tuning"])
            lines += ["", "[tuning]"] + [f"{k} = {_toml_value(v)}" for k, v in self.tuning.items()]
        return "\n".join(lines) + "\n"


def _toml_string(text: str) -> str:
    """A TOML basic string that loads back as ``text`` (control characters escaped; a lone
    surrogate, from an undecodable file name, becomes U+FFFD)."""
    out = []
    for ch in text:
        code = ord(ch)
        if ch in '"\\':
            out.append("\\" + ch)
        elif code < 0x20 or code == 0x7F:
            out.append(f"\\u{code:04x}")
        elif 0xD800 <= code <= 0xDFFF:
            out.append("\\ufffd")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_value(value) -> str:
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, list | tuple) and any(isinstance(v, str) for v in value):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return _toml_list(value)


def _toml_list(value) -> str:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        return repr(float(arr))
    return "[" + ", ".join(_toml_list(v) for v in arr) + "]"


def shipped_scenarios() -> list[str]:
    """Names of the scenarios shipped with the package."""
    folder = resources.files("aerialftc.scenarios")
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load and validate a shipped scenario by name, or a TOML file by path."""
    text, source = _read(name_or_path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{source}: malformed TOML: {str(err).splitlines()[0]}") from None
    except RecursionError:
        raise ScenarioError(f"{source}: malformed TOML: nested too deeply") from None
    return scenario_from_mapping(data, source=source)


MAX_FILE_BYTES = 10_000_000  # a scenario file larger than this is refused


def _read(name_or_path) -> tuple[str, str]:
    try:
        path = Path(name_or_path)
        if path.suffix == ".toml" or path.exists():
            if not path.is_file():
                raise ScenarioError(f"scenario file {str(path)!r} does not exist")
            if path.stat().st_size > MAX_FILE_BYTES:
                raise ScenarioError(f"{path}: larger than {MAX_FILE_BYTES} bytes")
            return path.read_text(encoding="utf-8"), str(path)
    except (OSError, UnicodeDecodeError) as err:
        reason = err.reason if isinstance(err, UnicodeDecodeError) else err.strerror or err
        raise ScenarioError(f"scenario file {str(name_or_path)!r}: cannot read: {reason}") from None
    except ValueError as err:  # e.g. a NUL byte in the name
        raise ScenarioError(f"scenario {str(name_or_path)!r}: {err}") from None
    folder = resources.files("aerialftc.scenarios")
    candidate = folder / f"{name_or_path}.toml"
    if not candidate.is_file():
        raise ScenarioError(
            f"unknown scenario {str(name_or_path)!r}; shipped: {', '.join(shipped_scenarios())}"
        )
    return candidate.read_text(), f"{name_or_path}"


def _table(data: dict, name: str, source: str, schema_name: str | None = None) -> dict:
    return check_table(data.get(name, {}), SCHEMA[schema_name or name], f"{source}: [{name}]")


def _gains(ctrl: dict, source: str) -> dict:
    """[controller.gains] checked against the controller's gain fields."""
    gains = ctrl.get("gains", {})
    where = f"{source}: [controller.gains]"
    name = ctrl["name"]
    if is_user_controller(name):  # the gains its factory declares (controllers.user)
        return check_table(gains, {k: number() for k in _declared(name)}, where)
    if name in BASELINE_NAMES:
        if gains:
            raise ScenarioError(
                f"{where} given for {name}, which takes no gains (its firmware gains are fixed; "
                f"the thesis controllers {', '.join(CONTROLLER_NAMES)} take [controller.gains])"
            )
        return {}
    fields = controller_spec(name).fields
    if ctrl.get("structure") == "crazyflie":  # the SMC controls X, Y, Z, ψ only (Ch 7.1)
        for key, value in gains.items():
            if key in fields and isinstance(value, list) and len(value) == len(DOF_NAMES):
                raise ScenarioError(
                    f"{where} {key} has 6 entries: the crazyflie structure's SMC controls "
                    f"{', '.join(FOUR_DOF_NAMES)} only (roll and pitch are the firmware's "
                    f"Mellinger); give 4"
                )
        return check_table(gains, {f: GAIN_KEY_4DOF for f in fields}, where)
    return check_table(gains, {f: GAIN_KEY for f in fields}, where)


def _check_limits(s) -> None:
    """Cross-key bounds: the number of steps a flight may take."""
    for what, step in (("controller.period", s.control_period), ("plant.time_step", s.time_step)):
        if step > 0 and s.duration / step > MAX_STEPS:
            raise ScenarioError(
                f"{s.source or s.name}: duration {s.duration:g} s / {what} {step:g} s = "
                f"{s.duration / step:.3g} steps; allowed: at most {MAX_STEPS:g} steps"
            )


def scenario_from_mapping(data: dict, *, source: str = "<mapping>") -> Scenario:
    """Build a Scenario from a parsed TOML mapping; ScenarioError on anything wrong.

    Every table is checked against :data:`SCHEMA` first (types, ranges, unknown keys), so that
    nothing is built from a value of the wrong kind.
    """
    try:
        top = check_table(data, SCHEMA[""], f"{source}:")
        ctrl = _table(data, "controller", source)
        plant = _table(data, "plant", source)
        fdd = _table(data, "fdd", source)
        noise_table = _table(data, "noise", source)
        wind_table = _table(data, "wind", source)
        recovery = _table(data, "arm_recovery", source)
        given = data.get("arm_recovery", {})
        if "threshold" not in given and given:  # a move time alone would change nothing
            raise ScenarioError(f"{source}: [arm_recovery] {', '.join(sorted(given))} given "
                                "without threshold (the recovery is off without one)")  # fmt: skip
        tuning = _table(data, "tuning", source)
        ftc = _table(data, "ftc", source)
        faults = check_tables(data.get("faults", []), SCHEMA["faults"], f"{source}: [[faults]]")
        windows = check_tables(
            data.get("disturbances", []), SCHEMA["disturbances"], f"{source}: [[disturbances]]"
        )
        mission_raw = data["mission"]
        kind = mission_raw.get("type", "waypoints")
        if kind == "coverage":
            mission_table = _table(data, "mission", source, "mission.coverage")
        else:
            mission_table = _table(data, "mission", source)
        gains = _gains(ctrl, source)
        try:
            vehicle = vehicle_by_name(top["vehicle"])
        except ValueError as err:
            raise ScenarioError(f"{source}: vehicle: {err}") from None
        mission = _mission(mission_table, vehicle, source)
        if "duration" not in top:  # the mission's last waypoint
            top["duration"] = check_value(
                SCHEMA[""]["duration"],
                float(mission.waypoints[-1, 0]),
                f"{source}: duration (not given: the mission's last waypoint time)",
            )
        scenario = Scenario(
            name=top.get("name", Path(source).stem),
            vehicle=vehicle,
            mission=mission,
            duration=top["duration"],
            controller=ctrl["name"],
            structure=ctrl["structure"],
            gains=gains,
            gains_preset=ctrl["preset"],
            firmware=ctrl["firmware"],
            control_period=ctrl["period"],
            time_step=plant["time_step"],
            fdd=fdd["mode"],
            fdd_delay=fdd["delay"],
            fdd_noise=fdd["noise"],
            fdd_model=fdd["model"],
            tuning=tuning,
            faults=tuple(_fault(f, i, source) for i, f in enumerate(faults)),
            disturbances=tuple(
                DisturbanceWindow(
                    t_start=d["t_start"],
                    t_end=d["t_end"],
                    force=tuple(d["force"]),
                    torque=tuple(d["torque"]),
                )  # fmt: skip
                for d in windows
            ),
            noise=NoiseBounds(**noise_table),
            wind=wind_from_mapping(wind_table),
            arm_recovery=ArmRecoverySpec(recovery.get("threshold"), recovery["move_time"]),
            reduced_attitude=ftc["reduced_attitude"],
            body_drag=plant.get("body_drag", ftc["reduced_attitude"]),
            landing=ftc["landing"],
            ftc_arm_posture=tuple(float(q) for q in ftc.get("arm_posture", ())),
            seed=top["seed"],
            source=source,
        )
    except ScenarioError:
        raise
    except SchemaError as err:
        raise ScenarioError(str(err)) from None
    except (ValueError, TypeError) as err:
        raise ScenarioError(f"{source}: {(str(err).splitlines() or [repr(err)])[0]}") from None
    validate(scenario)
    return scenario


def _fault(table: dict, i: int, source: str) -> RotorFault:
    if table["kind"] == "loe" and "loss" not in table:
        raise ScenarioError(f"{source}: [[faults]] {i}: loss is required for kind 'loe'; "
                            "allowed: a finite number in [0, 1)")  # fmt: skip
    if table["kind"] != "loe" and table.get("loss"):
        raise ScenarioError(f"{source}: [[faults]] {i}: loss is for kind 'loe' only, not "
                            f"{table['kind']!r}")  # fmt: skip
    try:
        return RotorFault(**table)
    except ValueError as err:
        raise ScenarioError(f"{source}: [[faults]] {i}: {err}") from None


def _mission(table: dict, vehicle: Vehicle, source: str) -> Mission:
    where = f"{source}: [mission]"
    if table["type"] == "coverage":
        from aerialftc.diagrams.missions import coverage_mission

        try:
            wp, cycles, spec = coverage_mission(table, vehicle)
        except ValueError as err:
            raise ScenarioError(f"{where} {str(err).splitlines()[0]}") from None
        return Mission(
            waypoints=wp,
            arm_cycles=tuple(ArmCycle(t, d) for t, d in cycles),
            ee_target=spec.ee_target if cycles else (),
            coverage=spec,
            table=dict(table),
        )
    wp = np.asarray(table["waypoints"], dtype=float)
    if np.any(np.diff(wp[:, 0]) <= 0):
        raise ScenarioError(f"{where} waypoints: times (column 0) must be strictly increasing")
    target = tuple(table.get("arm_target", ()))
    ee_target = tuple(table.get("ee_target", ()))
    cycles = tuple(ArmCycle(c[0], c[1]) for c in table.get("arm_cycles", ()))
    if (cycles or target or ee_target) and vehicle.arm is None:
        given = "arm_cycles" if cycles else ("arm_target" if target else "ee_target")
        raise ScenarioError(f"{where} {given} given but {vehicle.name} has no arm")
    for i, c in enumerate(cycles):
        if not c.duration >= MIN_ARM_CYCLE:
            raise ScenarioError(
                f"{where} arm_cycles[{i}] duration = {c.duration!r}; allowed: >= {MIN_ARM_CYCLE} s"
            )
    if ee_target:
        from aerialftc.systems.arm_motion import check_reachable

        try:
            check_reachable(vehicle.arm, ee_target)
        except ValueError as err:
            raise ScenarioError(f"{where} ee_target: {str(err).splitlines()[0]}") from None
    elif vehicle.arm is not None and cycles:
        _check_joint_angles(vehicle.arm, target, f"{where} arm_target", ", needed with arm_cycles")
    attitude = None
    if "attitude" in table:
        attitude = np.asarray(table["attitude"], dtype=float)
        if np.any(np.diff(attitude[:, 0]) <= 0):
            raise ScenarioError(f"{where} attitude: times (column 0) must be strictly increasing")
    return Mission(
        waypoints=wp, arm_target=target, arm_cycles=cycles, attitude=attitude, ee_target=ee_target
    )


# Scenario field → (table, key) of SCHEMA: validate() checks a built (or replaced) scenario
# with the same keys that checked the file
FIELD_KEYS = {
    "duration": ("", "duration"),
    "seed": ("", "seed"),
    "controller": ("controller", "name"),
    "structure": ("controller", "structure"),
    "control_period": ("controller", "period"),
    "time_step": ("plant", "time_step"),
    "fdd": ("fdd", "mode"),
    "fdd_delay": ("fdd", "delay"),
    "fdd_noise": ("fdd", "noise"),
}


def check_field(field_name: str, value, where: str = ""):
    """``value`` for the Scenario field ``field_name`` checked against its SCHEMA key.

    ``where`` names the value in the error (e.g. ``"--duration"``); by default the table and key.
    """
    tbl, key = FIELD_KEYS[field_name]
    try:
        return check_value(SCHEMA[tbl][key], value, where or (f"[{tbl}] {key}" if tbl else key))
    except SchemaError as err:
        raise ScenarioError(str(err)) from None


def _check_joint_angles(arm, q, label: str, note: str = "") -> None:
    """ScenarioError naming ``label`` unless ``q`` holds one angle per joint, each within its
    limits (a NaN is outside them)."""
    if len(q) != arm.n_dof:
        raise ScenarioError(f"{label} = {short(list(q))}; allowed: {arm.n_dof} joint angles "
                            f"(rad){note}")  # fmt: skip
    for i, qi in enumerate(q):
        if not (arm.joint_lower[i] <= qi <= arm.joint_upper[i]):
            raise ScenarioError(f"{label}[{i}] = {qi!r} is outside the joint limits; allowed: "
                                f"[{arm.joint_lower[i]}, {arm.joint_upper[i]}] rad")  # fmt: skip


def validate(s: Scenario) -> None:
    """Raise ScenarioError naming the first field of ``s`` that cannot be flown."""
    prefix = f"{s.source}: " if s.source else ""
    for name in FIELD_KEYS:
        tbl, key = FIELD_KEYS[name]
        check_field(name, getattr(s, name), f"{prefix}[{tbl}] {key}" if tbl else prefix + key)
    _check_limits(s)
    if s.controller in BASELINE_NAMES and s.gains:
        raise ScenarioError(f"{prefix}[controller.gains] given, but {s.controller} takes none")
    if s.arm_recovery.active:
        if s.vehicle.arm is None:
            raise ScenarioError(f"{prefix}[arm_recovery] threshold given, but {s.vehicle.name} "
                                "has no arm")  # fmt: skip
        if s.fdd == "none":
            raise ScenarioError(f"{prefix}[arm_recovery] threshold needs an FDD to trigger it: "
                                "fdd.mode perfect or nn, not 'none'")  # fmt: skip
    if s.reduced_attitude:
        if s.fdd == "none":
            raise ScenarioError(f"{prefix}[ftc] reduced_attitude needs an FDD to trigger the "
                                "switch: fdd.mode perfect or nn, not 'none'")  # fmt: skip
        if s.structure != "six_dof":
            raise ScenarioError(f"{prefix}[ftc] reduced_attitude flies the six-DoF structure, "
                                f"not {s.structure!r}")  # fmt: skip
        if not s.body_drag:
            raise ScenarioError(f"{prefix}[ftc] reduced_attitude needs [plant] body_drag = true "
                                "(the relaxed hover's spin is set by the yaw damping)")  # fmt: skip
        if not s.vehicle.yaw_drag > 0:
            raise ScenarioError(f"{prefix}[ftc] reduced_attitude: {s.vehicle.name} has no "
                                "yaw_drag")  # fmt: skip
    if s.ftc_arm_posture:
        arm = s.vehicle.arm
        if arm is None:
            raise ScenarioError(f"{prefix}[ftc] arm_posture given, but {s.vehicle.name} has no "
                                "arm")  # fmt: skip
        if not s.reduced_attitude:
            raise ScenarioError(f"{prefix}[ftc] arm_posture is the reduced-attitude switch's: "
                                "it needs reduced_attitude = true")  # fmt: skip
        if s.arm_recovery.active:
            raise ScenarioError(f"{prefix}[ftc] arm_posture (a held posture, stowed at the "
                                "switch) and [arm_recovery] (a move on the FDD's report) both "
                                "given: give one")  # fmt: skip
        _check_joint_angles(arm, s.ftc_arm_posture, f"{prefix}[ftc] arm_posture")
    if s.landing not in ("home", "in_place"):
        raise ScenarioError(f"{prefix}[ftc] landing must be 'home' or 'in_place', not "
                            f"{s.landing!r}")  # fmt: skip
    if s.structure == "crazyflie":
        if len(s.vehicle.pwm_map.coeffs) != 3:
            raise ScenarioError(
                f"{prefix}[controller] structure 'crazyflie' needs a Crazyflie vehicle (the PWM "
                f"map 2.86), not {s.vehicle.name}"
            )
        user = is_user_controller(s.controller)  # the six-DoF ports only
        if s.controller == "PID" or user or s.mission.attitude is not None:
            raise ScenarioError(
                f"{prefix}[controller] structure 'crazyflie' flies an SMC or Mellinger on a "
                "position mission (no PID, no user controller, no mission.attitude)"
            )
        from aerialftc.systems.faults import STATE_KINDS

        for f in s.faults:
            if f.kind in STATE_KINDS:
                raise ScenarioError(
                    f"{prefix}[[faults]] kind {f.kind!r}: the crazyflie structure's faults scale "
                    f"a rotor's desired PWM (kinds loe, total)"
                )
    elif s.firmware != DEFAULT_FIRMWARE:  # the release sets the power distribution's rule
        raise ScenarioError(f"{prefix}[controller] firmware {s.firmware!r} is read by structure "
                            f"'crazyflie' only, not {s.structure!r}")  # fmt: skip
    if s.controller in CONTROLLER_NAMES:
        resolve_gains(s)
    elif is_user_controller(s.controller):
        try:
            user_gains(s.controller, s.gains, s.vehicle.name)
        except ValueError as err:
            raise ScenarioError(f"{prefix}{err}") from None


def _declared(name: str) -> dict:
    """The gains a user controller declares; ScenarioError (one line) when it cannot load."""
    try:
        return declared_gains(name)
    except ValueError as err:
        raise ScenarioError(str(err)) from None


def resolve_gains(s: Scenario):
    """The controller's gains dataclass: the scenario's values over the vehicle's defaults.

    Every gain the scenario sets must lie inside the registry's bounds (Tables 5.3, 6.2, 6.3).
    The shipped defaults and presets are the thesis's own numbers and are taken as they are
    (some of them, e.g. k1 = 0 of Tables 4.1 and 7.2, lie outside the tuning bounds). With
    ``controller.preset`` the preset, not the default, supplies the gains the scenario omits.
    """
    try:
        if s.gains_preset:
            from aerialftc.controllers import PRESETS

            if s.gains_preset not in PRESETS:
                raise ScenarioError(
                    f"unknown controller.preset {s.gains_preset!r}; choose one of "
                    f"{', '.join(PRESETS)}"
                )
            base = PRESETS[s.gains_preset]
            if base.controller != s.controller:
                raise ScenarioError(
                    f"controller.preset {s.gains_preset!r} is for {base.controller}, "
                    f"not {s.controller}"
                )
            mapping = {**base.gains.as_dict(), **_six_dof_gains(s, base.gains)}
            gains = gains_from_mapping(s.controller, mapping, s.vehicle.name)
        else:
            base = None
            if s.structure == "crazyflie" and s.gains:
                from aerialftc.controllers import default_gains

                base = default_gains(s.controller, s.vehicle.name)
            gains = gains_from_mapping(s.controller, _six_dof_gains(s, base), s.vehicle.name)
        bounds = field_bounds(s.controller, s.vehicle.name)
        checked = (0, 1, 2, 5) if s.structure == "crazyflie" else range(len(DOF_NAMES))
        for key in s.gains:
            if key not in bounds:
                continue
            lo, hi = bounds[key]
            value = np.asarray(getattr(gains, key), dtype=float)
            for i in checked:
                dof = DOF_NAMES[i]
                if not (lo[i] <= value[i] <= hi[i]):
                    raise ScenarioError(
                        f"{s.controller}: gain {key}_{dof} = {value[i]:g} outside its bounds "
                        f"[{lo[i]:g}, {hi[i]:g}] for {s.vehicle.name}"
                    )
        return gains
    except ScenarioError:
        raise
    except ValueError as err:
        raise ScenarioError(str(err).splitlines()[0]) from None


def _six_dof_gains(s: Scenario, base) -> dict:
    """The scenario's gain lists as six per-DoF values.

    In the crazyflie structure the SMC controls X, Y, Z and ψ only (Ch 7.1: roll and pitch are
    the firmware's Mellinger), so each list has four entries (X, Y, Z, yaw); the roll and pitch
    columns, which the controller does not read, are taken from ``base``.
    """
    if s.structure != "crazyflie":
        return s.gains
    out = {}
    for key, value in s.gains.items():
        if len(value) != len(FOUR_DOF_NAMES):
            raise ScenarioError(
                f"controller.gains.{key} has {len(value)} entries: the crazyflie structure's SMC "
                f"controls {', '.join(FOUR_DOF_NAMES)} only (roll and pitch are the "
                f"Mellinger's); give 4"
            )
        rp = np.asarray(getattr(base, key), dtype=float)[3:5] if base is not None else (0.0, 0.0)
        out[key] = [value[0], value[1], value[2], float(rp[0]), float(rp[1]), value[3]]
    return out
