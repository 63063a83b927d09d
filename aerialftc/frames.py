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
its RollPitchYaw inside; :func:`thesis_from_drake` is the only conversion.

Signal layouts (port sizes)
---------------------------
``state`` (21): X, Y, Z, φ, θ, ψ | their rates | their accelerations | p, q, r (thesis signs).
``reference`` (12): X, Y, Z, ψ positions | velocities | accelerations.
"""

from __future__ import annotations

import numpy as np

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


def rotation_body_to_world(euler_thesis):
    """^E R_B of eq 2.11 in the thesis's angles, shape (..., 3, 3)."""
    e = np.asarray(euler_thesis, dtype=float)
    cphi, sphi = np.cos(e[..., 0]), np.sin(e[..., 0])
    cth, sth = np.cos(e[..., 1]), np.sin(e[..., 1])
    cpsi, spsi = np.cos(e[..., 2]), np.sin(e[..., 2])
    R = np.empty(e.shape[:-1] + (3, 3))
    R[..., 0, 0] = cpsi * cth
    R[..., 0, 1] = -cpsi * sth * sphi - spsi * cphi
    R[..., 0, 2] = -cpsi * sth * cphi + spsi * sphi
    R[..., 1, 0] = spsi * cth
    R[..., 1, 1] = -spsi * sth * sphi + cpsi * cphi
    R[..., 1, 2] = -spsi * sth * cphi - cpsi * sphi
    R[..., 2, 0] = sth
    R[..., 2, 1] = cth * sphi
    R[..., 2, 2] = cth * cphi
    return R


def euler_rates(euler_thesis, body_rates_rh):
    """Θ̇ (thesis angles) from right-handed body rates (p, q, r): eq 2.17, row 2 sign-corrected.

    Shapes (..., 3) → (..., 3). Singular at θ = ±π/2 like every ZYX parametrisation.
    """
    e = np.asarray(euler_thesis, dtype=float)
    w = np.asarray(body_rates_rh, dtype=float)
    cphi, sphi = np.cos(e[..., 0]), np.sin(e[..., 0])
    tth, secth = np.tan(e[..., 1]), 1.0 / np.cos(e[..., 1])
    p, q, r = w[..., 0], w[..., 1], w[..., 2]
    out = np.empty_like(w)
    out[..., 0] = p - sphi * tth * q - cphi * tth * r  # 2.17 row 1
    out[..., 1] = -(cphi * q - sphi * r)  # 2.17 row 2, negated: θ_thesis = -θ_rh
    out[..., 2] = (sphi * q + cphi * r) * secth  # 2.17 row 3
    return out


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


def wrap_angle(a):
    """Angle(s) wrapped to (−π, π]."""
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=float), 2.0 * np.pi)


def euler_accelerations(euler_thesis, body_rates_rh, body_accel_rh):
    """Θ̈ (thesis angles) from right-handed body rates ω and their derivative ω̇ (batched).

    The time derivative of 2.17, computed in right-handed ZYX angles and converted once.
    """
    e = rh_euler(euler_thesis)
    w = np.asarray(body_rates_rh, dtype=float)
    wd = np.asarray(body_accel_rh, dtype=float)
    cphi, sphi = np.cos(e[..., 0]), np.sin(e[..., 0])
    cth, tth = np.cos(e[..., 1]), np.tan(e[..., 1])
    p, q, r = w[..., 0], w[..., 1], w[..., 2]
    pd, qd, rd = wd[..., 0], wd[..., 1], wd[..., 2]
    a = q * sphi + r * cphi
    phid = p + a * tth
    thd = q * cphi - r * sphi
    ad = qd * sphi + rd * cphi + thd * phid
    out = np.empty_like(w)
    out[..., 0] = pd + ad * tth + a * thd / (cth * cth)
    out[..., 1] = qd * cphi - rd * sphi - a * phid
    out[..., 2] = ad / cth + a * thd * np.sin(e[..., 1]) / (cth * cth)
    return out * PITCH_SIGN


def quaternion_rotation(q):
    """^W R_B of a quaternion (w, x, y, z), normalised first — the MultibodyPlant's floating pose.

    ``q`` of shape (4,) gives (3, 3) through plain floats (the per-step path of the plant
    blocks); (..., 4) gives (..., 3, 3). The formula is written once for both.
    """
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        w, x, y, z = q.tolist()
        n = 1.0 / (w * w + x * x + y * y + z * z) ** 0.5
        w, x, y, z = w * n, x * n, y * n, z * n
    else:
        q = q / np.sqrt(np.einsum("...i,...i->...", q, q))[..., None]
        w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    return R if q.ndim == 1 else np.moveaxis(R, (0, 1), (-2, -1))
