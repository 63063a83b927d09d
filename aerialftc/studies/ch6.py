"""Chapter 6 reproduced (Ch 6.2–6.5): every SMC tuned by MOPSO, passive and active, compared.

``aerialftc study ch6 --out DIR [--quick] [--workers N | --scheduler ADDRESS]`` tunes each of
the ten sliding-mode controllers on the aerial-manipulator tuning flight of Ch 6.2 (the shipped
``am-tuning`` scenario: LARGE_AM, rise, X leg, a hover with an arm cycle through CLIK, a yaw,
landing, an abrupt 10 % loss on rotor 3; objectives IAE_n, IAE_f, IACI and IFAP for all six
DoFs), once passively (no FDD) and once actively (perfect FDD, Ch 6.4), with MOPSO at the
budgets of Table 6.1: population 20, repository 3,000 and 80–130 generations by the number of
gains tuned per DoF (3 → 80, 4 → 90, … 8 → 130, :func:`table61_generations`). Every run is a
normal tuning run directory (:func:`aerialftc.tuning.runner.tune`), resumable on its own,
evaluated by tune's default engine (the fast engine where it flies the scenario, else the
Drake diagram; ``--engine`` chooses).

From each Pareto front the study picks one member by the thesis's rule (Ch 6.6, 7.2.1: a small
error range by IAE_n and IAE_f first, then low chattering by IFAP, then low control input by
IACI; :data:`aerialftc.tuning.pareto.ORDER_CH6`), flies it through the **Drake diagram** and
writes, in ``DIR``::

    study.json            the study's settings (a rerun with other settings is refused)
    scenario.toml         the scenario tuned
    progress.json         per run: state (tuned / resumed / reused), evaluations flown by the
                          last call, the run's wall time (all its calls)
    tuning/NAME-MODE/     the tuning run directories (MODE: passive, active)
    flights/NAME-MODE/    the picked gains (scenario.toml) flown through Drake: summary.json, log
    comparison.csv / .md  IAE_n, IAE_f, IACI, IFAP per DoF per controller, passive beside active
                          (Drake flights of the picked gains; Ch 6.3–6.5), with the largest
                          relative difference from the tuning engine's objectives of the member
    fronts.csv            per run: front size and the front's minimum of every objective
    gains.csv / .md       the picked gains beside Table 6.4 (AISMC_ph, AISMC_rh, active)
    claims.json / .csv / .md  the Chapter 6 claims (aerialftc.studies.claims, part "ch6")
                          beside the thesis's words: status (holds / partly / does not hold /
                          not run), seeds (per seed) and evidence rows; each compares exactly
                          what its section compares, decided on the Pareto fronts (each
                          front's minimum of the index), "holds in k of N" over the seeds;
                          the picked members' Drake flights and the rows beyond the thesis
                          decide nothing; claims_detail.csv: every comparison
    reaching_laws.csv/.md the reaching laws alone: ISMC's picked gains flown with sgn, tanh
                          (ISMC_h) and sat (ISMC_b), lambda 0.3 (flights/reaching-ISMC-MODE/)
    fig6_IAE_n.png …      the four indices per DoF, controllers side by side, passive and active
    fig6_fronts.png       the Pareto fronts (IAE_f against IFAP and IACI, Z), as Figs 6.8–6.21

An interrupted study resumes where it stopped when run again with the same ``--out``: finished
tuning runs (``run.json`` has its record) and flights (``summary.json``) are reused, an
unfinished run resumes from its checkpoint and stored evaluations. A run whose flights all
failed is finished with an empty front; its row says "no front". A confirmation flight that
cannot load or fly is recorded with status "error".

``--seeds N`` tunes every controller N times (seeds ``--seed`` … ``--seed``+N−1; the k-th
further seed's runs are ``NAME-MODE-seedK``), seed by seed, each run resumable on its own.

``--workers N`` tunes N runs side by side, each in its own process with its kernels on one
thread (the fast engine's population call cannot keep two threads busy; two runs can), and
flies the picked members N at a time; the numbers are those of the sequential study.
``--scheduler`` spreads the evaluations of one run at a time instead.

``--quick`` uses population 8 and 3 generations for every controller (a smoke check).
"""

from __future__ import annotations

import csv
import functools
import json
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from aerialftc.controllers import CONTROLLER_NAMES, PRESETS, controller_spec
from aerialftc.frames import DOF_NAMES
from aerialftc.outputs import write_json
from aerialftc.studies.claims import CH6_SPECS, all_claims, ch6_comparisons

