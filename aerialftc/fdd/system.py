"""The neural FDD unit (Ch 3.2.3, Figs 3.3-3.5): model bundles and the ``NeuralFdd`` LeafSystem.

Three structures estimate the four rotors' remaining effectiveness f̂_e from the features of
:mod:`aerialftc.fdd.data`:

* ``"two_net"`` (Fig 3.3): a system-identification net maps the features without the
  accelerations to the estimated accelerations (Z̈, φ̈, θ̈, ψ̈); a fault net maps the residuals
  actual − estimated, with the commanded U1..U4, to f̂_e (4 outputs).
* ``"one_net"`` (Fig 3.4): one net, features → f̂_e (4 outputs).
* ``"bank"`` (Fig 3.5): four single-output nets, one per rotor. For in-loop speed the bank is
  merged into one equivalent net with block-structured weights (:func:`merge_bank`); it computes
  exactly what the four nets compute.

The raw outputs pass an exponential moving average (state) and are clipped to (0, 1] (eq 3.1).

``NeuralFdd`` input ports: ``state`` (21, measured), ``control`` (4, the SMC's desired U; in
the Crazyflie firmware structure, ``structure="crazyflie"``, the port is ``command``: cmd_Z,
cmd_φ, cmd_θ, cmd_ψ), ``arm_state`` (2n, only for a vehicle with an arm). Output port
``effectiveness_estimate`` (4). Discrete state, updated every control period: the EMA (4) and
the previous step's commanded U (4) — the desired U through the compensator and the mixer limits
(see :mod:`aerialftc.fdd.data`); in the Crazyflie structure the U the commands give through the
power distribution divided by f̂ (7.1), the PWM map (2.86) and 2.47, as Fig 7.3 feeds its FDD.
With a total-loss detector in the model (``FddModel.detector``, :mod:`aerialftc.fdd.total_loss`)
the state also holds its counts (4) and latch flags (4); once it latches, the lost rotor's EMA
is 0 (estimate: the 1e-3 floor, as the perfect FDD's for a total loss) and the whole state is
held. A model records the structure its data was flown in (``info["structure"]``, absent: the
six-DoF one) and flies only there: the two estimate different factors (a rotor's speed, 2.48, or its
desired PWM, 7.3).

A bundle is one ``.npz`` of arrays plus a JSON string; :func:`load_model` refuses a missing,
corrupt or truncated file, an unknown format, an array with a NaN or infinite value (naming
the file and the array), or a bundle for another vehicle, or whose ``feature_names`` are not
the features the vehicle feeds in their order (:func:`aerialftc.fdd.data.feature_names`), with
a one-line ValueError.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from aerialftc.fdd.data import (
    ACCEL_COLUMNS,
    CONTROL_COLUMNS,
    commanded_control,
    fdd_features,
    feature_names,
)
from aerialftc.fdd.inference import (
    EFFECTIVENESS_FLOOR,
    NumpyNet,
    clip_effectiveness,
    two_net_columns,
    two_net_forward_into,
    two_net_work_size,
)
from aerialftc.fdd.spec import NetworkSpec
from aerialftc.fdd.total_loss import (
    DETECTOR_STATE,
    TotalLossDetector,
    any_latched,
    total_loss_update_into,
)
from aerialftc.frames import STATE_SIZE
from aerialftc.vehicles import GRAVITY

MODEL_FORMAT = "aerialftc-fdd-model"
MODEL_FORMAT_VERSION = 1
from aerialftc.fdd import STRUCTURES  # noqa: E402

NET_ROLES = {"two_net": ("sysid", "fault"), "one_net": ("fault",), "bank": ("r1", "r2", "r3", "r4")}
DEFAULT_ALPHA = 0.02  # EMA weight per 2 ms step: time constant ≈ 0.1 s
DETECTOR_ROLE = "total"  # the total-loss detector's arrays in a bundle


def sysid_columns(n_features: int) -> np.ndarray:
    """Feature columns fed to the system-identification net: all but the accelerations."""
    return np.array([c for c in range(n_features) if c not in ACCEL_COLUMNS])


def fault_net_inputs(features, acc_hat) -> np.ndarray:
    """Inputs of the Fig 3.3 fault net: residuals actual − estimated accelerations, then U."""
    x = np.asarray(features, dtype=float)
    residual = x[..., list(ACCEL_COLUMNS)] - acc_hat
    return np.concatenate([residual, x[..., CONTROL_COLUMNS]], axis=-1)


def merge_bank(nets) -> NumpyNet:
    """One net computing the outputs of a bank of single-output nets of one architecture.

    Layer ``i`` of the merged net stacks the nets' neurons; its weights are zero between
    different nets' neurons, so each output equals its own net's. The nets must share the input
    scaling (train them on the same inputs).
    """
    nets = tuple(nets)
    spec0 = nets[0].spec
    for n in nets:
        if n.spec.kind != spec0.kind or n.spec.hidden != spec0.hidden or n.spec.n_in != spec0.n_in:
            raise ValueError("merge_bank needs nets of one architecture")
        if not (np.array_equal(n.x_offset, nets[0].x_offset)
                and np.array_equal(n.x_gain, nets[0].x_gain)):  # fmt: skip
            raise ValueError("merge_bank needs nets with the same input scaling")
    k = len(nets)
    outs = [n.spec.n_out for n in nets]
    spec = NetworkSpec(spec0.kind, spec0.n_in, tuple(k * h for h in spec0.hidden), sum(outs))
    sizes = [(*spec0.hidden, o) for o in outs]  # per net, per layer
    weights, biases = [], []
    for i in range(len(spec0.hidden) + 1):
        # column blocks acted on by layer i: x (shared) and/or earlier hidden layers (stacked)
        if spec0.kind == "cascade":
            src = [None, *range(i)]
        else:
            src = [None] if i == 0 else [i - 1]
        rows = []
        for j, n in enumerate(nets):
            w = n.weights[i]
            col0, parts = 0, []
            for s in src:
                width = spec0.n_in if s is None else spec0.hidden[s]
                blk = w[:, col0 : col0 + width]
                col0 += width
                if s is None:
                    parts.append(blk)
                else:
                    z = [np.zeros((w.shape[0], width)) for _ in nets]
                    z[j] = blk
                    parts.append(np.hstack(z))
            rows.append(np.hstack(parts))
        weights.append(np.vstack(rows))
        biases.append(np.concatenate([n.biases[i] for n in nets]))
    del sizes
    return NumpyNet(
        spec=spec,
        weights=tuple(weights),
        biases=tuple(biases),
        x_offset=nets[0].x_offset,
        x_gain=nets[0].x_gain,
        y_offset=np.concatenate([n.y_offset for n in nets]),
        y_gain=np.concatenate([n.y_gain for n in nets]),
        feature_names=nets[0].feature_names,
        output_names=tuple(s for n in nets for s in n.output_names),
        vehicle=nets[0].vehicle,
    )


@dataclass(frozen=True)
class FddModel:
    """A trained FDD unit: its structure, its nets by role, and the output filter.

    ``nets`` maps roles to nets: ``two_net`` → ``sysid``, ``fault``; ``one_net`` → ``fault``;
    ``bank`` → ``r1``..``r4``. ``alpha`` is the EMA weight per ``period`` seconds.
    ``info`` is free-form provenance (network kind, algorithm, dataset, command).
    ``detector``: the total-loss detector beside the nets (:mod:`aerialftc.fdd.total_loss`),
    or None (the estimate alone, as before issue 28).
    """

    structure: str
    nets: dict
    vehicle: str
    feature_names: tuple[str, ...]
    alpha: float = DEFAULT_ALPHA
    period: float = 0.002
    info: dict = field(default_factory=dict)
    detector: TotalLossDetector | None = None
    _merged: NumpyNet | None = field(init=False, repr=False, compare=False, default=None)

    def __post_init__(self):
        if self.structure not in STRUCTURES:
            raise ValueError(f"FddModel.structure must be one of {STRUCTURES}, "
                             f"got {self.structure!r}")  # fmt: skip
        roles = NET_ROLES[self.structure]
        if set(self.nets) != set(roles):
            raise ValueError(f"FddModel.nets for {self.structure!r} must be {roles}")
        if not (0 < self.alpha <= 1) or not self.period > 0:
            raise ValueError("FddModel.alpha must lie in (0, 1] and period be positive")
        n_f = len(self.feature_names)
        want_in = {"sysid": n_f - len(ACCEL_COLUMNS), "fault": n_f, "r1": n_f}
        if self.structure == "two_net":
            want_in["fault"] = len(ACCEL_COLUMNS) + 4
        want_out = {"sysid": len(ACCEL_COLUMNS), "fault": 4}
        for role in roles:
            spec = self.nets[role].spec
            n_in, n_out = want_in.get(role, n_f), want_out.get(role, 1)
            if spec.n_in != n_in or spec.n_out != n_out:
                raise ValueError(f"FddModel.nets[{role!r}] must map {n_in} -> {n_out}, "
                                 f"got {spec.n_in} -> {spec.n_out}")  # fmt: skip
        det = self.detector
        if det is not None:
            if not isinstance(det, TotalLossDetector):
                raise ValueError(f"FddModel.detector must be a TotalLossDetector, got "
                                 f"{type(det).__name__}")  # fmt: skip
            if det.net.spec.n_in != n_f:
                raise ValueError(f"FddModel.detector must take the {n_f} features, got "
                                 f"{det.net.spec.n_in}")  # fmt: skip
        merged = None
        if self.structure == "bank":
            try:
                merged = merge_bank(self.nets[r] for r in roles)
            except ValueError:
                merged = None
        object.__setattr__(self, "_merged", merged)
        object.__setattr__(self, "feature_names", tuple(self.feature_names))

    @property
    def n_features(self) -> int:
        return len(self.feature_names)

    def raw_estimate(self, features) -> np.ndarray:
        """Unfiltered f̂_e for features (n,) → (4,) or (B, n) → (B, 4)."""
        x = np.asarray(features, dtype=float)
        if self.structure == "one_net":
            return self.nets["fault"].forward(x)
        if self.structure == "bank":
            if self._merged is not None:
                return self._merged.forward(x)
            return np.concatenate([self.nets[r].forward(x) for r in NET_ROLES["bank"]], axis=-1)
        if x.ndim == 1 and x.shape[0] == self.n_features:  # one sample: the engine's kernel
            sysid, fault, cols, size = self.two_net_arrays()
            out = np.empty(4)
            two_net_forward_into(sysid, fault, cols, np.ascontiguousarray(x), np.empty(size), out)
            return out
        acc_hat = self.nets["sysid"].forward(x[..., sysid_columns(x.shape[-1])])
        return self.nets["fault"].forward(fault_net_inputs(x, acc_hat))

    def two_net_arrays(self):
        """(sysid dense, fault dense, columns, work size) of :func:`aerialftc.fdd.inference.
        two_net_forward_into` for a ``two_net`` model."""
        if self.structure != "two_net":
            raise ValueError(f"two_net_arrays: the model is {self.structure}, not two_net")
        sysid, fault = self.nets["sysid"], self.nets["fault"]
        cols = two_net_columns(sysid_columns(self.n_features), ACCEL_COLUMNS,
                               np.arange(self.n_features)[CONTROL_COLUMNS])  # fmt: skip
        return sysid.dense, fault.dense, cols, two_net_work_size(sysid, fault, self.n_features)

    def single_net(self) -> NumpyNet | None:
        """The one net computing :meth:`raw_estimate` in a single pass (``one_net``'s, or the
        bank merged), or None (``two_net``, or a bank that does not merge)."""
        if self.structure == "one_net":
            return self.nets["fault"]
        return self._merged if self.structure == "bank" else None

    def alpha_for(self, period: float) -> float:
        """EMA weight giving the same time constant at another update period."""
        return float(1.0 - (1.0 - self.alpha) ** (period / self.period))

    def save(self, path) -> Path:
        path = Path(path)
        meta = {
            "format": MODEL_FORMAT,
            "format_version": MODEL_FORMAT_VERSION,
            "structure": self.structure,
            "vehicle": self.vehicle,
            "feature_names": list(self.feature_names),
            "alpha": self.alpha,
            "period": self.period,
            "info": self.info,
            "nets": {},
        }
        arrays = {}
        for role, net in self.nets.items():
            meta["nets"][role] = {
                "spec": net.spec.to_dict(),
                "feature_names": list(net.feature_names),
                "output_names": list(net.output_names),
            }
            arrays.update(_net_arrays(role, net))
        if self.detector is not None:
            d = self.detector
            meta["detector"] = {"spec": d.net.spec.to_dict(), "threshold": d.threshold,
                                "confirm": d.confirm, "info": d.info}  # fmt: skip
            arrays.update(_net_arrays(DETECTOR_ROLE, d.net))
        with open(path, "wb") as f:
            np.savez(f, meta=np.array(json.dumps(meta)), **arrays)
        return path


def check_features(model: FddModel, vehicle, where: str = "FDD model") -> None:
    """ValueError (one line) unless ``model`` takes the features ``vehicle`` feeds, in the order
    it feeds them (:func:`aerialftc.fdd.data.feature_names`): a model trained on other
    features, or on the same ones in another order, would fly on numbers it never saw."""
    want = feature_names(vehicle)
    got = tuple(model.feature_names)
    if got == want:
        return
    if len(got) != len(want):
        raise ValueError(f"{where} takes {len(got)} features, the vehicle gives {len(want)}")
    k = next(i for i, (a, b) in enumerate(zip(got, want, strict=True)) if a != b)
    raise ValueError(
        f"{where} takes feature {k} as {got[k]!r}, but {vehicle.name} feeds {want[k]!r} there "
        f"(features: {', '.join(want)})"
    )


class _NonFinite(ValueError):
    """An array of a model file holds a NaN or infinite value (named as such, not as a
    corrupt file)."""


def _check_finite(d, path: Path) -> None:
    """_NonFinite naming ``path`` and the first array of ``d`` with a NaN or infinite value."""
    for key in d.files:
        a = d[key]
        if key != "meta" and a.dtype.kind in "fc" and not np.all(np.isfinite(a)):
            raise _NonFinite(f"FDD model file {path}: array {key!r} holds "
                             f"{a[~np.isfinite(a)].flat[0]} (weights, biases and scalings must "
                             "be finite)")  # fmt: skip


def _net_arrays(role: str, net: NumpyNet) -> dict:
    """The arrays of ``net`` in a bundle, under ``role.``."""
    arrays = {}
    for i, (w, b) in enumerate(zip(net.weights, net.biases, strict=True)):
        arrays[f"{role}.W{i}"] = w
        arrays[f"{role}.b{i}"] = b
    for name in ("x_offset", "x_gain", "y_offset", "y_gain"):
        arrays[f"{role}.{name}"] = getattr(net, name)
    return arrays


def _load_net(d, role: str, m: dict, meta: dict) -> NumpyNet:
    """The net ``role`` of an open bundle ``d`` (``m`` its metadata)."""
    spec = NetworkSpec.from_dict(m["spec"])
    n_layers = len(spec.layer_sizes)
    return NumpyNet(
        spec=spec,
        weights=tuple(d[f"{role}.W{i}"] for i in range(n_layers)),
        biases=tuple(d[f"{role}.b{i}"] for i in range(n_layers)),
        x_offset=d[f"{role}.x_offset"],
        x_gain=d[f"{role}.x_gain"],
        y_offset=d[f"{role}.y_offset"],
        y_gain=d[f"{role}.y_gain"],
        feature_names=tuple(m.get("feature_names", ())),
        output_names=tuple(m.get("output_names", ())),
        vehicle=meta.get("vehicle", ""),
    )


def load_model(path, expected_vehicle=None) -> FddModel:
    """Read an FDD model bundle; one-line ValueError for a bad file, a non-finite array, another
    vehicle, or (``expected_vehicle`` a :class:`~aerialftc.vehicles.Vehicle` or its name)
    features other than those the vehicle feeds (:func:`check_features`)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"FDD model file not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as d:
            meta = json.loads(str(d["meta"][()]))
            _check_finite(d, path)  # before the nets are built from the arrays
            if meta.get("format") != MODEL_FORMAT:
                raise ValueError(f"not an {MODEL_FORMAT} file")
            if meta.get("format_version") != MODEL_FORMAT_VERSION:
                raise ValueError(f"format_version {meta.get('format_version')!r}, "
                                 f"this library reads {MODEL_FORMAT_VERSION}")  # fmt: skip
            nets = {role: _load_net(d, role, m, meta) for role, m in meta["nets"].items()}
            detector = None
            if "detector" in meta:
                m = meta["detector"]
                detector = TotalLossDetector(
                    net=_load_net(d, DETECTOR_ROLE, m, meta),
                    threshold=float(m["threshold"]),
                    confirm=m["confirm"],
                    info=dict(m.get("info", {})),
                )
            model = FddModel(
                structure=meta["structure"],
                nets=nets,
                vehicle=str(meta["vehicle"]),
                feature_names=tuple(meta["feature_names"]),
                alpha=float(meta["alpha"]),
                period=float(meta["period"]),
                info=dict(meta.get("info", {})),
                detector=detector,
            )
    except _NonFinite as exc:
        raise ValueError(str(exc)) from None
    except (OSError, EOFError, KeyError, TypeError, ValueError, zipfile.BadZipFile) as exc:
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise ValueError(f"FDD model file {path} is corrupt or unreadable: {reason}") from None
    if expected_vehicle is not None:
        want = getattr(expected_vehicle, "name", expected_vehicle)
        if model.vehicle != want:
            raise ValueError(
                f"FDD model file {path} was trained for vehicle {model.vehicle!r}, not {want!r}"
            )
        if isinstance(expected_vehicle, str):
            from aerialftc.vehicles import vehicle_by_name

            expected_vehicle = vehicle_by_name(expected_vehicle)
        check_features(model, expected_vehicle, f"FDD model file {path}")
    return model


