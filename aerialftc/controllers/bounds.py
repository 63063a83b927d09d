"""Tuning bounds of Tables 5.3 / 6.2 / 6.3 and the conversions that check them.

Tuning bounds (:func:`tuning_bounds`) are the thesis's tables and depend on the vehicle:

* LARGE_AM (Ch 6): upper limits of Table 6.2 (first-order SMCs) and Table 6.3 (STSMCs). The
  thesis prints no lower limits for Ch 6; 1e-6 is used, the smallest value in Table 6.4.
* CRAZYFLIE, CRAZYFLIE_AM (Ch 5 / 7): Table 5.3 (min 0.1; max per DoF group) for k1, k2, c1,
  c2, λ, the only gains it lists (it was written for ISMC_b on the Crazyflie); the other fields
  use the Table 6.2 / 6.3 limits with the 1e-6 floor. The super-twisting k1, k2 (other meanings)
  always use Table 6.3.

Only the gains the thesis tuned are in the tuning vector (Table 6.2 / 6.3, Figs 6.8–6.19); α_m,
η_D, α_max, r_0m, r_1m stay fixed (Ch 7.2 keeps them constant too).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from aerialftc.controllers.presets import default_gains
from aerialftc.controllers.registry import _CRAZYFLIE_NAMES, _vehicle_key, controller_spec
from aerialftc.frames import DOF_NAMES


def _per_dof(xy, rest):
    return np.array([xy, xy, rest, rest, rest, rest], dtype=float)


# Table 6.2 (first-order SMCs) and Table 6.3 (STSMCs): upper limits, per controller and field
_T62_K2 = np.array([10, 10, 20, 70, 70, 70], dtype=float)
_T62_C1 = np.array([10, 10, 10, 20, 20, 20], dtype=float)
_T62_C2 = np.full(6, 10.0)
_T62_LAM = np.full(6, 0.5)
_T62_ETA = np.full(6, 0.1)
_T62_MU = np.full(6, 1.0)
_T62_RHO = np.full(6, 40.0)
_T63_C1 = np.array([15, 15, 50, 30, 30, 30], dtype=float)
_UPPER_LARGE = {
    "CSMC": {"k1": np.array([1, 1, 4, 4, 4, 4.0]), "k2": _T62_K2, "c1": _T62_C1},
    "ISMC": {"k1": np.array([1, 1, 4, 4, 4, 4.0]), "k2": _T62_K2, "c1": _T62_C1, "c2": _T62_C2},
    "ISMC_h": {"k1": _per_dof(5, 20), "k2": _T62_K2, "c1": _T62_C1, "c2": _T62_C2, "lam": _T62_LAM},
    "AISMC_p": {
        "k2": _T62_K2,
        "c1": _T62_C1,
        "c2": _T62_C2,
        "alpha_i": _per_dof(2.5, 10),
        "eta_alpha": _T62_ETA,
        "mu": _T62_MU,
    },
    "AISMC_ph": {
        "k2": _T62_K2,
        "c1": _T62_C1,
        "c2": _T62_C2,
        "alpha_i": _per_dof(5, 20),
        "eta_alpha": _T62_ETA,
        "mu": _T62_MU,
        "lam": _T62_LAM,
    },
    "AISMC_r": {
        "k2": _T62_K2,
        "c1": _T62_C1,
        "c2": _T62_C2,
        "r0_i": _per_dof(2.5, 10),
        "r1_i": _per_dof(2.5, 10),
        "rho0": _T62_RHO,
        "rho1": _T62_RHO,
    },
    "AISMC_rh": {
        "k2": _T62_K2,
        "c1": _T62_C1,
        "c2": _T62_C2,
        "r0_i": _per_dof(5, 20),
        "r1_i": _per_dof(5, 20),
        "rho0": _T62_RHO,
        "rho1": _T62_RHO,
        "lam": _T62_LAM,
    },
    "CSTSMC": {
        "k1": np.array([5, 5, 10, 25, 25, 25.0]),
        "k2": np.array([15, 15, 30, 60, 60, 60.0]),
        "c1": _T63_C1,
    },
    "ACSTSMC_t": {
        "c1": _T63_C1,
        "eta_alpha": _T62_ETA,
        "eta_beta": np.full(6, 5.0),
        "mu": _T62_MU,
        "alpha_i": np.array([5, 5, 10, 25, 25, 25.0]),
    },
}
_UPPER_LARGE["ISMC_b"] = _UPPER_LARGE["ISMC_h"]
_LOWER_CH6 = 1e-6  # no lower limits printed for Ch 6; smallest value in Table 6.4
# Table 5.3 (ISMC_b on the Crazyflie): min 0.1 for all, max for (X, Y) and (Z, φ, θ, ψ)
_TABLE_5_3_UPPER = {
    "k1": _per_dof(5, 10),
    "k2": _per_dof(10, 125),
    "c1": _per_dof(5, 15),
    "c2": _per_dof(5, 40),
    "lam": _per_dof(0.5, 0.5),
}
_TABLE_5_3_LOWER = 0.1


def field_bounds(name: str, vehicle_name: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Tuned field → (lower (6,), upper (6,)) from Tables 5.3 / 6.2 / 6.3 (module docstring)."""
    spec = controller_spec(name)
    vehicle = _vehicle_key(vehicle_name)
    out = {}
    for field in spec.tuned:
        lower, upper = np.full(6, _LOWER_CH6), _UPPER_LARGE[name][field].copy()
        if (
            vehicle in _CRAZYFLIE_NAMES
            and field in _TABLE_5_3_UPPER
            and not (spec.structure.super_twisting)
        ):
            lower, upper = np.full(6, _TABLE_5_3_LOWER), _TABLE_5_3_UPPER[field].copy()
        out[field] = (lower, upper)
    return out