MODES = {"passive": "none", "active": "perfect"}  # mode → fdd (Ch 6.3 passive, 6.4 active)
POP = 20  # Table 6.1, population size (the repository of 3,000 is make_algorithm's MOPSO)
QUICK_POP, QUICK_GENS = 8, 3
INDICES = ("IAE_n", "IAE_f", "IACI", "IFAP")  # Ch 6.2
TABLE_6_4 = {"AISMC_ph": "table6.4/AISMC_ph", "AISMC_rh": "table6.4/AISMC_rh"}  # active FTC
DEFAULT_SCENARIO = "am-tuning"
# floor of the denominator of the engine-agreement column: objectives that vanish (IAE of a DoF
# the mission never moves, ~1e-18) compare absolutely
ENGINE_ATOL = 1e-9


def table61_generations(controller: str) -> int:
    """Table 6.1: 80 generations for 3 gains tuned per DoF, 10 more per further gain (8 → 130)."""
    n = len(controller_spec(controller).tuned)
    return 80 + 10 * (n - 3)


@dataclass(frozen=True)
class StudySettings:
    """What a study is; a resumed study must have the same (``study.json``)."""

    scenario: str = DEFAULT_SCENARIO  # shipped name or TOML path
    controllers: tuple[str, ...] = tuple(CONTROLLER_NAMES)
    modes: tuple[str, ...] = tuple(MODES)
    quick: bool = False
    pop: int | None = None  # override of Table 6.1 / --quick
    gens: int | None = None
    seed: int = 0  # the first seed; seed k of --seeds N is seed + k
    seeds: int = 1  # independent tunings of every controller (--seeds N)
    keep: float = 0.25  # fraction kept by each range stage of the pick
    engine: str | None = None  # tuning engine; None: tune()'s default for the scenario

    def budget(self, controller: str) -> tuple[int, int]:
        """(population, generations) of ``controller``'s runs."""
        pop = QUICK_POP if self.quick else POP
        gens = QUICK_GENS if self.quick else table61_generations(controller)
        return (self.pop or pop, self.gens or gens)

    def as_json(self) -> dict:
        d = asdict(self)
        d["controllers"], d["modes"] = list(self.controllers), list(self.modes)
        return d


@dataclass
class RunRecord:
    """One tuning run of the study and what became of it."""

    controller: str
    mode: str
    state: str  # "tuned" | "resumed" | "reused"
    pop: int
    gens: int
    n_flown: int  # evaluations flown by this call
    wall_time_s: float  # of the run, every call (run.json's record)
    front_size: int

    seed_index: int = 0  # k of --seeds N (the run's seed: settings.seed + k)

    @property
    def key(self) -> str:
        return run_key(self.controller, self.mode, self.seed_index)


def run_key(controller: str, mode: str, k: int = 0) -> str:
    """The run's folder name under tuning/ and flights/: NAME-MODE, NAME-MODE-seedK for the
    k-th further seed (k >= 1), so that a one-seed study keeps its layout."""
    return f"{controller}-{mode}" + (f"-seed{k}" if k else "")


def check_settings(settings: StudySettings):
    """Validate ``settings`` before anything is flown; returns the base scenario.

    ValueError (one line) for an unknown controller or mode, a scenario that does not load, an
    arm motion that cannot be planned (e.g. an end-effector target out of reach), or objectives
    the scenario cannot measure (``_n`` / ``_f`` without a fault inside the flight).
    """
    from aerialftc.diagrams.flight import arm_windows
    from aerialftc.scenario import load_scenario
    from aerialftc.tuning.problem import GainTuningProblem

    bad = [c for c in settings.controllers if c not in CONTROLLER_NAMES]
    if bad or not settings.controllers:
        raise ValueError(
            f"unknown controller {bad[0] if bad else ''!r}; choose from "
            f"{', '.join(CONTROLLER_NAMES)}"
        )
    bad = [m for m in settings.modes if m not in MODES]
    if bad or not settings.modes:
        raise ValueError(f"unknown mode {bad[0] if bad else ''!r}; choose from {', '.join(MODES)}")
    for name, value in (("pop", settings.pop), ("gens", settings.gens),
                        ("seeds", settings.seeds)):  # fmt: skip
        if value is not None and (
            isinstance(value, bool) or not isinstance(value, int) or value < 1
        ):
            raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    base = load_scenario(settings.scenario)
    try:
        arm_windows(base)  # plans the arm motion: an unreachable path is named here
    except ValueError as err:
        raise ValueError(f"{settings.scenario}: mission: {str(err).splitlines()[0]}") from None
    table = {**base.tuning, "objectives": list(base.tuning.get("objectives", INDICES))}
    base = base.replace(tuning=table)
    for mode in settings.modes:
        for c in settings.controllers:
            GainTuningProblem(run_scenario(base, c, mode), c)  # objectives, bounds, fault
    return base


def run_scenario(base, controller: str, mode: str):
    """The scenario of one run: ``base`` with ``controller`` (its default gains) and the FDD."""
    return base.replace(controller=controller, gains={}, gains_preset="", fdd=MODES[mode])


def _record(run: Path) -> dict | None:
    """The run's record in run.json, written when the run has ended (None before)."""
    path = run / "run.json"
    return json.loads(path.read_text()).get("record") if path.is_file() else None


