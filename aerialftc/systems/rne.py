"""Recursive Newton-Euler (2.59-2.79) for the planar revolute arm on a floating base.

Pure numpy, batched over any leading axes. The arm is DH Table 2.1 (a_i = L_i, d_i = α_i = 0), so
^{i-1}R_i = R_z(q_i), ^i r_{i-1,i} = (L_i, 0, 0) and, the link's centre of mass being at
mid-length, ^i r_{i,ci} = (−L_i/2, 0, 0) (DH frame i sits at the far end of link i). Link inertias
are :meth:`aerialftc.vehicles.ArmParams.link_inertia` (2.66-2.67) about the centre of mass in
frame i.

Conventions
-----------
* Base motion in the arm base frame O_0 (2.70-2.75): angular velocity ω_0, angular acceleration
  ω̇_0 and the linear acceleration of the point O_0 *minus gravity*, ^0p̈_0 = ^0R_E(a_O0 − g), the
  way 2.71 folds gravity into the base (so a base at rest has ^0p̈_0 = ^0R_E (0, 0, +g)).
  :func:`base_motion_in_arm_frame` maps the body's motion to it with the exact rigid-body
  kinematics of the base point, a_O0 = a_B + ω̇ × ^B p_0 + ω × (ω × ^B p_0); the thesis's 2.71
  uses the body origin's acceleration for O_0 (it drops the two offset terms).
* Signs (the reading of 2.63-2.64 against 2.78-2.79): the backward recursion gives ^1f_1 and
  ^1μ_1 as the force and moment exerted *by link 0 (the quadrotor) on link 1*, μ_1 about O_0
  (Siciliano's 7.106-7.107, from which 2.63-2.64 are copied; the moment balance of link i about
  its centre of mass reproduces 2.64 only with μ_i about O_{i-1}). 2.78-2.79 call the same
  vectors "exerted by the manipulator on the quadrotor"; by Newton's third law the wrench on the
  quadrotor is their negative. Check: with the base at rest 2.71 makes ^1f_1 = +m_arm g upward,
  the arm's weight must pull the quadrotor down. :func:`arm_wrench_on_body` returns the wrench ON
  the body, −^B R_1 ^1f_1 and −(^B R_1 ^1μ_1 + ^B p_0 × ^B R_1 ^1f_1), the moment moved from
  ^B p_0 to the body origin.
* τ_i (2.65) is the torque the joint actuator applies to link i about z_{i-1}.

Functions
---------
:func:`recursive_newton_euler` (the recursion itself, base motion in O_0),
:func:`base_motion_in_arm_frame` (2.70-2.75), :func:`arm_wrench_on_body` (2.78-2.79 plus the
transfer to the body origin), :func:`arm_mass_matrix`, :func:`arm_bias` and
:func:`floating_base_terms` (the arm's rows and columns of the floating-base equations, built from
RNE calls with unit accelerations).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from aerialftc.vehicles import ArmParams

_Z = np.array([0.0, 0.0, 1.0])


class RneResult(NamedTuple):
    """Output of :func:`recursive_newton_euler`.

    tau : (..., n) joint torques τ_i (2.65), N·m.
    force : (..., 3) ^0f_1 = ^0R_1 ^1f_1, force by the base on link 1, in frame 0 (N).
    moment : (..., 3) ^0μ_1 = ^0R_1 ^1μ_1, moment by the base on link 1 about O_0, in frame 0.
    """

    tau: np.ndarray
    force: np.ndarray
    moment: np.ndarray


def _cross(a, b):
    """a × b on the last axis (numpy's cross is slow on small batches)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _cross_x(v, length):
    """v × (length, 0, 0)."""
    z = np.zeros_like(v[..., 0])
    return np.stack([z, v[..., 2] * length, -v[..., 1] * length], axis=-1)


def _cross_z(v):
    """v × z_0."""
    return np.stack([v[..., 1], -v[..., 0], np.zeros_like(v[..., 0])], axis=-1)


def _rz_transpose_apply(c, s, v):
    """R_z(q)^T v for batched cos/sin (...,) and vectors (..., 3)."""
    return np.stack(
        [c * v[..., 0] + s * v[..., 1], -s * v[..., 0] + c * v[..., 1], v[..., 2]], axis=-1
    )


def _rz_apply(c, s, v):
    """R_z(q) v for batched cos/sin (...,) and vectors (..., 3)."""
    return np.stack(
        [c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1], v[..., 2]], axis=-1
    )


