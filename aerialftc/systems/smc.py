"""Sliding-mode control laws of the thesis (Ch 3.3.2–3.7) as pure, batched numpy functions.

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

from aerialftc.frames import POSE, POSE_ACCEL, POSE_RATE, REF_ACC, REF_POS, REF_VEL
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


# -- reaching functions --------------------------------------------------------------------------
def sign_reaching(s):
    """σ_D = sgn(s), eq 3.19–3.20 (sgn(0) = 0)."""
    return np.sign(s)


def tanh_reaching(s, lam):
    """σ_H = tanh(s/λ), eq 3.22."""
    return np.tanh(s / lam)


def sat_reaching(s, lam):
    """σ_B = sat(s): s/λ inside the boundary layer |s| < λ, sgn(s) outside, eq 3.23–3.24."""
    return np.minimum(np.maximum(s / lam, -1.0), 1.0)


def reaching_function(kind: str, s, lam=None):
    """σ for ``kind`` in {"sgn", "tanh", "sat"} (3.19, 3.22, 3.23)."""
    if kind == "sgn":
        return np.sign(s)
    if kind == "tanh":
        return np.tanh(s / lam)
    if kind == "sat":
        return np.minimum(np.maximum(s / lam, -1.0), 1.0)  # np.clip is slow on small arrays
    raise ValueError(f"reaching kind must be 'sgn', 'tanh' or 'sat', got {kind!r}")


# -- surfaces and control laws -------------------------------------------------------------------
def classical_surface(e, e_dot, c1):
    """s = c1·e + ė, eq 3.15."""
    return c1 * e + e_dot


def integral_surface(e, e_dot, e_integral, c1, c2):
    """s = c1·e + ė + c2·∫e dτ, eq 3.30."""
    return c1 * e + e_dot + c2 * e_integral


def equivalent_control(b_inv, e, e_dot, acc_d, f, c1, c2=0.0):
    """U_eq = b⁻¹(−c1·ė − c2·e + ẍ_d − f(x)), eq 3.25 (c2 = 0) and the ISMC part of 3.31."""
    return b_inv * (-c1 * e_dot - c2 * e + acc_d - f)


def corrective_control(b_inv, s, sigma, k1, k2):
    """U_D = b⁻¹(−k1·σ − k2·s), eq 3.18; with k1 → α it is the adaptive 3.35."""
    return b_inv * (-k1 * sigma - k2 * s)


def super_twisting_control(s, k1, u_b):
    """The super-twisting reaching term −k1·√|s|·sgn(s) + U_B, eq 3.60 (α for k1: 3.74)."""
    return -k1 * np.sqrt(np.abs(s)) * np.sign(s) + u_b


def super_twisting_integral_rate(s, k2):
    """U̇_B = −k2·sgn(s), eq 3.60 (β for k2: 3.74)."""
    return -k2 * np.sign(s)


def plestan_gain_rate(alpha, s, eta_alpha, mu, alpha_m, eta_D):
    """α̇ of the Plestan law, eq 3.37: η_α·|s|·sgn(|s| − μ) if α > α_m, else η_D."""
    abs_s = np.abs(s)
    return np.where(alpha > alpha_m, eta_alpha * abs_s * np.sign(abs_s - mu), eta_D)


def shtessel_gain_rate(alpha, s, eta_alpha, mu, alpha_m, eta_D):
    """α̇ of the Shtessel law, eq 3.76: η_α·sgn(|s| − μ) if α > α_m, else η_D."""
    return np.where(alpha > alpha_m, eta_alpha * np.sign(np.abs(s) - mu), eta_D)


def shtessel_beta(alpha, eta_beta):
    """β = η_β·α, eq 3.77."""
    return eta_beta * alpha


def roy_gain(r0, r1, e):
    """α = r0 + r1·|e|, eq 3.44."""
    return r0 + r1 * np.abs(e)


def roy_gain_rates(r0, r1, s, e, rho0, rho1):
    """(ṙ0, ṙ1) = (|s| − ρ0·r0, |s|·|e| − ρ1·r1), eq 3.45–3.46."""
    abs_s = np.abs(s)
    return abs_s - rho0 * r0, abs_s * np.abs(e) - rho1 * r1


def projected_euler_step(value, rate, dt, floor, ceiling=np.inf):
    """value + dt·rate, never carried from ≥ floor to below it nor from ≤ ceiling to above it."""
    new = value + dt * rate
    new = np.maximum(new, np.minimum(value, floor))
    return np.minimum(new, np.maximum(value, ceiling))


# -- model terms and the cascade -----------------------------------------------------------------
def model_terms(vt: VehicleTerms, pose, pose_rate):
    """f(x) and b(x)⁻¹ of eq 3.11–3.13 in thesis angles, shapes (..., 6) each.

    b⁻¹ maps the commanded accelerations to (U_x, U_y, U1, U2, U3, U4); a_2..a_4 carry the sign
    correction for the thesis pitch described in the module docstring (3.13, frames.py).
    """
    phi, theta = pose[..., 3], pose[..., 4]
    phid, thetad, psid = pose_rate[..., 3], pose_rate[..., 4], pose_rate[..., 5]
    Ixx, Iyy, Izz = vt.I_xx, vt.I_yy, vt.I_zz
    mass_shape = np.shape(vt.mass)
    shape = pose.shape if not mass_shape else np.broadcast_shapes(pose.shape, mass_shape + (6,))
    f = np.zeros(shape)
    f[..., 2] = -vt.gravity  # a_1
    f[..., 3] = -(Iyy - Izz) / Ixx * thetad * psid  # a_2, 3.13 in thesis angles
    f[..., 4] = -(Izz - Ixx) / Iyy * phid * psid  # a_3, 3.13 in thesis angles
    f[..., 5] = -(Ixx - Iyy) / Izz * thetad * phid  # a_4, 3.13 in thesis angles
    b_inv = np.empty_like(f)
    b_inv[..., 0:2] = 1.0  # b_x = b_y = 1
    b_inv[..., 2] = vt.mass / np.maximum(np.cos(theta) * np.cos(phi), _MIN_COS_TILT)  # 1/b_1
    b_inv[..., 3] = Ixx  # 1/b_2
    b_inv[..., 4] = Iyy  # 1/b_3
    b_inv[..., 5] = Izz  # 1/b_4
    return f, b_inv


def attitude_to_virtual(phi, theta, psi, u1, mass):
    """(U_x, U_y) produced by thrust U1 at attitude (φ, θ, ψ), eq 3.4–3.5."""
    cphi, sphi = np.cos(phi), np.sin(phi)
    sth = np.sin(theta)
    cpsi, spsi = np.cos(psi), np.sin(psi)
    u_x = (-cpsi * sth * cphi + spsi * sphi) * u1 / mass  # 3.4
    u_y = (-spsi * sth * cphi - cpsi * sphi) * u1 / mass  # 3.5
    return u_x, u_y


def virtual_to_attitude(u_x, u_y, u1, psi_d, mass, max_tilt=DEFAULT_MAX_TILT):
    """Desired (φ_d, θ_d) from the virtual inputs, eq 3.6–3.7; shape (..., 2).

    Exact inverse of 3.4–3.5 (with ψ = ψ_d) while both arcsin arguments are within
    ±sin(max_tilt); beyond that each angle is limited to ±max_tilt.
    """
    smax = np.sin(max_tilt)
    u1 = np.maximum(u1, _MIN_THRUST_FRACTION * mass * GRAVITY)
    cpsi, spsi = np.cos(psi_d), np.sin(psi_d)
    ratio = mass / u1
    sphi = np.minimum(np.maximum(ratio * (spsi * u_x - cpsi * u_y), -smax), smax)  # 3.6
    out = np.empty(np.shape(sphi) + (2,))
    out[..., 0] = phi = np.arcsin(sphi)
    sth = -ratio / np.cos(phi) * (cpsi * u_x + spsi * u_y)  # 3.7
    out[..., 1] = np.arcsin(np.minimum(np.maximum(sth, -smax), smax))
    return out


def attitude_reference_filter(att_d, att_filter, att_filter_rate, started, dt, omega):
    """Rates and accelerations of (φ_d, θ_d) from a critically damped 2nd-order filter.

    ẍ_f = ω²(x_d − x_f) − 2ω·ẋ_f; returns (rate, acceleration, new x_f, new ẋ_f), semi-implicit
    Euler. Before the first update (``started`` = 0) the filter starts at rest on x_d.
    """
    if np.all(started):  # the common case: skip the per-element selection
        pos, rate = att_filter, att_filter_rate
    else:
        on = (np.asarray(started) > 0)[..., None]
        pos = np.where(on, att_filter, att_d)
        rate = np.where(on, att_filter_rate, 0.0)
    acc = omega * omega * (att_d - pos) - 2.0 * omega * rate
    new_rate = rate + dt * acc
    return rate, acc, pos + dt * new_rate, new_rate


def _wrap(a):
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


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


def initial_state(name_or_structure, gains, batch_shape=()) -> SMCState:
    """Controller states at t = 0: zero integrals, α = α_i, r0 = r_0i, r1 = r_1i, filter idle."""
    st = structure_of(name_or_structure)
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
    gains : object
        Attributes broadcastable to (..., 6) as needed by the structure (k1, k2, c1, c2, lam,
        eta_alpha, mu, alpha_m, eta_D, alpha_max, rho0, rho1, r0_m, r1_m, eta_beta).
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

    Example
    -------
    >>> terms = VehicleTerms.from_vehicle(LARGE_AM)
    >>> st = initial_state("ISMC", gains, (1000,))
    >>> U, s, att, st = smc_update("ISMC", terms, gains, x, r, st, 0.002)
    """
    st = structure_of(name_or_structure)
    state = np.asarray(state, dtype=float)
    reference = np.asarray(reference, dtype=float)
    pose, pose_rate, pose_acc = state[..., POSE], state[..., POSE_RATE], state[..., POSE_ACCEL]
    r_pos, r_vel, r_acc = reference[..., REF_POS], reference[..., REF_VEL], reference[..., REF_ACC]
    f, b_inv = model_terms(vehicle_terms, pose, pose_rate)
    shape = f.shape
    if reference.shape[:-1] != shape[:-1] or ctrl_state.integral.shape != shape:
        shape = np.broadcast_shapes(shape, reference.shape[:-1] + (6,), ctrl_state.integral.shape)
    del pose_acc  # the control laws use positions and rates only

    # errors of the directly commanded DoFs X, Y, Z, ψ (3.17); φ, θ filled after 3.6–3.7
    e = np.zeros(shape)
    e_dot = np.zeros(shape)
    acc_d = np.zeros(shape)
    e[..., 0:3] = pose[..., 0:3] - r_pos[..., 0:3]
    e[..., 5] = _wrap(pose[..., 5] - r_pos[..., 3])
    e_dot[..., 0:3] = pose_rate[..., 0:3] - r_vel[..., 0:3]
    e_dot[..., 5] = pose_rate[..., 5] - r_vel[..., 3]
    acc_d[..., 0:3] = r_acc[..., 0:3]
    acc_d[..., 5] = r_acc[..., 3]

    c1 = gains.c1
    c2 = gains.c2 if st.surface == "integral" else 0.0
    integral = ctrl_state.integral
    alpha = None  # the fixed or adapted gain of σ (unused by Roy and CSTSMC)
    if st.adaptation in ("plestan", "shtessel"):
        alpha = ctrl_state.alpha
    elif st.adaptation is None and not st.super_twisting:
        alpha = gains.k1
    lam = getattr(gains, "lam", None)

    def commanded_acceleration():
        """Surface s and b·U for all six DoFs from the current e, ė, ẍ_d (3.26/3.31/3.36/3.61)."""
        if st.surface == "integral":
            s = c1 * e + e_dot + c2 * integral  # 3.30
        else:
            s = c1 * e + e_dot  # 3.15
        if st.super_twisting:
            if st.adaptation == "shtessel":
                reach = super_twisting_control(s, ctrl_state.alpha, ctrl_state.u_b)  # 3.74
            else:
                reach = super_twisting_control(s, gains.k1, ctrl_state.u_b)  # 3.60
        else:
            sigma = reaching_function(st.reaching, s, lam)
            gain = roy_gain(ctrl_state.r0, ctrl_state.r1, e) if st.adaptation == "roy" else alpha
            reach = -gain * sigma - gains.k2 * s  # 3.18 / 3.35
        return s, reach - c1 * e_dot - c2 * e + acc_d - f  # 3.25 / 3.31

    if attitude_command is None:
        # pass 1: X, Y, Z → U_x, U_y, U1 → φ_d, θ_d (3.4–3.7)
        _, v = commanded_acceleration()
        u1 = b_inv[..., 2] * v[..., 2]
        att_d = virtual_to_attitude(
            v[..., 0], v[..., 1], u1, r_pos[..., 3], vehicle_terms.mass, max_tilt
        )
        att_rate, att_acc, filt, filt_rate = attitude_reference_filter(
            att_d,
            ctrl_state.att_filter,
            ctrl_state.att_filter_rate,
            ctrl_state.started,
            dt,
            filter_omega,
        )
    else:
        # altitude-and-attitude control: φ_d, θ_d and their derivatives given; X, Y free
        cmd = np.asarray(attitude_command, dtype=float)
        if cmd.shape[-1:] != (6,):
            raise ValueError(f"attitude_command must have last axis 6, got shape {cmd.shape}")
        att_d = np.broadcast_to(cmd[..., 0:2], shape[:-1] + (2,)).copy()
        att_rate, att_acc = cmd[..., 2:4], cmd[..., 4:6]
        filt, filt_rate = att_d, np.broadcast_to(att_rate, att_d.shape).copy()
        e[..., 0:2] = 0.0
        e_dot[..., 0:2] = 0.0
        acc_d[..., 0:2] = 0.0  # f of X, Y is 0 too (3.13)
    e[..., 3:5] = pose[..., 3:5] - att_d
    e_dot[..., 3:5] = pose_rate[..., 3:5] - att_rate
    acc_d[..., 3:5] = att_acc
    # pass 2: all six DoFs with the attitude errors in place
    s, v = commanded_acceleration()
    U = b_inv[..., 2:6] * v[..., 2:6]
    if attitude_command is not None:
        s[..., 0:2] = 0.0  # X, Y uncontrolled (a ∫e held from before would otherwise show)

    # advance the controller states by forward Euler
    new_integral = integral + dt * e if st.surface == "integral" else integral
    new_alpha, new_r0, new_r1, new_ub = (
        ctrl_state.alpha,
        ctrl_state.r0,
        ctrl_state.r1,
        ctrl_state.u_b,
    )
    if st.adaptation == "plestan":
        rate = plestan_gain_rate(alpha, s, gains.eta_alpha, gains.mu, gains.alpha_m, gains.eta_D)
        new_alpha = projected_euler_step(alpha, rate, dt, gains.alpha_m, gains.alpha_max)
    elif st.adaptation == "shtessel":
        rate = shtessel_gain_rate(alpha, s, gains.eta_alpha, gains.mu, gains.alpha_m, gains.eta_D)
        new_alpha = projected_euler_step(alpha, rate, dt, gains.alpha_m, gains.alpha_max)
    elif st.adaptation == "roy":
        r0, r1 = ctrl_state.r0, ctrl_state.r1
        dr0, dr1 = roy_gain_rates(r0, r1, s, e, gains.rho0, gains.rho1)
        new_r0 = projected_euler_step(r0, dr0, dt, gains.r0_m)
        new_r1 = projected_euler_step(r1, dr1, dt, gains.r1_m)
    if st.super_twisting:
        beta = shtessel_beta(alpha, gains.eta_beta) if st.adaptation == "shtessel" else gains.k2
        new_ub = ctrl_state.u_b + dt * super_twisting_integral_rate(s, beta)  # 3.60 / 3.74
    started = np.ones(np.shape(ctrl_state.started))
    new_state = SMCState(new_integral, new_alpha, new_r0, new_r1, new_ub, filt, filt_rate, started)
    return U, s, att_d, new_state


__all__ = [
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
