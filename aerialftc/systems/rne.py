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
:func:`floating_base_terms` (the arm's rows and columns of the floating-base equations: the mass
part by composite rigid bodies, :func:`floating_base_mass_into`, equal to the RNE calls with unit
accelerations it replaced; the bias by one RNE call).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from aerialftc.jit import batch_rows, cross_into, njit
from aerialftc.vehicles import ArmParams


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


def _check_joints(name, value, n):
    a = np.asarray(value, dtype=float)
    if a.shape[-1:] != (n,):
        raise ValueError(f"{name} must have {n} entries on its last axis, got shape {a.shape}")
    return a


class ArmArrays(NamedTuple):
    """An arm's parameters as the kernels take them (float arrays).

    lengths, masses : (n,); inertia : (n, 3) principal moments of each link about its centre of
    mass in link frame i (:meth:`aerialftc.vehicles.ArmParams.link_inertia`); R_B0 : (3, 3)
    ^B R_0; p0 : (3,) ^B p_0.
    """

    lengths: np.ndarray
    masses: np.ndarray
    inertia: np.ndarray
    R_B0: np.ndarray
    p0: np.ndarray

    @classmethod
    def of(cls, arm: ArmParams) -> ArmArrays:
        n = arm.n_dof
        return cls(
            np.asarray(arm.link_lengths, dtype=float),
            np.asarray(arm.link_masses, dtype=float),
            np.ascontiguousarray([np.diag(arm.link_inertia(i)) for i in range(n)], dtype=float),
            np.ascontiguousarray(arm.R_B0, dtype=float),
            np.asarray(arm.base_offset, dtype=float),
        )


def rne_work(n: int) -> np.ndarray:
    """Scratch of the RNE kernels for an n-link arm ((3n + 12, 3) floats)."""
    return np.empty((3 * n + 12, 3))


@njit
def _rz_t_into(c, s, v, out):
    """out = R_z(q)^T v (out may alias v)."""
    a, b = c * v[0] + s * v[1], -s * v[0] + c * v[1]
    out[0], out[1], out[2] = a, b, v[2]


@njit
def _rz_into(c, s, v, out):
    """out = R_z(q) v (out may alias v)."""
    a, b = c * v[0] - s * v[1], s * v[0] + c * v[1]
    out[0], out[1], out[2] = a, b, v[2]


@njit
def joint_cos_sin_into(q, cs):
    """cs[i] = (cos q_i, sin q_i) (kernel)."""
    for i in range(q.shape[0]):
        cs[i, 0], cs[i, 1] = np.cos(q[i]), np.sin(q[i])


