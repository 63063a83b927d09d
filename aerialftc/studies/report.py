"""``aerialftc report``: the thesis's experiments rerun from scratch, every claim beside its number.

``aerialftc report --out DIR [--quick] [--workers N | --scheduler ADDRESS] [--only PART ...]``
runs the report's parts (:data:`PARTS`, one per thesis experiment), decides every claim of
:mod:`aerialftc.studies.claims` on their results and writes

* ``DIR/report.html``: one self-contained page (figures embedded): the claims table first
  (claim, thesis section, the thesis's statement and number, what was measured, holds / partly /
  does not hold, a link to the evidence), then a section per part with its tables and figures,
  the environment, the package versions and the wall time of each part;
* ``DIR/report.md``: the same in Markdown (figures linked);
* ``DIR/report.json``: the verdicts and the part records, for scripts;
* ``DIR/PART/``: every part's own study folder (run directories, CSV, figures) and
  ``DIR/PART/part.json``, its record.

Resuming. A part's record holds the digest of its inputs: its settings (budgets, seeds) and the
package's source. A finished part whose digest is unchanged is reused as it stands; an
interrupted one (record "running" with the same digest) continues, its tuning runs resumed from
their stores; a part whose inputs changed is flown again from an empty folder. ``--only`` runs
the named parts; the page still shows every other part that has a current record in ``DIR``.

``--quick`` shrinks every budget (shorter logs, fewer flights and evaluations, one seed) for a
smoke run; its digest differs from the full run's, and the page says it is a quick run.
"""

from __future__ import annotations

import base64
import hashlib
import html
import json
import os
import platform
import shutil
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aerialftc.studies.claims import FAILS, HOLDS, NOT_RUN, PARTLY, Verdict, all_claims

PACKAGE_DIR = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Budget:
    """How a report runs: quick or full, and where its tuning evaluations go."""

    quick: bool = False
    workers: int = 1
    scheduler: str | None = None
    log: Callable[[str], None] = print


@dataclass(frozen=True)
class Part:
    """One experiment of the report.

    ``settings(quick)`` returns the JSON-able inputs that decide reuse; ``run(folder, settings,
    budget)`` writes the part's study folder and returns its results: a JSON-able dict read by
    the claims, with optional ``tables`` (``[{"title", "columns", "rows"}]``) and ``figures``
    (paths relative to the folder) for the page.
    """

    name: str
    chapter: str
    title: str
    settings: Callable[[bool], dict]
    run: Callable[[Path, dict, Budget], dict]


# -- helpers -------------------------------------------------------------------------------------
def _jsonable(x):
    """Numbers as plain floats (non-finite ones as None), arrays as lists, tuples as lists."""
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, bool | np.bool_):
        return bool(x)
    if isinstance(x, int | np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        return float(x) if np.isfinite(x) else None
    return x


def _write_json(path: Path, data) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(_jsonable(data), indent=2, allow_nan=False) + "\n")
    os.replace(tmp, path)


def source_digest(root: Path = PACKAGE_DIR) -> str:
    """SHA-256 of the package's sources (Python files, shipped scenarios and models)."""
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.is_file() and p.suffix in (".py", ".toml", ".npz") and "__pycache__" not in p.parts:
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()


