"""MOPSO of Coello & Lechuga as a pymoo algorithm (thesis Ch 5.2, Algorithm 1, Table 5.1).

The multi-objective particle swarm that the thesis uses for controller-gains tuning: a swarm of
particles moves with the velocity update eq 5.1; the non-dominated solutions found so far are kept
in an external repository laid on an adaptive hypercube grid; each particle's leader (REP[h] in
eq 5.1) is drawn from the repository by roulette over the occupied hypercubes, a cell holding
``count`` members weighing ``10 / count``, so sparsely populated regions of the front attract the
swarm. A mutation operator whose probability and range shrink with the generations keeps the swarm
exploring early on. Constraints (pymoo ``G``, feasible when ``<= 0``) are handled by
feasibility-first dominance: feasible beats infeasible, two infeasible solutions are compared by
total constraint violation.

Flight (see :func:`mopso_equation`): the particle moves by the full eq-5.1 velocity and the 5 %
cap of Table 5.1 limits the velocity it carries to the next generation, as in the implementation
the thesis used (Martínez-Cagigal [171] caps after the move).

Departure at the bounds (the default): a coordinate leaving the bounds is put on the bound and
keeps its velocity (``boundary="clip"``). The thesis's implementation [171], like Coello &
Lechuga, also reverses that velocity (``boundary="reflect"``, the literal rule, one option away:
``MOPSO(boundary="reflect")``, ``aerialftc tune --algorithm mopso-literal``). Measured with
``benchmarks/mopso_igd.py`` at equal evaluations, the reversal throws the swarm off optima that
lie on a bound — all of ZDT1-3's (x_2..x_n = 0) — and the default is far better there
(10 000 evaluations, 3 seeds: ZDT1 IGD 0.111 literal against 0.007 default, ZDT2 0.306 / 0.007,
ZDT3 0.112 / 0.009); where the optimum lies inside the box the two are alike (DTLZ2, 3
objectives, 20 000 evaluations: 0.118 / 0.124). Table: ``benchmarks/results/mopso_igd.md``.
Capping the move itself (``velocity_cap="step"``) is a further option (ZDT1 IGD ≈ 1.7).

Mutation, a reading: Table 5.1's "uniform mutation percentage 0.5" is the name of [171]'s
parameter ``u_mut``. In [171] (after Sierra & Coello 2005) the swarm is split into thirds: the
first is not mutated, a fraction ``u_mut`` of the second is redrawn uniformly over the whole box
every generation, and the third is redrawn at the rate (1 − g/G)^(5·n_var). This package reads
the 0.5 instead as the mutation rate of Coello, Toscano & Lechuga 2004 (the operator the
thesis's own reference [50] describes): every particle may mutate, one variable at a time,
with a probability and a range that shrink as (1 − t/(0.5·T))^1.5 and vanish after half the run
(:func:`coello_mutation`). Both readings give 0.5 the same role — how much of the search keeps
exploring — but they are different operators.

The pure numpy functions below (one implementation of each step) serve the :class:`MOPSO` shell and
the tests; :class:`MOPSO` only keeps the swarm state and fills pymoo's template methods.

References
----------
C. A. Coello Coello and M. S. Lechuga, "MOPSO: a proposal for multiple objective particle swarm
optimization", CEC 2002; C. A. Coello Coello, G. Toscano Pulido and M. S. Lechuga, "Handling
multiple objectives with particle swarm optimization", IEEE TEC 8(3), 2004 (grid, leader
roulette, mutation operator).

Example
-------
>>> from pymoo.optimize import minimize
>>> from pymoo.problems import get_problem
>>> res = minimize(get_problem("zdt1"), MOPSO(pop_size=50), ("n_gen", 50), seed=1)
>>> res.F.shape[1]
2
"""

from __future__ import annotations

import numbers

import numpy as np
from pymoo.core.algorithm import Algorithm
from pymoo.core.population import Population
from pymoo.operators.sampling.rnd import FloatRandomSampling
from pymoo.util.display.multi import MultiObjectiveOutput

from aerialftc.jit import njit

