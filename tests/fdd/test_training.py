"""Tests of LM, Bayesian-regularisation and Adam training on problems with known answers."""

# ruff: noqa: E402 (the package imports follow the torch skip: they need torch)

import numpy as np
import pytest

torch = pytest.importorskip(
    "torch", reason="needs PyTorch, the train extra: pip install -e '.[train]'"
)

from aerialftc.fdd.networks import NetworkSpec, build_network
from aerialftc.fdd.training import train

FAST = dict(num_threads=1)  # tiny nets: one thread is fastest on a shared machine


def _teacher_data(kind, seed, n=50):
    """Targets of a random 2-3-2 net of the same architecture: exactly representable."""
    spec = NetworkSpec(kind, 2, (3,), 2)
    gen = torch.Generator().manual_seed(seed)
    teacher = build_network(spec, generator=gen)
    X = np.random.default_rng(seed).uniform(-1, 1, (n, 2))
    with torch.no_grad():
        for layer in teacher.core.layers:
            layer.weight.copy_(1.5 * torch.randn(layer.weight.shape, generator=gen).double())
            layer.bias.copy_(0.5 * torch.randn(layer.bias.shape, generator=gen).double())
        Y = teacher(torch.as_tensor(X)).numpy()
    return spec, X, Y


def _mse(model, X, Y):
    with torch.no_grad():
        return float(((model(torch.as_tensor(X)).numpy() - Y) ** 2).mean())


@pytest.mark.parametrize("kind, train_seed", [("feedforward", 0), ("cascade", 1)])
def test_lm_fits_representable_targets_exactly_and_much_faster_than_adam(kind, train_seed):
    spec, X, Y = _teacher_data(kind, seed=7)
    lm = train(spec, X, Y, algorithm="lm", epochs=40, seed=train_seed, val_fraction=0.0,
               min_grad=0.0, goal=1e-20, **FAST)  # fmt: skip
    assert _mse(lm.model, X, Y) < 1e-10
    assert lm.history.epochs <= 40
    reached = int(np.argmax(lm.history.train_mse < 1e-10))
    assert 0 < reached <= 20
    adam = train(spec, X, Y, algorithm="adam", epochs=500, seed=train_seed, val_fraction=0.0,
                 lr=1e-2, **FAST)  # fmt: skip
    # 25x the epochs and Adam is still orders of magnitude away from the exact fit
    assert _mse(adam.model, X, Y) > 1e-7
    assert np.all(np.diff(lm.history.train_mse) <= 0)  # LM only accepts descending steps


def test_br_reports_gamma_and_generalises_better_than_unregularised_lm():
    rng = np.random.default_rng(4)
    sigma = 0.1
    X = rng.uniform(-1, 1, (30, 1))
    Y = np.sin(2.5 * X) + sigma * rng.standard_normal((30, 1))
    Xt = np.linspace(-1, 1, 201)[:, None]
    Yt = np.sin(2.5 * Xt)  # noise-free held-out truth
    spec = NetworkSpec("feedforward", 1, (12,), 1)  # 37 parameters for 30 samples
    lm = train(spec, X, Y, algorithm="lm", epochs=200, seed=0, val_fraction=0.0, **FAST)
    br = train(spec, X, Y, algorithm="br", epochs=200, seed=0, **FAST)
    gamma = br.history.gamma
    assert br.n_params == 37
    assert np.all(np.isfinite(gamma)) and np.all((gamma >= 0) & (gamma <= br.n_params))
    assert 0 < gamma[-1] < 30  # far fewer effective parameters than samples
    test_lm, test_br = _mse(lm.model, Xt, Yt), _mse(br.model, Xt, Yt)
    # measured: LM 0.198, BR 0.0018 (gamma 5.4)
    assert test_br <= test_lm
    assert test_br < 0.1 * test_lm
    assert test_br < sigma**2  # closer to the truth than the noise level
    # β estimates the noise: 1/(2β) = E_D/(N - γ) ≈ σ² in normalised units (factor-2 band)
    sigma_n2 = (sigma * float(br.model.y_gain[0])) ** 2
    noise_est = 1.0 / (2.0 * br.history.beta[-1])
    assert 0.5 * sigma_n2 < noise_est < 2.0 * sigma_n2
    assert np.all(np.isnan(lm.history.gamma))


