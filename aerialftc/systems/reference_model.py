"""The thesis's own equations of motion (2.81-2.85, arm wrench by RNE 2.59-2.79) as a second plant.

State: X, Y, Z (m), φ, θ, ψ (thesis angles, rad), u, v, w (body velocity, m/s), p, q, r
(right-handed body rates, rad/s) — 12 — then, with an arm, the joint angles q_1..q_n (rad) and
rates q̇_1..q̇_n (rad/s): 12 + 2n. The thesis writes 2.85 for its pitch-up-positive U3; here the
body torques come from :func:`aerialftc.systems.rotors.rotor_wrench`, the one implementation of
2.32-2.46, so the moment about +y is −U3 (see :mod:`aerialftc.frames`).

Without an arm (:func:`newton_euler_derivatives`)
-------------------------------------------------
* Translation, 2.82: V̇ = (F_G + [0, 0, U1] − m ω×V + F_D)/m with F_G of 2.31.
* Rotation, 2.85: ω̇ = I⁻¹(τ_T + τ_G − ω×Iω + τ_D).
* Kinematics: Γ̇ = ^E R_B V (2.12, R of 2.11); Θ̇ from 2.17 (row 2 sign-corrected, frames.py).

This is the exact rigid-body motion, so it agrees with the MultibodyPlant (tests pin it to 1e-6).
The same function with ``mass_properties`` from :func:`lumped_mass_properties` is the old lumped
model of an arm vehicle (arm frozen, its mass and inertia in m and I_S, 2.19-2.27); the system
identification still uses it that way.

With a moving arm (:func:`arm_model_derivatives`)
-------------------------------------------------
``coupling="thesis"`` (default) is the thesis's reading, and an approximation in three places:

* Joints, decoupled: q̈ = M_arm(q)⁻¹(τ − b(q, q̇, ω, g_B)) with M_arm and b from RNE
  (:func:`aerialftc.systems.rne.arm_mass_matrix`, :func:`~aerialftc.systems.rne.arm_bias`): the
  quadrotor is the arm's floating base, moving at ω with gravity folded in as 2.71 does, but its
  linear and angular *acceleration* is left out of the arm's equation (the arm controller treats
  it as a disturbance). Approximation 1.
* Arm wrench on the body: with that q̈,
  (f_1, μ_1) = −[W(q, q̇, q̈; ω, ω̇ = 0, a = −g_B) − W(q, 0, 0; ω, 0, 0)], W being the RNE wrench
  the base exerts on link 1 moved to the body origin (sign: the module docstring of
  :mod:`aerialftc.systems.rne`). The first term is 2.71/2.75 with Γ̈ = 0 and ω̇_0 = 0: gravity
  on the arm (its weight *and* its moment about the body origin) and the arm's motion relative to
  the body (q̈, q̇², Coriolis 2ω×q̇). The second removes the arm's rigid-body velocity product
  (ω × I ω of the arm as if frozen), which 2.85's ω × I_S ω already counts. Nothing of the
  arm's inertia against the body's own acceleration is in f_1, μ_1: that is in m and I_S.
* Body, 2.82 and 2.85: V̇ = (−m_Q g e + [0, 0, U1] − m ω×V + f_1 + F_D)/m with m the total mass
  and m_Q g (2.82 as printed: the arm's weight comes through f_1), and
  ω̇ = I_S(q)⁻¹(τ_T + τ_G − ω × I_S ω + μ_1 + τ_D) with I_S(q) about the system centre of mass at
  the current q (2.19-2.27). Written about the body origin, this drops the offset C_M of the
  centre of mass: the cross terms m S(C_M) between translation and rotation and the parallel-axis
  part m S(C_M)S(C_M)ᵀ of the inertia about the body origin. Approximation 2. The rate
  dependence of I_S(q) (İ_S ω) is left out as in 2.85. Approximation 3.

``coupling="exact"`` solves the coupled base + arm equations instead: the quadrotor's own
Newton-Euler (m_Q, I_Q about its centre of mass at the body origin) with the arm's wrench from
RNE at the *unknown* body and joint accelerations, which is linear in them
(:func:`aerialftc.systems.rne.floating_base_terms`), so one (6+n)×(6+n) solve per step gives V̇,
ω̇ and q̈. This is the same mechanics as the MultibodyPlant (tests: 1e-9).

With the arm stowed and still (q̇ = 0, τ holding it), the thesis reading equals the old lumped
model except for the arm's gravity moment about the body origin, which the lumped model drops
and 2.85 keeps through μ_1.

Ports
-----
Inputs: ``rotor_speed`` (4, effective RPM); ``disturbance`` (6, optional: F_D then τ_D in the
body frame); with an arm, ``joint_torque`` (n, N·m; unconnected means zero) — the
MultibodyPlant's actuation, driven by the same :class:`aerialftc.systems.plant.JointServo`.
Outputs: ``state`` (21, thesis coordinates), ``arm_state`` (2n: q then q̇), ``model_state``.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from aerialftc.frames import (
    PITCH_SIGN,
    STATE_SIZE,
    euler_accelerations_into,
    euler_rates,
    euler_rates_into,
    rotation_body_to_world,
    rotation_into,
)
from aerialftc.jit import batch_rows, cholesky_solve_into, cross_into, loop_njit, njit
from aerialftc.systems.rne import (
    ArmArrays,
    _cross,
    floating_base_terms,
    floating_base_terms_into,
)
from aerialftc.systems.rotors import mixer_matrix, rotor_wrench, rotor_wrench_into
from aerialftc.vehicles import GRAVITY, Vehicle

REFERENCE_STATE_SIZE = 12
COUPLINGS = ("thesis", "exact")


def arm_mass_properties(q, vehicle: Vehicle):
    """Total mass m, centre of mass C_M (..., 3) and inertia I_S (..., 3, 3) about C_M at the
    joint angles ``q`` (..., n), body frame (2.19-2.27), batched."""
    arm = vehicle.arm
    if arm is None:
        raise ValueError(f"vehicle {vehicle.name!r} has no arm")
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (arm.n_dof,):
        raise ValueError(f"q must have {arm.n_dof} entries on its last axis, got shape {q.shape}")
    batch = q.shape[:-1]
    R0 = np.asarray(arm.R_B0, dtype=float)
    p = np.broadcast_to(np.asarray(arm.base_offset, dtype=float), batch + (3,))
    masses = [vehicle.m_Q]
    coms = [np.zeros(batch + (3,))]
    inertias = [np.broadcast_to(vehicle.inertia, batch + (3, 3))]
    angle = np.zeros(batch)
    for i, L in enumerate(arm.link_lengths):
        angle = angle + q[..., i]
        c, s = np.cos(angle), np.sin(angle)
        Rz = np.zeros(batch + (3, 3))
        Rz[..., 0, 0], Rz[..., 0, 1], Rz[..., 1, 0], Rz[..., 1, 1] = c, -s, s, c
        Rz[..., 2, 2] = 1.0
        R_i = R0 @ Rz  # 2.21
        masses.append(arm.link_masses[i])
        coms.append(p + R_i[..., :, 0] * (L / 2.0))  # 2.20
        inertias.append(R_i @ arm.link_inertia(i) @ np.swapaxes(R_i, -1, -2))  # 2.22
        p = p + R_i[..., :, 0] * L
    m = float(sum(masses))
    C_M = sum(mi * ci for mi, ci in zip(masses, coms, strict=True)) / m  # 2.19
    I_S = np.zeros(batch + (3, 3))
    for mi, ci, Ii in zip(masses, coms, inertias, strict=True):
        d = ci - C_M  # 2.24
        dd = np.einsum("...i,...i->...", d, d)
        I_S = I_S + Ii + mi * (dd[..., None, None] * np.eye(3) - d[..., :, None] * d[..., None, :])
        # 2.23 / 2.27: m S(C) S(C)^T
    return m, C_M, I_S


def lumped_mass_properties(vehicle: Vehicle, arm_q=None):
    """Total mass m, centre of mass C_M (body frame) and inertia I_S about C_M (2.19-2.27).

    ``arm_q`` defaults to the stowed angles; see :func:`arm_mass_properties` for a batch.
    """
    if vehicle.arm is None:
        return vehicle.m_Q, np.zeros(3), vehicle.inertia
    q = vehicle.arm.stowed if arm_q is None else arm_q
    return arm_mass_properties(q, vehicle)


@loop_njit
def newton_euler_into(x, R, omega, m, I_S, I_S_inv, disturbance, M, I_r, xdot, work):
    """Write ẋ of the 12-state reference model (2.81-2.85) into ``xdot`` (12,) (kernel).

    ``x`` (12,) and ``R`` = ^E R_B of its angles (:func:`aerialftc.frames.rotation_into`, or the
    plant's own rotation matrix, which a caller may already hold), effective rotor speeds
    ``omega`` (4,, RPM), mass ``m``, inertia ``I_S`` and its inverse (3, 3), body-frame
    ``disturbance`` (6,: F_D, τ_D), mixer ``M`` and rotor inertia ``I_r`` of
    :func:`aerialftc.systems.rotors.rotor_wrench_into`; ``work`` is scratch of at least
    :data:`NEWTON_EULER_WORK` floats (kernels do not allocate per step).
    """
    V, w = x[6:9], x[9:12]
    f_B, t_B = work[0:3], work[3:6]
    rotor_wrench_into(M, I_r, omega, w, f_B, t_B)
    Iw, wxV, wxIw = work[6:9], work[9:12], work[12:15]
    for i in range(3):
        Iw[i] = I_S[i, 0] * w[0] + I_S[i, 1] * w[1] + I_S[i, 2] * w[2]
    cross_into(w, V, wxV)
    cross_into(w, Iw, wxIw)
    torque = t_B  # in place
    for i in range(3):
        xdot[i] = R[i, 0] * V[0] + R[i, 1] * V[1] + R[i, 2] * V[2]  # 2.12
        gravity_i = -m * GRAVITY * R[2, i]  # 2.31: third row of ^E R_B is [sθ, cθ sφ, cθ cφ]
        xdot[6 + i] = (f_B[i] + gravity_i - m * wxV[i] + disturbance[i]) / m  # 2.82
        torque[i] = t_B[i] - wxIw[i] + disturbance[3 + i]
    euler_rates_into(x[3], x[4], w[0], w[1], w[2], xdot[3:6])  # 2.17
    for i in range(3):  # 2.85
        xdot[9 + i] = (
            I_S_inv[i, 0] * torque[0] + I_S_inv[i, 1] * torque[1] + I_S_inv[i, 2] * torque[2]
        )


NEWTON_EULER_WORK = 15
"""Scratch floats :func:`newton_euler_into` needs."""


_ZERO_WRENCH = np.zeros(6)


@njit
def _newton_euler_batch(x, omega, m, I_S, I_S_inv, d, M, I_r, xdot):
    work, R = np.empty(NEWTON_EULER_WORK), np.empty((3, 3))
    for i in range(x.shape[0]):
        rotation_into(x[i, 3], x[i, 4], x[i, 5], R)
        newton_euler_into(x[i], R, omega[i], m, I_S, I_S_inv, d[i], M, I_r, xdot[i], work)


def newton_euler_derivatives(x, omega, vehicle: Vehicle, mass_properties=None, disturbance=None):
    """ẋ of the 12-state reference model (2.81-2.85), batched over a leading axis.

    Parameters
    ----------
    x : (..., 12) state, see the module docstring.
    omega : (..., 4) effective rotor speeds (RPM).
    mass_properties : (m, I_S) from :func:`lumped_mass_properties`; default the vehicle's own.
    disturbance : (..., 6) body-frame force F_D and torque τ_D, optional.
    """
    if mass_properties is None:
        mass_properties = lumped_mass_properties(vehicle)[0::2]
    m, I_S = mass_properties
    I_S = np.ascontiguousarray(I_S, dtype=float)
    if I_S.shape != (3, 3):
        raise ValueError(f"inertia I_S must have shape (3, 3), got {I_S.shape}")
    d = _ZERO_WRENCH if disturbance is None else disturbance
    rows, lead = batch_rows(
        x, omega, d, widths=(REFERENCE_STATE_SIZE, 4, 6), names=("x", "omega", "disturbance")
    )
    xdot = np.empty_like(rows[0])
    _newton_euler_batch(
        rows[0], rows[1], float(m), I_S, np.linalg.inv(I_S), rows[2],
        mixer_matrix(vehicle), float(vehicle.I_r), xdot,
    )  # fmt: skip
    return xdot.reshape(lead + (12,))


@loop_njit
def reference_state_into(x, R, xdot, out, work):
    """Write the 21-element thesis ``state`` from the reference model's ``x`` and ``xdot`` (12,
    each) into ``out`` (21,) (kernel): pose, its rates, world acceleration, Θ̈, body rates.
    ``R`` is ^E R_B of the angles of ``x`` (as for :func:`newton_euler_into`); ``work``:
    scratch of at least :data:`REFERENCE_STATE_WORK` floats."""
    w = x[9:12]
    a_B, wxV = work[0:3], work[3:6]
    cross_into(w, x[6:9], wxV)
    for i in range(3):
        a_B[i] = xdot[6 + i] + wxV[i]
    for i in range(6):
        out[i] = x[i]
        out[6 + i] = xdot[i]
    for i in range(3):
        out[12 + i] = R[i, 0] * a_B[0] + R[i, 1] * a_B[1] + R[i, 2] * a_B[2]
        out[18 + i] = w[i] * PITCH_SIGN[i]
    euler_accelerations_into(x[3], x[4], w[0], w[1], w[2], xdot[9], xdot[10], xdot[11], out[15:18])


REFERENCE_STATE_WORK = 6
"""Scratch floats :func:`reference_state_into` needs."""


@njit
def _reference_state_batch(x, xdot, out):
    work, R = np.empty(REFERENCE_STATE_WORK), np.empty((3, 3))
    for i in range(x.shape[0]):
        rotation_into(x[i, 3], x[i, 4], x[i, 5], R)
        reference_state_into(x[i], R, xdot[i], out[i], work)


def reference_state_output(x, xdot):
    """The 21-element thesis ``state`` from the reference model's state and derivative."""
    x = np.atleast_1d(np.asarray(x, dtype=float))
    xdot = np.atleast_1d(np.asarray(xdot, dtype=float))
    k = REFERENCE_STATE_SIZE  # the arm's entries after the first 12 are not read
    (xr, dr), lead = batch_rows(x[..., :k], xdot[..., :k], widths=(k, k), names=("x", "xdot"))
    out = np.empty((xr.shape[0], STATE_SIZE))
    _reference_state_batch(xr, dr, out)
    return out.reshape(lead + (STATE_SIZE,))


