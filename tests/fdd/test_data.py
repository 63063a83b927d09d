"""Tests of the FDD features, the commanded control and the flight datasets."""

import numpy as np
import pytest

from aerialftc.fdd.data import (
    ACCEL_COLUMNS,
    CONTROL_COLUMNS,
    FddDataset,
    commanded_control,
    fdd_features,
    feature_names,
)
from aerialftc.fdd.generate import generate_dataset, random_flight
from aerialftc.scenario import load_scenario
from aerialftc.systems.rotors import mixer_matrix
from aerialftc.vehicles import CRAZYFLIE, LARGE_AM


def test_feature_layout_follows_section_3_2_3():
    assert len(feature_names(LARGE_AM)) == 14 + 4  # 2-DoF arm: q1, q2 and their rates
    assert len(feature_names(CRAZYFLIE)) == 14
    state = np.arange(21.0)
    x = fdd_features(state, [100.0, 101.0, 102.0, 103.0], [200.0, 201.0, 202.0, 203.0])
    names = feature_names(LARGE_AM)
    # φ, θ, ψ at 3..5, rates 9..11, accelerations 15..17, Z̈ at 14 (frames.py layout)
    expect = [3, 4, 5, 9, 10, 11, 15, 16, 17, 14, 100, 101, 102, 103, 200, 201, 202, 203]
    np.testing.assert_array_equal(x, expect)
    assert [names[c] for c in ACCEL_COLUMNS] == ["Z_acc", "roll_acc", "pitch_acc", "yaw_acc"]
    assert names[CONTROL_COLUMNS] == ("U1", "U2", "U3", "U4")
    batch = fdd_features(np.tile(state, (3, 1)), np.zeros((3, 4)), np.zeros((3, 4)))
    assert batch.shape == (3, 18)


def test_commanded_control_is_eq_3_1_compensation():
    v = LARGE_AM
    M = mixer_matrix(v)
    w2 = np.full(4, v.hover_omega**2) * np.array([1.0, 1.05, 0.97, 1.02])
    U = M @ w2
    scale = 1e-12 * np.abs(U).max()  # U3 is 0 in exact arithmetic: round-off only
    np.testing.assert_allclose(commanded_control(U, v), U, rtol=1e-12, atol=scale)  # f̂ = 1
    f_hat = np.array([1.0, 0.9, 1.0, 1.0])
    # ω_i -> ω_i / f̂_i (eq 3.1): U_cmd = M diag(1/f̂²) M⁻¹ U, below the speed limit here
    np.testing.assert_allclose(
        commanded_control(U, v, f_hat), M @ (w2 / f_hat**2), rtol=1e-12, atol=scale
    )


def test_random_flight_is_valid_and_seeded():
    base = load_scenario("sample-mission")
    a = random_flight(base, np.random.default_rng(3), duration=3.0, max_loss=0.3)
    b = random_flight(base, np.random.default_rng(3), duration=3.0, max_loss=0.3)
    assert a.to_toml() == b.to_toml()
    (f,) = a.faults
    assert 1 <= f.rotor <= 4 and 0 <= f.loss <= 0.3 and 0.6 <= f.t <= 2.1
    assert a.duration == 3.0 and a.fdd == "none"
    assert random_flight(base, np.random.default_rng(3), fault_free=True).faults == ()
    with pytest.raises(ValueError, match="max_loss"):
        random_flight(base, np.random.default_rng(0), max_loss=1.5)


def test_tiny_dataset_round_trip_and_control_shift(tmp_path):
    base = load_scenario("sample-mission")
    data = generate_dataset(base, 2, seed=9, duration=1.5, stride=5, fault_free=1)
    assert data.n_flights == 2 and data.X.shape[1] == 18
    assert data.fault_rotor[1] == 0 and np.isinf(data.fault_t[1])
    # targets are f_e of the fault schedule: the faulty rotor drops by `loss` after t
    rows = data.flight_rows(0)
    r, loss, t_f = data.fault_rotor[0], data.fault_loss[0], data.fault_t[0]
    expect = np.where(data.t[rows] >= t_f, 1.0 - loss, 1.0)
    np.testing.assert_allclose(data.Y[rows, r - 1], expect, atol=1e-12)
    np.testing.assert_allclose(data.Y[data.flight_rows(1)], 1.0)
    path = data.save(tmp_path / "d.npz")
    back = FddDataset.load(path)
    np.testing.assert_array_equal(back.X, data.X)
    assert back.seeds == (9000, 9001)
    assert back.scenario(0).faults == data.scenario(0).faults
    raw = path.read_bytes()
    (tmp_path / "cut.npz").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match="corrupt or unreadable"):
        FddDataset.load(tmp_path / "cut.npz")
    with pytest.raises(ValueError, match="not found"):
        FddDataset.load(tmp_path / "missing.npz")
