"""Persistent, resumable multi-objective gain tuning (Ch 5 / 6.2 / 7.2; DESIGN.md principle 9).

A run directory holds::

    run.json              settings (scenario, controller, algorithm, pop, gens, seed, objectives)
                          and, once a call ends, ``record``: the run's account (evaluations
                          asked for, flown, read from the store, infeasible and per status,
                          wall time, front size, hypervolume; Table 5.4)
    scenario.toml         the scenario tuned (with its [tuning] table)
    evaluations.sqlite    every finished evaluation, stored as it arrives (the fast engine's
                          batch in one commit): decision vector, objectives, constraint,
                          status, message, wall time, generation
    checkpoint.pkl        the pymoo algorithm after a finished generation (atomic write; at most
                          every ``checkpoint_every_s`` seconds, always after the last one)
    front.csv             gains and objectives of the final non-dominated feasible set
    history.csv           per generation: evaluations, normalised hypervolume, front size
    front.png             pairwise scatter of a few objectives of the front

Resuming (``tune(..., resume=True)``) loads the checkpoint and continues; every decision vector
already in SQLite (looked up by the SHA-256 of its float64 bytes) is read back instead of flown,
so the generations finished after the checkpoint are replayed from the store.
Evaluations are deterministic and the algorithm's random generator is part of the checkpoint,
so a run killed at any point and resumed ends with the front of an uninterrupted run.

Evaluations run in the calling process (``workers=1``), in a local process pool (``workers>1``)
or on a Dask cluster (``scheduler=ADDRESS``, needs ``dask[distributed]``); results are gathered
as they complete and put back in population order, so the front does not depend on where they
ran.

Settings not given to :func:`tune` come from the scenario's ``[tuning]`` table (``algorithm``,
``pop``, ``gens``, ``seed``, ``initial_spread``), else from :data:`TUNE_DEFAULTS` — as on the
command line. A run whose evaluations are all infeasible (every flight crashed, diverged or
failed) has no front: its directory is written whole, then :class:`EmptyFrontError` is raised
(``aerialftc tune`` exits 1), naming the failure statuses.

Hypervolume (history.csv): objectives are normalised with the ideal and nadir of the first
generation's feasible evaluations (kept in the run so a resumed run uses the same), the reference
point is 1.1 in every objective and the value is divided by 1.1^m (1 = the box from the first
generation's ideal to the reference point; a later front that beats that ideal exceeds 1). Exact
hypervolume in 18 dimensions takes tens of seconds for 20 points, so for more than 6 objectives
the value is the mean over the DoFs of the hypervolume of each DoF's objectives (the thesis's
per-DoF fronts, Figs 5.6-5.11).
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import hashlib
import json
import numbers
import os
import pickle
import sqlite3
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pymoo.core.sampling import Sampling

from aerialftc.tuning.mopso import MOPSO, non_dominated_unique
from aerialftc.tuning.problem import Evaluation, GainTuningProblem, evaluation_row

ALGORITHMS = ("mopso", "mopso-literal", "nsga2", "nsga3", "mopso-cd")
REF_POINT = 1.1  # normalised reference point of the hypervolume
EXACT_HV_MAX_OBJ = 6
CHECKPOINT_EVERY_S = 10.0  # s, default least wall time between two checkpoints
TUNE_DEFAULTS = {"algorithm": "mopso", "pop": 25, "gens": 80, "seed": 0, "initial_spread": None}
"""Settings of a run that neither the call nor the scenario's ``[tuning]`` table gives."""


class EmptyFrontError(RuntimeError):
    """A finished run with no feasible evaluation, so no front; ``result`` is its TuneResult
    (the run directory, its record and history are written)."""

    def __init__(self, message: str, result):
        super().__init__(message)
        self.result = result


# =================================================================================================
# Storage
# =================================================================================================


def vector_key(x) -> str:
    """SHA-256 of a decision vector's float64 little-endian bytes (the SQLite look-up key)."""
    return hashlib.sha256(np.ascontiguousarray(x, dtype="<f8").tobytes()).hexdigest()


