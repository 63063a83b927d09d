"""The single conversion module: quaternions, thesis Euler angles and their rates against Drake."""

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RollPitchYaw, RotationMatrix

from aerialftc.frames import (
    euler_rates,
    quaternion_rotation,
    rotation_body_to_world,
    thesis_euler,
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
