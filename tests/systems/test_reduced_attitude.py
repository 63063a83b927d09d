"""The reduced-attitude FTC past the yaw-held limit (aerialftc.systems.reduced_attitude, issue 28):
the relaxed hover against its closed form, the switch rule, and Drake flights."""

from __future__ import annotations

import numpy as np
import pytest

from aerialftc.diagrams.flight import simulate
from aerialftc.scenario import ScenarioError, load_scenario, scenario_from_mapping
from aerialftc.systems.faults import RotorFault
from aerialftc.systems.feasibility import centre_of_mass, feasibility_limit
from aerialftc.systems.ftc_kernel import (
    FTC_STATE_NAMES,
    TILT_LOST,
    U_SLICE,
    WEAK_MARGIN,
    YAW_LOST,
    ftc_update,
    initial_ftc_state,
    landing_parameters,
)
from aerialftc.systems.reduced_attitude import (
    MIN_SPIN,
    NN_SWITCH_MARGIN,
    PERFECT_LOST_BOUND,
    YAW_LOST_BAND,
    attitude_lost_bounds,
    base_thrusts,
    cached_design_table,
    design_table,
    four_rotor_hover,
    max_delta,
    relaxed_hover,
    spin_rate,
    switch_thresholds,
)
from aerialftc.systems.rotors import mixer_matrix
from aerialftc.vehicles import CRAZYFLIE, GRAVITY, LARGE_AM

V = LARGE_AM


@pytest.mark.parametrize("diagonal", [0, 1])
def test_relaxed_hover_is_the_moment_free_two_rotor_solution(diagonal):
    """T⁰ carries the weight (ΣT = m g) with no moment about the centre of mass C (Σ (y_i − c_y)
    T_i = Σ (x_i − c_x) T_i = 0), the weak pair's smaller thrust 0, none negative; with C on the
    centre line (c_y = 0) and rotor i off the opposite one carries T = −c_x m g / (2 l_s)
    (moments about C in x, solved by hand: rotor 1 off, T_3 = −c_x W / (2 l_s))."""
    T = base_thrusts(V, diagonal)
    c = centre_of_mass(V)
    pos = V.rotor_positions
    W = V.mass * GRAVITY
    np.testing.assert_allclose(T.sum(), W, rtol=1e-12)
    np.testing.assert_allclose(T @ (pos[:, 1] - c[1]), 0.0, atol=1e-12)
    np.testing.assert_allclose(T @ (pos[:, 0] - c[0]), 0.0, atol=1e-12)
    weak = (0, 2) if diagonal == 0 else (1, 3)
    assert min(T[weak[0]], T[weak[1]]) == pytest.approx(0.0, abs=1e-12) and T.min() >= -1e-12
    if diagonal == 0:
        np.testing.assert_allclose(T[2], -c[0] * W / (2 * V.l_s), rtol=1e-9)


@pytest.mark.parametrize("diagonal", [0, 1])
def test_spin_rate_is_the_drag_balance_and_every_gain_is_stable(diagonal):
    """r̄ = κ Σ s_i T_i / γ (κ = c_Q/k, s = (−1, 1, −1, 1) the yaw row of 2.47), falling by
    4κ/γ per newton of δ to MIN_SPIN at δ_max; every tabulated LQR closes a stable loop."""
    kappa = V.c_Q / V.k
    T0 = base_thrusts(V, diagonal)
    s = np.array([-1.0, 1.0, -1.0, 1.0])
    assert spin_rate(V, T0) == pytest.approx(kappa * (s @ T0) / V.yaw_drag, rel=1e-12)
    dmax = max_delta(V, diagonal)
    assert abs(relaxed_hover(V, diagonal, dmax).spin) == pytest.approx(MIN_SPIN, rel=1e-9)
    for delta in np.linspace(0.0, dmax, 4):
        assert relaxed_hover(V, diagonal, delta).closed_loop_radius < 1.0


def _table():
    t = design_table(V, 0.002)
    return (t.base, t.deltas, t.gains, t.thresholds,
            np.concatenate([t.params, landing_parameters()])), t  # fmt: skip


def test_switch_thresholds_are_the_yaw_held_limits():
    """The switch fires below 1 − L* of each rotor (feasibility_limit, yaw held, hover)."""
    _, t = _table()
    for i in range(4):
        L = feasibility_limit(V, [i + 1], yaw="held").loss
        assert t.thresholds[i] == pytest.approx(1.0 - L, abs=1e-9)


