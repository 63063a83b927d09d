"""The fault envelope against the actuator limit: ``aerialftc limit`` (the computed limit of
:mod:`aerialftc.systems.feasibility` as a table).

``aerialftc limit [VEHICLE|all] [--rotor N ...] [--pairs] [--yaw held|free|both]
[--load-factor N | --scenario S] [--posture Q ...]`` prints, for every fault set, the largest
speed loss (eq 2.48) and the thrust loss it means, with yaw held and with yaw free.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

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


def limit_rows(vehicles, sets, *, yaw_modes=YAW_MODES, load_factor=1.0, arm_q=None) -> list:
    """One dict per (vehicle, fault set): the limit for each yaw mode (speed and thrust loss)."""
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
                lim = feasibility_limit(v, rotors, yaw=yaw, load_factor=load_factor, arm_q=q)
                row[f"speed_loss_yaw_{yaw}"] = lim.loss
                row[f"thrust_loss_yaw_{yaw}"] = lim.thrust_loss
            rows.append(row)
    return rows


def format_limit_table(rows, yaw_modes=YAW_MODES) -> str:
    """A Markdown table of :func:`limit_rows`."""

    def pct(x):
        return "none" if not math.isfinite(x) else f"{100 * x:.1f} %"

    head = ["vehicle", "rotors", "CoM x, y (mm)", "ω_hover/ω_max"]
    for yaw in yaw_modes:
        head += [f"L* yaw {yaw} (speed)", "(thrust)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [
            r["vehicle"],
            f"{r['rotors']} ({r['kind']})" if r["kind"] != "single" else r["rotors"],
            f"{r['com_x_mm']:+.2f}, {r['com_y_mm']:+.2f}",
            f"{r['hover_speed_fraction']:.3f}",
        ]
        for yaw in yaw_modes:
            cells += [pct(r[f"speed_loss_yaw_{yaw}"]), pct(r[f"thrust_loss_yaw_{yaw}"])]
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
    p.add_argument("--csv", help="also write the table as CSV here")
    p.set_defaults(func=cmd_limit)
    return p


def cmd_limit(args) -> int:
    """Print the limit table; a bad argument is a UsageError (one line, exit status 2)."""
    from aerialftc.errors import UsageError

    try:
        return _limit(args)
    except ValueError as err:
        raise UsageError(str(err).splitlines()[0]) from None


def _limit(args) -> int:
    yaw_modes = YAW_MODES if args.yaw == "both" else (args.yaw,)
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
    if args.posture and any(v.arm is None for v in vehicles):
        raise ValueError("--posture needs one vehicle with an arm")
    rows = limit_rows(
        vehicles,
        fault_sets(args.rotor, pairs=args.pairs),
        yaw_modes=yaw_modes,
        load_factor=load_factor,
        arm_q=args.posture,
    )
    print(f"load factor {load_factor:.4g} (1 = hover); L*: largest loss of rotor speed (eq 2.48) "
          "for which the rotors still give the wrench; thrust loss = 1 − (1 − L*)²")  # fmt: skip
    print(format_limit_table(rows, yaw_modes))
    if args.csv:
        import csv

        with open(args.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return 0


__all__ = [
    "add_limit_parser",
    "cmd_limit",
    "fault_sets",
    "format_limit_table",
    "limit_rows",
    "pair_kind",
]


# ----------------------------------------------------------------------------------------------
# aerialftc study envelope: the flown survival boundary against the computed limit
# ----------------------------------------------------------------------------------------------
ENVELOPE_COLUMNS = (
    "fdd", "rotors", "kind", "loss", "onset", "engine", "status", "sim_time_s", "survived",
    "IAE_f_position", "max_position_error", "saturation_fraction", "samples_collected",
    "samples_planned", "wall_time_s", "message",
)  # fmt: skip
DEFAULT_LOSSES = tuple(round(0.05 * i, 2) for i in range(13))  # 0 … 60 %
POSITION_ERROR_LIMIT = 0.2  # m: a flight that completes farther than this from its path failed


@dataclass(frozen=True)
class EnvelopeCase:
    """One flight of the study: the same speed loss (eq 2.48) on ``rotors`` from ``onset``."""

    fdd: str
    rotors: tuple[int, ...]
    loss: float
    onset: float


def envelope_cases(fdds, rotors, losses, onsets, *, pairs=True) -> list[EnvelopeCase]:
    """Every single rotor × loss × onset, and (``pairs``) every pair × loss at the first
    onset, for each FDD mode."""
    cases = []
    for fdd in fdds:
        for r in rotors:
            for onset in onsets:
                cases += [EnvelopeCase(fdd, (r,), float(L), float(onset)) for L in losses]
        if pairs:
            for pair in itertools.combinations((1, 2, 3, 4), 2):
                cases += [EnvelopeCase(fdd, pair, float(L), float(onsets[0])) for L in losses]
    return cases


def case_scenario(scenario, case: EnvelopeCase):
    """The scenario flown for ``case`` (its faults replaced)."""
    from aerialftc.systems.faults import RotorFault

    faults = tuple(RotorFault(r, case.loss, case.onset) for r in case.rotors if case.loss > 0)
    return scenario.replace(faults=faults, fdd=case.fdd)


def fly_case(scenario, case: EnvelopeCase, engine: str = "auto") -> dict:
    """Fly one case (fast engine where it can, else the diagram) and return its CSV row."""
    import time

    import numpy as np

    from aerialftc.diagrams.missions import mission_metrics
    from aerialftc.diagrams.report import flight_indices

    s = case_scenario(scenario, case)
    used = engine
    if engine in ("auto", "fast"):
        from aerialftc.engine.population import check_supported, fly

        try:
            check_supported(s)
            used = "fast"
        except ValueError:
            if engine == "fast":
                raise
            used = "drake"
    w0 = time.perf_counter()
    if used == "fast":
        log = fly(s)
    else:
        from aerialftc.diagrams.flight import simulate

        log = simulate(s)
    wall = time.perf_counter() - w0
    indices, _, max_err = flight_indices(log, s)
    metrics = mission_metrics(log, s) if log.status == "completed" else {}
    iae_f = [indices[d]["IAE_f"] for d in ("X", "Y", "Z")]
    pos_err = max((max_err[d] or 0.0) for d in ("X", "Y", "Z"))
    planned = metrics.get("samples_planned", len(getattr(s.mission.coverage, "hovers", ())))
    collected = metrics.get("samples_collected", 0)
    survived = (log.status == "completed" and pos_err <= POSITION_ERROR_LIMIT
                and collected == planned)  # fmt: skip
    sat = log.signals.get("saturated")
    return {
        "fdd": case.fdd,
        "rotors": "+".join(map(str, case.rotors)),
        "kind": pair_kind(case.rotors),
        "loss": case.loss,
        "onset": case.onset,
        "engine": used,
        "status": log.status,
        "sim_time_s": float(log.sim_time_s),
        "survived": bool(survived),
        "IAE_f_position": float(sum(iae_f)) if all(v is not None for v in iae_f) else None,
        "max_position_error": float(pos_err),
        "saturation_fraction": float(np.mean(sat)) if sat is not None and len(sat) else None,
        "samples_collected": int(collected),
        "samples_planned": int(planned),
        "wall_time_s": wall,
        "message": log.message,
    }


def _fly_case_args(args):
    return fly_case(*args)


def run_envelope(scenario, cases, *, engine="auto", workers=1, scheduler=None, progress=None):
    """Rows of :func:`fly_case` for every case, in order: one process, a local process pool
    (``workers`` > 1) or a Dask cluster (``scheduler`` address)."""
    jobs = [(scenario, c, engine) for c in cases]
    if scheduler:
        from dask.distributed import Client

        with Client(scheduler) as client:
            futures = client.map(_fly_case_args, jobs, pure=False)
            return client.gather(futures)
    if workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(workers) as pool:
            return list(pool.map(_fly_case_args, jobs))
    rows = []
    for i, job in enumerate(jobs):
        rows.append(_fly_case_args(job))
        if progress:
            progress(i + 1, len(jobs), rows[-1])
    return rows


def survival_boundary(rows, fdd, rotors, onset=None) -> float | None:
    """The largest loss below which every flown loss of (fdd, rotors[, onset]) survived."""
    sel = sorted((r for r in rows if r["fdd"] == fdd and r["rotors"] == rotors
                  and (onset is None or r["onset"] == onset)), key=lambda r: r["loss"])  # fmt: skip
    best = None
    for r in sel:
        if not r["survived"]:
            break
        best = r["loss"]
    return best


def write_envelope(out, scenario, rows, *, limits, wall_time_s) -> dict:
    """``envelope.csv``, ``envelope.json`` (boundaries against the limits) and heatmaps."""
    import csv
    import json
    from pathlib import Path

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with (out / "envelope.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(ENVELOPE_COLUMNS))
        w.writeheader()
        w.writerows(rows)
    fdds = sorted({r["fdd"] for r in rows})
    onsets = sorted({r["onset"] for r in rows if r["kind"] == "single"})
    sets = sorted({r["rotors"] for r in rows}, key=lambda s: (len(s), s))
    boundaries = []
    for fdd in fdds:
        for rs in sets:
            for onset in onsets if "+" not in rs else onsets[:1]:
                b = survival_boundary(rows, fdd, rs, onset)
                lim = limits.get(rs, {})
                boundaries.append({
                    "fdd": fdd, "rotors": rs, "onset": onset, "survived_up_to": b,
                    "limit_yaw_held": lim.get("held"), "limit_yaw_free": lim.get("free"),
                    "gap_pp": None if b is None or lim.get("held") is None
                    else 100 * (lim["held"] - b),
                })  # fmt: skip
    summary = {
        "scenario": scenario.name,
        "vehicle": scenario.vehicle.name,
        "controller": scenario.controller,
        "flights": len(rows),
        "engines": sorted({r["engine"] for r in rows}),
        "wall_time_s": wall_time_s,
        "wall_time_per_flight_s": wall_time_s / max(len(rows), 1),
        "boundaries": boundaries,
    }
    (out / "envelope.json").write_text(json.dumps(summary, indent=2))
    _heatmaps(out, rows, fdds, onsets, sets, limits)
    return summary


def _heatmaps(out, rows, fdds, onsets, sets, limits) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    losses = sorted({r["loss"] for r in rows})
    code = {"completed": 0, "crashed": 2, "diverged": 3}
    for onset in onsets:
        fig, axes = plt.subplots(1, len(fdds), figsize=(4.5 * len(fdds), 0.45 * len(sets) + 2.0),
                                 squeeze=False)  # fmt: skip
        for ax, fdd in zip(axes[0], fdds, strict=True):
            grid = np.full((len(sets), len(losses)), np.nan)
            for r in rows:
                if r["fdd"] != fdd or ("+" not in r["rotors"] and r["onset"] != onset):
                    continue
                value = code.get(r["status"], 3)
                if value == 0 and not r["survived"]:
                    value = 1  # completed but off the path or missed samples
                grid[sets.index(r["rotors"]), losses.index(r["loss"])] = value
            cmap = matplotlib.colors.ListedColormap(["#4caf50", "#ffc107", "#e53935", "#8e24aa"])
            x = np.asarray(losses)  # cell edges halfway between the flown losses
            pad = 0.5 * (np.diff(x).min() if x.size > 1 else 0.05)
            edges = np.concatenate([[x[0] - pad], 0.5 * (x[1:] + x[:-1]), [x[-1] + pad]])
            ax.pcolormesh(edges, np.arange(len(sets) + 1) - 0.5, np.ma.masked_invalid(grid),
                          cmap=cmap, vmin=-0.5, vmax=3.5)  # fmt: skip
            ax.invert_yaxis()
            for i, rs in enumerate(sets):  # the computed limit (yaw held), a black tick per row
                lim = limits.get(rs, {}).get("held")
                if lim is not None:
                    ax.plot([lim, lim], [i - 0.45, i + 0.45], color="k", lw=2.5)
            ax.set_yticks(range(len(sets)), sets)
            ax.set_xlabel("speed loss (eq 2.48)")
            ax.set_title(f"fdd = {fdd}, onset {onset:g} s")
        legend = "green survived · amber completed off the task · red crashed · purple diverged"
        fig.suptitle(legend + "\nblack: the computed limit (yaw held)", fontsize=8)
        fig.tight_layout()
        fig.savefig(out / f"envelope_onset_{onset:g}.png", dpi=110)
        plt.close(fig)


def _floats(text: str, name: str) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise ValueError(f"{name} must be comma-separated numbers, got {text!r}") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name} must be comma-separated finite numbers, got {text!r}")
    return values


def add_envelope_arguments(kinds):
    """Declare ``aerialftc study envelope``."""
    p = kinds.add_parser(
        "envelope", help="fly a grid of rotor faults and compare the survival boundary with the "
        "computed actuator limit",
    )  # fmt: skip
    p.add_argument("scenario", help="a shipped scenario or a TOML file")
    p.add_argument("--controller", help="thesis controller name (default: the scenario's)")
    p.add_argument("--fdd", default="none",
                   help="none, perfect, nn, or several comma-separated (side by side)")  # fmt: skip
    p.add_argument("--rotors", default="1,2,3,4", help="rotors faulted one at a time")
    p.add_argument("--losses", help="comma-separated speed losses (default 0, 0.05, …, 0.6)")
    p.add_argument("--onsets", help="comma-separated fault times, s (default: the scenario's "
                   "first fault time, else a third of the flight)")  # fmt: skip
    p.add_argument("--no-pairs", action="store_true", help="skip the two-rotor faults")
    p.add_argument("--engine", choices=("auto", "fast", "drake"), default="auto",
                   help="auto: the fast engine where it can fly the scenario, else the diagram")
    p.add_argument("--duration", type=float, help="shorten every flight (s)")
    p.add_argument("--wind", type=float, metavar="W20",
                   help="wind level: MIL-F-8785C low-altitude Dryden turbulence and a mean "
                   "wind of W20 m/s along X at the mission's start height (replaces [wind])",
                   )  # fmt: skip
    group = p.add_mutually_exclusive_group()
    group.add_argument("--workers", type=int, default=1, help="local processes")
    group.add_argument("--scheduler", help="Dask scheduler address (e.g. tcp://host:8786)")
    p.add_argument("--out", help="output directory (default runs/study-envelope-TIME)")
    p.add_argument("--quiet", action="store_true", help="no progress output")


def cmd_envelope(args) -> int:
    """Run the envelope study; 0 when it ran (whatever the flights did)."""
    from aerialftc.errors import UsageError

    try:
        return _envelope(args)
    except ValueError as err:
        raise UsageError(str(err).splitlines()[0]) from None


def _envelope(args) -> int:
    import time
    from pathlib import Path

    from aerialftc.scenario import FDD_MODES, load_scenario
    from aerialftc.schedules import mission_trajectory
    from aerialftc.systems.feasibility import peak_load_factor

    scenario = load_scenario(args.scenario)
    changes = {}
    if args.controller and args.controller != scenario.controller:
        changes.update(controller=args.controller, gains={}, gains_preset="")
    if args.duration is not None:
        changes["duration"] = args.duration
    if args.wind is not None:
        from aerialftc.systems.wind import WindSpec

        if not (math.isfinite(args.wind) and 0.0 <= args.wind <= 100.0):
            raise ValueError(f"--wind must be a wind speed in [0, 100] m/s, got {args.wind}")
        height = max(float(scenario.mission.waypoints[0, 3]), 0.1)
        changes["wind"] = WindSpec.low_altitude(args.wind, height) if args.wind else WindSpec()
    if changes:
        scenario = scenario.replace(**changes)
    fdds = tuple(f.strip() for f in args.fdd.split(","))
    bad = [f for f in fdds if f not in FDD_MODES]
    if bad:
        raise ValueError(f"--fdd {bad[0]!r}: choose from {', '.join(FDD_MODES)}")
    rotors = tuple(int(r) for r in _floats(args.rotors, "--rotors"))
    if any(r not in (1, 2, 3, 4) for r in rotors):
        raise ValueError(f"--rotors must be rotor numbers 1..4, got {args.rotors!r}")
    losses = _floats(args.losses, "--losses") if args.losses else DEFAULT_LOSSES
    if any(not 0.0 <= L < 1.0 for L in losses):
        raise ValueError("--losses must lie in [0, 1)")
    if args.onsets:
        onsets = _floats(args.onsets, "--onsets")
    else:
        first = min((f.t for f in scenario.faults), default=scenario.duration / 3.0)
        onsets = (first,)
    if any(not 0.0 <= t < scenario.duration for t in onsets):
        raise ValueError(f"--onsets must lie in [0, {scenario.duration:g}) s")
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    out = Path(args.out or time.strftime("runs/study-envelope-%Y%m%d-%H%M%S"))
    cases = envelope_cases(fdds, rotors, losses, onsets, pairs=not args.no_pairs)
    n_load = peak_load_factor(mission_trajectory(scenario))
    limits = {}
    for rs in sorted({c.rotors for c in cases}):
        key = "+".join(map(str, rs))
        limits[key] = {
            yaw: feasibility_limit(scenario.vehicle, rs, yaw=yaw, load_factor=n_load).loss
            for yaw in YAW_MODES
        }

    def progress(i, n, row):
        if not args.quiet:
            print(f"[{i}/{n}] fdd {row['fdd']} rotors {row['rotors']} loss {row['loss']:.2f} "
                  f"@ {row['onset']:g} s: {row['status']}"
                  f"{'' if row['survived'] else ' (failed)'}", flush=True)  # fmt: skip

    w0 = time.perf_counter()
    rows = run_envelope(scenario, cases, engine=args.engine, workers=args.workers,
                        scheduler=args.scheduler, progress=progress)  # fmt: skip
    summary = write_envelope(out, scenario, rows, limits=limits,
                             wall_time_s=time.perf_counter() - w0)  # fmt: skip
    if args.wind is not None:
        summary["wind_w20_m_s"] = args.wind
        (out / "envelope.json").write_text(__import__("json").dumps(summary, indent=2))
    print(f"{len(rows)} flights in {summary['wall_time_s']:.1f} s "
          f"({summary['wall_time_per_flight_s']:.2f} s each, {', '.join(summary['engines'])}); "
          f"mission peak load factor {n_load:.3f}")  # fmt: skip
    for b in summary["boundaries"]:
        lim, up_to = b["limit_yaw_held"], b["survived_up_to"]
        flown = "none" if up_to is None else f"{100 * up_to:.0f} %"
        print(f"  fdd {b['fdd']:<7} rotors {b['rotors']:<4} onset {b['onset']:g} s: survived up "
              f"to {flown}; limit (yaw held) {100 * lim:.1f} %")  # fmt: skip
    print(f"written to {out}")
    return 0


__all__ += [
    "EnvelopeCase",
    "add_envelope_arguments",
    "case_scenario",
    "cmd_envelope",
    "envelope_cases",
    "fly_case",
    "run_envelope",
    "survival_boundary",
    "write_envelope",
]
