"""The gain-tuning problem (Ch 5.4, 6.2, 7.2) as a pymoo problem: gains in, flight indices out.

Decision vector: the registry's tuning vector of a controller (:func:`tuning_labels`, field-major,
DoF-minor) with its per-DoF bounds (Tables 5.3, 6.2, 6.3 via :func:`tuning_bounds`).

Objectives: Chapter 4 indices per degree of freedom, named in the scenario's ``[tuning]`` table::

    [tuning]
    objectives = ["IAE", "ISCI", "IFAP"]          # Ch 5: IAE, ISCI, IFAP (text: ITSE, IACI)
    # objectives = ["IAE_n", "IAE_f", "IACI", "IFAP"]   # Ch 6
    # objectives = ["ITAE_n", "ITAE_f", "IFAP", "IFACO"]  # Ch 7
    dofs = ["X", "Y", "Z", "roll", "pitch", "yaw"]  # default all six

An index name is any of :data:`aerialftc.tuning.indices.INDEX_NAMES`; the suffix ``_n`` takes it
over the fault-free part of the flight (before the first fault), ``_f`` over the faulty part.
Objective ``j`` is DoF-major: ``f"{index}_{dof}"`` for each DoF, then each index.

The indices are computed on the signals of :mod:`aerialftc.diagrams.report` (tracking error,
the actual control inputs, the sliding surface), once per flight; indices of one family (the
FFT, STFT-chattering and STFT-oscillation groups) come from one spectral computation.

Chattering objectives (IFAP, IAP, ISP, IFSP) of a DoF whose sliding surface never changes sign
(never reached) are not the thesis's 0.0 but the same sums over the mean spectrum of all frames
(``unreached="all-frames"`` of :func:`aerialftc.tuning.indices.stft_chattering_indices`): 0.0
would give such gains the best chattering score of the population.

Feasibility: a flight that crashes, diverges, or raises is infeasible, ``G = 1 + (1 − t_end /
duration) > 0`` (a longer flight is less infeasible), its objectives are :data:`PENALTY`, and
its status is kept; a completed flight has ``G = 0``. Nothing an evaluation does aborts a run.

The problem holds data only (scenario, controller, objective names) and pickles for a process
pool or Dask. The flight's diagram is rebuilt for every evaluation because the controller gains
are construction arguments of the controller block; building it costs about 10 ms against
seconds of simulation (``benchmarks/tuning_throughput.py``), so it is not the bottleneck.
"""

from __future__ import annotations

import dataclasses
import time
import types
from dataclasses import dataclass

import numpy as np
from pymoo.core.problem import ElementwiseProblem, LoopedElementwiseEvaluation

from aerialftc.controllers import (
    controller_spec,
    default_gains,
    gains_from_vector,
    tuning_bounds,
    tuning_labels,
)
from aerialftc.frames import DOF_NAMES
from aerialftc.scenario import Scenario, ScenarioError, load_scenario, resolve_gains
from aerialftc.tuning import indices as ix

PENALTY = 1e12  # objective value of an infeasible evaluation (pymoo needs finite F)
TUNING_KEYS = (
    "objectives", "dofs", "algorithm", "pop", "gens", "seed", "initial_spread", "seeds",
)  # fmt: skip
DEFAULT_OBJECTIVES = ("IAE", "ISCI", "IFAP")  # Ch 5.5

# index name → (family, signal kind); a family is computed in one call per span
_ERROR = {"IAE": ix.iae, "ITAE": ix.itae, "ISE": ix.ise, "ITSE": ix.itse}
_CONTROL = {"IACI": ix.iaci, "ITACI": ix.itaci, "ISCI": ix.isci, "ITSCI": ix.itsci}
_FFT = ("IFAFA", "IAFA", "ISFA", "IFSFA")
_STFT = ("IFAP", "IAP", "ISP", "IFSP")
_OSC = ("IFACO", "IACO", "ISCO", "IFSCO")
SPANS = ("", "_n", "_f")


