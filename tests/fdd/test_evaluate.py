"""Tests of the FDD scores (closed forms on synthetic flights) and of training the structures."""

# ruff: noqa: E402 (the package imports follow the torch skip: they need torch)

import numpy as np
import pytest

pytest.importorskip("torch", reason="needs PyTorch, the train extra: pip install -e '.[train]'")

from aerialftc.fdd.data import ACCEL_COLUMNS, FddDataset, feature_names
from aerialftc.fdd.evaluate import TrainConfig, evaluate_model, longest_run, train_model
from aerialftc.fdd.inference import NumpyNet
from aerialftc.fdd.networks import NetworkSpec
from aerialftc.fdd.system import FddModel
from aerialftc.vehicles import LARGE_AM

NAMES = feature_names(LARGE_AM)
N_F = len(NAMES)
DT = 0.02


def _dataset(flights, seed=0):
    """Synthetic flights: (rotor, loss, t_f); feature column 14 + r carries rotor r's f_e, and
    the acceleration columns carry f_e − 1 (0 when healthy: what Fig 3.3's residuals see)."""
    X, Y, fl, t = [], [], [], []
    rng = np.random.default_rng(seed)
    for i, (rotor, loss, t_f) in enumerate(flights):
        tt = np.arange(0.0, 3.0, DT)
        y = np.ones((len(tt), 4))
        if rotor:
            y[tt >= t_f, rotor - 1] = 1.0 - loss
        x = rng.normal(size=(len(tt), N_F))
        x[:, 14:18] = y
        x[:, list(ACCEL_COLUMNS)] = y - 1.0  # the accelerations a fault leaves unexplained
        X.append(x), Y.append(y), fl.append(np.full(len(tt), i)), t.append(tt)
    n = len(flights)
    return FddDataset(
        X=np.concatenate(X), Y=np.concatenate(Y), flight=np.concatenate(fl), t=np.concatenate(t),
        feature_names=NAMES, vehicle="LARGE_AM", scenarios=("",) * n,
        seeds=tuple(range(seed * 100, seed * 100 + n)),
        fault_rotor=np.array([f[0] for f in flights]),
        fault_loss=np.array([f[1] for f in flights], float),
        fault_t=np.array([f[2] if f[0] else np.inf for f in flights], float),
        status=("completed",) * n,
    )  # fmt: skip


def _copy_model(offset=0.0, alpha=0.1):
    """A linear one_net passing feature columns 14..17 (the truth) through, plus ``offset``."""
    W = np.zeros((4, N_F))
    W[:, 14:18] = np.eye(4)
    net = NumpyNet(NetworkSpec("feedforward", N_F, (), 4), (W,), (np.full(4, offset),),
                   np.full(N_F, -1.0), np.ones(N_F), np.full(4, -1.0), np.ones(4),
                   vehicle="LARGE_AM")  # fmt: skip
    return FddModel("one_net", {"fault": net}, "LARGE_AM", NAMES, alpha=alpha, period=DT)


def test_longest_run():
    t = np.arange(10) * 0.1
    assert longest_run([0, 1, 1, 1, 0, 1, 1, 1, 1, 1], t) == pytest.approx(0.4)
    assert longest_run([0] * 10, t) == 0.0


def test_delay_is_the_ema_closed_form():
    """Step of size L through the EMA: within 0.02 after the first k with L(1-α)^(k+1) <= 0.02."""
    loss, alpha, t_f = 0.3, 0.1, 1.0
    scores = evaluate_model(_copy_model(alpha=alpha), _dataset([(2, loss, t_f), (0, 0, 0)]))
    k = int(np.ceil(np.log(0.02 / loss) / np.log(1 - alpha))) - 1
    assert scores["delay_s"] == pytest.approx(k * DT, abs=1e-9)
    assert scores["false_alarm_rate"] == 0.0 and scores["undetected"] == 0
    assert 0 < scores["rmse"] < loss


def test_false_alarms_and_undetected_faults():
    low = evaluate_model(_copy_model(offset=-0.1), _dataset([(0, 0, 0), (0, 0, 0)]))
    assert low["false_alarm_rate"] == 1.0  # every rotor sits at 0.9 < 0.95 for 3 s
    high = evaluate_model(_copy_model(offset=0.1), _dataset([(1, 0.3, 1.0), (0, 0, 0)]))
    assert high["false_alarm_rate"] == 0.0  # 1.1 is clipped to 1
    assert high["undetected"] == 1  # settles at 0.8 against a truth of 0.7
    assert high["delay_s"] == pytest.approx(2.0 - DT, abs=1e-9)  # censored at the flight end


@pytest.mark.parametrize("structure", ["two_net", "one_net", "bank"])
def test_training_the_structures_learns_the_pass_through(structure):
    data = _dataset([(1, 0.2, 1.0), (3, 0.4, 1.5), (0, 0, 0), (4, 0.1, 0.5)])
    cfg = TrainConfig(hidden=(3,), sysid_hidden=(3,), epochs=15, num_threads=1)
    model = train_model(data, structure, "feedforward", "lm", cfg)
    assert model.structure == structure and model.vehicle == "LARGE_AM"
    raw = model.raw_estimate(data.X)
    assert raw.shape == (len(data.X), 4)
    # one_net and bank see the truth columns; two_net sees only the residuals (acceleration −
    # the healthy model's estimate, here f_e − 1) and U: each learns f̂_e within 0.02 RMS
    assert np.sqrt(np.mean((raw - data.Y) ** 2)) < 0.02
    with pytest.raises(ValueError, match="structure"):
        train_model(data, "three_net", "feedforward", "lm", cfg)


def test_cli_refuses_bad_arguments(tmp_path):
    import argparse

    from aerialftc.errors import UsageError
    from aerialftc.fdd.cli import add_fdd_parser, cmd_fdd

    p = argparse.ArgumentParser()
    add_fdd_parser(p.add_subparsers(dest="command"))
    out = str(tmp_path / "m.npz")
    args = p.parse_args(["fdd", "train", "--data", str(tmp_path / "none.npz"), "--out", out])
    with pytest.raises(UsageError, match="not found"):
        cmd_fdd(args)
    args = p.parse_args(["fdd", "train", "--data", "x.npz", "--out", out, "--hidden", "0"])
    with pytest.raises(UsageError, match="--hidden"):
        cmd_fdd(args)
