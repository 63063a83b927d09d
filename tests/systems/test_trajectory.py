"""Minimum-snap trajectories (Ch 3.3.1, eqs 3.2–3.3) and the TrajectorySource system."""

import numpy as np
import pytest
from numpy.polynomial import polynomial as P

from aerialftc.frames import REF_ACC, REF_POS, REF_VEL, REFERENCE_SIZE
from aerialftc.systems.trajectory import (
    Trajectory,
    TrajectorySource,
    Waypoint,
    eval_poly,
    minsnap_segment,
    snap_cost,
)

BC_ATOL = 1e-9  # boundary conditions, unit-scale data

rng = np.random.default_rng(20230501)
RANDOM_BCS = rng.uniform(-1.0, 1.0, size=(6, 8))  # p0, p1, v0, v1, a0, a1, j0, j1
RANDOM_T = rng.uniform(0.5, 3.0, size=6)


def _segment(bc, T):
    p0, p1, v0, v1, a0, a1, j0, j1 = bc
    return minsnap_segment(p0, p1, T, v0, v1, a0, a1, j0, j1)


# -- single segment ------------------------------------------------------------------------------


@pytest.mark.parametrize("i", range(len(RANDOM_T)))
def test_segment_meets_boundary_conditions(i):
    bc, T = RANDOM_BCS[i], RANDOM_T[i]
    c = _segment(bc, T)
    assert c.shape == (8,)
    start = [eval_poly(c, 0.0, m) for m in range(4)]
    end = [eval_poly(c, T, m) for m in range(4)]
    np.testing.assert_allclose(start, bc[0::2], rtol=0, atol=BC_ATOL)
    np.testing.assert_allclose(end, bc[1::2], rtol=0, atol=BC_ATOL)


def test_segment_vectorised_over_batch_matches_loop():
    bc = RANDOM_BCS.T  # each (6,)
    batch = minsnap_segment(bc[0], bc[1], RANDOM_T, bc[2], bc[3], bc[4], bc[5], bc[6], bc[7])
    assert batch.shape == (6, 8)
    loop = np.stack([_segment(RANDOM_BCS[i], RANDOM_T[i]) for i in range(6)])
    np.testing.assert_allclose(batch, loop, rtol=0, atol=1e-12)


def test_rest_to_rest_closed_form():
    # rest-to-rest unit step over T = 1: x(s) = 35 s^4 − 84 s^5 + 70 s^6 − 20 s^7
    c = minsnap_segment(0.0, 1.0, 1.0)
    np.testing.assert_allclose(c, [0, 0, 0, 0, 35, -84, 70, -20], rtol=0, atol=1e-10)
    # scaling: p1 − p0 = D over T gives x(t) = p0 + D·x̂(t/T)
    c2 = minsnap_segment(2.0, -1.0, 4.0)
    t = np.linspace(0.0, 4.0, 9)
    np.testing.assert_allclose(eval_poly(c2, t), 2.0 - 3.0 * eval_poly(c, t / 4.0), atol=1e-12)


@pytest.mark.parametrize("i", range(3))
def test_segment_minimises_integrated_snap(i):
    """Adding δ(t) = t⁴(T−t)⁴·q(t) keeps the boundary conditions; the optimum is orthogonal to
    every such δ (x*⁽⁸⁾ = 0), so J(x*+δ) = J(x*) + J(δ) > J(x*) (eq 3.2)."""
    bc, T = RANDOM_BCS[i], RANDOM_T[i]
    c = _segment(bc, T)
    j_opt = snap_cost(c, T)
    bump = P.polymul(P.polypow([0.0, 1.0], 4), P.polypow([T, -1.0], 4))
    local = np.random.default_rng(i)
    for _ in range(5):
        q = local.normal(size=local.integers(1, 4)) / T**8
        delta = P.polymul(bump, q)
        perturbed = P.polyadd(c, delta)
        for m in range(4):  # same boundary conditions
            for tb in (0.0, T):
                assert eval_poly(perturbed, tb, m) == pytest.approx(eval_poly(c, tb, m), abs=1e-9)
        j_pert, j_delta = snap_cost(perturbed, T), snap_cost(delta, T)
        assert j_pert > j_opt
        # cross term 2∫x*⁗δ⁗ vanishes up to rounding of the two costs
        assert j_pert - j_opt == pytest.approx(j_delta, abs=1e-10 * (j_opt + j_delta))