@loop_njit
def exact_arm_accelerations_into(arm, m_Q, I_Q, q, qd, w, f_B, t_B, g_B, tau, acc, A, h, work):
    """Body and joint accelerations of the coupled floating base + arm (kernel).

    The quadrotor's own Newton-Euler (mass ``m_Q``, inertia ``I_Q`` (3, 3) about its centre of
    mass at the body origin) with the arm's wrench from RNE at the unknown accelerations, which
    is linear in them (:func:`aerialftc.systems.rne.floating_base_terms_into`):
    (H + diag(m_Q 1, I_Q)) [a_B; ω̇; q̈] = [f_B; t_B − ω × I_Q ω; τ] − h, one Cholesky solve.

    ``arm``: :class:`aerialftc.systems.rne.ArmArrays`; ``q``, ``qd`` (n,); body rate ``w``;
    ``f_B`` the body-frame force on the quadrotor body (rotors, m_Q g_B, disturbance), ``t_B``
    its torque (rotors, disturbance), ``g_B`` gravity in the body frame, ``tau`` the joint
    torques. Writes ``acc`` (6 + n: a_B = V̇ + ω × V, ω̇, q̈); ``A`` (6+n, 6+n), ``h`` (6+n) and
    ``work`` (:func:`aerialftc.systems.rne.floating_base_work`) are scratch.
    """
    n = q.shape[0]
    floating_base_terms_into(arm, q, qd, w, g_B, A, h, h, False, h, work)
    Iw0 = I_Q[0, 0] * w[0] + I_Q[0, 1] * w[1] + I_Q[0, 2] * w[2]
    Iw1 = I_Q[1, 0] * w[0] + I_Q[1, 1] * w[1] + I_Q[1, 2] * w[2]
    Iw2 = I_Q[2, 0] * w[0] + I_Q[2, 1] * w[1] + I_Q[2, 2] * w[2]
    wIw = (w[1] * Iw2 - w[2] * Iw1, w[2] * Iw0 - w[0] * Iw2, w[0] * Iw1 - w[1] * Iw0)
    for i in range(3):
        A[i, i] += m_Q
        for j in range(3):
            A[3 + i, 3 + j] += I_Q[i, j]
        acc[i] = f_B[i] - h[i]
        acc[3 + i] = t_B[i] - wIw[i] - h[3 + i]
    for i in range(n):
        acc[6 + i] = tau[i] - h[6 + i]
    cholesky_solve_into(A, acc)


