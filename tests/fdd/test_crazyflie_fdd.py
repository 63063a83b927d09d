"""The neural FDD of the Crazyflie firmware structure (Ch 7.3.4, 7.4.3, Fig 7.3): the shipped
models, a flight with one in the loop, the structure guard, and (slow) the one command that
rebuilds a shipped model."""

import numpy as np
import pytest

from aerialftc.cli import main
from aerialftc.diagrams.flight import simulate
from aerialftc.fdd.data import feature_names, log_features
from aerialftc.fdd.ship import RECIPES
from aerialftc.fdd.system import load_model, model_structure, shipped_model_path
from aerialftc.scenario import load_scenario
from aerialftc.systems.crazyflie import command_to_control
from aerialftc.systems.rotors import RotorFault
from aerialftc.vehicles import vehicle_by_name


@pytest.mark.parametrize("name", ["CRAZYFLIE", "CRAZYFLIE_AM"])
def test_shipped_models_follow_their_recipes(name):
    r = RECIPES[name]
    v = vehicle_by_name(name)
    model = load_model(shipped_model_path(v), expected_vehicle=v)
    assert model_structure(model) == "crazyflie"
    assert model.feature_names == feature_names(v)  # 14 + 2 per arm joint (7.4.3: the arm)
    assert model.structure == r.structure == "bank"  # four nets, one per rotor (Fig 3.5)
    for net in model.nets.values():
        assert net.spec.kind == "feedforward" and net.spec.hidden == r.hidden
    info = model.info
    assert info["command"] == f"aerialftc fdd ship {name}" and info["algorithm"] == r.algorithm
    assert info["flights"] == r.flights and info["n_flights"] == r.flights
    assert set(info["statuses"]) == {"completed"}


@pytest.fixture(scope="module")
def nn_flight():
    """cf-hover-fault with the shipped neural FDD: 20 % PWM loss on R2 at 1.5 s (7.3.5)."""
    s = load_scenario("cf-hover-fault").replace(
        duration=6.0, fdd="nn", controller="AISMC_p", gains_preset="table7.2/AISMC_p",
        faults=(RotorFault(rotor=2, loss=0.2, t=1.5),),
    )  # fmt: skip
    return s, simulate(s)


def test_neural_fdd_finds_the_pwm_fault_in_the_loop(nn_flight):
    s, log = nn_flight
    assert log.status == "completed"
    f_hat, t = log.signals["effectiveness_estimate"], log.t
    healthy = t < 1.5
    assert f_hat[healthy].min() > 0.95  # no false alarm while healthy
    # R2 at 80 % of its PWM, once the estimate has settled: the EMA's time constant is 0.1 s,
    # but the net's own transient undershoots for about 1.5 s after the onset (the shipped
    # model: 0.725 at 3.0 s, 0.80 on average from 3 s to 8 s), so the mean is taken from 4 s
    late = t > 4.0
    assert f_hat[late, 1].mean() == pytest.approx(0.8, abs=0.06)
    assert f_hat[late][:, [0, 2, 3]].min() > 0.95
    # the power distribution divides each PWM by the estimate (active FTC, Fig 7.3)
    from aerialftc.systems.crazyflie import power_distribution

    np.testing.assert_allclose(log.signals["pwm"],
                               power_distribution(log.signals["command"], f_hat)[0])  # fmt: skip


def test_the_fdd_sees_the_u_of_the_commands_through_7_1_and_2_86(nn_flight):
    """The control features are the U the divided PWM commands (7.1 ÷ f̂ → 2.86 → 2.47),
    one step late: in a healthy hover that is the hover thrust, zero moments."""
    s, log = nn_flight
    X, _ = log_features(log, s.vehicle)
    U = command_to_control(log.signals["command"], s.vehicle,
                           log.signals["effectiveness_estimate"])  # fmt: skip
    np.testing.assert_allclose(X[1:, 10:14], U[:-1], rtol=1e-12)
    mg = s.vehicle.mass * 9.81
    # climbing at 1 s along the min-snap rise, U1 within 10 % of m g
    assert X[log.t < 1.4, 10] == pytest.approx(mg, rel=0.1)


def test_a_crazyflie_model_does_not_fly_the_six_dof_structure(tmp_path, capsys):
    s = load_scenario("pitch-step").replace(fdd="nn")
    assert s.structure == "six_dof" and s.vehicle.name == "CRAZYFLIE"
    with pytest.raises(ValueError, match="trained in the crazyflie structure, not six_dof"):
        simulate(s)
    rc = main(["fly", "pitch-step", "--fdd", "nn", "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "crazyflie structure" in err and err.count("\n") == 1


@pytest.mark.parametrize(
    "argv, words",
    [(["LARGE_AM"], "invalid choice"), (["CRAZYFLIE", "--out", "{tmp}"], "is a directory")],
)
def test_fdd_ship_bad_arguments_exit_2(argv, words, tmp_path, capsys):
    try:
        rc = main(["fdd", "ship", *(a.format(tmp=tmp_path) for a in argv)])
    except SystemExit as stop:  # argparse's own errors
        rc = stop.code
    err = capsys.readouterr().err
    assert rc == 2 and words in err and err.count("\n") == 1, err


@pytest.mark.slow
@pytest.mark.parametrize("name", ["CRAZYFLIE", "CRAZYFLIE_AM"])
def test_fdd_ship_rebuilds_the_shipped_model(name, tmp_path):
    """`aerialftc fdd ship NAME` (about 2-4 minutes on 2 cores each) gives the shipped model
    back: the flights and the training are seeded (the flights reproduce to about 1e-12, the
    floating-point order of the sums; Bayesian regularisation keeps the weights within 1e-9)."""
    pytest.importorskip("torch", reason="training needs the train extra")
    from aerialftc.fdd.data import FddDataset

    out, data = tmp_path / "model.npz", tmp_path / "data.npz"
    assert main(["fdd", "ship", name, "--out", str(out), "--data-out", str(data)]) == 0
    v = vehicle_by_name(name)
    new, old = load_model(out, v), load_model(shipped_model_path(v), v)
    for role in old.nets:
        for a, b in zip(new.nets[role].weights, old.nets[role].weights, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-8)
    X = FddDataset.load(data).X
    np.testing.assert_allclose(new.raw_estimate(X), old.raw_estimate(X), atol=1e-7)
