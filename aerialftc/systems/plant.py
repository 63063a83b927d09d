"""The aerial-manipulator plant: a Drake MultibodyPlant, floating quadrotor and revolute arm.

The quadrotor is a free rigid body (mass m_Q, inertia I_Q of 2.26, centre of mass at the body
origin). The arm's links are solid cylinders (2.66-2.67) on revolute joints laid out by DH Table
2.1 from the base frame ^B p_0, ^B R_0 (2.68-2.73). MultibodyPlant gives the exact floating-base
coupling that the thesis approximates with Newton-Euler plus recursive Newton-Euler.

Blocks added by :func:`add_plant`:

* ``plant`` (MultibodyPlant) and ``scene_graph`` (for Meshcat; visual geometry only, no contact).
* ``rotor_forces`` (:class:`RotorForces`): input ``rotor_speed`` (4, effective RPM) and the plant
  state; output ``generalized_force`` — the rotor wrench (2.32-2.46) applied to the floating
  joint — and ``control_actual``, U1..U4 realised by those speeds (2.48).
* ``state_output`` (:class:`StateOutput`): the plant state and accelerations in thesis
  coordinates, port ``state`` (21, see :mod:`aerialftc.frames`) and ``arm_state`` (q, q̇).
* ``servo`` (:class:`JointServo`) when the arm has joints: PD torques on ``joint_reference``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box, Cylinder, SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    RevoluteJoint,
    RotationalInertia,
    SpatialInertia,
    UnitInertia,
)
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    Demultiplexer,
    Gain,
    LinearSystem,
    MatrixGain,
)

from aerialftc.frames import STATE_SIZE, quaternion_rotation_into, thesis_state_of_plant_into
from aerialftc.jit import njit
from aerialftc.systems.rotors import mix_into, mixer_matrix, rotor_wrench_into
from aerialftc.vehicles import Vehicle


@dataclass(frozen=True)
class PlantLayout:
    """Where the floating base and the arm joints sit in the MultibodyPlant's state vector."""

    nq: int
    nv: int
    n_arm: int
    arm_q: tuple[int, ...]  # position indices of the arm joints
    arm_v: tuple[int, ...]  # velocity indices (into v, not into x)

    @property
    def nx(self) -> int:
        return self.nq + self.nv


def build_multibody(plant: MultibodyPlant, vehicle: Vehicle, scene_graph=None) -> PlantLayout:
    """Add the quadrotor and its arm to ``plant`` and finalize it. Returns the state layout."""
    # The Crazyflie tables (2.2, 2.3) give I_zz > I_xx + I_yy, which no rigid body can have (the
    # triangle inequality of principal moments). Drake would refuse it; the thesis's numbers are
    # the identified ones, so they are used as given with the validity check skipped. The
    # equations of motion only need a positive-definite inertia, which these are.
    G = UnitInertia(
        vehicle.I_xx / vehicle.m_Q, vehicle.I_yy / vehicle.m_Q, vehicle.I_zz / vehicle.m_Q
    )
    body = plant.AddRigidBody(
        "quadrotor", SpatialInertia(vehicle.m_Q, np.zeros(3), G, skip_validity_check=True)
    )
    arm = vehicle.arm
    links = []
    if arm is not None:
        parent, X_PF = (
            body,
            RigidTransform(
                RotationMatrix(np.asarray(arm.R_B0, float)), np.asarray(arm.base_offset, float)
            ),
        )
        for i, L in enumerate(arm.link_lengths):
            I = arm.link_inertia(i)
            link = plant.AddRigidBody(
                f"link{i + 1}",
                SpatialInertia.MakeFromCentralInertia(
                    arm.link_masses[i],
                    np.array([L / 2.0, 0.0, 0.0]),
                    RotationalInertia(I[0, 0], I[1, 1], I[2, 2]),
                ),
            )
            frame_P = plant.AddFrame(
                FixedOffsetFrame(f"joint{i + 1}_parent", parent.body_frame(), X_PF)
            )
            joint = plant.AddJoint(
                RevoluteJoint(f"joint{i + 1}", frame_P, link.body_frame(), [0.0, 0.0, 1.0])
            )
            plant.AddJointActuator(f"joint{i + 1}", joint)
            links.append(link)
            parent, X_PF = link, RigidTransform(np.array([L, 0.0, 0.0]))
    if scene_graph is not None:
        _register_visuals(plant, vehicle, body, links)
    plant.Finalize()
    if body.floating_positions_start() != 0 or body.floating_velocities_start_in_v() != 0:
        raise RuntimeError("the quadrotor's floating joint must come first in the plant state")
    arm_q, arm_v = [], []
    for i in range(len(links)):
        joint = plant.GetJointByName(f"joint{i + 1}")
        arm_q.append(joint.position_start())
        arm_v.append(joint.velocity_start())
    return PlantLayout(
        nq=plant.num_positions(),
        nv=plant.num_velocities(),
        n_arm=len(links),
        arm_q=tuple(arm_q),
        arm_v=tuple(arm_v),
    )