def tune_one(settings, base, controller, mode, out: Path, *, workers=1, scheduler=None, log=None,
             k: int = 0):  # fmt: skip
    """Tune (or resume, or reuse) the run of ``controller`` in ``mode`` with seed
    ``settings.seed + k``; a :class:`RunRecord`.

    A run whose evaluations all failed has an empty front (:class:`EmptyFrontError`); it is
    finished all the same, and the study goes on (its row says "no front").
    """
    from aerialftc.tuning.runner import EmptyFrontError, tune

    run = out / "tuning" / run_key(controller, mode, k)
    pop, gens = settings.budget(controller)
    record = _record(run)
    if record is not None:
        return RunRecord(
            controller, mode, "reused", pop, gens, 0, record["wall_time_total_s"],
            record["front_size"], k,
        )  # fmt: skip
    prefix = f"{controller} {mode}" + (f" seed {settings.seed + k}" if k else "") + ": "
    line = None if log is None else (lambda s: log(prefix + s))
    try:
        if (run / "run.json").is_file():
            state = "resumed"
            result = tune(
                None, out_dir=run, resume=True, workers=workers, scheduler=scheduler, log=line
            )
        else:
            state = "tuned"
            result = tune(
                run_scenario(base, controller, mode),
                controller,
                algorithm="mopso",
                pop=pop,
                gens=gens,
                seed=settings.seed + k,
                out_dir=run,
                workers=workers,
                scheduler=scheduler,
                log=line,
                initial_spread=base.tuning.get("initial_spread"),
                engine=settings.engine,
            )
    except EmptyFrontError as err:
        if log is not None:
            log(prefix + str(err).splitlines()[0])
        result = err.result
    return RunRecord(
        controller, mode, state, pop, gens, result.n_flown,
        result.record["wall_time_total_s"], len(result.F), k,
    )  # fmt: skip


def _tune_task(settings, base, controller, mode, out: str, k: int, verbose: bool):
    """One tuning run in a worker process (:func:`_tune_concurrently`), its numba kernels on
    one thread: the other workers hold the other cores."""
    import numba

    numba.set_num_threads(1)
    log = functools.partial(print, flush=True) if verbose else None
    return tune_one(settings, base, controller, mode, Path(out), workers=1, log=log, k=k)


def _tune_concurrently(settings, base, out: Path, runs, workers: int, verbose: bool, done):
    """The study's tuning runs, ``workers`` at a time, each in its own process on one core.

    Why: the fast engine flies a whole population in one call, spread over the cores by
    ``prange``, so ``--workers`` had nothing to spread within a run; a population of 20 keeps
    two threads only about 1.5x busier than one (the threads wait for the slowest particle
    and the objectives run between the calls), while two single-threaded runs side by side
    use both cores whole (``benchmarks/fast_engine.py am-population``: 0.70 s per population
    on one thread, 0.57 s on two). Every run is the same run as sequentially (its seed, its
    store; the kernels are per particle, so the thread count changes no number). Records come
    back in the study's order; ``done`` is called as each run ends. Drake-engine runs are
    spread the same way (one evaluation at a time in each worker)."""
    from concurrent.futures import as_completed

    from aerialftc.jit import process_pool

    records: list[RunRecord | None] = [None] * len(runs)
    with process_pool(workers) as pool:
        futures = {
            pool.submit(_tune_task, settings, base, c, m, str(out), k, verbose): i
            for i, (k, c, m) in enumerate(runs)
        }
        for fut in as_completed(futures):
            rec = fut.result()
            records[futures[fut]] = rec
            done(rec)
    return records


def fly_picked(gains_path: str, flight_dir: str, objectives, plots: bool) -> dict:
    """Fly a picked scenario through the Drake diagram (a worker's task); its summary dict.

    Writes ``summary.json`` last (atomically), so its presence means the flight is done. The
    summary gains ``objectives``: the tuning objectives of the flight, computed as the tuning
    problem computes them.
    """
    from aerialftc.diagrams.flight import simulate
    from aerialftc.diagrams.missions import mission_metrics
    from aerialftc.diagrams.report import write_plots, write_summary
    from aerialftc.scenario import load_scenario
    from aerialftc.tuning.problem import log_objectives

    out = Path(flight_dir)
    try:
        scenario = load_scenario(gains_path)
        log = simulate(scenario)
    except (ValueError, RuntimeError) as err:  # recorded; the study goes on
        summary = {"status": "error", "message": str(err).splitlines()[0], "wall_time_s": 0.0}
        write_json(out / "summary.json", summary)
        return summary
    log.save(out / "log.npz")
    labels = [f"{o}_{d}" for d in DOF_NAMES for o in objectives]
    values = [None] * len(labels)
    if log.status == "completed":
        F = log_objectives(log, scenario, objectives)
        values = [float(v) if np.isfinite(v) else None for v in F]  # strict JSON
    tmp = out / "summary.json.tmp"
    summary = write_summary(
        tmp, log, scenario, objectives=dict(zip(labels, values, strict=True)),
        **mission_metrics(log, scenario),
    )  # fmt: skip
    if plots:
        write_plots(out, log, scenario)
    os.replace(tmp, out / "summary.json")
    return summary


