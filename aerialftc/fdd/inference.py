"""Plain-numpy inference for trained FDD networks, their weight files, and output post-processing.

:func:`export_weights` freezes a trained :class:`~aerialftc.fdd.networks.Network` into a
:class:`NumpyNet`: the weights, biases and min-max scaling as read-only float64 arrays, with the
architecture, feature and output names and the vehicle the net was trained for. ``forward`` runs
a single sample (n_in,) or a batch (B, n_in) without torch, so the FDD LeafSystem needs no torch
at run time (this module imports torch only inside :func:`export_weights`). For speed the input
scaling is folded into the weights that act on ``x`` and the output scaling into the output layer,
once, at construction; the result equals the torch model to rounding (checked to 1e-10).

A bundle is saved as an ``.npz`` holding only arrays and a JSON metadata string (no pickles);
:meth:`NumpyNet.load` refuses a missing, corrupt or truncated file, an unknown format version, or
a net trained for another vehicle with a one-line :class:`ValueError`.

Post-processing of the net outputs (Ch 3.2.3): an exponential moving-average filter and clipping
of the estimated remaining effectiveness to 0 < f_e ≤ 1 (eq 3.1).
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from aerialftc.fdd.spec import NetworkSpec
from aerialftc.jit import loop_njit

if TYPE_CHECKING:  # torch (the ``train`` extra) only where a trained net is exported
    import torch

    from aerialftc.fdd.networks import Network

FORMAT = "aerialftc-fdd-weights"
FORMAT_VERSION = 1
EFFECTIVENESS_FLOOR = 1e-3  # smallest f_e passed to the compensator: 1/f_e in eq 3.1 stays finite


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=np.float64, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class NumpyNet:
    """A trained FDD network as frozen numpy arrays.

    ``weights[i]`` (layer_sizes[i], layer_input_sizes[i]) and ``biases[i]`` are layer ``i``'s,
    acting on normalised signals; for a cascade net the columns of ``weights[i]`` follow
    ``[x, h_1, ..., h_{i-1}]``. Scaling: ``x_n = (x - x_offset)·x_gain - 1``,
    ``y = (y_n + 1)/y_gain + y_offset``.
    """

    spec: NetworkSpec
    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]
    x_offset: np.ndarray
    x_gain: np.ndarray
    y_offset: np.ndarray
    y_gain: np.ndarray
    feature_names: tuple[str, ...] = ()
    output_names: tuple[str, ...] = ()
    vehicle: str = ""
    _blocks: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        spec = self.spec
        if not isinstance(spec, NetworkSpec):
            raise ValueError(f"NumpyNet.spec must be a NetworkSpec, got {type(spec).__name__}")
        n_layers = len(spec.layer_sizes)
        if len(self.weights) != n_layers or len(self.biases) != n_layers:
            raise ValueError(f"NumpyNet.weights/biases must have {n_layers} layers for {spec}")
        weights = tuple(_frozen(w) for w in self.weights)
        biases = tuple(_frozen(b) for b in self.biases)
        for i, (w, b, r, s) in enumerate(
            zip(weights, biases, spec.layer_input_sizes, spec.layer_sizes, strict=True)
        ):
            if w.shape != (s, r) or b.shape != (s,):
                raise ValueError(
                    f"NumpyNet.weights[{i}] must be ({s}, {r}) and biases[{i}] ({s},), "
                    f"got {w.shape} and {b.shape}"
                )
        object.__setattr__(self, "weights", weights)
        object.__setattr__(self, "biases", biases)
        for name, n in (
            ("x_offset", spec.n_in),
            ("x_gain", spec.n_in),
            ("y_offset", spec.n_out),
            ("y_gain", spec.n_out),
        ):
            a = _frozen(getattr(self, name))
            if a.shape != (n,) or not np.all(np.isfinite(a)):
                raise ValueError(f"NumpyNet.{name} must be a finite ({n},) array, got {a.shape}")
            object.__setattr__(self, name, a)
        if np.any(self.x_gain == 0) or np.any(self.y_gain == 0):
            raise ValueError("NumpyNet.x_gain and y_gain must be non-zero")
        for name, n in (("feature_names", spec.n_in), ("output_names", spec.n_out)):
            names = tuple(str(s) for s in getattr(self, name))
            if names and len(names) != n:
                raise ValueError(f"NumpyNet.{name} must be empty or have {n} entries")
            object.__setattr__(self, name, names)
        object.__setattr__(self, "vehicle", str(self.vehicle))
        object.__setattr__(self, "_blocks", self._fold())
        object.__setattr__(self, "_dense", self._dense_layers())

    def _fold(self):
        """Per layer: ``(blocks, c)`` with ``z = c + Σ_j A_j s_j`` on raw inputs ``s_0 = x``.

        ``x_n = g∘x - (g∘o + 1)``, so a block ``W_x`` on ``x_n`` becomes ``W_x·diag(g)`` on ``x``
        and its constant moves into the bias; the output layer absorbs ``y = (y_n + 1)/g_y + o_y``.
        Each block is stored as ``(A, Aᵀ)``: A for one sample, a contiguous Aᵀ for a batch.
        """
        spec = self.spec
        gx, ox = self.x_gain, self.x_offset
        cascade = spec.kind == "cascade"
        layers = []
        n_layers = len(spec.layer_sizes)
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            if cascade:
                widths = (spec.n_in, *spec.hidden[:i])
            else:
                widths = (spec.n_in if i == 0 else spec.hidden[i - 1],)
            cols = np.cumsum((0, *widths))
            blocks = [w[:, cols[j] : cols[j + 1]] for j in range(len(widths))]
            c = b.copy()
            if cascade or i == 0:  # block 0 acts on the input vector
                c = c - blocks[0] @ (gx * ox + 1.0)
                blocks[0] = blocks[0] * gx
            if i == n_layers - 1:
                blocks = [blk / self.y_gain[:, None] for blk in blocks]
                c = (c + 1.0) / self.y_gain + self.y_offset
            layers.append(
                (
                    tuple((np.ascontiguousarray(a), np.ascontiguousarray(a.T)) for a in blocks),
                    c,
                )
            )
        return tuple(layers)

    def _dense_layers(self):
        """The folded layers as flat arrays for :func:`dense_forward_into`: weights (row-major,
        layer after layer, each acting on ``[x, h_1, …, h_{i-1}]`` with zero columns where a
        feedforward layer does not read), biases, and per layer its size and input width."""
        spec = self.spec
        n_layers = len(spec.layer_sizes)
        widths = [spec.n_in + sum(spec.hidden[:i]) for i in range(n_layers)]
        W, c = [], []
        for i, (blocks, ci) in enumerate(self._blocks):
            A = np.zeros((spec.layer_sizes[i], widths[i]))
            if spec.kind == "cascade":
                starts = [0] + [spec.n_in + sum(spec.hidden[:j]) for j in range(i)]
            else:
                starts = [0 if i == 0 else spec.n_in + sum(spec.hidden[: i - 1])]
            for (a, _), s0 in zip(blocks, starts, strict=True):
                A[:, s0 : s0 + a.shape[1]] = a
            W.append(A.ravel())
            c.append(ci)
        sizes = np.array(spec.layer_sizes, dtype=np.int64)
        return np.concatenate(W), np.concatenate(c), sizes, np.array(widths, dtype=np.int64)

    @property
    def dense(self):
        """(weights, biases, sizes, widths) of :func:`dense_forward_into` (scaling folded in)."""
        return self._dense

    def forward(self, x) -> np.ndarray:
        """Outputs for one sample ``x`` (n_in,) -> (n_out,) or a batch (B, n_in) -> (B, n_out)."""
        x = np.asarray(x, dtype=np.float64)
        if x.ndim == 1 and x.shape[0] == self.spec.n_in:
            return self._forward_one(x)
        if x.ndim == 2 and x.shape[1] == self.spec.n_in:
            return self._forward_batch(x)
        raise ValueError(f"x must have shape ({self.spec.n_in},) or (B, {self.spec.n_in})")

    __call__ = forward

    def _forward_one(self, x):
        # one sample: the compiled kernel the fast engine's step loop calls (one implementation)
        W, c, sizes, widths = self._dense
        out = np.empty(self.spec.n_out)
        dense_forward_into(W, c, sizes, widths, np.ascontiguousarray(x),
                           np.empty(int(widths[-1])), out)  # fmt: skip
        return out

    def _forward_batch(self, x):
        *hidden, (out_blocks, out_c) = self._blocks
        seen = [x]
        for blocks, c in hidden:
            z = c + sum(s @ at for (_, at), s in zip(blocks, seen[-len(blocks) :], strict=True))
            seen.append(np.tanh(z))
        return out_c + sum(s @ at for (_, at), s in zip(out_blocks, seen[-len(out_blocks) :],
                                                       strict=True))  # fmt: skip

    def save(self, path) -> Path:
        """Write the bundle to ``path`` (``.npz``); returns the path written."""
        path = Path(path)
        meta = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "spec": self.spec.to_dict(),
            "feature_names": list(self.feature_names),
            "output_names": list(self.output_names),
            "vehicle": self.vehicle,
        }
        arrays = {f"W{i}": w for i, w in enumerate(self.weights)}
        arrays.update({f"b{i}": b for i, b in enumerate(self.biases)})
        for name in ("x_offset", "x_gain", "y_offset", "y_gain"):
            arrays[name] = getattr(self, name)
        with open(path, "wb") as f:
            np.savez(f, meta=np.array(json.dumps(meta)), **arrays)
        return path

    @classmethod
    def load(cls, path, expected_vehicle=None) -> NumpyNet:
        """Read a bundle written by :meth:`save`.

        Parameters
        ----------
        path : path-like
            The ``.npz`` file.
        expected_vehicle : str or Vehicle, optional
            When given, a bundle trained for another vehicle is refused.

        Raises
        ------
        ValueError
            One line, for a missing, corrupt or truncated file, an unknown format, or a
            vehicle mismatch.
        """
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"FDD weight file not found: {path}")
        try:
            with np.load(path, allow_pickle=False) as data:
                meta = json.loads(str(data["meta"][()]))
                if meta.get("format") != FORMAT:
                    raise ValueError(f"not an {FORMAT} file")
                if meta.get("format_version") != FORMAT_VERSION:
                    raise ValueError(
                        f"format_version {meta.get('format_version')!r}, "
                        f"this library reads {FORMAT_VERSION}"
                    )
                spec = NetworkSpec.from_dict(meta["spec"])
                n_layers = len(spec.layer_sizes)
                net = cls(
                    spec=spec,
                    weights=tuple(data[f"W{i}"] for i in range(n_layers)),
                    biases=tuple(data[f"b{i}"] for i in range(n_layers)),
                    x_offset=data["x_offset"],
                    x_gain=data["x_gain"],
                    y_offset=data["y_offset"],
                    y_gain=data["y_gain"],
                    feature_names=tuple(meta.get("feature_names", ())),
                    output_names=tuple(meta.get("output_names", ())),
                    vehicle=meta.get("vehicle", ""),
                )
        except (OSError, EOFError, KeyError, TypeError, ValueError, zipfile.BadZipFile) as exc:
            reason = " ".join(str(exc).split()) or type(exc).__name__
            raise ValueError(f"FDD weight file {path} is corrupt or unreadable: {reason}") from None
        if expected_vehicle is not None:
            want = getattr(expected_vehicle, "name", expected_vehicle)
            if net.vehicle != want:
                raise ValueError(
                    f"FDD weight file {path} was trained for vehicle {net.vehicle!r}, not {want!r}"
                )
        return net


def export_weights(
    model: Network, *, feature_names=(), output_names=(), vehicle: str = ""
) -> NumpyNet:
    """Freeze a trained torch :class:`Network` into a :class:`NumpyNet` (float64).

    ``vehicle`` may be a name or a :class:`~aerialftc.vehicles.Vehicle`. Needs torch.
    """
    import torch

    from aerialftc.fdd.networks import Network

    if not isinstance(model, Network):
        raise ValueError(f"model must be an aerialftc Network, got {type(model).__name__}")

    def arr(t: torch.Tensor) -> np.ndarray:
        return t.detach().to(torch.float64).cpu().numpy()

    layers = model.core.layers
    return NumpyNet(
        spec=model.spec,
        weights=tuple(arr(layer.weight) for layer in layers),
        biases=tuple(arr(layer.bias) for layer in layers),
        x_offset=arr(model.x_offset),
        x_gain=arr(model.x_gain),
        y_offset=arr(model.y_offset),
        y_gain=arr(model.y_gain),
        feature_names=tuple(feature_names),
        output_names=tuple(output_names),
        vehicle=getattr(vehicle, "name", vehicle),
    )


@loop_njit
def dense_forward_into(W, c, sizes, widths, x, seen, out):
    """One sample through a net's dense layers (:attr:`NumpyNet.dense`; kernel): ``seen``
    (widths[-1],) scratch holds [x, h_1, …]; hidden layers tanh, the output layer linear into
    ``out``. Raw inputs and outputs: the min-max scaling is folded into the weights."""
    n_in = x.shape[0]
    for j in range(n_in):
        seen[j] = x[j]
    w0, c0, pos = 0, 0, n_in
    last = sizes.shape[0] - 1
    for i in range(sizes.shape[0]):
        s, r = sizes[i], widths[i]
        for a in range(s):
            z = 0.0
            for b in range(r):
                z += W[w0 + a * r + b] * seen[b]
            z += c[c0 + a]
            if i < last:
                seen[pos + a] = np.tanh(z)
            else:
                out[a] = z
        w0 += s * r
        c0 += s
        pos += s


@loop_njit
def two_net_forward_into(sysid, fault, cols, x, work, out):
    """One sample through the two-net FDD of Fig 3.3 (kernel): the system-identification net
    ``sysid`` on the features without the accelerations estimates them; the fault net
    ``fault`` maps the residuals (actual − estimated) and the commanded U to f̂_e (``out``).
    ``sysid``, ``fault``: the nets' :attr:`NumpyNet.dense` tuples; ``cols`` the sysid net's
    feature columns, then the 4 acceleration and the 4 control columns
    (:func:`two_net_columns`); ``work`` ≥ n_features + 8 + the two nets' widest ``seen``."""
    n_sys = cols.shape[0] - 8
    x_sys, acc_hat, x_fault = work[0:n_sys], work[n_sys:n_sys + 4], work[n_sys + 4:n_sys + 12]
    seen = work[n_sys + 12:]
    for j in range(n_sys):
        x_sys[j] = x[cols[j]]
    dense_forward_into(sysid[0], sysid[1], sysid[2], sysid[3], x_sys, seen, acc_hat)
    for j in range(4):
        x_fault[j] = x[cols[n_sys + j]] - acc_hat[j]
        x_fault[4 + j] = x[cols[n_sys + 4 + j]]
    dense_forward_into(fault[0], fault[1], fault[2], fault[3], x_fault, seen, out)


