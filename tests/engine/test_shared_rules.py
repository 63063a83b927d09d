"""What the two engines share by construction: the monitor's kernel, the duration rule and the
fast engine's named arguments; and their agreement off the shipped step, period and grid."""

import numpy as np
import pytest

from aerialftc import engine
from aerialftc.diagrams.flight import simulate
from aerialftc.engine.step import FlightArrays, fly_batch
from aerialftc.scenario import load_scenario
from aerialftc.systems.monitor import (
    COS_MAX_TILT,
    CRASH_DEPTH,
    STATUS_NAMES,
    flight_end,
    plant_state_status,
    plant_steps,
)


def _plant_state(roll=0.0, pitch=0.0, yaw=0.0, z=1.0, n_arm=0):
    """A MultibodyPlant state vector (quaternion w, x, y, z; position; arm; ω; v; arm rates) at
    the right-handed ZYX angles given."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    q = [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
         cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]  # fmt: skip
    return np.r_[q, 0.0, 0.0, z, np.zeros(n_arm), np.zeros(6), np.zeros(n_arm)]


@pytest.mark.parametrize("n_arm", [0, 2])
def test_the_monitor_tilt_is_the_body_z_axis_angle(n_arm):
    # cos(tilt) = cos φ cos θ (R₃₃ of ZYX): 80° is the limit, whatever the yaw
    for roll, pitch in ((79.9, 0), (0, 79.9), (60, 60.0), (45, 70.0)):
        phi, theta = np.deg2rad(roll), np.deg2rad(pitch)
        expected = 3 if np.cos(phi) * np.cos(theta) < np.cos(np.deg2rad(80)) else 0
        x = _plant_state(phi, theta, yaw=2.0, n_arm=n_arm)
        assert plant_state_status(x, CRASH_DEPTH, COS_MAX_TILT) == expected, (roll, pitch)
    assert plant_state_status(_plant_state(np.deg2rad(80.1)), CRASH_DEPTH, COS_MAX_TILT) == 3
    x = _plant_state(np.pi, 0.0, n_arm=n_arm)  # upside down
    assert plant_state_status(x, CRASH_DEPTH, COS_MAX_TILT) == 3


def test_the_monitor_crash_and_non_finite_codes():
    assert plant_state_status(_plant_state(z=-CRASH_DEPTH + 1e-9), CRASH_DEPTH, COS_MAX_TILT) == 0
    assert plant_state_status(_plant_state(z=-CRASH_DEPTH - 1e-9), CRASH_DEPTH, COS_MAX_TILT) == 2
    for i in range(17):  # any entry, arm rates included
        x = _plant_state(n_arm=2)
        x[i] = np.nan
        assert plant_state_status(x, CRASH_DEPTH, COS_MAX_TILT) == 1, i
    assert [STATUS_NAMES[c] for c in range(4)] == ["completed", "diverged", "crashed", "diverged"]


def test_the_duration_rule():
    assert plant_steps(0.3, 0.001) == 300  # 0.3 / 0.001 = 299.99999999999994
    assert plant_steps(0.3015, 0.001) == 301  # off the grid: the step before it
    assert plant_steps(0.3025, 0.001) == 302  # (int(round(...)) rounded 302.5 to 302, 301.5 up)
    assert plant_steps(382.7, 0.001) == 382700
    assert flight_end(0.3015, 0.001) == pytest.approx(0.301, abs=1e-15)
    assert flight_end(0.3015, 0.0) == 0.3015  # a continuous plant flies to the duration


@pytest.mark.parametrize("duration", [0.3015, 0.3025, 0.3039])
def test_an_off_grid_duration_is_the_same_flight_in_both_engines(duration):
    sc = load_scenario("quad-tuning").replace(duration=duration)
    fast, drake = engine.fly(sc), simulate(sc)
    assert fast.status == drake.status == "completed"
    n = plant_steps(duration, 0.001) // 2 + 1  # control instants up to the last plant step
    assert fast.t.size == drake.t.size == n
    assert fast.sim_time_s == pytest.approx(drake.sim_time_s, abs=1e-12)
    assert drake.sim_time_s == pytest.approx(flight_end(duration, 0.001), abs=1e-12)
    a, b = fast.signals["state"][:, :12], drake.signals["state"][:, :12]
    assert np.max(np.abs(a - b)) < 1e-9


@pytest.mark.parametrize(("time_step", "period"), [(0.0005, 0.002), (0.002, 0.004), (0.001, 0.001)])
def test_both_engines_agree_at_other_steps_and_periods(time_step, period):
    sc = load_scenario("quad-tuning").replace(duration=1.2, time_step=time_step,
                                              control_period=period)  # fmt: skip
    fast, drake = engine.fly(sc), simulate(sc)
    assert fast.status == drake.status
    ratio = round(period / time_step)
    assert fast.t.size == drake.t.size == plant_steps(1.2, time_step) // ratio + 1
    for name in ("control", "control_actual", "sliding_surface"):
        a, b = fast.signals[name], drake.signals[name]
        scale = np.max(np.abs(b), axis=0) + 1e-12
        assert np.max(np.abs(a - b) / scale) < 1e-9, name
    a, b = fast.signals["state"][:, :12], drake.signals["state"][:, :12]
    assert np.max(np.abs(a - b)) < 1e-9


def test_the_fast_engine_arguments_are_named(monkeypatch):
    from aerialftc.engine import population
    from aerialftc.scenario import resolve_gains

    with pytest.raises(TypeError, match="kq"):
        FlightArrays(kq=np.zeros(0))  # a misspelt name is refused before anything flies
    seen = {}

    def capture(n, arrays):  # the record simulate_population builds, flown as it is
        seen["arrays"] = arrays
        fly_batch(n, arrays)

    monkeypatch.setattr(population, "fly_batch", capture)
    sc = load_scenario("quad-tuning").replace(duration=0.02)
    gains = resolve_gains(sc)
    r = engine.simulate_population(sc, gains)
    assert r.status.tolist() == ["completed"]
    a = seen["arrays"]
    assert a.M.shape == a.Minv.shape == (4, 4)
    np.testing.assert_allclose(a.M @ a.Minv, np.eye(4), atol=1e-9)
    # one row too few for its particles is refused before the kernel reads past it
    with pytest.raises(ValueError, match="sim_time has 0 rows for 1 particles"):
        fly_batch(1, a._replace(sim_time=a.sim_time[:0]))
    with pytest.raises(TypeError, match="FlightArrays"):
        fly_batch(1, tuple(a))


def test_the_schedule_cache_is_keyed_by_content_not_by_the_vehicle_name():
    import dataclasses

    from aerialftc.engine import population
    from aerialftc.engine.population import _schedule

    sc = load_scenario("am-tuning").replace(duration=0.5)  # CLIK: the EE path of the links
    v = sc.vehicle
    arm = dataclasses.replace(v.arm, link_lengths=(0.07, 0.13))  # same name, longer links
    other = sc.replace(vehicle=dataclasses.replace(v, arm=arm))
    assert other.to_toml() == sc.to_toml()  # what the cache was keyed by
    ee_a, ee_b = _schedule(sc)[8].copy(), _schedule(other)[8].copy()
    assert np.max(np.abs(ee_a - ee_b)) > 1e-3
    population._SCHEDULES.clear()
    np.testing.assert_array_equal(_schedule(other)[8], ee_b)  # what a fresh cache computes


def test_the_neural_fdd_cache_reloads_a_rewritten_model(tmp_path):
    import shutil

    from aerialftc.engine.population import _neural_net
    from aerialftc.fdd.system import shipped_model_path

    sc = load_scenario("am-hover-fault")
    path = tmp_path / "model.npz"
    shutil.copy(shipped_model_path(sc.vehicle), path)
    sc = sc.replace(fdd="nn", fdd_model=str(path))
    first = _neural_net(sc)[0][0].copy()  # the dense weights
    with np.load(path) as d:
        arrays = {k: d[k] for k in d.files}
    for k in arrays:
        if ".W" in k:
            arrays[k] = 0.5 * arrays[k]
    np.savez(path, **arrays)  # the same path, other weights
    second = _neural_net(sc)[0][0]
    np.testing.assert_allclose(second, 0.5 * first, rtol=1e-15)
