"""Thesis coordinates, the one place where Drake's angles become the thesis's, and signal layouts.

Pitch sign
----------
The thesis's pitch is the opposite of the right-handed ZYX pitch: its R_y(θ) (eq 2.9) is the
standard R_y(−θ), so its thrust direction (2.36) tilts towards −X for positive θ, and its pitch
moment U3 = l_s·k(ω1² − ω2² − ω3² + ω4²) (2.47) is the moment about −y for the rotor layout of
:mod:`aerialftc.vehicles`. The physically consistent reading used everywhere here:

* θ_thesis = −θ_rh, θ̇_thesis = −θ̇_rh, θ̈_thesis = −θ̈_rh (nose-up positive, as the Crazyflie logs);
* q_thesis = −q_rh, so that q ≈ θ̇ at small angles as the thesis assumes (2.91);
* U3 is the moment about −y, so θ̈_thesis ≈ U3 / I_yy (3.13) holds with the right sign.

With these, rows 1 and 3 of the Euler-rate map 2.17 hold as printed for right-handed body rates
and row 2 needs its sign flipped; the Coriolis terms of 2.91/3.13 change sign for θ. Drake keeps
its RollPitchYaw inside; :func:`thesis_from_drake` (right-handed quantities) and
:func:`thesis_state_of_plant_into` (the plant state itself, compiled) are the conversions.

Signal layouts (port sizes)
---------------------------
``state`` (21): X, Y, Z, φ, θ, ψ | their rates | their accelerations | p, q, r (thesis signs).
``reference`` (12): X, Y, Z, ψ positions | velocities | accelerations.
"""

from __future__ import annotations

import numpy as np

from aerialftc.jit import batch_rows, loop_njit, njit, vectorize

# -- "state" port: thesis coordinates ------------------------------------------------------------
STATE_SIZE = 21
POSE = slice(0, 6)  # X, Y, Z, φ, θ, ψ
POSE_RATE = slice(6, 12)
POSE_ACCEL = slice(12, 18)
BODY_RATE = slice(18, 21)  # p, q, r with the thesis's sign of q
DOF_NAMES = ("X", "Y", "Z", "roll", "pitch", "yaw")

# -- "reference" port ----------------------------------------------------------------------------
REFERENCE_SIZE = 12
REF_POS = slice(0, 4)  # X, Y, Z, ψ
REF_VEL = slice(4, 8)
REF_ACC = slice(8, 12)
REF_NAMES = ("X", "Y", "Z", "yaw")

# sign that turns right-handed (Drake) Euler pitch quantities into the thesis's, and back
PITCH_SIGN = np.array([1.0, -1.0, 1.0])


def thesis_euler(rpy_rh):
    """(φ, θ, ψ) of the thesis from right-handed roll-pitch-yaw, shape (..., 3)."""
    return np.asarray(rpy_rh) * PITCH_SIGN


def rh_euler(euler_thesis):
    """Right-handed roll-pitch-yaw from the thesis's (φ, θ, ψ); the inverse of thesis_euler."""
    return np.asarray(euler_thesis) * PITCH_SIGN


@loop_njit
def rotation_into(phi, theta, psi, R):
    """Write ^E R_B of eq 2.11 (thesis angles) into the (3, 3) array ``R`` (kernel)."""
    cphi, sphi = np.cos(phi), np.sin(phi)
    cth, sth = np.cos(theta), np.sin(theta)
    cpsi, spsi = np.cos(psi), np.sin(psi)
    R[0, 0] = cpsi * cth
    R[0, 1] = -cpsi * sth * sphi - spsi * cphi
    R[0, 2] = -cpsi * sth * cphi + spsi * sphi
    R[1, 0] = spsi * cth
    R[1, 1] = -spsi * sth * sphi + cpsi * cphi
    R[1, 2] = -spsi * sth * cphi - cpsi * sphi
    R[2, 0] = sth
    R[2, 1] = cth * sphi
    R[2, 2] = cth * cphi


@njit
def _rotation_batch(e, out):
    for i in range(e.shape[0]):
        rotation_into(e[i, 0], e[i, 1], e[i, 2], out[i])


def rotation_body_to_world(euler_thesis):
    """^E R_B of eq 2.11 in the thesis's angles, shape (..., 3) → (..., 3, 3)."""
    (e,), lead = batch_rows(euler_thesis, widths=(3,))
    out = np.empty((e.shape[0], 3, 3))
    _rotation_batch(e, out)
    return out.reshape(lead + (3, 3))