def test_snap_cost_matches_quadrature():
    c, T = _segment(RANDOM_BCS[0], RANDOM_T[0]), RANDOM_T[0]
    t = np.linspace(0.0, T, 20001)
    snap = eval_poly(c, t, 4)
    numeric = np.sum((snap[1:] ** 2 + snap[:-1] ** 2) / 2 * np.diff(t))
    assert snap_cost(c, T) == pytest.approx(numeric, rel=1e-6)


# -- piecewise trajectory ------------------------------------------------------------------------

TIMES = np.array([0.0, 1.5, 3.0, 3.5, 6.0])
WAYPOINTS = np.array(
    [
        [0.0, 0.0, 0.0, 0.0],
        [0.5, -0.3, 1.0, 0.2],
        [0.5, -0.3, 1.0, 0.2],  # repeated: a hover segment
        [1.2, 0.4, 0.8, -0.4],
        [0.0, 0.0, 0.5, 0.0],
    ]
)


@pytest.mark.parametrize("continuous", [False, True])
def test_piecewise_hits_waypoints_at_their_times(continuous):
    traj = Trajectory.from_waypoints(TIMES, WAYPOINTS, continuous=continuous)
    pos, vel, acc = traj.evaluate(TIMES)
    np.testing.assert_allclose(pos, WAYPOINTS, rtol=0, atol=BC_ATOL)
    assert traj.duration == pytest.approx(6.0)
    assert traj.num_segments == 4
    if not continuous:  # rest at every waypoint
        np.testing.assert_allclose(vel, 0.0, atol=BC_ATOL)
        np.testing.assert_allclose(acc, 0.0, atol=BC_ATOL)
        np.testing.assert_allclose(traj.jerk(TIMES), 0.0, atol=BC_ATOL)


def test_repeated_waypoint_is_hover_segment():
    traj = Trajectory.from_waypoints(TIMES, WAYPOINTS)
    t = np.linspace(1.5, 3.0, 31)
    pos, vel, acc = traj.evaluate(t)
    np.testing.assert_allclose(pos, np.broadcast_to(WAYPOINTS[1], pos.shape), atol=1e-12)
    np.testing.assert_allclose(vel, 0.0, atol=1e-12)
    np.testing.assert_allclose(acc, 0.0, atol=1e-12)


def test_hover_helper():
    point = np.array([0.1, 0.2, 1.0, 0.3])
    traj = Trajectory.hover(point, 4.0, start_time=1.0)
    assert (traj.start_time, traj.end_time) == (1.0, 5.0)
    pos, vel, acc = traj.evaluate(np.linspace(0.0, 6.0, 25))
    np.testing.assert_allclose(pos, np.broadcast_to(point, pos.shape), atol=1e-12)
    np.testing.assert_allclose(vel, 0.0, atol=1e-12)
    np.testing.assert_allclose(acc, 0.0, atol=1e-12)


def test_continuous_derivatives_at_interior_knots():
    """Joint minimum snap: position..jerk continuous by construction, and optimality makes snap
    and its next two derivatives continuous too (the Euler–Lagrange condition x^(8) = 0)."""
    traj = Trajectory.from_waypoints(TIMES, WAYPOINTS, continuous=True)
    c, t = traj.coeffs, traj.knot_times
    for k in range(1, traj.num_segments):
        for m in range(7):
            left = eval_poly(c[k - 1], t[k] - t[k - 1], m)
            right = eval_poly(c[k], 0.0, m)
            np.testing.assert_allclose(left, right, rtol=0, atol=1e-9 if m < 4 else 1e-8)
    # rest at both ends
    for m in (1, 2, 3):
        np.testing.assert_allclose(traj.derivative([t[0], t[-1]], m), 0.0, atol=BC_ATOL)


def test_continuous_reproduces_single_segment_through_its_own_points():
    """Waypoints sampled from one rest-to-rest segment: that segment is feasible for the joint
    problem and optimal among all functions with its end conditions, so the joint solution is it."""
    single = minsnap_segment(np.array([0.0, 1.0, -0.5, 0.0]), np.array([2.0, -1.0, 0.5, 1.0]), 3.0)
    times = np.array([0.0, 0.7, 1.1, 2.2, 3.0])
    waypoints = eval_poly(single, times[:, None])
    traj = Trajectory.from_waypoints(times, waypoints, continuous=True)
    t = np.linspace(0.0, 3.0, 61)
    for m in range(5):
        np.testing.assert_allclose(
            traj.derivative(t, m), eval_poly(single, t[:, None], m), rtol=0, atol=1e-8
        )


