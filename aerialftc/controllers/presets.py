"""Default gains per vehicle and the gain sets the thesis prints (Tables 3.3, 4.1, 6.4, 7.x).

Reading of the tables: the row printed "η_β" for the Plestan controllers in Tables 6.4, 7.2 and
7.3 is taken as η_D of 3.37 (Plestan's law has no β; η_D is its only other positive constant).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aerialftc.controllers.gains import _Gains
from aerialftc.controllers.registry import _vehicle_key, controller_spec


def _make(name, **values):
    return controller_spec(name).gains_type(**values)


def _large_defaults() -> dict:
    """Defaults on LARGE_AM, inside Tables 6.2 / 6.3 (chosen here; checked in closed loop)."""
    k2 = [3.0, 3.0, 8.0, 40.0, 40.0, 30.0]
    c1 = [2.0, 2.0, 3.0, 10.0, 10.0, 5.0]
    c2 = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]  # X, Y: s = 0 gives a critically damped ∫e (c1² = 4c2)
    lam = [0.3] * 6  # the value the thesis fixed for its continuous controllers (Ch 7.2)
    plestan = dict(
        alpha_i=[0.3, 0.3, 1.0, 2.0, 2.0, 1.0],
        eta_alpha=[0.05] * 6,
        mu=[0.5] * 6,
        alpha_m=[1e-3] * 6,
        eta_D=[1e-5] * 6,
        alpha_max=[np.inf] * 6,
    )
    roy = dict(
        r0_i=[0.3, 0.3, 1.0, 2.0, 2.0, 1.0],
        r1_i=[0.1] * 6,
        rho0=[5.0] * 6,
        rho1=[5.0] * 6,
        r0_m=[1e-3] * 6,
        r1_m=[1e-7] * 6,
    )
    st_c1 = [1.5, 1.5, 3.0, 10.0, 10.0, 5.0]
    st_k1 = [2.0, 2.0, 4.0, 15.0, 15.0, 10.0]
    return {
        "CSMC": _make("CSMC", k1=[0.3, 0.3, 1.0, 2.0, 2.0, 1.0], k2=k2, c1=c1),
        "ISMC": _make("ISMC", k1=[0.3, 0.3, 1.0, 2.0, 2.0, 1.0], k2=k2, c1=c1, c2=c2),
        "ISMC_h": _make("ISMC_h", k1=[1.0, 1.0, 3.0, 5.0, 5.0, 3.0], k2=k2, c1=c1, c2=c2, lam=lam),
        "ISMC_b": _make("ISMC_b", k1=[1.0, 1.0, 3.0, 5.0, 5.0, 3.0], k2=k2, c1=c1, c2=c2, lam=lam),
        "AISMC_p": _make("AISMC_p", k2=k2, c1=c1, c2=c2, **plestan),
        "AISMC_ph": _make("AISMC_ph", k2=k2, c1=c1, c2=c2, lam=lam, **plestan),
        "AISMC_r": _make("AISMC_r", k2=k2, c1=c1, c2=c2, **roy),
        "AISMC_rh": _make("AISMC_rh", k2=k2, c1=c1, c2=c2, lam=lam, **roy),
        "CSTSMC": _make("CSTSMC", k1=st_k1, k2=[0.5, 0.5, 1.0, 5.0, 5.0, 5.0], c1=st_c1),
        "ACSTSMC_t": _make(
            "ACSTSMC_t",
            c1=st_c1,
            alpha_i=st_k1,
            eta_alpha=[0.05] * 6,
            eta_beta=[0.25] * 6,
            mu=[0.5] * 6,
            alpha_m=[1e-3] * 6,
            eta_D=[1e-5] * 6,
            alpha_max=[np.inf] * 6,
        ),
    }


@dataclass(frozen=True, eq=False)
class Preset:
    """A gain set printed in the thesis."""

    key: str
    controller: str
    vehicle_name: str
    gains: _Gains
    note: str


def _six(x, y, z, yaw, roll, pitch=None):
    """Per-DoF list from the 4-column Tables 7.2 / 7.3 (X, Y, Z, ψ) plus roll and pitch."""
    return [x, y, z, roll, roll if pitch is None else pitch, yaw]


# Tables 7.2 / 7.3 list X, Y, Z and ψ only: the thesis flew roll and pitch with the Crazyflie's
# Mellinger PD attitude loop (Ch 7.1). These presets fill roll and pitch with the Table 3.2 roll
# gains (k1 = 0, k2 = 30, c1 = 2), c2 = 0 — a PD law on the same vehicle — and give their
# adaptation parameters the Z column's values.
_CF_ATT = dict(k1=0.0, k2=30.0, c1=2.0, c2=0.0)


def _crazyflie_preset(name, common, specific):
    """Build a 6-DoF preset from 4-column rows {field: (X, Y, Z, ψ)}."""
    values = {}
    for field, (x, y, z, yaw) in {**common, **specific}.items():
        roll = _CF_ATT.get(field, z)
        values[field] = _six(x, y, z, yaw, roll)
    if "lam" in controller_spec(name).fields and "lam" not in values:
        values["lam"] = [0.3] * 6  # Ch 7.2: λ = 0.3 for every DoF
    return _make(name, **values)


def _presets() -> dict[str, Preset]:
    out = {}

    def add(key, name, vehicle, gains, note):
        out[key] = Preset(key, name, vehicle, gains, note)

    # Table 6.4 (LARGE_AM, farm coverage with a rotor fault, perfect FDD)
    add(
        "table6.4/AISMC_ph",
        "AISMC_ph",
        "LARGE_AM",
        _make(
            "AISMC_ph",
            k2=[4.9, 6, 4.8, 42.9, 57.7, 53.3],
            c1=[1.5, 1.6, 3.4, 5.7, 7.2, 1],
            c2=[1.1, 4.3, 9.1, 7.4, 2.5, 0.001],
            lam=[0.49, 0.5, 0.37, 0.31, 0.39, 0.1],
            alpha_i=[3.2, 0.57, 8.5, 1e-4, 18, 20],
            eta_alpha=[0.053, 0.011, 0.075, 0.011, 0.024, 0.05],
            eta_D=[1e-5] * 6,  # the table's "η_β" row
            mu=[0.74, 0.22, 0.01, 0.49, 0.76, 0.93],
            alpha_m=[1e-5] * 6,
            alpha_max=[np.inf] * 6,  # not printed: floor below min α_i
        ),
        "Table 6.4, AISMC_ph^AFTC; α_m = 1e-5 and no ceiling (not printed)",
    )
    add(
        "table6.4/AISMC_rh",
        "AISMC_rh",
        "LARGE_AM",
        _make(
            "AISMC_rh",
            k2=[1.1, 5.6, 15.9, 13.9, 48.3, 38],
            c1=[10, 2.8, 8.6, 15.3, 8.1, 14],
            c2=[7.6, 3.1, 4.3, 5.2, 6.2, 5.9],
            lam=[0.1, 0.38, 0.47, 0.45, 0.1, 0.4],
            r0_i=[2.6, 1.4, 13, 19.2, 3.9, 16.4],
            r1_i=[1e-6, 4.6, 18.3, 16.9, 20, 1e-6],
            rho0=[24, 24.2, 9.1, 6.5, 5.7, 1e-4],
            rho1=[34.3, 38.2, 29.6, 38.4, 9.6, 40],
            r0_m=[1e-3] * 6,
            r1_m=[1e-7] * 6,  # not printed: Table 7.2's floors
        ),
        "Table 6.4, AISMC_rh^AFTC; r_0m, r_1m from Table 7.2 (not printed)",
    )

    # Table 7.2 (CRAZYFLIE)
    all72 = {"k2": (5, 5, 7, 16.8), "c1": (2, 2, 2, 6.9), "c2": (0.3, 0.3, 0.8, 1.5)}
    pl_p = {
        "eta_alpha": (0.01, 0.01, 0.022, 2e-3),
        "eta_D": (1e-5,) * 4,
        "mu": (0.05, 0.05, 0.08, 0.15),
        "alpha_m": (5e-4, 5e-4, 1e-3, 1e-3),
        "alpha_max": (0.3, 0.3, 0.5, 1),
        "alpha_i": (0.05, 0.05, 0.3, 0.3),
    }
    pl_ph = {
        "eta_alpha": (0.015, 0.015, 0.022, 3e-3),
        "eta_D": (1e-5,) * 4,
        "mu": (0.05, 0.05, 0.08, 0.15),
        "alpha_m": (5e-3, 5e-3, 0.01, 0.01),
        "alpha_max": (2, 2, 4, 4),
        "alpha_i": (0.3, 0.3, 0.9, 0.6),
    }
    roy_r = {"rho0": (0.5,) * 4, "rho1": (0.5,) * 4, "r0_m": (1e-3,) * 4, "r1_m": (1e-7,) * 4}
    roy_rh = {
        "rho0": (0.1, 0.1, 0.1, 0.2),
        "rho1": (0.1, 0.1, 0.1, 0.2),
        "r0_m": (1e-3,) * 4,
        "r1_m": (1e-7,) * 4,
    }
    note72 = "Table 7.2; roll, pitch: Table 3.2 roll gains (the thesis flew Mellinger there)"
    for name, specific in (
        ("ISMC", {"k1": (0.15, 0.1, 0.3, 0.6)}),
        ("ISMC_h", {"k1": (0.6, 0.4, 0.9, 1.2)}),
        ("AISMC_p", pl_p),
        ("AISMC_ph", pl_ph),
        ("AISMC_r", {**roy_r, "r0_i": roy_r["r0_m"], "r1_i": roy_r["r1_m"]}),
        ("AISMC_rh", {**roy_rh, "r0_i": roy_rh["r0_m"], "r1_i": roy_rh["r1_m"]}),
    ):
        add(
            f"table7.2/{name}",
            name,
            "CRAZYFLIE",
            _crazyflie_preset(name, all72, specific),
            note72 + ("; r_i = r_m (no initial value printed)" if "rho0" in specific else ""),
        )

    # Table 7.3 (CRAZYFLIE_AM)
    all73 = {"k2": (5, 5, 7, 10), "c1": (2, 2, 2, 5), "c2": (0.5, 0.5, 1, 0.1)}
    pl73 = {
        "eta_alpha": (1.5e-3, 1.5e-3, 0.012, 1e-3),
        "eta_D": (1e-5,) * 4,
        "mu": (0.05, 0.05, 0.05, 0.15),
        "alpha_m": (5e-4, 5e-4, 1e-3, 1e-3),
        "alpha_max": (0.3, 0.3, 0.45, 1),
        "alpha_i": (0.01, 0.005, 0.1, 0.2),
    }
    roy73 = {
        "rho0": (0.5,) * 4,
        "rho1": (0.5,) * 4,
        "r0_m": (1e-3, 1e-3, 5e-3, 1e-3),
        "r1_m": (1e-7,) * 4,
    }
    roy73 = {**roy73, "r0_i": roy73["r0_m"], "r1_i": roy73["r1_m"]}
    note73 = "Table 7.3; roll, pitch: Table 3.2 roll gains (the thesis flew Mellinger there)"
    add(
        "table7.3/AISMC_p",
        "AISMC_p",
        "CRAZYFLIE_AM",
        _crazyflie_preset("AISMC_p", all73, pl73),
        note73,
    )
    add(
        "table7.3/AISMC_r",
        "AISMC_r",
        "CRAZYFLIE_AM",
        _crazyflie_preset("AISMC_r", all73, roy73),
        note73 + "; r_i = r_m",
    )

    # Table 4.1 (pitch, CSMC_0..CSMC_4) and Table 3.3 (CSMC_2c, CSMC_3c) with Table 3.2 for Z,
    # roll and yaw (CRAZYFLIE). The thesis commanded pitch directly there; X and Y here get the
    # Table 7.2 X, Y gains (k2 = 5, c1 = 2) with k1 = 0 so that the cascade is complete.
    pitch_sets = {
        "table4.1/CSMC_0": (0, 25, 2),
        "table4.1/CSMC_1": (6, 25, 2),
        "table4.1/CSMC_2": (3, 25, 2),
        "table4.1/CSMC_3": (6, 2, 25),
        "table4.1/CSMC_4": (3, 2, 25),
        "table3.3/CSMC_2c": (8, 35, 2),
        "table3.3/CSMC_3c": (0, 35, 2),
    }
    for key, (k1p, k2p, c1p) in pitch_sets.items():
        gains = _make(
            "CSMC",
            k1=[0, 0, 0, 0, k1p, 0],  # Table 3.2: k1 = 0 for Z, roll, yaw
            k2=[5, 5, 8, 30, k2p, 15],
            c1=[2, 2, 2, 2, c1p, 2],
        )
        add(
            key,
            "CSMC",
            "CRAZYFLIE",
            gains,
            f"{key.split('/')[0].title()} pitch, Table 3.2 Z/roll/yaw; X, Y from Table 7.2",
        )
    return out


_DEFAULTS = {"LARGE_AM": _large_defaults()}
PRESETS: dict[str, Preset] = _presets()
for _p in PRESETS.values():
    if _p.key.startswith("table7."):
        _DEFAULTS.setdefault(_p.vehicle_name, {}).setdefault(_p.controller, _p.gains)


def preset(key: str):
    """Gains of a shipped thesis gain set, e.g. ``preset("table6.4/AISMC_ph")``."""
    try:
        return PRESETS[key].gains
    except KeyError:
        raise ValueError(f"unknown preset {key!r}; choose one of {', '.join(PRESETS)}") from None


def default_gains(name: str, vehicle_name: str = "LARGE_AM"):
    """Default gains of ``name`` on a vehicle.

    LARGE_AM has defaults for every controller (inside Tables 6.2 / 6.3); CRAZYFLIE and
    CRAZYFLIE_AM have the Table 7.2 / 7.3 sets for the controllers the thesis flew.
    """
    controller_spec(name)
    vehicle = _vehicle_key(vehicle_name)
    try:
        return _DEFAULTS[vehicle][name]
    except KeyError:
        have = ", ".join(_DEFAULTS.get(vehicle, {})) or "none"
        raise ValueError(
            f"no default gains for {name} on {vehicle}; give all gains (defaults exist for: {have})"
        ) from None
