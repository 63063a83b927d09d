"""A neural-FDD model is refused at load, in one line, when it would fly on numbers it was never
trained on: features other than the vehicle's, in another order, or a NaN/inf weight (the
shipped models, no PyTorch needed)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from aerialftc.cli import main
from aerialftc.fdd.data import feature_names
from aerialftc.fdd.system import check_features, load_model, shipped_model_path
from aerialftc.vehicles import CRAZYFLIE, CRAZYFLIE_AM


@pytest.fixture(scope="module")
def shipped():
    return load_model(shipped_model_path(CRAZYFLIE), expected_vehicle=CRAZYFLIE)


def test_the_shipped_models_take_their_vehicles_features():
    for v in (CRAZYFLIE, CRAZYFLIE_AM):
        model = load_model(shipped_model_path(v), expected_vehicle=v.name)  # by name as well
        assert model.feature_names == feature_names(v)


def test_reversed_or_swapped_feature_names_are_refused(shipped, tmp_path):
    names = shipped.feature_names
    swapped = (names[1], names[0], *names[2:])  # roll and pitch exchanged
    for bad, where in ((names[::-1], "feature 0 as 'U4'"), (swapped, "feature 0 as 'pitch'")):
        path = dataclasses.replace(shipped, feature_names=bad).save(tmp_path / "bad.npz")
        load_model(path)  # without a vehicle the file itself is sound
        with pytest.raises(ValueError, match=where + ", but CRAZYFLIE feeds 'roll' there"):
            load_model(path, expected_vehicle=CRAZYFLIE)
    with pytest.raises(ValueError, match="takes 14 features, the vehicle gives 16"):
        check_features(shipped, CRAZYFLIE_AM)


def _with(path, out, key, value):
    """A copy of the model file ``path`` at ``out`` with one entry of array ``key`` set."""
    with np.load(path, allow_pickle=False) as d:
        arrays = {k: d[k].copy() for k in d.files}
    arrays[key].flat[0] = value
    with open(out, "wb") as f:
        np.savez(f, **arrays)
    return out


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("key", ["r3.W1", "r3.b0", "r1.x_gain", "r4.y_offset"])
def test_a_non_finite_array_is_refused_naming_the_file_and_the_array(tmp_path, value, key):
    path = _with(shipped_model_path(CRAZYFLIE), tmp_path / "nonfinite.npz", key, value)
    with pytest.raises(ValueError) as err:
        load_model(path, expected_vehicle=CRAZYFLIE)
    assert str(err.value) == (
        f"FDD model file {path}: array {key!r} holds {value} (weights, biases and scalings "
        "must be finite)"
    )


@pytest.mark.parametrize("engine", ["drake", "fast"])
def test_fly_with_such_a_model_exits_2_in_one_line(shipped, tmp_path, capsys, engine):
    rev = dataclasses.replace(shipped, feature_names=shipped.feature_names[::-1])
    rev = rev.save(tmp_path / "reversed.npz")
    nan = _with(shipped_model_path(CRAZYFLIE), tmp_path / "nan.npz", "r2.W0", np.nan)
    for path, message in ((rev, "takes feature 0 as 'U4'"), (nan, "array 'r2.W0' holds nan")):
        out = tmp_path / "run"
        argv = ["fly", "cf-hover-fault", "--fdd", "nn", "--fdd-model", str(path), "--engine"]
        assert main([*argv, engine, "--duration", "0.2", "--quiet", "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0] and str(path) in err[0], err
        assert not out.exists()
