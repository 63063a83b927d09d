"""Gain tuning on the fast engine (:mod:`aerialftc.engine`): the pymoo problem and its objectives.

Objectives (:class:`FastGainTuningProblem`) use the Drake path's own code on the batch:
:func:`aerialftc.frames.pose_errors` (``FlightLog.tracking_error``),
:func:`aerialftc.diagrams.report.dof_inputs` (``actual_dof_inputs``) and
:func:`aerialftc.tuning.problem.objective_values` (one call per chunk, the particles' DoFs
side by side as columns), with :data:`~aerialftc.tuning.problem.PENALTY` and
G = 1 + (1 − t_end / duration) for a flight that did not complete, as
:class:`~aerialftc.tuning.problem.GainTuningProblem` does.
"""

from __future__ import annotations

import time

import numpy as np

from aerialftc.engine import BatchResult, check_supported, simulate_population
from aerialftc.frames import DOF_NAMES, REF_POS, pose_errors
from aerialftc.tuning.problem import (
    PENALTY,
    Evaluation,
    GainTuningProblem,
    combine_seeds,
    evaluation_row,
    flight_evaluation,
    objective_values,
)

DEFAULT_CHUNK = 200  # particles per simulate_population call inside the problem (memory)


def batch_objectives(result: BatchResult, objectives, dofs, t_fault=None, mass=None):
    """(B, n_obj) objectives of the completed flights (NaN rows for the others).

    The Drake path's own functions on the batch, laid out samples × particles (no per-particle
    log is built): :func:`aerialftc.frames.pose_errors` (what
    ``FlightLog.tracking_error`` computes), :func:`aerialftc.diagrams.report.dof_inputs` (what
    ``actual_dof_inputs`` computes) and ``objective_values`` with each particle's DoFs as
    columns.
    """
    from aerialftc.diagrams.report import dof_inputs

    if mass is None:
        raise ValueError("mass: the vehicle's total mass is needed for U_x, U_y (3.4-3.5)")
    B, n = result.size, result.t.size
    cols = list(dofs)
    F = np.full((B, len(cols) * len(objectives)), np.nan)
    done = np.flatnonzero(result.status == "completed")
    if done.size == 0:
        return F

    def samples_first(a):  # (B, N, k) → (N, b, k) of the completed particles
        return a[done].transpose(1, 0, 2)

    pose = samples_first(result.pose)
    e = pose_errors(pose, result.reference[:, None, REF_POS], samples_first(
        result.attitude_reference))  # fmt: skip
    u = dof_inputs(pose[..., 3], pose[..., 4], pose[..., 5], samples_first(
        result.control_actual), mass)  # fmt: skip
    s = np.ascontiguousarray(samples_first(result.sliding_surface))
    e, u, s = (a.reshape(n, done.size * 6) for a in (e, u, s))  # particle b's DoF c: 6·b + c
    all_cols = [6 * b + c for b in range(done.size) for c in cols]
    with np.errstate(all="ignore"):
        values = objective_values(result.t, e, u, s, objectives, all_cols, t_fault)
    F[done] = values.reshape(done.size, -1)
    return F


class _PopulationRunner:
    """Default runner of :class:`FastGainTuningProblem`: the whole population in one call."""

    def __call__(self, f, X):
        return [evaluation_row(ev) for ev in f.problem.evaluate_population(X)]


class _PopulationCall:
    """What a runner receives as ``f``: the problem, and ``f(x)`` for one vector."""

    def __init__(self, problem):
        self.problem = problem

    def __call__(self, x):
        return evaluation_row(self.problem.evaluate_population(np.asarray(x)[None])[0])


