"""The replay's geometry without a browser: the heading vane's angle, the replay window and the
chase view's first pose."""

import numpy as np
import pytest

from aerialftc.diagrams.flight import FlightLog
from aerialftc.diagrams.visual import (
    CHASE_DIRECTION,
    chase_pose,
    heading,
    marker_geometry,
    replay_window,
)
from aerialftc.scenario import load_scenario


def test_heading_is_the_yaw_at_any_roll_and_pitch_short_of_vertical():
    """Eq 2.11's first column is (cψ cθ, sψ cθ, sθ): the body's x axis projected on the ground
    points along ψ whatever φ, for |θ| < π/2 (to rounding)."""
    rng = np.random.default_rng(3)
    n = 200
    pose = np.zeros((n, 6))
    pose[:, 3] = rng.uniform(-np.pi, np.pi, n)  # roll: any
    pose[:, 4] = rng.uniform(-1.5, 1.5, n)  # pitch: short of ±π/2
    pose[:, 5] = rng.uniform(-3 * np.pi, 3 * np.pi, n)  # yaw: several turns
    want = np.angle(np.exp(1j * pose[:, 5]))
    np.testing.assert_allclose(np.angle(np.exp(1j * (heading(pose) - want))), 0.0, atol=1e-12)
    pose[5, 3] = np.nan
    psi = heading(pose)
    assert np.isnan(psi[5]) and np.isfinite(np.delete(psi, 5)).all()


def _log(t):
    state = np.zeros((len(t), 21))
    state[:, 0] = t  # X = t m
    state[:, 2] = 2.0
    return FlightLog(t=t, signals={"state": state}, status="completed", message="",
                     sim_time_s=float(t[-1]), wall_time_s=0.0)  # fmt: skip


def test_replay_window_keeps_the_samples_inside_and_refuses_an_empty_one():
    log = _log(np.arange(0.0, 10.001, 0.5))
    np.testing.assert_array_equal(replay_window(log, 2.0, 3.0), [4, 5, 6])
    assert len(replay_window(log, None, None)) == 21
    np.testing.assert_array_equal(replay_window(log, 9.6, None), [20])
    for start, stop in ((10.5, None), (None, -0.1), (6.0, 5.0)):
        with pytest.raises(ValueError, match="holds no sample of the flight"):
            replay_window(log, start, stop)


def test_chase_starts_on_the_windows_first_pose_at_the_chase_distance():
    scenario = load_scenario("am-hover-fault")
    log = _log(np.arange(0.0, 10.001, 0.5))
    target, eye = chase_pose(scenario, log, start=3.2)
    np.testing.assert_allclose(target, [3.5, 0.0, 2.0])  # the sample at 3.5 s
    chase = marker_geometry(scenario, log)[2]
    np.testing.assert_allclose(eye - target, chase * CHASE_DIRECTION, atol=1e-12)
