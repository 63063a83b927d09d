"""The neural FDD's total-loss detector (issue 28; :mod:`aerialftc.fdd.total_loss`) with the
shipped LARGE_AM model: a total loss is latched within the stated latency, a fault-free
flight and partial losses up to the yaw-held limit do not fire and keep the estimator's
estimates bit for bit, and both engines give the same estimates (1e-12, as the neural FDD's
other engine tests).

The latency bound asserted, 0.15 s, is the issue's aim; the held-out evaluation
(``aerialftc fdd evaluate-detector LARGE_AM``) measured a median of 11 ms and a worst of 19 ms
for total losses, 12 ms and 714 ms for severe partial ones (34-95 %).
"""

from __future__ import annotations

import tomllib
from dataclasses import replace

import numpy as np
import pytest

from aerialftc import engine
from aerialftc.fdd.inference import EFFECTIVENESS_FLOOR
from aerialftc.fdd.system import load_model, shipped_model_path
from aerialftc.fdd.total_loss import TotalLossDetector, latch_times
from aerialftc.scenario import load_scenario, scenario_from_mapping
from aerialftc.scenarios import __file__ as _scenarios_init
from aerialftc.systems.rotors import RotorFault
from aerialftc.vehicles import LARGE_AM

LATENCY = 0.15  # s: the stated bound (issue 28's aim); measured worst 19 ms held out


def _hover(faults, **kw):
    """am-hover-fault (LARGE_AM, AISMC_ph, 2 m) with the shipped neural FDD and ``faults``."""
    return load_scenario("am-hover-fault").replace(fdd="nn", faults=tuple(faults), **kw)


@pytest.fixture(scope="module")
def estimator_only(tmp_path_factory):
    """The shipped LARGE_AM model without its detector (today's estimator alone)."""
    model = load_model(shipped_model_path(LARGE_AM))
    path = tmp_path_factory.mktemp("fdd") / "estimator.npz"
    return replace(model, detector=None).save(path)


def test_the_shipped_model_has_a_detector():
    det = load_model(shipped_model_path(LARGE_AM)).detector
    assert isinstance(det, TotalLossDetector)
    assert det.net.spec.n_in == 18 and det.net.spec.n_out == 4 and det.confirm >= 1


@pytest.mark.parametrize("rotor", [1, 2, 3, 4])
def test_a_total_loss_is_latched_within_the_latency(rotor):
    onset = 9.0
    log = engine.fly(_hover([RotorFault(rotor=rotor, kind="total", t=onset)]))
    est = log.signals["effectiveness_estimate"]
    lt = latch_times(est, log.t)
    assert np.isfinite(lt[rotor - 1]), f"rotor {rotor} not latched"
    assert onset < lt[rotor - 1] <= onset + LATENCY
    assert np.isnan(np.delete(lt, rotor - 1)).all()  # only the lost rotor
    after = log.t >= lt[rotor - 1]
    # latched: the floor (the perfect FDD's total-loss estimate) to the end of the flight, and
    # the other rotors held at their estimates of the latch
    assert np.all(est[after, rotor - 1] == EFFECTIVENESS_FLOOR)
    assert np.all(np.ptp(est[after], axis=0) == 0.0)


@pytest.mark.parametrize("rotor,loss", [(1, 0.4), (2, 0.35), (4, 0.4)])
def test_a_severe_partial_loss_is_latched_as_a_loss(rotor, loss):
    """Past the yaw-held limit (31.6 / 30.3 %) the estimator's estimate saturates (it was
    trained up to the limit), so the detector, trained on severe losses from 34 % too, reports
    the rotor lost within the same latency and the vehicle then flies as after a total loss."""
    onset = 9.0
    log = engine.fly(_hover([RotorFault(rotor=rotor, loss=loss, t=onset)], duration=9.5))
    lt = latch_times(log.signals["effectiveness_estimate"], log.t)
    assert onset < lt[rotor - 1] <= onset + LATENCY, lt
    assert np.isnan(np.delete(lt, rotor - 1)).all()


def test_severe_draws_leave_a_recipe_without_them_as_it_was():
    """``_kind``/``_fault`` with no severe losses (the Crazyflies' recipes) make the draws
    they made before severe losses existed (the same generator state after, no pair); with
    them, half the total losses become severe ones in [lo, hi) and some hit a diagonal pair."""
    from aerialftc.fdd.detector import _fault, _kind

    for seed in range(50):
        a, b = np.random.default_rng(seed), np.random.default_rng(seed)
        kind = _kind(a)
        rotor, partner, loss, onset, faults = _fault(a, kind, (1.0, 3.0), 0.3)
        u = b.random()  # the draws of before: kind, rotor, onset, then a partial's loss
        assert kind == ("total" if u < 0.55 else "partial" if u < 0.85 else "none")
        r, t = int(b.integers(1, 5)), float(b.uniform(1.0, 3.0))  # drawn for every kind
        if kind != "none":
            assert rotor == r and onset == t
        if kind == "partial":
            assert loss == float(b.uniform(0.0, 0.3))
        assert partner == 0 and a.random() == b.random()
    kinds, pairs = [], 0
    for seed in range(400):
        rng = np.random.default_rng(seed)
        kind = _kind(rng, (0.34, 0.95))
        rotor, partner, loss, onset, faults = _fault(rng, kind, (1.0, 3.0), 0.3, (0.34, 0.95))
        kinds.append(kind)
        if kind == "severe":
            assert 0.34 <= loss < 0.95
        if partner:
            pairs += 1
            assert {rotor, partner} in ({1, 3}, {2, 4}) and len(faults) == 2
    n_sev, n_tot = kinds.count("severe"), kinds.count("total")
    assert abs(n_sev - n_tot) < 0.25 * (n_sev + n_tot) and 0.1 < pairs / (n_sev + n_tot) < 0.4