def _open_study(settings: StudySettings, out: Path, base):
    """Create ``out`` or check that it holds this study; returns the scenario to tune."""
    from aerialftc.scenario import load_scenario

    out.mkdir(parents=True, exist_ok=True)
    path = out / "study.json"
    if path.is_file():
        old = json.loads(path.read_text())
        if old != settings.as_json():
            diff = sorted(k for k in settings.as_json() if old.get(k) != settings.as_json()[k])
            raise ValueError(
                f"{out} holds a study with other settings ({', '.join(diff)}); use another --out"
            )
        return load_scenario(out / "scenario.toml")
    (out / "scenario.toml").write_text(base.to_toml())
    write_json(path, settings.as_json())
    return base


def run_study(settings: StudySettings, out, *, workers: int = 1, scheduler=None, log=None) -> dict:
    """Run (or resume) the study into ``out``; returns the tables (see the module docstring)."""
    from aerialftc.tuning.pareto import ORDER_CH6, pick, read_front
    from aerialftc.tuning.runner import _executor

    out = Path(out)
    base = _open_study(settings, out, check_settings(settings))
    objectives = tuple(base.tuning["objectives"])
    say = log or (lambda s: None)
    progress_path = out / "progress.json"
    progress = json.loads(progress_path.read_text()) if progress_path.is_file() else {}
    runs = [(k, c, m) for k in range(settings.seeds) for c in settings.controllers
            for m in settings.modes]  # fmt: skip

    def done(rec: RunRecord) -> None:
        progress[rec.key] = {**asdict(rec), "key": rec.key}
        write_json(progress_path, progress)
        say(
            f"{rec.key}: {rec.state}, {rec.n_flown} evaluations flown, front of "
            f"{rec.front_size} ({rec.wall_time_s:.0f} s)"
        )

    if workers > 1 and scheduler is None and len(runs) > 1:
        records = _tune_concurrently(settings, base, out, runs, workers, log is not None, done)
    else:
        records = []
        for k, controller, mode in runs:  # seed by seed: a stopped study has whole seeds first
            rec = tune_one(
                settings, base, controller, mode, out, workers=workers, scheduler=scheduler,
                log=log, k=k,
            )  # fmt: skip
            done(rec)
            records.append(rec)
    # pick and fly through Drake
    jobs, picks = [], {}
    for rec in records:
        run, flight = out / "tuning" / rec.key, out / "flights" / rec.key
        var_labels, X, obj_labels, F = read_front(run / "front.csv")
        if len(X) == 0:
            picks[rec.key] = None
            continue
        flight.mkdir(parents=True, exist_ok=True)
        row, _, path = pick(
            run, "thesis", out=flight / "scenario.toml", keep=settings.keep, order=ORDER_CH6
        )
        picks[rec.key] = {
            "row": row,
            "x": dict(zip(var_labels, X[row].tolist(), strict=True)),
            "F": dict(zip(obj_labels, F[row].tolist(), strict=True)),
        }
        if not (flight / "summary.json").is_file():
            jobs.append((str(path), str(flight), objectives, not settings.quick))
    jobs += reaching_law_jobs(out, records, picks, objectives)
    if jobs:
        say(f"flying {len(jobs)} picked gain sets through the Drake diagram")
        executor, client = _executor(workers, scheduler)
        try:
            if executor is None:
                for job in jobs:
                    fly_picked(*job)
            else:
                for fut in [executor.submit(fly_picked, *job) for job in jobs]:
                    fut.result()
        finally:
            if executor is not None:
                executor.shutdown(wait=True)
            if client is not None:
                client.close()
    tables = collect(out, records, picks, objectives, settings)
    write_outputs(out, tables, settings)
    return tables


# -- the reaching laws alone: ISMC's picked gains flown with sgn, tanh and sat ---------------------
REACHING_LAWS = {"ISMC": "sgn", "ISMC_h": "tanh", "ISMC_b": "sat"}


