"""Neural networks of the FDD unit: feed-forward and cascade-forward nets (Ch 3.2.3, Figs 3.6-3.7).

Both kinds have hyperbolic-tangent hidden layers and a linear output layer (Ch 3.2.3). In the
feed-forward net (Fig 3.6) layer ``i`` sees only the output of layer ``i-1`` (the input vector for
the first layer). In the cascade-forward net (Fig 3.7, as MATLAB ``cascadeforwardnet``) every
layer, the output layer included, sees the input vector and the outputs of all earlier layers;
its weight matrix acts on the concatenation ``[x, h_1, ..., h_{i-1}]`` in that order.

Inputs and targets are scaled to [-1, 1] as MATLAB ``mapminmax`` does,
``x_n = (x - x_offset) * x_gain - 1`` with ``x_offset = min``, ``x_gain = 2 / (max - min)``
(a constant row gets ``gain = 1``, as in MATLAB). The scaling lives in buffers of the module,
so a saved state dict or an exported weight bundle carries it with the weights.

Everything is float64 by default: Levenberg-Marquardt needs it, and the numpy inference path is
checked against torch to 1e-10.

This module needs torch (the ``train`` extra); :class:`NetworkSpec` and :func:`minmax_scaling`
live in the torch-free :mod:`aerialftc.fdd.spec` and are re-exported here.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from aerialftc.fdd import KINDS  # noqa: F401 (re-exported)
from aerialftc.fdd.spec import NetworkSpec, minmax_scaling


class _Core(nn.Module):
    """The net on normalised signals: tanh hidden layers, linear output (Figs 3.6-3.7)."""

    def __init__(self, spec: NetworkSpec, dtype):
        super().__init__()
        self.cascade = spec.kind == "cascade"
        self.layers = nn.ModuleList(
            nn.Linear(r, s, dtype=dtype)
            for r, s in zip(spec.layer_input_sizes, spec.layer_sizes, strict=True)
        )

    def forward(self, xn: torch.Tensor) -> torch.Tensor:
        *hidden, out = self.layers
        if self.cascade:
            seen = [xn]  # Fig 3.7: input and every earlier layer's output feed each layer
            for layer in hidden:
                seen.append(torch.tanh(layer(torch.cat(seen, dim=-1))))
            return out(torch.cat(seen, dim=-1))
        h = xn
        for layer in hidden:
            h = torch.tanh(layer(h))
        return out(h)


class Network(nn.Module):
    """An FDD network in physical units: min-max scaling, :class:`_Core`, inverse scaling.

    Build with :func:`build_network`. ``forward`` takes raw inputs (..., n_in) and returns raw
    outputs (..., n_out); ``core`` is the net on normalised signals, the part that is trained.
    """

    def __init__(self, spec: NetworkSpec, dtype=torch.float64):
        super().__init__()
        self.spec = spec
        self.core = _Core(spec, dtype)
        # Identity scaling until fit_normalisation: (x - (-1)) * 1 - 1 = x.
        self.register_buffer("x_offset", -torch.ones(spec.n_in, dtype=dtype))
        self.register_buffer("x_gain", torch.ones(spec.n_in, dtype=dtype))
        self.register_buffer("y_offset", -torch.ones(spec.n_out, dtype=dtype))
        self.register_buffer("y_gain", torch.ones(spec.n_out, dtype=dtype))

    def fit_normalisation(self, X, Y) -> None:
        """Fit the input and output min-max scaling from training data ``X`` (N, n_in), ``Y``."""
        X, Y = np.asarray(X, dtype=float), np.asarray(Y, dtype=float)
        if X.ndim != 2 or X.shape[1] != self.spec.n_in:
            raise ValueError(f"X must have shape (N, {self.spec.n_in}), got {X.shape}")
        if Y.ndim != 2 or Y.shape[1] != self.spec.n_out:
            raise ValueError(f"Y must have shape (N, {self.spec.n_out}), got {Y.shape}")
        for name, data in (("x", X), ("y", Y)):
            offset, gain = minmax_scaling(data)
            getattr(self, f"{name}_offset").copy_(torch.as_tensor(offset))
            getattr(self, f"{name}_gain").copy_(torch.as_tensor(gain))

    def normalise_inputs(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.x_offset) * self.x_gain - 1.0

    def normalise_outputs(self, y: torch.Tensor) -> torch.Tensor:
        return (y - self.y_offset) * self.y_gain - 1.0

    def denormalise_outputs(self, yn: torch.Tensor) -> torch.Tensor:
        return (yn + 1.0) / self.y_gain + self.y_offset

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.denormalise_outputs(self.core(self.normalise_inputs(x)))


def _init_nguyen_widrow(layer: nn.Linear, generator: torch.Generator) -> None:
    """Nguyen-Widrow initialisation of a tanh layer for inputs in [-1, 1] (MATLAB ``initnw``)."""
    s, r = layer.weight.shape
    magnitude = 0.7 * s ** (1.0 / r)
    w = 2.0 * torch.rand(s, r, generator=generator, dtype=layer.weight.dtype) - 1.0
    w = magnitude * w / w.norm(dim=1, keepdim=True).clamp_min(1e-12)
    spread = torch.linspace(-1.0, 1.0, s, dtype=w.dtype) if s > 1 else torch.zeros(1, dtype=w.dtype)
    b = magnitude * spread * torch.sign(w[:, 0])
    with torch.no_grad():
        layer.weight.copy_(w)
        layer.bias.copy_(b)


def _init_uniform(layer: nn.Linear, generator: torch.Generator) -> None:
    """Uniform(-1, 1)/sqrt(fan_in) for the linear output layer."""
    s, r = layer.weight.shape
    scale = 1.0 / math.sqrt(r)
    with torch.no_grad():
        for p in (layer.weight, layer.bias):
            p.copy_(scale * (2.0 * torch.rand(p.shape, generator=generator, dtype=p.dtype) - 1.0))


def build_network(
    spec: NetworkSpec, *, generator: torch.Generator | None = None, dtype=torch.float64
) -> Network:
    """A freshly initialised :class:`Network` for ``spec``.

    Hidden layers get Nguyen-Widrow weights, the output layer small uniform ones, all drawn from
    ``generator`` (a seeded ``torch.Generator`` makes the net reproducible).

    Example
    -------
    >>> net = build_network(NetworkSpec("feedforward", 20, (20,), 4),
    ...                     generator=torch.Generator().manual_seed(0))
    """
    if not isinstance(spec, NetworkSpec):
        raise ValueError(f"spec must be a NetworkSpec, got {type(spec).__name__}")
    if generator is None:
        generator = torch.Generator().manual_seed(0)
    net = Network(spec, dtype=dtype)
    *hidden, out = net.core.layers
    for layer in hidden:
        _init_nguyen_widrow(layer, generator)
    _init_uniform(out, generator)
    return net