@njit
def rne_into(lengths, masses, inertia, cs, qd, qdd, w0, wd0, a0, tau, f0, mu0, work):
    """Recursive Newton-Euler on one arm (kernel, 2.59-2.77): joint torques ``tau`` (n,) and the
    wrench by the base on link 1, ``f0`` and ``mu0`` (about O_0), in frame 0.

    ``cs`` (n, 2): cos q_i, sin q_i of the joint angles (:func:`joint_cos_sin_into`; one call
    per configuration serves every RNE call at it). Base motion in O_0: ``w0`` = ω_0,
    ``wd0`` = ω̇_0, ``a0`` = ^0p̈_0 (acceleration of O_0 minus gravity, 2.71). ``work``:
    :func:`rne_work` scratch. See :func:`recursive_newton_euler`.
    """
    n = lengths.shape[0]
    ws, wds, acs = work[0:n], work[n : 2 * n], work[2 * n : 3 * n]
    w, wd, a, t = work[3 * n], work[3 * n + 1], work[3 * n + 2], work[3 * n + 3]
    f, mu, fn, mun = work[3 * n + 4], work[3 * n + 5], work[3 * n + 6], work[3 * n + 7]
    for j in range(3):
        w[j], wd[j], a[j] = w0[j], wd0[j], a0[j]
    # forward recursion (2.59-2.62), all in frame i; ^i r_{i-1,i} = (L, 0, 0),
    # ^i r_{i,ci} = (−L/2, 0, 0); v × (l, 0, 0) = (0, v_z l, −v_y l)
    for i in range(n):
        c, s = cs[i, 0], cs[i, 1]
        L = lengths[i]
        t[0] = wd[0] + qd[i] * w[1]  # ω̇_{i-1} + q̈ z + q̇ ω_{i-1} × z (2.60)
        t[1] = wd[1] - qd[i] * w[0]
        t[2] = wd[2] + qdd[i]
        _rz_t_into(c, s, t, wd)
        w[2] += qd[i]  # 2.59
        _rz_t_into(c, s, w, w)
        _rz_t_into(c, s, a, a)
        # 2.61: a += ω̇ × r + ω × (ω × r), r = (L, 0, 0); ω × r = (0, ω_z L, −ω_y L)
        wr1, wr2 = w[2] * L, -w[1] * L
        a[0] += w[1] * wr2 - w[2] * wr1
        a[1] += wd[2] * L - w[0] * wr2
        a[2] += -wd[1] * L + w[0] * wr1
        # 2.62 with r = (−L/2, 0, 0)
        h = -0.5 * L
        wr1, wr2 = w[2] * h, -w[1] * h
        acs[i, 0] = a[0] + (w[1] * wr2 - w[2] * wr1)
        acs[i, 1] = a[1] + (wd[2] * h - w[0] * wr2)
        acs[i, 2] = a[2] + (-wd[1] * h + w[0] * wr1)
        for j in range(3):
            ws[i, j], wds[i, j] = w[j], wd[j]
    # backward recursion (2.63-2.65) from the free tip (2.76-2.77)
    for j in range(3):
        fn[j], mun[j] = 0.0, 0.0  # ^i R_{i+1} ^{i+1}f_{i+1}, already in frame i
    for i in range(n - 1, -1, -1):
        L = lengths[i]
        for j in range(3):
            f[j] = fn[j] + masses[i] * acs[i, j]  # 2.63
        wi, wdi, I = ws[i], wds[i], inertia[i]
        Iw0, Iw1, Iw2 = wi[0] * I[0], wi[1] * I[1], wi[2] * I[2]
        hl = 0.5 * L
        # 2.64 about O_{i-1}: −f × (L/2, 0, 0) + μ_{i+1} + f_{i+1} × (−L/2, 0, 0) + I ω̇ + ω × Iω
        mu[0] = mun[0] + wdi[0] * I[0] + (wi[1] * Iw2 - wi[2] * Iw1)
        mu[1] = -f[2] * hl + mun[1] - fn[2] * hl + wdi[1] * I[1] + (wi[2] * Iw0 - wi[0] * Iw2)
        mu[2] = f[1] * hl + mun[2] + fn[1] * hl + wdi[2] * I[2] + (wi[0] * Iw1 - wi[1] * Iw0)
        tau[i] = mu[2]  # 2.65: ^{i-1}R_i^T z_0 = z_0 for R_z
        c, s = cs[i, 0], cs[i, 1]
        _rz_into(c, s, f, fn)
        _rz_into(c, s, mu, mun)
    for j in range(3):
        f0[j], mu0[j] = fn[j], mun[j]


@njit
def base_motion_into(arm, w_B, wd_B, a_B, w0, wd0, a0, s1, s2):
    """ω_0, ω̇_0, ^0p̈_0 of the arm base (2.70-2.75) from the body's motion (kernel; see
    :func:`base_motion_in_arm_frame`); ``s1``, ``s2``: 3-float scratch."""
    R, p0 = arm.R_B0, arm.p0
    cross_into(w_B, p0, s1)
    cross_into(w_B, s1, s2)
    cross_into(wd_B, p0, s1)
    for j in range(3):
        s1[j] = a_B[j] + s1[j] + s2[j]  # a_O0 = a_B + ω̇ × p_0 + ω × (ω × p_0), body frame
    for j in range(3):  # v @ R = R^T v: 2.74, 2.75, 2.71
        w0[j] = w_B[0] * R[0, j] + w_B[1] * R[1, j] + w_B[2] * R[2, j]
        wd0[j] = wd_B[0] * R[0, j] + wd_B[1] * R[1, j] + wd_B[2] * R[2, j]
        a0[j] = s1[0] * R[0, j] + s1[1] * R[1, j] + s1[2] * R[2, j]


