"""FDD network training: Levenberg-Marquardt, Bayesian regularisation, Adam (Ch 7.3.4, 7.4.3).

The thesis trains its nets with MATLAB's ``trainlm`` and ``trainbr``; this module follows them.

Levenberg-Marquardt (``trainlm``). With residuals ``e`` (all samples and outputs) and their
Jacobian ``J`` with respect to the flat parameter vector ``w``, each epoch tries

    (JᵀJ + μI) Δ = -Jᵀe,

accepts the step and sets μ ← μ·μ_dec if the sum of squared errors falls, else μ ← μ·μ_inc and
retries; training stops when μ > μ_max (defaults μ = 1e-3, μ_dec = 0.1, μ_inc = 10, μ_max = 1e10).

Bayesian regularisation (``trainbr``, MacKay's evidence framework after Foresee and Hagan). The
objective is F = β·E_D + α·E_W with E_D = Σ e² and E_W = Σ w² (no factor ½). Its Gauss-Newton
Hessian is H = 2βJᵀJ + 2αI, the LM step solves (βJᵀJ + (α + μ)I) Δ = -(βJᵀe + αw), and after each
epoch the hyper-parameters are re-estimated:

    γ = N_w - 2α·tr(H⁻¹) = N_w - α·tr((βJᵀJ + αI)⁻¹)   # effective number of parameters
    α = γ / (2 E_W),   β = (N_e - γ) / (2 E_D)

with N_w the number of parameters and N_e the number of residuals. These are MacKay's
α_MP = γ / Σw², β_MP = (N_e - γ) / Σe² for E = ½Σ, halved because E here has no ½.

Adam is a reference first-order trainer.

Errors are measured on normalised targets (min-max to [-1, 1], see :mod:`.networks`), so outputs
in different units weigh equally (MATLAB's ``normalization = 'standard'`` option). The Jacobian is
``torch.func.vmap(torch.func.jacrev(...))`` of the per-sample net output with respect to the flat
parameter vector, accumulated into JᵀJ and Jᵀe in float64 in chunks of samples.

Early stopping as MATLAB: a validation set (a seeded random ``val_fraction`` of the data, or an
explicit one) is scored each epoch; after ``max_fail`` consecutive epochs without improving on the
best validation error (default 6) training stops and the best-validation parameters are returned.
LM and Adam stop early; BR, by convention, only reports the validation error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch.func import functional_call, jacrev, vmap

from .networks import Network, NetworkSpec, build_network

ALGORITHMS = ("lm", "br", "adam")


@dataclass(frozen=True)
class TrainHistory:
    """Per-epoch record; index 0 is the initial network, index k the network after epoch k.

    ``train_mse`` / ``val_mse`` are mean squared errors on normalised targets (``val_mse`` is NaN
    without a validation set). ``mu`` is NaN for Adam; ``gamma`` (effective number of parameters),
    ``alpha`` and ``beta`` are NaN except for BR.
    """

    train_mse: np.ndarray
    val_mse: np.ndarray
    mu: np.ndarray
    gamma: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    grad_norm: np.ndarray

    @property
    def epochs(self) -> int:
        """Number of epochs run."""
        return len(self.train_mse) - 1


@dataclass(frozen=True)
class TrainResult:
    """Outcome of :func:`train`.

    ``model`` carries the returned parameters: the best-validation epoch's when early stopping
    ran (``best_epoch``), else the last epoch's. ``stop_reason`` is one of ``"epochs"``,
    ``"validation"``, ``"mu"``, ``"min_grad"``, ``"goal"``.
    """

    model: Network
    history: TrainHistory
    algorithm: str
    stop_reason: str
    best_epoch: int
    n_params: int
    train_index: np.ndarray
    val_index: np.ndarray


class _Flat:
    """Flat-parameter view of a network core, for ``torch.func``."""

    def __init__(self, model: Network):
        self.core = model.core
        self.names = [n for n, _ in self.core.named_parameters()]
        self.shapes = [p.shape for _, p in self.core.named_parameters()]
        self.sizes = [p.numel() for _, p in self.core.named_parameters()]

    def get(self) -> torch.Tensor:
        return torch.cat([p.detach().reshape(-1) for p in self.core.parameters()]).clone()

    def set(self, flat: torch.Tensor) -> None:
        with torch.no_grad():
            for p, chunk in zip(self.core.parameters(), torch.split(flat, self.sizes), strict=True):
                p.copy_(chunk.reshape(p.shape))

    def params(self, flat: torch.Tensor) -> dict:
        chunks = torch.split(flat, self.sizes)
        return {n: c.reshape(s) for n, c, s in zip(self.names, chunks, self.shapes, strict=True)}

    def outputs(self, flat: torch.Tensor, xn: torch.Tensor) -> torch.Tensor:
        return functional_call(self.core, self.params(flat), (xn,))

    def normal_equations(self, flat, xn, yn, chunk_elems=2_000_000):
        """``(JᵀJ, Jᵀe, Σe²)`` at ``flat`` for residuals ``e = net(xn) - yn``."""

        def one(f, x):
            return self.outputs(f, x.unsqueeze(0)).squeeze(0)

        jac_one = vmap(jacrev(one), in_dims=(None, 0))
        n_w = flat.numel()
        jtj = torch.zeros(n_w, n_w, dtype=flat.dtype)
        jte = torch.zeros(n_w, dtype=flat.dtype)
        sse = torch.zeros((), dtype=flat.dtype)
        step = max(1, chunk_elems // (n_w * yn.shape[1]))
        with torch.no_grad():
            for start in range(0, xn.shape[0], step):
                x, y = xn[start : start + step], yn[start : start + step]
                J = jac_one(flat, x).reshape(-1, n_w)
                e = (self.outputs(flat, x) - y).reshape(-1)
                jtj += J.T @ J
                jte += J.T @ e
                sse += e @ e
        return jtj, jte, sse

    def sse(self, flat, xn, yn) -> float:
        with torch.no_grad():
            e = self.outputs(flat, xn) - yn
            return float((e * e).sum())


def _as_data(name, data, n_cols, col_name):
    arr = np.asarray(data, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != n_cols or arr.shape[0] < 1:
        raise ValueError(f"{name} must have shape (N, {col_name}={n_cols}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr


def _solve_spd(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor | None:
    """Solve ``a x = b`` for symmetric positive definite ``a``; None when Cholesky fails."""
    chol, info = torch.linalg.cholesky_ex(a)
    if int(info) != 0:
        return None
    x = torch.cholesky_solve(b.unsqueeze(1), chol).squeeze(1)
    return x if bool(torch.all(torch.isfinite(x))) else None


def train(
    spec: NetworkSpec,
    X,
    Y,
    *,
    algorithm: str = "lm",
    epochs: int = 1000,
    seed: int = 0,
    val_fraction: float | None = None,
    X_val=None,
    Y_val=None,
    max_fail: int = 6,
    goal: float = 0.0,
    min_grad: float = 1e-7,
    mu: float = 1e-3,
    mu_dec: float = 0.1,
    mu_inc: float = 10.0,
    mu_max: float = 1e10,
    lr: float = 1e-2,
    batch_size: int | None = None,
    num_threads: int | None = None,
) -> TrainResult:
    """Train a network of architecture ``spec`` on inputs ``X`` (N, n_in) and targets ``Y``.

    Parameters
    ----------
    spec : NetworkSpec
        Architecture.
    X, Y : array_like
        Training inputs (N, n_in) and targets (N, n_out), physical units; the min-max scaling is
        fitted on the training part.
    algorithm : {"lm", "br", "adam"}
        Levenberg-Marquardt, Bayesian regularisation or Adam.
    epochs : int
        Maximum number of epochs (for Adam, passes over the training set).
    seed : int
        Seeds the torch generator for the initial weights, the validation split and Adam's
        mini-batches; a seed reproduces the result.
    val_fraction : float, optional
        Fraction of the samples held out for validation, drawn at random. Default 0.15 for
        ``"lm"`` and ``"adam"``, 0 for ``"br"``. Ignored when ``X_val``/``Y_val`` are given.
    X_val, Y_val : array_like, optional
        An explicit validation set.
    max_fail : int
        Consecutive epochs without a better validation error before stopping (LM, Adam).
    goal : float
        Stop when the training MSE (normalised) falls to ``goal``.
    min_grad : float
        Stop when the gradient norm of the objective falls below ``min_grad`` (LM, BR).
    mu, mu_dec, mu_inc, mu_max : float
        Levenberg-Marquardt damping schedule (MATLAB ``trainlm`` defaults).
    lr : float
        Adam learning rate.
    batch_size : int, optional
        Adam mini-batch size; None for full batch.
    num_threads : int, optional
        torch intra-op threads during this call (restored afterwards); 1 is fastest for small
        nets on a busy machine. None leaves torch's setting alone.

    Returns
    -------
    TrainResult

    Example
    -------
    >>> res = train(NetworkSpec("feedforward", 2, (5,), 1), X, Y, algorithm="br", epochs=200)
    >>> res.history.gamma[-1]  # effective number of parameters
    """
    kwargs = dict(locals())
    if num_threads is None:
        return _train(**kwargs)
    if isinstance(num_threads, bool) or not isinstance(num_threads, (int, np.integer)):
        raise ValueError(f"num_threads must be a positive integer or None, got {num_threads!r}")
    if num_threads < 1:
        raise ValueError(f"num_threads must be a positive integer or None, got {num_threads!r}")
    previous = torch.get_num_threads()
    torch.set_num_threads(int(num_threads))
    try:
        return _train(**kwargs)
    finally:
        torch.set_num_threads(previous)


def _train(
    spec, X, Y, *, algorithm, epochs, seed, val_fraction, X_val, Y_val, max_fail, goal, min_grad,
    mu, mu_dec, mu_inc, mu_max, lr, batch_size, num_threads,
) -> TrainResult:  # fmt: skip
    del num_threads
    if not isinstance(spec, NetworkSpec):
        raise ValueError(f"spec must be a NetworkSpec, got {type(spec).__name__}")
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm must be one of {ALGORITHMS}, got {algorithm!r}")
    if isinstance(epochs, bool) or not isinstance(epochs, (int, np.integer)) or epochs < 0:
        raise ValueError(f"epochs must be a non-negative integer, got {epochs!r}")
    if isinstance(max_fail, bool) or not isinstance(max_fail, (int, np.integer)) or max_fail < 1:
        raise ValueError(f"max_fail must be a positive integer, got {max_fail!r}")
    for name, value in (("mu", mu), ("mu_max", mu_max), ("lr", lr)):
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be positive and finite, got {value!r}")
    if not (0 < mu_dec < 1):
        raise ValueError(f"mu_dec must lie in (0, 1), got {mu_dec!r}")
    if not (mu_inc > 1):
        raise ValueError(f"mu_inc must exceed 1, got {mu_inc!r}")
    if batch_size is not None and (not isinstance(batch_size, (int, np.integer)) or batch_size < 1):
        raise ValueError(f"batch_size must be a positive integer or None, got {batch_size!r}")
    X = _as_data("X", X, spec.n_in, "n_in")
    Y = _as_data("Y", Y, spec.n_out, "n_out")
    if X.shape[0] != Y.shape[0]:
        raise ValueError(f"X and Y must have the same number of rows, got {len(X)} and {len(Y)}")

    gen = torch.Generator().manual_seed(int(seed))
    n = X.shape[0]
    if (X_val is None) != (Y_val is None):
        raise ValueError("X_val and Y_val must be given together")
    if X_val is not None:
        Xv = _as_data("X_val", X_val, spec.n_in, "n_in")
        Yv = _as_data("Y_val", Y_val, spec.n_out, "n_out")
        if Xv.shape[0] != Yv.shape[0]:
            raise ValueError("X_val and Y_val must have the same number of rows")
        train_idx, val_idx = np.arange(n), np.arange(0)
    else:
        if val_fraction is None:
            val_fraction = 0.0 if algorithm == "br" else 0.15
        if not (0.0 <= val_fraction < 1.0):
            raise ValueError(f"val_fraction must lie in [0, 1), got {val_fraction!r}")
        n_val = int(round(val_fraction * n))
        if n - n_val < 1:
            raise ValueError(f"val_fraction={val_fraction} leaves no training samples")
        perm = torch.randperm(n, generator=gen).numpy()
        val_idx, train_idx = np.sort(perm[:n_val]), np.sort(perm[n_val:])
        Xv, Yv = X[val_idx], Y[val_idx]
    X, Y = X[train_idx], Y[train_idx]
    has_val = Xv.shape[0] > 0

    model = build_network(spec, generator=gen)
    model.fit_normalisation(X, Y)
    with torch.no_grad():
        xn = model.normalise_inputs(torch.as_tensor(X))
        yn = model.normalise_outputs(torch.as_tensor(Y))
        xvn = model.normalise_inputs(torch.as_tensor(Xv))
        yvn = model.normalise_outputs(torch.as_tensor(Yv))
    flat_view = _Flat(model)

    def val_mse(flat):
        return flat_view.sse(flat, xvn, yvn) / yvn.numel() if has_val else float("nan")

    options = dict(
        epochs=int(epochs),
        goal=goal,
        min_grad=min_grad,
        max_fail=int(max_fail),
        early_stop=has_val and algorithm != "br",
    )
    if algorithm == "adam":
        out = _run_adam(flat_view, xn, yn, val_mse, gen, lr, batch_size, **options)
    else:
        out = _run_lm(
            flat_view,
            xn,
            yn,
            val_mse,
            bayesian=algorithm == "br",
            mu=mu,
            mu_dec=mu_dec,
            mu_inc=mu_inc,
            mu_max=mu_max,
            **options,
        )
    best_flat, best_epoch, stop_reason, rec = out
    flat_view.set(best_flat)
    nan = np.full(len(rec["train_mse"]), np.nan)
    history = TrainHistory(
        **{k: np.asarray(rec[k], dtype=float) if rec[k] else nan.copy() for k in _HIST_KEYS}
    )
    return TrainResult(
        model=model,
        history=history,
        algorithm=algorithm,
        stop_reason=stop_reason,
        best_epoch=best_epoch,
        n_params=spec.n_params,
        train_index=train_idx,
        val_index=val_idx,
    )


_HIST_KEYS = ("train_mse", "val_mse", "mu", "gamma", "alpha", "beta", "grad_norm")


class _EarlyStop:
    """MATLAB's ``max_fail`` rule: count epochs since the best validation error."""

    def __init__(self, flat, val, enabled, max_fail):
        self.enabled, self.max_fail = enabled, max_fail
        self.best_val, self.best_flat, self.best_epoch, self.fails = val, flat.clone(), 0, 0

    def update(self, epoch, flat, val) -> bool:
        """Record epoch ``epoch``; True when training should stop."""
        if not self.enabled:
            return False
        if val < self.best_val:
            self.best_val, self.best_flat, self.best_epoch, self.fails = val, flat.clone(), epoch, 0
        else:
            self.fails += 1
        return self.fails >= self.max_fail