class RunStore:
    """The SQLite file of a run: evaluations as they arrive, per-generation history, metadata."""

    def __init__(self, path):
        self.path = Path(path)
        self._db = sqlite3.connect(self.path)
        self._db.execute(
            "CREATE TABLE IF NOT EXISTS evaluations (key TEXT PRIMARY KEY, x TEXT, f TEXT, "
            "g REAL, status TEXT, message TEXT, wall_time_s REAL, generation INTEGER, "
            "stored_at REAL)"
        )
        self._db.execute(
            "CREATE TABLE IF NOT EXISTS history (generation INTEGER PRIMARY KEY, n_eval INTEGER, "
            "hypervolume REAL, front_size INTEGER, wall_time_s REAL)"
        )
        self._db.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT)")
        self._db.commit()

    def close(self):
        self._db.close()

    def get(self, key: str) -> Evaluation | None:
        row = self._db.execute(
            "SELECT x, f, g, status, message, wall_time_s FROM evaluations WHERE key = ?", (key,)
        ).fetchone()
        if row is None:
            return None
        return _evaluation(row)

    def put(self, key: str, ev: Evaluation, generation: int) -> None:
        """Store one evaluation and commit (a kill -9 loses nothing finished)."""
        self.put_many([(key, ev)], generation)

    def put_many(self, items, generation: int) -> None:
        """Store ``(key, evaluation)`` pairs of one generation with a single commit.

        For evaluations that finish together (the fast engine's batch): a kill before the
        commit loses the batch, which a kill during the batch loses anyway.
        """
        now = time.time()
        rows = [
            (
                key,
                json.dumps(ev.x.tolist()),
                json.dumps(ev.F.tolist()),
                ev.G,
                ev.status,
                ev.message,
                ev.wall_time_s,
                generation,
                now,
            )
            for key, ev in items
        ]
        self._db.executemany(
            "INSERT OR REPLACE INTO evaluations VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)", rows
        )
        self._db.commit()

    def evaluations(self, max_generation: int | None = None) -> list[Evaluation]:
        """Stored evaluations in arrival order; those of generations <= ``max_generation``."""
        query = "SELECT x, f, g, status, message, wall_time_s FROM evaluations"
        if max_generation is None:
            rows = self._db.execute(query + " ORDER BY rowid")
        else:
            rows = self._db.execute(
                query + " WHERE generation <= ? ORDER BY rowid", (int(max_generation),)
            )
        return [_evaluation(r) for r in rows]

    def count(self) -> int:
        return int(self._db.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0])

    def add_history(self, generation, n_eval, hypervolume, front_size, wall_time_s) -> None:
        self._db.execute(
            "INSERT OR REPLACE INTO history VALUES (?, ?, ?, ?, ?)",
            (generation, n_eval, hypervolume, front_size, wall_time_s),
        )
        self._db.commit()

    def history(self) -> list[tuple]:
        return list(self._db.execute("SELECT * FROM history ORDER BY generation"))

    def set_meta(self, key: str, value) -> None:
        self._db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (key, json.dumps(value)))
        self._db.commit()

    def get_meta(self, key: str, default=None):
        row = self._db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return default if row is None else json.loads(row[0])


def _evaluation(row) -> Evaluation:
    x, f, g, status, message, wall = row
    return Evaluation(np.array(json.loads(x)), np.array(json.loads(f)), g, status, message, wall)


# =================================================================================================
# Evaluation runner (a pymoo elementwise runner)
# =================================================================================================


def _evaluate_task(problem: GainTuningProblem, x: np.ndarray) -> Evaluation:
    """What a worker runs (module level, so it pickles)."""
    return problem.evaluate_gains(x)