def _register_visuals(plant, vehicle, body, links):
    """Visual geometry built in code: a body box, four rotor discs, cylinders for the links."""
    grey, dark, orange = (
        np.array([0.35, 0.35, 0.4, 1.0]),
        np.array([0.1, 0.1, 0.1, 0.6]),
        np.array([0.9, 0.5, 0.1, 1.0]),
    )
    span = 2.0 * max(vehicle.l_f, vehicle.l_s)
    plant.RegisterVisualGeometry(
        body, RigidTransform(), Box(0.5 * span, 0.5 * span, 0.2 * span), "body", grey
    )
    radius = 0.8 * min(vehicle.l_f, vehicle.l_s)
    for i, p in enumerate(vehicle.rotor_positions):
        plant.RegisterVisualGeometry(
            body,
            RigidTransform(p + [0, 0, 0.06 * span]),
            Cylinder(radius, 0.01 * span),
            f"rotor{i + 1}",
            dark,
        )
        # arms of the cross from the body to each rotor
        R = RotationMatrix.MakeZRotation(np.arctan2(p[1], p[0])) @ RotationMatrix.MakeYRotation(
            np.pi / 2
        )
        plant.RegisterVisualGeometry(
            body,
            RigidTransform(R, p / 2),
            Cylinder(0.04 * span, np.linalg.norm(p)),
            f"boom{i + 1}",
            grey,
        )
    if vehicle.arm is not None:
        for i, link in enumerate(links):
            L, r = vehicle.arm.link_lengths[i], vehicle.arm.link_radii[i]
            plant.RegisterVisualGeometry(
                link,
                RigidTransform(RotationMatrix.MakeYRotation(np.pi / 2), [L / 2, 0, 0]),
                Cylinder(r, L),
                f"link{i + 1}",
                orange,
            )


@njit
def floating_rotor_force_into(x, nq, speed, dist, M, I_r, R, wrench, tau, yaw_drag=0.0):
    """The rotor wrench (2.32-2.46) plus a body-frame disturbance ``dist`` (6, or no elements)
    as the generalized force ``tau`` (nv) of a MultibodyPlant's floating joint (kernel): τ_W
    then f_W, zeros on the arm. ``x`` the plant state (quaternion, position, then at ``nq``
    world ω and v), ``speed`` the effective rotor speeds (RPM); ``R`` (3, 3) and ``wrench``
    (9: force, torque, body rate) scratch. ``yaw_drag`` γ > 0 adds the body's yaw damping
    −γ r to the disturbance's yaw torque (:attr:`aerialftc.vehicles.Vehicle.yaw_drag`; 0, the
    thesis's model: nothing is added, bit for bit)."""
    quaternion_rotation_into(x[0:4], R)
    w0, w1, w2 = x[nq], x[nq + 1], x[nq + 2]
    wb = wrench[6:9]
    for i in range(3):
        wb[i] = R[0, i] * w0 + R[1, i] * w1 + R[2, i] * w2  # ω_B = ^W R_Bᵀ ω_W
    f_B, t_B = wrench[0:3], wrench[3:6]
    rotor_wrench_into(M, I_r, speed, wb, f_B, t_B)
    if dist.shape[0] == 6:
        for i in range(3):
            f_B[i] += dist[i]
            t_B[i] += dist[3 + i] if (i < 2 or yaw_drag == 0.0) else dist[5] - yaw_drag * wb[2]
    elif yaw_drag != 0.0:  # as a disturbance of 0 plus the damping (the fast engine's sum)
        t_B[2] += 0.0 - yaw_drag * wb[2]
    for i in range(tau.shape[0]):
        tau[i] = 0.0
    for i in range(3):
        tau[i] = R[i, 0] * t_B[0] + R[i, 1] * t_B[1] + R[i, 2] * t_B[2]
        tau[3 + i] = R[i, 0] * f_B[0] + R[i, 1] * f_B[1] + R[i, 2] * f_B[2]