def reaching_law_jobs(out: Path, records, picks, objectives) -> list[tuple]:
    """Flights of ISMC's picked gains (k1, k2, c1, c2 per DoF; the same surface and gains)
    with the tanh (ISMC_h) and saturation (ISMC_b) reaching laws, λ the controllers' default
    (0.3, Table 7.2's continuous λ), into ``flights/reaching-<ISMC key>/<controller>``; the
    ISMC's own flight is its picked member's. Only flights not yet flown."""
    from aerialftc.scenario import load_scenario

    jobs = []
    for rec in records:
        if rec.controller != "ISMC" or picks.get(rec.key) is None:
            continue
        picked = load_scenario(out / "flights" / rec.key / "scenario.toml")
        for law in ("ISMC_h", "ISMC_b"):
            d = out / "flights" / f"reaching-{rec.key}" / law
            if (d / "summary.json").is_file():
                continue
            d.mkdir(parents=True, exist_ok=True)
            same = picked.replace(controller=law, gains=dict(picked.gains), gains_preset="",
                                  name=f"{picked.name}-{law}-same-gains")  # fmt: skip
            (d / "scenario.toml").write_text(same.to_toml())
            jobs.append((str(d / "scenario.toml"), str(d), objectives, False))
    return jobs


def reaching_law_rows(out: Path, records, objectives) -> list[dict]:
    """The same-gain reaching-law table: per ISMC run (mode, seed) the IFAP, IACI and IAE_f of
    each DoF with sgn, tanh and sat on ISMC's picked gains (Drake flights)."""
    rows = []
    for rec in records:
        if rec.controller != "ISMC":
            continue
        dirs = {"ISMC": out / "flights" / rec.key}
        dirs |= {law: out / "flights" / f"reaching-{rec.key}" / law for law in ("ISMC_h", "ISMC_b")}
        for law, d in dirs.items():
            path = d / "summary.json"
            if not path.is_file():
                continue
            summary = json.loads(path.read_text())
            row = {"mode": rec.mode, "seed_index": rec.seed_index, "controller": law,
                   "reaching_law": REACHING_LAWS[law], "status": summary["status"]}  # fmt: skip
            values = summary.get("objectives", {})
            for index in ("IFAP", "IACI", "IAE_f"):
                for dof in DOF_NAMES:
                    row[f"{index}_{dof}"] = values.get(f"{index}_{dof}")
            rows.append(row)
    return rows


# =================================================================================================
# Tables
# =================================================================================================


def collect(out: Path, records, picks, objectives, settings: StudySettings | None = None) -> dict:
    """The study's tables from its run and flight directories; ``verdicts["seeds"]`` the
    claims' inputs per seed: ``front_rows`` (every run: its front's minima, status "no front"
    when it is empty) and ``drake_rows`` (every picked member's Drake flight, crashed or not)."""
    from aerialftc.tuning.pareto import read_front

    seed0 = 0 if settings is None else settings.seed
    comparison, fronts, gains = [], [], []
    for rec in records:
        _, X, obj_labels, F = read_front(out / "tuning" / rec.key / "front.csv")
        fr = {"controller": rec.controller, "mode": rec.mode, "seed": seed0 + rec.seed_index,
              "seed_index": rec.seed_index, "status": "completed" if len(F) else "no front",
              "front_size": len(F)}  # fmt: skip
        minima = {lab: float(F[:, j].min()) for j, lab in enumerate(obj_labels)} if len(F) else {}
        fr.update({lab: minima.get(lab) for lab in obj_labels})
        fronts.append(fr)
        row = {
            "controller": rec.controller,
            "mode": rec.mode,
            "seed": seed0 + rec.seed_index,
            "seed_index": rec.seed_index,
            "status": "no front",
            "front_size": len(F),
            "pick_row": None,
            "evaluations": rec.pop * rec.gens,
            "tune_wall_s": round(rec.wall_time_s, 1),
            "flight_wall_s": None,
            "max_rel_diff_engine": None,
        }
        p = picks.get(rec.key)
        summary_path = out / "flights" / rec.key / "summary.json"
        if p is not None and summary_path.is_file():
            summary = json.loads(summary_path.read_text())
            values = summary.get("objectives", {})
            row.update(
                status=summary["status"],
                pick_row=p["row"],
                flight_wall_s=round(summary["wall_time_s"], 1),
            )
            if summary["status"] == "completed":
                diffs = [
                    abs(values[k] - v) / max(abs(v), ENGINE_ATOL) for k, v in p["F"].items()
                    if values.get(k) is not None
                ]  # fmt: skip
                row["max_rel_diff_engine"] = max(diffs) if diffs else None
            for label in obj_labels:
                row[label] = values.get(label)
            spec = controller_spec(rec.controller)
            for field in spec.tuned:
                gains.append(
                    {"controller": rec.controller, "mode": rec.mode, "gain": field,
                     "seed": seed0 + rec.seed_index}
                    | {d: p["x"][f"{field}_{d}"] for d in DOF_NAMES}
                )  # fmt: skip
        else:
            for label in obj_labels:
                row[label] = None
        comparison.append(row)
    for controller, key in TABLE_6_4.items():
        if any(g["controller"] == controller for g in gains):
            preset = PRESETS[key].gains
            for field in controller_spec(controller).tuned:
                gains.append(
                    {"controller": controller, "mode": "Table 6.4", "gain": field}
                    | {d: float(v) for d, v in zip(DOF_NAMES, getattr(preset, field), strict=True)}
                )
    n_seeds = 1 + max((r.seed_index for r in records), default=0)
    reaching = reaching_law_rows(out, records, objectives)
    verdicts = {"seeds": [
        {"seed": seed0 + k,
         "front_rows": [r for r in fronts if r["seed_index"] == k],
         "drake_rows": [r for r in comparison if r["seed_index"] == k]}
        for k in range(n_seeds)
    ], "reaching_laws": reaching}  # fmt: skip
    return {
        "comparison": comparison,
        "fronts": fronts,
        "gains": gains,
        "verdicts": verdicts,
        "reaching_laws": reaching,
        "objectives": list(objectives),
        "records": records,
    }


