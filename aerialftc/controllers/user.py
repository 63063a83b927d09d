"""User controllers: a controller of your own, named ``"package.module:factory"``.

A scenario's ``[controller] name`` (or ``--controller``) may name a callable outside the package
instead of a shipped controller. The callable is a *factory*::

    factory(vehicle, period, gains) -> pydrake.systems.framework.LeafSystem

``vehicle`` is the scenario's :class:`aerialftc.vehicles.Vehicle`, ``period`` its control period
(s) and ``gains`` a ``dict`` of the gains the factory declares (:func:`tunable`), the scenario's
``[controller.gains]`` over the declared defaults. The system has these vector ports:

* input ``state`` (21): thesis coordinates (:mod:`aerialftc.frames`): X, Y, Z, φ, θ, ψ, their
  rates and accelerations, the body rates p, q, r;
* input ``reference`` (12): X, Y, Z, ψ desired, their rates, their accelerations;
* input ``effectiveness_estimate`` (4), optional: the FDD's estimate of each rotor's
  effectiveness (1 healthy); all ones when the scenario has no FDD;
* input ``attitude_command`` (6), optional: φ_d, θ_d and their rates and accelerations, connected
  on a mission with ``mission.attitude`` (Ch 3.4.5);
* output ``control`` (4): U1 [N], U2, U3, U4 [N·m], thesis signs (eq 2.47);
* output ``attitude_reference`` (2), optional: the φ_d, θ_d it tracks (logged; the roll and
  pitch errors of the indices are taken against it, else against 0);
* output ``sliding_surface`` (6), optional: logged when given, else zeros.

Any other input port is refused (the diagram would leave it unconnected). The module is
imported as Python imports it: its folder must be on ``sys.path`` (``PYTHONPATH=docs/tutorials
aerialftc fly am-hover-fault --controller mymod:make``). Every failure (no module, no factory,
a factory that raises, a port missing or of the wrong size) is one :class:`ValueError` line
naming what is wrong; the command line prints it and exits 2.
"""

from __future__ import annotations

import importlib
import math
import re
from dataclasses import dataclass

from aerialftc.frames import REFERENCE_SIZE, STATE_SIZE

# module path (dotted identifiers) ":" factory (an identifier)
USER_NAME = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*$")
REQUIRED_INPUTS = {"state": STATE_SIZE, "reference": REFERENCE_SIZE}
OPTIONAL_INPUTS = {"effectiveness_estimate": 4, "attitude_command": 6}
REQUIRED_OUTPUTS = {"control": 4}
OPTIONAL_OUTPUTS = {"attitude_reference": 2, "sliding_surface": 6}


def is_user_controller(name) -> bool:
    """True when ``name`` has the user-controller form ``"package.module:factory"``."""
    return isinstance(name, str) and USER_NAME.match(name) is not None


@dataclass(frozen=True)
class Gain:
    """A tunable gain a factory declares: its default and the bounds tuning searches in."""

    default: float
    lo: float
    hi: float

    def __post_init__(self):
        values = (self.default, self.lo, self.hi)
        if not all(isinstance(v, int | float) and math.isfinite(v) for v in values):
            raise ValueError(f"a gain needs finite default, lo, hi; got {values}")
        if not self.lo <= self.default <= self.hi or not self.lo < self.hi:
            raise ValueError(f"a gain needs lo < hi and lo <= default <= hi; got {values}")


def tunable(**gains):
    """Decorator declaring a factory's tunable gains: ``name=(default, lo, hi)`` or a
    :class:`Gain`. ``tune --engine drake`` searches them within the bounds.

    Examples
    --------
    >>> @tunable(kp=(2.0, 0.5, 8.0))
    ... def make(vehicle, period, gains): ...
    >>> make.tunable_gains["kp"].hi
    8.0
    """
    declared = {}
    for key, value in gains.items():
        try:
            declared[key] = value if isinstance(value, Gain) else Gain(*value)
        except (TypeError, ValueError) as err:
            raise ValueError(f"tunable gain {key!r}: {err}") from None

    def mark(factory):
        factory.tunable_gains = declared
        return factory

    return mark


