"""The MultibodyPlant against the thesis's Newton-Euler model, hover, and momentum conservation."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from aerialftc.frames import wrap_angle
from aerialftc.systems.plant import add_plant, set_plant_state
from aerialftc.systems.reference_model import ReferenceModel
from aerialftc.vehicles import CRAZYFLIE, GRAVITY, LARGE_AM

ROLL = np.array([-1.0, -1.0, 1.0, 1.0])
PITCH = np.array([1.0, -1.0, -1.0, 1.0])
YAW = np.array([-1.0, 1.0, -1.0, 1.0])


def test_hover_speed_closed_form():
    # sqrt(m g / 4k): 19,835 RPM for the Crazyflie (issue text) and the others by the same formula
    assert CRAZYFLIE.hover_omega == pytest.approx(19835, abs=1)
    m = LARGE_AM.m_Q + sum(LARGE_AM.arm.link_masses)
    assert LARGE_AM.hover_omega == pytest.approx(np.sqrt(m * GRAVITY / (4 * LARGE_AM.k)), rel=1e-12)


@pytest.mark.parametrize("time_step", [0.0, 1e-3])
def test_hover_rotor_speed_holds_still(time_step):
    """At sqrt(m g/4k) on every rotor the Crazyflie neither climbs nor sinks nor turns."""
    b = DiagramBuilder()
    h = add_plant(b, CRAZYFLIE, time_step=time_step)
    src = b.AddSystem(ConstantVectorSource(np.full(4, CRAZYFLIE.hover_omega)))
    b.Connect(src.get_output_port(), h.rotor_forces.GetInputPort("rotor_speed"))
    sim = Simulator(b.Build())
    ctx = sim.get_mutable_context()
    set_plant_state(h.plant, h.plant.GetMyMutableContextFromRoot(ctx), CRAZYFLIE, [0, 0, 1])
    sim.AdvanceTo(2.0)
    s = h.state_output.GetOutputPort("state").Eval(h.state_output.GetMyContextFromRoot(ctx))
    np.testing.assert_allclose(s[:12], [0, 0, 1] + [0] * 9, atol=1e-9)


def _speeds(t, hover):
    mod = (
        0.05 * np.sin(2 * np.pi * 2.0 * t) * ROLL
        + 0.04 * np.sin(2 * np.pi * 3.0 * t + 0.5) * PITCH
        + 0.10 * np.sin(2 * np.pi * 0.5 * t) * YAW
        + 0.02 * np.sin(2 * np.pi * 1.0 * t)
    )
    return hover * (1.0 + mod)


def test_multibody_plant_matches_newton_euler_model():
    """Same rotor speeds into both models: 5 s of swinging flight agree to 1e-6 m and 1e-6 rad.

    The reference model is written in the thesis's angles with 2.11/2.31 and the thesis's U3;
    the MultibodyPlant is right-handed Drake, its rotor wrench applied by the RotorForces block
    and read back through StateOutput. Both vector fields are integrated by the same tight
    DOP853 so that the comparison is of the models, not of two integrators. Agreement pins
    the pitch-sign conversion.
    """
    from scipy.integrate import solve_ivp

    from aerialftc.systems.reference_model import (
        newton_euler_derivatives,
        reference_state_output,
    )

    v = CRAZYFLIE
    b = DiagramBuilder()
    h = add_plant(b, v, time_step=0.0)
    diagram = b.Build()
    ctx = diagram.CreateDefaultContext()
    plant, pc = h.plant, h.plant.GetMyMutableContextFromRoot(ctx)
    fc = h.rotor_forces.GetMyMutableContextFromRoot(ctx)
    speed_port = h.rotor_forces.GetInputPort("rotor_speed")
    force_port = plant.get_applied_generalized_force_input_port()

    def mbp_xdot(t, x):
        plant.SetPositionsAndVelocities(pc, x)
        speed_port.FixValue(fc, _speeds(t, v.hover_omega))
        force_port.FixValue(pc, h.rotor_forces.GetOutputPort("generalized_force").Eval(fc))
        vdot = plant.get_generalized_acceleration_output_port().Eval(pc)
        qdot = plant.MapVelocityToQDot(pc, x[7:])
        return np.concatenate([qdot, vdot])

    set_plant_state(plant, pc, v, [0, 0, 1])
    x0 = plant.GetPositionsAndVelocities(pc)
    times = np.linspace(0.25, 5.0, 20)
    tol = dict(method="DOP853", rtol=1e-12, atol=1e-12, t_eval=times)
    mbp = solve_ivp(mbp_xdot, (0, 5), x0, **tol)
    ref = solve_ivp(
        lambda t, x: newton_euler_derivatives(x, _speeds(t, v.hover_omega), v),
        (0, 5),
        ReferenceModel.initial_state([0, 0, 1]),
        **tol,
    )
    so = h.state_output.GetMyMutableContextFromRoot(ctx)
    worst_pos = worst_ang = swing = 0.0
    for i, t in enumerate(times):
        mbp_xdot(t, mbp.y[:, i])
        a = h.state_output.GetOutputPort("state").Eval(so)
        xr = ref.y[:, i]
        r = reference_state_output(xr, newton_euler_derivatives(xr, _speeds(t, v.hover_omega), v))
        worst_pos = max(worst_pos, np.abs(a[:3] - r[:3]).max())
        worst_ang = max(worst_ang, np.abs(wrap_angle(a[3:6] - r[3:6])).max())
        # rates, accelerations and body rates agree too (this checks the output conversion)
        np.testing.assert_allclose(a[6:], r[6:], atol=1e-5 * (1 + np.abs(r[6:]).max()))
        swing = max(swing, np.abs(a[3:5]).max())
    assert swing > 0.2  # the motion is aggressive: roll/pitch swing by more than 0.2 rad
    assert worst_pos < 1e-6
    assert worst_ang < 1e-6


def test_free_flying_arm_conserves_momentum():
    """Rotors off, gravity off, the arm servoing: total linear and angular momentum stay put.

    The plant's own vector field (servo torques through the actuation port) is integrated by a
    tight DOP853; relative drift of both momenta stays below 1e-9 while the arm swings.
    """
    from scipy.integrate import solve_ivp

    v = LARGE_AM
    b = DiagramBuilder()
    h = add_plant(b, v, time_step=0.0)
    h.plant.mutable_gravity_field().set_gravity_vector([0, 0, 0])
    zero = b.AddSystem(ConstantVectorSource(np.zeros(4)))
    b.Connect(zero.get_output_port(), h.rotor_forces.GetInputPort("rotor_speed"))
    target = b.AddSystem(ConstantVectorSource(np.array([0.3, -0.8, 0.0, 0.0])))
    b.Connect(target.get_output_port(), h.servo.GetInputPort("joint_reference"))
    diagram = b.Build()
    ctx = diagram.CreateDefaultContext()
    plant = h.plant
    pc = plant.GetMyMutableContextFromRoot(ctx)
    set_plant_state(plant, pc, v, [0, 0, 1])
    plant.SetVelocities(pc, np.r_[0.1, -0.2, 0.3, 0.05, 0.0, -0.02, 0.0, 0.0])
    nq = plant.num_positions()

    def xdot(t, x):
        plant.SetPositionsAndVelocities(pc, x)
        vdot = plant.get_generalized_acceleration_output_port().Eval(pc)
        return np.concatenate([plant.MapVelocityToQDot(pc, x[nq:]), vdot])

    def momentum(x):
        plant.SetPositionsAndVelocities(pc, x)
        p = plant.CalcCenterOfMassPositionInWorld(pc)
        L = plant.CalcSpatialMomentumInWorldAboutPoint(pc, p)
        P = plant.CalcSpatialMomentumInWorldAboutPoint(pc, np.zeros(3))
        return L.rotational().copy(), P.translational().copy()

    x0 = plant.GetPositionsAndVelocities(pc)
    L0, P0 = momentum(x0)
    sol = solve_ivp(xdot, (0, 1.0), x0, method="DOP853", rtol=1e-13, atol=1e-13)
    x1 = sol.y[:, -1]
    assert abs(x1[nq - 2] - x0[nq - 2]) > 0.5  # the shoulder really swung (stowed 1.57 → 0.3)
    L1, P1 = momentum(x1)
    assert np.linalg.norm(L1 - L0) / np.linalg.norm(L0) < 1e-9
    assert np.linalg.norm(P1 - P0) / np.linalg.norm(P0) < 1e-9


def _plant_with_logs(sampled):
    """The LARGE_AM plant of add_plant with sampled output ports off (1 ms, the acceleration
    from velocity_difference), or a twin with Drake's default sampled ports and the plant's own
    acceleration port, under the same time-varying rotor speeds and servoed arm; the thesis
    state and the plant state logged every 2 ms, as a flight's log."""
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.systems.primitives import Adder, MatrixGain, Sine, VectorLogSink

    from aerialftc.systems.plant import JointServo, RotorForces, StateOutput, build_multibody

    b = DiagramBuilder()
    if sampled:
        plant, sg = AddMultibodyPlant(MultibodyPlantConfig(time_step=1e-3), b)
        layout = build_multibody(plant, LARGE_AM, sg)
        forces = b.AddSystem(RotorForces(LARGE_AM, layout))
        b.Connect(plant.get_state_output_port(), forces.GetInputPort("plant_state"))
        b.Connect(forces.GetOutputPort("generalized_force"),
                  plant.get_applied_generalized_force_input_port())  # fmt: skip
        state_out = b.AddSystem(StateOutput(layout))  # the continuous plant's ports
        b.Connect(plant.get_state_output_port(), state_out.GetInputPort("plant_state"))
        b.Connect(plant.get_generalized_acceleration_output_port(),
                  state_out.GetInputPort("generalized_acceleration"))  # fmt: skip
        servo = b.AddSystem(JointServo(LARGE_AM.arm.servo_kp, LARGE_AM.arm.servo_kd))
        sel = np.zeros((4, layout.nx))
        sel[range(4), list(layout.arm_q) + [layout.nq + i for i in layout.arm_v]] = 1.0
        arm = b.AddSystem(MatrixGain(sel))
        b.Connect(plant.get_state_output_port(), arm.get_input_port())
        b.Connect(arm.get_output_port(), servo.GetInputPort("arm_state"))
        b.Connect(servo.GetOutputPort("joint_torque"), plant.get_actuation_input_port())
    else:
        h = add_plant(b, LARGE_AM, time_step=1e-3, sampled_output_ports=False)
        plant, forces, servo, state_out = h.plant, h.rotor_forces, h.servo, h.state_output
        assert not plant.has_sampled_output_ports()
    hover = LARGE_AM.hover_omega
    speeds = b.AddSystem(Sine(np.full(4, 0.03 * hover), [3.0, 5.0, 7.0, 11.0], [0, 1, 2, 3], 4))
    offset = b.AddSystem(ConstantVectorSource(np.full(4, hover)))
    total = b.AddSystem(Adder(2, 4))
    b.Connect(speeds.get_output_port(0), total.get_input_port(0))
    b.Connect(offset.get_output_port(), total.get_input_port(1))
    b.Connect(total.get_output_port(), forces.GetInputPort("rotor_speed"))
    ref = b.AddSystem(ConstantVectorSource(np.array([0.3, -0.4, 0.0, 0.0])))
    b.Connect(ref.get_output_port(), servo.GetInputPort("joint_reference"))
    logs = []
    for port in (state_out.GetOutputPort("state"), plant.get_state_output_port()):
        sink = b.AddSystem(VectorLogSink(port.size(), 2e-3))
        b.Connect(port, sink.get_input_port())
        logs.append(sink)
    sim = Simulator(b.Build())
    ctx = sim.get_mutable_context()
    set_plant_state(plant, plant.GetMyMutableContextFromRoot(ctx), LARGE_AM, [0, 0, 2])
    sim.AdvanceTo(1.0)
    return [s.FindLog(ctx).data().T for s in logs]