def _fmt(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return "–" if not math.isfinite(v) else f"{v:.4g}"
    return str(v)


def _write_csv(path: Path, rows: list[dict]) -> None:
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, keys)
        w.writeheader()
        w.writerows(rows)


def _md_table(header, rows) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_fmt(v) for v in r) + " |" for r in rows]
    return lines


def comparison_markdown(comparison: list[dict], objectives) -> str:
    """One table per index: rows controllers, columns each DoF passive | active (Ch 6.3–6.5)."""
    by = {(r["controller"], r["mode"]): r for r in comparison}
    controllers = list(dict.fromkeys(r["controller"] for r in comparison))
    modes = list(dict.fromkeys(r["mode"] for r in comparison))
    lines = [
        "# Chapter 6: the picked gains of every controller flown through the Drake diagram",
        "",
        "Status, front size and the largest relative difference between the tuning engine's "
        "objectives of the picked member and the Drake flight's:",
        "",
    ]
    header = ["controller", "mode", "status", "front", "evaluations", "tune s", "Δ engine"]
    rows = [
        [r["controller"], r["mode"], r["status"], r["front_size"], r["evaluations"],
         r["tune_wall_s"], r["max_rel_diff_engine"]]
        for r in comparison
    ]  # fmt: skip
    lines += _md_table(header, rows)
    for index in objectives:
        lines += ["", f"## {index}", ""]
        header = ["controller"] + [f"{d} {m}" for d in DOF_NAMES for m in modes]
        rows = [
            [c] + [by.get((c, m), {}).get(f"{index}_{d}") for d in DOF_NAMES for m in modes]
            for c in controllers
        ]
        lines += _md_table(header, rows)
    return "\n".join(lines) + "\n"


_ORDER = {"passive": 0, "active": 1, "Table 6.4": 2}


def gains_markdown(gains: list[dict]) -> str:
    """Per controller: the picked gains per mode (and Table 6.4's where it has them)."""
    lines = ["# Picked gains (thesis rule, Ch 6.6 / 7.2.1) beside Table 6.4", ""]
    for controller in dict.fromkeys(g["controller"] for g in gains):
        lines += [f"## {controller}", ""]
        rows = [
            [g["gain"], g["mode"]] + [g[d] for d in DOF_NAMES]
            for g in sorted(
                (g for g in gains if g["controller"] == controller),
                key=lambda g: (
                    controller_spec(controller).tuned.index(g["gain"]),
                    _ORDER[g["mode"]],
                ),
            )
        ]
        lines += _md_table(["gain", "mode", *DOF_NAMES], rows) + [""]
    return "\n".join(lines)


def ch6_claims() -> list:
    """The claims this study decides (part ``"ch6"`` of :func:`claims.all_claims`)."""
    return [c for c in all_claims() if c.part == "ch6"]


def claim_verdicts(verdicts: dict) -> list[tuple]:
    """[(claim, Verdict), ...]: each Chapter 6 claim decided by its own rule on the study's
    seeds (``verdicts`` as :func:`collect` gives them, the claims' part "ch6")."""
    return [(claim, claim.decide(verdicts)) for claim in ch6_claims()]


def claim_rows(verdicts: dict) -> list[dict]:
    """Rows of claims.csv / claims.json: one per claim, its verdict (decided on the Pareto
    fronts, "holds in k of N" over the seeds), the per-seed statuses and the evidence rows."""
    rows = []
    for claim, v in claim_verdicts(verdicts):
        rows.append({
            "id": claim.id, "section": claim.section, "statement": claim.statement,
            "thesis": claim.thesis, "measured_by": claim.measure, "status": v.status,
            "measured": v.measured, "seeds": list(v.seeds),
            "evidence": [e.as_dict() for e in v.evidence],
        })  # fmt: skip
    return rows


