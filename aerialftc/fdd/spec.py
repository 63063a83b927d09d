"""Architecture of an FDD network and the min-max scaling of its signals — numpy only.

:class:`NetworkSpec` and :func:`minmax_scaling` are shared by the torch networks that are trained
(:mod:`aerialftc.fdd.networks`, needs the ``train`` extra) and the numpy inference that flies
(:mod:`aerialftc.fdd.inference`), so flying with a neural FDD never imports torch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aerialftc.fdd import KINDS


@dataclass(frozen=True)
class NetworkSpec:
    """Architecture of one FDD network.

    Parameters
    ----------
    kind : {"feedforward", "cascade"}
        Layer wiring, Fig 3.6 or Fig 3.7.
    n_in : int
        Number of inputs (features).
    hidden : tuple of int
        Sizes of the tanh hidden layers; ``()`` gives a linear model.
    n_out : int
        Number of linear outputs.

    Example
    -------
    >>> NetworkSpec("cascade", n_in=3, hidden=(4, 4), n_out=2).layer_input_sizes
    (3, 7, 11)
    """

    kind: str
    n_in: int
    hidden: tuple[int, ...]
    n_out: int

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"NetworkSpec.kind must be one of {KINDS}, got {self.kind!r}")
        for name in ("n_in", "n_out"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"NetworkSpec.{name} must be a positive integer, got {value!r}")
        try:
            hidden = tuple(self.hidden)
        except TypeError:
            raise ValueError(
                f"NetworkSpec.hidden must be a tuple of positive integers, got {self.hidden!r}"
            ) from None
        if not all(
            isinstance(h, (int, np.integer)) and not isinstance(h, bool) and h >= 1 for h in hidden
        ):
            raise ValueError(
                f"NetworkSpec.hidden must be a tuple of positive integers, got {self.hidden!r}"
            )
        object.__setattr__(self, "n_in", int(self.n_in))
        object.__setattr__(self, "n_out", int(self.n_out))
        object.__setattr__(self, "hidden", tuple(int(h) for h in hidden))

    @property
    def layer_sizes(self) -> tuple[int, ...]:
        """Number of neurons of each layer, hidden layers then the output layer."""
        return (*self.hidden, self.n_out)

    @property
    def layer_input_sizes(self) -> tuple[int, ...]:
        """Length of the vector each layer's weight matrix multiplies."""
        if self.kind == "feedforward":
            return (self.n_in, *self.hidden)
        return tuple(self.n_in + sum(self.hidden[:i]) for i in range(len(self.hidden) + 1))

    @property
    def n_params(self) -> int:
        """Number of weights and biases."""
        return sum(
            (r + 1) * s for r, s in zip(self.layer_input_sizes, self.layer_sizes, strict=True)
        )

    def to_dict(self) -> dict:
        return {
            "kind": self.kind,
            "n_in": self.n_in,
            "hidden": list(self.hidden),
            "n_out": self.n_out,
        }

    @classmethod
    def from_dict(cls, d: dict) -> NetworkSpec:
        return cls(kind=d["kind"], n_in=d["n_in"], hidden=tuple(d["hidden"]), n_out=d["n_out"])


def minmax_scaling(data) -> tuple[np.ndarray, np.ndarray]:
    """``(offset, gain)`` of MATLAB ``mapminmax`` to [-1, 1] for the columns of ``data`` (N, n).

    A column with a zero range gets ``gain = 1`` (it maps to -1 at its training value), as MATLAB.
    """
    data = np.asarray(data, dtype=float)
    if data.ndim != 2 or data.shape[0] < 1:
        raise ValueError(f"data must be a non-empty (N, n) array, got shape {data.shape}")
    if not np.all(np.isfinite(data)):
        raise ValueError("data must be finite to fit the min-max normalisation")
    lo, hi = data.min(axis=0), data.max(axis=0)
    span = hi - lo
    gain = np.where(span > 0, 2.0 / np.where(span > 0, span, 1.0), 1.0)
    return lo, gain
