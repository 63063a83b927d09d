"""The reference model's arm: RNE against MultibodyPlant, the lumped limit, and an arm cycle."""

import dataclasses

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import MultibodyForces
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from aerialftc.frames import (
    PITCH_SIGN,
    rh_euler,
    rotation_body_to_world,
    thesis_euler,
    wrap_angle,
)
from aerialftc.systems.arm_motion import JointScheduleSource, arm_joint_motion
from aerialftc.systems.plant import JointServo, add_plant, build_multibody, set_plant_state
from aerialftc.systems.reference_model import (
    ReferenceModel,
    arm_mass_properties,
    arm_model_derivatives,
    newton_euler_derivatives,
)
from aerialftc.systems.rne import (
    arm_bias,
    arm_mass_matrix,
    arm_wrench_on_body,
    floating_base_terms,
    recursive_newton_euler,
)
from aerialftc.systems.rotors import Mixer, rotor_wrench
from aerialftc.vehicles import CRAZYFLIE, CRAZYFLIE_AM, GRAVITY, LARGE_AM

ARM_VEHICLES = [LARGE_AM, CRAZYFLIE_AM]


def _multibody(vehicle):
    plant = MultibodyPlant(0.0)
    build_multibody(plant, vehicle)
    return plant, plant.CreateDefaultContext()


def _set_mbp(plant, ctx, vehicle, x):
    """MultibodyPlant state from a reference-model state (12 + 2n, thesis angles)."""
    n = vehicle.arm.n_dof
    rpy = RollPitchYaw(rh_euler(x[3:6]))
    R = rpy.ToRotationMatrix().matrix()
    plant.SetFreeBodyPose(ctx, plant.GetBodyByName("quadrotor"), RigidTransform(rpy, x[0:3]))
    for i in range(n):
        plant.GetJointByName(f"joint{i + 1}").set_angle(ctx, x[12 + i])
    plant.SetVelocities(ctx, np.r_[R @ x[9:12], R @ x[6:9], x[12 + n :]])
    return R


def _random_state(rng, vehicle):
    n = vehicle.arm.n_dof
    lo, hi = np.asarray(vehicle.arm.joint_lower), np.asarray(vehicle.arm.joint_upper)
    return np.r_[
        rng.normal(size=3),
        rng.uniform(-0.6, 0.6, 3),
        rng.normal(size=3),
        rng.normal(size=3),
        rng.uniform(lo, hi),
        rng.normal(size=n) * 2.0,
    ]


@pytest.mark.parametrize("vehicle", ARM_VEHICLES, ids=lambda v: v.name)
def test_rne_matches_multibody_inverse_dynamics(vehicle):
    """Random q, q̇, q̈ and arbitrary base motion: RNE's τ and the arm's wrench on the body equal
    the MultibodyPlant's inverse dynamics (gravity included) to 1e-9 relative.

    CalcInverseDynamics returns the floating joint's generalized force that produces the given
    accelerations; minus the quadrotor's own Newton-Euler it is the wrench the body exerts on
    the arm, the negative of the arm's wrench on the body.
    """
    rng = np.random.default_rng(7)
    plant, ctx = _multibody(vehicle)
    n = vehicle.arm.n_dof
    for _ in range(5):
        x = _random_state(rng, vehicle)
        R = _set_mbp(plant, ctx, vehicle, x)
        w, wd, a = x[9:12], rng.normal(size=3), rng.normal(size=3)
        qdd = rng.normal(size=n) * 3.0
        forces = MultibodyForces(plant)
        plant.CalcForceElementsContribution(ctx, forces)  # gravity
        tid = plant.CalcInverseDynamics(ctx, np.r_[R @ wd, R @ a, qdd], forces)
        g_B = R.T @ [0.0, 0.0, -GRAVITY]
        tau, f_on, mu_on = arm_wrench_on_body(
            x[12 : 12 + n], x[12 + n :], qdd, vehicle.arm, w, wd, a - g_B
        )
        I_Q = vehicle.inertia
        f_quad = vehicle.m_Q * (a - g_B)
        t_quad = I_Q @ wd + np.cross(w, I_Q @ w)
        np.testing.assert_allclose(tau, tid[6:], rtol=1e-9, atol=1e-9 * np.abs(tid[6:]).max())
        f_body_on_arm = R.T @ tid[3:6] - f_quad
        t_body_on_arm = R.T @ tid[0:3] - t_quad
        scale_f = np.abs(f_body_on_arm).max()
        scale_t = np.abs(t_body_on_arm).max()
        np.testing.assert_allclose(-f_on, f_body_on_arm, rtol=0, atol=1e-9 * scale_f)
        np.testing.assert_allclose(-mu_on, t_body_on_arm, rtol=0, atol=1e-9 * scale_t)