def _check_joints(name, value, n):
    a = np.asarray(value, dtype=float)
    if a.shape[-1:] != (n,):
        raise ValueError(f"{name} must have {n} entries on its last axis, got shape {a.shape}")
    return a


def recursive_newton_euler(
    q, qd, qdd, arm: ArmParams, base_rate=None, base_angular_accel=None, base_accel=None
) -> RneResult:
    """Joint torques and the base-on-link-1 wrench by recursive Newton-Euler (2.59-2.77).

    Parameters
    ----------
    q, qd, qdd : (..., n) joint angles (rad), rates (rad/s) and accelerations (rad/s²).
    arm : ArmParams
    base_rate, base_angular_accel : (..., 3) ω_0, ω̇_0 of the base in frame O_0 (2.74-2.75);
        default zero (fixed base).
    base_accel : (..., 3) ^0p̈_0, acceleration of O_0 minus gravity in frame O_0 (2.71);
        default zero (no gravity, base not accelerating).

    Returns
    -------
    RneResult
        τ (..., n), and ^0f_1, ^0μ_1 (about O_0), the wrench by the base on link 1, frame 0.

    Example
    -------
    >>> from aerialftc.vehicles import LARGE_AM
    >>> r = recursive_newton_euler([0.0, 0.0], [0.0, 0.0], [0.0, 0.0], LARGE_AM.arm,
    ...                            base_accel=[0.0, 0.0, 0.0])
    >>> float(abs(r.tau).max())
    0.0
    """
    n = arm.n_dof
    q = _check_joints("q", q, n)
    qd = _check_joints("qd", qd, n)
    qdd = _check_joints("qdd", qdd, n)
    batch = np.broadcast_shapes(q.shape[:-1], qd.shape[:-1], qdd.shape[:-1])

    def vec3(name, v):
        if v is None:
            return np.zeros(batch + (3,))
        v = np.asarray(v, dtype=float)
        if v.shape[-1:] != (3,):
            raise ValueError(f"{name} must have 3 entries on its last axis, got shape {v.shape}")
        return v

    w = vec3("base_rate", base_rate)
    wd = vec3("base_angular_accel", base_angular_accel)
    a = vec3("base_accel", base_accel)
    batch = np.broadcast_shapes(batch, w.shape[:-1], wd.shape[:-1], a.shape[:-1])
    w, wd, a = (np.broadcast_to(v, batch + (3,)) for v in (w, wd, a))
    c = np.cos(q)
    s = np.sin(q)
    # forward recursion (2.59-2.62), all in frame i
    ws, wds, acs = [], [], []
    for i in range(n):
        ci, si = c[..., i], s[..., i]
        L = arm.link_lengths[i]  # ^i r_{i-1,i} = (L, 0, 0), ^i r_{i,ci} = (−L/2, 0, 0)
        wd = _rz_transpose_apply(
            ci, si, wd + qdd[..., i, None] * _Z + qd[..., i, None] * _cross_z(w)
        )  # 2.60 (uses ω_{i-1})
        w = _rz_transpose_apply(ci, si, w + qd[..., i, None] * _Z)  # 2.59
        a = _rz_transpose_apply(ci, si, a) + _cross_x(wd, L) + _cross(w, _cross_x(w, L))  # 2.61
        ac = a + _cross_x(wd, -0.5 * L) + _cross(w, _cross_x(w, -0.5 * L))  # 2.62
        ws.append(w)
        wds.append(wd)
        acs.append(ac)
    # backward recursion (2.63-2.65) from the free tip (2.76-2.77)
    f_next = np.zeros(batch + (3,))  # ^i R_{i+1} ^{i+1}f_{i+1}, already in frame i
    mu_next = np.zeros(batch + (3,))
    tau = np.empty(batch + (n,))
    for i in reversed(range(n)):
        L = arm.link_lengths[i]
        inertia_diag = np.diag(arm.link_inertia(i))  # principal axes are the link frame's
        f = f_next + arm.link_masses[i] * acs[i]  # 2.63
        mu = (
            -_cross_x(f, 0.5 * L)  # −f × (r_{i-1,i} + r_{i,ci}), r_{i-1,i} + r_{i,ci} = (L/2, 0, 0)
            + mu_next
            + _cross_x(f_next, -0.5 * L)
            + wds[i] * inertia_diag
            + _cross(ws[i], ws[i] * inertia_diag)
        )  # 2.64, about O_{i-1}
        tau[..., i] = mu[..., 2]  # 2.65: ^{i-1}R_i^T z_0 = z_0 for R_z
        # into frame i-1 for the next step down: ^{i-1}R_i (·)
        f_next = _rz_apply(c[..., i], s[..., i], f)
        mu_next = _rz_apply(c[..., i], s[..., i], mu)
    return RneResult(tau, f_next, mu_next)