@loop_njit
def euler_rates_into(phi, theta, p, q, r, out):
    """Write Θ̇ (thesis angles) from right-handed body rates (p, q, r) into ``out`` (3,):
    eq 2.17 with row 2 sign-corrected (kernel)."""
    cphi, sphi = np.cos(phi), np.sin(phi)
    tth, secth = np.tan(theta), 1.0 / np.cos(theta)
    out[0] = p - sphi * tth * q - cphi * tth * r  # 2.17 row 1
    out[1] = -(cphi * q - sphi * r)  # 2.17 row 2, negated: θ_thesis = -θ_rh
    out[2] = (sphi * q + cphi * r) * secth  # 2.17 row 3


@njit
def _euler_rates_batch(e, w, out):
    for i in range(e.shape[0]):
        euler_rates_into(e[i, 0], e[i, 1], w[i, 0], w[i, 1], w[i, 2], out[i])


def euler_rates(euler_thesis, body_rates_rh):
    """Θ̇ (thesis angles) from right-handed body rates (p, q, r): eq 2.17, row 2 sign-corrected.

    Shapes (..., 3) → (..., 3). Singular at θ = ±π/2 like every ZYX parametrisation.
    """
    (e, w), lead = batch_rows(euler_thesis, body_rates_rh, widths=(3, 3))
    out = np.empty_like(w)
    _euler_rates_batch(e, w, out)
    return out.reshape(lead + (3,))


def thesis_from_drake(p_WB, rpy_rh, v_WB, rpy_dot_rh, a_WB, rpy_ddot_rh, w_B_rh):
    """Assemble the 21-vector ``state`` port from right-handed quantities (batched on axis 0..-1).

    This is the single conversion from Drake's conventions to the thesis's.
    """
    out = np.concatenate(
        [
            np.asarray(p_WB, dtype=float),
            thesis_euler(rpy_rh),
            np.asarray(v_WB, dtype=float),
            thesis_euler(rpy_dot_rh),
            np.asarray(a_WB, dtype=float),
            thesis_euler(rpy_ddot_rh),
            np.asarray(w_B_rh, dtype=float) * PITCH_SIGN,
        ],
        axis=-1,
    )
    return out


@vectorize
def wrap_angle(a):
    """Angle(s) wrapped to (−π, π] (a ufunc; a scalar call inside kernels)."""
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def pose_errors(pose, ref_pos, attitude_ref) -> np.ndarray:
    """Tracking errors x − x_d (..., 6) for X, Y, Z, roll, pitch, yaw (thesis angles, yaw
    wrapped) from the pose (..., 6 or more: X, Y, Z, φ, θ, ψ first), the reference's X, Y, Z, ψ
    (..., 4 or more) and the desired roll and pitch (..., 2); leading axes broadcast (the fast
    engine's tuning passes samples × particles)."""
    lead = np.broadcast_shapes(pose.shape[:-1], ref_pos.shape[:-1], attitude_ref.shape[:-1])
    e = np.empty(lead + (6,))
    e[..., 0:3] = pose[..., 0:3] - ref_pos[..., 0:3]
    e[..., 3:5] = pose[..., 3:5] - attitude_ref
    e[..., 5] = wrap_angle(pose[..., 5] - ref_pos[..., 3])
    return e


@loop_njit
def euler_accelerations_into(phi, theta, p, q, r, pd, qd, rd, out):
    """Write Θ̈ (thesis angles) from right-handed body rates ω and ω̇ into ``out`` (3,): the time
    derivative of 2.17, computed in right-handed ZYX angles and converted once (kernel)."""
    phi_rh, th_rh = phi * PITCH_SIGN[0], theta * PITCH_SIGN[1]
    cphi, sphi = np.cos(phi_rh), np.sin(phi_rh)
    cth, tth = np.cos(th_rh), np.tan(th_rh)
    a = q * sphi + r * cphi
    phid = p + a * tth
    thd = q * cphi - r * sphi
    ad = qd * sphi + rd * cphi + thd * phid
    out[0] = (pd + ad * tth + a * thd / (cth * cth)) * PITCH_SIGN[0]
    out[1] = (qd * cphi - rd * sphi - a * phid) * PITCH_SIGN[1]
    out[2] = (ad / cth + a * thd * np.sin(th_rh) / (cth * cth)) * PITCH_SIGN[2]


@njit
def _euler_accelerations_batch(e, w, wd, out):
    for i in range(e.shape[0]):
        euler_accelerations_into(
            e[i, 0], e[i, 1], w[i, 0], w[i, 1], w[i, 2], wd[i, 0], wd[i, 1], wd[i, 2], out[i]
        )