def test_continuous_has_no_more_snap_than_rest_to_rest():
    smooth = Trajectory.from_waypoints(TIMES, WAYPOINTS, continuous=True)
    rest = Trajectory.from_waypoints(TIMES, WAYPOINTS)
    d = np.diff(TIMES)[:, None]
    assert np.all(snap_cost(smooth.coeffs, d).sum(axis=0) < snap_cost(rest.coeffs, d).sum(axis=0))


def test_hold_before_start_and_after_end():
    traj = Trajectory.from_waypoints(TIMES + 2.0, WAYPOINTS)
    pos, vel, acc = traj.evaluate(np.array([0.0, 1.99, 8.01, 100.0]))
    np.testing.assert_allclose(pos[:2], np.broadcast_to(WAYPOINTS[0], (2, 4)), atol=1e-12)
    np.testing.assert_allclose(pos[2:], np.broadcast_to(WAYPOINTS[-1], (2, 4)), atol=1e-12)
    np.testing.assert_array_equal(vel, 0.0)
    np.testing.assert_array_equal(acc, 0.0)


def test_evaluate_shapes_and_reference_layout():
    traj = Trajectory.from_waypoints(TIMES, WAYPOINTS, continuous=True)
    t = np.linspace(-1.0, 7.0, 12).reshape(3, 4)
    pos, vel, acc = traj.evaluate(t)
    assert pos.shape == vel.shape == acc.shape == (3, 4, 4)
    ref = traj.reference(t)
    assert ref.shape == (3, 4, REFERENCE_SIZE)
    np.testing.assert_array_equal(ref[..., REF_POS], pos)
    np.testing.assert_array_equal(ref[..., REF_VEL], vel)
    np.testing.assert_array_equal(ref[..., REF_ACC], acc)
    for tk in t.ravel():
        np.testing.assert_allclose(traj.reference_at(tk), traj.reference(tk), rtol=0, atol=1e-12)
    assert traj.evaluate(2.0)[0].shape == (4,)


def test_velocity_is_derivative_of_position():
    traj = Trajectory.from_waypoints(TIMES, WAYPOINTS, continuous=True)
    t, h = np.array([0.4, 2.1, 3.3, 5.2]), 1e-5
    for m in range(4):
        fd = (traj.derivative(t + h, m) - traj.derivative(t - h, m)) / (2 * h)
        np.testing.assert_allclose(traj.derivative(t, m + 1), fd, rtol=0, atol=1e-6)


def test_concatenate_shifts_and_joins():
    a = Trajectory.from_waypoints([0.0, 2.0], WAYPOINTS[:2])
    hover = Trajectory.hover(WAYPOINTS[1], 1.0)
    b = Trajectory.from_waypoints([10.0, 12.5], WAYPOINTS[1:3] + [0.5, 0, 0, 0])
    with pytest.raises(ValueError, match=r"trajectories\[2\]"):
        Trajectory.concatenate([a, hover, b])
    b = Trajectory.from_waypoints([10.0, 12.5], [WAYPOINTS[1], WAYPOINTS[3]])
    joined = Trajectory.concatenate([a, hover, b])
    np.testing.assert_allclose(joined.knot_times, [0.0, 2.0, 3.0, 5.5])
    np.testing.assert_allclose(joined.evaluate(4.3)[0], b.evaluate(10.0 + 1.3)[0], atol=1e-12)
    np.testing.assert_allclose(joined.evaluate(2.5)[0], WAYPOINTS[1], atol=1e-12)


def test_waypoint_list_matches_arrays():
    wps = [Waypoint(t, *w) for t, w in zip(TIMES, WAYPOINTS, strict=True)]
    a = Trajectory.from_waypoint_list(wps, continuous=True)
    b = Trajectory.from_waypoints(TIMES, WAYPOINTS, continuous=True)
    np.testing.assert_array_equal(a.coeffs, b.coeffs)