__all__ = [
    "BOUNDARIES",
    "MOPSO",
    "ROULETTE_NUMERATOR",
    "VELOCITY_CAPS",
    "coello_mutation",
    "constrained_dominance",
    "crowded_cell_truncation",
    "grid_geometry",
    "hypercube_indices",
    "mopso_equation",
    "non_dominated_unique",
    "occupied_cells",
    "roulette_probabilities",
    "select_leaders",
    "update_personal_best",
]

# fitness numerator of a hypercube in the leader roulette: fitness = 10 / count (Coello 2004)
ROULETTE_NUMERATOR = 10.0
# exponent of the mutation schedule (1 - t / (T * p_m)) ** 1.5 (Coello 2004, reference code)
_MUTATION_EXPONENT = 1.5
# options of mopso_equation
VELOCITY_CAPS = ("memory", "step")
BOUNDARIES = ("clip", "reflect")


# =================================================================================================
# Dominance
# =================================================================================================


@njit
def _dominates(fi, cvi, fj, cvj):
    """Whether solution ``i`` dominates solution ``j`` under feasibility-first dominance (kernel).

    ``fi, fj`` are finite (m,) objective vectors, ``cvi, cvj`` violations without NaN (``<= 0``
    feasible); the rule is stated in :func:`constrained_dominance`. The Pareto comparison stops
    at the first objective in which ``i`` is worse.
    """
    if cvi <= 0.0 and cvj <= 0.0:
        strict = False
        for k in range(fi.shape[0]):
            if fi[k] > fj[k]:
                return False
            if fi[k] < fj[k]:
                strict = True
        return strict
    if cvi <= 0.0:
        return True  # feasible beats infeasible
    if cvj <= 0.0:
        return False
    return cvi < cvj  # both infeasible: the smaller violation wins


@njit
def _dominance_matrix(F, CV):
    """``D[i, j] = _dominates(i, j)`` for all pairs of a prepared block (kernel)."""
    n = F.shape[0]
    D = np.zeros((n, n), dtype=np.bool_)
    for i in range(n):
        for j in range(n):
            D[i, j] = _dominates(F[i], CV[i], F[j], CV[j])
    return D


@njit
def _dominated_in_order(F, CV, order, n_front):
    """Whether each solution of a prepared block is dominated by any other (kernel).

    ``order`` must visit every dominator of a solution before the solution itself (a linear
    extension of the relation, see :func:`_dominance_order`). The relation is transitive, so a
    dominated solution is dominated by a non-dominated one that comes earlier: each solution is
    compared with the non-dominated solutions found so far only, stopping at the first dominator.
    Rows ``< n_front`` are known not to dominate one another: they are compared with the other
    rows only.
    """
    n = F.shape[0]
    dominated = np.zeros(n, dtype=np.bool_)
    known = np.empty(n, dtype=np.int64)  # non-dominated so far, rows < n_front
    other = np.empty(n, dtype=np.int64)  # non-dominated so far, rows >= n_front
    n_known = 0
    n_other = 0
    for j in order:
        for a in range(n_other):
            i = other[a]
            if _dominates(F[i], CV[i], F[j], CV[j]):
                dominated[j] = True
                break
        if j >= n_front and not dominated[j]:
            for a in range(n_known):
                i = known[a]
                if _dominates(F[i], CV[i], F[j], CV[j]):
                    dominated[j] = True
                    break
        if not dominated[j]:
            if j < n_front:
                known[n_known] = j
                n_known += 1
            else:
                other[n_other] = j
                n_other += 1
    return dominated


def _prepare(F, CV) -> tuple[np.ndarray, np.ndarray]:
    """Objectives and violations as the kernels take them: invalid rows infinitely violating."""
    F = np.asarray(F, dtype=float)
    CV = np.asarray(CV, dtype=float).reshape(-1).copy()
    if F.ndim != 2 or len(CV) != len(F):  # the kernels index CV by the rows of F
        raise ValueError(f"F must be (n, m) and CV (n,): got F {F.shape}, CV of {len(CV)} entries")
    invalid = ~np.all(np.isfinite(F), axis=1) | np.isnan(CV)
    CV[invalid] = np.inf
    return np.where(np.isfinite(F), F, 0.0), CV


def _dominance_order(F: np.ndarray, CV: np.ndarray) -> np.ndarray:
    """A visiting order in which every dominator precedes what it dominates (prepared input).

    Feasible first, then infeasible by increasing violation; the feasible ones in lexicographic
    order of the objectives (a Pareto dominator is lexicographically smaller).
    """
    feasible = CV <= 0.0
    keys = np.vstack([F[:, ::-1].T, np.where(feasible, 0.0, CV), ~feasible])
    return np.lexsort(keys)


