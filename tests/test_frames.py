"""The single conversion module: quaternions, thesis Euler angles and their rates against Drake."""

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RollPitchYaw, RotationMatrix

from aerialftc.frames import (
    STATE_SIZE,
    euler_rates,
    quaternion_rotation,
    rotation_body_to_world,
    thesis_euler,
    thesis_from_drake,
    thesis_state_of_plant_into,
)


def test_quaternion_rotation_matches_drake_single_and_batched():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(50, 4)) * rng.uniform(0.5, 2.0, size=(50, 1))  # not unit length
    R = quaternion_rotation(q)
    assert R.shape == (50, 3, 3)
    for qi, Ri in zip(q, R, strict=True):
        want = RotationMatrix(Quaternion(qi / np.linalg.norm(qi))).matrix()
        np.testing.assert_allclose(Ri, want, atol=1e-14)
        np.testing.assert_allclose(quaternion_rotation(qi), want, atol=1e-14)


def test_thesis_angles_and_rates_match_drake():
    rng = np.random.default_rng(1)
    for _ in range(20):
        rpy = rng.uniform([-1, -1.2, -3], [1, 1.2, 3])
        w = rng.normal(size=3)
        r = RollPitchYaw(rpy)
        np.testing.assert_allclose(
            rotation_body_to_world(thesis_euler(rpy)), r.ToRotationMatrix().matrix(), atol=1e-14
        )
        np.testing.assert_allclose(
            euler_rates(thesis_euler(rpy), w),
            thesis_euler(r.CalcRpyDtFromAngularVelocityInChild(w)),
            atol=1e-12,
        )


def test_plant_state_kernel_matches_drakes_roll_pitch_yaw():
    """The compiled conversion of the ThesisState block against Drake's own RollPitchYaw
    (angles, their rates and accelerations) and thesis_from_drake, at random states away from
    θ = ±π/2: equal to rounding (1e-12)."""
    rng = np.random.default_rng(5)
    nq = 9  # a floating base and two joints: the velocities start at nq
    for _ in range(200):
        quat = rng.standard_normal(4)
        quat *= rng.uniform(0.9, 1.1) / np.linalg.norm(quat)  # not quite unit: normalised inside
        x = np.concatenate([quat, rng.uniform(-5, 5, 3), rng.uniform(-1, 1, 2),
                            rng.uniform(-3, 3, 6), rng.uniform(-1, 1, 2)])  # fmt: skip
        vdot = np.concatenate([rng.uniform(-20, 20, 6), rng.uniform(-1, 1, 2)])
        R_q = quaternion_rotation(quat)
        rpy = RollPitchYaw(R_q)
        if abs(np.cos(rpy.pitch_angle())) < 0.2:
            continue
        R = rpy.ToRotationMatrix().matrix()
        w_W = x[nq : nq + 3]
        rpy_dot = rpy.CalcRpyDtFromAngularVelocityInParent(w_W)
        rpy_ddot = rpy.CalcRpyDDtFromRpyDtAndAngularAccelInParent(rpy_dot, vdot[:3])
        want = thesis_from_drake(x[4:7], rpy.vector(), x[nq + 3 : nq + 6], rpy_dot, vdot[3:6],
                                 rpy_ddot, R.T @ w_W)  # fmt: skip
        got, scratch = np.empty(STATE_SIZE), np.empty((3, 3))
        thesis_state_of_plant_into(x, vdot, nq, got, scratch)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
        np.testing.assert_allclose(scratch, R, atol=1e-14)
