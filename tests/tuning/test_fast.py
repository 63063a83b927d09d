"""The fast engine (aerialftc.engine) and its tuning problem (aerialftc.tuning.fast) against the
Drake diagram it replaces.

Both engines call the same functions with the same event order and the same semi-implicit step
of the discrete plant, so they differ only by floating-point rounding: signals to 1e-9 and
objectives to 1e-6 relative over the 2 s flights here (measured: ~1e-13 over the full 6 s).
"""

from __future__ import annotations

import sqlite3

import numpy as np
import pytest

from aerialftc.diagrams.flight import simulate
from aerialftc.engine import check_supported, simulate_population
from aerialftc.frames import POSE
from aerialftc.scenario import load_scenario
from aerialftc.tuning.fast import FastGainTuningProblem
from aerialftc.tuning.problem import PENALTY, GainTuningProblem
from aerialftc.tuning.runner import tune

DURATION = 2.0  # s: take-off of quad-tuning (the engines agree to rounding over any length)


@pytest.fixture(scope="module")
def problems():
    scenario = load_scenario("quad-tuning").replace(duration=DURATION)
    return FastGainTuningProblem(scenario), GainTuningProblem(scenario)


def _unstable(problem):
    """Attitude c1 at its upper bound: diverges (tilt > 80°) at 1.484 s against the rotor lag."""
    x = problem.nominal.copy()
    for dof in ("roll", "pitch"):
        i = problem.var_labels.index(f"c1_{dof}")
        x[i] = problem.xu[i]
    return x


def _perturbed(problem):
    rng = np.random.default_rng(1)
    return np.clip(
        problem.nominal * 1.3 ** rng.uniform(-1, 1, problem.n_var), problem.xl, problem.xu
    )


def test_same_problem_as_the_drake_engine(problems):
    fast, drake = problems
    assert (
        (fast.n_var, fast.n_obj, fast.n_ieq_constr) == (drake.n_var, drake.n_obj, 1) == (30, 18, 1)
    )
    np.testing.assert_array_equal(fast.xl, drake.xl)
    np.testing.assert_array_equal(fast.xu, drake.xu)
    assert fast.obj_labels == drake.obj_labels and not fast.elementwise


def test_signals_and_objectives_match_drake(problems):
    fast, drake = problems
    X = np.array([fast.nominal, _perturbed(fast)])
    res = simulate_population(fast.scenario_for(fast.nominal), X)
    evs = fast.evaluate_population(X)
    for i, x in enumerate(X):
        log = simulate(drake.scenario_for(x))
        assert log.status == res.status[i] == "completed"
        np.testing.assert_array_equal(res.t, log.t)
        np.testing.assert_allclose(res.pose[i], log.signals["state"][:, POSE], rtol=0, atol=1e-9)
        for name in ("sliding_surface", "control_actual", "attitude_reference"):
            np.testing.assert_allclose(
                getattr(res, name)[i], log.signals[name], rtol=0, atol=1e-9, err_msg=name
            )
        ref = drake.evaluate_gains(x)
        assert evs[i].G == ref.G == 0.0 and evs[i].status == "completed"
        np.testing.assert_allclose(evs[i].F, ref.F, rtol=1e-6)


def test_unstable_particle_is_frozen_without_touching_the_others(problems):
    fast, drake = problems
    bad = _unstable(fast)
    evs = fast.evaluate_population(np.array([fast.nominal, bad, fast.nominal]))
    alone = fast.evaluate_gains(fast.nominal)
    ref = drake.evaluate_gains(bad)  # the Drake monitor stops the same flight at the same step
    assert evs[1].status == ref.status == "diverged" and evs[1].message == ref.message
    assert evs[1].G == pytest.approx(ref.G, abs=1e-12) and evs[1].G == pytest.approx(
        1.0 + (1.0 - 1.484 / DURATION), abs=1e-9
    )
    np.testing.assert_array_equal(evs[1].F, np.full(18, PENALTY))
    for i in (0, 2):
        assert evs[i].status == "completed" and evs[i].G == 0.0
        np.testing.assert_allclose(evs[i].F, alone.F, rtol=1e-9)


def test_identical_particles_fly_identically(problems):
    fast, _ = problems
    x = _perturbed(fast)
    res = simulate_population(fast.scenario_for(x), np.tile(x, (3, 1)))
    for name in ("pose", "sliding_surface", "control", "control_actual"):
        a = getattr(res, name)
        np.testing.assert_array_equal(a[1], a[0])
        np.testing.assert_array_equal(a[2], a[0])


def test_unsupported_scenarios_are_refused():
    s = load_scenario("quad-tuning")
    with pytest.raises(ValueError, match="^controller"):
        check_supported(s.replace(controller="Mellinger", gains={}, gains_preset=""))
    with pytest.raises(ValueError, match="gains_batch"):
        simulate_population(s, np.zeros(30))


