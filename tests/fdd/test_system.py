"""Tests of the FDD model bundles and the NeuralFdd LeafSystem."""

# ruff: noqa: E402 (the package imports follow the torch skip: they need torch)

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

torch = pytest.importorskip(
    "torch", reason="needs PyTorch, the train extra: pip install -e '.[train]'"
)

from aerialftc.diagrams.flight import simulate
from aerialftc.fdd.data import commanded_control, feature_names, log_features
from aerialftc.fdd.inference import NumpyNet, export_weights
from aerialftc.fdd.networks import NetworkSpec, build_network
from aerialftc.fdd.system import (
    FddModel,
    NeuralFdd,
    filter_estimates,
    load_model,
    merge_bank,
)
from aerialftc.scenario import load_scenario
from aerialftc.vehicles import CRAZYFLIE_AM, GRAVITY, LARGE_AM

N_F = len(feature_names(LARGE_AM))


def _net(kind, n_in, hidden, n_out, seed, x_scale=None):
    net = build_network(NetworkSpec(kind, n_in, hidden, n_out),
                        generator=torch.Generator().manual_seed(seed))  # fmt: skip
    rng = np.random.default_rng(seed)
    X = x_scale if x_scale is not None else rng.normal(size=(20, n_in))
    net.fit_normalisation(X, rng.normal(size=(20, n_out)))
    return export_weights(net, vehicle="LARGE_AM")


def _model(structure, kind="feedforward", hidden=(5,), alpha=0.1):
    X = np.random.default_rng(0).normal(size=(20, N_F))
    if structure == "one_net":
        nets = {"fault": _net(kind, N_F, hidden, 4, 1)}
    elif structure == "bank":
        nets = {f"r{i}": _net(kind, N_F, hidden, 1, i, X) for i in range(1, 5)}
    else:
        nets = {"sysid": _net(kind, N_F - 4, hidden, 4, 5), "fault": _net(kind, 8, hidden, 4, 6)}
    return FddModel(structure, nets, "LARGE_AM", feature_names(LARGE_AM), alpha=alpha)


