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

The tables, the claims decided on them and the figures are
:mod:`aerialftc.studies.ch6_results` (re-exported here).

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

import functools
import json
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from aerialftc.controllers import CONTROLLER_NAMES, controller_spec
from aerialftc.frames import DOF_NAMES
from aerialftc.outputs import write_json
from aerialftc.studies.ch6_results import (  # the tables, claims and figures, re-exported
    REACHING_LAWS,
    TABLE_6_4,
    ch6_claims,
    claim_rows,
    collect,
    reaching_law_jobs,
    reaching_law_rows,
    write_outputs,
)

MODES = {"passive": "none", "active": "perfect"}  # mode → fdd (Ch 6.3 passive, 6.4 active)
POP = 20  # Table 6.1, population size (the repository of 3,000 is make_algorithm's MOPSO)
QUICK_POP, QUICK_GENS = 8, 3
INDICES = ("IAE_n", "IAE_f", "IACI", "IFAP")  # Ch 6.2
DEFAULT_SCENARIO = "am-tuning"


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
    "REACHING_LAWS",
    "TABLE_6_4",
    "StudySettings",
    "add_ch6_arguments",
    "ch6_claims",
    "check_settings",
    "claim_rows",
    "cmd_ch6",
    "collect",
    "reaching_law_jobs",
    "reaching_law_rows",
    "run_study",
    "table61_generations",
    "write_outputs",
]
