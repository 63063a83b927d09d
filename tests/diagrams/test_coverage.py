"""Farm-coverage planning (Ch 6.1): fields, back-and-forth and spiral paths, the coverage metric,
and the timed waypoints with sample hovers."""

import math

import matplotlib
import numpy as np
import pytest

from aerialftc.diagrams.coverage import (
    MINSNAP_ACCEL_FACTOR,
    MINSNAP_PEAK_FACTOR,
    CoveragePlan,
    Field,
    back_and_forth,
    coverage_fraction,
    leg_headings,
    plot_plan,
    segment_duration,
    spiral,
)

matplotlib.use("Agg")

SWATH = 4.0  # m
ALTITUDE = 5.0  # m
GEOM_TOL = 1e-9  # m, exact constructions on ~50 m fields
HEXAGON = Field.regular_hexagon(25.0, center=(3.0, -2.0), rotation=0.3)
RECTANGLE = Field.rectangle(40.0, 30.0, center=(5.0, 5.0), rotation=0.5)
FIELDS = {"hexagon": HEXAGON, "rotated_rectangle": RECTANGLE}
PLANNERS = {"back_and_forth": back_and_forth, "spiral": spiral}


def _legs_inside(field, ground):
    # convex field: a leg is inside iff both ends are
    return bool(np.all(field.contains(ground, tol=GEOM_TOL)))


# -- field ---------------------------------------------------------------------------------------


def test_field_normalises_to_counter_clockwise_and_drops_collinear_vertices():
    square_cw = [
        (0, 0),
        (0, 2),
        (1, 2),
        (2, 2),
        (2, 0),
        (2, 0),
    ]  # clockwise, a collinear and a repeat
    f = Field(square_cw)
    assert f.num_vertices == 4
    assert f.area == pytest.approx(4.0, abs=1e-12)
    np.testing.assert_allclose(f.vertices, [(2, 0), (2, 2), (0, 2), (0, 0)])


def test_field_closed_forms():
    r = 25.0
    assert HEXAGON.area == pytest.approx(1.5 * math.sqrt(3.0) * r**2, rel=1e-12)
    assert HEXAGON.min_width()[0] == pytest.approx(math.sqrt(3.0) * r, rel=1e-12)
    assert RECTANGLE.area == pytest.approx(1200.0, rel=1e-12)
    assert RECTANGLE.min_width()[0] == pytest.approx(30.0, rel=1e-12)
    # inward offset of a convex polygon is exact: the rectangle shrinks by 2d each way, the
    # hexagon's apothem by d (area 2√3·a²)
    d = 3.0
    assert Field(RECTANGLE.inset(d)).area == pytest.approx((40 - 2 * d) * (30 - 2 * d), rel=1e-12)
    apothem = r * math.sqrt(3.0) / 2.0
    assert Field(HEXAGON.inset(d)).area == pytest.approx(
        2 * math.sqrt(3.0) * (apothem - d) ** 2, rel=1e-12
    )
    upright = Field.rectangle(40.0, 30.0)
    assert len(upright.inset(15.0)) == 2  # a segment
    assert len(upright.inset(15.1)) == 0  # gone
    assert HEXAGON.contains((3.0, -2.0)) and not HEXAGON.contains((3.0 + 25.1, -2.0 + 25.1))


@pytest.mark.parametrize(
    ("vertices", "words"),
    [
        ([(0, 0), (4, 0), (4, 4), (2, 1), (0, 4)], "convex"),  # dented
        ([(0, 0), (4, 4), (4, 0), (0, 4)], "self-intersecting"),  # bow tie
        ([(math.cos(a), math.sin(a)) for a in np.arange(5) * 4 * math.pi / 5], "self-intersecting"),
        ([(0, 0), (1, 1), (2, 2)], "zero area"),
        ([(0, 0), (1, 0)], "shape"),
        ([(0, 0), (1, 0), (float("nan"), 1)], "finite"),
    ],
    ids=["non_convex", "bow_tie", "pentagram", "collinear", "two_points", "nan"],
)
def test_bad_field_rejected_with_one_line(vertices, words):
    with pytest.raises(ValueError, match=words) as err:
        Field(vertices)
    assert "\n" not in str(err.value) and "vertices" in str(err.value)


# -- coverage metric -----------------------------------------------------------------------------