# -- validation ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("times", "waypoints", "name"),
    [
        ([0.0, 1.0, 1.0], np.zeros((3, 4)), "times"),
        ([0.0, 2.0, 1.0], np.zeros((3, 4)), "times"),
        ([0.0, np.nan], np.zeros((2, 4)), "times"),
        ([0.0], np.zeros((1, 4)), "times"),
        ([0.0, 1.0], np.zeros((2, 3)), "waypoints"),
        ([0.0, 1.0], np.zeros((3, 4)), "waypoints"),
        ([0.0, 1.0], [[0, 0, 0, 0], [0, np.inf, 0, 0]], "waypoints"),
    ],
)
@pytest.mark.parametrize("continuous", [False, True])
def test_bad_waypoints_raise(times, waypoints, name, continuous):
    with pytest.raises(ValueError, match=name):
        Trajectory.from_waypoints(times, waypoints, continuous=continuous)


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match="duration"):
        minsnap_segment(0.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="duration"):
        minsnap_segment(0.0, 1.0, [1.0, -1.0])
    with pytest.raises(ValueError, match="v1"):
        minsnap_segment(0.0, 1.0, 1.0, v1=np.nan)
    with pytest.raises(ValueError, match="coeffs"):
        Trajectory(np.array([0.0, 1.0]), np.zeros((1, 3, 8)))
    with pytest.raises(ValueError, match="knot_times"):
        Trajectory(np.array([1.0, 0.0]), np.zeros((1, 4, 8)))
    with pytest.raises(ValueError, match="point"):
        Trajectory.hover([0.0, 0.0, 1.0], 1.0)
    with pytest.raises(ValueError, match="duration"):
        Trajectory.hover([0.0, 0.0, 1.0, 0.0], -1.0)
    with pytest.raises(ValueError, match="t must be finite"):
        Trajectory.hover([0.0, 0.0, 1.0, 0.0], 1.0).evaluate(np.nan)
    with pytest.raises(ValueError, match="Waypoint.yaw"):
        Waypoint(0.0, 0.0, 0.0, 0.0, yaw=np.inf)
    with pytest.raises(ValueError, match="trajectory"):
        TrajectorySource(WAYPOINTS)


def test_trajectory_arrays_are_read_only():
    traj = Trajectory.from_waypoints(TIMES, WAYPOINTS)
    with pytest.raises(ValueError):
        traj.coeffs[0, 0, 0] = 1.0


# -- Drake system --------------------------------------------------------------------------------


def test_source_output_equals_pure_function():
    traj = Trajectory.from_waypoints(TIMES, WAYPOINTS, continuous=True)
    system = TrajectorySource(traj)
    assert system.num_input_ports() == 0
    assert system.num_output_ports() == 1
    port = system.GetOutputPort("reference")
    assert port.size() == REFERENCE_SIZE
    context = system.CreateDefaultContext()
    assert context.num_continuous_states() == 0
    assert context.num_discrete_state_groups() == 0
    for t in (-0.5, 0.0, 0.37, 1.5, 2.2, 4.9, 6.0, 9.0):
        context.SetTime(t)
        np.testing.assert_allclose(port.Eval(context), traj.reference(t), rtol=0, atol=1e-12)
        pos, vel, acc = traj.evaluate(t)
        np.testing.assert_array_equal(port.Eval(context)[REF_POS], traj.reference_at(t)[REF_POS])
        np.testing.assert_allclose(port.Eval(context)[REF_VEL], vel, atol=1e-12)
        np.testing.assert_allclose(port.Eval(context)[REF_ACC], acc, atol=1e-12)
        np.testing.assert_allclose(port.Eval(context)[REF_POS], pos, atol=1e-12)


def test_source_in_a_simulated_diagram():
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import VectorLogSink

    traj = Trajectory.from_waypoints(TIMES, WAYPOINTS)
    builder = DiagramBuilder()
    source = builder.AddNamedSystem("trajectory", TrajectorySource(traj))
    logger = builder.AddNamedSystem("log", VectorLogSink(REFERENCE_SIZE, publish_period=0.25))
    builder.Connect(source.GetOutputPort("reference"), logger.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(6.0)
    log = logger.FindLog(simulator.get_context())
    np.testing.assert_allclose(log.data().T, traj.reference(log.sample_times()), atol=1e-12)


def test_shifted_and_pickle_round_trip():
    import pickle

    traj = Trajectory.from_waypoints(TIMES, WAYPOINTS, continuous=True)
    later = traj.shifted(2.5)
    t = np.array([0.3, 2.0, 4.4])
    np.testing.assert_allclose(later.reference(t + 2.5), traj.reference(t), rtol=0, atol=1e-12)
    clone = pickle.loads(pickle.dumps(traj))
    np.testing.assert_array_equal(clone.reference(t), traj.reference(t))