def _run_lm(
    fv: _Flat,
    xn,
    yn,
    val_mse,
    *,
    bayesian,
    mu,
    mu_dec,
    mu_inc,
    mu_max,
    epochs,
    goal,
    min_grad,
    max_fail,
    early_stop,
):
    flat = fv.get()
    n_w, n_e = flat.numel(), yn.numel()
    eye = torch.eye(n_w, dtype=flat.dtype)
    sse = fv.sse(flat, xn, yn)
    ssw = float(flat @ flat)
    if bayesian:
        # trainbr initialisation: γ = N_w, then the α, β updates
        gamma = float(n_w)
        alpha = gamma / (2.0 * ssw) if ssw > 0 else 1.0
        beta = (n_e - gamma) / (2.0 * sse) if sse > 0 else 1.0
        if beta <= 0:  # more parameters than residuals: start unregularised-ish, as trainbr
            beta = 1.0
    else:
        gamma, alpha, beta = float("nan"), 0.0, 1.0
    perf = beta * sse + alpha * ssw
    rec = {k: [] for k in _HIST_KEYS}

    def record(g_norm):
        rec["train_mse"].append(sse / n_e)
        rec["val_mse"].append(val_mse(flat))
        rec["mu"].append(mu)
        rec["grad_norm"].append(g_norm)
        if bayesian:
            rec["gamma"].append(gamma)
            rec["alpha"].append(alpha)
            rec["beta"].append(beta)

    stopper = _EarlyStop(flat, val_mse(flat), early_stop, max_fail)
    stop_reason = "epochs"
    jtj, jte, _ = fv.normal_equations(flat, xn, yn)
    g = 2.0 * (beta * jte + alpha * flat)  # ∇F
    record(float(g.norm()))
    for epoch in range(1, epochs + 1):
        if sse / n_e <= goal:
            stop_reason = "goal"
            break
        if float(g.norm()) < min_grad:
            stop_reason = "min_grad"
            break
        accepted = False
        rhs = -(beta * jte + alpha * flat)
        while mu <= mu_max:
            step = _solve_spd(beta * jtj + (alpha + mu) * eye, rhs)
            if step is not None:
                trial = flat + step
                sse_trial = fv.sse(trial, xn, yn)
                ssw_trial = float(trial @ trial)
                perf_trial = beta * sse_trial + alpha * ssw_trial
                if np.isfinite(perf_trial) and perf_trial < perf:
                    flat, sse, ssw, perf = trial, sse_trial, ssw_trial, perf_trial
                    mu = max(mu * mu_dec, 1e-20)
                    accepted = True
                    break
            mu *= mu_inc
        if not accepted:
            stop_reason = "mu"
            break
        if bayesian:
            # Evidence update with the Hessian of the epoch (as trainbr): H = 2βJᵀJ + 2αI,
            # γ = N_w - 2α·tr(H⁻¹) = N_w - α·tr((βJᵀJ + αI)⁻¹).
            a_inv = torch.linalg.inv(beta * jtj + alpha * eye)
            gamma = float(n_w - alpha * torch.trace(a_inv))
            gamma = min(max(gamma, 0.0), float(n_w))
            alpha = gamma / (2.0 * ssw) if ssw > 0 else 1.0
            beta = (n_e - gamma) / (2.0 * sse) if sse > 0 else beta
            perf = beta * sse + alpha * ssw
        jtj, jte, _ = fv.normal_equations(flat, xn, yn)
        g = 2.0 * (beta * jte + alpha * flat)
        record(float(g.norm()))
        if stopper.update(epoch, flat, rec["val_mse"][-1]):
            stop_reason = "validation"
            break
    if not early_stop:
        stopper.best_flat, stopper.best_epoch = flat.clone(), len(rec["train_mse"]) - 1
    return stopper.best_flat, stopper.best_epoch, stop_reason, rec


