"""Gains dataclasses of the thesis's sliding-mode controllers and their validation.

Each controller has a frozen gains dataclass whose fields are per-DoF arrays for X, Y, Z, φ, θ,
ψ, shape (6,) or, for a population, (B, 6). Construction validates: last axis of length 6,
finite values (only ``alpha_max`` may be +inf, "no ceiling"), and the admissible range of each
field (e.g. k ≥ 0, c1 > 0, λ > 0, α_max ≥ α_m). The errors name the controller, field and DoF.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from aerialftc.frames import DOF_NAMES

N_DOF = 6

# field → (lower, lower inclusive?, may be +inf?, meaning)
_ADMISSIBLE = {
    "k1": (0.0, True, False, "fixed switching gain k1 (3.18) / super-twisting k1 (3.60)"),
    "k2": (0.0, True, False, "proportional reaching gain k2 (3.18) / super-twisting k2 (3.60)"),
    "c1": (0.0, False, False, "surface slope c1 (3.15)"),
    "c2": (0.0, True, False, "surface integral gain c2 (3.30)"),
    "lam": (0.0, False, False, "boundary-layer width λ (3.22-3.24)"),
    "alpha_i": (0.0, True, False, "initial adaptive gain α_i"),
    "eta_alpha": (0.0, True, False, "adaptation rate η_α (3.37 / 3.76)"),
    "mu": (0.0, True, False, "sliding detector μ (3.37 / 3.76)"),
    "alpha_m": (0.0, True, False, "adaptive gain floor α_m (3.37 / 3.76)"),
    "eta_D": (0.0, True, False, "rate below the floor η_D (3.37 / 3.76)"),
    "alpha_max": (0.0, False, True, "adaptive gain ceiling α_max (Table 7.2); inf = none"),
    "eta_beta": (0.0, True, False, "β/α ratio η_β (3.77)"),
    "r0_i": (0.0, True, False, "initial Roy gain r_0i"),
    "r1_i": (0.0, True, False, "initial Roy gain r_1i"),
    "rho0": (0.0, True, False, "Roy leakage ρ0 (3.45)"),
    "rho1": (0.0, True, False, "Roy leakage ρ1 (3.46)"),
    "r0_m": (0.0, True, False, "Roy floor r_0m (Table 7.2)"),
    "r1_m": (0.0, True, False, "Roy floor r_1m (Table 7.2)"),
}


def _dof_name(index, shape) -> str:
    """'X' for a (6,) field, 'particle 3, X' for a batched one."""
    idx = np.unravel_index(index, shape)
    dof = DOF_NAMES[idx[-1]]
    return dof if len(shape) == 1 else f"particle {idx[:-1]}, {dof}"


@dataclass(frozen=True, eq=False)
class _Gains:
    """Common validation of the per-DoF gain arrays."""

    controller: ClassVar[str] = ""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = np.array(getattr(self, f.name), dtype=float)
            if value.ndim == 0 or value.shape[-1] != N_DOF:
                raise ValueError(
                    f"{self.controller}: gain {f.name} must have {N_DOF} entries "
                    f"(X, Y, Z, roll, pitch, yaw), got shape {value.shape}"
                )
            lo, inclusive, may_be_inf, meaning = _ADMISSIBLE[f.name]
            bad = ~np.isfinite(value)
            if may_be_inf:
                bad &= ~np.isposinf(value)
            bad |= (value < lo) if inclusive else (value <= lo)
            if np.any(bad):
                i = int(np.flatnonzero(bad)[0])
                rng = f"{'≥' if inclusive else '>'} {lo:g}" + ("" if may_be_inf else ", finite")
                raise ValueError(
                    f"{self.controller}: gain {f.name}[{_dof_name(i, value.shape)}] = "
                    f"{float(value.flat[i]):g} must be {rng} ({meaning})"
                )
            value.setflags(write=False)
            object.__setattr__(self, f.name, value)
        if hasattr(self, "alpha_max"):
            below = self.alpha_max < self.alpha_m
            if np.any(below):
                i = int(np.flatnonzero(np.broadcast_to(below, below.shape))[0])
                raise ValueError(
                    f"{self.controller}: gain alpha_max[{_dof_name(i, below.shape)}] must be "
                    f"≥ alpha_m"
                )

    def replace(self, **changes):
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, list]:
        """Field → list of per-DoF values (for TOML / JSON)."""
        return {f.name: getattr(self, f.name).tolist() for f in dataclasses.fields(self)}


# -- one dataclass per thesis controller ---------------------------------------------------------
@dataclass(frozen=True, eq=False)
class CSMCGains(_Gains):
    """Classical first-order SMC, eq 3.26 with σ = sgn(s)."""

    controller: ClassVar[str] = "CSMC"
    k1: np.ndarray
    k2: np.ndarray
    c1: np.ndarray


@dataclass(frozen=True, eq=False)
class ISMCGains(CSMCGains):
    """Integral first-order SMC, eq 3.31 with σ = sgn(s)."""

    controller: ClassVar[str] = "ISMC"
    c2: np.ndarray


@dataclass(frozen=True, eq=False)
class ISMChGains(ISMCGains):
    """ISMC with σ = tanh(s/λ), eq 3.22."""

    controller: ClassVar[str] = "ISMC_h"
    lam: np.ndarray


@dataclass(frozen=True, eq=False)
class ISMCbGains(ISMChGains):
    """ISMC with σ = sat(s/λ), eq 3.23–3.24."""

    controller: ClassVar[str] = "ISMC_b"


@dataclass(frozen=True, eq=False)
class AISMCpGains(_Gains):
    """Adaptive ISMC (3.36), Plestan adaptation (3.37), σ = sgn(s)."""

    controller: ClassVar[str] = "AISMC_p"
    k2: np.ndarray
    c1: np.ndarray
    c2: np.ndarray
    alpha_i: np.ndarray
    eta_alpha: np.ndarray
    mu: np.ndarray
    alpha_m: np.ndarray
    eta_D: np.ndarray
    alpha_max: np.ndarray


@dataclass(frozen=True, eq=False)
class AISMCphGains(AISMCpGains):
    """AISMC_p with σ = tanh(s/λ)."""

    controller: ClassVar[str] = "AISMC_ph"
    lam: np.ndarray


@dataclass(frozen=True, eq=False)
class AISMCrGains(_Gains):
    """Adaptive ISMC (3.36), Roy adaptation (3.44–3.46), σ = sgn(s)."""

    controller: ClassVar[str] = "AISMC_r"
    k2: np.ndarray
    c1: np.ndarray
    c2: np.ndarray
    r0_i: np.ndarray
    r1_i: np.ndarray
    rho0: np.ndarray
    rho1: np.ndarray
    r0_m: np.ndarray
    r1_m: np.ndarray


@dataclass(frozen=True, eq=False)
class AISMCrhGains(AISMCrGains):
    """AISMC_r with σ = tanh(s/λ)."""

    controller: ClassVar[str] = "AISMC_rh"
    lam: np.ndarray


@dataclass(frozen=True, eq=False)
class CSTSMCGains(_Gains):
    """Classical super-twisting SMC, eq 3.61."""

    controller: ClassVar[str] = "CSTSMC"
    k1: np.ndarray
    k2: np.ndarray
    c1: np.ndarray


@dataclass(frozen=True, eq=False)
class ACSTSMCtGains(_Gains):
    """Adaptive classical super-twisting SMC (3.75), Shtessel adaptation (3.76–3.77)."""

    controller: ClassVar[str] = "ACSTSMC_t"
    c1: np.ndarray
    alpha_i: np.ndarray
    eta_alpha: np.ndarray
    eta_beta: np.ndarray
    mu: np.ndarray
    alpha_m: np.ndarray
    eta_D: np.ndarray
    alpha_max: np.ndarray