def test_rne_sign_reading_weight_pulls_body_down():
    """Base at rest, arm hanging still: 2.71 gives ^0f_1 = m_arm g upward (force of the base ON
    link 1), and the arm's force on the body is the weight, −m_arm g along world z."""
    v = LARGE_AM
    R_B0 = np.asarray(v.arm.R_B0)
    up_0 = R_B0.T @ [0.0, 0.0, GRAVITY]
    r = recursive_newton_euler([0.0, 0.0], [0.0, 0.0], [0.0, 0.0], v.arm, base_accel=up_0)
    np.testing.assert_allclose(R_B0 @ r.force, [0.0, 0.0, v.arm.mass * GRAVITY], atol=1e-12)
    # hanging straight down below the body: no moment about the body origin, no joint torque
    _, f_on, mu_on = arm_wrench_on_body(
        [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], v.arm, np.zeros(3), np.zeros(3), [0.0, 0.0, GRAVITY]
    )
    np.testing.assert_allclose(f_on, [0.0, 0.0, -v.arm.mass * GRAVITY], atol=1e-12)
    np.testing.assert_allclose(mu_on, 0.0, atol=1e-15)
    np.testing.assert_allclose(r.tau, 0.0, atol=1e-15)


@pytest.mark.parametrize("vehicle", ARM_VEHICLES, ids=lambda v: v.name)
def test_mass_matrices_match_multibody(vehicle):
    """arm_mass_matrix is the arm block of CalcMassMatrix (1e-12), and floating_base_terms' H
    with the quadrotor's own inertia added is the whole floating-base mass matrix (level body,
    so world and body axes coincide; Drake orders the base as [ω; v])."""
    rng = np.random.default_rng(3)
    plant, ctx = _multibody(vehicle)
    n = vehicle.arm.n_dof
    qs = rng.uniform(vehicle.arm.joint_lower, vehicle.arm.joint_upper, (4, n))
    M_arm = arm_mass_matrix(qs, vehicle.arm)  # batched
    H, _ = floating_base_terms(qs, np.zeros_like(qs), vehicle.arm, np.zeros(3), np.zeros(3))
    perm = np.r_[3, 4, 5, 0, 1, 2, 6 : 6 + n]
    for k, q in enumerate(qs):
        x = np.r_[np.zeros(12), q, np.zeros(n)]
        _set_mbp(plant, ctx, vehicle, x)
        M = plant.CalcMassMatrix(ctx)
        scale = np.abs(M[6:, 6:]).max()
        np.testing.assert_allclose(M_arm[k], M[6:, 6:], rtol=0, atol=1e-12 * scale)
        full = H[k].copy()
        full[0:3, 0:3] += vehicle.m_Q * np.eye(3)
        full[3:6, 3:6] += vehicle.inertia
        np.testing.assert_allclose(
            full, M[np.ix_(perm, perm)], rtol=0, atol=1e-12 * np.abs(M).max()
        )