@njit
def _exact_batch(arm, m_Q, I_Q, q, qd, w, f_B, t_B, g_B, tau, acc):
    n = q.shape[1]
    A, h = np.empty((6 + n, 6 + n)), np.empty(6 + n)
    work = np.empty((4 * n + 12, 3))
    for b in range(q.shape[0]):
        exact_arm_accelerations_into(arm, m_Q, I_Q, q[b], qd[b], w[b], f_B[b], t_B[b], g_B[b],
                                     tau[b], acc[b], A, h, work)  # fmt: skip


def exact_arm_accelerations(q, qd, w, f_B, t_B, g_B, tau, vehicle: Vehicle) -> np.ndarray:
    """(..., 6 + n) a_B, ω̇, q̈ of the coupled floating base + arm, batched
    (:func:`exact_arm_accelerations_into`)."""
    n = vehicle.arm.n_dof
    rows, lead = batch_rows(q, qd, w, f_B, t_B, g_B, tau, widths=(n, n, 3, 3, 3, 3, n))
    acc = np.empty((rows[0].shape[0], 6 + n))
    _exact_batch(ArmArrays.of(vehicle.arm), float(vehicle.m_Q),
                 np.ascontiguousarray(vehicle.inertia, dtype=float), *rows, acc)  # fmt: skip
    return acc.reshape(lead + (6 + n,))