def euler_accelerations(euler_thesis, body_rates_rh, body_accel_rh):
    """Θ̈ (thesis angles) from right-handed body rates ω and their derivative ω̇ (batched).

    The time derivative of 2.17, computed in right-handed ZYX angles and converted once.
    """
    (e, w, wd), lead = batch_rows(euler_thesis, body_rates_rh, body_accel_rh, widths=(3, 3, 3))
    out = np.empty_like(w)
    _euler_accelerations_batch(e, w, wd, out)
    return out.reshape(lead + (3,))


@loop_njit
def quaternion_rotation_into(q, R):
    """Write ^W R_B of the quaternion ``q`` (w, x, y, z), normalised first, into ``R`` (kernel)."""
    n = 1.0 / np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    w, x, y, z = q[0] * n, q[1] * n, q[2] * n, q[3] * n
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)


@loop_njit
def thesis_state_of_plant_into(x, vdot, nq, out, R):
    """Write the 21-element thesis ``state`` of a MultibodyPlant's floating body into ``out``
    (kernel): ``x`` the plant state (quaternion w, x, y, z, position, then at ``nq`` world
    angular and linear velocity), ``vdot`` its generalized acceleration (world α then a);
    ``R`` (3, 3) scratch, left holding ^W R_B.

    The arithmetic of the fast engine's state (:mod:`aerialftc.engine.step`): ^W R_B from the
    quaternion (:func:`quaternion_rotation_into`), the angles from it
    (:func:`thesis_euler_of_rotation_into`), body rates ω_B = ^W R_Bᵀ ω_W and ω̇_B = ^W R_Bᵀ α_W
    (exact: d/dt(Rᵀ ω_W) = Rᵀ α_W − ω_B × ω_B), Θ̇ and Θ̈ by :func:`euler_rates_into` and
    :func:`euler_accelerations_into` (2.17 and its derivative), world velocity and acceleration
    as they are. The same quantities Drake's RollPitchYaw gives, to rounding (1e-13).
    """
    quaternion_rotation_into(x[0:4], R)
    thesis_euler_of_rotation_into(R, out[3:6])
    w0, w1, w2 = x[nq], x[nq + 1], x[nq + 2]
    a0, a1, a2 = vdot[0], vdot[1], vdot[2]
    wb = (R[0, 0] * w0 + R[1, 0] * w1 + R[2, 0] * w2, R[0, 1] * w0 + R[1, 1] * w1 + R[2, 1] * w2,
          R[0, 2] * w0 + R[1, 2] * w1 + R[2, 2] * w2)  # fmt: skip
    wd = (R[0, 0] * a0 + R[1, 0] * a1 + R[2, 0] * a2, R[0, 1] * a0 + R[1, 1] * a1 + R[2, 1] * a2,
          R[0, 2] * a0 + R[1, 2] * a1 + R[2, 2] * a2)  # fmt: skip
    for i in range(3):
        out[i] = x[4 + i]
        out[6 + i] = x[nq + 3 + i]
        out[12 + i] = vdot[3 + i]
        out[18 + i] = wb[i] * PITCH_SIGN[i]
    euler_rates_into(out[3], out[4], wb[0], wb[1], wb[2], out[9:12])
    euler_accelerations_into(out[3], out[4], wb[0], wb[1], wb[2], wd[0], wd[1], wd[2],
                             out[15:18])  # fmt: skip


@njit
def _quaternion_batch(q, out):
    for i in range(q.shape[0]):
        quaternion_rotation_into(q[i], out[i])


def quaternion_rotation(q):
    """^W R_B of a quaternion (w, x, y, z), normalised first — the MultibodyPlant's floating pose.

    Shape (..., 4) → (..., 3, 3).
    """
    (qs,), lead = batch_rows(q, widths=(4,))
    out = np.empty((qs.shape[0], 3, 3))
    _quaternion_batch(qs, out)
    return out.reshape(lead + (3, 3))


@loop_njit
def thesis_euler_of_rotation_into(R, out):
    """Write the thesis's (φ, θ, ψ) of a rotation matrix ^E R_B into ``out`` (3,) (kernel).

    Right-handed ZYX roll-pitch-yaw as Drake's ``RollPitchYaw(R)`` gives it away from
    θ = ±π/2, then :data:`PITCH_SIGN` (the conversion of :func:`thesis_euler`).
    """
    out[0] = np.arctan2(R[2, 1], R[2, 2]) * PITCH_SIGN[0]
    out[1] = np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0])) * PITCH_SIGN[1]
    out[2] = np.arctan2(R[1, 0], R[0, 0]) * PITCH_SIGN[2]