def _three_link_arm():
    """LARGE_AM's arm with a third link and a base turned about a generic axis."""
    a = LARGE_AM.arm
    R = RollPitchYaw(0.3, -0.7, 1.1).ToRotationMatrix().matrix()
    return dataclasses.replace(
        a,
        link_lengths=a.link_lengths + (0.1,),
        link_masses=a.link_masses + (0.05,),
        link_radii=a.link_radii + (0.01,),
        base_offset=(0.02, -0.01, -0.04),
        R_B0=tuple(map(tuple, R)),
        joint_lower=a.joint_lower + (-1.0,),
        joint_upper=a.joint_upper + (1.0,),
        stowed=a.stowed + (0.0,),
        servo_kp=a.servo_kp + (1.0,),
        servo_kd=a.servo_kd + (0.1,),
    )


@pytest.mark.parametrize(
    "arm", [LARGE_AM.arm, CRAZYFLIE_AM.arm, _three_link_arm()], ids=["LARGE_AM", "CF_AM", "3link"]
)
def test_composite_mass_matrix_equals_the_rne_columns(arm):
    """H of floating_base_terms (composite rigid bodies) is, column by column, the wrench and
    torques of RNE (2.59-2.79) with a unit acceleration, zero velocity and no gravity — the
    construction it replaced (6 + n RNE calls): 1e-14 of the largest entry."""
    n = arm.n_dof
    rng = np.random.default_rng(8)
    q = rng.uniform(-2.0, 2.0, (20, n))
    H, _ = floating_base_terms(q, rng.normal(size=(20, n)), arm, rng.normal(size=(20, 3)),
                               rng.normal(size=(20, 3)))  # fmt: skip
    k = 6 + n
    for j in range(k):
        e = np.zeros((20, k))
        e[:, j] = 1.0
        tau, f, mu = arm_wrench_on_body(q, np.zeros_like(q), e[:, 6:], arm, np.zeros((20, 3)),
                                        e[:, 3:6], e[:, 0:3])  # fmt: skip
        column = np.c_[-f, -mu, tau]
        np.testing.assert_allclose(H[:, :, j], column, rtol=0, atol=1e-14 * np.abs(H).max())
    np.testing.assert_array_equal(H, np.swapaxes(H, 1, 2))


@pytest.mark.parametrize("vehicle", ARM_VEHICLES, ids=lambda v: v.name)
def test_exact_coupling_matches_multibody_forward_dynamics(vehicle):
    """coupling="exact": V̇, ω̇ and q̈ equal the MultibodyPlant's accelerations under the same
    rotor speeds, joint torques and disturbance, to 1e-9 relative."""
    rng = np.random.default_rng(11)
    plant, ctx = _multibody(vehicle)
    n = vehicle.arm.n_dof
    plant.get_actuation_input_port().FixValue(ctx, np.zeros(n))
    for _ in range(5):
        x = _random_state(rng, vehicle)
        omega = vehicle.hover_omega * rng.uniform(0.8, 1.2, 4)
        tau = rng.normal(size=n) * np.asarray(vehicle.arm.servo_kp) * 0.1
        dist = rng.normal(size=6) * 0.01
        xdot = arm_model_derivatives(x, omega, tau, vehicle, disturbance=dist, coupling="exact")
        R = _set_mbp(plant, ctx, vehicle, x)
        f_B, t_B = rotor_wrench(omega, x[9:12], vehicle)
        gen = np.r_[R @ (t_B + dist[3:]), R @ (f_B + dist[:3]), tau]
        plant.get_applied_generalized_force_input_port().FixValue(ctx, gen)
        vdot = plant.get_generalized_acceleration_output_port().Eval(ctx)
        w, V = x[9:12], x[6:9]
        expected = np.r_[R.T @ vdot[3:6] - np.cross(w, V), R.T @ vdot[0:3], vdot[6:]]
        got = xdot[6:12].tolist() + xdot[12 + n :].tolist()
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9 * np.abs(expected).max())