class RotorForces(LeafSystem):
    """Rotor wrench on the floating base (2.32-2.46) as a generalized force.

    Input ports: ``rotor_speed`` (4, effective RPM), ``plant_state`` (MultibodyPlant state),
    ``disturbance`` (6, optional: body-frame force F_D then torque τ_D of 2.18).
    Output ports: ``generalized_force`` (nv: [τ_W, f_W] on the floating joint, zeros on the arm),
    ``control_actual`` (4, U1..U4 that these speeds realise, eq 2.48).
    """

    def __init__(self, vehicle: Vehicle, layout: PlantLayout, *, yaw_drag: float = 0.0):
        super().__init__()
        self._vehicle = vehicle
        self._yaw_drag = float(yaw_drag)  # N·m·s/rad, the body's yaw damping (0: none)
        self._nv = layout.nv
        self._nq = layout.nq
        # the kernels' constant arguments, once (the per-step path calls the kernels directly)
        self._M = np.ascontiguousarray(mixer_matrix(vehicle))
        self._I_r = float(vehicle.I_r)
        self._R, self._wrench, self._no_dist = np.empty((3, 3)), np.empty(9), np.zeros(0)
        self._speed = self.DeclareVectorInputPort("rotor_speed", 4)
        self._x = self.DeclareVectorInputPort("plant_state", layout.nx)
        self._dist = self.DeclareVectorInputPort("disturbance", 6)
        inputs = {self.input_port_ticket(p.get_index()) for p in (self._speed, self._x, self._dist)}
        self.DeclareVectorOutputPort(
            "generalized_force", layout.nv, self._calc_force, prerequisites_of_calc=inputs
        )
        self.DeclareVectorOutputPort(
            "control_actual",
            4,
            self._calc_control,
            prerequisites_of_calc={self.input_port_ticket(self._speed.get_index())},
        )

    def _calc_force(self, context, output):
        # every plant step: one kernel (floating_rotor_force_into)
        dist = self._dist.Eval(context) if self._dist.HasValue(context) else self._no_dist
        floating_rotor_force_into(
            self._x.Eval(context), self._nq, self._speed.Eval(context), dist, self._M,
            self._I_r, self._R, self._wrench, output.get_mutable_value(), self._yaw_drag,
        )  # fmt: skip

    def _calc_control(self, context, output):
        mix_into(self._M, self._speed.Eval(context), output.get_mutable_value())


