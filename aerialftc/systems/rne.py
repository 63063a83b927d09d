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

from aerialftc.jit import batch_rows, cross_into, loop_njit, njit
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
    """Scratch of the RNE kernels for an n-link arm ((4n + 12, 3) floats)."""
    return np.empty((4 * n + 12, 3))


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
    for j in range(3):
        work[3 * n + 8, j], work[3 * n + 9, j], work[3 * n + 10, j] = w0[j], wd0[j], a0[j]
    _rne_rows(lengths, masses, inertia, cs, 0, qd, qdd, True, True, tau, 0, work)
    for j in range(3):
        f0[j], mu0[j] = work[3 * n + 4, j], work[3 * n + 5, j]


@loop_njit
def _rne_rows(lengths, masses, inertia, cs, ocs, qd, qdd, with_qd, with_qdd, tau, otau, work):
    """:func:`rne_into` on rows of ``work``: the base motion ω_0, ω̇_0, ^0p̈_0 in rows 3n + 8,
    3n + 9, 3n + 10, the wrench ^0f_1, ^0μ_1 written to rows 3n + 4, 3n + 5; joint i's
    (cos, sin) in ``cs[ocs + i]``; q̇ (q̈) taken as zero unless ``with_qd`` (``with_qdd``); τ_i
    written to ``tau[otau + i]``."""
    # scalars and rows of ``work`` by index; per link, ω_i in row i, ω̇_i in row n + i, the
    # centre-of-mass acceleration in row 2n + i
    n = lengths.shape[0]
    b = 3 * n + 8
    w0_, w1_, w2_ = work[b, 0], work[b, 1], work[b, 2]
    d0, d1, d2 = work[b + 1, 0], work[b + 1, 1], work[b + 1, 2]
    a0_, a1_, a2_ = work[b + 2, 0], work[b + 2, 1], work[b + 2, 2]
    # forward recursion (2.59-2.62), all in frame i; ^i r_{i-1,i} = (L, 0, 0),
    # ^i r_{i,ci} = (−L/2, 0, 0); v × (l, 0, 0) = (0, v_z l, −v_y l)
    for i in range(n):
        c, s = cs[ocs + i, 0], cs[ocs + i, 1]
        L = lengths[i]
        qdi = qd[i] if with_qd else 0.0
        t0 = d0 + qdi * w1_  # ω̇_{i-1} + q̈ z + q̇ ω_{i-1} × z (2.60)
        t1 = d1 - qdi * w0_
        t2 = d2 + qdd[i] if with_qdd else d2
        d0, d1, d2 = c * t0 + s * t1, -s * t0 + c * t1, t2  # R_z(q)^T
        w2_ += qdi  # 2.59
        w0_, w1_ = c * w0_ + s * w1_, -s * w0_ + c * w1_
        a0_, a1_ = c * a0_ + s * a1_, -s * a0_ + c * a1_
        # 2.61: a += ω̇ × r + ω × (ω × r), r = (L, 0, 0); ω × r = (0, ω_z L, −ω_y L)
        wr1, wr2 = w2_ * L, -w1_ * L
        a0_ += w1_ * wr2 - w2_ * wr1
        a1_ += d2 * L - w0_ * wr2
        a2_ += -d1 * L + w0_ * wr1
        # 2.62 with r = (−L/2, 0, 0)
        h = -0.5 * L
        wr1, wr2 = w2_ * h, -w1_ * h
        work[2 * n + i, 0] = a0_ + (w1_ * wr2 - w2_ * wr1)
        work[2 * n + i, 1] = a1_ + (d2 * h - w0_ * wr2)
        work[2 * n + i, 2] = a2_ + (-d1 * h + w0_ * wr1)
        work[i, 0], work[i, 1], work[i, 2] = w0_, w1_, w2_
        work[n + i, 0], work[n + i, 1], work[n + i, 2] = d0, d1, d2
    # backward recursion (2.63-2.65) from the free tip (2.76-2.77); fn, mun:
    # ^i R_{i+1} ^{i+1}f_{i+1} and its moment, already in frame i
    fn0, fn1, fn2, mn0, mn1, mn2 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    for i in range(n - 1, -1, -1):
        L, mi = lengths[i], masses[i]
        f0_ = fn0 + mi * work[2 * n + i, 0]  # 2.63
        f1_ = fn1 + mi * work[2 * n + i, 1]
        f2_ = fn2 + mi * work[2 * n + i, 2]
        wi0, wi1, wi2 = work[i, 0], work[i, 1], work[i, 2]
        I0, I1, I2 = inertia[i, 0], inertia[i, 1], inertia[i, 2]
        Iw0, Iw1, Iw2 = wi0 * I0, wi1 * I1, wi2 * I2
        hl = 0.5 * L
        # 2.64 about O_{i-1}: −f × (L/2, 0, 0) + μ_{i+1} + f_{i+1} × (−L/2, 0, 0) + I ω̇ + ω × Iω
        mu0_ = mn0 + work[n + i, 0] * I0 + (wi1 * Iw2 - wi2 * Iw1)
        mu1_ = -f2_ * hl + mn1 - fn2 * hl + work[n + i, 1] * I1 + (wi2 * Iw0 - wi0 * Iw2)
        mu2_ = f1_ * hl + mn2 + fn1 * hl + work[n + i, 2] * I2 + (wi0 * Iw1 - wi1 * Iw0)
        tau[otau + i] = mu2_  # 2.65: ^{i-1}R_i^T z_0 = z_0 for R_z
        c, s = cs[ocs + i, 0], cs[ocs + i, 1]
        fn0, fn1, fn2 = c * f0_ - s * f1_, s * f0_ + c * f1_, f2_  # R_z(q)
        mn0, mn1, mn2 = c * mu0_ - s * mu1_, s * mu0_ + c * mu1_, mu2_
    o = 3 * n + 4
    work[o, 0], work[o, 1], work[o, 2] = fn0, fn1, fn2
    work[o + 1, 0], work[o + 1, 1], work[o + 1, 2] = mn0, mn1, mn2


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
    _base_rows(arm, w_B[0], w_B[1], w_B[2], wd_B[0], wd_B[1], wd_B[2], a_B[0], a_B[1], a_B[2],
               work)  # fmt: skip
    _rne_rows(arm.lengths, arm.masses, arm.inertia, cs, 0, qd, qdd, True, True, tau, 0, work)
    _on_body_rows(arm, work, 1.0, f_B, 0, mu_B, 0)