def _lumped_comparison(vehicle, x):
    """(new thesis-model ẋ, old lumped ẋ, gravity moment μ_g) with the arm still at x's angles
    and the joint torques holding it (q̈ = 0)."""
    n = vehicle.arm.n_dof
    omega = vehicle.hover_omega * np.array([1.02, 0.97, 1.01, 0.99])
    R = rotation_body_to_world(x[3:6])
    g_B = R.T @ [0.0, 0.0, -GRAVITY]
    q = x[12 : 12 + n]
    hold = arm_bias(q, np.zeros(n), vehicle.arm, x[9:12], g_B)
    new = arm_model_derivatives(x, omega, hold, vehicle)
    old = newton_euler_derivatives(x[:12], omega, vehicle)
    m, C_M, _ = arm_mass_properties(q, vehicle)
    # the arm's weight moment about the body origin: m_arm C_arm × g_B
    C_arm = (m * C_M) / vehicle.arm.mass  # the quadrotor's centre of mass is the origin
    mu_g = vehicle.arm.mass * np.cross(C_arm, g_B)
    return new, old, mu_g


@pytest.mark.parametrize("vehicle", ARM_VEHICLES, ids=lambda v: v.name)
def test_stowed_still_arm_reduces_to_lumped_model(vehicle):
    """Stowed, q̇ = 0, holding torque: the thesis reading is the old lumped model plus exactly the
    arm's gravity moment about the body origin (which the lumped model drops), to 1e-12; the
    joints stay put. Random attitude, velocity and body rates (the arm's rigid ω×Iω cancels)."""
    rng = np.random.default_rng(5)
    n = vehicle.arm.n_dof
    for _ in range(5):
        x = np.r_[rng.normal(size=3), rng.uniform(-0.5, 0.5, 3), rng.normal(size=6)]
        x = np.r_[x, vehicle.arm.stowed, np.zeros(n)]
        new, old, mu_g = _lumped_comparison(vehicle, x)
        I_S = arm_mass_properties(np.asarray(vehicle.arm.stowed), vehicle)[2]
        expected = old.copy()
        expected[9:12] += np.linalg.solve(I_S, mu_g)
        scale = np.abs(old).max()
        np.testing.assert_allclose(new[:12], expected, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(new[12:], 0.0, atol=1e-12)
        assert np.abs(mu_g).max() > 1e-4 * scale * I_S.max()  # the correction is real


def test_hanging_arm_level_body_equals_lumped_model():
    """Arm hanging straight down under a level body: no gravity moment, and the new model is the
    old lumped one to 1e-12 (any velocity and body rate)."""
    v = LARGE_AM.replace(arm=dataclasses.replace(LARGE_AM.arm, stowed=(0.0, 0.0)))
    rng = np.random.default_rng(9)
    for _ in range(3):
        x = np.r_[rng.normal(size=3), 0.0, 0.0, rng.uniform(-3, 3), rng.normal(size=6)]
        x = np.r_[x, 0.0, 0.0, 0.0, 0.0]
        new, old, mu_g = _lumped_comparison(v, x)
        np.testing.assert_allclose(mu_g, 0.0, atol=1e-15)
        np.testing.assert_allclose(new, np.r_[old, 0, 0, 0, 0], rtol=0, atol=1e-12 * abs(old).max())


def test_reference_model_without_arm_is_the_multibody_plant():
    """The 12-state reference model of a quadrotor without arm (2.81-2.85), its LeafSystem's
    time derivatives, against computations it does not share: Drake's MultibodyPlant under
    the same rotor wrench (2.32-2.44) and disturbance for V̇ and ω̇, and Drake's RollPitchYaw
    kinematics for the pose rates (world velocity R·V; Θ̇ from the world angular velocity, the
    pitch sign of the thesis); to 1e-9 relative, random states and rotor speeds."""
    v = CRAZYFLIE
    model = ReferenceModel(v)
    ctx = model.CreateDefaultContext()
    assert ctx.num_continuous_states() == 12
    assert not model.HasInputPort("joint_torque")
    plant, pctx = _multibody(v)
    body = plant.GetBodyByName("quadrotor")
    rng = np.random.default_rng(21)
    for _ in range(5):
        x = np.r_[rng.normal(size=3), rng.uniform(-0.6, 0.6, 3), rng.normal(size=6)]
        omega = v.hover_omega * rng.uniform(0.8, 1.2, 4)
        d = rng.normal(size=6) * np.r_[0.01, 0.01, 0.01, 1e-4, 1e-4, 1e-4]
        ctx.SetContinuousState(x)
        model.GetInputPort("rotor_speed").FixValue(ctx, omega)
        model.GetInputPort("disturbance").FixValue(ctx, d)
        got = model.EvalTimeDerivatives(ctx).CopyToVector()

        rpy = RollPitchYaw(rh_euler(x[3:6]))
        R = rpy.ToRotationMatrix().matrix()
        V, w = x[6:9], x[9:12]
        plant.SetFreeBodyPose(pctx, body, RigidTransform(rpy, x[0:3]))
        plant.SetVelocities(pctx, np.r_[R @ w, R @ V])
        f_B, t_B = rotor_wrench(omega, w, v)
        plant.get_applied_generalized_force_input_port().FixValue(
            pctx, np.r_[R @ (t_B + d[3:]), R @ (f_B + d[:3])]
        )
        vdot = plant.get_generalized_acceleration_output_port().Eval(pctx)
        rates = rpy.CalcRpyDtFromAngularVelocityInParent(R @ w) * PITCH_SIGN
        expected = np.r_[R @ V, rates, R.T @ vdot[3:6] - np.cross(w, V), R.T @ vdot[0:3]]
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9 * np.abs(expected).max())