class ThesisState(LeafSystem):
    """MultibodyPlant state and acceleration → the thesis ``state`` (21, :mod:`aerialftc.frames`).

    Input ports: ``plant_state``, and ``generalized_acceleration`` (a continuous plant,
    ``time_step`` 0) or ``velocity_change`` (a discrete plant: v_n − v_{n−1} over its last
    step, from :func:`velocity_difference`; the acceleration is that over ``time_step``, the
    division a MultibodyPlant with sampled output ports makes, so the same number bit for bit).
    Output port: ``state``. Drake's :func:`aerialftc.frames.thesis_state_of_plant_into` (one
    compiled kernel, the fast engine's arithmetic) converts them; it agrees with Drake's
    RollPitchYaw to rounding. It is evaluated only where a control-rate block reads it.
    """

    def __init__(self, layout: PlantLayout, time_step: float = 0.0):
        super().__init__()
        self._nq = layout.nq
        self._h = float(time_step)
        self._R = np.empty((3, 3))
        self._x = self.DeclareVectorInputPort("plant_state", layout.nx)
        acc = "velocity_change" if self._h > 0 else "generalized_acceleration"
        self._vdot = self.DeclareVectorInputPort(acc, layout.nv)
        # a function of the two inputs only: Drake's cache serves every consumer of one plant
        # state (the default prerequisites, "all sources", would recompute it on every event)
        self.DeclareVectorOutputPort(
            "state",
            STATE_SIZE,
            self._calc_state,
            prerequisites_of_calc={
                self.input_port_ticket(self._x.get_index()),
                self.input_port_ticket(self._vdot.get_index()),
            },
        )

    def _calc_state(self, context, output):
        vdot = self._vdot.Eval(context)
        if self._h > 0:
            vdot = vdot / self._h  # (v_next − v)/h, as the sampled plant's step computes it
        # one compiled kernel, the fast engine's arithmetic (aerialftc.frames)
        thesis_state_of_plant_into(
            self._x.Eval(context), vdot, self._nq, output.get_mutable_value(), self._R
        )


class StateOutput(Diagram):
    """MultibodyPlant state → thesis coordinates (the only place angles change convention).

    Input ports: ``plant_state``, and ``generalized_acceleration`` (continuous plant) or
    ``velocity_change`` (discrete plant, ``time_step`` > 0; see :class:`ThesisState`).
    Output ports: ``state`` (21: pose, rates, accelerations, body rates; aerialftc.frames) from
    the :class:`ThesisState` block ``thesis_state``, and ``arm_state`` (2·n_arm: joint angles
    then joint rates) from a C++ selection (``MatrixGain``) ``arm_selector`` of the plant state —
    the servo reads it every plant step.
    """

    def __init__(self, layout: PlantLayout, time_step: float = 0.0):
        super().__init__()
        self._layout = layout
        b = DiagramBuilder()
        thesis = b.AddNamedSystem("thesis_state", ThesisState(layout, time_step))
        b.ExportInput(thesis.GetInputPort("plant_state"), "plant_state")
        if layout.n_arm:
            select = np.zeros((2 * layout.n_arm, layout.nx))
            cols = list(layout.arm_q) + [layout.nq + i for i in layout.arm_v]
            select[np.arange(len(cols)), cols] = 1.0
            arm = b.AddNamedSystem("arm_selector", MatrixGain(select))
            b.ConnectInput("plant_state", arm.get_input_port())
        else:  # no joints: an empty arm_state
            arm = b.AddNamedSystem("arm_selector", ConstantVectorSource(np.zeros(0)))
        acc = thesis.get_input_port(1)
        b.ExportInput(acc, acc.get_name())
        b.ExportOutput(thesis.GetOutputPort("state"), "state")
        b.ExportOutput(arm.get_output_port(), "arm_state")
        b.BuildInto(self)