def constrained_dominance(F: np.ndarray, CV: np.ndarray) -> np.ndarray:
    """Feasibility-first dominance matrix.

    Parameters
    ----------
    F : (n, m) array
        Objective values (minimised).
    CV : (n,) array
        Total constraint violation, ``<= 0`` feasible (pymoo's ``CV``).

    Returns
    -------
    (n, n) bool array
        ``D[i, j]`` is True when solution ``i`` dominates solution ``j``: both feasible and ``i``
        Pareto-dominates ``j``; or ``i`` feasible and ``j`` not; or both infeasible and ``i`` has
        the smaller violation. A solution with a non-finite objective (a failed evaluation)
        counts as infinitely violating: every valid solution dominates it.
    """
    return _dominance_matrix(*_prepare(F, CV))


def non_dominated_unique(F: np.ndarray, CV: np.ndarray, n_front: int = 0) -> np.ndarray:
    """Indices of the non-dominated solutions, first occurrence of duplicate objectives only.

    Parameters
    ----------
    F : (n, m) array
        Objective values.
    CV : (n,) array
        Total constraint violation.
    n_front : int
        The first ``n_front`` rows are known not to dominate one another (a repository merged
        with new candidates): comparisons among them are skipped. The result is the same as
        with 0 when that holds.

    Returns
    -------
    (k,) int array
        Increasing indices into ``F`` of the solutions no other solution dominates
        (:func:`constrained_dominance`), with repeated objective vectors kept once.

    Notes
    -----
    Compiled, without the (n, n) matrix: each solution is compared with the non-dominated ones
    before it in an order that puts dominators first, each comparison stopping early.
    """
    F = np.asarray(F, dtype=float)
    n_front = _check_int("n_front", n_front, 0)
    Fp, CVp = _prepare(F, CV)
    order = _dominance_order(Fp, CVp)
    keep = np.flatnonzero(~_dominated_in_order(Fp, CVp, order, n_front))
    _, first = np.unique(F[keep], axis=0, return_index=True)
    return keep[np.sort(first)]


def update_personal_best(
    F_new: np.ndarray,
    CV_new: np.ndarray,
    F_best: np.ndarray,
    CV_best: np.ndarray,
    coin: np.ndarray,
) -> np.ndarray:
    """Which particles replace their memory (Algorithm 1, lines 14-15).

    Parameters
    ----------
    F_new, CV_new : (n, m), (n,) arrays
        Objectives and violation at the particles' new positions.
    F_best, CV_best : (n, m), (n,) arrays
        Objectives and violation of the particles' personal bests.
    coin : (n,) array of floats in [0, 1)
        Uniform draws deciding the mutually non-dominated cases (replace when ``coin < 0.5``).

    Returns
    -------
    (n,) bool array
        True where the new position becomes the personal best: it dominates the memory, or
        neither dominates the other and the coin says so.
    """
    n = len(F_new)
    if np.shape(F_best) != np.shape(F_new) or np.shape(coin) != (n,):
        raise ValueError(
            f"F_new {np.shape(F_new)}, F_best {np.shape(F_best)} and coin {np.shape(coin)} "
            "must describe the same particles"
        )
    F = np.concatenate([np.asarray(F_new, float), np.asarray(F_best, float)])
    CV = np.concatenate([np.asarray(CV_new, float), np.asarray(CV_best, float)])
    D = constrained_dominance(F, CV)
    idx = np.arange(n)
    new_dominates = D[idx, n + idx]
    best_dominates = D[n + idx, idx]
    tie = ~new_dominates & ~best_dominates
    return new_dominates | (tie & (np.asarray(coin) < 0.5))


# =================================================================================================
# Adaptive hypercube grid
# =================================================================================================