def test_reference_model_ports_mirror_the_multibody_plant():
    """Same input ports as the plant built by add_plant: rotor_speed (4), disturbance (6) and the
    joint torques (n) that the plant's actuation takes; the default state is the stowed arm."""
    v = LARGE_AM
    b = DiagramBuilder()
    h = add_plant(b, v, time_step=0.0)
    model = ReferenceModel(v)
    assert model.GetInputPort("rotor_speed").size() == 4
    assert model.GetInputPort("disturbance").size() == 6
    assert model.GetInputPort("joint_torque").size() == h.plant.get_actuation_input_port().size()
    assert model.GetOutputPort("state").size() == 21
    ctx = model.CreateDefaultContext()
    x = ctx.get_continuous_state_vector().CopyToVector()
    np.testing.assert_array_equal(x[12:], np.r_[v.arm.stowed, 0.0, 0.0])
    np.testing.assert_array_equal(model.GetOutputPort("arm_state").Eval(ctx), x[12:])
    with pytest.raises(ValueError, match="coupling"):
        ReferenceModel(v, coupling="lumped")
    with pytest.raises(ValueError, match="joint_torque"):
        arm_model_derivatives(x, np.ones(4), np.zeros(3), v)
    with pytest.raises(ValueError, match="no arm"):
        arm_model_derivatives(np.zeros(12), np.ones(4), np.zeros(0), CRAZYFLIE)