def test_switch_rule_dwell_then_never_back():
    """Above the thresholds the held U is the primary controller's U itself (bit for bit) and
    the mode stays 0; a rotor below its threshold for the dwell (5 instants at 2 ms) switches
    to the weak pair of its diagonal, the detection instant the first one below; an estimate
    that comes back does not switch back."""
    arrays, t = _table()
    state, ref = np.zeros(21), np.zeros(12)
    state[2] = ref[2] = 2.0
    U = np.array([8.0, 1e-3, -2e-3, 3e-4])
    s = initial_ftc_state()
    healthy = np.array([1.0, 1.0, t.thresholds[2] + 1e-9, 1.0])  # just above the limit
    for k in range(3):
        s = ftc_update(arrays, state, ref, healthy, U, s, 0.002 * k, 0.002)
        assert s[0] == 0.0 and np.array_equal(s[U_SLICE], U)
    lost = np.array([1.0, 1.0, 1e-3, 1.0])
    times = []
    for k in range(3, 20):
        s = ftc_update(arrays, state, ref, lost if k < 12 else np.ones(4), U, s, 0.002 * k, 0.002)
        times.append(s[0])
    assert s[0] == 1.0  # diagonal 0: rotors 1 and 3, never back
    names = dict(zip(FTC_STATE_NAMES, s, strict=True))
    assert names["t_detect"] == pytest.approx(0.006) and names["t_switch"] == pytest.approx(0.014)
    assert times.index(1.0) == 4  # the fifth instant below
    # δ = 0 (β k f̂_3² ω_max² with f̂_3 = 1e-3 lies below T⁰_3: the weak pair at T⁰), and rotor
    # 3, estimated below LOST_ESTIMATE, is off (T⁰'s 0.077 N through ω/f̂ with f̂ = 1e-3 would be
    # the top speed)
    expected = t.base[0].copy()
    expected[2] = 0.0
    assert names["delta"] == 0.0 and np.array_equal(s[10:14], expected)
    assert np.array_equal(s[28:32], lost)  # the estimate the mixer divides by, frozen



def test_neural_fdd_switches_below_the_limit_less_its_margin():
    """With the neural FDD the thresholds are NN_SWITCH_MARGIN below the yaw-held limits: an
    estimate held 0.005 below rotor 4's limit (as the estimator's 0.678 on a 29 % loss sat
    below 0.6835) for 0.5 s does not switch, where the perfect FDD's threshold switches after
    the dwell; the total-loss detector's latched floor (1e-3) switches after the dwell."""
    nn_thresholds = switch_thresholds(V, fdd="nn")
    np.testing.assert_allclose(nn_thresholds, switch_thresholds(V) - NN_SWITCH_MARGIN, atol=1e-15)
    perfect, _ = _table()
    t = design_table(V, 0.002, thresholds=switch_thresholds(V, fdd="nn"))
    nn = (t.base, t.deltas, t.gains, t.thresholds, perfect[4])
    state, ref = np.zeros(21), np.zeros(12)
    state[2] = ref[2] = 2.0
    U = np.array([8.0, 1e-3, -2e-3, 3e-4])
    dip = np.array([1.0, 1.0, 1.0, switch_thresholds(V)[3] - 0.005])

    def mode_after(arrays, est, n):
        s = initial_ftc_state()
        for k in range(n):
            s = ftc_update(arrays, state, ref, est, U, s, 0.002 * k, 0.002)
        return s[0]

    assert mode_after(perfect, dip, 250) != 0.0  # the perfect FDD's rule switches on it
    assert mode_after(nn, dip, 250) == 0.0  # 0.5 s below the yaw-held limit: no switch
    assert mode_after(nn, np.array([1.0, 1.0, 1.0, 1e-3]), 5) == 2.0  # latched: diagonal 1

def _mode_after(arrays, state, ref, est, U, n):
    s = initial_ftc_state()
    for k in range(n):
        s = ftc_update(arrays, state, ref, est, U, s, 0.002 * k, 0.002)
    return s


def test_weak_pair_carries_beta_of_what_its_estimate_leaves():
    """A partial loss past the limit (f̂_3 = 0.6): the two-rotor hover's weak pair carries
    δ = min_i(β k f̂_i² ω_max² − T⁰_i) above T⁰ (β = WEAK_MARGIN), the strong pair δ less, so
    the thrust and the moment balance about the CoM are T⁰'s."""
    arrays, t = _table()
    state, ref = np.zeros(21), np.zeros(12)
    state[2] = ref[2] = 2.0
    f = np.array([1.0, 1.0, 0.6, 1.0])
    s = _mode_after(arrays, state, ref, f, np.array([V.mass * GRAVITY, 0, 0, 0]), 6)
    assert s[0] == 1.0
    tmax = V.k * V.omega_max**2
    delta = min(WEAK_MARGIN * tmax * f[0] ** 2 - t.base[0, 0],
                WEAK_MARGIN * tmax * f[2] ** 2 - t.base[0, 2])  # fmt: skip
    assert 0.0 < delta < t.deltas[0, -1]
    names = dict(zip(FTC_STATE_NAMES, s, strict=True))
    assert names["delta"] == pytest.approx(delta, rel=1e-12)
    T = s[10:14]
    np.testing.assert_allclose(T, t.base[0] + delta * np.array([1, -1, 1, -1]), rtol=1e-12)
    pos = V.rotor_positions
    np.testing.assert_allclose([T.sum(), pos[:, 0] @ T, pos[:, 1] @ T],
                               [t.base[0].sum(), pos[:, 0] @ t.base[0], pos[:, 1] @ t.base[0]],
                               atol=1e-12)  # fmt: skip


