"""CLIK (Ch 3.8, eqs 3.93-3.102): kinematics from the MultibodyPlant, the weighted DLS inverse,
joint-limit weighting, convergence, the singularity, the LeafSystem and the sampling motions."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

from aerialftc.frames import rotation_body_to_world
from aerialftc.systems.arm_motion import (
    EndEffectorPathSource,
    JointScheduleSource,
    arm_joint_motion,
    arm_sampling_motion,
    planar_ik,
)
from aerialftc.systems.clik import (
    ArmKinematics,
    ClikController,
    ClikGains,
    clik_step,
    joint_limit_gradient,
    joint_limit_weights,
    weighted_dls_pinv,
    world_to_arm_base,
)
from aerialftc.systems.plant import add_plant, set_plant_state
from aerialftc.vehicles import CRAZYFLIE_AM, LARGE_AM

DT = 1.0 / 500.0  # s, the control rate
ARM = LARGE_AM.arm
Q_MIN, Q_MAX = np.asarray(ARM.joint_lower), np.asarray(ARM.joint_upper)
REACH = sum(ARM.link_lengths)
rng = np.random.default_rng(38)


@pytest.fixture(scope="module")
def kin():
    return ArmKinematics(LARGE_AM)


def dh_forward(q, lengths):
    """EE position from the product of DH transforms 2.51 with Table 2.1 (a = L, d = 0, α = 0)."""
    T = np.eye(4)
    for qi, a in zip(q, lengths, strict=True):
        c, s = np.cos(qi), np.sin(qi)
        T = T @ np.array([[c, -s, 0, a * c], [s, c, 0, a * s], [0, 0, 1, 0], [0, 0, 0, 1]])
    return T[:3, 3]


def run_clik(kin, target, q0, *, seconds, gains=None, clip=True, path=None):
    """Kinematic arm at 500 Hz: x_actual = FK(q). Returns the q, q̇ and |v| histories."""
    gains = ClikGains() if gains is None else gains
    q, prev = np.asarray(q0, float), None
    qs, qdots, vs = [], [], []
    for i in range(int(round(seconds / DT))):
        x_d, xd_d = (target, np.zeros(2)) if path is None else path(i * DT)
        x = kin.position(q)[:2]
        step = clik_step(
            q, x_d, xd_d, x, kin.jacobian(q)[:2], gains, DT,
            q_min=Q_MIN, q_max=Q_MAX, prev_grad=prev, clip=clip,
        )  # fmt: skip
        vs.append(np.linalg.norm(xd_d + gains.K * (x_d - x)))
        q, prev = step.q, step.grad
        qs.append(q)
        qdots.append(step.qdot)
    return np.array(qs), np.array(qdots), np.array(vs)


# -- kinematics from the plant -------------------------------------------------------------------


@pytest.mark.parametrize("vehicle", [LARGE_AM, CRAZYFLIE_AM], ids=lambda v: v.name)
def test_plant_forward_kinematics_equals_dh(vehicle):
    k = ArmKinematics(vehicle)
    arm = vehicle.arm
    q = rng.uniform(arm.joint_lower, arm.joint_upper, size=(20, arm.n_dof))
    expected = np.array([dh_forward(qi, arm.link_lengths) for qi in q])
    np.testing.assert_allclose(k.position(q), expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("vehicle", [LARGE_AM, CRAZYFLIE_AM], ids=lambda v: v.name)
def test_plant_jacobian_equals_finite_differences(vehicle):
    k = ArmKinematics(vehicle)
    arm, h = vehicle.arm, 1e-6
    for q in rng.uniform(arm.joint_lower, arm.joint_upper, size=(5, arm.n_dof)):
        fd = np.stack(
            [(k.position(q + h * e) - k.position(q - h * e)) / (2 * h) for e in np.eye(arm.n_dof)],
            axis=-1,
        )
        J = k.jacobian(q)
        np.testing.assert_allclose(J, fd, rtol=0, atol=1e-9)  # central difference O(h²·L)
        np.testing.assert_array_equal(J[2], 0.0)  # planar arm: no z_0 motion


# -- weighted DLS inverse and joint-limit weights ------------------------------------------------


@pytest.mark.parametrize("shape", [(2, 2), (2, 3), (4, 2, 2)])
def test_weighted_dls_is_pinv_without_damping_or_weights(shape):
    J = rng.normal(size=shape)
    got = weighted_dls_pinv(J, np.ones(shape[:-2] + shape[-1:]), 0.0)
    np.testing.assert_allclose(got, np.linalg.pinv(J), rtol=0, atol=1e-12)


def test_weighted_dls_closed_forms():
    J = rng.normal(size=(2, 3))
    lam = 0.3
    # W = 1: V diag(σ/(σ²+λ²)) Uᵀ, the damped least-squares solution
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    np.testing.assert_allclose(
        weighted_dls_pinv(J, np.ones(3), lam), Vt.T @ np.diag(s / (s**2 + lam**2)) @ U.T,
        atol=1e-12,
    )  # fmt: skip
    # weighted: W^(-1/2) (J W^(-1/2))*_λ; a full W gives the same as its diagonal
    w = np.array([1.0, 5.0, 40.0])
    Jw = J / np.sqrt(w)
    expected = np.diag(w**-0.5) @ weighted_dls_pinv(Jw, np.ones(3), lam)
    np.testing.assert_allclose(weighted_dls_pinv(J, w, lam), expected, atol=1e-12)
    np.testing.assert_allclose(weighted_dls_pinv(J, np.diag(w), lam), expected, atol=1e-12)


def test_joint_limit_gradient_is_derivative_of_h():
    def H(q):  # eq 3.99
        return 0.25 * np.sum((Q_MAX - Q_MIN) ** 2 / ((Q_MAX - q) * (q - Q_MIN)))

    for q in rng.uniform(Q_MIN + 0.05, Q_MAX - 0.05, size=(5, 2)):
        h = 1e-7
        fd = [(H(q + h * e) - H(q - h * e)) / (2 * h) for e in np.eye(2)]
        np.testing.assert_allclose(
            joint_limit_gradient(q, Q_MIN, Q_MAX), fd, rtol=1e-6, atol=1e-7
        )  # FD round-off ≈ ε·H/h
    mid = joint_limit_gradient((Q_MIN + Q_MAX) / 2, Q_MIN, Q_MAX)
    np.testing.assert_allclose(mid, 0.0, atol=1e-15)


def test_joint_limit_weight_only_while_moving_toward_a_limit():
    q_prev = np.array([1.5, -2.5])
    _, g_prev = joint_limit_weights(q_prev, Q_MIN, Q_MAX, np.zeros(2))
    q = np.array([1.6, -2.4])  # joint 1 toward its upper limit, joint 2 away from its lower
    W, g = joint_limit_weights(q, Q_MIN, Q_MAX, g_prev)
    np.testing.assert_allclose(g, np.abs(joint_limit_gradient(q, Q_MIN, Q_MAX)))
    np.testing.assert_allclose(W, [1.0 + g[0], 1.0])  # eq 3.102


def test_no_change_is_decided_by_the_direction_of_the_unweighted_step():
    """Δ|∂H/∂q| = 0 (standing, clipped onto a limit, first step): as printed (3.102, Δ ≥ 0) a
    joint resting on its limit gets W ≈ 1e20 and never leaves it; with the unweighted rates it
    is weighted only while they push it further into the limit."""
    q = np.array([Q_MAX[0], -1.0])  # joint 1 exactly on its upper limit
    _, g = joint_limit_weights(q, Q_MIN, Q_MAX, np.zeros(2))
    assert g[0] > 1e18  # the 1e-12 rad distance floor
    W_printed, _ = joint_limit_weights(q, Q_MIN, Q_MAX, g)
    assert W_printed[0] == 1.0 + g[0]  # Δ = 0 counted as toward: stuck
    W_off, _ = joint_limit_weights(q, Q_MIN, Q_MAX, g, qdot_free=np.array([-0.5, 0.1]))
    W_in, _ = joint_limit_weights(q, Q_MIN, Q_MAX, g, qdot_free=np.array([0.5, 0.1]))
    assert W_off[0] == 1.0 and W_in[0] == 1.0 + g[0]  # off the limit: free; into it: weighted
    # joint 2 (q2 = -1 is above its mid-range -1.35, ∂H/∂q2 > 0): +rate is toward q_max
    assert W_off[1] == 1.0 + g[1] and W_in[1] == 1.0 + g[1]
    W_still, _ = joint_limit_weights(q, Q_MIN, Q_MAX, g, qdot_free=np.zeros(2))
    np.testing.assert_array_equal(W_still, [1.0, 1.0])  # nothing asked: no penalty


@pytest.mark.parametrize("joint", [0, 1])
@pytest.mark.parametrize("side", ["lower", "upper"])
def test_a_joint_starting_exactly_on_its_limit_moves_off_it(kin, joint, side):
    """From the stowed pose with one joint exactly on a limit, a target well inside the limits
    (the mid-range pose's EE) is reached; before, the joint stayed on the limit and the EE
    3-14 cm off (6.0 cm from joint 1 on its upper limit)."""
    q0 = np.asarray(ARM.stowed, float).copy()
    q0[joint] = (Q_MIN if side == "lower" else Q_MAX)[joint]
    q_goal = (Q_MIN + Q_MAX) / 2  # elbow-negative; its elbow-positive twin is beyond q2 = 0.3
    if joint == 1 and side == "upper":
        # q2 = +0.3 is on the elbow-positive branch: a local (Jacobian) method cannot cross
        # the straight arm q2 = 0 to the other branch (see the module docstring), so the
        # target is one of this branch
        q_goal = np.array([1.0, 0.15])
    target = kin.position(q_goal)[:2]
    qs, _, _ = run_clik(kin, target, q0, seconds=2.0)
    assert np.linalg.norm(kin.position(qs[-1])[:2] - target) < 1e-6
    np.testing.assert_allclose(qs[-1], q_goal, atol=1e-3)  # slow near q2 = 0 (J nearly singular)
    assert np.all(qs >= Q_MIN) and np.all(qs <= Q_MAX)
    assert not np.isclose(qs[-1, joint], q0[joint])  # it left the limit


# -- the closed loop -----------------------------------------------------------------------------


@pytest.mark.parametrize("i", range(4))
def test_clik_reaches_reachable_targets(kin, i):
    q_goal = np.random.default_rng(i).uniform(Q_MIN + 0.2, [Q_MAX[0] - 0.2, -0.3])
    target = kin.position(q_goal)[:2]
    qs, _, _ = run_clik(kin, target, ARM.stowed, seconds=3.0)
    assert np.linalg.norm(kin.position(qs[-1])[:2] - target) < 1e-4


def test_target_beyond_a_joint_limit_keeps_the_joints_inside(kin):
    # the elbow-down solution needs q1 = 2.2 > 1.87, the other one q1 = 0.84 with q2 = +1 > 0.3
    target = kin.position(np.array([2.2, -1.0]))[:2]
    sols = planar_ik(ARM, np.r_[target, 0.0])
    assert not np.any(np.all((sols >= Q_MIN) & (sols <= Q_MAX), axis=1))
    qs, _, _ = run_clik(kin, target, ARM.stowed, seconds=3.0, clip=False)
    assert np.all(qs >= Q_MIN) and np.all(qs <= Q_MAX)  # the weighting alone, no clipping
    qs, _, _ = run_clik(kin, target, ARM.stowed, seconds=3.0)
    assert np.all(qs >= Q_MIN) and np.all(qs <= Q_MAX)
    # without W_JL the same loop drives joint 1 through its limit (so the check above can fail)
    qs, _, _ = run_clik(kin, target, ARM.stowed, seconds=3.0, clip=False,
                        gains=ClikGains(joint_limit_weighting=False))  # fmt: skip
    assert qs[:, 0].max() > Q_MAX[0] + 0.3


@pytest.mark.parametrize("distance", [REACH, REACH + 0.02])
def test_straight_arm_singularity_stays_finite_and_bounded(kin, distance):
    g = ClikGains()
    target = np.array([distance, 0.0])  # straight down the arm's x_0: q = (0, 0), J rank 1
    qs, qdots, vs = run_clik(kin, target, [0.4, -1.2], seconds=3.0, gains=g)
    assert np.all(np.isfinite(qs)) and np.all(np.isfinite(qdots))
    assert np.all(qs >= Q_MIN) and np.all(qs <= Q_MAX)
    # DLS bound ‖J*‖ ≤ 1/(2λ) (W ≥ 1 only shrinks it): ‖q̇‖ ≤ ‖v‖/(2λ)
    assert np.all(np.linalg.norm(qdots, axis=1) <= vs / (2 * g.damping) + 1e-9)
    # the arm straightens towards the target: residual = what lies beyond reach (+ 1 mm)
    err = np.linalg.norm(kin.position(qs[-1])[:2] - target)
    assert err < distance - REACH + 1e-3
    assert abs(qs[-1, 1]) < 0.15  # nearly straight (err ≈ L1 L2 q2² / 2(L1+L2))


def test_clik_tracks_a_path_through_full_extension(kin):
    """Line from a bent pose to 2 cm beyond reach and back: finite, bounded, within limits."""
    a, b = np.array([0.1, -0.06]), np.array([REACH + 0.02, 0.0])

    def path(t):
        s = 0.5 - 0.5 * np.cos(np.pi * t)  # 0 → 1 → 0 over 2 s
        return a + s * (b - a), 0.5 * np.pi * np.sin(np.pi * t) * (b - a)

    q0 = planar_ik(ARM, np.r_[a, 0.0])[0]
    qs, qdots, vs = run_clik(kin, None, q0, seconds=2.0, path=path)
    assert np.all(np.isfinite(qdots)) and np.all(qs >= Q_MIN) and np.all(qs <= Q_MAX)
    assert np.all(np.linalg.norm(qdots, axis=1) <= vs / (2 * ClikGains().damping) + 1e-9)
    assert np.linalg.norm(kin.position(qs[-1])[:2] - a) < 2e-3  # back on the path


def test_sampling_motion_tracked_to_1e4_during_the_hold(kin):
    motion = arm_sampling_motion(LARGE_AM, [0.16, 0.0, 0.0], 1.0, 1.0, 1.0)

    def path(t):
        p, v = motion.evaluate(t)
        return p[:2], v[:2]

    qs, _, _ = run_clik(kin, None, ARM.stowed, seconds=4.0, path=path)
    end_of_hold = int(round(2.0 / DT)) - 1
    assert np.linalg.norm(kin.position(qs[end_of_hold])[:2] - [0.16, 0.0]) < 1e-4
    assert np.linalg.norm(kin.position(qs[-1]) - motion.rest) < 1e-4  # back to stowed
    assert np.all(qs >= Q_MIN) and np.all(qs <= Q_MAX)


# -- the LeafSystem ------------------------------------------------------------------------------


def _advance(system, context, steps):
    out = []
    for _ in range(steps):
        context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))
        out.append(system.GetOutputPort("joint_reference").Eval(context).copy())
    return np.array(out)


def test_controller_matches_the_pure_function(kin):
    ctrl = ClikController(LARGE_AM, gains=ClikGains(K=30.0, damping=0.02))
    ctx = ctrl.CreateDefaultContext()
    ref = np.array([0.15, 0.02, 0.0, 0.1, -0.05, 0.0])
    q_meas = np.array([1.4, -2.6])  # the servo lags the reference: the loop closes on this
    ctrl.GetInputPort("ee_reference").FixValue(ctx, ref)
    ctrl.GetInputPort("arm_state").FixValue(ctx, np.r_[q_meas, 0.0, 0.0])
    got = _advance(ctrl, ctx, 4)
    q = np.asarray(ARM.stowed, float)
    prev = np.abs(joint_limit_gradient(q, Q_MIN, Q_MAX))
    for row in got:
        step = clik_step(
            q, ref[:2], ref[3:5], kin.position(q_meas)[:2], kin.jacobian(q_meas)[:2],
            ctrl.gains, DT, q_min=Q_MIN, q_max=Q_MAX, prev_grad=prev,
        )  # fmt: skip
        q, prev = step.q, step.grad
        np.testing.assert_allclose(row, np.r_[step.q, step.qdot], rtol=0, atol=1e-14)
    np.testing.assert_allclose(
        ctrl.GetOutputPort("ee_position").Eval(ctx), kin.position(q_meas), atol=1e-15
    )


def test_world_frame_mode_equals_base_frame_mode():
    # a tilted, turning, moving base; the world-frame target is the base-frame one mapped out
    state = np.zeros(21)
    state[0:3], state[3:6], state[6:9] = [1.0, -2.0, 3.0], [0.1, -0.2, 0.7], [0.3, 0.1, -0.2]
    state[18:21] = [0.4, -0.3, 0.2]
    x0, v0 = np.array([0.15, 0.02, 0.0]), np.array([0.1, -0.05, 0.0])
    R, R_B0 = rotation_body_to_world(state[3:6]), np.asarray(ARM.R_B0)
    w_B = state[18:21] * [1.0, -1.0, 1.0]
    r_B = np.asarray(ARM.base_offset) + R_B0 @ x0
    p_W = state[0:3] + R @ r_B
    v_W = state[6:9] + R @ (R_B0 @ v0 + np.cross(w_B, r_B))
    got_x, got_v = world_to_arm_base(p_W, v_W, state, ARM)
    np.testing.assert_allclose(got_x, x0, atol=1e-14)
    np.testing.assert_allclose(got_v, v0, atol=1e-14)

    base, world = ClikController(LARGE_AM), ClikController(LARGE_AM, frame="world")
    cb, cw = base.CreateDefaultContext(), world.CreateDefaultContext()
    base.GetInputPort("ee_reference").FixValue(cb, np.r_[x0, v0])
    world.GetInputPort("ee_reference").FixValue(cw, np.r_[p_W, v_W])
    world.GetInputPort("state").FixValue(cw, state)
    np.testing.assert_allclose(_advance(world, cw, 3), _advance(base, cb, 3), atol=1e-12)


def test_world_to_arm_base_velocity_is_the_derivative_of_the_position():
    def pose(t):  # base and target both moving
        s = np.zeros(21)
        s[0:3] = [np.sin(t), 0.5 * t, np.cos(2 * t)]
        s[3:6] = [0.2 * np.sin(t), 0.1 * t, 0.3 * t]
        return s, np.array([0.3 * t, np.sin(3 * t), 1.0])

    t, h = 0.4, 1e-6
    s, p = pose(t)
    s[6:9] = [np.cos(t), 0.5, -2 * np.sin(2 * t)]
    # body rates from the Euler rates by finite differences of R: ω_B^ = Rᵀ Ṙ
    Rdot = (
        rotation_body_to_world(pose(t + h)[0][3:6]) - rotation_body_to_world(pose(t - h)[0][3:6])
    ) / (2 * h)
    Wx = rotation_body_to_world(s[3:6]).T @ Rdot
    s[18:21] = np.array([Wx[2, 1], Wx[0, 2], Wx[1, 0]]) * [1.0, -1.0, 1.0]  # thesis sign of q
    v_W = (pose(t + h)[1] - pose(t - h)[1]) / (2 * h)
    _, v0 = world_to_arm_base(p, v_W, s, ARM)
    fd = (
        world_to_arm_base(pose(t + h)[1], v_W, pose(t + h)[0], ARM)[0]
        - world_to_arm_base(pose(t - h)[1], v_W, pose(t - h)[0], ARM)[0]
    ) / (2 * h)
    np.testing.assert_allclose(v0, fd, atol=1e-7)


def test_free_falling_vehicle_arm_follows_the_sampling_path():
    """Full MultibodyPlant, rotors off: the base tumbles freely under the arm's reaction, the
    servo tracks CLIK's joint reference, and the EE reaches the base-frame target."""
    motion = arm_sampling_motion(LARGE_AM, [0.16, 0.0, 0.0], 0.6, 0.6, 0.6)
    b = DiagramBuilder()
    h = add_plant(b, LARGE_AM, time_step=1e-3)
    off = b.AddSystem(ConstantVectorSource(np.zeros(4)))
    b.Connect(off.get_output_port(), h.rotor_forces.GetInputPort("rotor_speed"))
    src = b.AddNamedSystem("ee_path", EndEffectorPathSource([(0.2, motion)]))
    clik = b.AddNamedSystem("clik", ClikController(LARGE_AM))
    b.Connect(src.GetOutputPort("ee_reference"), clik.GetInputPort("ee_reference"))
    b.Connect(h.state_output.GetOutputPort("arm_state"), clik.GetInputPort("arm_state"))
    b.Connect(clik.GetOutputPort("joint_reference"), h.servo.GetInputPort("joint_reference"))
    log = b.AddSystem(VectorLogSink(3))
    b.Connect(clik.GetOutputPort("ee_position"), log.get_input_port())
    sim = Simulator(b.Build())
    ctx = sim.get_mutable_context()
    set_plant_state(h.plant, h.plant.GetMyMutableContextFromRoot(ctx), LARGE_AM, [0, 0, 10])
    sim.AdvanceTo(1.4)  # end of the hold
    ee = log.FindLog(ctx).data()[:, -1]
    # the loop closes on the measured angles, so the servo's lag is integrated out by the hold
    np.testing.assert_allclose(ee, [0.16, 0.0, 0.0], atol=1e-4)
    state = h.state_output.GetOutputPort("state").Eval(h.state_output.GetMyContextFromRoot(ctx))
    assert abs(state[4]) > 1e-3  # the free base pitched under the arm's reaction (≈ 3.2 mrad)


# -- sampling motions and sources ----------------------------------------------------------------


@pytest.mark.parametrize(
    "target, word",
    [
        ([REACH + 0.01, 0.0, 0.0], "> L1 + L2"),
        ([0.03, 0.0, 0.0], "< |L1 - L2|"),
        ([0.15, 0.0, 0.002], "off the arm plane"),
        ([-0.12, -0.05, 0.0], "joint angles beyond the limits"),
    ],
)
def test_out_of_reach_target_rejected_with_one_line(target, word):
    with pytest.raises(ValueError, match="target_base_frame") as err:
        arm_sampling_motion(LARGE_AM, target, 1.0, 1.0, 1.0)
    assert word in str(err.value) and "\n" not in str(err.value)


def test_end_effector_path_source_outputs():
    motion = arm_sampling_motion(LARGE_AM, [0.16, 0.0, 0.0], 1.0, 0.5, 1.0)
    src = EndEffectorPathSource([(5.0, motion), (1.0, motion)])
    ctx = src.CreateDefaultContext()
    port = src.GetOutputPort("ee_reference")
    for t, expected in ((0.0, motion.rest), (4.0, motion.rest), (2.2, [0.16, 0, 0]),
                        (6.2, [0.16, 0, 0]), (9.0, motion.rest)):  # fmt: skip
        ctx.SetTime(t)
        np.testing.assert_allclose(port.Eval(ctx), np.r_[expected, 0, 0, 0], atol=1e-12)
    h = 1e-6
    for t in (1.3, 2.9, 5.5):
        out = [src.reference_at(t + d) for d in (-h, 0.0, h)]
        np.testing.assert_allclose(out[1][3:], (out[2][:3] - out[0][:3]) / (2 * h), atol=1e-7)
    with pytest.raises(ValueError, match="overlap"):
        EndEffectorPathSource([(1.0, motion), (2.0, motion)])


@pytest.mark.parametrize("space", ["task", "joint"])
def test_compiled_motion_step_is_the_batched_one_to_the_bit(space):
    """The sources' per-step path (ArmMotion.evaluate_into, one compiled Horner pass, and
    evaluate through it) gives evaluate_many's numbers (numpy eval_poly, the fast engine's
    tables) exactly, over the whole motion and at each piece's edges; the min-snap rest-to-rest
    halves are symmetric (position half-way at the mid-time, rate zero at the ends)."""
    if space == "task":
        motion = arm_sampling_motion(LARGE_AM, [0.16, 0.0, 0.0], 1.0, 0.5, 1.2)
    else:
        motion = arm_joint_motion(CRAZYFLIE_AM, [0.0], 0.5, 1.0, 0.7)
    k = motion.rest.size
    edges = [0.0, motion.t_extend, motion.t_extend + motion.t_hold, motion.duration]
    taus = np.r_[np.linspace(-0.05, motion.duration + 0.05, 4001), edges,
                 np.nextafter(edges, np.inf), np.nextafter(edges, -np.inf)]  # fmt: skip
    P, V = motion.evaluate_many(taus)
    out = np.empty(2 * k)
    for tau, p, v in zip(taus, P, V, strict=True):
        motion.evaluate_into(float(tau), out)
        assert np.array_equal(out, np.r_[p, v]), tau
        assert all(np.array_equal(a, b) for a, b in zip(motion.evaluate(tau), (p, v), strict=True))
    motion.evaluate_into(motion.t_extend / 2, out)
    np.testing.assert_allclose(out[:k], (motion.rest + motion.target) / 2, atol=1e-12)
    motion.evaluate_into(np.nextafter(motion.t_extend, 0.0), out)
    np.testing.assert_allclose(out[k:], 0.0, atol=1e-9)


def test_joint_schedule_source_for_the_one_dof_arm():
    arm = CRAZYFLIE_AM.arm
    motion = arm_joint_motion(CRAZYFLIE_AM, [0.0], 0.5, 1.0, 0.5)
    src = JointScheduleSource(CRAZYFLIE_AM, [(2.0, motion)])
    assert src.GetOutputPort("joint_reference").size() == 2
    np.testing.assert_allclose(src.reference_at(1.0), [arm.stowed[0], 0.0])
    np.testing.assert_allclose(src.reference_at(3.0), [0.0, 0.0], atol=1e-12)  # hold
    np.testing.assert_allclose(src.reference_at(4.5), [arm.stowed[0], 0.0])
    mid = src.reference_at(2.25)  # half-way through a rest-to-rest min-snap: symmetric
    assert mid[0] == pytest.approx(arm.stowed[0] / 2, abs=1e-12) and mid[1] < 0
    with pytest.raises(ValueError, match="q_target"):
        arm_joint_motion(CRAZYFLIE_AM, [2.0], 0.5, 1.0, 0.5)


@pytest.mark.parametrize(
    "kwargs, field", [({"K": 0.0}, "K"), ({"damping": -1.0}, "damping"), ({"K": np.nan}, "K")]
)
def test_bad_gains_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"ClikGains.{field}"):
        ClikGains(**kwargs)


def test_controller_rejects_unstable_rate_and_armless_vehicle():
    with pytest.raises(ValueError, match="period"):
        ClikController(LARGE_AM, gains=ClikGains(K=2000.0))
    from aerialftc.vehicles import CRAZYFLIE

    with pytest.raises(ValueError, match="no arm"):
        ClikController(CRAZYFLIE)
