"""Registry of the thesis's sliding-mode controllers: gains, bounds, defaults and shipped presets.

Names are the thesis's, case-sensitive: CSMC, ISMC, ISMC_h, ISMC_b, AISMC_p, AISMC_ph, AISMC_r,
AISMC_rh, CSTSMC, ACSTSMC_t. The active (AFTC) variants use the same gains; the fault
compensation (3.1) is a separate block of the diagram.

Each controller has a frozen gains dataclass whose fields are per-DoF arrays for X, Y, Z, φ, θ,
ψ, shape (6,) or, for a population, (B, 6). Construction validates: last axis of length 6,
finite values (only ``alpha_max`` may be +inf, "no ceiling"), and the admissible range of each
field (e.g. k ≥ 0, c1 > 0, λ > 0, α_max ≥ α_m). The errors name the controller, field and DoF.

Tuning bounds (:func:`tuning_bounds`) are the thesis's tables and depend on the vehicle:

* LARGE_AM (Ch 6): upper limits of Table 6.2 (first-order SMCs) and Table 6.3 (STSMCs). The
  thesis prints no lower limits for Ch 6; 1e-6 is used, the smallest value in Table 6.4.
* CRAZYFLIE, CRAZYFLIE_AM (Ch 5 / 7): Table 5.3 (min 0.1; max per DoF group) for k1, k2, c1,
  c2, λ, the only gains it lists (it was written for ISMC_b on the Crazyflie); the other fields
  use the Table 6.2 / 6.3 limits with the 1e-6 floor. The super-twisting k1, k2 (other meanings)
  always use Table 6.3.

Only the gains the thesis tuned are in the tuning vector (Table 6.2 / 6.3, Figs 6.8–6.19); α_m,
η_D, α_max, r_0m, r_1m stay fixed (Ch 7.2 keeps them constant too).

Reading of the tables: the row printed "η_β" for the Plestan controllers in Tables 6.4, 7.2 and
7.3 is taken as η_D of 3.37 (Plestan's law has no β; η_D is its only other positive constant).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from aerialftc.frames import DOF_NAMES
from aerialftc.systems.smc import STRUCTURES, SMCStructure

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


# -- tuning bounds -------------------------------------------------------------------------------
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
_CRAZYFLIE_NAMES = ("CRAZYFLIE", "CRAZYFLIE_AM")
_LARGE_NAMES = ("LARGE_AM",)


def _vehicle_key(vehicle_name: str) -> str:
    name = str(vehicle_name).upper()
    if name not in _CRAZYFLIE_NAMES + _LARGE_NAMES:
        raise ValueError(
            f"unknown vehicle {vehicle_name!r}; choose one of "
            f"{', '.join(_CRAZYFLIE_NAMES + _LARGE_NAMES)}"
        )
    return name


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


# -- defaults and presets ------------------------------------------------------------------------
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


__all__ = [
    "ACSTSMCtGains",
    "AISMCpGains",
    "AISMCphGains",
    "AISMCrGains",
    "AISMCrhGains",
    "CONTROLLER_NAMES",
    "CSMCGains",
    "CSTSMCGains",
    "ControllerSpec",
    "ISMCGains",
    "ISMCbGains",
    "ISMChGains",
    "PRESETS",
    "Preset",
    "check_tuning_bounds",
    "controller_spec",
    "default_gains",
    "field_bounds",
    "gains_from_mapping",
    "gains_from_vector",
    "gains_to_vector",
    "preset",
    "tuning_bounds",
    "tuning_labels",
]