def test_tune_with_the_fast_engine_stores_every_row_and_resumes(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text(load_scenario("quad-tuning").replace(duration=0.5).to_toml())
    out = tmp_path / "run"
    run = tune(str(path), pop=4, gens=2, seed=3, out_dir=out)
    with sqlite3.connect(out / "evaluations.sqlite") as con:
        stored = con.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0]
    assert run.n_eval == 8 and run.n_flown == stored >= 4 and run.F.shape[1] == 18
    again = tune(None, out_dir=out, resume=True)  # finished: nothing is flown again
    assert again.n_flown == 0
    np.testing.assert_array_equal(again.F, run.F)


def test_fly_with_the_fast_engine_logs_what_the_diagram_logs(tmp_path, capsys):
    from aerialftc import engine
    from aerialftc.cli import main

    s = load_scenario("quad-tuning").replace(duration=DURATION)
    lf, ld = engine.fly(s), simulate(s)
    assert lf.status == ld.status == "completed" and lf.sim_time_s == ld.sim_time_s
    np.testing.assert_array_equal(lf.t, ld.t)
    # pose, rates and body rates to rounding; the accelerations are not compared: the discrete
    # MultibodyPlant reports the last step's (v_n - v_{n-1})/h (zero at t = 0), the engine the
    # model's derivative at t_n (one plant step apart, as documented in engine.fly)
    for cols in (slice(0, 12), slice(18, 21)):
        np.testing.assert_allclose(
            lf.signals["state"][:, cols], ld.signals["state"][:, cols], rtol=0, atol=1e-9
        )
    for name in ("rotor_speed", "rotor_command"):  # RPM
        np.testing.assert_allclose(lf.signals[name], ld.signals[name], rtol=1e-12)
    for name in ("saturated", "effectiveness", "reference"):
        np.testing.assert_array_equal(lf.signals[name], ld.signals[name])
    # the command line: a baseline controller is refused with one line and exit status 2
    argv = ["fly", "sample-mission", "--engine", "fast", "--controller", "PID", "--out",
            str(tmp_path)]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "controller" in err


def test_sensor_noise_and_noise_seeds_match_drake():
    from aerialftc.systems.disturbances import NoiseBounds

    base = load_scenario("quad-tuning").replace(duration=1.0)
    noise = NoiseBounds(position=2e-3, angle=5e-3, velocity=1e-2, rate=2e-2)
    s = base.replace(noise=noise, tuning={**base.tuning, "seeds": 2})
    fast, drake = FastGainTuningProblem(s), GainTuningProblem(s)
    assert fast.seeds == drake.seeds == (0, 1)
    x = fast.nominal
    ev_f, ev_d = fast.evaluate_gains(x), drake.evaluate_gains(x)
    assert ev_f.status == ev_d.status == "completed" and ev_f.G == ev_d.G == 0.0
    np.testing.assert_allclose(ev_f.F, ev_d.F, rtol=1e-6)  # the mean over the two seeds
    # the seeds really differ, and each flight equals Drake's with that seed
    res = simulate_population(fast.scenario_for(x), np.tile(x, (2, 1)), seeds=np.array([0, 1]))
    assert np.abs(res.pose[0] - res.pose[1]).max() > 1e-5
    for k in (0, 1):
        log = simulate(drake.scenario_for(x).replace(seed=k))
        np.testing.assert_allclose(res.pose[k], log.signals["state"][:, POSE], rtol=0, atol=1e-9)
    with pytest.raises(ValueError, match="seeds > 1 needs randomness"):
        FastGainTuningProblem(base.replace(tuning={**base.tuning, "seeds": 2}))


@pytest.mark.parametrize("name, duration", [("quad-tuning", DURATION), ("am-tuning", 15.5)])
def test_batch_objectives_are_each_flights_own(name, duration):
    """The batch path (samples × particles, no per-particle log) computes what the Drake path's
    functions give on each particle's FlightLog (log_objectives), to rounding: the same
    elementwise values, the index sums over a wider matrix may round the last bit otherwise
    (measured: ≤ 7e-16 relative); a diverged particle gets NaN."""
    from aerialftc.tuning.fast import batch_objectives
    from aerialftc.tuning.problem import log_objectives

    scenario = load_scenario(name).replace(duration=duration)
    p = FastGainTuningProblem(scenario)
    X = np.array([p.nominal, _perturbed(p), _unstable(p) if name == "quad-tuning" else
                  np.clip(p.nominal * 1.2, p.xl, p.xu)])  # fmt: skip
    res = simulate_population(scenario, p.full_vector(X))
    t_fault = min((f.t for f in scenario.faults), default=None)
    dof_idx = list(range(6))
    F = batch_objectives(res, p.objectives, dof_idx, t_fault, scenario.vehicle.mass)
    assert F.shape == (3, 6 * len(p.objectives))
    for i in range(3):
        if res.status[i] != "completed":
            assert np.all(np.isnan(F[i]))
            continue
        one = log_objectives(res.flight_log(i), scenario, p.objectives)
        np.testing.assert_allclose(F[i], one, rtol=1e-13, atol=0)
    assert (res.status == "completed").sum() >= 2
    if name == "quad-tuning":
        assert res.status[2] == "diverged"