def grid_geometry(F: np.ndarray, n_div: int) -> tuple[np.ndarray, np.ndarray]:
    """Origin and cell width of the hypercube grid over a repository.

    Following the reference implementation, ``n_div`` cells of width ``(max - min) / (n_div - 1)``
    per objective start half a cell below the minimum, so the extreme members sit in the centres
    of the outer cells. An objective with zero spread gets unit width.

    Parameters
    ----------
    F : (n, m) array
        Objective values of the repository members (n >= 1).
    n_div : int
        Divisions per objective (Table 5.1: 40), >= 2.

    Returns
    -------
    origin, width : (m,) arrays
    """
    F = np.asarray(F, dtype=float)
    spread = F.max(axis=0) - F.min(axis=0)
    width = np.where(spread > 0.0, spread / (n_div - 1), 1.0)
    origin = F.min(axis=0) - 0.5 * width
    return origin, width


def hypercube_indices(F: np.ndarray, origin: np.ndarray, width: np.ndarray) -> np.ndarray:
    """Integer cell coordinates of objective vectors on the grid.

    Parameters
    ----------
    F : (n, m) array
    origin, width : (m,) arrays
        Grid from :func:`grid_geometry`.

    Returns
    -------
    (n, m) int array
        ``floor((F - origin) / width)``; a coordinate outside ``[0, n_div)`` means the point
        lies outside the grid (the grid must then be rebuilt).
    """
    return np.floor((np.asarray(F, dtype=float) - origin) / width).astype(np.int64)


