"""Training data for the neural FDD: its features, targets and the dataset file.

The flights that make the data are generated and flown in :mod:`aerialftc.fdd.generate`, a floor
above the diagrams (this module sits below them: :class:`~aerialftc.fdd.system.NeuralFdd`, part
of the flight diagram, uses its features).

Features (Ch 3.2.3, 7.4.3): roll, pitch, yaw angles, their rates and angular accelerations, the
Z acceleration, the previous step's control inputs U1..U4 and the arm state (q, q̇), in that
order (:func:`feature_names`). Targets: each rotor's remaining effectiveness f_e (log signal
``effectiveness``).

The control feature is the U the rotors were *commanded*: the SMC's desired U mapped through the
fault compensator and the mixer's speed limits, U_cmd = M·clip(ω/f̂)² with ω² = M⁻¹U (eq 2.47,
3.1); in the Crazyflie firmware structure (a log with ``command``) the U its commands give
through the power distribution divided by f̂ (7.1), the PWM map (2.86) and 2.47 (Fig 7.3), and
the target is the PWM factor its faults set. In the passive flights that make the data f̂ = 1
and U_cmd is the SMC's U up to the speed limits; in the loop it keeps the net's input meaning
the same once the compensator acts (with the SMC's raw U the net would see a healthy-looking
vehicle as soon as its estimate is right and unlearn the fault).

A dataset is saved as ``.npz`` (arrays and a JSON string, no pickles) with the TOML text of
every generating scenario and the seeds.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aerialftc.frames import POSE, POSE_ACCEL, POSE_RATE, STATE_SIZE
from aerialftc.scenario import Scenario, scenario_from_mapping
from aerialftc.systems.rotors import inverse_mix, mix
from aerialftc.vehicles import Vehicle

DATA_FORMAT = "aerialftc-fdd-dataset"
DATA_FORMAT_VERSION = 1
ATTITUDE = slice(3, 6)  # φ, θ, ψ inside POSE
Z_ACCEL = POSE_ACCEL.start + 2
ACCEL_NAMES = ("Z_acc", "roll_acc", "pitch_acc", "yaw_acc")


def feature_names(vehicle: Vehicle) -> tuple[str, ...]:
    """Names of the FDD features for ``vehicle`` (14 + 2·n_arm)."""
    names = ["roll", "pitch", "yaw", "roll_rate", "pitch_rate", "yaw_rate"]
    names += ["roll_acc", "pitch_acc", "yaw_acc", "Z_acc", "U1", "U2", "U3", "U4"]
    n = vehicle.arm.n_dof if vehicle.arm is not None else 0
    names += [f"q{i + 1}" for i in range(n)] + [f"q{i + 1}_rate" for i in range(n)]
    return tuple(names)


# column indices of the feature vector (fixed by feature_names)
ACCEL_COLUMNS = (9, 6, 7, 8)  # Z, roll, pitch, yaw accelerations (system-identification targets)
CONTROL_COLUMNS = slice(10, 14)


def commanded_control(U, vehicle: Vehicle, f_hat=None) -> np.ndarray:
    """U the rotors are commanded, M·clip(ω/f̂)² (eq 2.47, 3.1); batched (..., 4)."""
    omega, _ = inverse_mix(U, vehicle, f_hat)
    return mix(omega, vehicle)


def fdd_features(state, control_prev, arm_state=None) -> np.ndarray:
    """Feature vectors from the measured ``state`` (..., 21), previous U (..., 4), arm (..., 2n).

    Order as :func:`feature_names`: φ, θ, ψ | rates | angular accelerations | Z̈ | U1..U4 | arm.
    """
    state = np.asarray(state, dtype=float)
    if state.shape[-1] != STATE_SIZE:
        raise ValueError(f"state must have {STATE_SIZE} columns, got shape {state.shape}")
    parts = [
        state[..., POSE][..., ATTITUDE],
        state[..., POSE_RATE][..., ATTITUDE],
        state[..., POSE_ACCEL][..., ATTITUDE],
        state[..., Z_ACCEL : Z_ACCEL + 1],
        np.asarray(control_prev, dtype=float),
    ]
    if arm_state is not None and np.shape(arm_state)[-1] > 0:
        parts.append(np.asarray(arm_state, dtype=float))
    return np.concatenate(parts, axis=-1)


def log_features(log, vehicle: Vehicle) -> tuple[np.ndarray, np.ndarray]:
    """``(X, Y)`` for every control step of a passive flight log: features and f_e (N, 4).

    The control of step k is the commanded U logged at step k − 1 (the FDD's held previous
    control; the first step uses its own), exactly what :class:`~aerialftc.fdd.system.NeuralFdd`
    sees in the loop.
    """
    sig = log.signals
    state = sig.get("measured_state", sig["state"])
    if "command" in sig:  # the Crazyflie structure (Fig 7.3): commands → 7.1 (÷ f̂) → 2.86 → 2.47
        from aerialftc.systems.crazyflie import command_to_control

        u = command_to_control(sig["command"], vehicle, sig.get("effectiveness_estimate"))
    else:
        u = commanded_control(sig["control"], vehicle, sig.get("effectiveness_estimate"))
    u_prev = np.concatenate([u[:1], u[:-1]], axis=0)
    arm = sig.get("arm_state") if vehicle.arm is not None else None
    return fdd_features(state, u_prev, arm), np.asarray(sig["effectiveness"], dtype=float)


def longest_run(mask, t) -> float:
    """Longest time span (s) over which ``mask`` holds on consecutive samples at times ``t``."""
    mask = np.asarray(mask, bool)
    best, start = 0.0, None
    for k, m in enumerate(mask):
        if m and start is None:
            start = k
        if start is not None and (not m or k == len(mask) - 1):
            end = k if m else k - 1
            best = max(best, float(t[end] - t[start]))
            start = None
    return best


@dataclass(frozen=True)
class FddDataset:
    """Features ``X`` (N, n), targets ``Y`` (N, 4) and where each row came from.

    ``flight`` (N,) indexes ``scenarios`` (TOML text) and ``seeds``; ``t`` (N,) is the time in
    its flight. ``fault_rotor`` / ``fault_loss`` / ``fault_t`` (n_flights,) describe each flight's
    fault (rotor 0, loss 0, t = inf for a fault-free flight). ``status`` per flight.
    """

    X: np.ndarray
    Y: np.ndarray
    flight: np.ndarray
    t: np.ndarray
    feature_names: tuple[str, ...]
    vehicle: str
    scenarios: tuple[str, ...]
    seeds: tuple[int, ...]
    fault_rotor: np.ndarray
    fault_loss: np.ndarray
    fault_t: np.ndarray
    status: tuple[str, ...]
    stride: int = 1

    @property
    def n_flights(self) -> int:
        return len(self.scenarios)

    def flight_rows(self, i: int) -> np.ndarray:
        return np.flatnonzero(self.flight == i)

    def save(self, path) -> Path:
        path = Path(path)
        meta = {
            "format": DATA_FORMAT,
            "format_version": DATA_FORMAT_VERSION,
            "feature_names": list(self.feature_names),
            "vehicle": self.vehicle,
            "scenarios": list(self.scenarios),
            "seeds": list(self.seeds),
            "status": list(self.status),
            "stride": self.stride,
        }
        with open(path, "wb") as f:
            np.savez_compressed(
                f,
                meta=np.array(json.dumps(meta)),
                X=self.X,
                Y=self.Y,
                flight=self.flight,
                t=self.t,
                fault_rotor=self.fault_rotor,
                fault_loss=self.fault_loss,
                fault_t=self.fault_t,
            )
        return path

    @classmethod
    def load(cls, path) -> FddDataset:
        """Read a dataset written by :meth:`save`; one-line ValueError if unreadable."""
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"FDD dataset not found: {path}")
        try:
            with np.load(path, allow_pickle=False) as d:
                meta = json.loads(str(d["meta"][()]))
                if meta.get("format") != DATA_FORMAT:
                    raise ValueError(f"not an {DATA_FORMAT} file")
                return cls(
                    X=d["X"],
                    Y=d["Y"],
                    flight=d["flight"],
                    t=d["t"],
                    feature_names=tuple(meta["feature_names"]),
                    vehicle=meta["vehicle"],
                    scenarios=tuple(meta["scenarios"]),
                    seeds=tuple(int(s) for s in meta["seeds"]),
                    fault_rotor=d["fault_rotor"],
                    fault_loss=d["fault_loss"],
                    fault_t=d["fault_t"],
                    status=tuple(meta["status"]),
                    stride=int(meta.get("stride", 1)),
                )
        except (OSError, EOFError, KeyError, TypeError, ValueError, zipfile.BadZipFile) as exc:
            reason = " ".join(str(exc).split()) or type(exc).__name__
            raise ValueError(f"FDD dataset {path} is corrupt or unreadable: {reason}") from None

    def scenario(self, i: int) -> Scenario:
        """The generating scenario of flight ``i``, parsed back from its TOML."""
        import tomllib

        return scenario_from_mapping(tomllib.loads(self.scenarios[i]), source=f"flight {i}")
