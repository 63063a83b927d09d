"""Tests of the FDD networks (Figs 3.6-3.7) and their numpy inference path."""

# ruff: noqa: E402 (the package imports follow the torch skip: they need torch)

import numpy as np
import pytest

torch = pytest.importorskip(
    "torch", reason="needs PyTorch, the train extra: pip install -e '.[train]'"
)

from aerialftc.fdd.inference import (
    NumpyNet,
    clip_effectiveness,
    ema_filter,
    export_weights,
)
from aerialftc.fdd.networks import NetworkSpec, build_network, minmax_scaling
from aerialftc.vehicles import CRAZYFLIE, CRAZYFLIE_AM


def _random_net(spec, seed=0):
    """A net with random weights and a non-trivial min-max scaling."""
    gen = torch.Generator().manual_seed(seed)
    net = build_network(spec, generator=gen)
    rng = np.random.default_rng(seed)
    X = rng.normal(3.0, 5.0, (50, spec.n_in))
    Y = rng.normal(-2.0, 0.1, (50, spec.n_out))
    net.fit_normalisation(X, Y)
    return net, X


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(kind="recurrent", n_in=3, hidden=(4,), n_out=2), "kind"),
        (dict(kind="cascade", n_in=0, hidden=(4,), n_out=2), "n_in"),
        (dict(kind="cascade", n_in=3, hidden=(4,), n_out=True), "n_out"),
        (dict(kind="feedforward", n_in=3, hidden=(4, 0), n_out=2), "hidden"),
        (dict(kind="feedforward", n_in=3, hidden=5, n_out=2), "hidden"),
    ],
)
def test_spec_rejects_bad_fields(kwargs, field):
    with pytest.raises(ValueError, match=field):
        NetworkSpec(**kwargs)


def test_spec_round_trips_through_dict_and_counts_parameters():
    spec = NetworkSpec("cascade", n_in=3, hidden=[4, 4], n_out=2)
    assert spec.hidden == (4, 4)
    assert NetworkSpec.from_dict(spec.to_dict()) == spec
    # Fig 3.7: layer 1 sees x (3); layer 2 sees x and h1 (3+4); output sees x, h1, h2 (3+4+4)
    assert spec.layer_input_sizes == (3, 7, 11)
    assert spec.n_params == 4 * 4 + 4 * 8 + 2 * 12
    ff = NetworkSpec("feedforward", n_in=3, hidden=(4, 4), n_out=2)
    assert ff.layer_input_sizes == (3, 4, 4)
    assert ff.n_params == 4 * 4 + 4 * 5 + 2 * 5


def test_cascade_layer_shapes_and_hand_computed_forward():
    spec = NetworkSpec("cascade", n_in=3, hidden=(4, 4), n_out=2)
    net = build_network(spec, generator=torch.Generator().manual_seed(3))
    shapes = [tuple(layer.weight.shape) for layer in net.core.layers]
    assert shapes == [(4, 3), (4, 7), (2, 11)]
    W1, W2, W3 = (layer.weight.detach().numpy() for layer in net.core.layers)
    b1, b2, b3 = (layer.bias.detach().numpy() for layer in net.core.layers)
    x = np.array([0.3, -0.7, 0.5])  # identity scaling before fit_normalisation
    h1 = np.tanh(W1 @ x + b1)
    h2 = np.tanh(W2[:, :3] @ x + W2[:, 3:] @ h1 + b2)
    y = W3[:, :3] @ x + W3[:, 3:7] @ h1 + W3[:, 7:] @ h2 + b3
    with torch.no_grad():
        out = net(torch.as_tensor(x)).numpy()
    np.testing.assert_allclose(out, y, rtol=0, atol=1e-14)


def test_feedforward_hand_computed_forward_with_scaling():
    spec = NetworkSpec("feedforward", n_in=2, hidden=(3,), n_out=1)
    net = build_network(spec, generator=torch.Generator().manual_seed(1))
    X = np.array([[0.0, 10.0], [2.0, 30.0]])
    Y = np.array([[5.0], [7.0]])
    net.fit_normalisation(X, Y)
    W1, W2 = (layer.weight.detach().numpy() for layer in net.core.layers)
    b1, b2 = (layer.bias.detach().numpy() for layer in net.core.layers)
    x = np.array([1.5, 15.0])
    xn = np.array([1.5 / 2.0 * 2 - 1, 5.0 / 20.0 * 2 - 1])  # mapminmax to [-1, 1]
    yn = W2 @ np.tanh(W1 @ xn + b1) + b2
    y = (yn + 1) / 2 * 2.0 + 5.0
    with torch.no_grad():
        np.testing.assert_allclose(net(torch.as_tensor(x)).numpy(), y, atol=1e-14)


