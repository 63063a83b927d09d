"""The computed actuator limit as a table: ``aerialftc limit`` (the limit of
:mod:`aerialftc.systems.feasibility` for every fault set).

``aerialftc limit [VEHICLE|all] [--rotor N ...] [--pairs] [--yaw held|free|both]
[--load-factor N | --scenario S] [--posture Q ...] [--pwm] [--csv FILE]`` prints, for every
fault set, the largest speed loss (eq 2.48; with ``--pwm`` the largest loss of the desired PWM,
the Ch 7.3 firmware fault) and the thrust loss it means, with yaw held and with yaw free.
The flown counterpart, ``aerialftc study envelope``, is :mod:`aerialftc.studies.envelope`.
"""

from __future__ import annotations

import itertools
import math

from aerialftc.systems.feasibility import YAW_MODES, centre_of_mass, feasibility_limit
from aerialftc.vehicles import VEHICLES, Vehicle

ADJACENT = {(1, 2), (2, 3), (3, 4), (1, 4)}  # sharing an arm of the cross: 1-2, 2-3, 3-4, 4-1


def fault_sets(rotors=None, *, pairs: bool = False) -> list[tuple[int, ...]]:
    """The fault sets of a table: ``rotors`` as one set, else every single rotor (and with
    ``pairs`` every pair)."""
    if rotors:
        return [tuple(sorted(int(r) for r in rotors))]
    sets = [(r,) for r in (1, 2, 3, 4)]
    if pairs:
        sets += list(itertools.combinations((1, 2, 3, 4), 2))
    return sets


def pair_kind(rotors) -> str:
    """'single', 'adjacent' or 'diagonal' (more rotors: their count)."""
    rotors = tuple(sorted(rotors))
    if len(rotors) == 1:
        return "single"
    if len(rotors) == 2:
        return "adjacent" if rotors in ADJACENT else "diagonal"
    return f"{len(rotors)} rotors"


def limit_rows(
    vehicles, sets, *, yaw_modes=YAW_MODES, load_factor=1.0, arm_q=None, level="speed"
) -> list:
    """One dict per (vehicle, fault set): the limit for each yaw mode (the loss of ``level``,
    speed or PWM, and the top-thrust loss it means)."""
    rows = []
    for v in vehicles:
        q = arm_q if v.arm is not None else None
        c = centre_of_mass(v, q)
        for rotors in sets:
            row = {
                "vehicle": v.name,
                "rotors": "+".join(str(r) for r in rotors),
                "kind": pair_kind(rotors),
                "load_factor": load_factor,
                "com_x_mm": 1e3 * c[0],
                "com_y_mm": 1e3 * c[1],
                "hover_speed_fraction": math.sqrt(load_factor) * v.hover_omega / v.omega_max,
            }
            for yaw in yaw_modes:
                lim = feasibility_limit(v, rotors, yaw=yaw, load_factor=load_factor, arm_q=q,
                                        level=level)  # fmt: skip
                row[f"{level}_loss_yaw_{yaw}"] = lim.loss
                row[f"thrust_loss_yaw_{yaw}"] = lim.thrust_loss
            rows.append(row)
    return rows


def format_limit_table(rows, yaw_modes=YAW_MODES, level="speed") -> str:
    """A Markdown table of :func:`limit_rows`."""

    def pct(x):
        return "none" if not math.isfinite(x) else f"{100 * x:.1f} %"

    head = ["vehicle", "rotors", "CoM x, y (mm)", "ω_hover/ω_max"]
    for yaw in yaw_modes:
        head += [f"L* yaw {yaw} ({level})", "(thrust)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [
            r["vehicle"],
            f"{r['rotors']} ({r['kind']})" if r["kind"] != "single" else r["rotors"],
            f"{r['com_x_mm']:+.2f}, {r['com_y_mm']:+.2f}",
            f"{r['hover_speed_fraction']:.3f}",
        ]
        for yaw in yaw_modes:
            cells += [pct(r[f"{level}_loss_yaw_{yaw}"]), pct(r[f"thrust_loss_yaw_{yaw}"])]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def limit_vehicles(name: str | None) -> list[Vehicle]:
    if name is None or name.lower() == "all":
        return list(VEHICLES.values())
    from aerialftc.vehicles import vehicle_by_name

    return [vehicle_by_name(name)]