@loop_njit
def _base_rows(arm, w0, w1, w2, e0, e1, e2, a0, a1, a2, work):
    """ω_0, ω̇_0, ^0p̈_0 (2.70-2.75) of the body motion ω = (w0, w1, w2), ω̇ = (e0, e1, e2),
    a_B = (a0, a1, a2) into the base rows of :func:`_rne_rows`, with the base point's
    a_O0 = a_B + ω̇ × ^B p_0 + ω × (ω × ^B p_0) (as :func:`base_motion_into`)."""
    R, p = arm.R_B0, arm.p0
    b = 3 * arm.lengths.shape[0] + 8
    s0, s1, s2 = w1 * p[2] - w2 * p[1], w2 * p[0] - w0 * p[2], w0 * p[1] - w1 * p[0]
    u0, u1, u2 = w1 * s2 - w2 * s1, w2 * s0 - w0 * s2, w0 * s1 - w1 * s0
    s0, s1, s2 = e1 * p[2] - e2 * p[1], e2 * p[0] - e0 * p[2], e0 * p[1] - e1 * p[0]
    s0, s1, s2 = a0 + s0 + u0, a1 + s1 + u1, a2 + s2 + u2
    for j in range(3):  # v @ R = R^T v: 2.74, 2.75, 2.71
        work[b, j] = w0 * R[0, j] + w1 * R[1, j] + w2 * R[2, j]
        work[b + 1, j] = e0 * R[0, j] + e1 * R[1, j] + e2 * R[2, j]
        work[b + 2, j] = s0 * R[0, j] + s1 * R[1, j] + s2 * R[2, j]