def _digest(settings: dict, code: str) -> str:
    blob = json.dumps({"settings": _jsonable(settings), "code": code}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _table(title: str, rows: list[dict], columns) -> dict:
    return {
        "title": title,
        "columns": list(columns),
        "rows": [[r.get(c) for c in columns] for r in rows],
    }


# -- Ch 2.6: system identification round trip ------------------------------------------------------
def _sysid_settings(quick: bool) -> dict:
    return {
        "vehicles": ["CRAZYFLIE", "CRAZYFLIE_AM"],
        "flight_s": 3.0 if quick else 8.0,
        "rotor_seed": 7,
        "flight_seed": 11,
    }


def _run_sysid(folder: Path, s: dict, budget: Budget) -> dict:
    from aerialftc.sysid.flight import fit_flight, plot_flight_fit, read_flight_log
    from aerialftc.sysid.generate import generate_flight_log, generate_rotor_log
    from aerialftc.sysid.rotor import fit_rotor, plot_rotor_fit, read_rotor_log
    from aerialftc.systems.reference_model import lumped_mass_properties
    from aerialftc.vehicles import vehicle_by_name

    params, rows, figures = {}, [], []
    for name in s["vehicles"]:
        v = vehicle_by_name(name)
        d = folder / name
        d.mkdir(parents=True, exist_ok=True)
        rlog = read_rotor_log(generate_rotor_log(v, d / "rotor.csv", seed=s["rotor_seed"]))
        rotor = fit_rotor(rlog)
        flog_path = generate_flight_log(v, d / "flight.csv", s["flight_seed"], s["flight_s"])
        flog = read_flight_log(flog_path)
        fit = fit_flight(flog, v.mass, v.l_f, rotor)
        (d / "rotor.json").write_text(json.dumps(rotor.to_json_dict(), indent=2) + "\n")
        (d / "flight.json").write_text(json.dumps(fit.to_json_dict(), indent=2) + "\n")
        plots = plot_rotor_fit(rotor, rlog, d) + plot_flight_fit(fit, flog, d)
        figures += [str(p.relative_to(folder)) for p in plots[:1]]
        _, _, I_S = lumped_mass_properties(v)  # the truth of an AM: the arm at rest (2.19-2.27)
        truth = {
            "T_c_up": v.T_c_up,
            "T_c_down": v.T_c_down,
            "k": v.k,
            "c_Q": v.c_Q,
            "I_xx": I_S[0, 0],
            "I_yy": I_S[1, 1],
            "I_zz": I_S[2, 2],
        }
        est = {
            "T_c_up": (rotor.T_c_up, rotor.T_c_up_ci),
            "T_c_down": (rotor.T_c_down, rotor.T_c_down_ci),
        }
        for j, (c, ci) in enumerate(zip(rotor.pwm_coeffs, rotor.pwm_coeffs_ci, strict=True)):
            key = f"pwm_a{len(rotor.pwm_coeffs) - 1 - j}"
            truth[key] = v.pwm_map.coeffs[j]
            est[key] = (c, ci)
        for key in ("k", "c_Q", "I_xx", "I_yy", "I_zz"):
            est[key] = (getattr(fit, key), getattr(fit, key + "_ci"))
        params[name] = {}
        for key, (value, ci) in est.items():
            p = {"true": float(truth[key]), "estimate": float(value), "ci": [float(c) for c in ci]}
            params[name][key] = p
            rows.append(
                {
                    "vehicle": name,
                    "parameter": key,
                    **p,
                    "error_%": 100 * abs(p["estimate"] - p["true"]) / abs(p["true"]),
                    "inside_ci": p["ci"][0] <= p["true"] <= p["ci"][1],
                }
            )
    for r in rows:
        r["ci"] = f"[{r['ci'][0]:.5g}, {r['ci'][1]:.5g}]"
    columns = ("vehicle", "parameter", "true", "estimate", "ci", "error_%", "inside_ci")
    return {
        "parameters": params,
        "tables": [_table("Identified against true parameters", rows, columns)],
        "figures": figures,
    }


# -- Ch 3.4.5 and Ch 4.5: the chattering studies ------------------------------------------------
def _chatter_settings(scenario: str, window_study: bool):
    def settings(quick: bool) -> dict:
        return {"scenario": scenario, "window_study": window_study}

    return settings


def _run_chatter(folder: Path, s: dict, budget: Budget) -> dict:
    from aerialftc.scenario import load_scenario
    from aerialftc.studies.chatter import INDEX_COLUMNS, fly_study, pitch_signals, write_study

    flights = fly_study(load_scenario(s["scenario"]))
    out = write_study(folder, flights, window_study=s["window_study"])
    info = out["summary"]["flights"]
    for entry, fl in zip(info, flights, strict=True):
        entry["max_abs_u"] = float(np.abs(pitch_signals(fl.log, fl.scenario)["u"]).max())
    bad = [f"{f['controller']}: {f['status']}" for f in info if f["status"] != "completed"]
    if bad:
        raise RuntimeError("flights did not complete: " + ", ".join(bad))
    shown = ("controller", "IAE", "ITAE", "IACI", "IFAP", "IAP", "IFAFA", "IAFA")
    figures = sorted(p.name for p in folder.glob("fig*.png"))
    return {
        "rows": out["rows"],
        "error_rows": out["error_rows"],
        "window_rows": out["window_rows"] or [],
        "flights": info,
        "ranking_high_to_low": out["summary"]["ranking_high_to_low"],
        "tables": [
            _table("Pitch-DoF indices (actual U3)", out["rows"], shown),
            _table(
                "Error indices per span",
                out["error_rows"],
                ("controller", "span", "IAE", "ITAE", "ISE", "ITSE"),
            ),
            _table(
                "Flights",
                info,
                ("controller", "status", "wall_time_s", "max_abs_pitch_error", "max_abs_u"),
            ),
        ],
        "figures": figures,
        "all_columns": list(INDEX_COLUMNS),
    }


# -- Ch 5: MOPSO against NSGA-II (Table 5.4) -----------------------------------------------------
TABLE_5_4 = (  # label, algorithm, population, generations (Table 5.4)
    ("MOPSO_1", "mopso", 50, 120),
    ("MOPSO_2", "mopso", 50, 80),
    ("MOPSO_3", "mopso", 25, 120),
    ("MOPSO_4", "mopso", 25, 80),
    ("MOGA_1", "nsga2", 400, 15),
    ("MOGA_2", "nsga2", 400, 10),
    ("MOGA_3", "nsga2", 200, 15),
    ("MOGA_4", "nsga2", 200, 10),
)
QUICK_LAYOUTS = (("MOPSO_q", "mopso", 20, 10), ("MOGA_q", "nsga2", 40, 5))


def _tuning_settings(quick: bool) -> dict:
    return {
        "scenario": "quad-tuning",
        "engine": "fast",
        "layouts": [list(x) for x in (QUICK_LAYOUTS if quick else TABLE_5_4)],
        "seeds": [0] if quick else [0, 1, 2],
    }


def _run_tuning(folder: Path, s: dict, budget: Budget) -> dict:
    from aerialftc.scenario import load_scenario
    from aerialftc.tuning.runner import normalised_hypervolume, tune

    scenario = load_scenario(s["scenario"])
    spread = scenario.tuning.get("initial_spread")
    runs, fronts = [], []
    for label, algorithm, pop, gens in s["layouts"]:
        for seed in s["seeds"]:
            d = folder / f"{label}-seed{seed}"
            record = d / "record.json"
            if not record.is_file():
                resume = (d / "run.json").is_file()
                if not resume and d.exists():
                    shutil.rmtree(d)  # a run that never wrote its settings: start again
                budget.log(f"  {label} seed {seed}: {algorithm} {pop} x {gens}")
                r = tune(
                    scenario,
                    algorithm=algorithm,
                    pop=pop,
                    gens=gens,
                    seed=seed,
                    out_dir=d,
                    resume=resume,
                    initial_spread=spread,
                    engine=s["engine"],
                    workers=budget.workers,
                    scheduler=budget.scheduler,
                )
                labels = json.loads((d / "run.json").read_text())["obj_labels"]
                _write_json(
                    record,
                    {
                        "wall_time_s": r.wall_time_s if not resume else None,
                        "evaluations": r.n_eval,
                        "F": r.F,
                        "labels": labels,
                    },
                )
            rec = json.loads(record.read_text())
            F = np.asarray(rec["F"], float).reshape(-1, len(rec["labels"]))
            fronts.append(F)
            ifap = {
                lab.split("_", 1)[1]: float(F[:, j].min()) if len(F) else None
                for j, lab in enumerate(rec["labels"])
                if lab.startswith("IFAP_")
            }
            runs.append(
                {
                    "layout": label,
                    "algorithm": algorithm,
                    "pop": pop,
                    "gens": gens,
                    "seed": seed,
                    "evaluations": rec["evaluations"],
                    "wall_time_s": rec["wall_time_s"],
                    "front_size": len(F),
                    "front_min_ifap": ifap,
                    "labels": rec["labels"],
                }
            )
    # one normalisation for every front, so that hypervolumes compare across runs
    labels = runs[0]["labels"]
    allF = np.vstack([F for F in fronts if len(F)]) if any(len(F) for F in fronts) else None
    n_obj_per_dof = len(scenario.tuning.get("objectives", ("IAE", "ISCI", "IFAP")))
    groups = [np.arange(k, k + n_obj_per_dof) for k in range(0, len(labels), n_obj_per_dof)]
    for r, F in zip(runs, fronts, strict=True):
        r["hypervolume"] = (
            normalised_hypervolume(F, allF.min(axis=0), allF.max(axis=0), groups=groups)
            if allF is not None and len(F)
            else 0.0
        )
        del r["labels"]
    columns = (
        "layout",
        "algorithm",
        "pop",
        "gens",
        "seed",
        "evaluations",
        "wall_time_s",
        "front_size",
        "hypervolume",
    )
    return {
        "runs": runs,
        "tables": [_table("Table 5.4 on this machine", runs, columns)],
        "figures": [],
    }


# -- Ch 7.3.4: the neural FDD structures ---------------------------------------------------------
def _fdd_settings(quick: bool) -> dict:
    return {
        "scenario": "sample-mission",
        "train_flights": 6 if quick else 16,
        "test_flights": 4 if quick else 10,
        "duration": 4.0,
        "epochs": 20 if quick else 60,
        "networks": ["feedforward"] if quick else ["feedforward", "cascade"],
        "algorithms": ["lm", "br"],
    }


def _run_fdd(folder: Path, s: dict, budget: Budget) -> dict:
    from aerialftc.fdd import STRUCTURES
    from aerialftc.fdd import evaluate as ev
    from aerialftc.fdd.data import FddDataset
    from aerialftc.fdd.generate import generate_dataset
    from aerialftc.scenario import load_scenario

    base = load_scenario(s["scenario"])
    data = {}
    for which, n, seed in (("train", s["train_flights"], 1), ("test", s["test_flights"], 2)):
        path = folder / f"{which}.npz"
        if path.is_file():
            data[which] = FddDataset.load(path)
        else:
            data[which] = generate_dataset(
                base, n, seed=seed, duration=s["duration"], fault_free=max(1, n // 4)
            )
            data[which].save(path)
    cfg = ev.TrainConfig(epochs=s["epochs"])
    rows, _ = ev.compare(
        data["train"],
        data["test"],
        structures=STRUCTURES,
        networks=tuple(s["networks"]),
        algorithms=tuple(s["algorithms"]),
        config=cfg,
    )
    ev.write_csv(rows, folder / "fdd_eval.csv")
    columns = ("structure", "network", "training", "rmse", "delay_s", "false_alarm_rate")
    return {"rows": rows, "tables": [_table("Held-out FDD scores", rows, columns)], "figures": []}


# -- Ch 6.6: the farm survey -----------------------------------------------------------------------
def _farm_settings(quick: bool) -> dict:
    return {"scenario": "farm-coverage"}


def _run_farm(folder: Path, s: dict, budget: Budget) -> dict:
    from aerialftc.diagrams.flight import simulate
    from aerialftc.diagrams.missions import mission_metrics
    from aerialftc.diagrams.report import write_plots, write_summary
    from aerialftc.scenario import load_scenario

    scenario = load_scenario(s["scenario"])
    log = simulate(scenario)
    (folder / "scenario.toml").write_text(scenario.to_toml())
    log.save(folder / "log.npz")
    summary = write_summary(
        folder / "summary.json", log, scenario, **mission_metrics(log, scenario)
    )
    plots = write_plots(folder, log, scenario)
    keys = (
        "status",
        "sim_time_s",
        "wall_time_s",
        "real_time_factor",
        "coverage_fraction",
        "samples_collected",
        "samples_planned",
        "saturation_fraction",
    )
    row = {k: summary.get(k) for k in keys}
    return {
        "summary": {k: summary.get(k) for k in summary if k != "all_indices"},
        "tables": [
            _table(
                "farm-coverage (Table 6.4 gains, AISMC_ph, perfect FDD)",
                [row],
                [k for k in keys if k in summary],
            )
        ],
        "figures": [p.name for p in plots if "field" in p.name or "path" in p.name][:2],
    }


PARTS: tuple[Part, ...] = (
    Part("ch2-sysid", "2.6", "System identification round trip", _sysid_settings, _run_sysid),
    Part(
        "ch3-pitch-step",
        "3.4.5",
        "Pitch step with k1 = 0 (Table 3.1)",
        _chatter_settings("pitch-step", False),
        _run_chatter,
    ),
    Part(
        "ch4-chatter",
        "4.5",
        "Chattering indices and the window study (Table 4.1)",
        _chatter_settings("pitch-chatter", True),
        _run_chatter,
    ),
    Part(
        "ch5-tuning", "5.4-5.5", "MOPSO against NSGA-II (Table 5.4)", _tuning_settings, _run_tuning
    ),
    Part("fdd", "7.3.4", "Neural FDD structures, networks and training", _fdd_settings, _run_fdd),
    Part("ch6-farm", "6.6", "Farm coverage and plant samples", _farm_settings, _run_farm),
)
PART_NAMES = tuple(p.name for p in PARTS)


# -- running -------------------------------------------------------------------------------------
@dataclass
class PartRecord:
    """What ``DIR/PART/part.json`` holds."""

    name: str
    digest: str
    status: str  # "running", "done", "failed"
    settings: dict
    results: dict | None = None
    wall_time_s: float | None = None
    error: str | None = None
    finished: str | None = None
    quick: bool = False
    extra: dict = field(default_factory=dict)

    @classmethod
    def read(cls, path: Path) -> PartRecord | None:
        try:
            d = json.loads(path.read_text())
            return cls(**d)
        except (OSError, ValueError, TypeError):
            return None

    def write(self, path: Path) -> None:
        _write_json(path, self.__dict__)


def run_report(
    out,
    *,
    quick: bool = False,
    only=None,
    workers: int = 1,
    scheduler: str | None = None,
    log=print,
) -> dict:
    """Run (or resume) the report into ``out``; returns ``report.json``'s content.

    Parameters
    ----------
    out : path of the report folder (made if missing).
    quick : reduced budgets (a smoke run).
    only : part names to run (default all); others are shown from their current records.
    workers, scheduler : where tuning evaluations run (local processes or a Dask scheduler).
    log : called with one progress line at a time.
    """
    only = tuple(only) if only else PART_NAMES
    unknown = [n for n in only if n not in PART_NAMES]
    if unknown:
        raise ValueError(
            f"--only: unknown part(s) {', '.join(unknown)}; parts: {', '.join(PART_NAMES)}"
        )
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"--workers must be an integer >= 1, got {workers!r}")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out: {out} exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    budget = Budget(quick, workers, scheduler, log)
    code = source_digest()
    wall0 = time.perf_counter()
    records = {}
    for part in PARTS:
        settings = part.settings(quick)
        digest = _digest(settings, code)
        folder = out / part.name
        path = folder / "part.json"
        old = PartRecord.read(path)
        if old is not None and old.digest == digest and old.status == "done":
            records[part.name] = old
            if part.name in only:
                log(f"{part.name}: reused (inputs unchanged)")
            continue
        if part.name not in only:
            continue
        if old is None or old.digest != digest:
            if folder.exists():
                shutil.rmtree(folder)  # inputs changed: nothing in it can be trusted
        folder.mkdir(parents=True, exist_ok=True)
        rec = PartRecord(part.name, digest, "running", settings, quick=quick)
        rec.write(path)
        log(f"{part.name}: {part.title} ...")
        t0 = time.perf_counter()
        try:
            rec.results = _jsonable(part.run(folder, settings, budget))
            rec.status = "done"
        except KeyboardInterrupt:
            raise
        except Exception as err:  # a failed part is reported, the others still run
            rec.status = "failed"
            rec.error = f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"
            (folder / "error.txt").write_text(traceback.format_exc())
        rec.wall_time_s = time.perf_counter() - t0
        rec.finished = time.strftime("%Y-%m-%d %H:%M:%S")
        rec.write(path)
        records[part.name] = rec
        log(
            f"{part.name}: {rec.status} in {rec.wall_time_s:.0f} s"
            + (f" ({rec.error})" if rec.error else "")
        )
    report = _decide(records, quick, time.perf_counter() - wall0)
    _write_json(out / "report.json", report)
    (out / "report.md").write_text(render_markdown(report, records))
    (out / "report.html").write_text(render_html(report, records, out))
    return report


def _decide(records: dict, quick: bool, wall: float) -> dict:
    results = {n: r.results for n, r in records.items() if r.status == "done"}
    claims = []
    for c in all_claims():
        rec = records.get(c.part)
        if rec is not None and rec.status == "failed":
            v = Verdict(f"part failed: {rec.error}", NOT_RUN)
        else:
            try:
                v = c.verdict(results)
            except (KeyError, ValueError, ZeroDivisionError, TypeError) as err:
                v = Verdict(
                    f"cannot decide from the results ({type(err).__name__}: {err})", NOT_RUN
                )
        claims.append(
            {
                "id": c.id,
                "section": c.section,
                "statement": c.statement,
                "thesis": c.thesis,
                "measure": c.measure,
                "part": c.part,
                "test": c.test,
                "measured": v.measured,
                "verdict": v.status,
            }
        )
    counts = {s: sum(c["verdict"] == s for c in claims) for s in (HOLDS, PARTLY, FAILS, NOT_RUN)}
    return {
        "quick": quick,
        "wall_time_s": wall,
        "generated": time.strftime("%Y-%m-%d %H:%M:%S"),
        "counts": counts,
        "claims": claims,
        "environment": environment(),
        "parts": {
            n: {
                "status": r.status,
                "wall_time_s": r.wall_time_s,
                "quick": r.quick,
                "error": r.error,
                "finished": r.finished,
            }
            for n, r in records.items()
        },
    }


def environment() -> dict:
    """Machine, Python and the versions of the packages the results depend on."""
    from importlib import metadata

    versions = {}
    for name in ("aerialftc", "drake", "numpy", "scipy", "numba", "pymoo", "torch", "matplotlib"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "versions": versions,
    }


# -- rendering -----------------------------------------------------------------------------------
def _cell(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return "" if v is None else str(v)


def render_markdown(report: dict, records: dict) -> str:
    """``report.md``: claims table, then each part's tables, figures (linked), environment."""
    lines = [
        "# aerialftc report" + (" (quick run: reduced budgets)" if report["quick"] else ""),
        "",
        f"Generated {report['generated']}; wall time {report['wall_time_s']:.0f} s; "
        + ", ".join(f"{n} {s}" for s, n in report["counts"].items()),
        "",
        "## Claims",
        "",
        "| claim | section | thesis | measured | verdict | evidence |",
        "|---|---|---|---|---|---|",
    ]
    for c in report["claims"]:
        lines.append(
            f"| {c['statement']} | {c['section']} | {c['thesis']} | {c['measured']} | "
            f"**{c['verdict']}** | [{c['part']}]({c['part']}/) |"
        )
    for part in PARTS:
        rec = records.get(part.name)
        lines += ["", f"## {part.chapter} {part.title} (`{part.name}`)", ""]
        if rec is None:
            lines.append("Not run.")
            continue
        lines.append(
            f"Status {rec.status}; {rec.wall_time_s or 0:.0f} s"
            + ("; quick budgets" if rec.quick else "")
            + (f"; error: {rec.error}" if rec.error else "")
        )
        for t in (rec.results or {}).get("tables", []):
            lines += [
                "",
                f"**{t['title']}**",
                "",
                "| " + " | ".join(t["columns"]) + " |",
                "|" + "---|" * len(t["columns"]),
            ]
            lines += ["| " + " | ".join(_cell(v) for v in row) + " |" for row in t["rows"]]
        for f in (rec.results or {}).get("figures", []):
            lines += ["", f"![{f}]({part.name}/{f})"]
    env = report["environment"]
    lines += [
        "",
        "## Environment",
        "",
        f"Python {env['python']} on {env['platform']}, {env['cpus']} CPUs",
        "",
    ]
    lines += [f"- {k} {v}" for k, v in env["versions"].items()]
    return "\n".join(lines) + "\n"


_CSS = """body{font-family:sans-serif;margin:2em;max-width:1200px}table{border-collapse:collapse;
margin:1em 0}td,th{border:1px solid #bbb;padding:4px 8px;vertical-align:top;font-size:14px}
th{background:#eee}.holds{background:#cfc}.partly{background:#ffd}.fails{background:#fcc}
.notrun{background:#ddd}img{max-width:100%;border:1px solid #ccc;margin:.5em 0}
.banner{background:#ffd;padding:.5em;border:1px solid #cc9}"""
_CLASS = {HOLDS: "holds", PARTLY: "partly", FAILS: "fails", NOT_RUN: "notrun"}


def render_html(report: dict, records: dict, out: Path) -> str:
    """``report.html``: one page, every figure embedded as a data URI."""
    e = html.escape
    body = ["<h1>aerialftc report</h1>"]
    if report["quick"]:
        body.append(
            '<p class="banner">Quick run: reduced budgets (a smoke run, not the '
            "thesis's budgets).</p>"
        )
    body.append(
        f"<p>Generated {e(report['generated'])}; wall time "
        f"{report['wall_time_s']:.0f} s; "
        + ", ".join(f"{n} {e(s)}" for s, n in report["counts"].items())
        + "</p>"
    )
    body.append(
        '<h2 id="claims">Claims</h2><table id="claims-table"><tr><th>claim</th>'
        "<th>section</th><th>thesis</th><th>measured</th><th>verdict</th>"
        "<th>evidence</th></tr>"
    )
    for c in report["claims"]:
        body.append(
            f"<tr><td>{e(c['statement'])}<br><small><code>{e(c['id'])}</code>; "
            f"{e(c['measure'])}</small></td><td>{e(c['section'])}</td><td>{e(c['thesis'])}</td>"
            f'<td>{e(c["measured"])}</td><td class="{_CLASS[c["verdict"]]}">{e(c["verdict"])}'
            f'</td><td><a href="#{e(c["part"])}">{e(c["part"])}</a> '
            f'(<a href="{e(c["part"])}/">folder</a>)</td></tr>'
        )
    body.append("</table>")
    for part in PARTS:
        rec = records.get(part.name)
        body.append(f'<h2 id="{e(part.name)}">{e(part.chapter)} {e(part.title)}</h2>')
        if rec is None:
            body.append("<p>Not run.</p>")
            continue
        body.append(
            f"<p>Status {e(rec.status)}; {rec.wall_time_s or 0:.0f} s"
            + ("; quick budgets" if rec.quick else "")
            + (f"; error: {e(rec.error)}" if rec.error else "")
            + "</p>"
        )
        for t in (rec.results or {}).get("tables", []):
            body.append(
                f"<h3>{e(t['title'])}</h3><table><tr>"
                + "".join(f"<th>{e(c)}</th>" for c in t["columns"])
                + "</tr>"
            )
            for row in t["rows"]:
                body.append("<tr>" + "".join(f"<td>{e(_cell(v))}</td>" for v in row) + "</tr>")
            body.append("</table>")
        for f in (rec.results or {}).get("figures", []):
            p = out / part.name / f
            if p.is_file():
                data = base64.b64encode(p.read_bytes()).decode()
                body.append(
                    f'<figure><img alt="{e(f)}" src="data:image/png;base64,{data}">'
                    f"<figcaption>{e(f)}</figcaption></figure>"
                )
    env = report["environment"]
    body.append(
        f"<h2>Environment</h2><p>Python {e(env['python'])} on {e(env['platform'])}, "
        f"{env['cpus']} CPUs</p><ul>"
        + "".join(f"<li>{e(k)} {e(str(v))}</li>" for k, v in env["versions"].items())
        + "</ul><h2>Wall time per part</h2><ul>"
        + "".join(
            f"<li>{e(n)}: {p['status']}, {p['wall_time_s'] or 0:.0f} s</li>"
            for n, p in report["parts"].items()
        )
        + "</ul>"
    )
    return (
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>aerialftc report</title>"
        f"<style>{_CSS}</style></head><body>" + "\n".join(body) + "</body></html>\n"
    )


# -- command line --------------------------------------------------------------------------------
def add_report_parser(subparsers) -> None:
    """Declare ``aerialftc report``."""
    p = subparsers.add_parser("report", help="rerun the thesis's experiments; claims vs numbers")
    p.add_argument("--out", required=True, help="report folder (resumed if it holds one)")
    p.add_argument("--quick", action="store_true", help="reduced budgets (a smoke run)")
    p.add_argument("--only", nargs="+", metavar="PART", help="parts: " + ", ".join(PART_NAMES))
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=1, help="local processes for tuning")
    g.add_argument("--scheduler", help="Dask scheduler address for tuning")
    p.set_defaults(func=cmd_report)


def cmd_report(args) -> int:
    """0 when every part that ran finished, 1 when one failed; bad arguments exit 2."""
    from aerialftc.errors import UsageError

    try:
        report = run_report(
            args.out,
            quick=args.quick,
            only=args.only,
            workers=args.workers,
            scheduler=args.scheduler,
        )
    except ValueError as err:
        raise UsageError(str(err).splitlines()[0]) from None
    c = report["counts"]
    print(
        f"report: {c[HOLDS]} hold, {c[PARTLY]} partly, {c[FAILS]} do not hold, "
        f"{c[NOT_RUN]} not run; {report['wall_time_s']:.0f} s; "
        f"{Path(args.out) / 'report.html'}"
    )
    failed = [n for n, p in report["parts"].items() if p["status"] == "failed"]
    return 1 if failed else 0
