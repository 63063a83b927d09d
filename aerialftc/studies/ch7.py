"""Chapter 7 in simulation: the Crazyflie and the Crazyflie aerial manipulator hovering with a
rotor fault, in the firmware control structure of Figs 7.2/7.3.

``aerialftc study ch7 --out DIR [--set thesis|hover120|inertia|six-dof] [--duration S]
[--workers N]`` flies the experiments of the set and writes:

* ``DIR/flights.jsonl`` — one row per flight as it finishes: status, maximum |e| per DoF before
  and after the fault (None when nothing was flown after it), the Chapter 4 indices IAE_n,
  IAE_f, IFAP per DoF, and ``IFAP_all_frames_<DoF>`` (IFAP scored as tuning scores it: a
  surface never reached is scored on all frames, not as chattering-free). A rerun with the same
  ``--out`` reuses a flight only when its ``settings_key`` matches: a digest of the flight's
  whole scenario (vehicle, gains, fault, FDD, structure, duration, …) and, for the neural FDD,
  the shipped models; any other setting (another ``--duration``) flies it again;
* ``DIR/flights.csv`` and ``DIR/ch7.md`` — the same as tables;
* ``DIR/<experiment>_errors.png`` and ``DIR/<experiment>_inputs.png`` — tracking errors of
  X, Y, Z, roll, pitch, yaw and control inputs of Z, roll, pitch, yaw per controller, like
  Figs 7.8–7.17 and 7.33–7.36;
* ``DIR/<experiment>_fdd.png`` — for the neural-FDD experiments, the estimated PWM factor of
  each rotor against the truth, like Figs 7.26 and 7.40;
* ``DIR/claims.json`` — the Chapter 7 claims (7.3.1, 7.3.2, 7.3.5, 7.3.6, 7.4.5; part ``"ch7"``
  of :mod:`aerialftc.studies.claims`, the table ``aerialftc report`` decides) with what was
  measured, the verdict (``status``: holds, partly, does not hold, or not run when a comparison
  has no data, e.g. every flight ends before the fault) and ``seeds`` (one run: its status).

Sets
----
``thesis`` (default): the experiments of 7.3.1–7.3.3 and 7.4.1–7.4.2 with the thesis's rotors
(R3 in 7.3.1, R2 in 7.3.2–7.3.3, R4 in 7.4.1, R1 in 7.4.2), on the shipped ``cf-hover-fault``
(CRAZYFLIE, Table 7.2) and ``cfam-hover-fault`` (CRAZYFLIE_AM, Table 7.3, arm cycling)
scenarios, and the neural-FDD experiments 7.3.5 (R2) and 7.4.4 (R2) with the shipped
CRAZYFLIE and CRAZYFLIE_AM models (``aerialftc fdd ship``, :mod:`aerialftc.fdd.ship`).
``hover120``: every controller of 7.3 and Mellinger on CRAZYFLIE, and the three of 7.4 on
CRAZYFLIE_AM with the arm moving, 120 s with the fault (issue 17's "must show").
``inertia``: the same controllers on the Förster-inertia variants CRAZYFLIE_F2015 and
CRAZYFLIE_AM_F2015 (:mod:`aerialftc.vehicles`).
``six-dof``: the thesis's future work (8.2): the six-DoF SMC structure of Chapter 3 flown on the
same hover-with-fault experiment, on both inertias.
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aerialftc.frames import DOF_NAMES
from aerialftc.jit import process_pool

SMC_73 = ("ISMC", "ISMC_h", "AISMC_p", "AISMC_ph", "AISMC_r", "AISMC_rh")
SMC_74 = ("AISMC_p", "AISMC_r")
BASE = {"CRAZYFLIE": "cf-hover-fault", "CRAZYFLIE_AM": "cfam-hover-fault"}
PRESET_TABLE = {"CRAZYFLIE": "table7.2", "CRAZYFLIE_AM": "table7.3"}


@dataclass(frozen=True)
class Experiment:
    """One experiment: a vehicle, the controllers flown, the faulty rotor, the FDD."""

    id: str
    section: str
    vehicle: str
    controllers: tuple[str, ...]
    rotor: int
    fdd: str = "none"
    duration: float | None = None  # None: the base scenario's
    structure: str = "crazyflie"
    t_fault: float | None = None  # None: the base scenario's fault time


def _sets() -> dict[str, tuple[Experiment, ...]]:
    cf, am = "CRAZYFLIE", "CRAZYFLIE_AM"
    thesis = (
        Experiment("7.3.1", "7.3.1 passive, ISMC vs ISMC_h, AISMC_p/ph, AISMC_r/rh", cf, SMC_73, 3),
        Experiment("7.3.2", "7.3.2 passive FTC, quadrotor", cf, ("ISMC", "AISMC_r", "AISMC_p",
                   "Mellinger"), 2),  # fmt: skip
        Experiment("7.3.3", "7.3.3 active FTC (perfect FDD), quadrotor", cf, ("ISMC", "AISMC_r",
                   "AISMC_p", "Mellinger"), 2, "perfect"),  # fmt: skip
        Experiment("7.4.1", "7.4.1 passive FTC, aerial manipulator", am, SMC_74 + ("Mellinger",),
                   4),  # fmt: skip
        Experiment("7.4.2", "7.4.2 active FTC (perfect FDD), aerial manipulator", am,
                   SMC_74 + ("Mellinger",), 1, "perfect"),  # fmt: skip
        Experiment("7.3.5", "7.3.5 active FTC (neural FDD), quadrotor", cf, ("ISMC", "AISMC_r",
                   "AISMC_p", "Mellinger"), 2, "nn"),  # fmt: skip
        Experiment("7.4.4", "7.4.4 active FTC (neural FDD), aerial manipulator", am,
                   SMC_74 + ("Mellinger",), 2, "nn"),  # fmt: skip
    )
    hover = (
        Experiment("hover120-cf", "120 s hover, R3 fault, Table 7.2", cf, SMC_73 + ("Mellinger",),
                   3, duration=120.0),  # fmt: skip
        Experiment("hover120-am", "120 s hover, arm cycling, R4 fault, Table 7.3", am,
                   SMC_74 + ("Mellinger",), 4, duration=120.0),  # fmt: skip
    )
    inertia = tuple(
        Experiment(f"{e.id}-f2015", e.section + ", Förster inertia", e.vehicle + "_F2015",
                   e.controllers, e.rotor, e.fdd, e.duration)  # fmt: skip
        for e in hover
    )
    six = tuple(
        Experiment(f"six-dof-{v.lower()}", f"six-DoF SMC structure (8.2), {v}", v,
                   ("ISMC_h", "AISMC_p", "AISMC_r"), 3, structure="six_dof")  # fmt: skip
        for v in ("CRAZYFLIE", "CRAZYFLIE_F2015")
    )
    return {"thesis": thesis, "hover120": hover, "inertia": inertia, "six-dof": six}


SETS = _sets()


def experiment_scenario(exp: Experiment, controller: str):
    """The scenario of one flight: the base hover scenario of the vehicle's family with the
    experiment's controller (Table 7.2 / 7.3 preset), faulty rotor, FDD, structure, duration."""
    from aerialftc.scenario import load_scenario
    from aerialftc.systems.rotors import RotorFault
    from aerialftc.vehicles import vehicle_by_name

    vehicle = vehicle_by_name(exp.vehicle)
    family = vehicle.gains_vehicle
    base = load_scenario(BASE[family])
    fault = base.faults[0]
    preset = "" if controller == "Mellinger" else f"{PRESET_TABLE[family]}/{controller}"
    changes = dict(
        vehicle=vehicle,
        controller=controller,
        gains={},
        gains_preset=preset,
        fdd=exp.fdd,
        structure=exp.structure,
        faults=(RotorFault(rotor=exp.rotor, loss=fault.loss,
                           t=fault.t if exp.t_fault is None else exp.t_fault,
                           ramp=fault.ramp),),  # fmt: skip
        name=f"{exp.id}-{controller}",
    )
    if exp.duration:
        changes["duration"] = exp.duration
    return base.replace(**changes)