def claims_markdown(rows: list[dict]) -> str:
    from aerialftc.studies.claims import CH6_FRONT_MEASURE

    lines = [
        "# Chapter 6 claims beside the study's numbers",
        "",
        "Each claim compares exactly what its sections compare (aerialftc.studies.claim_rules, "
        "CH6_SPECS), decided on the Pareto fronts: " + CH6_FRONT_MEASURE + ". A run with an "
        "empty front, or a picked member that crashed, loses its comparisons; a controller "
        "not run gives 'not run'. Over N seeds a claim holds when it holds in more than half "
        "of them. The Drake flights of the picked members, the comparisons beyond the thesis "
        "and the reaching laws on the same gains are evidence rows that decide nothing.",
        "",
    ]
    lines += _md_table(
        ["claim", "section", "thesis", "status", "seeds", "measured"],
        [[r["id"], r["section"], r["statement"], r["status"], ", ".join(r["seeds"]),
          r["measured"]] for r in rows],
    )  # fmt: skip
    lines += ["", "## Evidence", ""]
    for r in rows:
        lines.append(f"- **{r['id']}**: {r['status']} ({r['measured']})")
        for e in r["evidence"]:
            tag = "" if e["decides"] else " (decides nothing)"
            lines.append(f"  - {e['label']}{tag}: {e['status']}; {e['measured']}")
    return "\n".join(lines) + "\n"


def reaching_law_markdown(rows: list[dict]) -> str:
    """The same-gain reaching-law table: IFAP per DoF of sgn, tanh and sat on ISMC's gains."""
    lines = ["# The reaching laws alone: ISMC's picked gains flown with sgn, tanh and sat", "",
             "Drake flights; ISMC_h and ISMC_b take ISMC's picked k1, k2, c1, c2 and the "
             "default lambda 0.3.", ""]  # fmt: skip
    header = ["mode", "seed", "controller", "law", "status"] + [f"IFAP {d}" for d in DOF_NAMES]
    lines += _md_table(header, [[r["mode"], r["seed_index"], r["controller"], r["reaching_law"],
                                 r["status"]] + [r.get(f"IFAP_{d}") for d in DOF_NAMES]
                                for r in rows])  # fmt: skip
    return "\n".join(lines) + "\n"


def write_outputs(out: Path, tables: dict, settings: StudySettings) -> None:
    """CSV, Markdown and figures of the study (module docstring)."""
    objectives = tables["objectives"]
    _write_csv(out / "comparison.csv", tables["comparison"])
    (out / "comparison.md").write_text(comparison_markdown(tables["comparison"], objectives))
    _write_csv(out / "fronts.csv", tables["fronts"])
    _write_csv(out / "gains.csv", tables["gains"])
    (out / "gains.md").write_text(gains_markdown(tables["gains"]))
    rows = claim_rows(tables["verdicts"])
    write_json(out / "claims.json", rows)
    _write_csv(out / "claims.csv", [
        {**r, "seeds": " ".join(s.replace(" ", "_") for s in r["seeds"]),
         "evidence": " | ".join(f"{e['label']}: {e['status']}; {e['measured']}"
                                for e in r["evidence"])} for r in rows])  # fmt: skip
    (out / "claims.md").write_text(claims_markdown(rows))
    if tables["reaching_laws"]:
        _write_csv(out / "reaching_laws.csv", tables["reaching_laws"])
        (out / "reaching_laws.md").write_text(reaching_law_markdown(tables["reaching_laws"]))
    detail = []
    for seed in tables["verdicts"]["seeds"]:
        for source in ("front_rows", "drake_rows"):
            for claim in ch6_claims():
                spec = CH6_SPECS[claim.id]
                for beyond in (False, True):
                    for c in ch6_comparisons(spec, seed[source], beyond):
                        detail.append({
                            "claim": claim.id, "seed": seed["seed"],
                            "source": source.split("_")[0], **c,
                            "candidate": " ".join(c["candidate"]),
                            "reference": " ".join(c["reference"]),
                        })  # fmt: skip
    _write_csv(out / "claims_detail.csv", detail)
    plot_indices(out, [r for r in tables["comparison"] if r["seed_index"] == 0], objectives)
    plot_fronts(out / "fig6_fronts.png", out, [r for r in tables["records"] if r.seed_index == 0])