def shipped_model_path(vehicle) -> Path:
    """Path of the model shipped for ``vehicle`` (may not exist)."""
    name = getattr(vehicle, "name", vehicle)
    return Path(str(resources.files("aerialftc.fdd") / "models" / f"{name.lower()}.npz"))


def model_structure(model: FddModel) -> str:
    """The control structure the model's data was flown in: ``info["structure"]``, else the
    six-DoF one (models older than the Crazyflie structure)."""
    return str(model.info.get("structure", "six_dof"))


def filter_estimates(raw, alpha, initial=1.0) -> np.ndarray:
    """EMA of a sequence of raw estimates (N, 4) from ``initial``, then clipped (0, 1] (batch).

    Row k is what the loop outputs after update k: y_k = α·x_k + (1 − α)·y_{k−1}, y_{−1} = 1.
    """
    from scipy.signal import lfilter

    raw = np.asarray(raw, dtype=float)
    zi = np.full((1, raw.shape[1]), (1.0 - alpha) * initial)
    y, _ = lfilter([alpha], [1.0, -(1.0 - alpha)], raw, axis=0, zi=zi)
    return clip_effectiveness(y)


class NeuralFdd(LeafSystem):
    """The neural FDD block of the active FTC (Fig 3.2); see the module docstring for ports."""

    def __init__(self, model: FddModel, vehicle, *, period: float = 0.002,
                 structure: str = "six_dof"):  # fmt: skip
        super().__init__()
        if not isinstance(model, FddModel):
            raise ValueError(f"model must be an FddModel, got {type(model).__name__}")
        if model.vehicle != vehicle.name:
            raise ValueError(f"FDD model is for vehicle {model.vehicle!r}, not {vehicle.name!r}")
        if not period > 0:
            raise ValueError(f"period must be positive, got {period!r}")
        n_arm = 2 * vehicle.arm.n_dof if vehicle.arm is not None else 0
        check_features(model, vehicle)
        if model_structure(model) != structure:
            raise ValueError(f"the {model.vehicle} FDD model was trained in the "
                             f"{model_structure(model)} structure, not {structure}: fly "
                             f"--fdd perfect, or set [fdd] model to one trained in {structure} "
                             f"(aerialftc fdd generate, then fdd train)")  # fmt: skip
        self._model = model
        self._vehicle = vehicle
        self._alpha = model.alpha_for(period)
        self._commanded = commanded_control
        control_port = "control"
        if structure == "crazyflie":  # Fig 7.3: commands → 7.1 (÷ f̂) → 2.86 → 2.47
            from aerialftc.systems.crazyflie import command_to_control

            self._commanded = command_to_control
            control_port = "command"
        self._state_in = self.DeclareVectorInputPort("state", STATE_SIZE)
        self._control = self.DeclareVectorInputPort(control_port, 4)
        self._arm = self.DeclareVectorInputPort("arm_state", n_arm) if n_arm else None
        x0 = np.concatenate([np.ones(4), [vehicle.mass * GRAVITY, 0.0, 0.0, 0.0]])  # hover U
        det = model.detector
        if det is not None:  # the total-loss detector's counts and latch flags, from 0
            x0 = np.concatenate([x0, np.zeros(DETECTOR_STATE)])
            self._det = (*det.net.dense, det.params)
            self._det_work = (np.empty(int(det.net.dense[3][-1])), np.empty(4))
        self._xd = self.DeclareDiscreteState(BasicVector(x0))  # [EMA (4), previous U_cmd (4)]
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort(
            "effectiveness_estimate",
            4,
            self._calc_output,
            prerequisites_of_calc={self.discrete_state_ticket(self._xd)},
        )

    @classmethod
    def from_scenario(cls, scenario) -> NeuralFdd:
        """The block for ``scenario``: its ``fdd_model`` file, or the vehicle's shipped model."""
        v = scenario.vehicle
        path = cls.model_path(scenario)
        if not scenario.fdd_model and not path.is_file():
            raise ValueError(f"no shipped FDD model for vehicle {v.name}; train one with "
                             f"'aerialftc fdd train' and set fdd.model")  # fmt: skip
        return cls(
            load_model(path, expected_vehicle=v),
            v,
            period=scenario.control_period,
            structure=scenario.structure,
        )

    @staticmethod
    def model_path(scenario) -> Path:
        """The model file ``scenario`` flies: its ``fdd_model``, or the vehicle's shipped one."""
        if scenario.fdd_model:
            return Path(scenario.fdd_model)
        return shipped_model_path(scenario.vehicle)

    @property
    def model(self) -> FddModel:
        return self._model

    def _calc_output(self, context, output):
        ema = context.get_discrete_state(self._xd).get_value()[:4]
        output.SetFromVector(np.clip(ema, EFFECTIVENESS_FLOOR, 1.0))

    def _update(self, context, discrete_state):
        xd = context.get_discrete_state(self._xd).get_value()
        ema, u_prev = xd[:4], xd[4:8]
        if self._model.detector is not None and any_latched(xd[8:]):
            # a total loss diagnosed: the state is held (aerialftc.fdd.total_loss)
            discrete_state.get_mutable_vector(self._xd).set_value(xd)
            return
        arm = self._arm.Eval(context) if self._arm is not None else None
        x = fdd_features(self._state_in.Eval(context), u_prev, arm)
        raw = self._model.raw_estimate(x)
        f_hat = np.clip(ema, EFFECTIVENESS_FLOOR, 1.0)  # what the compensator uses now
        u_cmd = self._commanded(self._control.Eval(context), self._vehicle, f_hat)
        new = np.empty(xd.size)
        new[:4] = self._alpha * raw + (1.0 - self._alpha) * ema  # EMA (Ch 3.2.3)
        new[4:8] = u_cmd
        if self._model.detector is not None:  # the total-loss rule, on the same features
            new[8:] = xd[8:]
            W, c, sizes, widths, par = self._det
            lost = total_loss_update_into(W, c, sizes, widths, par, np.ascontiguousarray(x),
                                          *self._det_work, new[8:])  # fmt: skip
            if lost >= 0:
                new[lost] = 0.0  # its estimate: clip(0) = the floor, latched
        discrete_state.get_mutable_vector(self._xd).set_value(new)