class HoverPd(LeafSystem):
    """Test-only continuous PD hover law in thesis coordinates: MultibodyPlant ``plant_state`` →
    ``control`` (U1..U4). Not a thesis controller; it keeps the MultibodyPlant near its hover
    point so that the two models are compared at hover. (It reads the raw plant state: the
    21-element ``state`` port carries accelerations and would close an algebraic loop.)"""

    def __init__(self, vehicle, position, layout):
        super().__init__()
        self._v = vehicle
        self._nq = layout.nq
        self._p = np.asarray(position, dtype=float)
        self._state = self.DeclareVectorInputPort("plant_state", layout.nx)
        self.DeclareVectorOutputPort("control", 4, self._calc)

    def _calc(self, context, output):
        x = self._state.Eval(context)
        v = self._v
        quat = x[0:4] / np.linalg.norm(x[0:4])
        rpy = RollPitchYaw(Quaternion(quat))
        w_W, v_W = x[self._nq : self._nq + 3], x[self._nq + 3 : self._nq + 6]
        rpy_dot = rpy.CalcRpyDtFromAngularVelocityInParent(w_W)
        euler, euler_dot = thesis_euler(rpy.vector()), thesis_euler(rpy_dot)
        e, de = self._p - x[4:7], -v_W
        acc = 4.0 * e + 3.2 * de  # ω_n = 2 rad/s
        phi_d, theta_d = -acc[1] / GRAVITY, -acc[0] / GRAVITY  # 2.36 at ψ = 0, thesis signs
        att_d = np.array([phi_d, theta_d, 0.0])
        att_acc = 100.0 * wrap_angle(att_d - euler) - 16.0 * euler_dot  # ω_n = 10 rad/s
        U1 = v.mass * (GRAVITY + acc[2]) / (np.cos(euler[0]) * np.cos(euler[1]))
        output.SetFromVector(np.r_[U1, np.diag(v.inertia) * att_acc])


def arm_cycle_drift(duration=2.5, rtol=1e-8):
    """LARGE_AM at hover through one arm cycle (stowed → (0.2, −0.8) → stowed over 0.2-2.2 s).

    One diagram: the MultibodyPlant with its servo and a PD hover law on its state; the rotor
    speeds from that law also drive two reference models (thesis and exact coupling) whose own
    JointServos track the same joint schedule. The diagram's continuous vector field is
    integrated by DOP853 so that the comparison is of the models. Returns times, and for each
    model the worst |Δ position| (m), |Δ attitude| (rad) and |Δ joint angle| (rad) up to each
    time, plus the MultibodyPlant's own excursion.
    """
    from scipy.integrate import solve_ivp

    v = LARGE_AM
    start = np.array([0.0, 0.0, 1.0])
    b = DiagramBuilder()
    h = add_plant(b, v, time_step=0.0)
    motion = arm_joint_motion(v, [0.2, -0.8], 0.8, 0.4, 0.8)
    sched = b.AddNamedSystem("arm_schedule", JointScheduleSource(v, [(0.2, motion)]))
    ctrl = b.AddNamedSystem("hover", HoverPd(v, start, h.layout))
    mixer = b.AddNamedSystem("mixer", Mixer(v))
    b.Connect(h.plant.get_state_output_port(), ctrl.GetInputPort("plant_state"))
    b.Connect(ctrl.GetOutputPort("control"), mixer.GetInputPort("control"))
    speed = mixer.GetOutputPort("rotor_speed_command")
    b.Connect(speed, h.rotor_forces.GetInputPort("rotor_speed"))
    b.Connect(sched.GetOutputPort("joint_reference"), h.servo.GetInputPort("joint_reference"))
    models = {}
    for coupling in ("thesis", "exact"):
        model = b.AddNamedSystem(f"model_{coupling}", ReferenceModel(v, coupling=coupling))
        servo = b.AddNamedSystem(f"servo_{coupling}", JointServo(v.arm.servo_kp, v.arm.servo_kd))
        b.Connect(speed, model.GetInputPort("rotor_speed"))
        b.Connect(model.GetOutputPort("arm_state"), servo.GetInputPort("arm_state"))
        b.Connect(sched.GetOutputPort("joint_reference"), servo.GetInputPort("joint_reference"))
        b.Connect(servo.GetOutputPort("joint_torque"), model.GetInputPort("joint_torque"))
        models[coupling] = model
    diagram = b.Build()
    ctx = diagram.CreateDefaultContext()
    set_plant_state(h.plant, h.plant.GetMyMutableContextFromRoot(ctx), v, start)
    for model in models.values():
        model.GetMyMutableContextFromRoot(ctx).SetContinuousState(
            ReferenceModel.initial_state(start, arm_q=v.arm.stowed)
        )
    x0 = ctx.get_continuous_state_vector().CopyToVector()

    def f(t, x):
        ctx.SetTime(t)
        ctx.SetContinuousState(x)
        return diagram.EvalTimeDerivatives(ctx).CopyToVector()

    times = np.linspace(0.0, duration, int(round(duration / 0.1)) + 1)
    sol = solve_ivp(f, (0.0, duration), x0, method="DOP853", rtol=rtol, atol=rtol, t_eval=times)
    assert sol.success
    print(f"\narm cycle: {sol.nfev} vector-field evaluations")
    out = {c: np.zeros((times.size, 3)) for c in models}
    excursion = np.zeros((times.size, 3))
    for k, t in enumerate(times):
        ctx.SetTime(t)
        ctx.SetContinuousState(sol.y[:, k])
        so = h.state_output.GetMyContextFromRoot(ctx)
        s_mbp = h.state_output.GetOutputPort("state").Eval(so)
        arm_mbp = h.state_output.GetOutputPort("arm_state").Eval(so)
        excursion[k] = [
            np.abs(s_mbp[0:3] - start).max(),
            np.abs(s_mbp[3:6]).max(),
            np.abs(arm_mbp[:2] - v.arm.stowed).max(),
        ]
        for c, model in models.items():
            mc = model.GetMyContextFromRoot(ctx)
            s = model.GetOutputPort("state").Eval(mc)
            arm = model.GetOutputPort("arm_state").Eval(mc)
            out[c][k] = [
                np.abs(s[0:3] - s_mbp[0:3]).max(),
                np.abs(wrap_angle(s[3:6] - s_mbp[3:6])).max(),
                np.abs(arm[:2] - arm_mbp[:2]).max(),
            ]
    for c in out:
        out[c] = np.maximum.accumulate(out[c], axis=0)
    return times, out, excursion