def test_coverage_fraction_closed_forms():
    w, h = 40.0, 30.0
    field = Field.rectangle(w, h, center=(w / 2, h / 2))
    # a line across the field: a band swath × w (the round caps fall outside)
    across = np.array([(0.0, 10.0), (w, 10.0)])
    # an interior segment of length ℓ: a stadium of area swath·ℓ + π·swath²/4
    inner = np.array([(10.0, 15.0), (25.0, 15.0)])
    grid_tol = 2e-3  # midpoint rule at pitch swath/40, ~h·(covered boundary length)/area
    res = SWATH / 40.0
    assert coverage_fraction(field, across, SWATH, res) == pytest.approx(SWATH / h, abs=grid_tol)
    stadium = (SWATH * 15.0 + math.pi * SWATH**2 / 4.0) / (w * h)
    assert coverage_fraction(field, inner, SWATH, res) == pytest.approx(stadium, abs=grid_tol)
    # a single point is a disc
    disc = math.pi * (SWATH / 2) ** 2 / (w * h)
    assert coverage_fraction(field, [(20.0, 15.0)], SWATH, res) == pytest.approx(disc, abs=grid_tol)


# -- planners ------------------------------------------------------------------------------------


@pytest.mark.parametrize("field_name", FIELDS)
@pytest.mark.parametrize("pattern", PLANNERS)
def test_plan_covers_field_and_returns_to_start(pattern, field_name):
    field = FIELDS[field_name]
    plan = PLANNERS[pattern](field, ALTITUDE, SWATH)
    assert isinstance(plan, CoveragePlan) and plan.pattern == pattern
    np.testing.assert_allclose(plan.ground[-1], plan.ground[0], rtol=0, atol=GEOM_TOL)
    assert _legs_inside(field, plan.ground)
    assert np.all(plan.leg_lengths > 0.0)
    assert coverage_fraction(field, plan.ground, SWATH) >= 0.99


@pytest.mark.parametrize("pattern", PLANNERS)
def test_given_start_is_first_and_last_point(pattern):
    start = (0.0, 5.0)
    plan = PLANNERS[pattern](HEXAGON, ALTITUDE, SWATH, start=start)
    np.testing.assert_allclose(plan.ground[0], start)
    np.testing.assert_allclose(plan.ground[-1], start)
    assert coverage_fraction(HEXAGON, plan.ground, SWATH) >= 0.99


def test_back_and_forth_lines_follow_the_narrow_direction():
    plan = back_and_forth(RECTANGLE, ALTITUDE, SWATH)
    legs = np.diff(plan.ground, axis=0)
    long = plan.leg_lengths > 20.0  # the long lines (40 m side), connectors are ≤ 2 swaths
    heading = np.arctan2(legs[long, 1], legs[long, 0])
    np.testing.assert_allclose(np.sin(heading - 0.5), 0.0, atol=1e-12)  # parallel to the 40 m side
    # spacing ≤ swath, outer lines half a swath inside: ceil((30 − 4)/4) + 1 = 8 lines (even)
    assert np.count_nonzero(long) == 8
    depth = RECTANGLE.boundary_distance(0.5 * (plan.ground[:-1] + plan.ground[1:])[long])
    assert depth.min() == pytest.approx(SWATH / 2, abs=GEOM_TOL)
    # interleaved return: the return leg is one line spacing (26/7 m) long
    assert plan.leg_lengths[-1] == pytest.approx(26.0 / 7.0, rel=1e-9)


def test_spiral_loops_are_inward_offsets():
    plan = spiral(HEXAGON, ALTITUDE, SWATH, spacing=SWATH)
    depth = HEXAGON.boundary_distance(plan.ground[:-1])
    # outer loop at half a swath, then one swath per loop
    levels = np.unique(np.round(depth, 9))
    np.testing.assert_allclose(levels[:4], SWATH / 2 + SWATH * np.arange(4), atol=1e-9)
    assert np.all(np.diff(levels[:-1]) == pytest.approx(SWATH, abs=1e-9))


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        (dict(swath=0.0), "swath"),
        (dict(swath=-1.0), "swath"),
        (dict(swath=float("nan")), "swath"),
        (dict(swath=60.0), "swath"),  # wider than the field
        (dict(altitude=0.0), "altitude"),
        (dict(altitude=float("inf")), "altitude"),
        (dict(start=(100.0, 0.0)), "start"),
    ],
)
@pytest.mark.parametrize("pattern", PLANNERS)
def test_bad_mission_rejected_with_one_line(pattern, kwargs, name):
    args = dict(altitude=ALTITUDE, swath=SWATH) | kwargs
    start = args.pop("start", None)
    with pytest.raises(ValueError, match=name) as err:
        PLANNERS[pattern](HEXAGON, args["altitude"], args["swath"], start=start)
    assert "\n" not in str(err.value)