@loop_njit
def _on_body_rows(arm, work, sign, f_out, of, mu_out, om):
    """``sign`` times the arm's wrench ON the body (2.78-2.79, Newton III: −^B R_0 ^0f_1 and
    −(^B R_0 ^0μ_1 + ^B p_0 × ^B R_0 ^0f_1)) from the output rows of :func:`_rne_rows`, into
    ``f_out[of:of+3]`` and ``mu_out[om:om+3]``."""
    R, p = arm.R_B0, arm.p0
    r = 3 * arm.lengths.shape[0] + 4
    f0 = R[0, 0] * work[r, 0] + R[0, 1] * work[r, 1] + R[0, 2] * work[r, 2]
    f1 = R[1, 0] * work[r, 0] + R[1, 1] * work[r, 1] + R[1, 2] * work[r, 2]
    f2 = R[2, 0] * work[r, 0] + R[2, 1] * work[r, 1] + R[2, 2] * work[r, 2]
    m0 = R[0, 0] * work[r + 1, 0] + R[0, 1] * work[r + 1, 1] + R[0, 2] * work[r + 1, 2]
    m1 = R[1, 0] * work[r + 1, 0] + R[1, 1] * work[r + 1, 1] + R[1, 2] * work[r + 1, 2]
    m2 = R[2, 0] * work[r + 1, 0] + R[2, 1] * work[r + 1, 1] + R[2, 2] * work[r + 1, 2]
    m0 += p[1] * f2 - p[2] * f1  # the moment moved from ^B p_0 to the body origin
    m1 += p[2] * f0 - p[0] * f2
    m2 += p[0] * f1 - p[1] * f0
    f_out[of], f_out[of + 1], f_out[of + 2] = -sign * f0, -sign * f1, -sign * f2
    mu_out[om], mu_out[om + 1], mu_out[om + 2] = -sign * m0, -sign * m1, -sign * m2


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
    """Scratch of :func:`floating_base_terms_into` for an n-link arm (:func:`rne_work`)."""
    return rne_work(n)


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
    (cos, sin); ``work``: :func:`rne_work` scratch (rows 0 … 2n used).
    """
    _mass_rows(arm, cs, 0, H, work)


@loop_njit
def _mass_rows(arm, cs, ocs, H, work):
    """:func:`floating_base_mass_into` with joint i's (cos, sin) in ``cs[ocs + i]``."""
    # rows of ``work`` by index: P_i in row i, c_i in row n + 1 + i
    n = arm.lengths.shape[0]
    R, p0, L, m, I = arm.R_B0, arm.p0, arm.lengths, arm.masses, arm.inertia
    oc = n + 1
    z0, z1, z2 = R[0, 2], R[1, 2], R[2, 2]
    for a in range(3):
        work[0, a] = p0[a]
    for r in range(6 + n):
        for c in range(6 + n):
            H[r, c] = 0.0
    ct, st = 1.0, 0.0  # cos, sin of q_1 + … + q_i
    mc0, mc1, mc2, m_arm = 0.0, 0.0, 0.0, 0.0  # Σ m_i c_i, Σ m_i
    for i in range(n):
        ci, si = cs[ocs + i, 0], cs[ocs + i, 1]
        ct, st = ct * ci - st * si, st * ci + ct * si
        mi, hl = m[i], 0.5 * L[i]
        for a in range(3):
            ex = R[a, 0] * ct + R[a, 1] * st
            work[oc + i, a] = work[i, a] + hl * ex
            work[i + 1, a] = work[i, a] + L[i] * ex
        c0, c1, c2 = work[oc + i, 0], work[oc + i, 1], work[oc + i, 2]
        cc = c0 * c0 + c1 * c1 + c2 * c2
        m_arm += mi
        mc0, mc1, mc2 = mc0 + mi * c0, mc1 + mi * c1, mc2 + mi * c2
        for a in range(3):  # m (|c|² 1 − c cᵀ) + I_i, the ω̇ block (upper triangle)
            ca = work[oc + i, a]
            exa, eya = R[a, 0] * ct + R[a, 1] * st, -R[a, 0] * st + R[a, 1] * ct
            za = R[a, 2]
            for b in range(a, 3):
                exb, eyb = R[b, 0] * ct + R[b, 1] * st, -R[b, 0] * st + R[b, 1] * ct
                H[3 + a, 3 + b] += (
                    mi * ((cc if a == b else 0.0) - ca * work[oc + i, b])
                    + I[i, 0] * exa * exb + I[i, 1] * eya * eyb + I[i, 2] * za * R[b, 2]
                )  # fmt: skip
    for a in range(3):
        H[a, a] = m_arm
    # −[m c]× (the a_B row, ω̇ column) and its transpose
    H[0, 4], H[0, 5], H[1, 5] = mc2, -mc1, mc0
    H[1, 3], H[2, 3], H[2, 4] = -mc2, mc1, -mc0
    for a in range(3):
        for b in range(3):
            H[3 + b, a] = H[a, 3 + b]
        for b in range(a):
            H[3 + a, 3 + b] = H[3 + b, 3 + a]
    # joint columns: u_ij = z × (c_i − P_j) for the links i ≥ j beyond joint j; I_i z = I_z z
    # (z is an axis of every link frame)
    for j in range(n):
        for i in range(j, n):
            c0, c1, c2 = work[oc + i, 0], work[oc + i, 1], work[oc + i, 2]
            d0, d1, d2 = c0 - work[j, 0], c1 - work[j, 1], c2 - work[j, 2]
            u0, u1, u2 = z1 * d2 - z2 * d1, z2 * d0 - z0 * d2, z0 * d1 - z1 * d0
            mi, Iz = m[i], I[i, 2]
            H[0, 6 + j] += mi * u0
            H[1, 6 + j] += mi * u1
            H[2, 6 + j] += mi * u2
            H[3, 6 + j] += mi * (c1 * u2 - c2 * u1) + Iz * z0
            H[4, 6 + j] += mi * (c2 * u0 - c0 * u2) + Iz * z1
            H[5, 6 + j] += mi * (c0 * u1 - c1 * u0) + Iz * z2
            for k in range(j, i + 1):  # joints k ≤ i share link i; u_ik with P_k
                e0, e1, e2 = c0 - work[k, 0], c1 - work[k, 1], c2 - work[k, 2]
                v0, v1, v2 = z1 * e2 - z2 * e1, z2 * e0 - z0 * e2, z0 * e1 - z1 * e0
                H[6 + j, 6 + k] += mi * (u0 * v0 + u1 * v1 + u2 * v2) + Iz
    for j in range(n):
        for r in range(6):
            H[6 + j, r] = H[r, 6 + j]
        for k in range(j + 1, n):
            H[6 + k, 6 + j] = H[6 + j, 6 + k]


