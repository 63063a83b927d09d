"""Flights for the neural FDD's training data: random single-rotor faults, flown (Ch 3.2.3).

Each flight is a short scenario derived from a base scenario with :meth:`Scenario.replace`: a
hover or a manoeuvre to random waypoints near the start (random heading), optionally an arm
extend-and-retract cycle, a controller drawn from a list, and a loss-of-effectiveness fault of a
random rotor, of a random size, at a random time (2.48). A base in the Crazyflie firmware
structure (``cf-hover-fault``, ``cfam-hover-fault``) gives flights of that structure (Fig 7.3):
the fault scales a rotor's desired PWM (7.3) and the controllers take the base's thesis table
(Table 7.2 / 7.3) where it has them. It is flown with
:func:`aerialftc.diagrams.flight.simulate` (passive FTC) and every ``stride``-th control step is
kept in an :class:`~aerialftc.fdd.data.FddDataset`.

This module flies diagrams, so it sits above :mod:`aerialftc.diagrams` (the features and the
dataset it fills, :mod:`aerialftc.fdd.data`, sit below them).
"""

from __future__ import annotations

import numpy as np

from aerialftc.diagrams.flight import simulate
from aerialftc.fdd.data import FddDataset, feature_names, log_features
from aerialftc.scenario import ArmCycle, Mission, Scenario
from aerialftc.systems.rotors import RotorFault

DEFAULT_CONTROLLERS = ("ISMC_h", "AISMC_ph", "AISMC_rh")
MAX_LOSS = 0.3  # LARGE_AM: above ~0.3 the faulty rotor saturates at ω_max and flights diverge
MOVES = (0.8, 0.3, 0.6)  # a manoeuvre's largest |ΔX| = |ΔY| (m), |ΔZ| (m), |Δψ| (rad)


def with_controller(base: Scenario, controller: str) -> Scenario:
    """``base`` flown by ``controller`` with its default gains, or, where ``base`` takes its
    gains from a thesis table (``controller.preset``, e.g. ``table7.2/ISMC_h`` of the Crazyflie
    scenarios), that table's gains of ``controller`` (none for a baseline such as Mellinger)."""
    preset = ""
    if base.gains_preset:
        from aerialftc.controllers import PRESETS

        key = f"{base.gains_preset.split('/')[0]}/{controller}"
        preset = key if key in PRESETS else ""
    return base.replace(controller=controller, gains={}, gains_preset=preset)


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
    moves=MOVES,
) -> Scenario:
    """One random flight derived from ``base`` (hover, manoeuvre and/or arm cycle, one fault).

    ``moves`` = (largest |ΔX| = |ΔY| m, |ΔZ| m, |Δψ| rad) of a manoeuvre."""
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
        dx, dy = rng.uniform(-moves[0], moves[0], 2)
        dz = rng.uniform(-moves[1], moves[1])
        dpsi = rng.uniform(-moves[2], moves[2])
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
    return with_controller(base, str(rng.choice(list(controllers)))).replace(
        name=name,
        duration=float(duration),
        mission=Mission(waypoints=wp, arm_target=target, arm_cycles=cycles),
        fdd="none",
        faults=faults,
        disturbances=(),
        seed=int(seed),
    )


def fly_scenarios(scenarios, *, stride: int = 10, progress: bool = False) -> FddDataset:
    """Fly ``scenarios`` (passive) and collect every ``stride``-th step into a dataset."""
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
    moves=MOVES,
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
        with_controller(base, c)  # validates the name early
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
            moves=moves,
        )
        for i in range(n_flights)
    ]
    return fly_scenarios(scenarios, stride=stride, progress=progress)
