"""Sliding-mode control of the thesis (Ch 3.3.2–3.7): the cascade, the controller kernel, its
packed gains and state (the elementwise laws themselves are in :mod:`aerialftc.systems.smc_laws`,
re-exported here).

Every function works on arrays with leading batch axes: per-DoF quantities have shape (..., 6)
in the order X, Y, Z, roll φ, pitch θ, yaw ψ (:data:`aerialftc.frames.DOF_NAMES`). Gains are any
object whose attributes (``k1``, ``k2``, ``c1`` …, see :mod:`aerialftc.controllers`) broadcast to
(..., 6), so one call can advance a whole population of gain sets and states (tuning).

Equations
---------
* surfaces: classical s = c1·e + ė (3.15), integral s = c1·e + ė + c2·∫e (3.30), e = x − x_d (3.17)
* reaching functions σ: sgn (3.19–3.20), tanh(s/λ) (3.22), sat(s/λ) (3.23–3.24)
* U = U_eq + U_D (3.14): U_eq = b⁻¹(−c1·ė − c2·e + ẍ_d − f) (3.25, 3.31),
  U_D = b⁻¹(−k1·σ − k2·s) (3.18), adaptive U_D = b⁻¹(−α·σ − k2·s) (3.35–3.36)
* Plestan adaptation (3.37), Roy adaptation (3.44–3.46), super-twisting (3.60–3.61),
  adaptive super-twisting with Shtessel adaptation (3.74–3.77)
* cascade: virtual inputs U_x, U_y (3.4–3.5) → desired φ_d, θ_d (3.6–3.7); model terms (3.13)

Signs (see :mod:`aerialftc.frames`)
-----------------------------------
Angles are the thesis's (pitch nose-up positive, U3 the moment about −y). θ̈ ≈ U3/I_yy holds as
printed in 3.13, but the Coriolis terms a_2..a_4 of 3.13 are written for right-handed angles; in
thesis angles (q_rh ≈ −θ̇) the consistent terms are
a2 = −(I_yy−I_zz)/I_xx·θ̇ψ̇, a3 = −(I_zz−I_xx)/I_yy·φ̇ψ̇, a4 = −(I_xx−I_yy)/I_zz·θ̇φ̇.
3.4–3.5 are rows 1–2 of the third column of ^E R_B (2.11, :func:`frames.rotation_body_to_world`),
and 3.6–3.7 invert them exactly: both hold as printed in thesis angles.

Discretisation (one call of :func:`smc_update` = one control period dt, as the 500 Hz firmware)
------------------------------------------------------------------------------------------------
Forward Euler: the control at step k uses the controller states at k (∫e, α, r0, r1, U_B), then
every state advances with its rate evaluated at k. Adaptive gains are projected so that a step
never carries them from above their floor (α_m, r_0m, r_1m) to below it, nor from below a ceiling
(α_max) to above it; below the floor 3.37/3.76 apply as printed (α̇ = η_D).

Desired attitude derivatives: the thesis gives no expression for φ̇_d, φ̈_d, θ̇_d, θ̈_d. They
come from a critically damped second-order state-variable filter on (φ_d, θ_d), natural
frequency ``filter_omega`` (rad/s), stepped by semi-implicit Euler; its states are controller
state (:class:`SMCState`). Its acceleration is bounded by ω²·Δθ_d for a jump Δθ_d (a discrete
second difference of a switching sgn command would be of order Δθ_d/dt²).

Guards not in the thesis: the arcsin arguments of 3.6–3.7 are clipped to ±sin(max_tilt); U1 in
3.6–3.7 is floored at a small positive value; cos θ·cos φ in b_1 is floored at 0.1.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from aerialftc.frames import STATE_SIZE, wrap_angle
from aerialftc.jit import batch_rows, loop_njit, njit
from aerialftc.systems.smc_laws import (  # re-exported: the laws are part of this module's API
    ADAPTATION_CODES,
    REACHING_CODES,
    classical_surface,
    corrective_control,
    equivalent_control,
    equivalent_control_ufunc,
    integral_surface,
    plestan_gain_rate,
    projected_euler_step,
    projected_euler_ufunc,
    reach_by_code,
    reaching_function,
    roy_gain,
    roy_gain_rates,
    roy_r0_rate,
    roy_r1_rate,
    sat_reaching,
    shtessel_beta,
    shtessel_gain_rate,
    sign_reaching,
    super_twisting_control,
    super_twisting_integral_rate,
    tanh_reaching,
)
from aerialftc.vehicles import GRAVITY

DEFAULT_MAX_TILT = np.pi / 6  # rad, guard on φ_d, θ_d (not in the thesis)
DEFAULT_FILTER_OMEGA = 50.0  # rad/s, desired-attitude derivative filter (not in the thesis)
_MIN_COS_TILT = 0.1  # floor on cos θ·cos φ in b_1 (3.13)
_MIN_THRUST_FRACTION = 1e-3  # floor on U1 / (m g) inside 3.6–3.7


class SMCStructure(NamedTuple):
    """What distinguishes the controllers of the family."""

    surface: str  # "classical" (3.15) or "integral" (3.30)
    reaching: str  # "sgn" (3.19), "tanh" (3.22) or "sat" (3.23)
    adaptation: str | None  # None, "plestan" (3.37), "roy" (3.44–3.46), "shtessel" (3.76–3.77)
    super_twisting: bool  # 3.60–3.61 / 3.74–3.75


STRUCTURES: dict[str, SMCStructure] = {
    "CSMC": SMCStructure("classical", "sgn", None, False),  # 3.26
    "ISMC": SMCStructure("integral", "sgn", None, False),  # 3.31
    "ISMC_h": SMCStructure("integral", "tanh", None, False),  # 3.31 with 3.22
    "ISMC_b": SMCStructure("integral", "sat", None, False),  # 3.31 with 3.23
    "AISMC_p": SMCStructure("integral", "sgn", "plestan", False),  # 3.36 + 3.37
    "AISMC_ph": SMCStructure("integral", "tanh", "plestan", False),
    "AISMC_r": SMCStructure("integral", "sgn", "roy", False),  # 3.36 + 3.44–3.46
    "AISMC_rh": SMCStructure("integral", "tanh", "roy", False),
    "CSTSMC": SMCStructure("classical", "sgn", None, True),  # 3.61
    "ACSTSMC_t": SMCStructure("classical", "sgn", "shtessel", True),  # 3.75 + 3.76–3.77
}


class VehicleTerms(NamedTuple):
    """Model constants used by the controller (3.13); each may be a scalar or shape (...,)."""

    mass: float | np.ndarray  # kg, total mass (quadrotor + arm)
    I_xx: float | np.ndarray  # kg·m²
    I_yy: float | np.ndarray  # kg·m²
    I_zz: float | np.ndarray  # kg·m²
    gravity: float = GRAVITY  # m/s²

    @classmethod
    def from_vehicle(cls, vehicle) -> VehicleTerms:
        """Terms of a :class:`aerialftc.vehicles.Vehicle`: total mass, body inertias."""
        return cls(vehicle.mass, vehicle.I_xx, vehicle.I_yy, vehicle.I_zz, GRAVITY)


class SMCState(NamedTuple):
    """Controller states advanced by :func:`smc_update` (unused blocks stay at their start)."""

    integral: np.ndarray  # (..., 6) ∫e dτ of 3.30
    alpha: np.ndarray  # (..., 6) adaptive gain α of 3.37 / 3.76
    r0: np.ndarray  # (..., 6) Roy r0 (3.45)
    r1: np.ndarray  # (..., 6) Roy r1 (3.46)
    u_b: np.ndarray  # (..., 6) super-twisting integral U_B (3.60 / 3.74), an acceleration
    att_filter: np.ndarray  # (..., 2) filtered φ_d, θ_d
    att_filter_rate: np.ndarray  # (..., 2) filtered φ̇_d, θ̇_d
    started: np.ndarray  # (...,) 0 before the first update (filter not yet initialised), else 1


# -- model terms and the cascade -----------------------------------------------------------------
@loop_njit
def model_terms_into(mass, I_xx, I_yy, I_zz, gravity, phi, theta, phid, thetad, psid, f, b_inv):
    """Write f(x) and b(x)⁻¹ of eq 3.11–3.13 (thesis angles) into ``f``, ``b_inv`` (6,) (kernel)."""
    f[0] = 0.0
    f[1] = 0.0
    f[2] = -gravity  # a_1
    f[3] = -(I_yy - I_zz) / I_xx * thetad * psid  # a_2, 3.13 in thesis angles
    f[4] = -(I_zz - I_xx) / I_yy * phid * psid  # a_3, 3.13 in thesis angles
    f[5] = -(I_xx - I_yy) / I_zz * thetad * phid  # a_4, 3.13 in thesis angles
    b_inv[0] = 1.0  # b_x = b_y = 1
    b_inv[1] = 1.0
    b_inv[2] = mass / max(np.cos(theta) * np.cos(phi), _MIN_COS_TILT)  # 1/b_1
    b_inv[3] = I_xx  # 1/b_2
    b_inv[4] = I_yy  # 1/b_3
    b_inv[5] = I_zz  # 1/b_4


@njit
def _model_terms_batch(vt, pose, rate, f, b_inv):
    for i in range(pose.shape[0]):
        model_terms_into(
            vt[i, 0], vt[i, 1], vt[i, 2], vt[i, 3], vt[i, 4],
            pose[i, 3], pose[i, 4], rate[i, 3], rate[i, 4], rate[i, 5], f[i], b_inv[i],
        )  # fmt: skip


def _terms_lead(vt: VehicleTerms):
    """The batch shape of the vehicle terms (all five broadcast together)."""
    shapes = [np.shape(v) for v in vt]
    if not any(shapes):  # one vehicle: the per-step path
        return ()
    try:
        return np.broadcast_shapes(*shapes)
    except ValueError:
        raise ValueError(f"vehicle terms do not broadcast: shapes {shapes}") from None


def _terms_rows(vt: VehicleTerms, lead):
    """(n, 5) rows of mass, I_xx, I_yy, I_zz, g broadcast to the leading shape ``lead``."""
    if not lead:  # one vehicle: the per-step path
        return np.array([vt], dtype=float)
    cols = [np.broadcast_to(np.asarray(v, dtype=float), lead) for v in vt]
    return np.ascontiguousarray(np.stack(cols, axis=-1).reshape(-1, 5))


def model_terms(vt: VehicleTerms, pose, pose_rate):
    """f(x) and b(x)⁻¹ of eq 3.11–3.13 in thesis angles, shapes (..., 6) each.

    b⁻¹ maps the commanded accelerations to (U_x, U_y, U1, U2, U3, U4); a_2..a_4 carry the sign
    correction for the thesis pitch described in the module docstring (3.13, frames.py).
    """
    rows, lead = batch_rows(
        pose, pose_rate, widths=(6, 6), names=("pose", "pose_rate"), lead=_terms_lead(vt)
    )
    f, b_inv = np.empty_like(rows[0]), np.empty_like(rows[0])
    _model_terms_batch(_terms_rows(vt, lead), rows[0], rows[1], f, b_inv)
    return f.reshape(lead + (6,)), b_inv.reshape(lead + (6,))


def attitude_to_virtual(phi, theta, psi, u1, mass):
    """(U_x, U_y) produced by thrust U1 at attitude (φ, θ, ψ), eq 3.4–3.5."""
    cphi, sphi = np.cos(phi), np.sin(phi)
    sth = np.sin(theta)
    cpsi, spsi = np.cos(psi), np.sin(psi)
    u_x = (-cpsi * sth * cphi + spsi * sphi) * u1 / mass  # 3.4
    u_y = (-spsi * sth * cphi - cpsi * sphi) * u1 / mass  # 3.5
    return u_x, u_y


@loop_njit
def virtual_to_attitude_pair(u_x, u_y, u1, psi_d, mass, max_tilt):
    """Desired (φ_d, θ_d) from the virtual inputs, eq 3.6–3.7 (kernel; see virtual_to_attitude)."""
    smax = np.sin(max_tilt)
    u1 = max(u1, _MIN_THRUST_FRACTION * mass * GRAVITY)
    cpsi, spsi = np.cos(psi_d), np.sin(psi_d)
    ratio = mass / u1
    sphi = min(max(ratio * (spsi * u_x - cpsi * u_y), -smax), smax)  # 3.6
    phi = np.arcsin(sphi)
    sth = -ratio / np.cos(phi) * (cpsi * u_x + spsi * u_y)  # 3.7
    return phi, np.arcsin(min(max(sth, -smax), smax))


@njit
def _virtual_to_attitude_batch(a, max_tilt, out):
    for i in range(a.shape[0]):
        out[i, 0], out[i, 1] = virtual_to_attitude_pair(
            a[i, 0], a[i, 1], a[i, 2], a[i, 3], a[i, 4], max_tilt
        )


def virtual_to_attitude(u_x, u_y, u1, psi_d, mass, max_tilt=DEFAULT_MAX_TILT):
    """Desired (φ_d, θ_d) from the virtual inputs, eq 3.6–3.7; shape (..., 2).

    Exact inverse of 3.4–3.5 (with ψ = ψ_d) while both arcsin arguments are within
    ±sin(max_tilt); beyond that each angle is limited to ±max_tilt.
    """
    args = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (u_x, u_y, u1, psi_d, mass)))
    lead = args[0].shape
    rows = np.ascontiguousarray(np.stack(args, axis=-1).reshape(-1, 5))
    out = np.empty((rows.shape[0], 2))
    _virtual_to_attitude_batch(rows, float(max_tilt), out)
    return out.reshape(lead + (2,))


@loop_njit
def attitude_filter_step(att_d, pos, rate, started, dt, omega):
    """One step of the critically damped filter of one desired angle (kernel, scalars).

    ẍ_f = ω²(x_d − x_f) − 2ω·ẋ_f by semi-implicit Euler; returns (rate, acceleration, new x_f,
    new ẋ_f). Before the first update (``started`` = 0) the filter starts at rest on x_d.
    """
    if not started > 0:
        pos, rate = att_d, 0.0
    acc = omega * omega * (att_d - pos) - 2.0 * omega * rate
    new_rate = rate + dt * acc
    return rate, acc, pos + dt * new_rate, new_rate


@njit
def _attitude_filter_batch(a, dt, omega, out):
    for i in range(a.shape[0]):
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = attitude_filter_step(
            a[i, 0], a[i, 1], a[i, 2], a[i, 3], dt, omega
        )


def attitude_reference_filter(att_d, att_filter, att_filter_rate, started, dt, omega):
    """Rates and accelerations of (φ_d, θ_d) from a critically damped 2nd-order filter.

    ẍ_f = ω²(x_d − x_f) − 2ω·ẋ_f; returns (rate, acceleration, new x_f, new ẋ_f), semi-implicit
    Euler. Before the first update (``started`` = 0) the filter starts at rest on x_d.
    """
    started = np.asarray(started, dtype=float)[..., None]
    args = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (att_d, att_filter, att_filter_rate, started))
    )
    lead = args[0].shape
    rows = np.ascontiguousarray(np.stack(args, axis=-1).reshape(-1, 4))
    out = np.empty_like(rows)
    _attitude_filter_batch(rows, float(dt), float(omega), out)
    out = out.reshape(lead + (4,))
    return out[..., 0], out[..., 1], out[..., 2], out[..., 3]


def structure_of(name_or_structure) -> SMCStructure:
    """The :class:`SMCStructure` of a thesis controller name (case-sensitive) or a structure."""
    if isinstance(name_or_structure, SMCStructure):
        return name_or_structure
    try:
        return STRUCTURES[name_or_structure]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown controller {name_or_structure!r}; choose one of {', '.join(STRUCTURES)}"
        ) from None


def structure_codes(name_or_structure) -> np.ndarray:
    """The kernel's integer form of a structure: (integral, reaching, adaptation, twisting).

    integral 1 for 3.30 (0 for 3.15); reaching 0 sgn, 1 tanh, 2 sat; adaptation 0 none,
    1 Plestan, 2 Roy, 3 Shtessel; twisting 1 for the super-twisting family.
    """
    st = structure_of(name_or_structure)
    return np.array(
        [
            int(st.surface == "integral"),
            REACHING_CODES[st.reaching],
            ADAPTATION_CODES[st.adaptation],
            int(st.super_twisting),
        ],
        dtype=np.int64,
    )


def initial_state(name_or_structure, gains, batch_shape=()) -> SMCState:
    """Controller states at t = 0: zero integrals, α = α_i, r0 = r_0i, r1 = r_1i, filter idle."""
    st = structure_of(name_or_structure)
    _require_gain_fields(st, gains, _INITIAL_FIELDS.get(st.adaptation, ()), "initial_state")
    shape = tuple(batch_shape) + (6,)
    zeros = np.zeros(shape)
    alpha = zeros
    r0 = r1 = zeros
    if st.adaptation in ("plestan", "shtessel"):
        alpha = np.broadcast_to(gains.alpha_i, shape).astype(float)
    if st.adaptation == "roy":
        r0 = np.broadcast_to(gains.r0_i, shape).astype(float)
        r1 = np.broadcast_to(gains.r1_i, shape).astype(float)
    z2 = np.zeros(tuple(batch_shape) + (2,))
    return SMCState(zeros, alpha, r0, r1, zeros.copy(), z2, z2.copy(), np.zeros(batch_shape))


# -- the packed forms the kernel reads -----------------------------------------------------------
GAIN_FIELDS = (
    "k1", "k2", "c1", "c2", "lam", "eta_alpha", "mu", "alpha_m", "eta_D", "alpha_max",
    "rho0", "rho1", "r0_m", "r1_m", "eta_beta",
)  # fmt: skip
"""Rows of a packed gain array (:func:`pack_gains`); a field a controller lacks is NaN."""
_G = {name: i for i, name in enumerate(GAIN_FIELDS)}
CTRL_STATE_SIZE = 35
"""Packed :class:`SMCState`: ∫e, α, r0, r1, U_B (6 each), filter x_f, ẋ_f (2 each), started."""
_STATE_WIDTHS = (6, 6, 6, 6, 6, 2, 2)  # SMCState fields but ``started`` (a scalar per vehicle)
_CTRL_SLICES = {
    "integral": slice(0, 6), "alpha": slice(6, 12), "r0": slice(12, 18), "r1": slice(18, 24),
    "u_b": slice(24, 30), "att_filter": slice(30, 32), "att_filter_rate": slice(32, 34),
    "started": slice(34, 35),
}  # fmt: skip


_INITIAL_FIELDS = {"plestan": ("alpha_i",), "shtessel": ("alpha_i",), "roy": ("r0_i", "r1_i")}


def required_gain_fields(name_or_structure) -> tuple[str, ...]:
    """The :data:`GAIN_FIELDS` the kernel reads for a structure (those a gains object must have).

    c1 always; c2 for the integral surface; λ for tanh / sat; k2 for the first-order laws and
    the fixed-gain super-twisting (its β); k1 for the fixed-gain laws; η_α, μ, α_m, η_D, α_max
    for Plestan / Shtessel; ρ0, ρ1, r_0m, r_1m for Roy; η_β for Shtessel (3.77).
    """
    st = structure_of(name_or_structure)
    need = ["c1"] + (["c2"] if st.surface == "integral" else [])
    if not st.super_twisting:
        need += ["lam"] if st.reaching in ("tanh", "sat") else []
        need += ["k1", "k2"] if st.adaptation is None else ["k2"]
    elif st.adaptation != "shtessel":
        need += ["k1", "k2"]
    if st.adaptation in ("plestan", "shtessel"):
        need += ["eta_alpha", "mu", "alpha_m", "eta_D", "alpha_max"]
    if st.adaptation == "roy":
        need += ["rho0", "rho1", "r0_m", "r1_m"]
    if st.adaptation == "shtessel":
        need += ["eta_beta"]
    return tuple(need)


def _require_gain_fields(st: SMCStructure, gains, fields, where):
    missing = [f for f in fields if getattr(gains, f, None) is None]
    if missing:
        name = next((n for n, v in STRUCTURES.items() if v == st), str(st))
        raise ValueError(
            f"{where}: {name} needs gain(s) {', '.join(missing)}, which "
            f"{type(gains).__name__} lacks"
        )


_REQUIRED_ROWS: dict[tuple, np.ndarray] = {}


@njit
def _any_nan_in_rows(G, rows):
    for p in range(G.shape[0]):
        for r in rows:
            for j in range(G.shape[2]):
                if np.isnan(G[p, r, j]):
                    return True
    return False


def _check_packed_gains(st: SMCStructure, G: np.ndarray) -> None:
    """A packed gain array must be (..., 15, 6) with no NaN in the rows the structure reads."""
    if G.ndim < 2 or G.shape[-2:] != (len(GAIN_FIELDS), 6):
        raise ValueError(
            f"packed gains must have shape (..., {len(GAIN_FIELDS)}, 6), got {G.shape}"
        )
    rows = _REQUIRED_ROWS.get(st)
    if rows is None:
        rows = _REQUIRED_ROWS[st] = np.array([_G[f] for f in required_gain_fields(st)])
    if _any_nan_in_rows(G.reshape((-1,) + G.shape[-2:]), rows):
        bad = np.isnan(G[..., rows, :])
        missing = [GAIN_FIELDS[r] for r in rows[bad.reshape(-1, len(rows), 6).any(axis=(0, 2))]]
        name = next((n for n, v in STRUCTURES.items() if v == st), str(st))
        raise ValueError(f"{name} needs gain(s) {', '.join(missing)} (missing or NaN)")


def pack_gains(gains, structure=None) -> np.ndarray:
    """(..., 15, 6) array of a gains object's fields in :data:`GAIN_FIELDS` order (NaN if absent).

    Fields broadcast to (..., 6). With a ``structure`` (name or :class:`SMCStructure`), a field
    it needs (:func:`required_gain_fields`) that the object lacks is a ValueError. A packed array
    passed to :func:`smc_update` is checked for the same (no NaN there) and then used as is.
    """
    if structure is not None:
        st = structure_of(structure)
        _require_gain_fields(st, gains, required_gain_fields(st), "gains")
    values = [getattr(gains, name, np.nan) for name in GAIN_FIELDS]
    values = [np.asarray(np.nan if v is None else v, dtype=float) for v in values]
    lead = np.broadcast_shapes(*(v.shape[:-1] if v.ndim else () for v in values))
    return np.stack([np.broadcast_to(v, lead + (6,)) for v in values], axis=-2)


def pack_state(ctrl_state: SMCState) -> np.ndarray:
    """(..., 35) packed form of an :class:`SMCState` (layout :data:`CTRL_STATE_SIZE`)."""
    parts = [np.asarray(getattr(ctrl_state, f), dtype=float) for f in SMCState._fields]
    parts[-1] = parts[-1][..., None]
    for f, p, k in zip(SMCState._fields[:-1], parts, _STATE_WIDTHS, strict=False):
        if p.shape[-1:] != (k,):
            raise ValueError(f"ctrl_state.{f} must have a last axis of {k}, got shape {p.shape}")
    leads = {p.shape[:-1] for p in parts}
    if len(leads) > 1:  # the per-step path (one controller) has one leading shape already
        lead = np.broadcast_shapes(*leads)
        parts = [np.broadcast_to(p, lead + p.shape[-1:]) for p in parts]
    return np.concatenate(parts, axis=-1)


def unpack_state(packed) -> SMCState:
    """The :class:`SMCState` of a packed (..., 35) array (views)."""
    packed = np.asarray(packed, dtype=float)
    return SMCState(*(packed[..., _CTRL_SLICES[f]] for f in SMCState._fields[:-1]),
                    packed[..., 34])  # fmt: skip


@loop_njit
def dof_law(codes, i, e, e_dot, acc_d, f, G, cs):
    """(s, b·U) of DoF ``i``: surface 3.15/3.30, reaching law 3.18/3.35/3.44/3.60/3.74, and
    the equivalent control 3.25/3.31 (kernel)."""
    c1 = G[2, i]
    c2 = G[3, i] if codes[0] == 1 else 0.0
    if codes[0] == 1:
        s = integral_surface(e[i], e_dot[i], cs[i], c1, c2)  # 3.30
    else:
        s = classical_surface(e[i], e_dot[i], c1)  # 3.15
    adaptation = codes[2]
    if codes[3] == 1:
        gain = cs[6 + i] if adaptation == 3 else G[0, i]
        reach = super_twisting_control(s, gain, cs[24 + i])  # 3.60 / 3.74
    else:
        sigma = reach_by_code(codes[1], s, G[4, i])
        if adaptation == 2:
            gain = roy_gain(cs[12 + i], cs[18 + i], e[i])  # 3.44
        elif adaptation == 1 or adaptation == 3:
            gain = cs[6 + i]
        else:
            gain = G[0, i]
        reach = corrective_control(1.0, s, sigma, gain, G[1, i])  # 3.18 / 3.35 with b = 1
    return s, reach + equivalent_control_ufunc(1.0, e[i], e_dot[i], acc_d[i], f[i], c1, c2)


@loop_njit
def tracking_errors_into(state, ref, e, e_dot, acc_d):
    """e = x − x_d, ė and ẍ_d (3.17) of the directly commanded DoFs X, Y, Z, ψ (ψ wrapped)
    into the (6,) ``e``, ``e_dot``, ``acc_d``; the roll and pitch entries are set to 0 (kernel)."""
    e[:] = 0.0
    e_dot[:] = 0.0
    acc_d[:] = 0.0
    for i in range(3):
        e[i] = state[i] - ref[i]
        e_dot[i] = state[6 + i] - ref[4 + i]
        acc_d[i] = ref[8 + i]
    e[5] = wrap_angle(state[5] - ref[3])
    e_dot[5] = state[11] - ref[7]
    acc_d[5] = ref[11]


@loop_njit
def advance_dof_state(codes, i, s, e_i, G, cs, cs_out, dt):
    """Advance DoF ``i``'s controller states (∫e, α, r0, r1, U_B in the packed ``cs``) by one
    forward-Euler step into ``cs_out`` from its surface ``s`` and error ``e_i`` (kernel)."""
    adaptation = codes[2]
    cs_out[i] = cs[i] + dt * e_i if codes[0] == 1 else cs[i]
    alpha, r0, r1, u_b = cs[6 + i], cs[12 + i], cs[18 + i], cs[24 + i]
    if adaptation == 1 or adaptation == 3:
        if adaptation == 1:
            rate = plestan_gain_rate(alpha, s, G[5, i], G[6, i], G[7, i], G[8, i])  # 3.37
        else:
            rate = shtessel_gain_rate(alpha, s, G[5, i], G[6, i], G[7, i], G[8, i])  # 3.76
        alpha = projected_euler_ufunc(alpha, rate, dt, G[7, i], G[9, i])
    elif adaptation == 2:
        d0 = roy_r0_rate(r0, s, G[10, i])  # 3.45
        d1 = roy_r1_rate(r1, s, e_i, G[11, i])  # 3.46
        r0 = projected_euler_ufunc(r0, d0, dt, G[12, i], np.inf)
        r1 = projected_euler_ufunc(r1, d1, dt, G[13, i], np.inf)
    if codes[3] == 1:
        beta = shtessel_beta(cs[6 + i], G[14, i]) if adaptation == 3 else G[1, i]
        u_b = u_b + dt * super_twisting_integral_rate(s, beta)  # 3.60 / 3.74
    cs_out[6 + i], cs_out[12 + i], cs_out[18 + i], cs_out[24 + i] = alpha, r0, r1, u_b


@loop_njit
def smc_step(codes, vt, G, state, ref, cs, dt, max_tilt, filter_omega, has_cmd, cmd,
             U_out, s_out, att_out, cs_out, work):  # fmt: skip
    """One control period of the cascaded 6-DoF sliding-mode controller for one vehicle (kernel).

    ``codes`` from :func:`structure_codes`, ``vt`` (5,: mass, I_xx, I_yy, I_zz, g), ``G`` (15, 6)
    from :func:`pack_gains`, ``state`` (21,), ``ref`` (12,), ``cs`` (35,) from
    :func:`pack_state`; ``cmd`` (6,) is used when ``has_cmd``. Writes U (4,), s (6,), φ_d, θ_d
    (2,) and the next packed state (35,); ``work`` is scratch of at least :data:`SMC_WORK`
    floats. See :func:`smc_update` for the meaning.
    """
    f, b_inv = work[0:6], work[6:12]
    model_terms_into(vt[0], vt[1], vt[2], vt[3], vt[4], state[3], state[4], state[9], state[10],
                     state[11], f, b_inv)  # fmt: skip
    # errors of the directly commanded DoFs X, Y, Z, ψ (3.17); φ, θ filled after 3.6–3.7
    e, e_dot, acc_d = work[12:18], work[18:24], work[24:30]
    tracking_errors_into(state, ref, e, e_dot, acc_d)
    att_rate, att_acc = work[30:32], work[32:34]
    if not has_cmd:
        # pass 1: X, Y, Z → U_x, U_y, U1 → φ_d, θ_d (3.4–3.7)
        _, vx = dof_law(codes, 0, e, e_dot, acc_d, f, G, cs)
        _, vy = dof_law(codes, 1, e, e_dot, acc_d, f, G, cs)
        _, vz = dof_law(codes, 2, e, e_dot, acc_d, f, G, cs)
        att_out[0], att_out[1] = virtual_to_attitude_pair(
            vx, vy, b_inv[2] * vz, ref[3], vt[0], max_tilt
        )
        for j in range(2):
            att_rate[j], att_acc[j], cs_out[30 + j], cs_out[32 + j] = attitude_filter_step(
                att_out[j], cs[30 + j], cs[32 + j], cs[34], dt, filter_omega
            )
    else:
        # altitude-and-attitude control: φ_d, θ_d and their derivatives given; X, Y free
        for j in range(2):
            att_out[j] = cmd[j]
            att_rate[j] = cmd[2 + j]
            att_acc[j] = cmd[4 + j]
            cs_out[30 + j] = cmd[j]
            cs_out[32 + j] = cmd[2 + j]
            e[j] = 0.0
            e_dot[j] = 0.0
            acc_d[j] = 0.0  # f of X, Y is 0 too (3.13)
    for j in range(2):
        e[3 + j] = state[3 + j] - att_out[j]
        e_dot[3 + j] = state[9 + j] - att_rate[j]
        acc_d[3 + j] = att_acc[j]
    # pass 2: all six DoFs with the attitude errors in place
    for i in range(6):
        s_out[i], v = dof_law(codes, i, e, e_dot, acc_d, f, G, cs)
        if i >= 2:
            U_out[i - 2] = b_inv[i] * v
    if has_cmd:
        s_out[0] = 0.0  # X, Y uncontrolled (a ∫e held from before would otherwise show)
        s_out[1] = 0.0
    # advance the controller states by forward Euler
    for i in range(6):
        advance_dof_state(codes, i, s_out[i], e[i], G, cs, cs_out, dt)
    cs_out[34] = 1.0


SMC_WORK = 34
"""Scratch floats :func:`smc_step` needs."""
_ZERO_CMD = np.zeros(6)
_SMC_ARGS = ("state", "reference (X, Y, Z, ψ | rates | accelerations)", "ctrl_state (packed)",
             "attitude_command")  # fmt: skip


@njit
def _smc_batch(codes, vt, G, state, ref, cs, dt, max_tilt, filter_omega, has_cmd, cmd,
               U, s, att, cs_new):  # fmt: skip
    work = np.empty(SMC_WORK)
    for i in range(state.shape[0]):
        smc_step(codes, vt[i], G[i], state[i], ref[i], cs[i], dt, max_tilt, filter_omega,
                 has_cmd, cmd[i], U[i], s[i], att[i], cs_new[i], work)  # fmt: skip


def smc_update(
    name_or_structure,
    vehicle_terms: VehicleTerms,
    gains,
    state,
    reference,
    ctrl_state: SMCState,
    dt: float,
    *,
    max_tilt: float = DEFAULT_MAX_TILT,
    filter_omega: float = DEFAULT_FILTER_OMEGA,
    attitude_command=None,
):
    """One control period of the cascaded 6-DoF sliding-mode controller.

    Parameters
    ----------
    name_or_structure : str or SMCStructure
        Thesis controller name ("CSMC", "ISMC", …, "ACSTSMC_t") or its structure.
    vehicle_terms : VehicleTerms
        Total mass, inertias and g used in 3.13.
    gains : object or ndarray
        Attributes broadcastable to (..., 6) as needed by the structure (k1, k2, c1, c2, lam,
        eta_alpha, mu, alpha_m, eta_D, alpha_max, rho0, rho1, r0_m, r1_m, eta_beta), or their
        packed (..., 15, 6) form from :func:`pack_gains`.
    state : array (..., 21)
        The thesis ``state`` (frames.py).
    reference : array (..., 12)
        X, Y, Z, ψ positions | velocities | accelerations.
    ctrl_state : SMCState
        States at step k (see :func:`initial_state`).
    dt : float
        Control period, s.
    attitude_command : array (..., 6), optional
        Altitude-and-attitude control (Ch 3.4.5, 4.5): φ_d, θ_d, φ̇_d, θ̇_d, φ̈_d, θ̈_d (thesis
        signs) used instead of the cascade 3.4–3.7 and its filter. X and Y are then not
        controlled: their errors, surfaces and integrals are held at zero. The filter states
        follow the command so that the cascade could take over without a jump.

    Returns
    -------
    U : array (..., 4)
        Desired U1 (N), U2, U3, U4 (N·m), thesis signs.
    surface : array (..., 6)
        s at step k for X, Y, Z, φ, θ, ψ.
    desired_attitude : array (..., 2)
        φ_d, θ_d (rad), eq 3.6–3.7 (or the commanded attitude).
    new_ctrl_state : SMCState
        States at step k + 1 (forward Euler).

    The law itself is the kernel :func:`smc_step`; this function broadcasts the batch, packs
    the arguments and loops it.

    Example
    -------
    >>> terms = VehicleTerms.from_vehicle(LARGE_AM)
    >>> st = initial_state("ISMC", gains, (1000,))
    >>> U, s, att, st = smc_update("ISMC", terms, gains, x, r, st, 0.002)
    """
    st = structure_of(name_or_structure)
    codes = structure_codes(st)
    G = gains if isinstance(gains, np.ndarray) else pack_gains(gains, st)
    _check_packed_gains(st, G)
    if not dt > 0:
        raise ValueError(f"dt must be a positive control period (s), got {dt!r}")
    cs = pack_state(ctrl_state)
    has_cmd = attitude_command is not None
    cmd = _ZERO_CMD if not has_cmd else attitude_command
    terms_lead = _terms_lead(vehicle_terms)
    gains_lead = G.shape[:-2] if not terms_lead else np.broadcast_shapes(G.shape[:-2], terms_lead)
    (state, reference, cs, cmd), lead = batch_rows(
        state, reference, cs, cmd, widths=(STATE_SIZE, 12, CTRL_STATE_SIZE, 6),
        names=_SMC_ARGS, lead=gains_lead,
    )  # fmt: skip
    if G.shape[:-2] != lead:
        G = np.broadcast_to(G, lead + G.shape[-2:])
    G = np.ascontiguousarray(G.reshape((-1,) + G.shape[-2:]))
    n = state.shape[0]
    U, s, att = np.empty((n, 4)), np.empty((n, 6)), np.empty((n, 2))
    cs_new = np.empty((n, CTRL_STATE_SIZE))
    _smc_batch(
        codes, _terms_rows(vehicle_terms, lead), G, state, reference, cs, float(dt),
        float(max_tilt), float(filter_omega), has_cmd, cmd, U, s, att, cs_new,
    )  # fmt: skip
    new = unpack_state(cs_new.reshape(lead + (CTRL_STATE_SIZE,)))
    return U.reshape(lead + (4,)), s.reshape(lead + (6,)), att.reshape(lead + (2,)), new


__all__ = [
    "SMC_WORK",
    "advance_dof_state",
    "dof_law",
    "tracking_errors_into",
    "CTRL_STATE_SIZE",
    "GAIN_FIELDS",
    "attitude_filter_step",
    "model_terms_into",
    "pack_gains",
    "required_gain_fields",
    "pack_state",
    "roy_r0_rate",
    "roy_r1_rate",
    "smc_step",
    "structure_codes",
    "unpack_state",
    "virtual_to_attitude_pair",
    "DEFAULT_FILTER_OMEGA",
    "DEFAULT_MAX_TILT",
    "STRUCTURES",
    "SMCState",
    "SMCStructure",
    "VehicleTerms",
    "attitude_reference_filter",
    "attitude_to_virtual",
    "classical_surface",
    "corrective_control",
    "equivalent_control",
    "initial_state",
    "integral_surface",
    "model_terms",
    "plestan_gain_rate",
    "projected_euler_step",
    "reaching_function",
    "roy_gain",
    "roy_gain_rates",
    "sat_reaching",
    "shtessel_beta",
    "shtessel_gain_rate",
    "sign_reaching",
    "smc_update",
    "structure_of",
    "super_twisting_control",
    "super_twisting_integral_rate",
    "tanh_reaching",
]