def tuning_labels(name: str) -> list[str]:
    """Labels of the tuning vector: 'k1_X', 'k1_Y', …, field-major, DoF-minor."""
    return [f"{f}_{d}" for f in controller_spec(name).tuned for d in DOF_NAMES]


def tuning_bounds(name: str, vehicle_name: str) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) arrays of the tuning vector of :func:`gains_to_vector`."""
    b = field_bounds(name, vehicle_name)
    tuned = controller_spec(name).tuned
    return (np.concatenate([b[f][0] for f in tuned]), np.concatenate([b[f][1] for f in tuned]))


def gains_to_vector(gains) -> np.ndarray:
    """The tuned gains as one vector (n,) — or (B, n) for batched gains — in tuning order."""
    spec = controller_spec(gains.controller)
    return np.concatenate([np.asarray(getattr(gains, f)) for f in spec.tuned], axis=-1)


def gains_from_vector(name: str, vector, vehicle_name: str, *, fixed=None):
    """Gains from a tuning vector (n,) or population (B, n); fixed fields from ``fixed``.

    ``fixed`` defaults to :func:`default_gains` (name, vehicle_name). A value outside
    :func:`tuning_bounds` raises ValueError naming the field and DoF.
    """
    spec = controller_spec(name)
    vector = np.asarray(vector, dtype=float)
    lower, upper = tuning_bounds(name, vehicle_name)
    if vector.ndim == 0 or vector.shape[-1] != lower.size:
        raise ValueError(
            f"{name}: tuning vector must have {lower.size} entries ({', '.join(spec.tuned)} × 6),"
            f" got shape {vector.shape}"
        )
    bad = ~np.isfinite(vector) | (vector < lower) | (vector > upper)
    if np.any(bad):
        i = np.unravel_index(int(np.flatnonzero(bad)[0]), vector.shape)
        j = i[-1]
        label = tuning_labels(name)[j]
        where = "" if vector.ndim == 1 else f" (particle {i[:-1]})"
        raise ValueError(
            f"{name}: gain {label} = {float(vector[i]):g}{where} outside tuning bounds "
            f"[{lower[j]:g}, {upper[j]:g}] for {vehicle_name}"
        )
    fixed = default_gains(name, vehicle_name) if fixed is None else fixed
    values = {}
    for k, field in enumerate(spec.tuned):
        values[field] = vector[..., 6 * k : 6 * (k + 1)]
    batch = vector.shape[:-1]
    for field in spec.fixed:
        values[field] = np.broadcast_to(getattr(fixed, field), batch + (6,))
    return spec.gains_type(**values)


def check_tuning_bounds(gains, vehicle_name: str) -> None:
    """Raise ValueError if a tuned gain of ``gains`` lies outside the vehicle's tuning bounds."""
    gains_from_vector(gains.controller, gains_to_vector(gains), vehicle_name, fixed=gains)


def gains_from_mapping(
    name: str,
    mapping: Mapping,
    vehicle_name: str = "LARGE_AM",
    *,
    within_tuning_bounds: bool = False,
):
    """Gains of ``name`` from a mapping (a TOML table) field → six per-DoF values.

    Missing fields come from :func:`default_gains` for the vehicle; an unknown key raises
    ValueError listing the controller's fields. With ``within_tuning_bounds`` the tuned gains
    must also lie inside :func:`tuning_bounds`.
    """
    spec = controller_spec(name)
    unknown = sorted(set(mapping) - set(spec.fields))
    if unknown:
        raise ValueError(
            f"{name}: unknown gain(s) {', '.join(map(repr, unknown))}; "
            f"fields are {', '.join(spec.fields)}"
        )
    missing = [f for f in spec.fields if f not in mapping]
    base = default_gains(name, vehicle_name) if missing else None
    values = {f: (mapping[f] if f in mapping else getattr(base, f)) for f in spec.fields}
    gains = spec.gains_type(**values)
    if within_tuning_bounds:
        check_tuning_bounds(gains, vehicle_name)
    return gains