@njit
def arm_wrench_on_body_into(arm, cs, qd, qdd, w_B, wd_B, a_B, tau, f_B, mu_B, work):
    """Joint torques and the arm's wrench ON the body (body frame, about its origin), kernel.

    ``arm`` is an :class:`ArmArrays`; ``cs`` the joints' (cos, sin) (:func:`joint_cos_sin_into`);
    body motion ``w_B``, ``wd_B`` and ``a_B`` (acceleration of
    the body origin minus gravity), body frame. Base-point kinematics 2.70-2.75 with
    a_O0 = a_B + ω̇ × ^B p_0 + ω × (ω × ^B p_0); 2.78-2.79 with Newton's third law (see the module
    docstring). ``work``: :func:`rne_work` scratch.
    """
    n = arm.lengths.shape[0]
    R, p0 = arm.R_B0, arm.p0
    w0, wd0, a0, wxp = work[3 * n + 8], work[3 * n + 9], work[3 * n + 10], work[3 * n + 11]
    base_motion_into(arm, w_B, wd_B, a_B, w0, wd0, a0, f_B, mu_B)  # f_B, mu_B: scratch here
    f1, m1 = wxp, w0  # rne_into reads w0 only before it writes its outputs
    rne_into(arm.lengths, arm.masses, arm.inertia, cs, qd, qdd, w0, wd0, a0, tau, f1, m1, work)
    for j in range(3):  # 2.78 ^B R_0 ^0 f_1, 2.79 then about the body origin
        f_B[j] = R[j, 0] * f1[0] + R[j, 1] * f1[1] + R[j, 2] * f1[2]
        wd0[j] = R[j, 0] * m1[0] + R[j, 1] * m1[1] + R[j, 2] * m1[2]
    cross_into(p0, f_B, mu_B)
    for j in range(3):
        mu_B[j] = -(wd0[j] + mu_B[j])
        f_B[j] = -f_B[j]