def _concat_batched(parts):
    """Concatenate on the last axis after broadcasting the leading (batch) axes only."""
    rows, lead = batch_rows(*parts, widths=(None,) * len(parts))  # no kernel reads these rows
    return np.concatenate(rows, axis=-1).reshape(lead + (-1,))


def _cross_inertia(w, I):
    """ω × (I ω) for batched ω (..., 3) and I (3, 3) or (..., 3, 3)."""
    return _cross(w, np.einsum("...ij,...j->...i", I, w))


def arm_model_derivatives(
    x, omega, joint_torque, vehicle: Vehicle, *, disturbance=None, coupling: str = "thesis"
):
    """ẋ of the (12 + 2n)-state model with a moving arm, batched over leading axes.

    Parameters
    ----------
    x : (..., 12 + 2n) state, see the module docstring.
    omega : (..., 4) effective rotor speeds (RPM).
    joint_torque : (..., n) joint actuator torques τ (N·m).
    vehicle : Vehicle with an arm.
    disturbance : (..., 6) body-frame force F_D and torque τ_D, optional.
    coupling : "thesis" (decoupled arm, 2.82/2.85 with I_S(q) and the RNE wrench) or "exact"
        (the coupled base + arm equations), see the module docstring.

    Returns
    -------
    xdot : (..., 12 + 2n)

    Example
    -------
    >>> from aerialftc.vehicles import LARGE_AM
    >>> x = ReferenceModel.initial_state([0, 0, 1], arm_q=LARGE_AM.arm.stowed)
    >>> arm_model_derivatives(x, [LARGE_AM.hover_omega] * 4, [0.0, 0.0], LARGE_AM).shape
    (16,)
    """
    arm = vehicle.arm
    if arm is None:
        raise ValueError(f"vehicle {vehicle.name!r} has no arm; use newton_euler_derivatives")
    if coupling not in COUPLINGS:
        raise ValueError(f"coupling must be one of {COUPLINGS}, got {coupling!r}")
    n = arm.n_dof
    x = np.asarray(x, dtype=float)
    if x.shape[-1:] != (REFERENCE_STATE_SIZE + 2 * n,):
        raise ValueError(f"x must have {REFERENCE_STATE_SIZE + 2 * n} entries, got {x.shape}")
    tau = np.asarray(joint_torque, dtype=float)
    if tau.shape[-1:] != (n,):
        raise ValueError(f"joint_torque must have {n} entries, got shape {tau.shape}")
    euler, V, w = x[..., 3:6], x[..., 6:9], x[..., 9:12]
    q, qd = x[..., 12 : 12 + n], x[..., 12 + n :]
    R = rotation_body_to_world(euler)
    g_B = -GRAVITY * R[..., 2, :]  # gravity in the body frame, ^E R_B^T (0, 0, −g)
    f_B, t_B = rotor_wrench(omega, w, vehicle)
    f_B = f_B + vehicle.m_Q * g_B  # 2.31 with the quadrotor's mass (2.82 as printed)
    if disturbance is not None:
        d = np.asarray(disturbance, dtype=float)
        f_B = f_B + d[..., :3]
        t_B = t_B + d[..., 3:]
    if coupling == "thesis":
        H, h, w_rigid = floating_base_terms(q, qd, arm, w, g_B, rigid_velocity_product=True)
        # joints: M_arm q̈ = τ − b(q, q̇, ω, g_B), the body's acceleration left out
        qdd = np.linalg.solve(H[..., 6:, 6:], (tau - h[..., 6:])[..., None])[..., 0]
        # wrench of the body on the arm at that q̈ (linear in q̈), less the frozen arm's ω×Iω
        w_arm = np.einsum("...ij,...j->...i", H[..., 0:6, 6:], qdd) + h[..., 0:6] - w_rigid
        f1, mu1 = -w_arm[..., 0:3], -w_arm[..., 3:6]  # 2.78-2.79, on the body (Newton III)
        m, _, I_S = arm_mass_properties(q, vehicle)
        Vdot = (f_B - m * _cross(w, V) + f1) / m  # 2.82
        torque = t_B - _cross_inertia(w, I_S) + mu1
        wdot = np.linalg.solve(I_S, torque[..., None])[..., 0]  # 2.85
    else:
        acc = exact_arm_accelerations(q, qd, w, f_B, t_B, g_B, tau, vehicle)
        Vdot = acc[..., 0:3] - _cross(w, V)  # a_B = V̇ + ω × V
        wdot, qdd = acc[..., 3:6], acc[..., 6:]
    parts = [
        np.einsum("...ij,...j->...i", R, V),  # 2.12
        euler_rates(euler, w),  # 2.17
        Vdot,
        wdot,
        qd,
        qdd,
    ]
    return _concat_batched(parts)