def base_motion_in_arm_frame(arm: ArmParams, body_rate, body_angular_accel, body_accel):
    """ω_0, ω̇_0, ^0p̈_0 of the arm base (2.70-2.75) from the body's motion.

    Parameters
    ----------
    body_rate, body_angular_accel : (..., 3) ^Bω, ^Bω̇ (right-handed, body frame).
    body_accel : (..., 3) acceleration of the body origin minus gravity, body frame
        (^E R_B^T (Γ̈ − g) of 2.71).

    Returns
    -------
    (ω_0, ω̇_0, ^0p̈_0), each (..., 3), in frame O_0; the base point's acceleration includes
    ω̇ × ^B p_0 + ω × (ω × ^B p_0).
    """
    R = np.asarray(arm.R_B0, dtype=float)
    p0 = np.asarray(arm.base_offset, dtype=float)
    w = np.asarray(body_rate, dtype=float)
    wd = np.asarray(body_angular_accel, dtype=float)
    a = np.asarray(body_accel, dtype=float)
    p0 = np.broadcast_to(p0, a.shape)
    a0 = a + _cross(wd, p0) + _cross(w, _cross(w, p0))
    return w @ R, wd @ R, a0 @ R  # v @ R = R^T v: 2.74, 2.75, 2.71


def arm_wrench_on_body(q, qd, qdd, arm: ArmParams, body_rate, body_angular_accel, body_accel):
    """Joint torques and the wrench the arm exerts ON the quadrotor, body frame, about its origin.

    Parameters are those of :func:`base_motion_in_arm_frame` plus the joint motion (..., n).

    Returns
    -------
    tau : (..., n) joint torques (2.65).
    force_B, torque_B : (..., 3) −^B f_1 and −(^B μ_1 + ^B p_0 × ^B f_1) (2.78-2.79, with the
        sign of Newton's third law, see the module docstring).
    """
    w0, wd0, a0 = base_motion_in_arm_frame(arm, body_rate, body_angular_accel, body_accel)
    r = recursive_newton_euler(q, qd, qdd, arm, w0, wd0, a0)
    R = np.asarray(arm.R_B0, dtype=float)
    p0 = np.asarray(arm.base_offset, dtype=float)
    f_B = r.force @ R.T  # 2.78: ^B R_0 ^0 f_1
    mu_B = r.moment @ R.T + _cross(
        np.broadcast_to(p0, f_B.shape), f_B
    )  # 2.79, then about the body origin
    return r.tau, -f_B, -mu_B


def arm_mass_matrix(q, arm: ArmParams):
    """Fixed-base joint-space mass matrix M_arm(q), (..., n, n), by n RNE calls.

    Column j is τ(q, q̇ = 0, q̈ = e_j) with zero gravity and a fixed base.
    """
    n = arm.n_dof
    q = _check_joints("q", q, n)
    eye = np.eye(n)
    qq = np.broadcast_to(q[..., None, :], q.shape[:-1] + (n, n))
    tau = recursive_newton_euler(qq, np.zeros_like(qq), eye, arm).tau  # (..., j, i)
    return np.swapaxes(tau, -1, -2)