class JointServo(Diagram):
    """PD joint servo: τ = kp (q_ref − q) + kd (q̇_ref − q̇), per joint.

    Input ports: ``joint_reference`` (2n: q_ref then q̇_ref), ``arm_state`` (2n).
    Output port: ``joint_torque`` (n, N·m). It runs every plant step, so it is Drake's C++
    systems, elementwise so that the arithmetic is that of the formula: ``negate`` (−x),
    ``error`` (x_ref − x), ``split``, ``kp`` and ``kd`` (elementwise gains) and ``torque``.
    """

    def __init__(self, kp, kd):
        super().__init__()
        kp = np.asarray(kp, dtype=float)
        kd = np.asarray(kd, dtype=float)
        n = kp.size
        if kd.shape != kp.shape or kp.ndim != 1:
            raise ValueError(f"servo kp and kd must be equal-length vectors, got {kp!r}, {kd!r}")
        self._kp, self._kd = kp, kd
        b = DiagramBuilder()
        negate = b.AddNamedSystem("negate", Gain(-1.0, 2 * n))
        error = b.AddNamedSystem("error", Adder(2, 2 * n))
        split = b.AddNamedSystem("split", Demultiplexer([n, n]))
        gain_p = b.AddNamedSystem("kp", Gain(kp))
        gain_d = b.AddNamedSystem("kd", Gain(kd))
        torque = b.AddNamedSystem("torque", Adder(2, n))
        b.ExportInput(error.get_input_port(0), "joint_reference")
        b.ExportInput(negate.get_input_port(), "arm_state")
        b.Connect(negate.get_output_port(), error.get_input_port(1))
        b.Connect(error.get_output_port(), split.get_input_port())
        b.Connect(split.get_output_port(0), gain_p.get_input_port())
        b.Connect(split.get_output_port(1), gain_d.get_input_port())
        b.Connect(gain_p.get_output_port(), torque.get_input_port(0))
        b.Connect(gain_d.get_output_port(), torque.get_input_port(1))
        b.ExportOutput(torque.get_output_port(), "joint_torque")
        b.BuildInto(self)


def velocity_difference(layout: PlantLayout, time_step: float) -> LinearSystem:
    """The discrete plant's velocity change over its last step, v_n − v_{n−1}, as a C++
    discrete ``LinearSystem`` on the plant state: x ← v (the velocities sampled at each step),
    y = u_v − x (direct feedthrough of the state; one ±1 per row, so the difference is exact).
    :class:`ThesisState` divides it by the step: the acceleration a MultibodyPlant with sampled
    output ports reports (``generalized_acceleration``, (v_next − v)/h of its last step), bit
    for bit (tests/systems/test_plant.py). The plant's own port without sampling is the
    acceleration of the *next* step, from the current inputs; a C++ division by h does not
    exist among Drake's primitives (``Gain(1/h)`` differs in the last bit, and the SMC's sign
    functions at an exact hover turn that into different flights). The state starts at 0: the
    vehicle starts at rest (:func:`set_plant_state`), so the first reading is 0, as sampled.
    """
    nv, nx = layout.nv, layout.nx
    take_v = np.zeros((nv, nx))
    take_v[np.arange(nv), layout.nq + np.arange(nv)] = 1.0
    return LinearSystem(np.zeros((nv, nv)), take_v, -np.eye(nv), take_v, time_step)


@dataclass
class PlantHandles:
    """What a diagram builder needs from :func:`add_plant`."""

    plant: MultibodyPlant
    scene_graph: SceneGraph
    layout: PlantLayout
    rotor_forces: RotorForces
    state_output: StateOutput
    servo: JointServo | None


