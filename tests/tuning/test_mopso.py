"""Tests of the thesis MOPSO (Ch 5.2, Algorithm 1, eq 5.1, Table 5.1)."""

import copy
import pickle

import numpy as np
import pytest
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.indicators.igd import IGD
from pymoo.optimize import minimize
from pymoo.problems import get_problem
from pymoo.termination import get_termination
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

from aerialftc.tuning.mopso import (
    MOPSO,
    coello_mutation,
    constrained_dominance,
    crowded_cell_truncation,
    grid_geometry,
    hypercube_indices,
    mopso_equation,
    non_dominated_unique,
    occupied_cells,
    roulette_probabilities,
    select_leaders,
    update_personal_best,
)


def _run(problem, algorithm, n_gen, seed):
    return minimize(problem, algorithm, ("n_gen", n_gen), seed=seed)


# --- algorithm-level behaviour -------------------------------------------------------------------


def test_table_5_1_defaults():
    a = MOPSO()
    assert (a.w, a.c1, a.c2, a.n_div, a.max_velocity_rate, a.mutation_rate) == (
        0.4,
        2.0,
        2.0,
        40,
        0.05,
        0.5,
    )
    assert a.repository_size == 100


def test_seed_reproduces_front():
    problem = get_problem("zdt1", n_var=10)
    f1 = _run(problem, MOPSO(pop_size=20), 20, seed=7).F
    f2 = _run(problem, MOPSO(pop_size=20), 20, seed=7).F
    f3 = _run(problem, MOPSO(pop_size=20), 20, seed=8).F
    np.testing.assert_array_equal(f1, f2)
    assert f1.shape != f3.shape or not np.array_equal(f1, f3)


def test_repository_non_dominated_and_within_limit():
    problem = get_problem("zdt1", n_var=10)
    res = _run(problem, MOPSO(pop_size=30, repository_size=15), 30, seed=3)
    assert 2 <= len(res.F) <= 15
    # pymoo's own non-dominated sort: every member is on the first front
    front = NonDominatedSorting().do(res.F, only_non_dominated_front=True)
    assert len(front) == len(res.F)
    # result.opt is the repository
    np.testing.assert_array_equal(res.F, res.algorithm.repository.get("F"))


def test_constrained_problem_returns_feasible_front():
    # SRN: the constraints cut the unconstrained Pareto set, so they are active on the front
    problem = get_problem("srn")
    res = _run(problem, MOPSO(pop_size=40), 40, seed=1)
    assert len(res.F) >= 10
    assert np.all(res.G <= 0.0)
    assert np.all(res.CV == 0.0)


def test_zdt1_igd_at_10000_evaluations_beats_nsga2_and_the_literal_boundary_rule():
    """ZDT1 (30 variables), 100 × 100 evaluations, seed 1. Measured over seeds 1-5 (pymoo 0.6):
    MOPSO 0.006-0.008, NSGA-II 0.015-0.019, MOPSO with the thesis's literal boundary rule
    (velocity reversed at a bound, [171]) about 0.11. The threshold 0.011 separates MOPSO from
    NSGA-II, and both comparisons are checked in the same run, so the test fails if MOPSO is
    no better than NSGA-II — and shows the measured reason for the default's departure."""
    problem = get_problem("zdt1")
    igd = IGD(problem.pareto_front())
    mopso = igd(_run(problem, MOPSO(pop_size=100), 100, seed=1).F)
    nsga2 = igd(_run(problem, NSGA2(pop_size=100), 100, seed=1).F)
    literal = igd(_run(problem, MOPSO(pop_size=100, boundary="reflect"), 100, seed=1).F)
    assert mopso < 0.011 < nsga2
    assert literal > 5 * mopso


