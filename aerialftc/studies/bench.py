"""The standard FTC benchmark: ``aerialftc bench CONTROLLER [...] --out DIR [--quick]``.

The same flights, faults, seeds and scoring for every controller, shipped or a user controller
(``"package.module:factory"``, :mod:`aerialftc.controllers.user`), on LARGE_AM (the thesis's
larger aerial manipulator, Table 2.4) hovering at 2 m:

* ``nominal``: hover, and a short mission (an L of 2 m + 2 m at 2 m height);
* ``fault``: each rotor with an abrupt, a ramped and an intermittent loss of speed (eq 2.48),
  lock-in-place, float and hard-over (:mod:`aerialftc.systems.faults`);
* ``wind``: Dryden turbulence (MIL-F-8785C, W20 = 5 m/s) and ``noise``: bounded sensor noise;
* ``envelope``: rotor 1's loss from 10 % up, against the computed limit
  (:func:`aerialftc.studies.envelope.flight_limits`, its hover limit with the yaw held).

``--quick`` flies rotor 1 with every fault kind and the other rotors with the abrupt loss, a
coarser envelope and shorter flights (:func:`bench_cases`). Every flight's faults start at the
same time; the seed is 0.

Each flight is scored as the envelope study scores it (:func:`aerialftc.studies.envelope.fly_case`:
survived = completed with the largest position error within
:data:`~aerialftc.studies.envelope.POSITION_ERROR_LIMIT`), and with the thesis's indices
(:func:`aerialftc.diagrams.report.flight_indices`) after the fault: IAE_f (X + Y + Z, m·s),
IACI (Z, the actual thrust U1, N·s) and IFAP (Z, eq 4.10, the thesis's chattering index; its
segments are the sign changes of the logged sliding surface, or of the Z error for a controller
that logs none), and the saturated fraction of the rotor commands. A controller's score
(:func:`score`) is the fraction of flights survived, the largest envelope loss survived with
every smaller one, and the indices' means over the fault flights that completed.

Shipped SMCs fly in the fast engine (:mod:`aerialftc.engine`); Mellinger, PID and user
controllers in the Drake diagram. Outputs: ``bench.csv`` (one row per flight), ``bench.json``
(scores, the suite, the limits, every row), ``envelope.png`` and a self-contained ``bench.html``
(:mod:`aerialftc.studies.bench_report`).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from aerialftc.controllers import CONTROLLER_NAMES
from aerialftc.scenario import BASELINE_NAMES, scenario_from_mapping
from aerialftc.studies.envelope import POSITION_ERROR_LIMIT

SHIPPED = CONTROLLER_NAMES + BASELINE_NAMES
HEIGHT = 2.0  # m, hover height
FAULT_KINDS = ("abrupt", "ramp", "intermittent", "lock", "float", "hardover")
LOSS = 0.3  # of the speed, the abrupt, ramped and intermittent faults
W20 = 5.0  # m/s, the wind case
NOISE = {"position": 0.005, "angle": 0.005, "velocity": 0.01, "rate": 0.01}  # m, rad, m/s, rad/s


@dataclass(frozen=True)
class BenchCase:
    """One flight of the suite: ``group`` (nominal, fault, wind, noise, envelope), its name,
    ``mission`` ("hover" or "mission"), the fault tables and the extra scenario tables."""

    name: str
    group: str
    duration: float
    onset: float
    mission: str = "hover"
    faults: tuple = ()
    rotor: int = 0
    loss: float = math.nan  # the envelope's loss
    tables: dict = field(default_factory=dict)


def fault_table(kind: str, rotor: int, t: float, loss: float = LOSS) -> dict:
    """The ``[[faults]]`` table of one fault kind of :data:`FAULT_KINDS`."""
    tables = {
        "abrupt": {"loss": loss},
        "ramp": {"loss": loss, "ramp": 1.0},
        "intermittent": {"loss": 0.5, "on": 0.5, "off": 0.5},
        "lock": {"kind": "lock"},
        "float": {"kind": "float"},
        "hardover": {"kind": "hardover"},
    }
    if kind not in tables:
        raise ValueError(f"fault kind {kind!r}: choose from {', '.join(tables)}")
    return {"rotor": rotor, "t": t, **tables[kind]}


def bench_cases(quick: bool = False) -> list[BenchCase]:
    """The suite, in order. Full: 12 s flights with the fault at 6 s, every rotor × kind,
    losses 0.10, 0.15, …, 0.60; quick: 6 s flights, the fault at 3 s, rotor 1 × every kind and
    rotors 2–4 abrupt, losses 0.1, 0.2, …, 0.6."""
    duration, onset = (6.0, 3.0) if quick else (12.0, 6.0)
    cases = [
        BenchCase("hover", "nominal", duration, onset),
        BenchCase("mission", "nominal", duration, onset, mission="mission"),
        BenchCase("wind", "wind", duration, onset, tables={"wind": {"w20": W20,
                                                                   "height": HEIGHT}}),
        BenchCase("noise", "noise", duration, onset, tables={"noise": dict(NOISE)}),
    ]  # fmt: skip
    for rotor in (1, 2, 3, 4):
        kinds = FAULT_KINDS if (rotor == 1 or not quick) else ("abrupt",)
        for kind in kinds:
            fault = (fault_table(kind, rotor, onset),)
            cases.append(BenchCase(f"rotor{rotor}-{kind}", "fault", duration, onset,
                                   faults=fault, rotor=rotor))  # fmt: skip
    losses = [round(0.1 * i, 2) for i in range(1, 7)] if quick else [
        round(0.05 * i, 2) for i in range(2, 13)]  # fmt: skip
    for loss in losses:
        cases.append(BenchCase(f"envelope-{loss:.2f}", "envelope", duration, onset,
                               faults=(fault_table("abrupt", 1, onset, loss),), rotor=1,
                               loss=loss))  # fmt: skip
    return cases


def case_scenario(controller: str, case: BenchCase):
    """The scenario ``controller`` flies for ``case`` (its default gains, seed 0)."""
    waypoints = [[0.0, 0.0, 0.0, HEIGHT, 0.0], [case.duration, 0.0, 0.0, HEIGHT, 0.0]]
    if case.mission == "mission":  # an L: 2 m along X, then 2 m along Y
        d = case.duration
        waypoints = [[0.0, 0.0, 0.0, HEIGHT, 0.0], [d / 2, 2.0, 0.0, HEIGHT, 0.0],
                     [d, 2.0, 2.0, HEIGHT, 0.0]]  # fmt: skip
    data = {
        "name": f"bench-{case.name}",
        "vehicle": "LARGE_AM",
        "duration": case.duration,
        "seed": 0,
        "controller": {"name": controller, "period": 0.002},
        "plant": {"time_step": 0.001},
        "faults": [dict(f) for f in case.faults],
        "mission": {"waypoints": waypoints},
        **{k: dict(v) for k, v in case.tables.items()},
    }
    return scenario_from_mapping(data, source=f"bench case {case.name}")


def engine_for(controller: str) -> str:
    """ "fast" for the SMC family, else "drake" (Mellinger, PID and user controllers)."""
    return "fast" if controller in CONTROLLER_NAMES else "drake"


def fly_bench_case(controller: str, case: BenchCase) -> dict:
    """Fly one case and return its row (never raises for what the flight does)."""
    from aerialftc.diagrams.report import flight_indices
    from aerialftc.frames import POSE

    s = case_scenario(controller, case)
    w0 = time.perf_counter()
    if engine_for(controller) == "fast":
        from aerialftc.engine.population import fly

        log = fly(s)
    else:
        from aerialftc.diagrams.flight import simulate

        log = simulate(s)
    wall = time.perf_counter() - w0
    indices, _, max_err = flight_indices(log, s)
    pos_err = max((max_err[d] or 0.0) for d in ("X", "Y", "Z"))
    iae_f = [indices[d]["IAE_f"] for d in ("X", "Y", "Z")]
    ifap = indices["Z"]["IFAP"]
    if not np.any(log.signals["sliding_surface"]) and len(log.t) >= 64:
        from aerialftc.diagrams.report import actual_dof_inputs
        from aerialftc.tuning import indices as ix

        e_z = log.signals["state"][:, POSE][:, 2] - log.signals["reference"][:, 2]
        u_z = actual_dof_inputs(log, s.vehicle.mass)[:, 2]
        ifap = float(ix.ifap(log.t, u_z, e_z))  # the whole flight, as flight_indices
    sat = log.signals.get("saturated")
    return {
        "controller": controller,
        "case": case.name,
        "group": case.group,
        "rotor": case.rotor,
        "loss": None if math.isnan(case.loss) else case.loss,
        "engine": engine_for(controller),
        "status": log.status,
        "survived": bool(log.status == "completed" and pos_err <= POSITION_ERROR_LIMIT),
        "max_position_error": float(pos_err),
        "IAE_f": float(sum(iae_f)) if all(v is not None for v in iae_f) else None,
        "IACI": indices["Z"]["IACI"],
        "IFAP": ifap,
        "saturation_fraction": float(np.mean(sat)) if sat is not None and len(sat) else None,
        "sim_time_s": float(log.sim_time_s),
        "wall_time_s": wall,
        "message": log.message,
    }


def score(rows: list[dict]) -> dict:
    """The scores of one controller's rows: survival (fraction of flights survived),
    largest_loss (the largest envelope loss survived with every smaller one, 0 if none), and the
    means over the fault flights that completed of IAE_f, IACI, IFAP and the saturation."""
    env = sorted((r for r in rows if r["group"] == "envelope"), key=lambda r: r["loss"])
    largest = 0.0
    for r in env:
        if not r["survived"]:
            break
        largest = r["loss"]
    done = [r for r in rows if r["group"] == "fault" and r["status"] == "completed"]

    def mean(key):
        vals = [r[key] for r in done if r[key] is not None and math.isfinite(r[key])]
        return float(np.mean(vals)) if vals else None

    return {
        "flights": len(rows),
        "survived": sum(r["survived"] for r in rows),
        "survival": sum(r["survived"] for r in rows) / len(rows) if rows else None,
        "largest_loss": largest,
        "IAE_f": mean("IAE_f"),
        "IACI": mean("IACI"),
        "IFAP": mean("IFAP"),
        "saturation": mean("saturation_fraction"),
        "wall_time_s": float(sum(r["wall_time_s"] for r in rows)),
    }


def bench_limit(quick: bool = False) -> dict:
    """The computed limit of rotor 1's loss in the suite's hover (speed level, its onset):
    ``flight_limits``' hover limits with the yaw held and free."""
    from aerialftc.studies.envelope import flight_limits

    case = next(c for c in bench_cases(quick) if c.group == "envelope")
    lim = flight_limits(case_scenario("ISMC_h", case), (1,), case.onset)
    return {"rotor": 1, "hover_held": lim["hover_held"], "hover_free": lim["hover_free"]}