def settings_key(exp: Experiment, controller: str) -> str:
    """The digest of every setting that changes the flight's row: its whole scenario (TOML)
    and, for the neural FDD, the shipped models' bytes."""
    import hashlib
    from importlib import resources

    h = hashlib.sha256(experiment_scenario(exp, controller).to_toml().encode())
    h.update(f"{ROW_VERSION}|{exp.fdd}|{exp.structure}".encode())
    if exp.fdd == "nn":
        models = Path(str(resources.files("aerialftc.fdd") / "models"))
        for path in sorted(models.glob("*.npz")):
            h.update(path.name.encode() + path.read_bytes())
    return h.hexdigest()[:16]


ROW_VERSION = 2  # the row's columns (2: IFAP_all_frames_<DoF>, None after a fault not flown)


def fly_one(exp: Experiment, controller: str, out: str) -> dict:
    """Fly one controller of an experiment; save its short log; return its row."""
    from aerialftc.diagrams.flight import simulate
    from aerialftc.diagrams.report import actual_dof_inputs, flight_indices
    from aerialftc.tuning import indices as ix

    s = experiment_scenario(exp, controller)
    key = settings_key(exp, controller)
    log = simulate(s)
    t = log.t
    e = log.tracking_error()
    t_f = s.faults[0].t
    before, after = t < t_f, t >= t_f
    indices, _, _ = flight_indices(log, s)
    row = {
        "experiment": exp.id,
        "vehicle": exp.vehicle,
        "structure": exp.structure,
        "controller": controller,
        "fdd": exp.fdd,
        "rotor": exp.rotor,
        "loss": s.faults[0].loss,
        "t_fault": t_f,
        "duration": s.duration,
        "status": log.status,
        "message": log.message,
        "sim_time_s": round(log.sim_time_s, 3),
        "wall_time_s": round(log.wall_time_s, 1),
        "settings_key": key,
    }
    frames = [None] * len(DOF_NAMES)  # IFAP as tuning scores it (unreached: all frames)
    if len(t) >= 64:
        u = actual_dof_inputs(log, s.vehicle.mass)
        sl = log.signals["sliding_surface"]
        frames = [float(ix.stft_chattering_indices(t, u[:, i], sl[:, i],
                                                   unreached="all-frames")["IFAP"])
                  for i in range(len(DOF_NAMES))]  # fmt: skip
    for i, dof in enumerate(DOF_NAMES):
        row[f"max_e_n_{dof}"] = float(np.abs(e[before, i]).max()) if before.any() else None
        row[f"max_e_f_{dof}"] = float(np.abs(e[after, i]).max()) if after.any() else None
        for k in ("IAE_n", "IAE_f", "IFAP"):
            row[f"{k}_{dof}"] = indices[dof][k]
        if not after.any():  # nothing flown after the fault: IAE_f is not measured
            row[f"IAE_f_{dof}"] = None
        row[f"IFAP_all_frames_{dof}"] = frames[i]
    keep = {"control": log.signals["control"]}
    for name in ("command", "effectiveness_estimate"):
        if name in log.signals:
            keep[name] = log.signals[name]
    np.savez_compressed(Path(out) / f"{exp.id}_{controller}.npz", t=t, error=e, **keep,
                        effectiveness=log.signals["effectiveness"])  # fmt: skip
    return row


