"""Controller comparison (Ch 6.3–6.5, 7.3): every controller, passive and with the perfect FDD.

``aerialftc study controllers [--scenario sample-mission] --out DIR`` flies the scenario with
each of CSMC … ACSTSMC_t, Mellinger and PID, without FDD (passive FTC) and with the perfect FDD
(active FTC; the baselines have no active variant in the thesis but take the same compensator),
and writes ``DIR/controllers.csv`` / ``controllers.md``: status, IAE_n and IAE_f per DoF, the
maximum position error after the first fault. Flights run in a local process pool.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from aerialftc.controllers import CONTROLLER_NAMES
from aerialftc.frames import DOF_NAMES
from aerialftc.jit import process_pool
from aerialftc.scenario import BASELINE_NAMES

ALL_CONTROLLERS = tuple(CONTROLLER_NAMES) + tuple(BASELINE_NAMES)


def fly_one(scenario_name: str, controller: str, fdd: str, duration: float | None = None) -> dict:
    """One row of the comparison (runs in a worker process)."""
    from aerialftc.diagrams.flight import simulate
    from aerialftc.diagrams.report import flight_indices
    from aerialftc.scenario import load_scenario

    s = load_scenario(scenario_name)
    changes = {"controller": controller, "gains": {}, "gains_preset": "", "fdd": fdd}
    if duration:
        changes["duration"] = duration
    s = s.replace(**changes)
    log = simulate(s)
    row = {
        "controller": controller,
        "fdd": fdd,
        "status": log.status,
        "wall_time_s": round(log.wall_time_s, 2),
    }
    indices, _, _ = flight_indices(log, s)
    for dof in DOF_NAMES:
        row[f"IAE_n_{dof}"] = indices[dof]["IAE_n"]
        row[f"IAE_f_{dof}"] = indices[dof]["IAE_f"]
    faults = [f.t for f in s.faults if len(log.t) and f.t < log.t[-1]]
    if faults:
        after = log.t >= min(faults)
        e = log.tracking_error()[after, :3]
        row["max_pos_error_after_fault_m"] = float(np.linalg.norm(e, axis=1).max())
    else:
        row["max_pos_error_after_fault_m"] = None
    return row


def run_study(
    scenario_name: str,
    out: Path,
    *,
    controllers=ALL_CONTROLLERS,
    fdd_modes=("none", "perfect"),
    workers: int = 2,
    duration=None,
) -> list[dict]:
    """Fly every combination; write controllers.csv, controllers.md and rows.json in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(scenario_name, c, f, duration) for c in controllers for f in fdd_modes]
    if workers > 1:
        with process_pool(workers) as pool:
            rows = list(pool.map(fly_one, *zip(*jobs, strict=True)))
    else:
        rows = [fly_one(*job) for job in jobs]
    (out / "rows.json").write_text(json.dumps(rows, indent=1))
    keys = list(rows[0])
    with open(out / "controllers.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, keys)
        writer.writeheader()
        writer.writerows(rows)
    (out / "controllers.md").write_text(markdown_table(rows))
    return rows


def _fmt(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def markdown_table(rows: list[dict]) -> str:
    """Rows = controller × FDD; columns IAE_n / IAE_f per DoF and the max error after the fault."""
    cols = ["controller", "fdd", "status"]
    for dof in DOF_NAMES:
        cols += [f"IAE_n_{dof}", f"IAE_f_{dof}"]
    cols.append("max_pos_error_after_fault_m")
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r.get(c)) for c in cols) + " |")
    return "\n".join(lines) + "\n"


def add_controllers_arguments(kinds) -> None:
    """Declare ``aerialftc study controllers`` under the ``study`` sub-parsers."""
    p = kinds.add_parser(
        "controllers", help="every controller, passive and with the perfect FDD (Ch 6.3-6.5)"
    )
    p.add_argument("--scenario", default="sample-mission", help="a shipped scenario or TOML")
    p.add_argument("--controllers", nargs="+", help="subset (default: all ten SMCs and baselines)")
    p.add_argument("--workers", type=int, default=2, help="flights in parallel")
    p.add_argument("--duration", type=float, help="shorten every flight (s)")
    p.add_argument("--out", help="output directory (default runs/study-controllers-TIME)")


def cmd_controllers(args) -> int:
    """Run the comparison; 0 when every flight completed, else 1."""
    import time

    from aerialftc.errors import UsageError
    from aerialftc.outputs import staged_dir
    from aerialftc.scenario import check_field, load_scenario
    from aerialftc.studies.checks import check_outputs

    controllers = tuple(args.controllers or ALL_CONTROLLERS)
    unknown = [c for c in controllers if c not in ALL_CONTROLLERS]
    if unknown:
        raise UsageError(
            f"unknown controller(s) {', '.join(unknown)}; choose from {', '.join(ALL_CONTROLLERS)}"
        )
    if args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    try:
        if args.duration is not None:
            check_field("duration", args.duration, "--duration")
        load_scenario(args.scenario)
        out = check_outputs(
            out=args.out, default=f"runs/study-controllers-{time.strftime('%Y%m%d-%H%M%S')}",
            replace=True,  # a staged run directory, replaced whole
        )  # fmt: skip
    except ValueError as err:
        raise UsageError(str(err).splitlines()[0]) from None
    with staged_dir(out) as tmp:  # moved into place whole
        rows = run_study(
            args.scenario, tmp, controllers=controllers, workers=args.workers,
            duration=args.duration,
        )  # fmt: skip
    print(markdown_table(rows))
    print(f"written to {out}")
    return 0 if all(r["status"] == "completed" for r in rows) else 1
