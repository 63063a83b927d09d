"""The FDD-triggered arm recovery (aerialftc.systems.arm_recovery): its kernels against closed
forms, its trigger in a Drake flight, and the fast engine against the diagram."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from aerialftc import engine
from aerialftc.cli import main
from aerialftc.diagrams.flight import simulate
from aerialftc.diagrams.missions import mission_metrics
from aerialftc.scenario import ScenarioError, load_scenario, scenario_from_mapping
from aerialftc.systems.arm_recovery import (
    ArmRecoverySpec,
    blend_coefficients,
    initial_state,
    recovery_output_into,
    recovery_update_into,
)
from aerialftc.systems.faults import RotorFault
from aerialftc.systems.feasibility import centre_of_mass, recovery_posture, recovery_posture_table
from aerialftc.vehicles import LARGE_AM


def _hover(duration=3.0, *, onset=1.0, loss=0.3, fdd="perfect", **recovery):
    """am-hover-fault cut to ``duration`` s: rotor 1 losing ``loss`` at ``onset``, with the
    arm recovery of ``recovery`` (none given: off)."""
    spec = ArmRecoverySpec(**recovery) if recovery else ArmRecoverySpec()
    return load_scenario("am-hover-fault").replace(
        duration=duration, faults=(RotorFault(1, loss, onset),), fdd=fdd, arm_recovery=spec)


def test_the_move_is_the_rest_to_rest_min_snap_profile():
    """s(0) = 0, s(1) = 1, s(1/2) = 1/2, s'(1/2) = 35/16 (the largest rate of 35τ⁴ − 84τ⁵ +
    70τ⁶ − 20τ⁷), monotone, so every q(t) lies between the two postures (within the limits)."""
    c = blend_coefficients()
    np.testing.assert_allclose(c, [0, 0, 0, 0, 35, -84, 70, -20], atol=1e-9)
    n, T = 2, 2.0
    q_from, q_to = np.array([1.0, -2.0]), np.array([0.0, 0.5])
    state = initial_state(n)
    state[0], state[2], state[3:5], state[5:7] = 1.0, 3.0, q_from, q_to
    out, q = np.empty(4), []
    for t in np.linspace(2.0, 6.0, 401):
        recovery_output_into(state, t, np.full(4, np.nan), c, T, out)
        q.append(out.copy())
    q = np.array(q)
    np.testing.assert_allclose(q[0, :2], q_from, atol=0)  # before the start: q_from
    np.testing.assert_allclose(q[-1], np.r_[q_to, 0, 0], atol=1e-12)  # after: q_to, at rest
    mid = np.argmin(np.abs(np.linspace(2.0, 6.0, 401) - 4.0))
    np.testing.assert_allclose(q[mid, :2], 0.5 * (q_from + q_to), atol=1e-12)
    np.testing.assert_allclose(q[mid, 2:], 35 / 16 * (q_to - q_from) / T, atol=1e-12)
    assert np.all(np.diff(q[:, 0]) <= 0) and np.all(np.diff(q[:, 1]) >= 0)


def test_the_update_latches_the_diagnosed_rotors_and_waits_for_a_sampling_window():
    postures = np.asarray(recovery_posture_table(LARGE_AM))
    c, n = blend_coefficients(), 2
    windows = np.array([[1.0, 2.0], [2.6, 4.0]])
    ref = np.array([0.3, -0.4, 0.1, 0.0])
    state, new, scratch = initial_state(n), np.empty(7), np.empty(4)

    def step(t, est):
        recovery_update_into(state, t, np.asarray(est, float), 0.8, ref, windows, postures, c,
                             1.0, new, scratch)  # fmt: skip
        state[:] = new

    step(0.5, [0.81, 1, 1, 1])  # above the threshold: nothing
    assert not state.any()
    step(1.2, [0.5, 1, 1, 1])  # diagnosed inside the sampling window: waits
    assert state[1] == 1 and state[0] == 0
    step(1.998, [0.9, 1, 1, 1])  # estimate back above: still diagnosed (latched), still waiting
    assert state[1] == 1 and state[0] == 0
    step(2.0, [0.9, 1, 1, 1])  # the window has ended: the move starts from the reference
    assert state[0] == 1 and state[2] == 2.0
    np.testing.assert_array_equal(state[3:5], ref[:2])
    np.testing.assert_array_equal(state[5:7], postures[1])
    out = np.empty(4)
    recovery_output_into(state, 2.5, ref, c, 1.0, out)
    step(2.5, [0.9, 1, 0.2, 1])  # rotor 3 as well: re-planned from where the arm is
    assert state[0] == state[1] == 1 | 4 and state[2] == 2.5
    np.testing.assert_array_equal(state[3:5], out[:2])
    np.testing.assert_array_equal(state[5:7], postures[5])
    recovery_output_into(state, 3.0, ref, c, 1.0, out)
    step(3.0, [0.9, 0.3, 0.2, 1])  # rotor 2 inside the later window: the cycle is given up
    assert state[0] == state[1] == 1 | 2 | 4 and state[2] == 3.0
    np.testing.assert_array_equal(state[3:5], out[:2])
    # the table is recovery_posture of each set
    np.testing.assert_allclose(postures[5], recovery_posture(LARGE_AM, [1, 3])[0], atol=0)


@pytest.mark.parametrize("delay", [0.0, 0.05])
def test_the_perfect_fdd_triggers_the_move_at_its_detection_time(delay):
    """Rotor 1 loses 30 % at 1 s, the perfect FDD reports it ``delay`` s later: the arm's
    reference is the mission's (the off flight's, bit for bit) until onset + delay, the move
    starts within one control period of it, and ends on recovery_posture((1,)) (1e-9); the
    servo holds the arm there to its gravity offset, the centre of mass shifted back."""
    s = _hover(threshold=0.8, move_time=1.0).replace(fdd_delay=delay)
    off = _hover().replace(fdd_delay=delay)
    log, ref = simulate(s), simulate(off)
    assert log.status == ref.status == "completed"
    rec = log.signals["recovery_state"]
    started = np.flatnonzero(rec[:, 0] > 0)
    t_start = rec[started[0], 2]
    assert 1.0 + delay <= t_start < 1.0 + delay + s.control_period
    before = log.t <= t_start
    for name in ("joint_reference", "arm_state", "state", "control"):
        np.testing.assert_array_equal(log.signals[name][before], ref.signals[name][before],
                                      err_msg=name)  # fmt: skip
    q_rec = recovery_posture(LARGE_AM, (1,))[0]
    np.testing.assert_allclose(log.signals["joint_reference"][-1], np.r_[q_rec, 0, 0], atol=1e-9)
    summary = mission_metrics(log, s)["arm_recovery"]  # what summary.json records
    assert summary["moved_at_s"] == t_start and summary["rotors"] == summary["diagnosed"] == [1]
    assert mission_metrics(ref, off) == {}
    q_end = log.signals["arm_state"][-1, :2]
    np.testing.assert_allclose(q_end, q_rec, atol=0.06)  # the PD servo's sag under gravity
    c_end = centre_of_mass(LARGE_AM, np.clip(q_end, LARGE_AM.arm.joint_lower,
                                             LARGE_AM.arm.joint_upper))  # fmt: skip
    # 8.6 mm further back than stowed, away from the front rotor 1
    assert c_end[0] == pytest.approx(centre_of_mass(LARGE_AM, q_rec)[0], abs=2e-4)
    assert c_end[0] < centre_of_mass(LARGE_AM)[0] - 0.008


def test_the_engine_agrees_with_the_diagram_perfect_fdd_noise_and_a_sampling_window():
    """sample-mission cut to 3 s (an arm cycle 0.5-2.5 s), rotor 3 at 70 % from 1.5 s, the
    perfect FDD with delay and noise: diagnosed inside the cycle, the move waits for its end
    (2.5 s) in both engines; every logged arm and flight signal agrees to 1e-9."""
    from tests.engine.test_arm import _compare, _short_sample_mission

    s = _short_sample_mission(delay=0.02, noise=0.01)
    s = s.replace(faults=(RotorFault(3, 0.3, 1.5),),
                  arm_recovery=ArmRecoverySpec(threshold=0.8, move_time=0.4))  # fmt: skip
    lf, ld = engine.fly(s), simulate(s)
    _compare(lf, ld, ("arm_state", "joint_reference", "recovery_state", "control",
                      "rotor_speed"), 1e-9)  # fmt: skip
    rec = ld.signals["recovery_state"]
    assert rec[-1, 0] == 4  # rotor 3 alone
    assert rec[-1, 2] == pytest.approx(2.5, abs=s.control_period)  # after the cycle
    np.testing.assert_allclose(ld.signals["joint_reference"][-1, :2],
                               recovery_posture(LARGE_AM, (3,))[0], atol=1e-9)  # fmt: skip


def test_the_engine_agrees_with_the_diagram_neural_fdd():
    """The shipped neural FDD of LARGE_AM triggers the move in both engines alike (1e-9)."""
    from tests.engine.test_arm import _compare

    s = _hover(3.0, fdd="nn", threshold=0.85, move_time=1.0)
    lf, ld = engine.fly(s), simulate(s)
    _compare(lf, ld, ("arm_state", "joint_reference", "recovery_state", "control",
                      "effectiveness_estimate"), 1e-9)  # fmt: skip
    assert ld.signals["recovery_state"][-1, 0] > 0  # it did fire


@pytest.mark.parametrize("text, needle", [
    ("threshold = 1.5", "[arm_recovery] threshold"),
    ("threshold = 0.0", "[arm_recovery] threshold"),
    ("threshold = 0.8\nmove_time = -1.0", "[arm_recovery] move_time"),
    ("treshold = 0.8", "treshold"),
    ("move_time = 2.0", "[arm_recovery] move_time given without threshold"),
])  # fmt: skip
def test_bad_arm_recovery_input_is_one_line_exit_2(tmp_path, capsys, text, needle):
    path = tmp_path / "bad.toml"
    base = load_scenario("am-hover-fault").replace(fdd="perfect").to_toml()
    path.write_text(base + "\n[arm_recovery]\n" + text + "\n")
    rc = main(["fly", str(path), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_arm_recovery_needs_an_fdd_and_an_arm():
    with pytest.raises(ScenarioError, match=r"\[arm_recovery\] threshold needs an FDD"):
        _hover(fdd="none", threshold=0.8)
    with pytest.raises(ScenarioError, match="has no arm"):
        load_scenario("quad-tuning").replace(fdd="perfect", arm_recovery=ArmRecoverySpec(0.8))
    with pytest.raises(ValueError, match="arm_recovery.threshold"):
        ArmRecoverySpec(1.0)
    s = _hover(threshold=0.7, move_time=2.0)
    back = scenario_from_mapping(tomllib.loads(s.to_toml()))
    assert back.arm_recovery == ArmRecoverySpec(0.7, 2.0)
    assert "[arm_recovery]" not in _hover().to_toml()  # off: today's resolved scenario


def test_the_crazyflie_structure_moves_its_one_joint_after_the_sampling_cycle():
    """cfam-hover-fault (CRAZYFLIE_AM, firmware structure): a 10 % PWM cut on R4 at 7 s, the
    perfect FDD reporting 0.9 < 0.95 inside the arm cycle of 6-10 s: the move starts at 10 s,
    when the cycle ends, and ends on recovery_posture((4,)) (the joint at its lower limit).
    The fast engine flies the same rule as the diagram on tests/engine/test_crazyflie's 4 s
    cut (R4 at 90 % from 2 s inside the cycle of 1-3 s: the move at 3 s; every common signal
    at that test's tolerance)."""
    from tests.engine.test_crazyflie import _assert_signals_agree, _cut

    recovery = ArmRecoverySpec(0.95, 1.0)
    s = load_scenario("cfam-hover-fault").replace(
        duration=12.0, faults=(RotorFault(4, 0.1, 7.0),), fdd="perfect", arm_recovery=recovery)
    cut = _cut("cfam-hover-fault", moving=True, fdd="perfect").replace(arm_recovery=recovery)
    fast, drake = engine.fly(cut), simulate(cut)
    _assert_signals_agree(fast, drake)
    assert drake.signals["recovery_state"][-1, 2] == pytest.approx(3.0, abs=1e-9)
    log = simulate(s)
    assert log.status == "completed"
    rec = log.signals["recovery_state"]
    assert rec[-1, 0] == rec[-1, 1] == 8  # rotor 4
    assert rec[-1, 2] == pytest.approx(10.0, abs=1e-9)
    q = recovery_posture(s.vehicle, (4,))[0]
    np.testing.assert_allclose(q, s.vehicle.arm.joint_lower, atol=1e-9)
    np.testing.assert_allclose(log.signals["joint_reference"][-1], np.r_[q, 0.0], atol=1e-9)


def test_the_engine_agrees_with_the_diagram_behind_clik():
    """am-tuning cut to 3 s (an EE cycle through CLIK, 0.5-2.5 s), rotor 2 at 70 % from
    0.2 s, the perfect FDD: the arm moves at 0.2 s, before the cycle, and holds the posture
    through it (the cycle is given up: CLIK runs on unread); both engines alike (1e-9)."""
    from tests.engine.test_arm import _compare, _short_am_tuning

    s = _short_am_tuning().replace(faults=(RotorFault(2, 0.3, 0.2),), fdd="perfect",
                                   arm_recovery=ArmRecoverySpec(0.9, 0.5))  # fmt: skip
    lf, ld = engine.fly(s), simulate(s)
    _compare(lf, ld, ("arm_state", "joint_reference", "recovery_state", "ee_reference",
                      "ee_position", "control"), 1e-9)  # fmt: skip
    rec = ld.signals["recovery_state"]
    assert rec[-1, 0] == 2 and rec[-1, 2] == pytest.approx(0.2, abs=1e-9)
    q = recovery_posture(LARGE_AM, (2,))[0]
    held = ld.t >= 0.7  # the move is over
    np.testing.assert_allclose(ld.signals["joint_reference"][held, :2],
                               np.broadcast_to(q, (held.sum(), 2)), atol=1e-9)  # fmt: skip