class PersistentRunner:
    """Evaluate a population through SQLite: cached vectors are read, the rest are flown.

    Parameters
    ----------
    store : RunStore
    executor : concurrent.futures.Executor, optional
        A process pool or a Dask ``Client.get_executor()``; None evaluates in this process.
    """

    def __init__(self, store: RunStore, executor=None):
        self.store = store
        self.executor = executor
        self.generation = 0
        self.n_flown = 0
        self.n_cached = 0

    def __call__(self, f, X):
        problem = f.problem
        results: list[Evaluation | None] = [None] * len(X)
        todo: dict[str, list[int]] = {}
        for i, x in enumerate(X):
            key = vector_key(x)
            ev = self.store.get(key)
            if ev is not None:
                results[i] = ev
                self.n_cached += 1
            else:
                todo.setdefault(key, []).append(i)

        def record(key, ev):
            self.n_flown += 1
            for i in todo[key]:
                results[i] = ev

        def finish(key, ev):
            self.store.put(key, ev, self.generation)  # committed as it arrives
            record(key, ev)

        if hasattr(problem, "evaluate_population"):  # the fast engine: all unseen rows at once
            keys = list(todo)
            if keys:
                batch = problem.evaluate_population(np.array([X[todo[k][0]] for k in keys]))
                items = list(zip(keys, batch, strict=True))
                self.store.put_many(items, self.generation)  # one commit for the batch
                for key, ev in items:
                    record(key, ev)
        elif self.executor is None:
            for key, rows in todo.items():
                finish(key, _evaluate_task(problem, X[rows[0]]))
        else:
            futures = {
                self.executor.submit(_evaluate_task, problem, X[rows[0]]): key
                for key, rows in todo.items()
            }
            for fut in cf.as_completed(futures):
                finish(futures[fut], fut.result())
        return [evaluation_row(ev) for ev in results]

    def __getstate__(self):
        raise TypeError("PersistentRunner stays in the parent process")


# =================================================================================================
# Algorithms, hypervolume
# =================================================================================================


def reference_directions(n_obj: int, pop: int) -> np.ndarray:
    """Das-Dennis directions for NSGA-III: the most partitions with at most ``pop`` directions.

    With ``pop < n_obj`` one partition (``n_obj`` directions) is used; pymoo then raises the
    population to ``n_obj``.
    """
    from math import comb

    from pymoo.util.ref_dirs import get_reference_directions

    p = 1
    while comb(n_obj + p, p + 1) <= pop:
        p += 1
    return get_reference_directions("das-dennis", n_obj, n_partitions=p)


def _nsga3_comparison(pop, P, random_state=None, **kwargs):
    """NSGA-III's tournament rule at module level: pymoo's own is a closure and cannot pickle."""
    from pymoo.algorithms.moo.nsga3 import comp_by_cv_then_random

    return comp_by_cv_then_random(pop, P, random_state=random_state, **kwargs)


class AroundNominalSampling(Sampling):
    """Initial population log-uniform within ×[1/spread, spread] of the scenario's gains.

    The thesis seeded its initial population with flyable gains (Ch 5.3); uniform samples of
    the Table 5.3 box mostly crash this model (the Crazyflie's 70 ms rotor lag against attitude
    gains up to k2 = 125). The first member is the nominal vector itself; all are clipped to
    the bounds, and the algorithms may still move anywhere inside them.
    """

    def __init__(self, spread: float = 3.0):
        super().__init__()
        if not (np.isfinite(spread) and spread >= 1.0):
            raise ValueError(f"initial spread must be a finite factor >= 1, got {spread!r}")
        self.spread = float(spread)

    def _do(self, problem, n_samples, *args, random_state=None, **kwargs):
        rng = random_state if random_state is not None else np.random.default_rng()
        x0 = problem.nominal
        X = x0 * self.spread ** rng.uniform(-1.0, 1.0, (n_samples, problem.n_var))
        X[0] = x0
        return np.clip(X, problem.xl, problem.xu)


def make_algorithm(name: str, pop: int, n_obj: int, sampling=None):
    """A pymoo algorithm by CLI name (Table 5.1 defaults for MOPSO, Table 5.2 spirit for NSGA-II).

    "mopso" clips an escaping coordinate onto the bound (a measured departure); "mopso-literal"
    also reverses its velocity, as the thesis's implementation [171] (see :mod:`.mopso`).

    MOPSO's repository is unbounded in practice (Table 6.1 uses 3000). ``sampling`` replaces
    the uniform initial population (e.g. :class:`AroundNominalSampling`).
    """
    extra = {} if sampling is None else {"sampling": sampling}
    if name in ("mopso", "mopso-literal"):  # literal: the thesis's boundary rule (mopso.py)
        boundary = "reflect" if name == "mopso-literal" else "clip"
        return MOPSO(pop_size=pop, repository_size=3000, boundary=boundary, **extra)
    if name == "nsga2":
        from pymoo.algorithms.moo.nsga2 import NSGA2

        return NSGA2(pop_size=pop, **extra)
    if name == "nsga3":
        from pymoo.algorithms.moo.nsga3 import NSGA3
        from pymoo.operators.selection.tournament import TournamentSelection

        return NSGA3(
            ref_dirs=reference_directions(n_obj, pop),
            pop_size=pop,
            selection=TournamentSelection(func_comp=_nsga3_comparison),
            **extra,
        )
    if name == "mopso-cd":
        from pymoo.algorithms.moo.mopso_cd import MOPSO_CD

        return MOPSO_CD(pop_size=pop, **extra)
    raise ValueError(f"algorithm must be one of {', '.join(ALGORITHMS)}, got {name!r}")


