"""Scenarios: TOML files naming the vehicle, mission, controller and gains, faults, FDD, duration.

A scenario is loaded into a frozen :class:`Scenario` and validated on load; every error is a
``ScenarioError`` (a ValueError) with one line naming the field. Shipped scenarios live in
``aerialftc/scenarios/*.toml``; :func:`load_scenario` accepts a shipped name or a path.

Layout (all sections but ``mission`` optional)::

    name = "sample-mission"
    vehicle = "LARGE_AM"
    duration = 40.0            # s
    seed = 0
    [controller]
    name = "ISMC_h"
    period = 0.002             # s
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
    [[disturbances]]           # constant body-frame wrench windows (eq 2.18 F_D, τ_D)
    t_start = 6.0
    t_end = 12.0
    force = [0.0, 0.0, 0.0]    # N
    torque = [0.0, 1e-4, 0.0]  # N·m
    [noise]                    # uniform bounded sensor noise on the state the controller sees
    position = 0.0             # m; also angle (rad), velocity (m/s), rate (rad/s),
                               # accel (m/s²), angular_accel (rad/s²)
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
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from aerialftc.controllers import CONTROLLER_NAMES, field_bounds, gains_from_mapping
from aerialftc.frames import DOF_NAMES
from aerialftc.systems.disturbances import DisturbanceWindow, NoiseBounds
from aerialftc.systems.rotors import RotorFault
from aerialftc.vehicles import Vehicle, vehicle_by_name

BASELINE_NAMES = ("Mellinger", "PID")
FDD_MODES = ("none", "perfect", "nn")


class ScenarioError(ValueError):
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
            f'name = "{self.name}"',
            f'vehicle = "{self.vehicle.name}"',
            f"duration = {self.duration!r}",
            f"seed = {self.seed}",
            "",
            "[controller]",
            f'name = "{self.controller}"',
            f"period = {self.control_period!r}",
            *([f'preset = "{self.gains_preset}"'] if self.gains_preset else []),
        ]
        if self.gains:
            lines.append("[controller.gains]")
            for key, value in self.gains.items():
                lines.append(f"{key} = {_toml_list(value)}")
        lines += [
            "",
            "[plant]",
            f"time_step = {self.time_step!r}",
            "",
            "[fdd]",
            f'mode = "{self.fdd}"',
            f"delay = {self.fdd_delay!r}",
            f"noise = {self.fdd_noise!r}",
            *([f'model = "{self.fdd_model}"'] if self.fdd_model else []),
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
        if self.tuning:  # strings, integers, floats and lists of them: their JSON is TOML
            import json

            lines += ["", "[tuning]"] + [f"{k} = {json.dumps(v)}" for k, v in self.tuning.items()]
        return "\n".join(lines) + "\n"


def _toml_value(value) -> str:
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, bool):
        return "true" if value else "false"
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
        raise ScenarioError(f"{source}: malformed TOML: {err}") from None
    return scenario_from_mapping(data, source=source)


def _read(name_or_path) -> tuple[str, str]:
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ScenarioError(f"scenario file {str(path)!r} does not exist")
        return path.read_text(), str(path)
    folder = resources.files("aerialftc.scenarios")
    candidate = folder / f"{name_or_path}.toml"
    if not candidate.is_file():
        raise ScenarioError(
            f"unknown scenario {str(name_or_path)!r}; shipped: {', '.join(shipped_scenarios())}"
        )
    return candidate.read_text(), f"{name_or_path}"


def _number(table, key, default=None, *, where):
    value = table.get(key, default)
    if value is None:
        raise ScenarioError(f"{where}.{key} is required")
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ScenarioError(f"{where}.{key} must be a finite number, got {value!r}")
    return float(value)


def scenario_from_mapping(data: dict, *, source: str = "<mapping>") -> Scenario:
    """Build a Scenario from a parsed TOML mapping; ScenarioError on anything wrong."""
    known = {
        "name",
        "vehicle",
        "duration",
        "seed",
        "controller",
        "plant",
        "fdd",
        "faults",
        "mission",
        "description",
        "disturbances",
        "noise",
        "tuning",
    }
    unknown = sorted(set(data) - known)
    if unknown:
        raise ScenarioError(f"{source}: unknown top-level key(s) {', '.join(unknown)}")
    try:
        vehicle = vehicle_by_name(str(data.get("vehicle", "LARGE_AM")))
        ctrl = data.get("controller", {})
        plant = data.get("plant", {})
        fdd = data.get("fdd", {})
        mission = _mission(data.get("mission"), vehicle)
        faults = tuple(
            RotorFault(
                rotor=int(f.get("rotor", 0)),
                loss=_number(f, "loss", where="faults"),
                t=_number(f, "t", where="faults"),
                ramp=_number(f, "ramp", 0.0, where="faults"),
            )
            for f in data.get("faults", [])
        )
        disturbances = tuple(
            DisturbanceWindow(
                t_start=_number(d, "t_start", where="disturbances"),
                t_end=_number(d, "t_end", where="disturbances"),
                force=tuple(float(x) for x in d.get("force", (0.0, 0.0, 0.0))),
                torque=tuple(float(x) for x in d.get("torque", (0.0, 0.0, 0.0))),
            )
            for d in data.get("disturbances", [])
        )
        noise_table = data.get("noise", {})
        unknown_noise = sorted(set(noise_table) - set(NoiseBounds.__dataclass_fields__))
        if unknown_noise:
            raise ScenarioError(f"unknown noise key(s) {', '.join(unknown_noise)}")
        noise = NoiseBounds(**{k: _number(noise_table, k, where="noise") for k in noise_table})
        seed = data.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ScenarioError(f"seed must be a non-negative integer, got {seed!r}")
        scenario = Scenario(
            name=str(data.get("name", Path(source).stem)),
            vehicle=vehicle,
            mission=mission,
            duration=_number(data, "duration", float(mission.waypoints[-1, 0]), where="scenario"),
            controller=str(ctrl.get("name", "ISMC_h")),
            gains={k: list(np.asarray(v, float)) for k, v in ctrl.get("gains", {}).items()},
            gains_preset=str(ctrl.get("preset", "")),
            control_period=_number(ctrl, "period", 0.002, where="controller"),
            time_step=_number(plant, "time_step", 0.001, where="plant"),
            fdd=str(fdd.get("mode", "none")),
            fdd_delay=_number(fdd, "delay", 0.0, where="fdd"),
            fdd_noise=_number(fdd, "noise", 0.0, where="fdd"),
            fdd_model=str(fdd.get("model", "")),
            tuning=dict(data.get("tuning", {})),
            faults=faults,
            disturbances=disturbances,
            noise=noise,
            seed=seed,
            source=source,
        )
    except ScenarioError:
        raise
    except (ValueError, TypeError) as err:
        raise ScenarioError(f"{source}: {err}") from None
    validate(scenario)
    return scenario


def _mission(table, vehicle: Vehicle) -> Mission:
    if not table:
        raise ScenarioError("mission.waypoints is required")
    if table.get("type") == "coverage":
        from aerialftc.diagrams.missions import coverage_mission

        try:
            wp, cycles, spec = coverage_mission(table, vehicle)
        except ValueError as err:
            raise ScenarioError(f"mission: {str(err).splitlines()[0]}") from None
        return Mission(
            waypoints=wp,
            arm_cycles=tuple(ArmCycle(t, d) for t, d in cycles),
            ee_target=spec.ee_target if cycles else (),
            coverage=spec,
            table=dict(table),
        )
    try:
        wp = np.asarray(table.get("waypoints", []), dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError("mission.waypoints must be rows of [t, X, Y, Z, yaw]") from None
    if wp.ndim != 2 or wp.shape[1] != 5 or len(wp) < 2:
        raise ScenarioError("mission.waypoints must be at least two rows of [t, X, Y, Z, yaw]")
    if not np.all(np.isfinite(wp)):
        raise ScenarioError("mission.waypoints must be finite")
    if np.any(np.diff(wp[:, 0]) <= 0):
        raise ScenarioError("mission.waypoints times must be strictly increasing")
    target = tuple(float(q) for q in table.get("arm_target", ()))
    ee_target = tuple(float(x) for x in table.get("ee_target", ()))
    cycles = tuple(ArmCycle(float(c[0]), float(c[1])) for c in table.get("arm_cycles", ()))
    if cycles and vehicle.arm is None:
        raise ScenarioError(f"mission.arm_cycles given but {vehicle.name} has no arm")
    if ee_target:
        from aerialftc.systems.clik import check_reachable

        if vehicle.arm is None:
            raise ScenarioError(f"mission.ee_target given but {vehicle.name} has no arm")
        try:
            check_reachable(vehicle.arm, ee_target)
        except ValueError as err:
            raise ScenarioError(f"mission.ee_target: {str(err).splitlines()[0]}") from None
    elif vehicle.arm is not None and cycles:
        arm = vehicle.arm
        if len(target) != arm.n_dof:
            raise ScenarioError(f"mission.arm_target must have {arm.n_dof} joint angles")
        for i, q in enumerate(target):
            if not (arm.joint_lower[i] <= q <= arm.joint_upper[i]):
                raise ScenarioError(
                    f"mission.arm_target[{i}] = {q} is outside the joint limits "
                    f"[{arm.joint_lower[i]}, {arm.joint_upper[i]}]"
                )
        for c in cycles:
            if not (c.duration > 0 and c.t_start >= 0):
                raise ScenarioError("mission.arm_cycles need t_start >= 0 and duration > 0")
    attitude = None
    if "attitude" in table:
        try:
            attitude = np.asarray(table["attitude"], dtype=float)
        except (TypeError, ValueError):
            raise ScenarioError(
                "mission.attitude must be rows of [t, Z, roll, pitch, yaw]"
            ) from None
        if attitude.ndim != 2 or attitude.shape[1] != 5 or len(attitude) < 2:
            raise ScenarioError(
                "mission.attitude must be at least two rows of [t, Z, roll, pitch, yaw]"
            )
        if not np.all(np.isfinite(attitude)) or np.any(np.diff(attitude[:, 0]) <= 0):
            raise ScenarioError("mission.attitude must be finite with strictly increasing times")
    return Mission(
        waypoints=wp, arm_target=target, arm_cycles=cycles, attitude=attitude, ee_target=ee_target
    )


def validate(s: Scenario) -> None:
    """Raise ScenarioError naming the first field of ``s`` that cannot be flown."""
    if not s.duration > 0:
        raise ScenarioError(f"duration must be positive, got {s.duration!r}")
    if s.controller not in CONTROLLER_NAMES and s.controller not in BASELINE_NAMES:
        raise ScenarioError(
            f"unknown controller {s.controller!r}; choose one of "
            f"{', '.join(CONTROLLER_NAMES + BASELINE_NAMES)}"
        )
    if not s.control_period > 0:
        raise ScenarioError(f"controller.period must be positive, got {s.control_period!r}")
    if not s.time_step >= 0:
        raise ScenarioError(f"plant.time_step must be >= 0, got {s.time_step!r}")
    if s.fdd not in FDD_MODES:
        raise ScenarioError(f"unknown fdd mode {s.fdd!r}; choose one of {', '.join(FDD_MODES)}")
    if s.fdd_delay < 0 or s.fdd_noise < 0:
        raise ScenarioError("fdd.delay and fdd.noise must be >= 0")
    if s.controller in CONTROLLER_NAMES:
        resolve_gains(s)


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
            mapping = {**base.gains.as_dict(), **s.gains}
            gains = gains_from_mapping(s.controller, mapping, s.vehicle.name)
        else:
            gains = gains_from_mapping(s.controller, s.gains, s.vehicle.name)
        bounds = field_bounds(s.controller, s.vehicle.name)
        for key in s.gains:
            if key not in bounds:
                continue
            lo, hi = bounds[key]
            value = np.asarray(getattr(gains, key), dtype=float)
            for i, dof in enumerate(DOF_NAMES):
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