@pytest.mark.parametrize("faults", [(), (RotorFault(rotor=2, loss=0.2, t=9.0),),
                                    (RotorFault(rotor=4, loss=0.3, t=9.0),)],
                         ids=["fault-free", "20%-rotor2", "30%-rotor4"])  # fmt: skip
def test_no_total_loss_does_not_fire_and_keeps_the_estimates(faults, estimator_only):
    with_det = engine.fly(_hover(faults))
    alone = engine.fly(_hover(faults, fdd_model=str(estimator_only)))
    assert with_det.status == alone.status == "completed"
    est = with_det.signals["effectiveness_estimate"]
    assert np.isnan(latch_times(est, with_det.t)).all()
    for name, got in with_det.signals.items():  # bit for bit: the detector changes nothing
        np.testing.assert_array_equal(got, alone.signals[name], err_msg=name)
    if faults:  # the estimator does see the partial loss (it is not the detector's)
        r = faults[0].rotor - 1
        assert abs(est[-1, r] - (1.0 - faults[0].loss)) < 0.1


def test_replay_is_the_in_loop_rule():
    """The detector replayed offline (the same kernel, update after update) on the features of
    the flown log latches the same rotor within a few updates of the flight's latch (the log's
    features are those of the loop up to the acceleration's one-step offset)."""
    from aerialftc.fdd.data import log_features

    det = load_model(shipped_model_path(LARGE_AM)).detector
    s = _hover([RotorFault(rotor=3, kind="total", t=9.0)])
    log = engine.fly(s)
    x, _ = log_features(log, s.vehicle)
    k, rotor = det.replay(x)
    assert rotor == 2
    assert abs(log.t[k] - latch_times(log.signals["effectiveness_estimate"], log.t)[2]) <= 0.006


def test_model_bundle_round_trip_and_checks(tmp_path):
    model = load_model(shipped_model_path(LARGE_AM))
    back = load_model(model.save(tmp_path / "m.npz"), expected_vehicle=LARGE_AM)
    d0, d1 = model.detector, back.detector
    assert (d1.threshold, d1.confirm) == (d0.threshold, d0.confirm)
    for a, b in zip(d0.net.weights + d0.net.biases, d1.net.weights + d1.net.biases, strict=True):
        np.testing.assert_array_equal(a, b)
    other = load_model(shipped_model_path("CRAZYFLIE"))  # 14 features, not LARGE_AM's 18
    with pytest.raises(ValueError, match="detector must take the 14 features"):
        replace(other, detector=d0)
    with pytest.raises(ValueError, match="confirm must be a positive integer"):
        TotalLossDetector(d0.net, 1.0, 0)
    with pytest.raises(ValueError, match="threshold must be finite"):
        TotalLossDetector(d0.net, float("nan"), 3)


def _sample_mission_total():
    """sample-mission cut to 3 s (an arm cycle from 0.5 s), rotor 3 lost whole at 1 s, the
    shipped neural FDD (as tests/engine/test_neural_fdd.py's flight, with a total loss)."""
    with open(_scenarios_init.replace("__init__.py", "sample-mission.toml"), "rb") as f:
        data = tomllib.load(f)
    data["duration"] = 3.0
    data["mission"]["arm_cycles"] = [[0.5, 2.0]]
    data["mission"]["waypoints"] = [[0.0, 0.0, 0.0, 0.0, 0.0], [3.0, 0.2, 0.0, 1.0, 0.0]]
    data["faults"] = [{"rotor": 3, "kind": "total", "t": 1.0}]
    data["fdd"] = {"mode": "nn"}
    return scenario_from_mapping(data)


def test_both_engines_latch_alike():
    from aerialftc.diagrams.flight import simulate

    s = _sample_mission_total()
    lf, ld = engine.fly(s), simulate(s)
    assert lf.status == ld.status
    n = min(len(lf.t), len(ld.t))
    est_f = lf.signals["effectiveness_estimate"][:n]
    est_d = ld.signals["effectiveness_estimate"][:n]
    np.testing.assert_allclose(est_f, est_d, rtol=0, atol=1e-12)
    lt = latch_times(est_d, ld.t[:n])
    assert 1.0 < lt[2] <= 1.0 + LATENCY and np.isnan(lt[[0, 1, 3]]).all()


@pytest.mark.parametrize("argv, words", [
    (["--flights", "-1"], "--flights must be >= 0"),
    (["--seed", "-2"], "--seed must be >= 0"),
    (["--model", "{tmp}/missing.npz"], "FDD model file not found"),
    (["--model", "{estimator}"], "has no total-loss detector"),
])  # fmt: skip
def test_evaluate_detector_bad_arguments_exit_2(argv, words, tmp_path, estimator_only, capsys):
    from aerialftc.cli import main

    args = [a.format(tmp=tmp_path, estimator=estimator_only) for a in argv]
    rc = main(["fdd", "evaluate-detector", "LARGE_AM", "--out", str(tmp_path / "ev"), *args])
    err = capsys.readouterr().err
    assert rc == 2 and words in err and err.count("\n") == 1, err
    assert not (tmp_path / "ev").exists()