def parse_objective(name: str) -> tuple[str, str]:
    """``"IAE_n"`` → ``("IAE", "_n")``; ValueError for an unknown index name."""
    base, span = str(name), ""
    for suffix in ("_n", "_f"):
        if base.endswith(suffix):
            base, span = base[: -len(suffix)], suffix
    if base not in ix.INDEX_NAMES:
        raise ValueError(
            f"tuning.objectives: unknown index {name!r}; use one of "
            f"{', '.join(ix.INDEX_NAMES)}, optionally with _n or _f"
        )
    return base, span


def _dof_rows(a, cols: list) -> np.ndarray:
    """(N, n) signals → (d, N) rows of the columns ``cols``; a view when they are all, in order."""
    a = np.asarray(a, float)
    if a.ndim == 2 and cols == list(range(a.shape[1])):
        return a.T  # thousands of flights side by side: no copy of the whole record
    return a[:, cols].T


def objective_values(
    t: np.ndarray,
    error: np.ndarray,
    control: np.ndarray,
    surface: np.ndarray,
    objectives,
    dofs,
    t_fault: float | None = None,
) -> np.ndarray:
    """Objective vector of one flight, DoF-major (all objectives of ``dofs[0]``, then …).

    Parameters
    ----------
    t : (N,) array
        Sample times, s.
    error, control, surface : (N, 6) arrays
        Tracking error, actual control input and sliding surface per DoF (X, Y, Z, φ, θ, ψ).
    objectives : sequence of str
        Index names, optionally suffixed ``_n`` (before ``t_fault``) or ``_f`` (after).
    dofs : sequence of int
        DoF columns.
    t_fault : float, optional
        Time of the first fault; required for ``_n`` / ``_f`` objectives.

    Returns
    -------
    (len(dofs) * len(objectives),) array
    """
    parsed = [parse_objective(o) for o in objectives]
    cols = list(dofs)
    e, u, s = (_dof_rows(a, cols) for a in (error, control, surface))  # (d, N)
    t0, t1 = float(t[0]), float(t[-1])
    spans = {"": None}
    if any(sp for _, sp in parsed):
        if t_fault is None or not (t0 < t_fault < t1):
            raise ValueError("tuning.objectives: _n / _f need a fault inside the flight")
        spans = {"": None, "_n": (t0, t_fault), "_f": (t_fault, t1)}
    cache: dict[tuple[str, str], np.ndarray] = {}
    for base, sp in parsed:
        if (base, sp) in cache:
            continue
        span = spans[sp]
        if base in _ERROR:
            cache[(base, sp)] = _ERROR[base](t, e, span=span)
        elif base in _CONTROL:
            cache[(base, sp)] = _CONTROL[base](t, u, span=span)
        else:
            if base in _FFT:
                group = ix.fft_indices(t, u, span=span)
            elif base in _STFT:
                # a surface never reached is scored on all frames, not as chattering-free
                group = ix.stft_chattering_indices(t, u, s, span=span, unreached="all-frames")
            else:
                group = ix.oscillation_indices(t, u, span=span)
            for k, v in group.items():
                cache[(k, sp)] = np.asarray(v)
    table = np.stack([np.asarray(cache[p], float).reshape(len(cols)) for p in parsed], axis=1)
    return table.reshape(-1)  # (d, n_idx) → DoF-major


def log_objectives(log, scenario: Scenario, objectives, dofs=DOF_NAMES) -> np.ndarray:
    """:func:`objective_values` of a completed Drake flight (a ``FlightLog``) of ``scenario``:
    the indices on its tracking error, actual control inputs and sliding surface, ``_n`` /
    ``_f`` split at the first fault."""
    from aerialftc.diagrams.report import actual_dof_inputs

    t_fault = min((f.t for f in scenario.faults), default=None)
    return objective_values(
        log.t,
        log.tracking_error(),
        actual_dof_inputs(log, scenario.vehicle.mass),
        log.signals["sliding_surface"],
        objectives,
        [DOF_NAMES.index(d) for d in dofs],
        t_fault,
    )