def _done(path: Path) -> dict:
    """The rows of ``flights.jsonl`` keyed by (experiment, controller, settings_key); rows of
    an older version (no key) are never reused."""
    rows = {}
    if path.is_file():
        for line in path.read_text().splitlines():
            if line.strip():
                r = json.loads(line)
                rows[(r["experiment"], r["controller"], r.get("settings_key"))] = r
    return rows


def run_ch7(out, sets=("thesis",), *, workers: int = 1, duration: float | None = None,
            t_fault: float | None = None, controllers=None,
            progress: bool = True) -> list[dict]:  # fmt: skip
    """Fly the experiments of ``sets`` (names of :data:`SETS`) into ``out``; resumable.

    ``duration`` and ``t_fault`` override every flight's length and fault time (s);
    ``controllers`` keeps only those controllers of each experiment (a quick budget).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    exps = [e for name in sets for e in SETS[name]]
    for key, value in (("duration", duration), ("t_fault", t_fault)):
        if value:
            exps = [Experiment(**{**e.__dict__, key: value}) for e in exps]
    if controllers is not None:
        exps = [Experiment(**{**e.__dict__, "controllers": tuple(c for c in e.controllers
                                                                 if c in controllers)})
                for e in exps]  # fmt: skip
        exps = [e for e in exps if e.controllers]
    jsonl = out / "flights.jsonl"
    rows = _done(jsonl)
    keys = {(e.id, c): settings_key(e, c) for e in exps for c in e.controllers}
    todo = [(e, c) for e in exps for c in e.controllers if (e.id, c, keys[(e.id, c)]) not in rows]
    if progress:
        stale = sum(1 for e, c in todo if any(k[:2] == (e.id, c) for k in rows))
        print(f"study ch7: {len(keys) - len(todo)} flights reused, {len(todo)} to fly"
              + (f" ({stale} with other settings before: flown again)" if stale else ""),
              flush=True)  # fmt: skip
    with process_pool(workers) as pool:
        futures = {pool.submit(fly_one, e, c, str(out)): (e, c) for e, c in todo}
        for fut in futures:
            row = fut.result()
            rows[(row["experiment"], row["controller"], row["settings_key"])] = row
            with jsonl.open("a") as fh:
                fh.write(json.dumps(row) + "\n")
            if progress:
                print(f"{row['experiment']} {row['controller']}: {row['status']} "
                      f"({row['wall_time_s']} s wall)", flush=True)  # fmt: skip
    ordered = [rows[(e.id, c, keys[(e.id, c)])] for e in exps for c in e.controllers]
    write_tables(out, ordered)
    write_figures(out, exps)
    claims = ch7_claims(ordered)
    (out / "claims.json").write_text(json.dumps(claims, indent=2) + "\n")
    return ordered


def write_tables(out: Path, rows: list[dict]) -> None:
    """flights.csv (every column) and ch7.md (status and error bounds per flight)."""
    if not rows:
        return
    keys = list(rows[0])
    with (out / "flights.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    lines = [
        "| experiment | vehicle | controller | FDD | rotor | status | max |e| after the fault: "
        "X, Y, Z (m) | roll, pitch, yaw (rad) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        pos = ", ".join(_fmt(r[f"max_e_f_{d}"]) for d in ("X", "Y", "Z"))
        ang = ", ".join(_fmt(r[f"max_e_f_{d}"]) for d in ("roll", "pitch", "yaw"))
        lines.append(f"| {r['experiment']} | {r['vehicle']} | {r['controller']} | {r['fdd']} | "
                     f"R{r['rotor']} | {r['status']} | {pos} | {ang} |")  # fmt: skip
    (out / "ch7.md").write_text("\n".join(lines) + "\n")


def _fmt(v) -> str:
    return "—" if v is None else f"{v:.4f}"


def write_figures(out: Path, exps) -> None:
    """Per experiment: tracking errors (6 DoFs) and control inputs (Z, roll, pitch, yaw)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for exp in exps:
        logs = {}
        for c in exp.controllers:
            path = out / f"{exp.id}_{c}.npz"
            if path.is_file():
                with np.load(path) as d:
                    logs[c] = {k: d[k] for k in d.files}
        if not logs:
            continue
        errors = [f"e {d}" for d in DOF_NAMES]
        _stacked(plt, logs, "error", errors, f"{exp.section}: tracking errors (R{exp.rotor}, "
                 f"FDD {exp.fdd})", out / f"{exp.id}_errors.png")  # fmt: skip
        inputs = ("U1 (N)", "U2 (N·m)", "U3 (N·m)", "U4 (N·m)")
        _stacked(plt, logs, "control", inputs, f"{exp.section}: control inputs",
                 out / f"{exp.id}_inputs.png")  # fmt: skip
        if exp.fdd == "nn":  # the estimated PWM factor of each rotor against the truth (7.26)
            shown = {c: d for c, d in logs.items() if "effectiveness_estimate" in d}
            _stacked(plt, shown, "effectiveness_estimate", [f"f̂ R{i}" for i in range(1, 5)],
                     f"{exp.section}: neural FDD estimates (fault on R{exp.rotor})",
                     out / f"{exp.id}_fdd.png", truth="effectiveness")  # fmt: skip