def _check_arm_cycle(duration, rtol, bound):
    times, drift, excursion = arm_cycle_drift(duration, rtol)
    exact, thesis = drift["exact"][-1], drift["thesis"][-1]
    print("t    thesis |dpos| |dang| |dq|    exact |dpos| |dang| |dq|    MBP excursion")
    for k in range(0, times.size, 2):
        print(f"{times[k]:.1f}", drift["thesis"][k], drift["exact"][k], excursion[k])
    assert excursion[:, 2].max() > 1.0  # the shoulder really swung (stowed 1.57 → 0.2)
    assert excursion[:, 0].max() < 0.05  # and the MultibodyPlant stayed at hover
    assert np.all(exact < 1e-6)  # same mechanics: only the integrator separates them
    assert np.all(thesis < bound)
    assert thesis[1] > 1e3 * exact[1]  # the disagreement is the approximation


def test_arm_cycle_against_multibody_plant():
    """Arm extension at hover (0-1.2 s), same rotor speeds and servo: the exact coupling stays on
    the MultibodyPlant (< 1e-6 m, rad); the thesis's decoupled reading drifts by a measured
    amount (measured 0.012 m, 0.012 rad, 0.001 rad; bounds about twice that)."""
    _check_arm_cycle(1.2, 1e-6, np.array([0.025, 0.025, 0.003]))


@pytest.mark.slow
def test_full_arm_cycle_against_multibody_plant():
    """The whole cycle, extend-hold-retract (0-2.5 s) at a tighter tolerance: measured thesis
    drift 0.084 m, 0.054 rad, 0.001 rad (bounds about twice that); exact below 1e-10."""
    _check_arm_cycle(2.5, 1e-8, np.array([0.17, 0.11, 0.003]))