def plot_indices(out: Path, comparison: list[dict], objectives) -> list[Path]:
    """fig6_INDEX.png: per DoF, the Drake-flight index of each controller, passive and active."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    controllers = list(dict.fromkeys(r["controller"] for r in comparison))
    modes = list(dict.fromkeys(r["mode"] for r in comparison))
    by = {(r["controller"], r["mode"]): r for r in comparison}
    paths = []
    x = np.arange(len(controllers))
    width = 0.8 / max(1, len(modes))
    for index in objectives:
        fig, axes = plt.subplots(2, 3, figsize=(15, 7), squeeze=False)
        for k, dof in enumerate(DOF_NAMES):
            ax = axes[k // 3, k % 3]
            for j, mode in enumerate(modes):
                vals = [by.get((c, mode), {}).get(f"{index}_{dof}") for c in controllers]
                vals = [np.nan if v is None else v for v in vals]
                ax.bar(x + (j - (len(modes) - 1) / 2) * width, vals, width, label=mode)
            ax.set_title(f"{index}, {dof}")
            ax.set_xticks(x, controllers, rotation=60, fontsize=7)
            if k == 0:
                ax.legend(fontsize=7)
        fig.suptitle(f"{index} of the picked gains, Drake flights")
        fig.tight_layout()
        path = out / f"fig6_{index}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        paths.append(path)
    return paths


def plot_fronts(path: Path, out: Path, records, dof: str = "Z") -> Path:
    """IAE_f against IFAP and against IACI of ``dof`` over every run's front (Figs 6.8–6.21)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from aerialftc.tuning.pareto import read_front

    modes = list(dict.fromkeys(r.mode for r in records))
    fig, axes = plt.subplots(len(modes), 2, figsize=(11, 4.5 * len(modes)), squeeze=False)
    for i, mode in enumerate(modes):
        for rec in (r for r in records if r.mode == mode):
            _, _, labels, F = read_front(out / "tuning" / rec.key / "front.csv")
            if not len(F) or f"IAE_f_{dof}" not in labels:
                continue
            col = {lab: j for j, lab in enumerate(labels)}
            for ax, other in zip(axes[i], ("IFAP", "IACI"), strict=True):
                if f"{other}_{dof}" in col:
                    ax.scatter(
                        F[:, col[f"IAE_f_{dof}"]], F[:, col[f"{other}_{dof}"]], s=8,
                        label=rec.controller,
                    )  # fmt: skip
        for ax, other in zip(axes[i], ("IFAP", "IACI"), strict=True):
            ax.set_xlabel(f"IAE_f {dof}")
            ax.set_ylabel(f"{other} {dof}")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_title(f"Pareto fronts, {mode}")
        axes[i, 0].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


# =================================================================================================
# Command line
# =================================================================================================


def add_ch6_arguments(kinds) -> None:
    """Declare ``aerialftc study ch6`` under the ``study`` sub-parsers."""
    p = kinds.add_parser(
        "ch6", help="Ch 6.2-6.5: every SMC tuned by MOPSO, passive and active, compared"
    )
    p.add_argument("--out", help="study directory (default runs/study-ch6-TIME); rerun to resume")
    p.add_argument("--quick", action="store_true", help="population 8, 3 generations per run")
    p.add_argument("--scenario", default=DEFAULT_SCENARIO, help="a shipped scenario or TOML")
    p.add_argument("--controllers", nargs="+", help="subset (default: the ten SMCs)")
    p.add_argument("--modes", nargs="+", help="subset of passive, active (default both)")
    p.add_argument("--pop", type=int, help="population of every run (overrides Table 6.1)")
    p.add_argument("--gens", type=int, help="generations of every run (overrides Table 6.1)")
    p.add_argument("--seed", type=int, default=0, help="seed of every run (default 0)")
    p.add_argument("--seeds", type=int, default=1,
                   help="tune every controller N times (seeds SEED..SEED+N-1); each claim "
                        "is then 'holds in k of N' (default 1)")  # fmt: skip
    p.add_argument("--engine", choices=("fast", "drake"), help="tuning engine (default: tune's)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=1,
                       help="tuning runs side by side, one process each (default 1)")
    where.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://host:8786")
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def cmd_ch6(args) -> int:
    """Run or resume the study; 0 when every picked gain set completed its Drake flight.

    Bad input raises ValueError (one line), which the ``study`` command turns into exit 2.
    """
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    if args.seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {args.seeds}")
    settings = StudySettings(
        scenario=args.scenario,
        controllers=tuple(args.controllers or CONTROLLER_NAMES),
        modes=tuple(args.modes or MODES),
        quick=args.quick,
        pop=args.pop,
        gens=args.gens,
        seed=args.seed,
        seeds=args.seeds,
        engine=args.engine,
    )
    from aerialftc.studies.checks import check_outputs

    out = check_outputs(  # before anything is tuned, flown or written
        out=args.out,
        default=f"runs/study-ch6-{time.strftime('%Y%m%d-%H%M%S')}",
        scheduler=args.scheduler,
    )
    check_settings(settings)
    wall0 = time.perf_counter()
    tables = run_study(
        settings, out, workers=args.workers, scheduler=args.scheduler,
        log=None if args.quiet else functools.partial(print, flush=True),
    )  # fmt: skip
    for r in claim_rows(tables["verdicts"]):
        print(f"{r['id']}: {r['status']} ({r['measured']})")
    print(f"study ch6: {time.perf_counter() - wall0:.0f} s; written to {out}")
    return 0 if all(r["status"] == "completed" for r in tables["comparison"]) else 1


__all__ = [
    "MODES",
    "StudySettings",
    "add_ch6_arguments",
    "check_settings",
    "cmd_ch6",
    "run_study",
    "table61_generations",
]