def _stacked(plt, logs: dict, key: str, labels, title: str, path: Path, truth=None) -> None:
    """One axis per column of signal ``key``, a line per controller (and the first log's
    ``truth`` signal dashed), saved to ``path``."""
    if not logs:
        return
    n = len(labels)
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.3 * n + 3), sharex=True)
    for c, d in logs.items():
        for i, ax in enumerate(axes):
            ax.plot(d["t"], d[key][:, i], lw=0.7, label=c)
    if truth is not None:
        d = next(iter(logs.values()))
        for i, ax in enumerate(axes):
            ax.plot(d["t"], d[truth][:, i], "k--", lw=0.8, label="true")
    for ax, label in zip(axes, labels, strict=True):
        ax.set_ylabel(label)
    axes[0].legend(fontsize=7, ncol=5)
    axes[0].set_title(title)
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def ch7_claims(rows: list[dict]) -> list[dict]:
    """The Chapter 7 claims (part ``"ch7"`` of :mod:`aerialftc.studies.claims`, the one
    table) decided on these flight rows: id, section, statement, the thesis's wording, how it
    is measured, what was measured and the verdict."""
    from aerialftc.studies.claims import all_claims

    out = []
    for c in all_claims():
        if c.part != "ch7":
            continue
        v = c.verdict({"ch7": {"rows": rows}})
        out.append({"id": c.id, "section": c.section, "statement": c.statement,
                    "thesis": c.thesis, "measure": c.measure, "measured": v.measured,
                    "status": v.status, "seeds": list(v.seeds) or [v.status],
                    "evidence": [e.as_dict() for e in v.evidence]})  # fmt: skip
    return out