class ReferenceModel(LeafSystem):
    """Continuous-time Newton-Euler model (2.81-2.85, arm by RNE) with the plant's ports.

    Parameters
    ----------
    vehicle : Vehicle
    coupling : "thesis" (default) or "exact", used when the vehicle has an arm (see
        :func:`arm_model_derivatives`).
    """

    def __init__(self, vehicle: Vehicle, *, coupling: str = "thesis"):
        super().__init__()
        if coupling not in COUPLINGS:
            raise ValueError(f"coupling must be one of {COUPLINGS}, got {coupling!r}")
        self._vehicle = vehicle
        self._coupling = coupling
        m, _, I_S = lumped_mass_properties(vehicle)
        self._mass_properties = (m, I_S)
        n = vehicle.arm.n_dof if vehicle.arm else 0
        self._n = n
        self._speed = self.DeclareVectorInputPort("rotor_speed", 4)
        self._dist = self.DeclareVectorInputPort("disturbance", 6)
        self._torque = self.DeclareVectorInputPort("joint_torque", n) if n else None
        x0 = self.initial_state(np.zeros(3), arm_q=vehicle.arm.stowed if n else None)
        self._x = self.DeclareContinuousState(BasicVector(x0))
        self.DeclareVectorOutputPort("state", STATE_SIZE, self._calc_state)
        self.DeclareVectorOutputPort(
            "arm_state",
            2 * n,
            lambda c, o: o.SetFromVector(
                c.get_continuous_state_vector().CopyToVector()[REFERENCE_STATE_SIZE:]
            ),
            prerequisites_of_calc={self.xc_ticket()},
        )
        self.DeclareStateOutputPort("model_state", self._x)

    def _xdot(self, context):
        x = context.get_continuous_state_vector().CopyToVector()
        d = self._dist.Eval(context) if self._dist.HasValue(context) else None
        omega = self._speed.Eval(context)
        if not self._n:
            return x, newton_euler_derivatives(x, omega, self._vehicle, self._mass_properties, d)
        tau = self._torque.Eval(context) if self._torque.HasValue(context) else np.zeros(self._n)
        return x, arm_model_derivatives(
            x, omega, tau, self._vehicle, disturbance=d, coupling=self._coupling
        )

    def DoCalcTimeDerivatives(self, context, derivatives):
        derivatives.get_mutable_vector().SetFromVector(self._xdot(context)[1])

    def _calc_state(self, context, output):
        x, xdot = self._xdot(context)
        k = REFERENCE_STATE_SIZE
        output.SetFromVector(reference_state_output(x[:k], xdot[:k]))

    @staticmethod
    def initial_state(position, yaw=0.0, arm_q=None):
        """A state at rest at ``position`` with heading ``yaw``; with ``arm_q`` the joints at
        those angles and still (12 + 2n entries), else the 12-entry state."""
        x = np.zeros(REFERENCE_STATE_SIZE)
        x[0:3] = position
        x[5] = yaw
        if arm_q is None:
            return x
        q = np.atleast_1d(np.asarray(arm_q, dtype=float))
        return np.concatenate([x, q, np.zeros_like(q)])