def test_br_on_linear_model_reaches_the_mackay_fixed_point():
    """No hidden layer: BR is Bayesian linear regression, whose evidence fixed point is exact."""
    rng = np.random.default_rng(0)
    X = rng.normal(size=(40, 3))
    Y = X @ np.array([[1.0], [-0.5], [0.02]]) + 0.3 * rng.standard_normal((40, 1))
    spec = NetworkSpec("feedforward", 3, (), 1)
    res = train(spec, X, Y, algorithm="br", epochs=300, seed=0, min_grad=0.0, **FAST)
    # Independent fixed point in the same normalised coordinates (eq: Foresee-Hagan / MacKay)
    m = res.model
    xn = m.normalise_inputs(torch.as_tensor(X)).numpy()
    yn = m.normalise_outputs(torch.as_tensor(Y)).numpy()[:, 0]
    A = np.hstack([xn, np.ones((40, 1))])
    lam = np.linalg.eigvalsh(A.T @ A)
    alpha, beta = 1.0, 1.0
    for _ in range(2000):
        w = np.linalg.solve(beta * A.T @ A + alpha * np.eye(4), beta * A.T @ yn)
        gamma = np.sum(beta * lam / (beta * lam + alpha))
        e = A @ w - yn
        alpha, beta = gamma / (2 * w @ w), (40 - gamma) / (2 * e @ e)
    np.testing.assert_allclose(res.history.gamma[-1], gamma, rtol=1e-6)
    np.testing.assert_allclose(res.history.alpha[-1], alpha, rtol=1e-5)
    np.testing.assert_allclose(res.history.beta[-1], beta, rtol=1e-6)
    w_net = np.concatenate([m.core.layers[0].weight.detach().numpy()[0],
                            m.core.layers[0].bias.detach().numpy()])  # fmt: skip
    np.testing.assert_allclose(w_net, w, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("algorithm", ["lm", "adam"])
def test_early_stopping_stops_after_six_validation_increases(algorithm):
    rng = np.random.default_rng(1)
    X = rng.uniform(-1, 1, (40, 1))
    Y = np.sin(3 * X)
    # A validation set that disagrees with the training targets: fitting makes it worse.
    Xv, Yv = X.copy(), -Y
    res = train(NetworkSpec("feedforward", 1, (5,), 1), X, Y, algorithm=algorithm,
                epochs=500, seed=0, X_val=Xv, Y_val=Yv, lr=3e-2, **FAST)  # fmt: skip
    h = res.history
    assert res.stop_reason == "validation"
    assert h.epochs == res.best_epoch + 6
    best = h.val_mse[res.best_epoch]
    assert best == np.min(h.val_mse)
    assert np.all(h.val_mse[res.best_epoch + 1 :] >= best)
    # the returned network is the best-validation one
    m = res.model
    with torch.no_grad():
        vn = m.normalise_outputs(m(torch.as_tensor(Xv))) - m.normalise_outputs(torch.as_tensor(Yv))
    np.testing.assert_allclose(float((vn**2).mean()), best, rtol=1e-10)


def test_br_trains_through_rising_validation_and_only_reports_it():
    rng = np.random.default_rng(1)
    X = rng.uniform(-1, 1, (40, 1))
    Y = np.sin(3 * X)
    res = train(NetworkSpec("feedforward", 1, (5,), 1), X, Y, algorithm="br", epochs=30,
                seed=0, X_val=X, Y_val=-Y, min_grad=0.0, **FAST)  # fmt: skip
    assert res.stop_reason != "validation"
    assert np.all(np.isfinite(res.history.val_mse))


def test_validation_split_is_a_partition():
    X = np.linspace(-1, 1, 40)[:, None]
    res = train(NetworkSpec("feedforward", 1, (3,), 1), X, X**2, algorithm="lm", epochs=2,
                seed=5, val_fraction=0.25, **FAST)  # fmt: skip
    assert len(res.val_index) == 10 and len(res.train_index) == 30
    assert sorted(np.concatenate([res.train_index, res.val_index])) == list(range(40))


@pytest.mark.parametrize("algorithm, extra", [("lm", {}), ("br", {}), ("adam", {"batch_size": 8})])
def test_a_seed_reproduces_training(algorithm, extra):
    rng = np.random.default_rng(2)
    X = rng.uniform(-1, 1, (40, 2))
    Y = np.stack([np.sin(X[:, 0]) * X[:, 1], X[:, 0] ** 2], axis=1)
    spec = NetworkSpec("cascade", 2, (4,), 2)

    def run(seed):
        return train(spec, X, Y, algorithm=algorithm, epochs=15, seed=seed,
                     val_fraction=0.2, **extra, **FAST)  # fmt: skip

    a, b, c = run(3), run(3), run(4)
    np.testing.assert_array_equal(a.history.train_mse, b.history.train_mse)
    np.testing.assert_array_equal(a.val_index, b.val_index)
    for pa, pb in zip(a.model.parameters(), b.model.parameters(), strict=True):
        assert torch.equal(pa, pb)
    assert not np.array_equal(a.history.train_mse, c.history.train_mse)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(algorithm="sgd"), "algorithm"),
        (dict(epochs=-1), "epochs"),
        (dict(val_fraction=1.0), "val_fraction"),
        (dict(mu=0.0), "mu"),
        (dict(max_fail=0), "max_fail"),
        (dict(X_val=np.zeros((3, 1))), "X_val"),
        (dict(num_threads=0), "num_threads"),
    ],
)
def test_train_rejects_bad_arguments(kwargs, field):
    X = np.zeros((10, 1))
    with pytest.raises(ValueError, match=field):
        train(NetworkSpec("feedforward", 1, (2,), 1), X, X, **kwargs)


def test_train_rejects_mismatched_data():
    with pytest.raises(ValueError, match="X must have shape"):
        train(NetworkSpec("feedforward", 2, (2,), 1), np.zeros((10, 3)), np.zeros((10, 1)))
    with pytest.raises(ValueError, match="same number of rows"):
        train(NetworkSpec("feedforward", 2, (2,), 1), np.zeros((10, 2)), np.zeros((9, 1)))