def test_attitude_lost_rule():
    """The flights' tables carry the attitude-lost bounds: 1 − L*_i + YAW_LOST_BAND for the
    neural FDD, PERFECT_LOST_BOUND for the perfect one. With rotor 3 estimated between its
    switch threshold and that bound the switch fires after the dwell only when the yaw error
    passes YAW_LOST or the tilt TILT_LOST, the mixer saturates rotor 3 and the other diagonal is
    estimated at its bounds; a table without bounds (design_table's default) never fires it."""
    nn = cached_design_table(V, 0.002, "nn")
    np.testing.assert_allclose(nn.thresholds[4:], switch_thresholds(V) + YAW_LOST_BAND)
    np.testing.assert_allclose(nn.thresholds[4:], attitude_lost_bounds(V, fdd="nn"), atol=0)
    perfect_table = cached_design_table(V, 0.002, "perfect")
    np.testing.assert_array_equal(perfect_table.thresholds[4:], np.full(4, PERFECT_LOST_BOUND))
    bare, _ = _table()
    assert bare[3].size == 4
    ref, state = np.zeros(12), np.zeros(21)
    state[2] = ref[2] = 2.0
    est = np.array([1.0, 1.0, switch_thresholds(V)[2] + 0.01, 1.0])  # above both thresholds
    W = V.mass * GRAVITY
    saturating, inside = np.array([1.15 * W, 0, 0, 0]), np.array([0.9 * W, 0, 0, 0])
    yaw_past, tilt_past = np.degrees(YAW_LOST) + 1.0, np.degrees(TILT_LOST) + 0.5

    def mode(yaw_deg=0.0, roll_deg=0.0, e=est, U=saturating, table=nn):
        st = state.copy()
        st[3], st[5] = np.radians(roll_deg), np.radians(yaw_deg)
        arrays = (table.base, table.deltas, table.gains, table.thresholds, bare[4])
        return _mode_after(arrays, st, ref, e, U, 6)[0]

    assert mode(yaw_past) == 1.0  # diagonal 0: rotors 1 and 3
    assert mode(-yaw_past) == 1.0  # either sign, wrapped
    assert mode(np.degrees(YAW_LOST) - 1.0) == 0.0
    assert mode(roll_deg=tilt_past) == 1.0
    assert mode(roll_deg=np.degrees(TILT_LOST) - 0.5) == 0.0
    assert mode(yaw_past, U=inside) == 0.0  # rotor 3 not saturated
    bounds = attitude_lost_bounds(V, fdd="nn")
    assert mode(yaw_past, e=np.array([1.0, bounds[1] - 0.01, est[2], 1.0])) == 0.0
    assert mode(yaw_past, e=np.array([1.0, 1.0, bounds[2] + 0.01, 1.0])) == 0.0
    assert mode(yaw_past, table=perfect_table) == 1.0
    assert mode(yaw_past, e=np.array([1.0, 1.0, 0.995, 1.0]), table=perfect_table) == 0.0
    bare_table = design_table(V, 0.002)
    assert mode(yaw_past, roll_deg=tilt_past, table=bare_table) == 0.0


def test_no_switch_with_the_strong_pair_estimated_faulted():
    """The threshold rule too needs the other diagonal (the relaxed hover's strong pair)
    estimated at its attitude-lost bounds: rotor 1 estimated below its switch threshold with
    rotor 4 at 0.797 (the neural FDD on an adjacent pair 1+4 losing 30 %, which the SMC flies
    and the switch crashed 0.6 s after the onset) does not switch; with rotor 4 healthy, or a
    table without bounds (the rule's old form), it switches after the dwell."""
    nn = cached_design_table(V, 0.002, "nn")
    bare, _ = _table()
    state, ref = np.zeros(21), np.zeros(12)
    state[2] = ref[2] = 2.0
    U = np.array([V.mass * GRAVITY, 0, 0, 0])
    low = switch_thresholds(V, fdd="nn")[0] - 0.01
    assert 0.797 < attitude_lost_bounds(V, fdd="nn")[3]
    arrays = (nn.base, nn.deltas, nn.gains, nn.thresholds, bare[4])
    adjacent, diagonal = np.array([low, 1.0, 1.0, 0.797]), np.array([low, 1.0, 1.0, 1.0])
    assert _mode_after(arrays, state, ref, adjacent, U, 50)[0] == 0.0
    assert _mode_after(arrays, state, ref, diagonal, U, 6)[0] == 1.0
    assert _mode_after(bare, state, ref, adjacent, U, 6)[0] == 1.0