def not_flown_after_fault(rows: list[dict]) -> list[str]:
    """The flights of ``rows`` that end before their fault (``duration <= t_fault``)."""
    return [f"{r['experiment']} {r['controller']}" for r in rows
            if r.get("duration") is not None and r["duration"] <= r["t_fault"]]  # fmt: skip


def add_ch7_arguments(kinds) -> None:
    """Declare ``aerialftc study ch7``."""
    p = kinds.add_parser("ch7", help="Ch 7 hover-with-fault experiments (Crazyflie structure)")
    p.add_argument("--out", help="output directory (default runs/study-ch7-TIME); resumable")
    p.add_argument("--set", action="append", choices=tuple(SETS), dest="sets",
                   help="experiment set (repeatable; default thesis)")  # fmt: skip
    p.add_argument("--duration", type=float, help="override every flight's duration (s)")
    p.add_argument("--workers", type=int, default=1, help="flights in parallel (default 1)")
    p.add_argument("--quiet", action="store_true", help="no progress output")


def cmd_ch7(args) -> int:
    """Run ``study ch7``; 0 when every flight completed, else 1."""
    from aerialftc.errors import UsageError

    if args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    if args.duration is not None and not (args.duration > 0 and np.isfinite(args.duration)):
        raise UsageError(f"--duration must be positive, got {args.duration}")
    from aerialftc.studies.checks import check_outputs

    try:  # before anything is flown or written
        out = check_outputs(out=args.out,
                            default=f"runs/study-ch7-{time.strftime('%Y%m%d-%H%M%S')}")
    except ValueError as err:
        raise UsageError(str(err).splitlines()[0]) from None
    rows = run_ch7(out, tuple(args.sets or ("thesis",)), workers=args.workers,
                   duration=args.duration, progress=not args.quiet)  # fmt: skip
    if not args.quiet:
        print((out / "ch7.md").read_text(), end="")
        early = not_flown_after_fault(rows)
        if early:
            print(f"{len(early)} of {len(rows)} flights end before their fault (at "
                  f"{rows[0]['t_fault']:g} s, --duration {rows[0]['duration']:g} s): nothing "
                  "is flown after the onset, so their comparisons are not run")  # fmt: skip
        for c in json.loads((out / "claims.json").read_text()):
            print(f"{c['id']}: {c['status']} ({c['measured']})")
        print(f"written to {out}")
    return 0 if all(r["status"] == "completed" for r in rows) else 1


__all__ = ["Experiment", "SETS", "add_ch7_arguments", "ch7_claims", "cmd_ch7",
           "experiment_scenario", "fly_one", "not_flown_after_fault", "run_ch7",
           "settings_key"]  # fmt: skip