def add_limit_parser(subparsers):
    """Declare ``aerialftc limit``."""
    p = subparsers.add_parser(
        "limit", help="the computed actuator limit: the largest rotor loss still flyable"
    )
    p.add_argument("vehicle", nargs="?", default="all", help="a shipped vehicle or 'all'")
    p.add_argument(
        "--rotor", type=int, action="append", metavar="N",
        help="faulted rotor (repeatable: all given rotors lose the same); default each rotor",
    )  # fmt: skip
    p.add_argument("--pairs", action="store_true", help="also every pair of rotors")
    p.add_argument("--yaw", choices=("held", "free", "both"), default="both")
    p.add_argument("--load-factor", type=float, default=None,
                   help="|a + g| / g of the flight condition (default 1: hover)")  # fmt: skip
    p.add_argument("--scenario", help="take the vehicle and the mission's peak load factor")
    p.add_argument("--posture", type=float, nargs="+", metavar="Q",
                   help="arm joint angles (rad); default the stowed posture")  # fmt: skip
    p.add_argument(
        "--pwm",
        action="store_true",
        help="the loss scales the desired PWM (the Ch 7.3 firmware fault), not speed",
    )
    p.add_argument("--csv", help="also write the table as CSV here")
    p.set_defaults(func=cmd_limit)
    return p


def cmd_limit(args) -> int:
    """Print the limit table; a bad argument is a UsageError (one line, exit status 2)."""
    from aerialftc.errors import UsageError

    try:
        return _limit(args)
    except (ValueError, OSError) as err:
        raise UsageError(str(err).splitlines()[0]) from None


def check_load_factor(vehicles, load_factor: float, flag: str = "--load-factor") -> None:
    """ValueError (one line) unless ``load_factor`` is positive, finite and within what every
    one of ``vehicles`` gives with its four healthy rotors at full speed, (ω_max/ω_hover)²."""
    if not (math.isfinite(load_factor) and load_factor > 0):
        raise ValueError(f"{flag} must be a positive finite number, got {load_factor!r}")
    for v in vehicles:
        top = (v.omega_max / v.hover_omega) ** 2
        if load_factor > top:
            raise ValueError(
                f"{flag} {load_factor:g} is beyond {v.name}'s four healthy rotors at full speed "
                f"(at most (ω_max/ω_hover)² = {top:.4g})"
            )


def _limit(args) -> int:
    from aerialftc.studies.checks import check_outputs

    check_outputs(csv=args.csv)  # before the table is computed or printed
    yaw_modes = YAW_MODES if args.yaw == "both" else (args.yaw,)
    level = "pwm" if args.pwm else "speed"
    load_factor = 1.0 if args.load_factor is None else args.load_factor
    if args.scenario:
        from aerialftc.scenario import load_scenario
        from aerialftc.schedules import mission_trajectory
        from aerialftc.systems.feasibility import peak_load_factor

        scenario = load_scenario(args.scenario)
        if args.vehicle.lower() not in ("all", scenario.vehicle.name.lower()):
            raise ValueError(f"--scenario flies {scenario.vehicle.name}, not {args.vehicle}")
        vehicles = [scenario.vehicle]
        if args.load_factor is None:
            load_factor = peak_load_factor(mission_trajectory(scenario))
    else:
        vehicles = limit_vehicles(args.vehicle)
    if args.load_factor is not None:
        check_load_factor(vehicles, load_factor)
    if args.posture and any(v.arm is None for v in vehicles):
        raise ValueError("--posture needs one vehicle with an arm")
    rows = limit_rows(
        vehicles,
        fault_sets(args.rotor, pairs=args.pairs),
        yaw_modes=yaw_modes,
        load_factor=load_factor,
        arm_q=args.posture,
        level=level,
    )
    what = "of the desired PWM (the Ch 7.3 fault)" if args.pwm else "of rotor speed (eq 2.48)"
    print(f"load factor {load_factor:.4g} (1 = hover); L*: largest loss {what} for which the "
          "rotors still give the wrench; thrust: the loss of the rotor's top thrust")  # fmt: skip
    print(format_limit_table(rows, yaw_modes, level))
    if args.csv:
        import csv

        with open(args.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return 0


__all__ = [
    "add_limit_parser",
    "check_load_factor",
    "cmd_limit",
    "fault_sets",
    "format_limit_table",
    "limit_rows",
    "pair_kind",
]