def test_attitude_lost_rule_catches_the_crazyflie_smc_within_its_limit():
    """CRAZYFLIE hovering at 1 m (AISMC_p of table 7.2 in the six-DoF structure), a 5 % speed
    loss of rotor 2 at 9 s, far within the yaw-held limit (20.4 %), perfect FDD: the
    sliding-mode controller alone tilts past 80° 0.43 s after the onset (diverged); with the
    switch the tilt passes TILT_LOST, the four-rotor hover takes over within 0.25 s of the
    onset and holds the hover point within 0.5 m to the end."""
    from aerialftc import engine

    data = {"vehicle": "CRAZYFLIE", "duration": 14.0,
            "controller": {"name": "AISMC_p", "period": 0.002, "preset": "table7.2/AISMC_p"},
            "plant": {"time_step": 0.001, "body_drag": True}, "fdd": {"mode": "perfect"},
            "ftc": {"reduced_attitude": True},
            "faults": [{"rotor": 2, "kind": "loe", "loss": 0.05, "t": 9.0}],
            "mission": {"waypoints": [[0, 0, 0, 1, 0], [14, 0, 0, 1, 0]]}}  # fmt: skip
    s = scenario_from_mapping(data)
    smc = engine.fly(s.replace(reduced_attitude=False))
    assert smc.status == "diverged"
    log = engine.fly(s)
    assert log.status == "completed"
    fs, st = log.signals["ftc_state"], log.signals["state"]
    assert fs[-1, 0] == 2.0 and 0.0 < fs[-1, 2] - 9.0 < 0.25  # diagonal 1: rotors 2 and 4
    err = np.linalg.norm(st[:, 0:3] - log.signals["reference"][:, 0:3], axis=1)
    assert err.max() < 0.5


def test_attitude_lost_rule_flies_a_loss_the_estimator_cannot_resolve():
    """am-hover-fault, neural FDD, rotor 1 losing 34 % (yaw-held limit 31.6 %): the estimate
    stays above the threshold and the detector (trained from 34 %) does not latch; the yaw-lost
    rule switches within a second of the onset and the vehicle hovers within 0.5 m from 3 s
    after it (without the rule it crashed 2.4 s after the onset: the constant's comment)."""
    from aerialftc import engine

    s = load_scenario("am-hover-fault").replace(
        duration=15.0, fdd="nn", reduced_attitude=True, body_drag=True,
        faults=(RotorFault(1, 0.34, 9.0),))  # fmt: skip
    log = engine.fly(s)
    assert log.status == "completed"
    fs = log.signals["ftc_state"]
    names = list(FTC_STATE_NAMES)
    t_switch = fs[-1, names.index("t_switch")]
    assert fs[-1, 0] == 1.0 and 0.2 < t_switch - 9.0 < 1.0
    est = log.signals["effectiveness_estimate"][:, 0]
    assert est[(log.t > 9.0) & (log.t < t_switch)].min() > switch_thresholds(V, fdd="nn")[0]
    late = log.t >= 12.0
    sig = log.signals
    err = np.linalg.norm(sig["state"][late, :3] - sig["reference"][late, :3], axis=1)
    assert err.max() < 0.5


def test_four_rotor_hover_against_its_closed_form():
    """CRAZYFLIE's strong pair cannot carry T⁰ (79 % of the weight), LARGE_AM's can; a 45 %
    speed loss of rotor 1 (f̂ = 0.55): at the switch the thrusts are the equal-headroom point
    T_w = ½(f̂² T_max + W/2 − T_max) on rotors 1, 3 and T_s = W/2 − T_w on 2, 4 (T_max =
    k ω_max²), with no moment about C, and they spin the body at r̄ = 2κ T_max (1 − f̂²) / γ;
    every tabulated two-input gain closes a stable loop."""
    v, f = CRAZYFLIE, 0.55
    assert four_rotor_hover(v, 0) and four_rotor_hover(v, 1)
    assert not four_rotor_hover(V, 0) and not four_rotor_hover(V, 1)
    t = design_table(v, 0.002)
    arrays = (t.base, t.deltas, t.gains, t.thresholds,
              np.concatenate([t.params, landing_parameters()]))  # fmt: skip
    state, ref = np.zeros(21), np.zeros(12)
    state[2] = ref[2] = 1.0
    est = np.array([f, 1.0, 1.0, 1.0])
    s = initial_ftc_state()
    for k in range(6):
        s = ftc_update(arrays, state, ref, est, np.array([v.mass * GRAVITY, 0, 0, 0]), s,
                       0.002 * k, 0.002)  # fmt: skip
    assert s[0] == 1.0
    W, tmax, kappa = v.mass * GRAVITY, v.k * v.omega_max**2, v.c_Q / v.k
    Tw = 0.5 * (f * f * tmax + W / 2 - tmax)
    np.testing.assert_allclose(s[10:14], [Tw, W / 2 - Tw, Tw, W / 2 - Tw], rtol=1e-12)
    pos = v.rotor_positions
    assert abs(s[10:14] @ pos[:, 0]) < 1e-15 and abs(s[10:14] @ pos[:, 1]) < 1e-15
    headroom = tmax - s[11]
    assert f * f * tmax - s[10] == pytest.approx(headroom, rel=1e-9) and headroom > 0
    r_bar = 2 * kappa * tmax * (1 - f * f) / v.yaw_drag
    assert spin_rate(v, s[10:14]) == pytest.approx(r_bar, rel=1e-12)
    for d in (0, 1):
        for delta in t.deltas[d]:
            h = relaxed_hover(v, d, delta)
            assert h.gain.shape == (12,) and h.closed_loop_radius < 1.0


