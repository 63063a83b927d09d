"""The gain-tuning problem: bounds, objective vector, infeasible flights, pickling."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from aerialftc.controllers import gains_to_vector, tuning_bounds
from aerialftc.scenario import load_scenario, resolve_gains
from aerialftc.systems.rotors import RotorFault
from aerialftc.tuning.problem import (
    PENALTY,
    GainTuningProblem,
    objective_values,
    parse_objective,
)
from aerialftc.tuning.runner import PersistentRunner, RunStore


@pytest.fixture(scope="module")
def short():
    return load_scenario("quad-tuning").replace(duration=0.8)


def test_quad_tuning_is_the_chapter_5_problem():
    p = GainTuningProblem("quad-tuning")
    assert (p.n_var, p.n_obj, p.n_ieq_constr) == (30, 18, 1)  # ISMC_b: 5 gains × 6 DoFs
    xl, xu = tuning_bounds("ISMC_b", "CRAZYFLIE")  # Table 5.3
    np.testing.assert_array_equal(p.xl, xl)
    np.testing.assert_array_equal(p.xu, xu)
    assert p.obj_labels[:4] == ["IAE_X", "ISCI_X", "IFAP_X", "IAE_Y"]
    assert p.obj_labels[-1] == "IFAP_yaw"


def test_objective_values_closed_forms():
    fs, T = 500.0, 2.0
    t = np.arange(int(T * fs) + 1) / fs
    c = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    e = np.tile(c, (len(t), 1))  # constant errors
    u = np.tile(2 * c, (len(t), 1))  # constant inputs
    s = np.ones_like(e)  # s never changes sign: IFAP over all frames (not the reported 0)
    F = objective_values(t, e, u, s, ["IAE", "ISCI", "IFAP"], [2, 5])
    # a constant input a in every frame: |Y[m, k]| = a |W[k]|, W the DFT of the symmetric
    # 45-point Hann window (its leakage above 10 % of Nyquist), so IFAP = a Σ f_k |W[k]|
    M = 45
    W = np.abs(np.fft.rfft(0.5 - 0.5 * np.cos(2 * np.pi * np.arange(M) / (M - 1))))
    f = np.arange(W.size) * fs / M
    ifap_one = np.sum((f * W)[f >= 0.1 * fs / 2])
    # DoF-major: Z then yaw; IAE = |c| T, ISCI = (2c)² T
    expected = [0.3 * T, 0.36 * T, 0.6 * ifap_one, 0.6 * T, 1.44 * T, 1.2 * ifap_one]
    np.testing.assert_allclose(F, expected, rtol=1e-12)
    # fault-free and faulty spans add up to the whole record (eq 4.1 over adjacent spans)
    G = objective_values(t, e, u, s, ["IAE_n", "IAE_f", "IAE"], [0], t_fault=0.7)
    np.testing.assert_allclose(G, [0.1 * 0.7, 0.1 * 1.3, 0.1 * T], rtol=1e-12)


def test_bad_objectives_raise(short):
    assert parse_objective("ITAE_f") == ("ITAE", "_f")
    with pytest.raises(ValueError, match="unknown index 'IXYZ'"):
        GainTuningProblem(short, objectives=["IAE", "IXYZ"])
    with pytest.raises(ValueError, match="need a fault"):
        GainTuningProblem(short, objectives=["IAE_n"])
    with pytest.raises(ValueError, match="tuning: unknown key"):
        GainTuningProblem(short.replace(tuning={"objective": ["IAE"]}))
    faulty = short.replace(faults=(RotorFault(rotor=1, loss=0.1, t=0.4),))
    assert GainTuningProblem(faulty, objectives=["IAE_n", "IAE_f"]).n_obj == 12


def test_unstable_gains_are_infeasible_and_marked(short, tmp_path):
    p = GainTuningProblem(short)
    nominal = gains_to_vector(resolve_gains(short))
    X = np.stack([nominal, p.xu])  # every gain on its Table 5.3 maximum: the flight tips over
    store = RunStore(tmp_path / "e.sqlite")
    p.elementwise_runner = PersistentRunner(store)
    out = p.evaluate(X, return_values_of=["F", "G", "status"], return_as_dictionary=True)
    assert list(out["status"]) == ["completed", "diverged"]
    assert out["G"][0, 0] == 0.0 and out["G"][1, 0] > 1.0
    assert np.all(out["F"][0] < PENALTY) and np.all(out["F"][1] == PENALTY)
    stored = {ev.status for ev in store.evaluations()}
    assert stored == {"completed", "diverged"} and store.count() == 2


def test_problem_pickles_without_its_runner(short, tmp_path):
    p = GainTuningProblem(short)
    p.elementwise_runner = PersistentRunner(RunStore(tmp_path / "e.sqlite"))
    q = pickle.loads(pickle.dumps(p))
    assert not isinstance(q.elementwise_runner, PersistentRunner)
    assert q.obj_labels == p.obj_labels and q.scenario.duration == 0.8


def test_noise_seeds_combine_to_the_mean_or_the_worst_failure():
    from aerialftc.tuning.problem import Evaluation, combine_seeds, failure_violation

    x = np.zeros(2)
    ok = [Evaluation(x, np.array([1.0, 4.0]), 0.0, "completed", "", 0.1),
          Evaluation(x, np.array([3.0, 2.0]), 0.0, "completed", "", 0.1)]  # fmt: skip
    ev = combine_seeds(x, ok, 2, 0.2)
    np.testing.assert_array_equal(ev.F, [2.0, 3.0])
    assert ev.G == 0.0 and ev.status == "completed"
    # a flight ending at 1.5 s of 6 s is worse (G = 1.75) than one ending at 4.5 s (1.25)
    early, late = failure_violation(1.5, 6.0), failure_violation(4.5, 6.0)
    assert (early, late) == (1.75, 1.25)
    bad = [ok[0], Evaluation(x, np.full(2, 9.0), late, "crashed", "c", 0.1),
           Evaluation(x, np.full(2, 9.0), early, "diverged", "d", 0.1)]  # fmt: skip
    ev = combine_seeds(x, bad, 2, 0.3)
    assert (ev.G, ev.status, ev.message) == (1.75, "diverged", "d")
    np.testing.assert_array_equal(ev.F, np.full(2, PENALTY))