# -- waypoints, timing and samples ---------------------------------------------------------------


def test_leg_headings_take_the_shortest_turn():
    square = np.array([(0, 0), (1, 0), (1, 1), (0, 1), (0, 0), (1, 0)])  # counter-clockwise twice
    np.testing.assert_allclose(leg_headings(square), np.pi / 2 * np.arange(5))
    zigzag = np.array([(0, 0), (0, 1), (-1, 1), (-1, 0)])  # +π/2, π, −π/2 → 3π/2 unwrapped
    np.testing.assert_allclose(leg_headings(zigzag), [np.pi / 2, np.pi, 1.5 * np.pi])


@pytest.mark.parametrize("pattern", PLANNERS)
def test_waypoints_follow_the_motion_primitives(pattern):
    plan = PLANNERS[pattern](HEXAGON, ALTITUDE, SWATH)
    sch = plan.to_waypoints(speed=2.0, yaw_rate=0.8)
    t, w = sch.times, sch.waypoints
    assert w.shape == (t.size, 4) and np.all(np.diff(t) > 0.0)
    # take off at the start, fly at altitude, land at the start
    np.testing.assert_allclose(w[0, :3], [*plan.start, 0.0])
    np.testing.assert_allclose(w[-1, :3], [*plan.start, 0.0])
    np.testing.assert_allclose(w[1:-1, 2], ALTITUDE)
    step = np.diff(w, axis=0)
    moved = np.hypot(step[:, 0], step[:, 1]) > 0.0
    turned = step[:, 3] != 0.0
    assert not np.any(moved & turned)  # either fly a straight line or yaw in place
    assert np.all(np.abs(step[:, 3]) <= np.pi + 1e-12)  # unwrapped, shortest turn
    heading = np.arctan2(step[moved, 1], step[moved, 0])
    np.testing.assert_allclose(np.cos(heading - w[1:][moved, 3]), 1.0, atol=1e-12)  # nose first


def test_segment_durations_put_the_peak_rate_at_the_limit():
    speed, yaw_rate = 2.0, 0.8
    a_max = 100.0  # loose: every segment of this plan is rate-bound
    sch = back_and_forth(RECTANGLE, ALTITUDE, SWATH).to_waypoints(
        speed, yaw_rate, t0=3.0, max_accel=a_max, max_yaw_accel=a_max
    )
    assert sch.times[0] == 3.0
    traj = sch.trajectory()
    # a rest-to-rest minimum-snap segment peaks at its midpoint at 35/16 of its mean rate
    mid = 0.5 * (sch.times[1:] + sch.times[:-1])
    vel = traj.derivative(mid, 1)
    np.testing.assert_allclose(np.max(np.hypot(vel[:, 0], vel[:, 1])), speed, rtol=1e-9)
    np.testing.assert_allclose(np.max(np.abs(vel[:, 2])), speed, rtol=1e-9)  # climb
    np.testing.assert_allclose(np.max(np.abs(vel[:, 3])), yaw_rate, rtol=1e-9)
    dense = np.linspace(sch.times[0], sch.times[-1], 20001)
    assert np.max(np.hypot(*traj.derivative(dense, 1)[:, :2].T)) <= speed * (1 + 1e-9)
    d = np.linalg.norm(np.diff(sch.waypoints[:, :2], axis=0), axis=1)
    rate_bound = d > MINSNAP_ACCEL_FACTOR * speed**2 / (MINSNAP_PEAK_FACTOR**2 * a_max)
    assert rate_bound[d > 0].all()
    np.testing.assert_allclose(
        np.diff(sch.times)[rate_bound], MINSNAP_PEAK_FACTOR * d[rate_bound] / speed, rtol=1e-12
    )


def test_minimum_snap_acceleration_factor_is_the_polynomials_peak():
    s = np.linspace(0.0, 1.0, 200001)
    acc = 420 * s**2 - 1680 * s**3 + 2100 * s**4 - 840 * s**5  # d²/ds² of eq 3.3's basis
    assert MINSNAP_ACCEL_FACTOR == pytest.approx(np.abs(acc).max(), rel=1e-9)
    assert MINSNAP_ACCEL_FACTOR == pytest.approx(7.5132, abs=1e-4)


