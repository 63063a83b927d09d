"""A user controller kept outside the package: a cascaded PD on the thesis's model.

Fly it with the folder of this file on ``PYTHONPATH``::

    PYTHONPATH=docs/tutorials aerialftc fly am-hover-fault --controller mymod:make

``make(vehicle, period, gains)`` is the factory :mod:`aerialftc.controllers.user` documents: it
returns a LeafSystem with inputs ``state`` (21) and ``reference`` (12) and outputs ``control``
(4: U1 [N], U2..U4 [N·m]) and ``attitude_reference`` (2: φ_d, θ_d, logged so that the roll and
pitch errors of the indices are taken against what it tracks).

The law: each DoF's commanded acceleration is ẍ_d + k_p e + k_d ė (e = x_d − x); the model
terms f(x), b(x)⁻¹ of eq 3.11–3.13 (:func:`aerialftc.systems.smc.model_terms`, which carry the
thesis's pitch sign) turn it into (U_x, U_y, U1, U2, U3, U4), and eq 3.6–3.7
(:func:`aerialftc.systems.smc.virtual_to_attitude`) turn U_x, U_y into the desired roll and pitch.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from aerialftc.controllers.user import tunable
from aerialftc.frames import POSE, POSE_RATE, REF_ACC, REF_POS, REF_VEL, wrap_angle
from aerialftc.systems.smc import VehicleTerms, model_terms, virtual_to_attitude


class CascadedPD(LeafSystem):
    """PD on X, Y, Z, ψ, then on the roll and pitch that X and Y ask for (500 Hz, held)."""

    def __init__(self, vehicle, period, gains):
        super().__init__()
        self._terms = VehicleTerms.from_vehicle(vehicle)
        self._mass = vehicle.mass  # the whole vehicle (quadrotor + arm), not m_Q
        # per DoF X, Y, Z, roll, pitch, yaw: position loops slower than the attitude loop
        self._kp = np.array([gains["kp_xy"]] * 2 + [gains["kp_z"]] + [gains["kp_att"]] * 3)
        self._kd = np.array([gains["kd_xy"]] * 2 + [gains["kd_z"]] + [gains["kd_att"]] * 3)
        self._state = self.DeclareVectorInputPort("state", 21)
        self._reference = self.DeclareVectorInputPort("reference", 12)
        hover = [vehicle.mass * self._terms.gravity, 0.0, 0.0, 0.0]
        self._held = self.DeclareDiscreteState(np.array(hover + [0.0, 0.0]))  # U | φ_d, θ_d
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("control", 4, self._output(slice(0, 4)),
                                     prerequisites_of_calc={self.xd_ticket()})  # fmt: skip
        self.DeclareVectorOutputPort("attitude_reference", 2, self._output(slice(4, 6)),
                                     prerequisites_of_calc={self.xd_ticket()})  # fmt: skip

    def _output(self, sl):
        def calc(context, out: BasicVector):
            out.SetFromVector(context.get_discrete_state(self._held).value()[sl])

        return calc

    def _update(self, context, discrete_state):
        x = self._state.Eval(context)
        r = self._reference.Eval(context)
        pose, rate = x[POSE], x[POSE_RATE]
        f, b_inv = model_terms(self._terms, pose, rate)
        # X, Y, Z, ψ: e = x_d − x, commanded ẍ = ẍ_d + k_p e + k_d ė
        e = np.zeros(6)
        e[0:3] = r[REF_POS][0:3] - pose[0:3]
        e[5] = wrap_angle(r[REF_POS][3] - pose[5])
        de = np.zeros(6)
        de[[0, 1, 2, 5]] = r[REF_VEL] - rate[[0, 1, 2, 5]]
        acc = np.zeros(6)
        acc[[0, 1, 2, 5]] = r[REF_ACC]
        u = b_inv * (acc + self._kp * e + self._kd * de - f)  # U_x, U_y, U1, U2, U3, U4
        att_d = virtual_to_attitude(u[0], u[1], u[2], r[REF_POS][3], self._mass)
        # roll and pitch track φ_d, θ_d (their rates taken as 0)
        e_att = att_d - pose[3:5]
        u[3:5] = b_inv[3:5] * (self._kp[3:5] * e_att - self._kd[3:5] * rate[3:5] - f[3:5])
        discrete_state.set_value(self._held, np.concatenate([u[2:6], att_d]))


@tunable(
    kp_xy=(2.0, 0.2, 10.0),
    kd_xy=(2.5, 0.2, 10.0),
    kp_z=(6.0, 0.5, 30.0),
    kd_z=(4.0, 0.5, 20.0),
    kp_att=(150.0, 10.0, 800.0),
    kd_att=(20.0, 2.0, 80.0),
)
def make(vehicle, period, gains):
    """The factory ``--controller mymod:make`` names."""
    return CascadedPD(vehicle, period, gains)