def test_four_rotor_hover_past_the_yaw_free_limit_commands_finite_thrusts():
    """CRAZYFLIE, rotors 2 and 4 at f̂ = 0.5 (a 50 % loss; the yaw-free limit is 48.2 %): no
    rotor has headroom left (h = ½(T_max (1 + f̂²) − W/2) < 0 by the closed form), and a vehicle
    below its hover point asks for more than W. The allocation has nothing to share it with: U
    stays finite (it was 0/0, NaN, which the plant turned into a "diverged" flight), every rotor
    within [0, k f̂_i² ω_max²]."""
    v, f = CRAZYFLIE, 0.5
    W, tmax = v.mass * GRAVITY, v.k * v.omega_max**2
    assert 0.5 * (tmax * (1 + f * f) - W / 2) < 0.0
    t = design_table(v, 0.002)
    arrays = (t.base, t.deltas, t.gains, t.thresholds,
              np.concatenate([t.params, landing_parameters()]))  # fmt: skip
    state, ref = np.zeros(21), np.zeros(12)
    state[2], ref[2] = 0.8, 1.0  # 0.2 m low: the position loop asks for F > W
    est = np.array([1.0, f, 1.0, f])
    s = initial_ftc_state()
    for k in range(12):
        s = ftc_update(arrays, state, ref, est, np.array([W, 0, 0, 0]), s, 0.002 * k, 0.002)
        assert np.all(np.isfinite(s)), k
    assert s[0] == 2.0  # diagonal 1: rotors 2 and 4
    thrusts = v.k * np.linalg.solve(mixer_matrix(v), s[18:22])  # k ω² of U (2.47)
    reach = tmax * est**2
    assert np.all(thrusts >= -1e-9) and np.all(thrusts <= reach * (1 + 1e-9))


def test_crazyflie_flies_on_past_the_yaw_held_limit():
    """CRAZYFLIE hovering at 1 m (AISMC_p, table7.2), a 30 % speed loss of rotor 1 at 1 s
    (yaw-held limit 20.4 %), perfect FDD, Drake: the four-rotor hover holds it, the tilt below
    15° and the position within 0.25 m through the transient and the spin-up."""
    data = {"vehicle": "CRAZYFLIE", "duration": 5.0,
            "controller": {"name": "AISMC_p", "period": 0.002, "preset": "table7.2/AISMC_p"},
            "plant": {"time_step": 0.001}, "fdd": {"mode": "perfect"},
            "ftc": {"reduced_attitude": True},
            "faults": [{"rotor": 1, "kind": "loe", "loss": 0.3, "t": 1.0}],
            "mission": {"waypoints": [[0, 0, 0, 1, 0], [5, 0, 0, 1, 0]]}}  # fmt: skip
    log = simulate(scenario_from_mapping(data))
    assert log.status == "completed"
    fs, st = log.signals["ftc_state"], log.signals["state"]
    assert fs[-1, 0] == 1.0 and fs[-1, 2] - 1.0 < 0.012
    after = log.t >= 1.0
    tilt = np.degrees(np.arccos(np.cos(st[after, 3]) * np.cos(st[after, 4])))
    assert tilt.max() < 15.0
    err = np.linalg.norm(st[:, 0:3] - log.signals["reference"][:, 0:3], axis=1)
    assert err.max() < 0.25


def _hover(duration, *, onset=1.0, faults=None, fdd="perfect", ftc=True, drag=None):
    s = load_scenario("am-hover-fault")
    return s.replace(duration=duration, faults=faults or (RotorFault(1, 0.0, onset, kind="total"),),
                     fdd=fdd, reduced_attitude=ftc,
                     body_drag=ftc if drag is None else drag)  # fmt: skip


def test_total_loss_spins_up_to_the_relaxed_hover():
    """Rotor 1 lost at 0.5 s, perfect FDD: the switch fires within 12 ms; 2.5 s later the body
    spins about its z axis at r̄ = κ Σ s_i T_i / γ (19.9 rad/s for LARGE_AM; the spin-up's
    time constant I_zz/γ is 0.41 s) within 0.5 %, the axis within 1.5° of vertical, and the
    hover point holds within 0.2 m all the flight."""
    log = simulate(_hover(3.5, onset=0.5))
    assert log.status == "completed"
    fs, st, t = log.signals["ftc_state"], log.signals["state"], log.t
    k = int(np.argmax(fs[:, 0] > 0.5))
    assert fs[k, 0] == 1.0 and fs[-1, 2] - 0.5 < 0.012
    late = t > 3.0
    r_bar = relaxed_hover(V, 0, fs[-1, 4]).spin
    assert np.mean(st[late, 20]) == pytest.approx(r_bar, rel=5e-3)
    tilt = np.degrees(np.arccos(np.cos(st[late, 3]) * np.cos(st[late, 4])))
    assert tilt.max() < 1.5
    err = np.linalg.norm(st[:, 0:3] - log.signals["reference"][:, 0:3], axis=1)
    assert err.max() < 0.2