@pytest.mark.parametrize("kind", ["feedforward", "cascade"])
def test_merged_bank_equals_the_four_nets(kind):
    X = np.random.default_rng(1).normal(size=(30, 7))
    nets = [_net(kind, 7, (4, 3), 1, s, X) for s in range(4)]
    merged = merge_bank(nets)
    x = np.random.default_rng(2).normal(size=(6, 7))
    expect = np.hstack([n.forward(x) for n in nets])
    np.testing.assert_allclose(merged.forward(x), expect, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(merged.forward(x[0]), expect[0], rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="input scaling"):
        merge_bank([nets[0], _net(kind, 7, (4, 3), 1, 9)])


@pytest.mark.parametrize("structure", ["two_net", "one_net", "bank"])
def test_bundle_round_trip_and_refusals(tmp_path, structure):
    model = _model(structure)
    path = model.save(tmp_path / "m.npz")
    back = load_model(path, expected_vehicle=LARGE_AM)
    x = np.random.default_rng(3).normal(size=(5, N_F))
    np.testing.assert_array_equal(back.raw_estimate(x), model.raw_estimate(x))
    assert back.raw_estimate(x[0]).shape == (4,)
    raw = path.read_bytes()
    (tmp_path / "cut.npz").write_bytes(raw[: len(raw) - 200])
    with pytest.raises(ValueError, match="corrupt or unreadable"):
        load_model(tmp_path / "cut.npz")
    with pytest.raises(ValueError, match="not found"):
        load_model(tmp_path / "none.npz")
    with pytest.raises(ValueError, match="trained for vehicle 'LARGE_AM', not 'CRAZYFLIE_AM'"):
        load_model(path, expected_vehicle=CRAZYFLIE_AM)
    # a plain weight file is not a model bundle
    model.nets[next(iter(model.nets))].save(tmp_path / "w.npz")
    with pytest.raises(ValueError, match="not an aerialftc-fdd-model"):
        load_model(tmp_path / "w.npz")


def test_scenario_with_a_bad_model_is_refused(tmp_path):
    s = load_scenario("sample-mission")
    with pytest.raises(ValueError, match="not found"):
        NeuralFdd.from_scenario(s.replace(fdd="nn", fdd_model=str(tmp_path / "x.npz")))
    other = _model("one_net")
    other = FddModel("one_net", other.nets, "CRAZYFLIE_AM", other.feature_names)
    other.save(tmp_path / "cf.npz")
    with pytest.raises(ValueError, match="trained for vehicle"):
        NeuralFdd.from_scenario(s.replace(fdd="nn", fdd_model=str(tmp_path / "cf.npz")))


def test_filter_is_the_ema_recurrence():
    raw = np.random.default_rng(4).uniform(0.5, 1.2, (50, 4))
    y, expect = np.ones(4), []
    for r in raw:
        y = 0.1 * r + 0.9 * y
        expect.append(np.clip(y, 1e-3, 1.0))
    np.testing.assert_allclose(filter_estimates(raw, 0.1), expect, rtol=1e-12)


def test_block_holds_previous_control_and_filters():
    """A linear net reading U1: after k updates the EMA is the closed form 1 − (1 − α)^k·(1 − r)."""
    names = feature_names(LARGE_AM)
    W = np.zeros((4, N_F))
    W[:, names.index("U1")] = 0.01  # raw = 0.01·U1_prev + b
    lin = NumpyNet(NetworkSpec("feedforward", N_F, (), 4), (W,), (np.full(4, 0.5),),
                   np.full(N_F, -1.0), np.ones(N_F), np.full(4, -1.0), np.ones(4),
                   vehicle="LARGE_AM")  # fmt: skip
    alpha = 0.2
    fdd = NeuralFdd(FddModel("one_net", {"fault": lin}, "LARGE_AM", names, alpha=alpha),
                    LARGE_AM, period=0.002)  # fmt: skip
    ctx = fdd.CreateDefaultContext()
    fdd.GetInputPort("state").FixValue(ctx, np.zeros(21))
    fdd.GetInputPort("arm_state").FixValue(ctx, np.zeros(4))
    U = np.array([20.0, 0.0, 0.0, 0.0])
    fdd.GetInputPort("control").FixValue(ctx, U)
    sim = Simulator(fdd, ctx)
    sim.AdvanceTo(0.0011)  # one update at t = 0: it used the initial hover U
    r0 = 0.01 * LARGE_AM.mass * GRAVITY + 0.5
    np.testing.assert_allclose(fdd.GetOutputPort("effectiveness_estimate").Eval(ctx),
                               np.clip(1 - alpha * (1 - r0), 1e-3, 1), rtol=1e-12)  # fmt: skip
    xd = ctx.get_discrete_state_vector().CopyToVector()
    np.testing.assert_allclose(xd[4:], commanded_control(U, LARGE_AM), rtol=1e-12)
    sim.AdvanceTo(0.0101)  # updates 2..6 use the held U
    r = 0.01 * commanded_control(U, LARGE_AM, xd[:4].clip(1e-3, 1))[0] + 0.5
    ema = 1 - alpha * (1 - r0)
    for _ in range(5):
        prev = np.clip(ema, 1e-3, 1.0)
        r = 0.01 * commanded_control(U, LARGE_AM, np.full(4, prev))[0] + 0.5
        ema = alpha * r + (1 - alpha) * ema
    np.testing.assert_allclose(ctx.get_discrete_state_vector().CopyToVector()[0], ema, rtol=1e-9)


def test_in_loop_estimates_equal_the_offline_pipeline(tmp_path):
    """A 1-s active flight: the logged estimate is the offline filter of the logged features.

    Row k of the log holds what the block reads at its update k, except the accelerations: the
    discrete plant's sampled acceleration seen in the update is that of the step before the one
    logged, so this net ignores them. The first update's inputs are not the logged row 0 (the
    log is initialised before it), so compare after the EMA has forgotten them, 0.8^200.
    """
    names = feature_names(LARGE_AM)
    W = np.random.default_rng(5).normal(scale=0.02, size=(4, N_F))
    W[:, [names.index(n) for n in ("roll_acc", "pitch_acc", "yaw_acc", "Z_acc")]] = 0.0
    lin = NumpyNet(NetworkSpec("feedforward", N_F, (), 4), (W,), (np.full(4, 0.8),),
                   np.full(N_F, -1.0), np.ones(N_F), np.full(4, -1.0), np.ones(4),
                   vehicle="LARGE_AM")  # fmt: skip
    model = FddModel("one_net", {"fault": lin}, "LARGE_AM", names, alpha=0.2)
    model.save(tmp_path / "m.npz")
    s = load_scenario("sample-mission").replace(
        duration=1.0, fdd="nn", fdd_model=str(tmp_path / "m.npz"), faults=()
    )
    log = simulate(s)
    X, _ = log_features(log, s.vehicle)
    est = filter_estimates(model.raw_estimate(X), model.alpha)
    logged = log.signals["effectiveness_estimate"]
    assert len(logged) == 501
    # the sampled plant outputs (rates, angles) of the update differ from the log by ~1e-4
    np.testing.assert_allclose(logged[201:], est[200:-1], atol=1e-4)
