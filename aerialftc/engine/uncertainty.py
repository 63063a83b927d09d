"""Faults, disturbances and noise of a scenario as the fast engine's tables — one place.

Everything here is a function of time (and of a seed) only, so it is sampled once per scenario
and shared by every particle, with the same functions the diagram's blocks call per step:

* :func:`effectiveness_table` — f_e(t) of the rotor faults (2.48,
  :func:`aerialftc.systems.rotors.effectiveness_at`, the FaultInjector's function);
* :func:`disturbance_table` — the body-frame wrench [F_D, τ_D] (2.18,
  :func:`aerialftc.systems.disturbances.disturbance_at`, the DisturbanceSource's function);
* :func:`sensor_noise` — the SensorNoise block's seeded tables, one per distinct seed;
* :func:`fdd_estimate` — the perfect FDD's estimate (delay, noise;
  :class:`aerialftc.fdd.perfect.PerfectFdd`), ones for passive FTC;
* :func:`wind_tables` — the WindDrag block's seeded gust tables (mean + Dryden), one per
  distinct seed; the drag itself depends on the state and is computed in the step loop.

A new fault kind or disturbance model that is a function of time enters the engine here (the
fault kinds that hold state — lock, float, hard-over — run the fault kernel in the loop).
"""

from __future__ import annotations

import numpy as np

from aerialftc.fdd.perfect import PerfectFdd
from aerialftc.frames import STATE_SIZE
from aerialftc.systems.disturbances import disturbance_at, noise_table
from aerialftc.systems.rotors import effectiveness_at
from aerialftc.systems.wind import wind_table


def effectiveness_table(faults, times) -> np.ndarray:
    """(len(times), 4) rotor effectiveness f_e(t) at each of ``times`` (floats, s)."""
    return effectiveness_at(np.asarray(times, dtype=float), tuple(faults)).reshape(-1, 4)


def disturbance_table(windows, times) -> np.ndarray:
    """(len(times), 6) body-frame disturbance wrench at each of ``times`` (floats, s)."""
    return disturbance_at(np.asarray(times, dtype=float), tuple(windows)).reshape(-1, 6)


def sensor_noise(scenario, seeds, period: float):
    """Sensor-noise tables (k, n, 21) of the distinct ``seeds`` and each particle's table index.

    Without ``[noise]`` one table of zeros (it adds nothing) serves every particle.
    """
    seeds = np.asarray(seeds)
    if not scenario.noise.active:
        return np.zeros((1, 1, STATE_SIZE)), np.zeros(seeds.size, dtype=np.int64)
    unique, noise_of = np.unique(seeds, return_inverse=True)
    tables = np.stack([
        noise_table(scenario.noise, seed=int(sd), period=period, duration=scenario.duration)
        for sd in unique
    ])  # fmt: skip
    return tables, np.ascontiguousarray(noise_of, dtype=np.int64)


def fdd_estimate(scenario, seeds, times):
    """Effectiveness estimates (k, len(times), 4) of the distinct ``seeds`` at ``times`` (the
    mixer's instants) and each particle's table index: :meth:`aerialftc.fdd.perfect.PerfectFdd.
    estimate_at` for ``fdd = "perfect"``, ones (no compensation) for passive FTC."""
    seeds = np.asarray(seeds)
    if scenario.fdd in ("none", "nn"):  # nn: the step loop runs the net (this is not read)
        return np.ones((1, 1 if scenario.fdd == "nn" else len(times), 4)), np.zeros(
            seeds.size, dtype=np.int64)
    if scenario.fdd != "perfect":
        raise ValueError(f"fdd: the fast engine flies none or perfect, got {scenario.fdd!r}")
    unique, fdd_of = np.unique(seeds, return_inverse=True)
    tables = []
    for sd in unique:
        fdd = PerfectFdd(scenario.faults, delay=scenario.fdd_delay, noise=scenario.fdd_noise,
                         seed=int(sd), period=scenario.control_period,
                         duration=scenario.duration)  # fmt: skip
        tables.append(fdd.estimate_at(np.asarray(times, dtype=float)))
    return np.stack(tables), np.ascontiguousarray(fdd_of, dtype=np.int64)


def wind_tables(scenario, seeds):
    """World wind tables (k, n, 3) at the plant step of the distinct ``seeds`` (the scenario's
    ``[wind] seed`` overrides them, as in the diagram) and each particle's table index; no
    rows without wind."""
    seeds = np.asarray(seeds)
    if not scenario.wind.active:
        return np.zeros((1, 0, 3)), np.zeros(seeds.size, dtype=np.int64)
    if scenario.wind.seed is not None:
        seeds = np.zeros(seeds.size, dtype=np.int64)
    unique, wind_of = np.unique(seeds, return_inverse=True)
    tables = np.stack([
        wind_table(scenario.wind, seed=int(sd), period=scenario.time_step,
                   duration=scenario.duration)
        for sd in unique
    ])  # fmt: skip
    return tables, np.ascontiguousarray(wind_of, dtype=np.int64)


__all__ = ["disturbance_table", "effectiveness_table", "fdd_estimate", "sensor_noise",
           "wind_tables"]  # fmt: skip
