"""The registry: controller name → structure, gains type, tuned fields, equations; vehicles."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from aerialftc.controllers.gains import (
    ACSTSMCtGains,
    AISMCpGains,
    AISMCphGains,
    AISMCrGains,
    AISMCrhGains,
    CSMCGains,
    CSTSMCGains,
    ISMCbGains,
    ISMCGains,
    ISMChGains,
)
from aerialftc.systems.smc import STRUCTURES, SMCStructure
from aerialftc.vehicles import VEHICLES


@dataclass(frozen=True)
class ControllerSpec:
    """What the registry knows about one controller."""

    name: str
    structure: SMCStructure
    gains_type: type
    tuned: tuple[str, ...]  # fields in the tuning vector, in order (Table 6.2 / 6.3)
    equations: str

    @property
    def fields(self) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(self.gains_type))

    @property
    def fixed(self) -> tuple[str, ...]:
        return tuple(f for f in self.fields if f not in self.tuned)


_SPECS = {
    s.name: s
    for s in (
        ControllerSpec("CSMC", STRUCTURES["CSMC"], CSMCGains, ("k1", "k2", "c1"), "3.15, 3.26"),
        ControllerSpec(
            "ISMC", STRUCTURES["ISMC"], ISMCGains, ("k1", "k2", "c1", "c2"), "3.30, 3.31"
        ),
        ControllerSpec(
            "ISMC_h",
            STRUCTURES["ISMC_h"],
            ISMChGains,
            ("k1", "k2", "c1", "c2", "lam"),
            "3.22, 3.30, 3.31",
        ),
        ControllerSpec(
            "ISMC_b",
            STRUCTURES["ISMC_b"],
            ISMCbGains,
            ("k1", "k2", "c1", "c2", "lam"),
            "3.23, 3.24, 3.30, 3.31",
        ),
        ControllerSpec(
            "AISMC_p",
            STRUCTURES["AISMC_p"],
            AISMCpGains,
            ("k2", "c1", "c2", "eta_alpha", "mu", "alpha_i"),
            "3.30, 3.36, 3.37",
        ),
        ControllerSpec(
            "AISMC_ph",
            STRUCTURES["AISMC_ph"],
            AISMCphGains,
            ("k2", "c1", "c2", "eta_alpha", "mu", "alpha_i", "lam"),
            "3.22, 3.30, 3.36, 3.37",
        ),
        ControllerSpec(
            "AISMC_r",
            STRUCTURES["AISMC_r"],
            AISMCrGains,
            ("k2", "c1", "c2", "rho0", "rho1", "r0_i", "r1_i"),
            "3.30, 3.36, 3.44-3.46",
        ),
        ControllerSpec(
            "AISMC_rh",
            STRUCTURES["AISMC_rh"],
            AISMCrhGains,
            ("k2", "c1", "c2", "rho0", "rho1", "r0_i", "r1_i", "lam"),
            "3.22, 3.30, 3.36, 3.44-3.46",
        ),
        ControllerSpec(
            "CSTSMC", STRUCTURES["CSTSMC"], CSTSMCGains, ("k1", "k2", "c1"), "3.15, 3.60, 3.61"
        ),
        ControllerSpec(
            "ACSTSMC_t",
            STRUCTURES["ACSTSMC_t"],
            ACSTSMCtGains,
            ("c1", "eta_alpha", "mu", "eta_beta", "alpha_i"),
            "3.15, 3.74-3.77",
        ),
    )
}

CONTROLLER_NAMES: tuple[str, ...] = tuple(_SPECS)


def controller_spec(name: str) -> ControllerSpec:
    """The :class:`ControllerSpec` of a thesis controller name (case-sensitive)."""
    try:
        return _SPECS[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown controller {name!r}; choose one of {', '.join(CONTROLLER_NAMES)}"
        ) from None


_CRAZYFLIE_NAMES = ("CRAZYFLIE", "CRAZYFLIE_AM")
_LARGE_NAMES = ("LARGE_AM",)


def _vehicle_key(vehicle_name: str) -> str:
    name = str(vehicle_name).upper()
    if name in VEHICLES:  # a variant (e.g. CRAZYFLIE_F2015) takes its family's gain tables
        name = VEHICLES[name].gains_vehicle
    if name not in _CRAZYFLIE_NAMES + _LARGE_NAMES:
        raise ValueError(
            f"unknown vehicle {vehicle_name!r}; choose one of "
            f"{', '.join(_CRAZYFLIE_NAMES + _LARGE_NAMES)}"
        )
    return name