def test_minmax_maps_range_to_unit_interval_and_constant_column_as_matlab():
    data = np.array([[1.0, 4.0, -3.0], [3.0, 4.0, 5.0], [2.0, 4.0, 1.0]])
    offset, gain = minmax_scaling(data)
    xn = (data - offset) * gain - 1
    np.testing.assert_allclose(xn[:, 0], [-1, 1, 0], atol=1e-15)
    np.testing.assert_allclose(xn[:, 2], [-1, 1, 0], atol=1e-15)
    np.testing.assert_allclose(xn[:, 1], -1.0)  # zero range: gain 1, maps to ymin
    with pytest.raises(ValueError, match="finite"):
        minmax_scaling(np.array([[np.nan, 1.0]]))


def test_build_is_reproducible_for_a_seeded_generator():
    spec = NetworkSpec("cascade", 4, (5, 3), 2)
    a = build_network(spec, generator=torch.Generator().manual_seed(11))
    b = build_network(spec, generator=torch.Generator().manual_seed(11))
    c = build_network(spec, generator=torch.Generator().manual_seed(12))
    for pa, pb, pc in zip(a.parameters(), b.parameters(), c.parameters(), strict=True):
        assert torch.equal(pa, pb)
        assert not torch.equal(pa, pc)


@pytest.mark.parametrize(
    "spec",
    [
        NetworkSpec("feedforward", 20, (20,), 4),
        NetworkSpec("feedforward", 5, (6, 4, 3), 2),
        NetworkSpec("cascade", 5, (6, 4), 3),
        NetworkSpec("cascade", 3, (), 1),
    ],
)
def test_numpy_export_equals_torch(spec):
    net, X = _random_net(spec)
    nn = export_weights(net)
    with torch.no_grad():
        ref = net(torch.as_tensor(X)).numpy()
    np.testing.assert_allclose(nn.forward(X), ref, rtol=0, atol=1e-10)
    for i in (0, 17, 49):
        out = nn.forward(X[i])
        assert out.shape == (spec.n_out,)
        np.testing.assert_allclose(out, ref[i], rtol=0, atol=1e-10)
    with pytest.raises(ValueError, match="x must have shape"):
        nn.forward(np.zeros(spec.n_in + 1))


def test_save_load_round_trip(tmp_path):
    spec = NetworkSpec("cascade", 4, (5, 3), 2)
    net, X = _random_net(spec)
    names = tuple(f"f{i}" for i in range(4))
    nn = export_weights(net, feature_names=names, output_names=("fe1", "fe2"), vehicle=CRAZYFLIE)
    path = nn.save(tmp_path / "fdd.npz")
    back = NumpyNet.load(path, expected_vehicle=CRAZYFLIE)
    assert back.spec == spec
    assert back.feature_names == names and back.output_names == ("fe1", "fe2")
    assert back.vehicle == CRAZYFLIE.name
    np.testing.assert_array_equal(back.forward(X), nn.forward(X))
    assert not back.weights[0].flags.writeable


def test_load_refuses_missing_truncated_corrupt_and_wrong_vehicle(tmp_path):
    net, _ = _random_net(NetworkSpec("feedforward", 3, (4,), 1))
    path = export_weights(net, vehicle=CRAZYFLIE.name).save(tmp_path / "fdd.npz")

    def refused(p, **kw):
        with pytest.raises(ValueError) as info:
            NumpyNet.load(p, **kw)
        msg = str(info.value)
        assert "\n" not in msg
        return msg

    assert "not found" in refused(tmp_path / "absent.npz")
    raw = path.read_bytes()
    (tmp_path / "trunc.npz").write_bytes(raw[: len(raw) // 2])
    assert "corrupt" in refused(tmp_path / "trunc.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip file at all")
    assert "corrupt" in refused(tmp_path / "junk.npz")
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    assert "corrupt" in refused(tmp_path / "other.npz")
    assert CRAZYFLIE_AM.name in refused(path, expected_vehicle=CRAZYFLIE_AM)


def test_ema_filter_step_response_is_geometric():
    alpha = 0.2
    y = np.zeros(2)
    for _ in range(10):
        y = ema_filter(y, np.array([1.0, -2.0]), alpha)
    # y_k = x (1 - (1 - α)^k) for a step from 0
    np.testing.assert_allclose(y, np.array([1.0, -2.0]) * (1 - 0.8**10), rtol=1e-14)
    np.testing.assert_array_equal(ema_filter(3.0, 5.0, 1.0), 5.0)
    for bad in (0.0, 1.5, -0.1):
        with pytest.raises(ValueError, match="alpha"):
            ema_filter(0.0, 1.0, bad)


def test_clip_effectiveness_keeps_eq_3_1_domain():
    out = clip_effectiveness(np.array([-0.5, 0.0, 0.4, 1.0, 1.3]))
    np.testing.assert_array_equal(out, [1e-3, 1e-3, 0.4, 1.0, 1.0])
    with pytest.raises(ValueError, match="floor"):
        clip_effectiveness(0.5, floor=0.0)
