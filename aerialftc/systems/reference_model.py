"""The thesis's own equations of motion (2.81-2.85) as a second plant with the plant's ports.

State (12): X, Y, Z (m), φ, θ, ψ (thesis angles, rad), u, v, w (body velocity, m/s), p, q, r
(right-handed body rates, rad/s). The thesis writes 2.85 for its pitch-up-positive U3; here the
body torques come from :func:`aerialftc.systems.rotors.rotor_wrench`, the one implementation of
2.32-2.46, so the moment about +y is −U3 (see :mod:`aerialftc.frames`).

* Translation, 2.82: V̇ = (F_G + [0, 0, U1] − m ω×V + f_1 + F_D)/m with F_G of 2.31.
* Rotation, 2.85: ω̇ = I⁻¹(τ_T + τ_G − ω×Iω + μ_1 + τ_D).
* Kinematics: Γ̇ = ^E R_B V (2.12, R of 2.11); Θ̇ from 2.17 (row 2 sign-corrected, frames.py).

Without an arm this is the exact rigid-body motion, so it must agree with the MultibodyPlant
(tests pin it to 1e-6). With an arm the arm's joints are held at their stowed angles and their
mass and inertia are lumped into m and I_S (2.19-2.27); the exact floating-base coupling of a
moving arm is the MultibodyPlant's job.

Ports: input ``rotor_speed`` (4, effective RPM), optional ``disturbance`` (6: F_D then τ_D in the
body frame); output ``state`` (21, thesis coordinates) and ``arm_state`` (the held joints).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from aerialftc.frames import (
    STATE_SIZE,
    euler_accelerations,
    euler_rates,
    rotation_body_to_world,
)
from aerialftc.systems.rotors import rotor_wrench
from aerialftc.vehicles import GRAVITY, Vehicle

REFERENCE_STATE_SIZE = 12


def lumped_mass_properties(vehicle: Vehicle, arm_q=None):
    """Total mass m, centre of mass C_M (body frame) and inertia I_S about C_M (2.19-2.27)."""
    m = vehicle.m_Q
    if vehicle.arm is None:
        return m, np.zeros(3), vehicle.inertia
    arm = vehicle.arm
    q = np.asarray(arm.stowed if arm_q is None else arm_q, dtype=float)
    R = np.asarray(arm.R_B0, dtype=float)
    p = np.asarray(arm.base_offset, dtype=float)
    masses, coms, inertias = [vehicle.m_Q], [np.zeros(3)], [vehicle.inertia]
    angle = 0.0
    for i, L in enumerate(arm.link_lengths):
        angle += q[i]
        c, s = np.cos(angle), np.sin(angle)
        R_i = R @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # 2.21
        masses.append(arm.link_masses[i])
        coms.append(p + R_i @ np.array([L / 2.0, 0.0, 0.0]))  # 2.20
        inertias.append(R_i @ arm.link_inertia(i) @ R_i.T)  # 2.22
        p = p + R_i @ np.array([L, 0.0, 0.0])
    masses = np.array(masses)
    m = masses.sum()
    C_M = (masses[:, None] * np.array(coms)).sum(axis=0) / m  # 2.19
    I_S = np.zeros((3, 3))
    for mi, ci, Ii in zip(masses, coms, inertias, strict=True):
        d = ci - C_M  # 2.24
        I_S += Ii + mi * (d @ d * np.eye(3) - np.outer(d, d))  # 2.23 / 2.27: m S(C) S(C)^T
    return m, C_M, I_S


def newton_euler_derivatives(x, omega, vehicle: Vehicle, mass_properties=None, disturbance=None):
    """ẋ of the 12-state reference model (2.81-2.85), batched over a leading axis.

    Parameters
    ----------
    x : (..., 12) state, see the module docstring.
    omega : (..., 4) effective rotor speeds (RPM).
    mass_properties : (m, I_S) from :func:`lumped_mass_properties`; default the vehicle's own.
    disturbance : (..., 6) body-frame force F_D and torque τ_D, optional.
    """
    x = np.asarray(x, dtype=float)
    if mass_properties is None:
        mass_properties = lumped_mass_properties(vehicle)[0::2]
    m, I_S = mass_properties
    euler, V, w = x[..., 3:6], x[..., 6:9], x[..., 9:12]
    R = rotation_body_to_world(euler)
    f_B, t_B = rotor_wrench(omega, w, vehicle)
    gravity_B = -m * GRAVITY * R[..., 2, :]  # 2.31: third row of ^E R_B is [sθ, cθ sφ, cθ cφ]
    force = f_B + gravity_B - m * np.cross(w, V)
    torque = t_B - np.cross(w, w @ I_S.T)
    if disturbance is not None:
        d = np.asarray(disturbance, dtype=float)
        force = force + d[..., :3]
        torque = torque + d[..., 3:]
    xdot = np.empty_like(x)
    xdot[..., 0:3] = np.einsum("...ij,...j->...i", R, V)  # 2.12
    xdot[..., 3:6] = euler_rates(euler, w)  # 2.17
    xdot[..., 6:9] = force / m  # 2.82
    xdot[..., 9:12] = torque @ np.linalg.inv(I_S).T  # 2.85
    return xdot


def reference_state_output(x, xdot):
    """The 21-element thesis ``state`` from the reference model's state and derivative."""
    x = np.asarray(x, dtype=float)
    xdot = np.asarray(xdot, dtype=float)
    euler, V, w = x[..., 3:6], x[..., 6:9], x[..., 9:12]
    R = rotation_body_to_world(euler)
    accel_W = np.einsum("...ij,...j->...i", R, xdot[..., 6:9] + np.cross(w, V))
    return np.concatenate(
        [
            x[..., 0:6],
            xdot[..., 0:6],
            accel_W,
            euler_accelerations(euler, w, xdot[..., 9:12]),
            w * np.array([1.0, -1.0, 1.0]),
        ],
        axis=-1,
    )