@dataclass(frozen=True)
class Evaluation:
    """One finished evaluation."""

    x: np.ndarray
    F: np.ndarray
    G: float
    status: str  # "completed" | "crashed" | "diverged" | "error"
    message: str
    wall_time_s: float

    @property
    def feasible(self) -> bool:
        return self.G <= 0.0


def failure_violation(t_end: float, duration: float) -> float:
    """Constraint value G = 1 + (1 − t_end / duration) of a flight that ended at ``t_end``
    without completing: in (1, 2], larger the earlier it failed (a completed flight has 0)."""
    return 1.0 + (1.0 - t_end / duration)


def flight_evaluation(x, F, status, message, t_end, duration, n_obj, wall_time_s):
    """The :class:`Evaluation` of one flight of ``x`` that ended at ``t_end`` with ``status``.

    A completed flight keeps its objectives ``F``, unless one is not finite (then it counts as
    diverged, "non-finite index"); any other gets PENALTY and G = :func:`failure_violation`.
    """
    if status == "completed" and not np.all(np.isfinite(F)):
        status, message = "diverged", "non-finite index"
    if status == "completed":
        return Evaluation(x, F, 0.0, status, message, wall_time_s)
    G = failure_violation(t_end, duration)
    return Evaluation(x, np.full(n_obj, PENALTY), G, status, message, wall_time_s)


def evaluation_row(ev: Evaluation) -> dict:
    """``ev`` as the row a pymoo elementwise runner returns (F, G, status, message, wall time)."""
    return {
        "F": ev.F,
        "G": np.array([ev.G]),
        "status": ev.status,
        "message": ev.message,
        "wall_time_s": ev.wall_time_s,
    }


def combine_seeds(x, flights, n_obj, wall_time_s) -> Evaluation:
    """One evaluation of ``x`` from its flights over the noise seeds (``[tuning] seeds``).

    All completed: F is the mean of their objectives, G = 0. Otherwise the worst flight counts
    (the largest G: the earliest failure), with its status and message, and F = PENALTY.
    """
    if all(f.status == "completed" for f in flights):
        F = np.mean([f.F for f in flights], axis=0) if len(flights) > 1 else flights[0].F
        return Evaluation(x, F, 0.0, "completed", "", wall_time_s)
    worst = max(flights, key=lambda f: f.G)
    return Evaluation(x, np.full(n_obj, PENALTY), worst.G, worst.status, worst.message, wall_time_s)


def _gains_vector(scenario, controller, fixed):
    """The decision vector of ``fixed`` (the scenario's gains) or of the controller's
    defaults."""
    from aerialftc.controllers import gains_to_vector

    if fixed is not None and type(fixed) is controller_spec(controller).gains_type:
        return gains_to_vector(fixed)
    return gains_to_vector(default_gains(controller, scenario.vehicle.name))