def occupied_cells(cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Group repository members by hypercube.

    Parameters
    ----------
    cells : (n, m) int array
        Cell coordinates from :func:`hypercube_indices`.

    Returns
    -------
    member_cell : (n,) int array
        Index of each member's cell among the occupied cells.
    counts : (k,) int array
        Number of members in each occupied cell.
    """
    _, member_cell, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
    return member_cell.reshape(-1), counts


def roulette_probabilities(counts: np.ndarray, numerator: float = ROULETTE_NUMERATOR) -> np.ndarray:
    """Leader-roulette probabilities of the occupied cells.

    Parameters
    ----------
    counts : (k,) int array
        Members per occupied cell (all >= 1).
    numerator : float
        Fitness numerator, ``fitness = numerator / count`` (Coello: 10).

    Returns
    -------
    (k,) array
        ``fitness / sum(fitness)``; the numerator cancels, it is kept for fidelity.
    """
    fitness = numerator / np.asarray(counts, dtype=float)
    return fitness / fitness.sum()


def select_leaders(
    member_cell: np.ndarray, counts: np.ndarray, n: int, random_state: np.random.Generator
) -> np.ndarray:
    """Draw ``n`` leaders (REP[h] of eq 5.1): a cell by roulette, then a member uniformly in it.

    Parameters
    ----------
    member_cell, counts : arrays
        From :func:`occupied_cells`.
    n : int
        Number of leaders (one per particle).
    random_state : numpy Generator

    Returns
    -------
    (n,) int array
        Indices of repository members.
    """
    p = roulette_probabilities(counts)
    chosen_cell = random_state.choice(len(counts), size=n, p=p)
    # members sorted by cell; the k-th member of cell c sits at start[c] + k
    order = np.argsort(member_cell, kind="stable")
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    offset = np.floor(random_state.random(n) * counts[chosen_cell]).astype(np.int64)
    return order[start[chosen_cell] + offset]


def crowded_cell_truncation(
    cells: np.ndarray, size_limit: int, random_state: np.random.Generator
) -> np.ndarray:
    """Members kept when the repository exceeds its limit: remove from the most crowded cells.

    Repeatedly removes a random member of a most crowded cell (ties between cells broken at
    random) until ``size_limit`` members remain.

    Parameters
    ----------
    cells : (n, m) int array
        Cell coordinates of the members.
    size_limit : int
        Maximum repository size.
    random_state : numpy Generator

    Returns
    -------
    (min(n, size_limit),) int array
        Increasing indices of the members kept.
    """
    member_cell, counts = occupied_cells(cells)
    alive = np.ones(len(cells), dtype=bool)
    counts = counts.copy()
    for _ in range(len(cells) - size_limit):
        crowded = np.flatnonzero(counts == counts.max())
        cell = crowded[random_state.integers(len(crowded))]
        members = np.flatnonzero(alive & (member_cell == cell))
        alive[members[random_state.integers(len(members))]] = False
        counts[cell] -= 1
    return np.flatnonzero(alive)


# =================================================================================================
# Flight and mutation
# =================================================================================================


def mopso_equation(
    X: np.ndarray,
    P_X: np.ndarray,
    L_X: np.ndarray,
    V: np.ndarray,
    V_max: np.ndarray,
    xl: np.ndarray,
    xu: np.ndarray,
    w: float,
    c1: float,
    c2: float,
    r1: np.ndarray,
    r2: np.ndarray,
    velocity_cap: str = "memory",
    boundary: str = "clip",
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity update eq 5.1, velocity cap, position update and boundary handling.

    ``U = w V + c1 r1 (P_X - X) + c2 r2 (L_X - X)`` (eq 5.1, with Table 5.1's confidence factors).

    ``velocity_cap="memory"`` (default, the thesis's implementation [171]): the particle moves by
    ``U`` and the velocity it carries to the next generation is ``clip(U, -V_max, V_max)``.
    ``velocity_cap="step"``: ``U`` is clipped first and the particle moves by the clipped value.

    ``boundary="clip"`` (default, a departure from the thesis, see the module docstring): a
    coordinate that leaves ``[xl, xu]`` is set on the bound. ``boundary="reflect"`` (the rule of
    the thesis's implementation [171] and of Coello 2004): it is set on the bound and its
    velocity (after the cap) is reversed.

    Parameters
    ----------
    X, P_X, L_X, V : (n, d) arrays
        Positions, personal bests, leaders and velocities.
    V_max : (d,) array
        Velocity cap per variable (Table 5.1: 5 % of the range).
    xl, xu : (d,) arrays
        Bounds.
    w, c1, c2 : float
        Inertia, individual and swarm confidence factors.
    r1, r2 : (n, d) arrays
        Uniform draws in [0, 1].
    velocity_cap : {"memory", "step"}
    boundary : {"clip", "reflect"}

    Returns
    -------
    Xp, Vp : (n, d) arrays
        New positions and velocities.
    """
    if velocity_cap not in VELOCITY_CAPS:
        raise ValueError(f"velocity_cap must be one of {VELOCITY_CAPS}, got {velocity_cap!r}")
    if boundary not in BOUNDARIES:
        raise ValueError(f"boundary must be one of {BOUNDARIES}, got {boundary!r}")
    U = w * V + c1 * r1 * (P_X - X) + c2 * r2 * (L_X - X)  # eq 5.1
    Vp = np.clip(U, -V_max, V_max)
    Xp = X + (U if velocity_cap == "memory" else Vp)
    if boundary == "reflect":
        Vp = np.where((Xp < xl) | (Xp > xu), -Vp, Vp)
    return np.clip(Xp, xl, xu), Vp


def coello_mutation(
    X: np.ndarray,
    xl: np.ndarray,
    xu: np.ndarray,
    progress: float,
    mutation_rate: float,
    random_state: np.random.Generator,
) -> np.ndarray:
    """Coello's mutation operator (Algorithm 1, line 12), shrinking with the generations.

    With ``s = (1 - progress / mutation_rate) ** 1.5`` (zero once ``progress >= mutation_rate``)
    each particle mutates with probability ``s``: one random variable is redrawn uniformly in
    ``x ± s (xu - xl) / 2`` clipped to the bounds. At the start every particle mutates over the
    whole range; after the fraction ``mutation_rate`` of the run there is no mutation.

    Parameters
    ----------
    X : (n, d) array
        Positions after the flight.
    xl, xu : (d,) arrays
        Bounds.
    progress : float
        Fraction of the run elapsed, t / T in [0, 1].
    mutation_rate : float
        Table 5.1: 0.5.
    random_state : numpy Generator

    Returns
    -------
    (n, d) array
        Mutated copy of ``X``.
    """
    n, d = X.shape
    # always draw the same numbers so the stream does not depend on the schedule
    flip = random_state.random(n)
    dim = random_state.integers(0, d, size=n)
    u = random_state.random(n)
    if mutation_rate <= 0.0 or progress >= mutation_rate:
        return X.copy()
    s = (1.0 - progress / mutation_rate) ** _MUTATION_EXPONENT
    rows = np.flatnonzero(flip < s)
    cols = dim[rows]
    half = s * (xu[cols] - xl[cols]) / 2.0
    lo = np.maximum(X[rows, cols] - half, xl[cols])
    hi = np.minimum(X[rows, cols] + half, xu[cols])
    Xm = X.copy()
    Xm[rows, cols] = lo + u[rows] * (hi - lo)
    return Xm


# =================================================================================================
# pymoo shell
# =================================================================================================


def _check_int(name: str, value, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _check_float(name: str, value, low: float, high: float, low_open: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not np.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if value > high or value < low or (low_open and value == low):
        bracket = "(" if low_open else "["
        raise ValueError(f"{name} must lie in {bracket}{low}, {high}], got {value!r}")
    return float(value)


class MOPSO(Algorithm):
    """Multi-objective particle swarm optimisation of Coello & Lechuga (thesis Algorithm 1).

    Parameters
    ----------
    pop_size : int
        Number of particles.
    w : float
        Inertia weight (Table 5.1: 0.4).
    c1 : float
        Individual confidence factor (Table 5.1: 2).
    c2 : float
        Swarm confidence factor (Table 5.1: 2).
    n_div : int
        Grid divisions per objective (Table 5.1: 40).
    max_velocity_rate : float
        Velocity cap as a fraction of each variable's range (Table 5.1: 5 % -> 0.05).
    mutation_rate : float
        Fraction of the run during which the mutation acts (Table 5.1's "uniform mutation
        percentage" 0.5, read as Coello 2004's mutation rate; see the module docstring).
    repository_size : int
        Maximum number of repository members (Table 6.1 uses 3000 for the aerial manipulator).
    velocity_cap : {"memory", "step"}
        Where the cap acts, see :func:`mopso_equation`. "memory" (the thesis's implementation
        [171]) caps the velocity carried over; "step" caps the move itself.
    boundary : {"clip", "reflect"}
        "clip" (default, a measured departure) puts an escaping coordinate on the bound;
        "reflect" (the thesis's implementation [171], Coello 2004) also reverses its velocity.
    sampling : pymoo Sampling
        Initial positions (uniform in the bounds by default).
    **kwargs
        Passed to :class:`pymoo.core.algorithm.Algorithm` (``seed``, ``termination``, ...).

    Notes
    -----
    Defaults: Table 5.1 values with ``velocity_cap="memory"`` (as [171]) and ``boundary="clip"``
    (not as [171], which reverses the velocity: ``boundary="reflect"``). Capping the step to 5 %
    of the range or reversing the velocity at the bounds keeps the swarm off optima on the
    bounds (ZDT1 IGD about 1.7 and 0.11 instead of 0.007 at 10 000 evaluations).

    The mutation schedule needs the elapsed fraction of the run, taken from the termination's
    progress (``termination.perc``): exact for ``("n_gen", N)`` and ``("n_eval", N)``.
    ``result.opt`` (and ``res.X``, ``res.F``) is the repository.

    Example
    -------
    >>> from pymoo.optimize import minimize
    >>> from pymoo.problems import get_problem
    >>> res = minimize(get_problem("zdt1"), MOPSO(pop_size=100), ("n_gen", 100), seed=1)
    """

    def __init__(
        self,
        pop_size: int = 100,
        w: float = 0.4,
        c1: float = 2.0,
        c2: float = 2.0,
        n_div: int = 40,
        max_velocity_rate: float = 0.05,
        mutation_rate: float = 0.5,
        repository_size: int = 100,
        velocity_cap: str = "memory",
        boundary: str = "clip",
        sampling=None,
        output=None,
        **kwargs,
    ):
        super().__init__(output=MultiObjectiveOutput() if output is None else output, **kwargs)
        self.pop_size = _check_int("pop_size", pop_size, 1)
        self.w = _check_float("w", w, 0.0, np.inf)
        self.c1 = _check_float("c1", c1, 0.0, np.inf)
        self.c2 = _check_float("c2", c2, 0.0, np.inf)
        self.n_div = _check_int("n_div", n_div, 2)
        self.max_velocity_rate = _check_float(
            "max_velocity_rate", max_velocity_rate, 0.0, 1.0, low_open=True
        )
        self.mutation_rate = _check_float("mutation_rate", mutation_rate, 0.0, 1.0)
        self.repository_size = _check_int("repository_size", repository_size, 1)
        if velocity_cap not in VELOCITY_CAPS:
            raise ValueError(f"velocity_cap must be one of {VELOCITY_CAPS}, got {velocity_cap!r}")
        if boundary not in BOUNDARIES:
            raise ValueError(f"boundary must be one of {BOUNDARIES}, got {boundary!r}")
        self.velocity_cap = velocity_cap
        self.boundary = boundary
        self.sampling = FloatRandomSampling() if sampling is None else sampling

        # swarm state, set in _initialize_advance
        self.V = None  # velocities (n, d)
        self.pbest = None  # Population of personal bests
        self.repository = None  # Population of non-dominated members
        self.grid_origin = None  # (m,) grid from grid_geometry
        self.grid_width = None
        self.V_max = None

    # --- template methods ------------------------------------------------------------------------

    def _setup(self, problem, **kwargs):
        if problem.n_obj < 2:
            raise ValueError(f"problem.n_obj must be >= 2 for MOPSO, got {problem.n_obj}")
        xl, xu = problem.bounds()
        if xl is None or xu is None:
            raise ValueError("problem bounds xl, xu must be set for MOPSO")
        xl, xu = np.asarray(xl, dtype=float), np.asarray(xu, dtype=float)
        if not (np.all(np.isfinite(xl)) and np.all(np.isfinite(xu)) and np.all(xu > xl)):
            raise ValueError("problem bounds must be finite with xu > xl for MOPSO")
        self.V_max = self.max_velocity_rate * (xu - xl)

    def _initialize_infill(self):
        return self.sampling.do(self.problem, self.pop_size, random_state=self.random_state)

    def _initialize_advance(self, infills=None, **kwargs):
        self.pop = infills
        self.V = np.zeros((len(infills), self.problem.n_var))  # Algorithm 1, line 4
        self.pbest = infills.copy()
        self.repository = Population.empty()
        self._update_repository(infills)  # Algorithm 1, line 6

    def _infill(self):
        xl, xu = (np.asarray(b, dtype=float) for b in self.problem.bounds())
        n, d = len(self.pop), self.problem.n_var
        member_cell, counts = occupied_cells(self._cells(self.repository.get("F")))
        leaders = select_leaders(member_cell, counts, n, self.random_state)
        r1 = self.random_state.random((n, d))
        r2 = self.random_state.random((n, d))
        X, V = mopso_equation(
            self.pop.get("X"),
            self.pbest.get("X"),
            self.repository.get("X")[leaders],
            self.V,
            self.V_max,
            xl,
            xu,
            self.w,
            self.c1,
            self.c2,
            r1,
            r2,
            velocity_cap=self.velocity_cap,
            boundary=self.boundary,
        )
        progress = float(np.clip(self.termination.perc, 0.0, 1.0))
        X = coello_mutation(X, xl, xu, progress, self.mutation_rate, self.random_state)
        off = Population.new("X", X)
        off.set("V", V)
        return off

    def _advance(self, infills=None, **kwargs):
        self._update_repository(infills)
        F, CV = infills.get("F"), infills.get("CV").reshape(-1)
        coin = self.random_state.random(len(infills))
        better = update_personal_best(
            F, CV, self.pbest.get("F"), self.pbest.get("CV").reshape(-1), coin
        )
        pbest = self.pbest.copy()
        pbest[better] = infills[better]
        self.pbest = pbest
        self.V = infills.get("V")
        self.pop = infills

    def _set_optimum(self):
        self.opt = self.repository

    # --- repository ------------------------------------------------------------------------------

    def _cells(self, F):
        return hypercube_indices(F, self.grid_origin, self.grid_width)

    def _update_repository(self, candidates):
        merged = Population.merge(self.repository, candidates)
        F, CV = merged.get("F"), merged.get("CV").reshape(-1)
        keep = non_dominated_unique(F, CV, n_front=len(self.repository))  # members: non-dominated
        merged, F = merged[keep], F[keep]
        # rebuild the grid when it does not exist yet or a member falls outside it
        if self.grid_origin is None:
            rebuild = True
        else:
            cells = self._cells(F)
            rebuild = bool(np.any((cells < 0) | (cells >= self.n_div)))
        if rebuild:
            self.grid_origin, self.grid_width = grid_geometry(F, self.n_div)
        if len(merged) > self.repository_size:
            kept = crowded_cell_truncation(self._cells(F), self.repository_size, self.random_state)
            merged = merged[kept]
        self.repository = merged