@pytest.mark.parametrize("clone", ["pickle", "deepcopy"])
def test_checkpoint_mid_run_gives_same_front(clone):
    problem = get_problem("zdt2", n_var=8)

    def fresh():
        a = MOPSO(pop_size=16)
        a.setup(problem, termination=get_termination("n_gen", 24), seed=11)
        return a

    straight = fresh()
    while straight.has_next():
        straight.next()

    resumed = fresh()
    for _ in range(9):
        resumed.next()
    resumed = pickle.loads(pickle.dumps(resumed)) if clone == "pickle" else copy.deepcopy(resumed)
    while resumed.has_next():
        resumed.next()

    np.testing.assert_array_equal(resumed.result().F, straight.result().F)
    np.testing.assert_array_equal(resumed.result().X, straight.result().X)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"pop_size": 0},
        {"w": -0.1},
        {"n_div": 1},
        {"max_velocity_rate": 0.0},
        {"mutation_rate": 1.5},
        {"repository_size": 2.5},
        {"boundary": "bounce"},
        {"velocity_cap": "none"},
    ],
)
def test_bad_parameters_raise(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        MOPSO(**kwargs)


def test_single_objective_problem_raises():
    with pytest.raises(ValueError, match="n_obj"):
        _run(get_problem("sphere"), MOPSO(pop_size=5), 2, seed=1)


# --- dominance -----------------------------------------------------------------------------------


def test_constrained_dominance_feasibility_first():
    F = np.array([[1.0, 1.0], [2.0, 2.0], [0.0, 0.0], [0.5, 3.0], [0.0, 0.0]])
    CV = np.array([0.0, 0.0, 2.0, 0.0, 1.0])
    D = constrained_dominance(F, CV)
    assert D[0, 1] and not D[1, 0]  # Pareto among feasible
    assert not D[0, 3] and not D[3, 0]  # mutually non-dominated
    assert D[1, 2] and not D[2, 1]  # feasible beats infeasible with better F
    assert D[4, 2] and not D[2, 4]  # smaller violation wins among infeasible
    assert not np.any(np.diag(D))
    np.testing.assert_array_equal(non_dominated_unique(F, CV), [0, 3])


def test_non_dominated_unique_drops_duplicates():
    F = np.array([[1.0, 2.0], [1.0, 2.0], [2.0, 1.0]])
    np.testing.assert_array_equal(non_dominated_unique(F, np.zeros(3)), [0, 2])


def _reference_dominance(F, CV):
    """The feasibility-first rule of constrained_dominance's docstring, pair by pair."""
    F, CV = np.asarray(F, float), np.asarray(CV, float).copy()
    CV[~np.all(np.isfinite(F), axis=1) | np.isnan(CV)] = np.inf  # failed: infinitely violating
    n = len(F)
    D = np.zeros((n, n), dtype=bool)
    for i in range(n):
        for j in range(n):
            if CV[i] <= 0 and CV[j] <= 0:
                D[i, j] = bool(np.all(F[i] <= F[j]) and np.any(F[i] < F[j]))
            elif CV[i] <= 0:
                D[i, j] = True
            elif CV[j] > 0:
                D[i, j] = bool(CV[i] < CV[j])
    return D


def _reference_non_dominated_unique(F, CV):
    keep = []
    for j in np.flatnonzero(~_reference_dominance(F, CV).any(axis=0)):
        if not any(np.array_equal(F[j], F[k]) for k in keep):  # NaN rows never equal
            keep.append(j)
    return np.array(keep, dtype=int)


def _random_block(rng, n, m, levels, p_feasible):
    """Objectives on a coarse grid (ties; ``levels=0``: continuous), repeated rows, violations
    with ties (feasible ones 0 or negative), failed rows (NaN or infinite objective, NaN CV)."""
    F = rng.integers(0, levels, (n, m)).astype(float) if levels else rng.random((n, m))
    F[:, -1] = levels * (m - 1) - F[:, :-1].sum(axis=1) + rng.integers(0, 2, n)  # a wide front
    dup = rng.integers(0, n, n // 5)
    F[rng.integers(0, n, len(dup))] = F[dup]
    F[rng.random(n) < 0.05, rng.integers(0, m)] = np.nan
    F[rng.random(n) < 0.05, rng.integers(0, m)] = np.inf
    F[rng.random(n) < 0.03, rng.integers(0, m)] = -np.inf
    CV = np.where(rng.random(n) < p_feasible, -0.5 * rng.integers(0, 3, n), rng.integers(2, 5, n))
    CV = CV.astype(float)
    CV[rng.random(n) < 0.05] = np.nan
    return F, CV


@pytest.mark.parametrize(
    ("seed", "n", "m", "levels", "p_feasible"),
    [(0, 80, 2, 4, 0.7), (1, 80, 3, 3, 0.7), (2, 60, 18, 2, 0.7), (3, 120, 18, 0, 0.7),
     (4, 40, 3, 3, 0.0), (5, 30, 2, 3, 1.0)],
)  # fmt: skip
def test_compiled_dominance_equals_the_rule(seed, n, m, levels, p_feasible):
    """Both functions agree exactly with a direct transcription of the rule, also when the
    repository part (n_front) is given and when no or every row is feasible."""
    rng = np.random.default_rng(seed)
    F, CV = _random_block(rng, n, m, levels, p_feasible)
    np.testing.assert_array_equal(constrained_dominance(F, CV), _reference_dominance(F, CV))
    expected = _reference_non_dominated_unique(F, CV)
    np.testing.assert_array_equal(non_dominated_unique(F, CV), expected)
    # a repository (non-dominated, distinct) merged with candidates, as MOPSO does
    rep = expected[expected < n // 2]
    Fm, CVm = np.concatenate([F[rep], F[n // 2 :]]), np.concatenate([CV[rep], CV[n // 2 :]])
    np.testing.assert_array_equal(
        non_dominated_unique(Fm, CVm, n_front=len(rep)), _reference_non_dominated_unique(Fm, CVm)
    )


def test_non_dominated_unique_edge_cases():
    assert non_dominated_unique(np.empty((0, 3)), np.empty(0)).shape == (0,)
    assert constrained_dominance(np.empty((0, 3)), np.empty(0)).shape == (0, 0)
    # all failed: none dominates another; NaN rows are never duplicates
    F = np.array([[np.nan, 1.0], [np.nan, 1.0], [1.0, np.inf]])
    np.testing.assert_array_equal(non_dominated_unique(F, np.zeros(3)), [0, 1, 2])
    with pytest.raises(ValueError, match="n_front"):
        non_dominated_unique(F, np.zeros(3), n_front=-1)


def test_personal_best_update_rules():
    F_best = np.array([[1.0, 1.0], [1.0, 1.0], [1.0, 1.0], [1.0, 1.0]])
    F_new = np.array([[0.5, 0.5], [2.0, 2.0], [0.5, 2.0], [0.5, 2.0]])
    coin = np.array([0.9, 0.1, 0.1, 0.9])
    zeros = np.zeros(4)
    better = update_personal_best(F_new, zeros, F_best, zeros, coin)
    # dominates -> replace; dominated -> keep (even with a low coin); tie -> coin decides
    np.testing.assert_array_equal(better, [True, False, True, False])


# --- grid and roulette ---------------------------------------------------------------------------


def test_grid_cells_centre_the_extremes():
    F = np.array([[0.0, 10.0], [39.0, 10.0], [20.0, 10.0]])
    origin, width = grid_geometry(F, n_div=40)
    np.testing.assert_allclose(width, [1.0, 1.0])  # 39 / (40 - 1); zero spread -> unit width
    np.testing.assert_allclose(origin, [-0.5, 9.5])
    np.testing.assert_array_equal(hypercube_indices(F, origin, width), [[0, 0], [39, 0], [20, 0]])
    # a point beyond the maximum falls outside [0, n_div)
    assert hypercube_indices(np.array([[39.6, 10.0]]), origin, width)[0, 0] == 40


def test_occupied_cells_counts():
    cells = np.array([[0, 1], [2, 2], [0, 1], [0, 1], [2, 2], [5, 0]])
    member_cell, counts = occupied_cells(cells)
    assert sorted(counts.tolist()) == [1, 2, 3]
    np.testing.assert_array_equal(counts[member_cell], [3, 2, 3, 3, 2, 1])


def test_roulette_probabilities_ten_over_count():
    counts = np.array([1, 2, 4])
    fitness = np.array([10.0, 5.0, 2.5])
    np.testing.assert_allclose(roulette_probabilities(counts), fitness / fitness.sum())


def test_select_leaders_frequencies():
    # members 0 and 3 share cell A (count 2), members 1, 2, 4 ... cell B (count 3), member 5 alone
    cells = np.array([[0, 0], [1, 1], [1, 1], [0, 0], [1, 1], [7, 7]])
    member_cell, counts = occupied_cells(cells)
    n = 60_000
    picks = select_leaders(member_cell, counts, n, np.random.default_rng(0))
    freq = np.bincount(picks, minlength=6) / n
    p_cell = np.array([10 / 2, 10 / 3, 10 / 1]) / (10 / 2 + 10 / 3 + 10 / 1)
    expected = np.array([p_cell[0] / 2, p_cell[1] / 3, p_cell[1] / 3, p_cell[0] / 2])
    expected = np.append(expected, [p_cell[1] / 3, p_cell[2]])
    # 5 binomial standard deviations
    np.testing.assert_allclose(freq, expected, atol=5 * np.sqrt(0.25 / n))


def test_truncation_removes_from_most_crowded_cells():
    cells = np.array([[0, 0]] * 5 + [[1, 1]] * 2 + [[2, 2]])
    kept = crowded_cell_truncation(cells, 5, np.random.default_rng(0))
    assert len(kept) == 5
    # 5, 2, 1 -> the crowded cell loses three: 2, 2, 1
    _, counts = occupied_cells(cells[kept])
    assert sorted(counts.tolist()) == [1, 2, 2]
    assert np.all(np.isin(np.arange(5, 8), kept))


# --- flight and mutation -------------------------------------------------------------------------

_FLIGHT = dict(
    X=np.array([[0.5, 0.5]]),
    P_X=np.array([[0.7, 0.2]]),
    L_X=np.array([[0.9, 0.1]]),
    V=np.array([[0.1, -0.02]]),
    V_max=np.array([0.05, 0.05]),
    xl=np.zeros(2),
    xu=np.ones(2),
    w=0.4,
    c1=2.0,
    c2=2.0,
    r1=np.array([[0.5, 0.25]]),
    r2=np.array([[0.25, 0.5]]),
)
# eq 5.1 by hand: U = 0.4*0.1 + 2*0.5*0.2 + 2*0.25*0.4 = 0.44,
#                 U = 0.4*(-0.02) + 2*0.25*(-0.3) + 2*0.5*(-0.4) = -0.558


@pytest.mark.parametrize(
    ("velocity_cap", "boundary", "X_expected", "V_expected"),
    [
        ("memory", "clip", [0.94, 0.0], [0.05, -0.05]),
        ("memory", "reflect", [0.94, 0.0], [0.05, 0.05]),
        ("step", "clip", [0.55, 0.45], [0.05, -0.05]),
        ("step", "reflect", [0.55, 0.45], [0.05, -0.05]),
    ],
)
def test_mopso_equation_hand_computed(velocity_cap, boundary, X_expected, V_expected):
    Xp, Vp = mopso_equation(**_FLIGHT, velocity_cap=velocity_cap, boundary=boundary)
    np.testing.assert_allclose(Xp, [X_expected], atol=1e-15)
    np.testing.assert_allclose(Vp, [V_expected], atol=1e-15)


def test_mopso_equation_uncapped_matches_eq_5_1():
    flight = dict(_FLIGHT, V_max=np.array([10.0, 10.0]), xl=-np.ones(2) * 10, xu=np.ones(2) * 10)
    Xp, Vp = mopso_equation(**flight)
    np.testing.assert_allclose(Vp, [[0.44, -0.558]], atol=1e-15)
    np.testing.assert_allclose(Xp, [[0.94, -0.058]], atol=1e-15)


def test_mutation_schedule():
    rng = np.random.default_rng(2)
    xl, xu = np.zeros(5), np.full(5, 4.0)
    X = rng.uniform(xl, xu, size=(200, 5))
    # after the fraction mutation_rate of the run: no mutation
    np.testing.assert_array_equal(coello_mutation(X, xl, xu, 0.5, 0.5, rng), X)
    # at the start every particle mutates exactly one variable, anywhere inside the bounds
    changed = coello_mutation(X, xl, xu, 0.0, 0.5, rng) != X
    np.testing.assert_array_equal(changed.sum(axis=1), np.ones(200))
    # half-way through the mutation phase: s = 0.5 ** 1.5, range x +- s (xu - xl) / 2
    s = 0.5**1.5
    Xm = coello_mutation(X, xl, xu, 0.25, 0.5, rng)
    moved = np.abs(Xm - X)
    assert np.all(moved <= s * 4.0 / 2 + 1e-12)
    assert np.all((Xm >= xl) & (Xm <= xu))
    n_mutated = int((moved.sum(axis=1) > 0).sum())
    assert abs(n_mutated - s * 200) < 5 * np.sqrt(200 * s * (1 - s))


def test_failed_evaluation_is_dominated():
    F = np.array([[np.nan, 0.0], [5.0, 5.0], [np.inf, -1.0]])
    D = constrained_dominance(F, np.array([0.0, 3.0, 0.0]))
    assert D[1, 0] and D[1, 2] and not D[0, 1] and not D[2, 1]
    np.testing.assert_array_equal(non_dominated_unique(F, np.array([0.0, 3.0, 0.0])), [1])


def test_mismatched_objectives_and_violations_are_refused_before_the_kernel():
    # the compiled dominance kernels index CV by the rows of F: a short CV would be read past
    with pytest.raises(ValueError, match=r"F must be \(n, m\) and CV \(n,\)"):
        constrained_dominance(np.zeros((5, 2)), np.zeros(3))
    with pytest.raises(ValueError, match=r"F must be \(n, m\)"):
        non_dominated_unique(np.zeros(5), np.zeros(5))
    with pytest.raises(ValueError, match="same particles"):
        update_personal_best(np.zeros((4, 2)), np.zeros(4), np.zeros((3, 2)), np.zeros(3),
                             np.zeros(4))  # fmt: skip


def test_literal_boundary_rule_is_one_option_away():
    from aerialftc.tuning.runner import ALGORITHMS, make_algorithm

    assert MOPSO().boundary == "clip" and MOPSO(boundary="reflect").boundary == "reflect"
    assert "mopso-literal" in ALGORITHMS
    assert make_algorithm("mopso-literal", 4, 2).boundary == "reflect"
    assert make_algorithm("mopso", 4, 2).boundary == "clip"