def load_factory(name: str):
    """The callable ``name`` (``"package.module:factory"``) names; ValueError (one line) when
    the name is malformed, the module does not import or has no such callable."""
    if not is_user_controller(name):
        raise ValueError(f"controller {name!r} is not of the form 'package.module:factory'")
    module_name, attr = name.split(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as err:
        if err.name and module_name.startswith(err.name):
            raise ValueError(f"controller {name!r}: no module named {err.name!r} (is its folder "
                             "on PYTHONPATH?)") from None  # fmt: skip
        raise ValueError(f"controller {name!r}: importing {module_name!r} failed: {err}") from None
    except Exception as err:  # noqa: BLE001 - the user's module: any failure is one line
        raise ValueError(f"controller {name!r}: importing {module_name!r} raised "
                         f"{type(err).__name__}: {_first_line(err)}") from None  # fmt: skip
    factory = getattr(module, attr, None)
    if factory is None:
        raise ValueError(f"controller {name!r}: module {module_name!r} has no {attr!r}")
    if not callable(factory):
        raise ValueError(f"controller {name!r}: {attr!r} is not callable")
    return factory


def declared_gains(name: str) -> dict:
    """The :class:`Gain` of each gain the factory of ``name`` declares (:func:`tunable`)."""
    declared = getattr(load_factory(name), "tunable_gains", {})
    if not isinstance(declared, dict) or not all(isinstance(g, Gain) for g in declared.values()):
        raise ValueError(f"controller {name!r}: tunable_gains must map names to Gain (use "
                         "@tunable)")  # fmt: skip
    return dict(declared)


def user_gains(name: str, given: dict, vehicle_name: str = "") -> dict:
    """The gains the factory receives: the declared defaults with ``given`` over them; each
    given gain must be declared, a finite number, inside its bounds (ValueError, one line)."""
    declared = declared_gains(name)
    out = {k: float(g.default) for k, g in declared.items()}
    for key, value in given.items():
        if key not in declared:
            known = ", ".join(declared) or "none"
            raise ValueError(f"{name}: [controller.gains] {key!r} is not a declared gain "
                             f"(declared: {known})")  # fmt: skip
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{name}: gain {key} = {value!r}; allowed: a number")
        g = declared[key]
        if not (math.isfinite(value) and g.lo <= value <= g.hi):
            where = f" for {vehicle_name}" if vehicle_name else ""
            raise ValueError(f"{name}: gain {key} = {value:g} outside its bounds "
                             f"[{g.lo:g}, {g.hi:g}]{where}")  # fmt: skip
        out[key] = float(value)
    return out


def make_user_controller(name: str, vehicle, period: float, gains: dict | None = None):
    """Build the user controller ``name`` and check its ports (:func:`check_ports`)."""
    from pydrake.systems.framework import LeafSystem

    factory = load_factory(name)
    resolved = user_gains(name, gains or {}, vehicle.name)
    try:
        system = factory(vehicle, period, resolved)
    except Exception as err:  # noqa: BLE001 - the user's code: any failure is one line
        raise ValueError(f"controller {name!r}: the factory raised {type(err).__name__}: "
                         f"{_first_line(err)}") from None  # fmt: skip
    if not isinstance(system, LeafSystem):
        raise ValueError(f"controller {name!r}: the factory returned {type(system).__name__}, "
                         "not a pydrake LeafSystem")  # fmt: skip
    check_ports(system, name)
    return system


def check_ports(system, name: str = "controller") -> None:
    """ValueError (one line) unless ``system`` has the documented ports with their sizes."""
    inputs = {system.get_input_port(i).get_name(): system.get_input_port(i)
              for i in range(system.num_input_ports())}  # fmt: skip
    outputs = {system.get_output_port(i).get_name(): system.get_output_port(i)
               for i in range(system.num_output_ports())}  # fmt: skip
    for kind, ports, required, optional in (
        ("input", inputs, REQUIRED_INPUTS, OPTIONAL_INPUTS),
        ("output", outputs, REQUIRED_OUTPUTS, OPTIONAL_OUTPUTS),
    ):
        for port, size in required.items():
            if port not in ports:
                have = ", ".join(ports) or "none"
                raise ValueError(f"controller {name!r}: no {kind} port {port!r} (size {size}); "
                                 f"its {kind} ports: {have}")  # fmt: skip
        for port_name, port in ports.items():
            size = {**required, **optional}.get(port_name)
            if size is None:
                if kind == "output":
                    continue  # extra outputs are allowed (not logged)
                allowed = ", ".join({**required, **optional})
                raise ValueError(f"controller {name!r}: input port {port_name!r} is not one the "
                                 f"diagram connects ({allowed})")  # fmt: skip
            if port.get_data_type().name != "kVectorValued" or port.size() != size:
                got = port.size() if port.get_data_type().name == "kVectorValued" else "abstract"
                raise ValueError(f"controller {name!r}: {kind} port {port_name!r} has size {got}, "
                                 f"needs {size}")  # fmt: skip


def _first_line(err) -> str:
    return (str(err).splitlines() or [""])[0]


__all__ = [
    "Gain",
    "check_ports",
    "declared_gains",
    "is_user_controller",
    "load_factory",
    "make_user_controller",
    "tunable",
    "user_gains",
]