def recursive_newton_euler(
    q, qd, qdd, arm: ArmParams, base_rate=None, base_angular_accel=None, base_accel=None
) -> RneResult:
    """Joint torques and the base-on-link-1 wrench by recursive Newton-Euler (2.59-2.77).

    The batched side of :func:`rne_into`.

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
    joints = [_check_joints(k, v, n) for k, v in (("q", q), ("qd", qd), ("qdd", qdd))]
    base = [np.zeros(3) if v is None else v for v in (base_rate, base_angular_accel, base_accel)]
    rows, lead = batch_rows(*joints, *base, widths=(n, n, n, 3, 3, 3))
    a = ArmArrays.of(arm)
    tau, f, mu = np.empty((rows[0].shape[0], n)), np.empty_like(rows[3]), np.empty_like(rows[3])
    _rne_batch(a.lengths, a.masses, a.inertia, *rows, tau, f, mu)
    return RneResult(tau.reshape(lead + (n,)), f.reshape(lead + (3,)), mu.reshape(lead + (3,)))


@njit
def _rne_batch(lengths, masses, inertia, q, qd, qdd, w, wd, a, tau, f, mu):
    work, cs = np.empty((3 * lengths.shape[0] + 12, 3)), np.empty((lengths.shape[0], 2))
    for i in range(q.shape[0]):
        joint_cos_sin_into(q[i], cs)
        rne_into(lengths, masses, inertia, cs, qd[i], qdd[i], w[i], wd[i], a[i], tau[i], f[i],
                 mu[i], work)  # fmt: skip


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
    rows, lead = batch_rows(body_rate, body_angular_accel, body_accel, widths=(3, 3, 3))
    out = [np.empty_like(rows[0]) for _ in range(3)]
    _base_motion_batch(ArmArrays.of(arm), *rows, *out)
    return tuple(o.reshape(lead + (3,)) for o in out)


@njit
def _base_motion_batch(arm, w, wd, a, w0, wd0, a0):
    s1, s2 = np.empty(3), np.empty(3)
    for i in range(w.shape[0]):
        base_motion_into(arm, w[i], wd[i], a[i], w0[i], wd0[i], a0[i], s1, s2)


def arm_wrench_on_body(q, qd, qdd, arm: ArmParams, body_rate, body_angular_accel, body_accel):
    """Joint torques and the wrench the arm exerts ON the quadrotor, body frame, about its origin.

    Parameters are those of :func:`base_motion_in_arm_frame` plus the joint motion (..., n); the
    batched side of :func:`arm_wrench_on_body_into`.

    Returns
    -------
    tau : (..., n) joint torques (2.65).
    force_B, torque_B : (..., 3) −^B f_1 and −(^B μ_1 + ^B p_0 × ^B f_1) (2.78-2.79, with the
        sign of Newton's third law, see the module docstring).
    """
    n = arm.n_dof
    joints = [_check_joints(k, v, n) for k, v in (("q", q), ("qd", qd), ("qdd", qdd))]
    rows, lead = batch_rows(*joints, body_rate, body_angular_accel, body_accel,
                            widths=(n, n, n, 3, 3, 3))  # fmt: skip
    tau, f, mu = np.empty((rows[0].shape[0], n)), np.empty_like(rows[3]), np.empty_like(rows[3])
    _wrench_batch(ArmArrays.of(arm), *rows, tau, f, mu)
    return tau.reshape(lead + (n,)), f.reshape(lead + (3,)), mu.reshape(lead + (3,))


@njit
def _wrench_batch(arm, q, qd, qdd, w, wd, a, tau, f, mu):
    work, cs = np.empty((3 * arm.lengths.shape[0] + 12, 3)), np.empty((arm.lengths.shape[0], 2))
    for i in range(q.shape[0]):
        joint_cos_sin_into(q[i], cs)
        arm_wrench_on_body_into(arm, cs, qd[i], qdd[i], w[i], wd[i], a[i], tau[i], f[i], mu[i],
                                work)  # fmt: skip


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
    accelerations. H (..., 6+n, 6+n) is the wrench and torques of RNE with unit accelerations,
    zero velocity and zero gravity, column by column, computed by composite rigid bodies
    (:func:`floating_base_mass_into`, tests: equal to the 6+n RNE calls to 1e-14); h (..., 6+n)
    is one RNE call with zero accelerations, the velocities and gravity. H is symmetric: its
    top-left block is the arm's spatial inertia about the body origin, its bottom-right block
    is :func:`arm_mass_matrix`.

    Parameters
    ----------
    q, qd : (..., n); body_rate : (..., 3); gravity_B : (..., 3) gravity in the body frame.
    rigid_velocity_product : bool
        Also return w_rigid (..., 6), the [F; M] part of h for the arm frozen at q (q̇ = 0, no
        gravity): the velocity product [m_a ω×(ω×c_a); ω×I_a ω] of the arm as one rigid body.

    Returns
    -------
    H, h (and w_rigid), batched (:func:`floating_base_terms_into`).
    """
    H, h, rigid = _stacked_terms(q, qd, arm, body_rate, gravity_B, rigid_velocity_product)
    return (H, h, rigid) if rigid_velocity_product else (H, h)


def floating_base_work(n: int):
    """Scratch of :func:`floating_base_terms_into` for an n-link arm: (rne work, vector work)."""
    return rne_work(n), np.empty(5 * n + 18)


@njit
def floating_base_mass_into(arm, cs, H, work):
    """H (6+n, 6+n) of :func:`floating_base_terms`, the arm's part of the floating-base mass
    matrix, by composite rigid bodies (kernel): H = Σ_i m_i J_vi^T J_vi + J_ωi^T I_i J_ωi with
    the Jacobians of link i's centre of mass c_i and angular velocity with respect to
    [a_B; ω̇; q̈] at zero velocity, in the body frame about its origin.

    Link i's frame axes are ^B R_0 R_z(q_1 + … + q_i) (every joint turns about z_0, DH Table
    2.1), its joint origin P_{i-1} (P_0 = ^B p_0, P_i = P_{i-1} + L_i x_i) and c_i = P_{i-1} +
    (L_i/2) x_i, so J_vi = [1, −[c_i]×, z × (c_i − P_j) for j ≤ i] and J_ωi = [0, 1, z for
    j ≤ i]; I_i = Σ_axes I_axis e e^T with the principal moments of ``arm.inertia``. Exactly the
    matrix the 6 + n RNE calls with unit accelerations give (rne_into, the 2.59-2.79
    recursion; to rounding), at the cost of a few dozen products per link. ``cs``: the joints'
    (cos, sin); ``work``: :func:`rne_work` scratch (rows 0 … 2n + 4 used).
    """
    n = arm.lengths.shape[0]
    R, p0, L, m, I = arm.R_B0, arm.p0, arm.lengths, arm.masses, arm.inertia
    P, C = work[0 : n + 1], work[n + 1 : 2 * n + 1]
    ex, ey, z = work[2 * n + 1], work[2 * n + 2], work[2 * n + 3]
    for a in range(3):
        z[a] = R[a, 2]
        P[0, a] = p0[a]
    for r in range(6 + n):
        for c in range(6 + n):
            H[r, c] = 0.0
    ct, st = 1.0, 0.0  # cos, sin of q_1 + … + q_i
    mc = work[2 * n + 4]  # Σ m_i c_i
    mc[0], mc[1], mc[2] = 0.0, 0.0, 0.0
    for i in range(n):
        ct, st = ct * cs[i, 0] - st * cs[i, 1], st * cs[i, 0] + ct * cs[i, 1]
        for a in range(3):
            ex[a] = R[a, 0] * ct + R[a, 1] * st
            ey[a] = -R[a, 0] * st + R[a, 1] * ct
            C[i, a] = P[i, a] + 0.5 * L[i] * ex[a]
            P[i + 1, a] = P[i, a] + L[i] * ex[a]
        mi, c = m[i], C[i]
        cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2]
        for a in range(3):
            mc[a] += mi * c[a]
            for b in range(a, 3):  # m (|c|² 1 − c cᵀ) + I_i, the ω̇ block (upper triangle)
                H[3 + a, 3 + b] += (
                    mi * ((cc if a == b else 0.0) - c[a] * c[b])
                    + I[i, 0] * ex[a] * ex[b] + I[i, 1] * ey[a] * ey[b] + I[i, 2] * z[a] * z[b]
                )
    m_arm = 0.0
    for i in range(n):
        m_arm += m[i]
    for a in range(3):
        H[a, a] = m_arm
    # −[m c]× (the a_B row, ω̇ column) and its transpose
    H[0, 4], H[0, 5], H[1, 5] = mc[2], -mc[1], mc[0]
    H[1, 3], H[2, 3], H[2, 4] = -mc[2], mc[1], -mc[0]
    for a in range(3):
        for b in range(3):
            H[3 + b, a] = H[a, 3 + b]
        for b in range(a):
            H[3 + a, 3 + b] = H[3 + b, 3 + a]
    # joint columns: u_ij = z × (c_i − P_j) for the links i ≥ j beyond joint j; I_i z = I_z z
    # (z is an axis of every link frame)
    for j in range(n):
        for i in range(j, n):
            d0, d1, d2 = C[i, 0] - P[j, 0], C[i, 1] - P[j, 1], C[i, 2] - P[j, 2]
            u0, u1, u2 = z[1] * d2 - z[2] * d1, z[2] * d0 - z[0] * d2, z[0] * d1 - z[1] * d0
            c, mi = C[i], m[i]
            H[0, 6 + j] += mi * u0
            H[1, 6 + j] += mi * u1
            H[2, 6 + j] += mi * u2
            H[3, 6 + j] += mi * (c[1] * u2 - c[2] * u1) + I[i, 2] * z[0]
            H[4, 6 + j] += mi * (c[2] * u0 - c[0] * u2) + I[i, 2] * z[1]
            H[5, 6 + j] += mi * (c[0] * u1 - c[1] * u0) + I[i, 2] * z[2]
            for k in range(j, i + 1):  # joints k ≤ i share link i; u_ik with P_k
                e0, e1, e2 = C[i, 0] - P[k, 0], C[i, 1] - P[k, 1], C[i, 2] - P[k, 2]
                v0, v1, v2 = z[1] * e2 - z[2] * e1, z[2] * e0 - z[0] * e2, z[0] * e1 - z[1] * e0
                H[6 + j, 6 + k] += mi * (u0 * v0 + u1 * v1 + u2 * v2) + I[i, 2]
    for j in range(n):
        for r in range(6):
            H[6 + j, r] = H[r, 6 + j]
        for k in range(j + 1, n):
            H[6 + k, 6 + j] = H[6 + j, 6 + k]