def add_plant(
    builder: DiagramBuilder,
    vehicle: Vehicle,
    *,
    time_step: float = 1e-3,
    name: str = "plant",
    sampled_output_ports: bool = True,
    yaw_drag: float = 0.0,
) -> PlantHandles:
    """Add the aerial-manipulator MultibodyPlant and its rotor, state and servo blocks.

    Parameters
    ----------
    builder : DiagramBuilder
    vehicle : Vehicle
    time_step : float
        0 for a continuous plant (integrated by the simulator's integrator), otherwise the
        discrete MultibodyPlant period in seconds (default 1 kHz).
    sampled_output_ports : bool
        Drake's ``use_sampled_output_ports`` for a discrete plant. True (the flights' plant):
        the plant steps by an unrestricted update, which Drake applies *before* the discrete
        updates of the same instant, so the control-rate blocks at t_k read the state already
        stepped to t_k + h (the fast engine's order); the simulator then re-asks every leaf
        for its witness functions after every step. False: the plant steps by a discrete
        update, simultaneous with the control-rate updates, which then read the state at t_k
        (a plant step of delay more: other flights) and the witness query runs once per
        ``AdvanceTo``; the accelerations are those of the last step all the same, bit for bit
        (:func:`velocity_difference`). See DESIGN-NOTES, "The Drake diagram's speed".
    yaw_drag : float
        γ (N·m·s/rad) of the body's yaw damping τ_z = −γ r on the rotor wrench (0, the
        thesis's model: none); a scenario's ``[plant] body_drag`` gives the vehicle's.

    Returns
    -------
    PlantHandles
        The exported ports are ``rotor_forces.rotor_speed`` (input), ``servo.joint_reference``
        (input, arm only), ``state_output.state`` / ``arm_state`` and
        ``rotor_forces.control_actual`` (outputs).
    """
    if not time_step >= 0:
        raise ValueError(f"plant time_step must be >= 0, got {time_step!r}")
    sampled = bool(sampled_output_ports) and time_step > 0
    config = MultibodyPlantConfig(time_step=time_step, use_sampled_output_ports=sampled)
    plant, scene_graph = AddMultibodyPlant(config, builder)
    plant.set_name(name)
    layout = build_multibody(plant, vehicle, scene_graph)
    forces = builder.AddNamedSystem("rotor_forces", RotorForces(vehicle, layout,
                                                                 yaw_drag=yaw_drag))
    builder.Connect(plant.get_state_output_port(), forces.GetInputPort("plant_state"))
    builder.Connect(
        forces.GetOutputPort("generalized_force"), plant.get_applied_generalized_force_input_port()
    )
    state_out, servo = add_state_and_servo(builder, vehicle, plant, layout, time_step, sampled)
    return PlantHandles(plant, scene_graph, layout, forces, state_out, servo)


def add_state_and_servo(builder, vehicle: Vehicle, plant, layout: PlantLayout, time_step: float,
                        sampled: bool):  # fmt: skip
    """The thesis-state block ``state_output`` (:class:`StateOutput`) of ``plant`` and, with an
    arm, its ``servo`` (:class:`JointServo`) on the plant's actuation input: the part of
    :func:`add_plant` after the rotor wrench. The accelerations come from the sampled or
    continuous plant's port, else (``sampled`` False, a discrete plant) from the velocities
    (:func:`velocity_difference`). Returns (state_out, servo or None)."""
    state_out = builder.AddNamedSystem(
        "state_output", StateOutput(layout, 0.0 if sampled else time_step)
    )
    builder.Connect(plant.get_state_output_port(), state_out.GetInputPort("plant_state"))
    if time_step > 0 and not sampled:
        change = builder.AddNamedSystem("velocity_change", velocity_difference(layout, time_step))
        builder.Connect(plant.get_state_output_port(), change.get_input_port())
        builder.Connect(change.get_output_port(), state_out.GetInputPort("velocity_change"))
    else:
        builder.Connect(
            plant.get_generalized_acceleration_output_port(),
            state_out.GetInputPort("generalized_acceleration"),
        )
    servo = None
    if layout.n_arm:
        servo = builder.AddNamedSystem(
            "servo", JointServo(vehicle.arm.servo_kp, vehicle.arm.servo_kd)
        )
        builder.Connect(state_out.GetOutputPort("arm_state"), servo.GetInputPort("arm_state"))
        builder.Connect(servo.GetOutputPort("joint_torque"), plant.get_actuation_input_port())
    return state_out, servo


def set_plant_state(plant, plant_context, vehicle: Vehicle, position, yaw=0.0, arm_q=None):
    """Place the vehicle at rest at ``position`` (m) with ``yaw`` (rad) and the arm at ``arm_q``."""
    body = plant.GetBodyByName("quadrotor")
    plant.SetFreeBodyPose(
        plant_context, body, RigidTransform(RollPitchYaw(0.0, 0.0, yaw), np.asarray(position))
    )
    if vehicle.arm is not None:
        q = vehicle.arm.stowed if arm_q is None else arm_q
        for i, qi in enumerate(q):
            plant.GetJointByName(f"joint{i + 1}").set_angle(plant_context, float(qi))