def test_short_detours_keep_the_acceleration_limit():
    """A sample 3.5 cm off a leg (farm-coverage's third) is a 3.5 cm hop each way: by the rate
    bound alone it took 38 ms and peaked at ~100 m/s²; with the acceleration bound every
    segment of the plan peaks at ≤ max_accel (and ≤ max_yaw_accel in turns), the long legs
    still at the speed limit."""
    plan = back_and_forth(HEXAGON, ALTITUDE, SWATH)
    speed, yaw_rate, a_max, yaw_a_max = 1.5, 0.8, 1.0, 1.0
    foot = plan.ground[2] + 0.3 * (plan.ground[3] - plan.ground[2])
    normal = np.array([-(plan.ground[3] - plan.ground[2])[1], (plan.ground[3] - plan.ground[2])[0]])
    sample = foot + 0.035 * normal / np.linalg.norm(normal)
    sch = plan.to_waypoints(speed, yaw_rate, samples=[sample], max_accel=a_max,
                            max_yaw_accel=yaw_a_max)  # fmt: skip
    assert segment_duration(0.035, speed, a_max) == pytest.approx(
        np.sqrt(MINSNAP_ACCEL_FACTOR * 0.035 / a_max), rel=1e-12
    )
    traj = sch.trajectory()
    dense = np.linspace(sch.times[0], sch.times[-1], 400001)
    acc = traj.derivative(dense, 2)
    assert np.max(np.hypot(acc[:, 0], acc[:, 1])) <= a_max * (1 + 1e-6)
    assert np.max(np.abs(acc[:, 2])) <= a_max * (1 + 1e-6)
    assert np.max(np.abs(acc[:, 3])) <= yaw_a_max * (1 + 1e-6)
    vel = traj.derivative(dense, 1)
    assert np.max(np.hypot(vel[:, 0], vel[:, 1])) == pytest.approx(speed, rel=1e-4)
    with pytest.raises(ValueError, match="max_accel"):
        plan.to_waypoints(speed, yaw_rate, max_accel=0.0)


def test_samples_become_hovers_above_them():
    plan = back_and_forth(HEXAGON, ALTITUDE, SWATH)
    samples = np.array([(3.0, 4.0), (-10.0, 5.0), plan.ground[3]])  # the last one on the path
    sch = plan.to_waypoints(2.0, 0.8, samples=samples, hover_time=5.6, arm_cycle_time=4.0)
    assert len(sch.hovers) == 3
    assert sorted(h.sample_index for h in sch.hovers) == [0, 1, 2]
    traj = sch.trajectory()
    for h in sch.hovers:
        np.testing.assert_allclose(h.xy, samples[h.sample_index])
        assert h.t_end - h.t_start == pytest.approx(5.6, abs=1e-12)
        assert h.t_start < h.arm_start < h.arm_end < h.t_end
        assert h.arm_end - h.arm_start == pytest.approx(4.0, abs=1e-12)
        during = np.linspace(h.t_start, h.t_end, 7)
        pos, vel, _ = traj.evaluate(during)
        np.testing.assert_allclose(pos[:, :3], [[*h.xy, ALTITUDE]] * 7, rtol=0, atol=1e-9)
        np.testing.assert_allclose(vel, 0.0, atol=1e-12)
    # the detours leave the plan's path as it was otherwise, ending at the start
    np.testing.assert_allclose(sch.waypoints[-1, :3], [*plan.start, 0.0])
    assert coverage_fraction(HEXAGON, sch.waypoints[:, :2], SWATH) >= 0.99


def test_sample_outside_the_field_is_rejected():
    plan = spiral(HEXAGON, ALTITUDE, SWATH)
    with pytest.raises(ValueError, match=r"samples\[1\]") as err:
        plan.to_waypoints(2.0, 0.8, samples=[(3.0, 4.0), (100.0, 0.0)])
    assert "\n" not in str(err.value)
    with pytest.raises(ValueError, match="arm_cycle_time"):
        plan.to_waypoints(2.0, 0.8, samples=[(3.0, 4.0)], hover_time=2.0, arm_cycle_time=3.0)
    with pytest.raises(ValueError, match="speed"):
        plan.to_waypoints(0.0, 0.8)


def test_plot_plan_draws_field_path_samples_and_flown_track():
    import matplotlib.pyplot as plt

    plan = back_and_forth(HEXAGON, ALTITUDE, SWATH)
    fig, ax = plt.subplots()
    try:
        plot_plan(ax, HEXAGON, plan, samples=[(3.0, 4.0)], flown=plan.ground + 0.1)
        labels = [line.get_label() for line in ax.get_lines()]
        assert {"back_and_forth path", "start", "flown", "samples"} <= set(labels)
    finally:
        plt.close(fig)