def check_controllers(names) -> list[str]:
    """The named controllers, checked (a user controller is built once: a bad one is one line
    now, before any flight); ValueError naming the first that is not one."""
    from aerialftc.controllers.user import is_user_controller, make_user_controller
    from aerialftc.vehicles import vehicle_by_name

    out = []
    for name in names:
        if name in SHIPPED:
            pass
        elif is_user_controller(name):
            make_user_controller(name, vehicle_by_name("LARGE_AM"), 0.002)
        else:
            raise ValueError(f"controller {name!r} is neither shipped ({', '.join(SHIPPED)}) nor "
                             "a user controller 'package.module:factory'")  # fmt: skip
        if name not in out:
            out.append(name)
    return out


def run_bench(controllers, out, *, quick=False, shipped=True, progress=None) -> dict:
    """Fly the suite for ``controllers`` (and, with ``shipped``, every shipped controller),
    write ``out`` (:func:`aerialftc.studies.bench_report.write_bench`) and return bench.json's
    content."""
    from aerialftc.studies.bench_report import write_bench

    named = check_controllers(controllers)
    everyone = named + [c for c in SHIPPED if shipped and c not in named]
    cases = bench_cases(quick)
    w0 = time.perf_counter()
    rows = []
    for c in everyone:
        for case in cases:
            rows.append(fly_bench_case(c, case))
            if progress:
                progress(len(rows), len(everyone) * len(cases), rows[-1])
    scores = {c: score([r for r in rows if r["controller"] == c]) for c in everyone}
    result = {
        "quick": bool(quick),
        "named": named,
        "controllers": everyone,
        "scores": scores,
        "limit": bench_limit(quick),
        "suite": [asdict(c) for c in cases],
        "position_error_limit_m": POSITION_ERROR_LIMIT,
        "wall_time_s": time.perf_counter() - w0,
        "rows": rows,
    }
    write_bench(out, result)
    return result


__all__ = [
    "FAULT_KINDS",
    "SHIPPED",
    "BenchCase",
    "bench_cases",
    "bench_limit",
    "case_scenario",
    "check_controllers",
    "engine_for",
    "fault_table",
    "fly_bench_case",
    "run_bench",
    "score",
]