def normalised_hypervolume(F, ideal, nadir, groups=None) -> float:
    """Hypervolume of ``F`` normalised by (ideal, nadir), reference 1.1, divided by 1.1^m.

    Parameters
    ----------
    F : (n, m) array
        Objective values (feasible).
    ideal, nadir : (m,) arrays
        Normalisation bounds; a degenerate range counts as 1.
    groups : list of index arrays, optional
        Objective groups (one per DoF); with more than 6 objectives the result is the mean of
        the groups' hypervolumes (module docstring).

    Returns
    -------
    float in [0, 1]
    """
    from moocore import hypervolume

    F = np.atleast_2d(np.asarray(F, float))
    if F.size == 0:
        return 0.0
    ideal, nadir = np.asarray(ideal, float), np.asarray(nadir, float)
    scale = np.where(nadir - ideal > 0, nadir - ideal, 1.0)
    Fn = (F - ideal) / scale
    m = Fn.shape[1]
    if m > EXACT_HV_MAX_OBJ:
        if not groups:
            raise ValueError("groups are needed for more than 6 objectives")
        parts = [
            normalised_hypervolume(Fn[:, g], np.zeros(len(g)), np.ones(len(g))) for g in groups
        ]
        return float(np.mean(parts))
    inside = np.all(Fn < REF_POINT, axis=1)
    if not inside.any():
        return 0.0
    return float(hypervolume(Fn[inside], ref=np.full(m, REF_POINT)) / REF_POINT**m)