def test_fault_within_the_yaw_held_limit_flies_bit_for_bit():
    """A 30 % loss (limit 31.6 %) never switches: with the switch block the flight is the one
    without it, bit for bit (same plant, body drag on in both)."""
    faults = (RotorFault(1, 0.3, 1.0),)
    a = simulate(_hover(2.0, faults=faults, ftc=True))
    b = simulate(_hover(2.0, faults=faults, ftc=False, drag=True))
    assert np.all(a.signals["ftc_state"][:, 0] == 0.0)
    for name in ("state", "rotor_speed", "control"):
        assert np.array_equal(a.signals[name], b.signals[name]), name


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"ftc": {"reduced_attitude": True}}, "needs an FDD"),
        ({"ftc": {"reduced_attitude": True}, "fdd": {"mode": "perfect"},
          "plant": {"body_drag": False}}, "needs [plant] body_drag"),
        ({"ftc": {"landing": "roof"}}, "landing"),
        ({"ftc": {"reduced_atitude": True}}, "did you mean"),
        ({"ftc": {"reduced_attitude": True, "arm_posture": [0.1]}, "fdd": {"mode": "perfect"}},
         "allowed: 2 joint angles"),
        ({"ftc": {"reduced_attitude": True, "arm_posture": [0.0, 9.0]},
          "fdd": {"mode": "perfect"}}, "arm_posture[1] = 9.0 is outside the joint limits"),
        ({"vehicle": "CRAZYFLIE", "ftc": {"arm_posture": [0.0]}}, "CRAZYFLIE has no arm"),
        ({"ftc": {"arm_posture": [0.0, -1.0]}}, "it needs reduced_attitude = true"),
        ({"ftc": {"reduced_attitude": True, "arm_posture": [0.0, -1.0]},
          "fdd": {"mode": "perfect"}, "arm_recovery": {"threshold": 0.8}}, "give one"),
    ],
)  # fmt: skip
def test_bad_ftc_settings_are_one_line_errors(table, message):
    data = {"vehicle": "LARGE_AM", "duration": 2.0,
            "mission": {"waypoints": [[0, 0, 0, 2, 0], [2, 0, 0, 2, 0]]}, **table}  # fmt: skip
    with pytest.raises(ScenarioError, match=message.replace("[", r"\[")) as err:
        scenario_from_mapping(data)
    assert "\n" not in str(err.value)