@njit
def floating_base_terms_into(arm, q, qd, w, g_B, H, h, rigid, work, vec):
    """H (6+n, 6+n), h (6+n) and, where ``rigid`` has 6 entries, the frozen arm's velocity
    product, of :func:`floating_base_terms` (kernel): H by composite rigid bodies
    (:func:`floating_base_mass_into`), h by one RNE call with the velocities, gravity and zero
    accelerations, the rigid product by one with q̇ = 0 and no gravity.
    ``work``, ``vec``: :func:`floating_base_work`."""
    n = q.shape[0]
    zn, tau = vec[0:n], vec[2 * n : 3 * n]
    o = 3 * n
    z3 = vec[o : o + 3]
    f, mu, mg = vec[o + 9 : o + 12], vec[o + 12 : o + 15], vec[o + 15 : o + 18]
    cs = vec[o + 18 : o + 18 + 2 * n].reshape((n, 2))
    joint_cos_sin_into(q, cs)  # once for every term at this configuration
    for j in range(n):
        zn[j] = 0.0
    for j in range(3):
        z3[j], mg[j] = 0.0, -g_B[j]
    floating_base_mass_into(arm, cs, H, work)
    arm_wrench_on_body_into(arm, cs, qd, zn, w, z3, mg, tau, f, mu, work)
    for i in range(3):
        h[i], h[3 + i] = -f[i], -mu[i]
    for i in range(n):
        h[6 + i] = tau[i]
    if rigid.shape[0] == 6:
        arm_wrench_on_body_into(arm, cs, zn, zn, w, z3, z3, tau, f, mu, work)
        for i in range(3):
            rigid[i], rigid[3 + i] = -f[i], -mu[i]