def tuning_settings(scenario, objectives=None, dofs=None):
    """(scenario, objectives, DoF names, seeds) of a tuning run: ``[tuning]`` checked, the
    arguments over it; ValueError (one line) for an unknown key, index, DoF or seed count."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    table = dict(scenario.tuning)
    unknown = sorted(set(table) - set(TUNING_KEYS))
    if unknown:
        raise ValueError(f"tuning: unknown key(s) {', '.join(unknown)}")
    objectives = tuple(objectives or table.get("objectives", DEFAULT_OBJECTIVES))
    if not objectives:
        raise ValueError("tuning.objectives must name at least one index")
    for name in objectives:
        parse_objective(name)
    dof_names = tuple(dofs or table.get("dofs", DOF_NAMES))
    bad = [d for d in dof_names if d not in DOF_NAMES]
    if bad or not dof_names:
        raise ValueError(f"tuning.dofs: unknown DoF {bad[0] if bad else ''!r}")
    if any(parse_objective(o)[1] for o in objectives):
        faults = [f.t for f in scenario.faults if 0.0 < f.t < scenario.duration]
        if not faults:
            raise ValueError("tuning.objectives: _n / _f need a fault inside the flight")
    seeds = table.get("seeds", 1)
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise ValueError(f"tuning.seeds must be an integer >= 1, got {seeds!r}")
    if seeds > 1 and not (scenario.noise.active or scenario.fdd_noise > 0):
        raise ValueError("tuning.seeds > 1 needs randomness to average: [noise] or fdd.noise")
    return scenario, objectives, dof_names, seeds


class _NoFixed(types.SimpleNamespace):
    """Stand-in for ``fixed`` when a controller has no fixed gains."""


class GainTuningProblem(ElementwiseProblem):
    """Controller gains of ``scenario`` as a pymoo problem.

    Parameters
    ----------
    scenario : Scenario or str
        A scenario (or a shipped name / TOML path); its ``[tuning]`` table names the objectives.
    controller : str, optional
        Controller to tune; default the scenario's.
    objectives, dofs : sequence of str, optional
        Override ``[tuning] objectives`` / ``dofs``.
    **kwargs
        Passed to :class:`pymoo.core.problem.ElementwiseProblem` (``elementwise_runner``).

    Example
    -------
    >>> p = GainTuningProblem("quad-tuning")
    >>> p.n_var, p.n_obj
    (30, 18)
    """

    def __init__(self, scenario, controller=None, *, objectives=None, dofs=None, **kwargs):
        scenario, objectives, dof_names, seeds = tuning_settings(scenario, objectives, dofs)
        controller = str(controller or scenario.controller)
        spec = controller_spec(controller)
        vehicle = scenario.vehicle.name
        if controller == scenario.controller:
            fixed = resolve_gains(scenario)
        elif spec.fixed:
            fixed = default_gains(controller, vehicle)
        else:
            fixed = None
        xl, xu = tuning_bounds(controller, vehicle)
        labels = tuning_labels(controller)
        # the full vector's columns tuned: in the crazyflie structure not roll and pitch (the
        # firmware Mellinger's), held at the scenario's values in the full vector
        self._four_dof = scenario.structure == "crazyflie"
        self._tuned = np.array([i for i, lab in enumerate(labels) if not (
            self._four_dof and lab.endswith(("_roll", "_pitch")))])  # fmt: skip
        self._full0 = np.clip(_gains_vector(scenario, controller, fixed), xl, xu)
        xl, xu = xl[self._tuned], xu[self._tuned]
        n_obj = len(objectives) * len(dof_names)
        super().__init__(n_var=xl.size, n_obj=n_obj, n_ieq_constr=1, xl=xl, xu=xu, **kwargs)
        self._keep(scenario, controller, objectives, dof_names, seeds,
                   [labels[i] for i in self._tuned], fixed)  # fmt: skip

    def _keep(self, scenario, controller, objectives, dofs, seeds, var_labels, fixed) -> None:
        """Keep what an evaluation and the runner read (labels of variables and objectives)."""
        self.scenario, self.controller, self.fixed = scenario, controller, fixed
        self.objectives, self.dofs = objectives, dofs
        self.seeds = tuple(scenario.seed + k for k in range(seeds))
        self.var_labels = list(var_labels)
        self.obj_labels = [f"{o}_{d}" for d in dofs for o in objectives]

    @property
    def nominal(self) -> np.ndarray:
        """The scenario's own gains as a decision vector, clipped to the bounds."""
        from aerialftc.controllers import gains_to_vector

        if self.controller == self.scenario.controller:
            x0 = gains_to_vector(resolve_gains(self.scenario))
        else:
            x0 = gains_to_vector(default_gains(self.controller, self.scenario.vehicle.name))
        return np.clip(x0[self._tuned], self.xl, self.xu)

    def full_vector(self, x) -> np.ndarray:
        """The controller's whole tuning vector ((..., 6·fields), :func:`aerialftc.controllers.
        tuning_labels` order) of decision vectors ``x`` (..., n_var): the columns not tuned
        (roll and pitch in the crazyflie structure) at the scenario's values."""
        x = np.asarray(x, dtype=float)
        if self._tuned.size == self._full0.size:
            return x
        if x.ndim == 0 or x.shape[-1] != self._tuned.size:
            raise ValueError(f"decision vector must have {self._tuned.size} entries, got shape "
                             f"{x.shape}")  # fmt: skip
        full = np.broadcast_to(self._full0, x.shape[:-1] + self._full0.shape).copy()
        full[..., self._tuned] = x
        return full

    def __getstate__(self):
        # a runner (process pool, Dask client) stays with the parent process
        state = self.__dict__.copy()
        state["elementwise_runner"] = LoopedElementwiseEvaluation()
        return state

    # -- evaluation ------------------------------------------------------------------------------
    def gains(self, x):
        """The gains dataclass of a decision vector."""
        fixed = self.fixed if self.fixed is not None else _NoFixed()
        gains = gains_from_vector(self.controller, self.full_vector(x),
                                  self.scenario.vehicle.name, fixed=fixed)  # fmt: skip
        if not self._four_dof:
            return gains
        # roll and pitch exactly the scenario's (not clipped to the bounds): unread by this
        # structure's SMC, they are what its scenario file resolves to again
        own = fixed if type(fixed) is type(gains) else default_gains(
            self.controller, self.scenario.vehicle.name)  # fmt: skip
        changes = {}
        for name in controller_spec(self.controller).tuned:
            value = np.array(getattr(gains, name), dtype=float)
            value[..., 3:5] = np.asarray(getattr(own, name), dtype=float)[..., 3:5]
            changes[name] = value
        return dataclasses.replace(gains, **changes)

    def scenario_for(self, x) -> Scenario:
        """The scenario flown for decision vector ``x`` (in the crazyflie structure its gain
        lists are the four entries X, Y, Z, yaw that structure's SMC reads)."""
        gains = self.gains(x).as_dict()
        if self._four_dof:
            gains = {k: [v[0], v[1], v[2], v[5]] for k, v in gains.items()}
        return self.scenario.replace(controller=self.controller, gains=gains)

    def evaluate_gains(self, x) -> Evaluation:
        """Fly ``x`` once per seed of ``[tuning] seeds`` and combine (:func:`combine_seeds`);
        never raises."""
        x = np.asarray(x, dtype=float)
        wall0 = time.perf_counter()
        flights = [self._evaluate_seed(x, seed) for seed in self.seeds]
        return combine_seeds(x, flights, self.n_obj, time.perf_counter() - wall0)

    def _evaluate_seed(self, x, seed) -> Evaluation:
        from aerialftc.diagrams.flight import simulate

        wall0 = time.perf_counter()
        duration = self.scenario.duration
        try:
            scenario = self.scenario_for(x)
            if seed != scenario.seed:
                scenario = scenario.replace(seed=seed)
            log = simulate(scenario)
            F = None
            if log.status == "completed":
                F = log_objectives(log, scenario, self.objectives, self.dofs)
        except (ScenarioError, ValueError, RuntimeError, FloatingPointError) as err:
            message = str(err).splitlines()[0] if str(err) else type(err).__name__
            F = np.full(self.n_obj, PENALTY)
            return Evaluation(x, F, 2.0, "error", message, time.perf_counter() - wall0)
        return flight_evaluation(
            x, F, log.status, log.message, log.sim_time_s, duration, self.n_obj,
            time.perf_counter() - wall0,
        )  # fmt: skip

    def _evaluate(self, x, out, *args, **kwargs):
        ev = self.evaluate_gains(x)
        out["F"] = ev.F
        out["G"] = np.array([ev.G])
        out["status"] = ev.status
        out["message"] = ev.message
        out["wall_time_s"] = ev.wall_time_s


__all__ = [
    "DEFAULT_OBJECTIVES",
    "Evaluation",
    "combine_seeds",
    "evaluation_row",
    "failure_violation",
    "flight_evaluation",
    "GainTuningProblem",
    "PENALTY",
    "log_objectives",
    "objective_values",
    "parse_objective",
    "tuning_settings",
]