def test_both_engines_agree_through_the_switch():
    """The fast engine flies the same switch and relaxed hover: the pose, rates and the U the
    mixer used agree with the Drake diagram to 1e-9 through the fault, the switch and the
    spin-up (rotor 1 lost at 0.5 s, 2 s flown)."""
    from aerialftc import engine

    s = _hover(2.0, onset=0.5)
    a, b = simulate(s), engine.fly(s)
    assert a.status == b.status == "completed"
    np.testing.assert_allclose(b.signals["state"][:, 0:12], a.signals["state"][:, 0:12],
                               rtol=0, atol=1e-9)  # fmt: skip
    np.testing.assert_allclose(b.signals["state"][:, 18:21], a.signals["state"][:, 18:21],
                               rtol=0, atol=1e-9)  # fmt: skip
    np.testing.assert_allclose(b.signals["control"], a.signals["control"], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(b.signals["ftc_state"][:, 0:3], a.signals["ftc_state"][:, 0:3])


def test_the_crazyflie_relaxed_hover_in_both_engines():
    """cf-relaxed-hover as shipped (CRAZYFLIE, six-DoF AISMC_ph) with rotor 2 losing 45 % at
    1 s, 6 s flown: the switch 8 ms after the onset (the dwell, weak pair 2 + 4) to the
    four-rotor hover, the same in Drake and the fast engine (pose, rates and the mixer's U to
    1e-8), the tilt under 20° and the position within 0.75 m, and the body spinning up towards
    the closed form's r̄ = 2κ T_max (1 − f̂²) / γ (its time constant I_zz/γ is 2.9 s)."""
    from aerialftc import engine

    s = load_scenario("cf-relaxed-hover").replace(duration=6.0,
                                                  faults=(RotorFault(2, 0.45, 1.0),))  # fmt: skip
    a, b = simulate(s), engine.fly(s)
    assert a.status == b.status == "completed"
    for cols in (slice(0, 12), slice(18, 21)):  # rates of 2 rad/s in the transient: 1e-9 apart
        np.testing.assert_allclose(b.signals["state"][:, cols], a.signals["state"][:, cols],
                                   rtol=0, atol=1e-8)  # fmt: skip
    np.testing.assert_allclose(b.signals["control"], a.signals["control"], rtol=0, atol=1e-8)
    fs, st = a.signals["ftc_state"], a.signals["state"]
    assert fs[-1, 0] == 2.0 and fs[-1, 2] - 1.0 == pytest.approx(0.008, abs=1e-9)
    after = a.t >= 1.0
    tilt = np.degrees(np.arccos(np.cos(st[after, 3]) * np.cos(st[after, 4])))
    assert tilt.max() < 20.0
    err = np.linalg.norm(st[:, 0:3] - a.signals["reference"][:, 0:3], axis=1)
    assert err.max() < 0.75
    # the yaw torque of the hover's thrusts against the drag γ r: r(t) = −r̄ (1 − e^(−t'/τ)),
    # t' from the switch, τ = I_zz/γ (− for the weak pair 2 + 4); 10 %: the transient's thrusts
    # are the hover's only on average (measured 5-7 % short)
    v, f = CRAZYFLIE, 0.55
    r_bar = 2 * (v.c_Q / v.k) * v.k * v.omega_max**2 * (1 - f * f) / v.yaw_drag
    tau = v.I_zz / v.yaw_drag
    for t in (3.0, 4.0, 5.0, 6.0 - 1e-9):
        k = int(np.searchsorted(a.t, t))
        closed = -r_bar * (1.0 - np.exp(-(a.t[k] - fs[-1, 2]) / tau))
        assert st[k, 20] == pytest.approx(closed, rel=0.10)


def _farm(onset=12.0, landing="home"):
    s = load_scenario("farm-coverage")
    return s.replace(faults=(RotorFault(1, 0.0, onset, kind="total"),), reduced_attitude=True,
                     body_drag=True, landing=landing)  # fmt: skip


@pytest.mark.parametrize("landing", ["home", "in_place"])
def test_coverage_mission_lands_after_a_total_loss(landing):
    """farm-coverage, rotor 1 lost at 12 s (climbing out on the first leg), perfect FDD, fast
    engine: the flight ends ``landed`` at the take-off height; home: within 0.1 m of the take-off
    point; in place: within 0.1 m of where the switch found it; at a touchdown speed below
    0.5 m/s (the final sink is 0.25 m/s); the landing fields say when the FDD saw it and when
    the switch fired."""
    from aerialftc import engine
    from aerialftc.diagrams.missions import mission_metrics

    s = _farm(landing=landing)
    log = engine.fly(s)
    assert log.status == "landed"
    m = mission_metrics(log, s)
    land = m["landing"]
    assert land["landed"] and land["mode"] == landing
    assert land["detected_s"] == pytest.approx(12.0) and 12.0 < land["switched_s"] < 12.012
    assert land["touchdown_speed_m_s"] < 0.5
    st = log.signals["state"]
    assert abs(st[-1, 2] - s.mission.waypoints[0, 3]) < 0.01
    if landing == "home":
        assert land["distance_to_home_m"] < 0.1
    else:
        fs = log.signals["ftc_state"][-1]
        start = fs[[FTC_STATE_NAMES.index("start_X"), FTC_STATE_NAMES.index("start_Y")]]
        assert np.linalg.norm(st[-1, 0:2] - start) < 0.1
    assert land["samples_collected"] == m["samples_collected"] == 0


def _held_posture(loss, *, ftc=True, posture=True):
    """am-hover-fault 36 s with the arm held from 24 s at the recovery posture of rotor 2
    (envelope's hold_posture), rotor 2 losing ``loss`` at 24 s, perfect FDD, body drag on."""
    from aerialftc.studies.envelope import hold_posture, posture_angles

    s = load_scenario("am-hover-fault").replace(
        duration=36.0, fdd="perfect", faults=(RotorFault(2, loss, 24.0),),
        reduced_attitude=ftc, body_drag=True)  # fmt: skip
    q = posture_angles(s, (2,), "recovery")
    s = hold_posture(s, q)
    return s.replace(ftc_arm_posture=tuple(q)) if posture and ftc else s


def test_a_held_arm_posture_moves_the_switch_thresholds_with_the_yaw_held_limit():
    """``[ftc] arm_posture``: the thresholds are 1 − L*_i of that posture (the recovery posture
    of rotor 2 lifts rotor 2's yaw-held limit from 30.3 to 34.1 %), so a 32 % loss of rotor 2
    (past the stowed arm's limit, within the posture's) is the sliding-mode controller's, bit
    for bit as without the switch, where with the stowed arm's thresholds it switched 8 ms in
    (and crashed: the relaxed hover of the stowed arm with the arm extended)."""
    from aerialftc import engine

    s = _held_posture(0.32)
    q = np.asarray(s.ftc_arm_posture)
    thr = cached_design_table(V, 0.002, "perfect", s.ftc_arm_posture).thresholds
    want = [1.0 - feasibility_limit(V, [i], yaw="held", arm_q=q).loss for i in range(1, 5)]
    np.testing.assert_allclose(thr[:4], want, rtol=0, atol=1e-15)
    assert thr[1] < 1.0 - 0.32 < switch_thresholds(V)[1]  # the 32 % sits between the two
    a = engine.fly(s)
    b = engine.fly(_held_posture(0.32, ftc=False))
    assert a.status == b.status == "completed"
    assert np.all(a.signals["ftc_state"][:, 0] == 0.0)
    for name in ("state", "rotor_speed", "control"):
        assert np.array_equal(a.signals[name], b.signals[name]), name
    stowed = engine.fly(_held_posture(0.32, posture=False))
    assert np.any(stowed.signals["ftc_state"][:, 0] > 0.5)  # what the posture now avoids


def test_the_arm_is_stowed_at_the_switch_and_the_vehicle_flies_on():
    """The recovery posture of rotor 2 held, rotor 2 lost whole: at the switch the arm moves
    to its stowed posture (min snap, [arm_recovery] move_time 1.5 s; with the posture's own
    relaxed hover a strong rotor saturated and it crashed) and the stowed arm's hover holds the
    hover point within 0.5 m from 3 s after the onset; the arm's reference ends at the stowed
    posture and both engines fly it alike (1e-8 in the pose, as the other switch tests)."""
    from aerialftc import engine
    from aerialftc.studies.envelope import hold_posture

    s = _held_posture(0.0).replace(duration=15.0, faults=(RotorFault(2, 0.0, 10.5, kind="total"),))
    s = hold_posture(s, s.ftc_arm_posture)  # held from 10 s (2/3 of the flight)
    a, b = engine.fly(s), simulate(s)
    assert a.status == b.status == "completed"
    rec = a.signals["recovery_state"]
    k = int(np.argmax(rec[:, 0] > 0.5))
    switched = a.t[np.argmax(a.signals["ftc_state"][:, 0] > 0.5)]
    assert 0.0 < a.t[k] - switched <= 0.0021  # the stow starts at the instant after the switch
    np.testing.assert_allclose(a.signals["joint_reference"][-1, :2], V.arm.stowed, atol=1e-12)
    err = np.linalg.norm(a.signals["state"][:, 0:3] - a.signals["reference"][:, 0:3], axis=1)
    assert err[a.t >= 13.5].max() < 0.5
    d = a.signals["state"][:, 0:6] - b.signals["state"][:, 0:6]
    d[:, 5] = np.angle(np.exp(1j * d[:, 5]))
    assert np.abs(d).max() < 1e-8


def test_an_arm_posture_round_trips_through_the_scenario_file(tmp_path):
    s = _held_posture(0.3)
    path = tmp_path / "s.toml"
    path.write_text(s.to_toml())
    assert load_scenario(path).ftc_arm_posture == s.ftc_arm_posture


def test_the_recovery_then_the_stow_in_both_engines():
    """``[arm_recovery]`` under the switch: a 25 % loss of rotor 2 at 5 s (within its limit)
    moves the arm to rotor 2's recovery posture (8.2), the total loss at 9 s switches, and
    the arm then returns from that posture to the stowed one (ArmRecovery then ArmStow in the
    diagram; the fast engine's recovery-then-stow slot): stowed 1.5 s after the switch, the
    hover point held within 0.1 m from 3 s after the loss, the engines within 1e-8 m and rad of
    each other and their joint references and recovery states equal."""
    from aerialftc import engine
    from aerialftc.systems.arm_recovery import ArmRecoverySpec
    from aerialftc.systems.feasibility import recovery_posture

    s = load_scenario("am-hover-fault").replace(
        duration=14.0, fdd="perfect", reduced_attitude=True, body_drag=True,
        faults=(RotorFault(2, 0.25, 5.0), RotorFault(2, 0.0, 9.0, kind="total")),
        arm_recovery=ArmRecoverySpec(0.9, 1.5))  # fmt: skip
    a, b = engine.fly(s), simulate(s)
    assert a.status == b.status == "completed"
    d = a.signals["state"][:, :6] - b.signals["state"][:, :6]
    d[:, 5] = np.angle(np.exp(1j * d[:, 5]))
    assert np.abs(d).max() < 1e-8
    for name in ("joint_reference", "recovery_state"):
        np.testing.assert_array_equal(a.signals[name], b.signals[name])
    jref, t = a.signals["joint_reference"], a.t
    q2 = recovery_posture(V, (2,))[0]
    np.testing.assert_allclose(jref[np.searchsorted(t, 8.9), :2], q2, atol=1e-12)
    t_switch = a.signals["ftc_state"][-1, list(FTC_STATE_NAMES).index("t_switch")]
    assert 9.0 < t_switch < 9.02
    after = t >= t_switch + 1.5 + 0.01
    np.testing.assert_allclose(jref[after, :2], np.broadcast_to(V.arm.stowed, (after.sum(), 2)),
                               atol=1e-12)  # fmt: skip
    late = t >= 12.0
    err = np.linalg.norm(a.signals["state"][late, :3] - a.signals["reference"][late, :3], axis=1)
    assert err.max() < 0.1