def test_unsampled_plant_reports_the_last_steps_acceleration():
    """add_plant(sampled_output_ports=False) steps without sampled output ports (a discrete
    update, no witness re-query per step); its thesis state, accelerations included
    ((v_n − v_{n−1})/h from velocity_difference), is bit for bit that of a plant with sampled
    ports (the acceleration of its last step), and so is the plant state. Bit for bit
    matters: the SMC's sign functions at an exact hover turn a last-bit difference into
    another flight (Gain(1/h) differs in the last bit)."""
    state_on, x_on = _plant_with_logs(sampled=True)
    state_off, x_off = _plant_with_logs(sampled=False)
    np.testing.assert_array_equal(x_off, x_on)
    assert np.abs(state_on[:, 12:18]).max() > 0.1  # the vehicle does accelerate
    np.testing.assert_array_equal(state_off, state_on)
    np.testing.assert_array_equal(state_off[0, 12:18], 0.0)  # at rest before the first step


@pytest.mark.parametrize("sampled", [True, False])
def test_control_rate_update_reads_the_stepped_plant_only_when_sampled(sampled):
    """Why the flights keep sampled output ports: Drake applies a sampled plant's step (an
    unrestricted update) before the discrete updates of the same instant, so a control-rate
    discrete update at t = 0 (here a C++ ZeroOrderHold of the plant state, as the SMC reads it)
    sees the state already stepped to h, the fast engine's order; without sampling the two
    updates are simultaneous and it sees the state at 0."""
    from pydrake.systems.primitives import ZeroOrderHold

    b = DiagramBuilder()
    h = add_plant(b, CRAZYFLIE, time_step=1e-3, sampled_output_ports=sampled)
    src = b.AddSystem(ConstantVectorSource(np.full(4, 1.1 * CRAZYFLIE.hover_omega)))
    b.Connect(src.get_output_port(), h.rotor_forces.GetInputPort("rotor_speed"))
    hold = b.AddSystem(ZeroOrderHold(2e-3, h.layout.nx))
    b.Connect(h.plant.get_state_output_port(), hold.get_input_port())
    sim = Simulator(b.Build())
    ctx = sim.get_mutable_context()
    plant_ctx = h.plant.GetMyMutableContextFromRoot(ctx)
    set_plant_state(h.plant, plant_ctx, CRAZYFLIE, [0, 0, 1])
    x0 = h.plant.GetPositionsAndVelocities(plant_ctx).copy()
    sim.AdvanceTo(0.5e-3)  # the events at t = 0 only
    x1 = h.plant.GetPositionsAndVelocities(plant_ctx)
    held = hold.get_output_port().Eval(hold.GetMyContextFromRoot(ctx))
    assert x1[-1] > 0.0  # the plant stepped: climbing at 1.1 hover speed (v_z of the base)
    np.testing.assert_array_equal(held, x1 if sampled else x0)