class ReferenceModel(LeafSystem):
    """Continuous-time Newton-Euler model (2.81-2.85) with the plant's ports."""

    def __init__(self, vehicle: Vehicle):
        super().__init__()
        self._vehicle = vehicle
        m, _, I_S = lumped_mass_properties(vehicle)
        self._mass_properties = (m, I_S)
        n_arm = vehicle.arm.n_dof if vehicle.arm else 0
        self._arm = (
            np.concatenate([np.asarray(vehicle.arm.stowed, float), np.zeros(n_arm)])
            if n_arm
            else np.zeros(0)
        )
        self._speed = self.DeclareVectorInputPort("rotor_speed", 4)
        self._dist = self.DeclareVectorInputPort("disturbance", 6)
        self._x = self.DeclareContinuousState(REFERENCE_STATE_SIZE)
        self.DeclareVectorOutputPort("state", STATE_SIZE, self._calc_state)
        self.DeclareVectorOutputPort(
            "arm_state",
            2 * n_arm,
            lambda c, o: o.SetFromVector(self._arm),
            prerequisites_of_calc={self.nothing_ticket()},
        )
        self.DeclareStateOutputPort("model_state", self._x)

    def _xdot(self, context):
        x = context.get_continuous_state_vector().CopyToVector()
        d = self._dist.Eval(context) if self._dist.HasValue(context) else None
        return x, newton_euler_derivatives(
            x, self._speed.Eval(context), self._vehicle, self._mass_properties, d
        )

    def DoCalcTimeDerivatives(self, context, derivatives):
        derivatives.get_mutable_vector().SetFromVector(self._xdot(context)[1])

    def _calc_state(self, context, output):
        x, xdot = self._xdot(context)
        output.SetFromVector(reference_state_output(x, xdot))

    @staticmethod
    def initial_state(position, yaw=0.0):
        """A state at rest at ``position`` with heading ``yaw``."""
        x = np.zeros(REFERENCE_STATE_SIZE)
        x[0:3] = position
        x[5] = yaw
        return x