def two_net_columns(sysid_columns, accel_columns, control_columns) -> np.ndarray:
    """The ``cols`` of :func:`two_net_forward_into`: sysid features, accelerations, U."""
    return np.ascontiguousarray(np.concatenate([np.asarray(c, dtype=np.int64).ravel() for c in (
        sysid_columns, accel_columns, control_columns)]))  # fmt: skip


def two_net_work_size(sysid: NumpyNet, fault: NumpyNet, n_features: int) -> int:
    """Floats of ``work`` :func:`two_net_forward_into` needs."""
    return n_features + 8 + int(max(sysid.dense[3][-1], fault.dense[3][-1]))


def ema_filter(prev, x, alpha):
    """Exponential moving average ``y = α·x + (1 - α)·prev`` (Ch 3.2.3 output smoothing).

    ``alpha`` in (0, 1]: 1 passes ``x`` through, small values smooth more. Works elementwise on
    arrays with any leading batch axes.
    """
    alpha_arr = np.asarray(alpha, dtype=float)
    if not np.all((alpha_arr > 0) & (alpha_arr <= 1)):
        raise ValueError(f"alpha must lie in (0, 1], got {alpha!r}")
    prev = np.asarray(prev, dtype=float)
    x = np.asarray(x, dtype=float)
    return alpha_arr * x + (1.0 - alpha_arr) * prev


def clip_effectiveness(f_e, floor: float = EFFECTIVENESS_FLOOR):
    """Clip estimated remaining effectiveness to ``[floor, 1]``, the 0 < f_e ≤ 1 of eq 3.1."""
    if not (0 < floor <= 1):
        raise ValueError(f"floor must lie in (0, 1], got {floor!r}")
    return np.clip(np.asarray(f_e, dtype=float), floor, 1.0)