def feasible_front(pop, non_dominated: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(X, F) of the feasible non-dominated members of a population (duplicates once).

    ``non_dominated=True`` says no member dominates another (MOPSO's repository): the
    comparisons are skipped and only duplicates are removed.
    """
    if pop is None or len(pop) == 0:
        return np.empty((0, 0)), np.empty((0, 0))
    X, F, CV = pop.get("X"), pop.get("F"), pop.get("CV").reshape(-1)
    ok = CV <= 0
    X, F = X[ok], F[ok]
    if len(F) == 0:
        return X, F
    keep = non_dominated_unique(F, np.zeros(len(F)), n_front=len(F) if non_dominated else 0)
    return X[keep], F[keep]


# =================================================================================================
# The run
# =================================================================================================


@dataclass
class TuneResult:
    out_dir: Path
    X: np.ndarray  # front decision vectors
    F: np.ndarray  # front objectives
    n_eval: int  # evaluations the algorithm asked for
    n_flown: int  # flown in this call (not read from SQLite)
    wall_time_s: float
    history: list
    record: dict | None = None  # the run's account, as in run.json's "record"


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _executor(workers: int, scheduler: str | None):
    if scheduler:
        try:
            from dask.distributed import Client
        except ImportError:
            raise ValueError(
                "--scheduler needs dask[distributed] (pip install 'aerialftc[dask]')"
            ) from None
        client = Client(scheduler)
        return client.get_executor(pure=False), client
    if workers > 1:
        from aerialftc.jit import process_pool

        return process_pool(workers), None
    return None, None


ENGINES = ("fast", "drake")


def _make_problem(scenario, controller, engine):
    """The tuning problem of ``engine`` (None: "fast" where the scenario allows it)."""
    from aerialftc.tuning.fast import FastGainTuningProblem

    if engine is not None and engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    from aerialftc.controllers.user import is_user_controller

    if is_user_controller(controller or scenario.controller):  # its declared gains, in Drake
        if engine == "fast":
            raise ValueError("--engine fast flies the shipped controllers only; a user "
                             "controller is tuned with --engine drake")  # fmt: skip
        from aerialftc.tuning.user import UserGainTuningProblem

        return UserGainTuningProblem(scenario, controller)
    if engine == "drake":
        return GainTuningProblem(scenario, controller)
    try:
        return FastGainTuningProblem(scenario, controller)
    except ValueError:
        if engine == "fast":
            raise
        return GainTuningProblem(scenario, controller)


def tune(
    scenario,
    controller: str | None = None,
    *,
    algorithm: str | None = None,
    pop: int | None = None,
    gens: int | None = None,
    seed: int | None = None,
    out_dir,
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    log=None,
    initial_spread: float | None = None,
    engine: str | None = None,
    checkpoint_every_s: float = CHECKPOINT_EVERY_S,
) -> TuneResult:
    """Run (or resume) a gain-tuning run into ``out_dir``; see the module docstring.

    Parameters
    ----------
    scenario : Scenario or str
        Ignored when resuming (the run directory's scenario.toml is used).
    controller : str, optional
        Default the scenario's.
    algorithm : {"mopso", "nsga2", "nsga3", "mopso-cd"}, optional
    pop, gens, seed : int, optional
        Population, generations (``n_gen``, the first included: ``pop × gens`` evaluations),
        seed of the algorithm's generator. Each of these and ``initial_spread`` left None comes
        from the scenario's ``[tuning]`` table, else :data:`TUNE_DEFAULTS` (mopso, 25, 80, 0).
    workers : int
        Local processes (1: this process).
    scheduler : str, optional
        Dask scheduler address (``tcp://host:8786``); overrides ``workers``.
    resume : bool
        Continue the run in ``out_dir``.
    log : callable, optional
        Called with one progress line per generation.
    initial_spread : float, optional
        Seed the initial population around the scenario's gains (:class:`AroundNominalSampling`)
        instead of uniformly in the bounds (default the ``[tuning]`` table's, else uniform).
    engine : {"fast", "drake"}, optional
        Evaluation engine: "fast" (:class:`aerialftc.tuning.fast.FastGainTuningProblem`, the
        whole population at once, compiled; vehicles without an arm, no FDD) or "drake"
        (the full diagram, one flight per evaluation). Default "fast" where the scenario allows
        it, else "drake"; a resumed run keeps its engine.
    checkpoint_every_s : float
        Least wall time between two checkpoints (0: every generation). The first generation of
        a call and the last of the run are always checkpointed; a resume replays the
        generations after the checkpoint from SQLite (deterministic, nothing flown again).

    Returns
    -------
    TuneResult
        The front, counts and the run's ``record`` (also written to run.json).

    Raises
    ------
    EmptyFrontError
        When no evaluation of the run was feasible (the directory is written first).
    """
    from pymoo.termination import get_termination

    from aerialftc.scenario import load_scenario

    if (
        isinstance(checkpoint_every_s, bool)
        or not isinstance(checkpoint_every_s, numbers.Real)
        or not checkpoint_every_s >= 0.0
    ):
        raise ValueError(f"checkpoint_every_s must be >= 0 seconds, got {checkpoint_every_s!r}")
    out = Path(out_dir)
    settings_path = out / "run.json"
    if resume:
        if not settings_path.is_file():
            raise ValueError(f"--resume: {out} is not a tuning run directory (no run.json)")
        settings = json.loads(settings_path.read_text())
        scenario = load_scenario(out / "scenario.toml")
    else:
        if settings_path.exists():
            raise ValueError(f"--out: {out} already holds a run; use --resume {out}")
        if not hasattr(scenario, "tuning"):
            scenario = load_scenario(scenario)
        given = {"algorithm": algorithm, "pop": pop, "gens": gens, "seed": seed}
        given["initial_spread"] = initial_spread
        for key, value in given.items():
            if value is None:
                given[key] = scenario.tuning.get(key, TUNE_DEFAULTS[key])
        algorithm, pop, gens, seed = (given[k] for k in ("algorithm", "pop", "gens", "seed"))
        initial_spread = given["initial_spread"]
        for name, value, low in (("pop", pop, 1), ("gens", gens, 1), ("workers", workers, 1)):
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        if algorithm not in ALGORITHMS:
            raise ValueError(f"algorithm must be one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
    if resume:
        engine = settings.get("engine", "drake")
    problem = _make_problem(scenario, settings["controller"] if resume else controller, engine)
    if not resume:
        settings = {
            "scenario": scenario.name,
            "controller": problem.controller,
            "algorithm": algorithm,
            "pop": pop,
            "gens": gens,
            "seed": seed,
            "initial_spread": initial_spread,
            "engine": "fast" if hasattr(problem, "evaluate_population") else "drake",
            "objectives": list(problem.objectives),
            "dofs": list(problem.dofs),
            "var_labels": problem.var_labels,
            "obj_labels": problem.obj_labels,
        }
        out.mkdir(parents=True, exist_ok=True)
        (out / "scenario.toml").write_text(scenario.to_toml())
        settings_path.write_text(json.dumps(settings, indent=2) + "\n")
    store = RunStore(out / "evaluations.sqlite")
    executor, client = _executor(workers, scheduler)
    runner = PersistentRunner(store, executor)
    ckpt = out / "checkpoint.pkl"
    wall0 = time.perf_counter()
    try:
        if resume and ckpt.is_file():
            algo = pickle.loads(ckpt.read_bytes())
            algo.problem.elementwise_runner = runner
            problem = algo.problem
        else:
            problem.elementwise_runner = runner
            spread = settings.get("initial_spread")
            sampling = None if spread is None else AroundNominalSampling(spread)
            algo = make_algorithm(settings["algorithm"], settings["pop"], problem.n_obj, sampling)
            algo.setup(
                problem,
                termination=get_termination("n_gen", settings["gens"]),
                seed=settings["seed"],
                verbose=False,
            )
        groups = [
            np.arange(k * len(problem.objectives), (k + 1) * len(problem.objectives))
            for k in range(len(problem.dofs))
        ]
        last_checkpoint = None  # perf_counter of this call's last checkpoint
        generations_s = 0.0  # this call's time inside generations (added to the run's as it goes)
        while algo.has_next():
            runner.generation = (algo.n_gen or 1) - 1  # 0: the initial population
            t_gen = time.perf_counter()
            algo.next()
            _, F = feasible_front(algo.opt, non_dominated=isinstance(algo, MOPSO))
            norm = store.get_meta("normalisation")
            if norm is None and len(F):
                # this generation's view also when replaying (later rows may be stored)
                feas = [e.F for e in store.evaluations(runner.generation) if e.feasible]
                norm = [np.min(feas, axis=0).tolist(), np.max(feas, axis=0).tolist()]
                store.set_meta("normalisation", norm)
            hv = normalised_hypervolume(F, *norm, groups=groups) if norm and len(F) else 0.0
            done = algo.n_gen - 1  # pymoo's counter already points at the next generation
            t_gen = time.perf_counter() - t_gen
            store.add_history(done, algo.evaluator.n_eval, hv, len(F), t_gen)
            store.set_meta("wall_time_s", store.get_meta("wall_time_s", 0.0) + t_gen)
            generations_s += t_gen
            if (
                last_checkpoint is None
                or time.perf_counter() - last_checkpoint >= checkpoint_every_s
                or not algo.has_next()
            ):
                _write_atomic(ckpt, pickle.dumps(algo))
                last_checkpoint = time.perf_counter()
            if log is not None:
                log(
                    f"gen {done}/{settings['gens']}: {algo.evaluator.n_eval} evaluations "
                    f"({runner.n_flown} flown, {runner.n_cached} from the store), front "
                    f"{len(F)}, hypervolume {hv:.4f}"
                )
    finally:
        if executor is not None:
            executor.shutdown(wait=True)
        if client is not None:
            client.close()
    X, F = feasible_front(algo.opt, non_dominated=isinstance(algo, MOPSO))
    history = store.history()
    write_outputs(out, problem, X, F, history)
    wall = time.perf_counter() - wall0
    store.set_meta("wall_time_s", store.get_meta("wall_time_s", 0.0) + wall - generations_s)
    record = run_record(store, algo.evaluator.n_eval, runner, wall, len(F))
    store.close()
    settings["record"] = record
    _write_atomic(settings_path, (json.dumps(settings, indent=2) + "\n").encode())
    result = TuneResult(out, X, F, algo.evaluator.n_eval, runner.n_flown, wall, history, record)
    if len(F) == 0:
        failed = ", ".join(f"{n} {status}" for status, n in record["statuses"].items())
        raise EmptyFrontError(
            f"tune: no feasible gains in {record['evaluations_stored']} distinct evaluations "
            f"({failed}); the front is empty (written to {out}). Seed the first population "
            "near working gains ([tuning] initial_spread) or check the scenario",
            result,
        )
    return result


def run_record(store: RunStore, n_eval: int, runner: PersistentRunner, wall_s: float, front_size):
    """The run's account written to run.json (``record``), from its store and this call.

    ``evaluations``: asked for by the algorithm over the run (pop × generations so far);
    ``evaluations_stored``: distinct decision vectors flown over the run (the store's rows);
    ``flown`` / ``from_store``: of this call's evaluations, flown now and read back (repeated
    vectors and the replay of a resume); ``infeasible`` and ``statuses``: over the stored
    evaluations; ``wall_time_s``: this call; ``wall_time_total_s``: every call of the run
    (of a call cut off by a kill, its finished generations); ``front_size`` and
    ``hypervolume`` (history.csv's normalisation) of the final front.
    """
    evaluations = store.evaluations()
    statuses: dict[str, int] = {}
    for ev in evaluations:
        statuses[ev.status] = statuses.get(ev.status, 0) + 1
    history = store.history()
    return {
        "evaluations": int(n_eval),
        "evaluations_stored": len(evaluations),
        "flown": int(runner.n_flown),
        "from_store": int(runner.n_cached),
        "infeasible": sum(not ev.feasible for ev in evaluations),
        "statuses": dict(sorted(statuses.items())),
        "wall_time_s": round(float(wall_s), 3),
        "wall_time_total_s": round(float(store.get_meta("wall_time_s", 0.0)), 3),
        "front_size": int(front_size),
        "hypervolume": float(history[-1][2]) if history else 0.0,
    }


def write_outputs(out: Path, problem: GainTuningProblem, X, F, history) -> None:
    """front.csv, history.csv and front.png."""
    with open(out / "front.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(problem.var_labels + problem.obj_labels)
        for x, f in zip(X, F, strict=True):
            w.writerow([repr(float(v)) for v in (*x, *f)])
    with open(out / "history.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["generation", "n_eval", "hypervolume", "front_size", "wall_time_s"])
        w.writerows(history)
    plot_front(out / "front.png", F, problem.obj_labels, problem.dofs, problem.objectives)


def plot_front(path: Path, F, labels, dofs, objectives, max_objectives: int = 4) -> Path:
    """Pairwise scatter of a few objectives: one DoF's (Z if tuned, as Fig 5.12) indices."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dof = "Z" if "Z" in dofs else dofs[0]
    k = list(dofs).index(dof)
    cols = list(range(k * len(objectives), (k + 1) * len(objectives)))[:max_objectives]
    if len(cols) < 2:
        cols = list(range(min(max_objectives, len(labels))))
    n = len(cols)
    fig, axes = plt.subplots(
        max(n - 1, 1), max(n - 1, 1), figsize=(3.2 * n, 3.2 * n), squeeze=False
    )
    F = np.atleast_2d(F)
    for i in range(1, n):
        for j in range(n - 1):
            ax = axes[i - 1, j]
            if j >= i:
                ax.axis("off")
                continue
            if F.size:
                ax.scatter(F[:, cols[j]], F[:, cols[i]], s=10)
            ax.set_xlabel(labels[cols[j]])
            ax.set_ylabel(labels[cols[i]])
    fig.suptitle(f"Pareto front ({len(F) if F.size else 0} members), {dof}")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


__all__ = [
    "ALGORITHMS",
    "CHECKPOINT_EVERY_S",
    "EmptyFrontError",
    "PersistentRunner",
    "RunStore",
    "TUNE_DEFAULTS",
    "TuneResult",
    "feasible_front",
    "make_algorithm",
    "normalised_hypervolume",
    "plot_front",
    "reference_directions",
    "run_record",
    "tune",
    "vector_key",
]