def _run_adam(fv: _Flat, xn, yn, val_mse, gen, lr, batch_size, *, epochs, goal, min_grad,
              max_fail, early_stop):  # fmt: skip
    del min_grad  # first-order trainer: no gradient-norm stop
    core = fv.core  # optimised in place (cheaper than functional_call per step)
    opt = torch.optim.Adam(core.parameters(), lr=lr)
    n = xn.shape[0]
    bs = n if batch_size is None else min(batch_size, n)
    rec = {k: [] for k in _HIST_KEYS}

    def record():
        with torch.no_grad():
            rec["train_mse"].append(float(((core(xn) - yn) ** 2).mean()))
        rec["val_mse"].append(val_mse(fv.get()))

    record()
    stopper = _EarlyStop(fv.get(), rec["val_mse"][-1], early_stop, max_fail)
    stop_reason = "epochs"
    for epoch in range(1, epochs + 1):
        if rec["train_mse"][-1] <= goal:
            stop_reason = "goal"
            break
        order = torch.randperm(n, generator=gen) if bs < n else None
        for start in range(0, n, bs):
            x, y = (
                (xn, yn)
                if order is None
                else (xn[order[start : start + bs]], yn[order[start : start + bs]])
            )
            opt.zero_grad()
            loss = ((core(x) - y) ** 2).mean()
            loss.backward()
            opt.step()
        record()
        if stopper.update(epoch, fv.get(), rec["val_mse"][-1]):
            stop_reason = "validation"
            break
    if not early_stop:
        return fv.get(), len(rec["train_mse"]) - 1, stop_reason, rec
    return stopper.best_flat, stopper.best_epoch, stop_reason, rec