class FastGainTuningProblem(GainTuningProblem):
    """:class:`~aerialftc.tuning.problem.GainTuningProblem` flown by the fast engine.

    Same decision vector, bounds, objectives (names, order), ``G``, penalty and outputs
    (``F``, ``G``, ``status``, ``message``, ``wall_time_s``); a vectorised pymoo problem
    (``elementwise=False``): ``_evaluate`` hands the whole population to ``elementwise_runner``
    in one call — by default straight to :meth:`evaluate_population`, in a tuning run the
    :class:`aerialftc.tuning.runner.PersistentRunner`, which stores every row in SQLite and
    flies the vectors it has not seen in one :meth:`evaluate_population` call.

    Parameters
    ----------
    scenario, controller, objectives, dofs
        As :class:`~aerialftc.tuning.problem.GainTuningProblem`; the scenario must pass
        :func:`check_supported`.
    chunk : int
        Particles per :func:`simulate_population` call (memory: about 0.5 MB per particle of a
        6 s flight).

    Example
    -------
    >>> p = FastGainTuningProblem("quad-tuning")
    >>> p.n_var, p.n_obj
    (30, 18)
    """

    def __init__(
        self, scenario, controller=None, *, objectives=None, dofs=None, chunk=DEFAULT_CHUNK
    ):
        super().__init__(
            scenario,
            controller,
            objectives=objectives,
            dofs=dofs,
            elementwise=False,
            elementwise_runner=_PopulationRunner(),
        )
        check_supported(self.scenario_for(self.nominal))
        if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
            raise ValueError(f"chunk must be an integer >= 1, got {chunk!r}")
        self.chunk = chunk

    def __getstate__(self):
        state = self.__dict__.copy()
        state["elementwise_runner"] = _PopulationRunner()
        return state

    def evaluate_gains(self, x) -> Evaluation:
        """Fly one decision vector (a population of one); never raises."""
        return self.evaluate_population(np.asarray(x, dtype=float)[None])[0]

    def evaluate_population(self, X) -> list[Evaluation]:
        """One :class:`~aerialftc.tuning.problem.Evaluation` per row of ``X`` (B, n_var).

        With ``[tuning] seeds = S`` each row flies S times (noise seeds ``seed … seed + S − 1``)
        in the same batch, combined by :func:`aerialftc.tuning.problem.combine_seeds`.
        """
        X = np.atleast_2d(np.asarray(X, dtype=float))
        scenario = self.scenario_for(self.nominal)
        t_fault = min((f.t for f in scenario.faults), default=None)
        dof_idx = [DOF_NAMES.index(d) for d in self.dofs]
        n_seeds = len(self.seeds)
        per_chunk = max(1, self.chunk // n_seeds)
        out: list[Evaluation] = []
        for lo in range(0, X.shape[0], per_chunk):
            Xc = X[lo : lo + per_chunk]
            w0 = time.perf_counter()
            flights = np.repeat(Xc, n_seeds, axis=0)  # row i, seed k at i·S + k
            seeds = np.tile(np.asarray(self.seeds, dtype=np.int64), len(Xc))
            try:
                res = simulate_population(scenario, self.full_vector(flights), seeds=seeds)
            except ValueError as err:  # e.g. a vector outside the bounds
                msg = str(err).splitlines()[0]
                wall = (time.perf_counter() - w0) / len(Xc)
                out += [Evaluation(x, np.full(self.n_obj, PENALTY), 2.0, "error", msg, wall)
                        for x in Xc]  # fmt: skip
                continue
            F = batch_objectives(res, self.objectives, dof_idx, t_fault, scenario.vehicle.mass)
            wall = (time.perf_counter() - w0) / len(Xc)
            for i, x in enumerate(Xc):
                one = [
                    flight_evaluation(
                        x,
                        F[j],
                        str(res.status[j]),
                        str(res.message[j]),
                        float(res.sim_time_s[j]),
                        scenario.duration,
                        self.n_obj,
                        wall,
                    )  # fmt: skip
                    for j in range(i * n_seeds, (i + 1) * n_seeds)
                ]
                out.append(combine_seeds(x.copy(), one, self.n_obj, wall))
        return out

    def _evaluate(self, X, out, *args, **kwargs):
        rows = self.elementwise_runner(_PopulationCall(self), X)
        out["F"] = np.array([r["F"] for r in rows])
        out["G"] = np.array([r["G"] for r in rows])
        for key in ("status", "message", "wall_time_s"):
            out[key] = np.array(
                [r[key] for r in rows], dtype=object if key != "wall_time_s" else float
            )


__all__ = ["FastGainTuningProblem", "batch_objectives"]
