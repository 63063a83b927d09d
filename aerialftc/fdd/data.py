"""Training data for the neural FDD: simulated flights with a random single-rotor fault.

Each flight is a short scenario derived from a base scenario with :meth:`Scenario.replace`: a
hover or a manoeuvre to random waypoints near the start (random heading), optionally an arm
extend-and-retract cycle, a controller drawn from a list, and a loss-of-effectiveness fault of a
random rotor, of a random size, at a random time (2.48). It is flown with
:func:`aerialftc.diagrams.flight.simulate` (passive FTC) and every ``stride``-th control step is
kept.

Features (Ch 3.2.3, 7.4.3): roll, pitch, yaw angles, their rates and angular accelerations, the
Z acceleration, the previous step's control inputs U1..U4 and the arm state (q, q̇), in that
order (:func:`feature_names`). Targets: each rotor's remaining effectiveness f_e (log signal
``effectiveness``).

The control feature is the U the rotors were *commanded*: the SMC's desired U mapped through the
fault compensator and the mixer's speed limits, U_cmd = M·clip(ω/f̂)² with ω² = M⁻¹U (eq 2.47,
3.1). In the passive flights that make the data f̂ = 1 and U_cmd is the SMC's U up to the speed
limits; in the loop it keeps the net's input meaning the same once the compensator acts (with the
SMC's raw U the net would see a healthy-looking vehicle as soon as its estimate is right and
unlearn the fault).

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
from aerialftc.scenario import ArmCycle, Mission, Scenario, scenario_from_mapping
from aerialftc.systems.rotors import RotorFault, inverse_mix, mix
from aerialftc.vehicles import Vehicle

DATA_FORMAT = "aerialftc-fdd-dataset"
DATA_FORMAT_VERSION = 1
DEFAULT_CONTROLLERS = ("ISMC_h", "AISMC_ph", "AISMC_rh")
ATTITUDE = slice(3, 6)  # φ, θ, ψ inside POSE
Z_ACCEL = POSE_ACCEL.start + 2
MAX_LOSS = 0.3  # LARGE_AM: above ~0.3 the faulty rotor saturates at ω_max and flights diverge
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
    u = commanded_control(sig["control"], vehicle, sig.get("effectiveness_estimate"))
    u_prev = np.concatenate([u[:1], u[:-1]], axis=0)
    arm = sig.get("arm_state") if vehicle.arm is not None else None
    return fdd_features(state, u_prev, arm), np.asarray(sig["effectiveness"], dtype=float)


def random_flight(
    base: Scenario,
    rng: np.random.Generator,
    *,
    duration: float = 4.0,
    controllers=DEFAULT_CONTROLLERS,
    fault_free: bool = False,
    max_loss: float = MAX_LOSS,
    seed: int = 0,
    name: str = "fdd-flight",
) -> Scenario:
    """One random flight derived from ``base`` (hover, manoeuvre and/or arm cycle, one fault)."""
    if not duration > 1.0:
        raise ValueError(f"duration must exceed 1 s, got {duration!r}")
    if not 0.0 <= max_loss < 1.0:
        raise ValueError(f"max_loss must lie in [0, 1), got {max_loss!r}")
    x0, y0 = rng.uniform(-2.0, 2.0, 2)
    z0 = rng.uniform(1.5, 3.0)
    psi0 = rng.uniform(-np.pi, np.pi)
    start = [0.0, x0, y0, z0, psi0]
    kind = rng.choice(("hover", "manoeuvre", "manoeuvre"))
    if kind == "hover":
        wp = np.array([start, [duration, x0, y0, z0, psi0]])
    else:
        t1 = rng.uniform(0.35, 0.65) * duration
        dx, dy = rng.uniform(-0.8, 0.8, 2)
        dz = rng.uniform(-0.3, 0.3)
        dpsi = rng.uniform(-0.6, 0.6)
        p1 = [t1, x0 + dx, y0 + dy, z0 + dz, psi0 + dpsi]
        wp = np.array([start, p1, [duration, *p1[1:]]])
    arm = base.vehicle.arm
    target, cycles = base.mission.arm_target, ()
    if arm is not None and rng.random() < 0.5:
        lo, hi = np.array(arm.joint_lower), np.array(arm.joint_upper)
        stowed = np.array(arm.stowed)
        # extension towards the base mission's target (else mid-range), by a random fraction
        full = np.array(target) if target else 0.5 * (lo + hi)
        frac = rng.uniform(0.3, 1.0)
        target = tuple(float(q) for q in np.clip(stowed + frac * (full - stowed), lo, hi))
        t_arm = rng.uniform(0.0, 0.4) * duration
        cycles = (ArmCycle(t_arm, rng.uniform(0.4, 0.6) * duration),)
    if arm is not None and not target:
        target = tuple(float(q) for q in arm.stowed)
    faults = ()
    if not fault_free:
        faults = (
            RotorFault(
                rotor=int(rng.integers(1, 5)),
                loss=float(rng.uniform(0.0, max_loss)),
                t=float(rng.uniform(0.2, 0.7) * duration),
            ),
        )
    return base.replace(
        name=name,
        duration=float(duration),
        mission=Mission(waypoints=wp, arm_target=target, arm_cycles=cycles),
        controller=str(rng.choice(list(controllers))),
        gains={},
        fdd="none",
        faults=faults,
        disturbances=(),
        seed=int(seed),
    )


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


def fly_scenarios(scenarios, *, stride: int = 10, progress: bool = False) -> FddDataset:
    """Fly ``scenarios`` (passive) and collect every ``stride``-th step into a dataset."""
    from aerialftc.diagrams.flight import simulate

    if isinstance(stride, bool) or not isinstance(stride, (int, np.integer)) or stride < 1:
        raise ValueError(f"stride must be a positive integer, got {stride!r}")
    scenarios = list(scenarios)
    if not scenarios:
        raise ValueError("scenarios must not be empty")
    vehicle = scenarios[0].vehicle
    X, Y, fl, tt = [], [], [], []
    rotor, loss, t_f, status = [], [], [], []
    for i, s in enumerate(scenarios):
        if s.vehicle.name != vehicle.name:
            raise ValueError(f"scenarios must share one vehicle, got {s.vehicle.name!r}")
        log = simulate(s)
        x, y = log_features(log, vehicle)
        keep = np.arange(0, len(x), stride)
        X.append(x[keep])
        Y.append(y[keep])
        tt.append(log.t[keep])
        fl.append(np.full(len(keep), i))
        f = s.faults[0] if s.faults else None
        rotor.append(f.rotor if f else 0)
        loss.append(f.loss if f else 0.0)
        t_f.append(f.t if f else np.inf)
        status.append(log.status)
        if progress:
            print(f"  flight {i + 1}/{len(scenarios)}: {s.controller}, {log.status}, "
                  f"{log.wall_time_s:.1f} s wall", flush=True)  # fmt: skip
    return FddDataset(
        X=np.concatenate(X),
        Y=np.concatenate(Y),
        flight=np.concatenate(fl),
        t=np.concatenate(tt),
        feature_names=feature_names(vehicle),
        vehicle=vehicle.name,
        scenarios=tuple(s.to_toml() for s in scenarios),
        seeds=tuple(s.seed for s in scenarios),
        fault_rotor=np.array(rotor, dtype=int),
        fault_loss=np.array(loss, dtype=float),
        fault_t=np.array(t_f, dtype=float),
        status=tuple(status),
        stride=int(stride),
    )


def generate_dataset(
    base: Scenario,
    n_flights: int,
    *,
    seed: int = 0,
    duration: float = 4.0,
    stride: int = 10,
    controllers=DEFAULT_CONTROLLERS,
    fault_free: int = 0,
    max_loss: float = MAX_LOSS,
    progress: bool = False,
) -> FddDataset:
    """``n_flights`` random flights from ``base`` (the last ``fault_free`` of them without a fault).

    Flight ``i`` is drawn from ``numpy.random.default_rng([seed, i])`` and flown with scenario
    seed ``seed·1000 + i``, so a (seed, i) pair reproduces it and different seeds never share a
    flight.

    Example
    -------
    >>> data = generate_dataset(load_scenario("sample-mission"), 3, seed=1, duration=3.0)
    """
    if isinstance(n_flights, bool) or not isinstance(n_flights, (int, np.integer)):
        raise ValueError(f"n_flights must be a positive integer, got {n_flights!r}")
    if n_flights < 1 or not 0 <= fault_free <= n_flights:
        raise ValueError(f"need n_flights >= 1 and 0 <= fault_free <= n_flights, got "
                         f"{n_flights}, {fault_free}")  # fmt: skip
    for c in controllers:
        base.replace(controller=c, gains={})  # validates the name early
    scenarios = [
        random_flight(
            base,
            np.random.default_rng([seed, i]),
            duration=duration,
            controllers=controllers,
            fault_free=i >= n_flights - fault_free,
            max_loss=max_loss,
            seed=seed * 1000 + i,
            name=f"fdd-{seed}-{i}",
        )
        for i in range(n_flights)
    ]
    return fly_scenarios(scenarios, stride=stride, progress=progress)