@loop_njit
def floating_base_terms_into(arm, q, qd, w, g_B, H, h, rigid, with_rigid, tau_rigid, work):
    """H (6+n, 6+n), h (6+n) and, ``with_rigid``, the frozen arm's velocity product (6) into
    ``rigid``, of :func:`floating_base_terms` (kernel): H by composite rigid bodies
    (:func:`floating_base_mass_into`), h by one RNE call with the velocities, gravity and zero
    accelerations, the rigid product by one with q̇ = 0 and no gravity. ``work``:
    :func:`floating_base_work` (the joints' cos, sin in its last n rows); ``tau_rigid`` (n) takes
    the joint torques of the rigid product (scratch; not read without ``with_rigid``).
    """
    n = q.shape[0]
    ocs = 3 * n + 12
    for i in range(n):  # once for every term at this configuration
        work[ocs + i, 0], work[ocs + i, 1] = np.cos(q[i]), np.sin(q[i])
    _mass_rows(arm, work, ocs, H, work)
    _base_rows(arm, w[0], w[1], w[2], 0.0, 0.0, 0.0, -g_B[0], -g_B[1], -g_B[2], work)
    _rne_rows(arm.lengths, arm.masses, arm.inertia, work, ocs, qd, qd, True, False, h, 6, work)
    _on_body_rows(arm, work, -1.0, h, 0, h, 3)
    if with_rigid:  # (not in the step loop)
        _base_rows(arm, w[0], w[1], w[2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, work)
        _rne_rows(arm.lengths, arm.masses, arm.inertia, work, ocs, qd, qd, False, False,
                  tau_rigid, 0, work)  # fmt: skip
        _on_body_rows(arm, work, -1.0, rigid, 0, rigid, 3)


@njit
def _floating_base_batch(arm, q, qd, w, g, H, h, rigid):
    n = q.shape[1]
    work, tau_rigid = np.empty((4 * n + 12, 3)), np.empty(n)
    with_rigid = rigid.shape[1] == 6
    for b in range(q.shape[0]):
        floating_base_terms_into(arm, q[b], qd[b], w[b], g[b], H[b], h[b], rigid[b], with_rigid,
                                 tau_rigid, work)  # fmt: skip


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