def arm_bias(q, qd, arm: ArmParams, body_rate=None, gravity_B=None):
    """Joint bias torques (Coriolis, centripetal, gravity) with q̈ = 0 and the base not
    accelerating: RNE with ω_0 from ``body_rate``, ω̇_0 = 0 and ^0p̈_0 = −^0R_B g_B (2.71 with
    Γ̈ = 0; the base point's centripetal ω × (ω × p_0) included).

    Parameters
    ----------
    q, qd : (..., n)
    body_rate : (..., 3) ^Bω, default zero.
    gravity_B : (..., 3) gravitational acceleration in the body frame, ^E R_B^T (0, 0, −g);
        default zero.
    """
    n = arm.n_dof
    q = _check_joints("q", q, n)
    w = np.zeros(3) if body_rate is None else np.asarray(body_rate, dtype=float)
    g = np.zeros(3) if gravity_B is None else np.asarray(gravity_B, dtype=float)
    w0, wd0, a0 = base_motion_in_arm_frame(arm, w, np.zeros_like(w), -g)
    return recursive_newton_euler(q, qd, np.zeros_like(q), arm, w0, wd0, a0).tau


def floating_base_terms(
    q, qd, arm: ArmParams, body_rate, gravity_B, *, rigid_velocity_product: bool = False
):
    """The arm's part of the floating-base equations, linear in the accelerations.

    ``[F; M; τ] = H [a_B; ω̇; q̈] + h`` where F, M are the force and moment (about the body origin,
    body frame) that the body must exert on the arm, τ the joint torques, a_B the acceleration of
    the body origin (body frame, V̇ + ω × V), ω̇ the body's angular acceleration and q̈ the joint
    accelerations. H (..., 6+n, 6+n) comes from 6+n RNE calls with unit accelerations, zero
    velocity and zero gravity; h (..., 6+n) from one call with zero accelerations, the velocities
    and gravity. H is symmetric: its top-left block is the arm's spatial inertia about the body
    origin, its bottom-right block is :func:`arm_mass_matrix`.

    Parameters
    ----------
    q, qd : (..., n); body_rate : (..., 3); gravity_B : (..., 3) gravity in the body frame.
    rigid_velocity_product : bool
        Also return w_rigid (..., 6), the [F; M] part of h for the arm frozen at q (q̇ = 0, no
        gravity): the velocity product [m_a ω×(ω×c_a); ω×I_a ω] of the arm as one rigid body.

    Returns
    -------
    H, h (and w_rigid) — one batched RNE call of 7 + n (or 8 + n) columns.
    """
    H, h, rigid = _stacked_terms(q, qd, arm, body_rate, gravity_B, rigid_velocity_product)
    return (H, h, rigid) if rigid_velocity_product else (H, h)


def _stacked_terms(q, qd, arm: ArmParams, body_rate, gravity_B, rigid: bool):
    """H, h of :func:`floating_base_terms` and, with ``rigid``, the wrench part of the frozen
    arm's velocity product (q̇ = 0, no gravity, no acceleration), all from one batched RNE call
    whose extra axis holds the 6 + n unit-acceleration columns, the bias and the rigid case."""
    n = arm.n_dof
    q = _check_joints("q", q, n)
    qd = _check_joints("qd", qd, n)
    w = np.asarray(body_rate, dtype=float)
    g = np.asarray(gravity_B, dtype=float)
    batch = np.broadcast_shapes(q.shape[:-1], qd.shape[:-1], w.shape[:-1], g.shape[:-1])
    k = 6 + n
    cols = k + 1 + int(rigid)
    eye = np.zeros((cols, k))
    eye[:k] = np.eye(k)

    def stack(unit, bias, rigid_value):
        width = unit.shape[-1]
        out = np.zeros(batch + (cols, width))
        out[..., :k, :] = unit
        out[..., k, :] = bias
        if rigid:
            out[..., k + 1, :] = rigid_value
        return out

    zn, z3 = np.zeros(n), np.zeros(3)
    tau, f, mu = arm_wrench_on_body(
        np.broadcast_to(q[..., None, :], batch + (cols, n)),
        stack(np.zeros((k, n)), qd, zn),
        eye[:, 6:],
        arm,
        stack(np.zeros((k, 3)), w, w),
        eye[:, 3:6],
        stack(eye[:k, 0:3], -g, z3),
    )
    out = np.concatenate([-f, -mu, tau], axis=-1)  # (..., column j, row i)
    H = np.swapaxes(out[..., :k, :], -1, -2)
    h = out[..., k, :]
    return H, h, (out[..., k + 1, :6] if rigid else None)


__all__ = [
    "RneResult",
    "arm_bias",
    "arm_mass_matrix",
    "arm_wrench_on_body",
    "base_motion_in_arm_frame",
    "floating_base_terms",
    "recursive_newton_euler",
]