@njit
def _floating_base_batch(arm, q, qd, w, g, H, h, rigid):
    n = q.shape[1]
    work, vec = np.empty((3 * n + 12, 3)), np.empty(5 * n + 18)
    for b in range(q.shape[0]):
        floating_base_terms_into(arm, q[b], qd[b], w[b], g[b], H[b], h[b], rigid[b], work, vec)


def _stacked_terms(q, qd, arm: ArmParams, body_rate, gravity_B, rigid: bool):
    """H, h of :func:`floating_base_terms` and, with ``rigid``, the wrench part of the frozen
    arm's velocity product (q̇ = 0, no gravity, no acceleration): the batched side of
    :func:`floating_base_terms_into`."""
    n = arm.n_dof
    q = _check_joints("q", q, n)
    qd = _check_joints("qd", qd, n)
    rows, lead = batch_rows(q, qd, body_rate, gravity_B, widths=(n, n, 3, 3))
    b, k = rows[0].shape[0], 6 + n
    H, h, w_rigid = np.empty((b, k, k)), np.empty((b, k)), np.empty((b, 6 if rigid else 0))
    _floating_base_batch(ArmArrays.of(arm), *rows, H, h, w_rigid)
    return (
        H.reshape(lead + (k, k)),
        h.reshape(lead + (k,)),
        w_rigid.reshape(lead + (6,)) if rigid else None,
    )


__all__ = [
    "RneResult",
    "arm_bias",
    "arm_mass_matrix",
    "arm_wrench_on_body",
    "base_motion_in_arm_frame",
    "floating_base_terms",
    "recursive_newton_euler",
]
