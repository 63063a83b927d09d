"""Wind in the Drake diagram: the drag reaches the airframe and the controller balances it."""

import numpy as np
import pytest

from aerialftc.diagrams.flight import simulate
from aerialftc.frames import rotation_body_to_world
from aerialftc.scenario import ScenarioError, load_scenario, scenario_from_mapping
from aerialftc.systems.wind import wind_drag

HOVER = {
    "vehicle": "CRAZYFLIE",
    "duration": 6.0,
    "controller": {"name": "ISMC_h"},
    "mission": {"waypoints": [[0.0, 0.0, 0.0, 1.0, 0.0], [6.0, 0.0, 0.0, 1.0, 0.0]]},
}


FIRMWARE = {  # the Crazyflie firmware structure of Ch 7 (Fig 7.2), Table 7.2 gains
    "controller": {"name": "ISMC_h", "structure": "crazyflie", "preset": "table7.2/ISMC_h"},
    "plant": {"time_step": 0.001},
}


@pytest.mark.parametrize(
    "extra, W, hold",
    [({"vehicle": "LARGE_AM"}, 3.0, 0.005), (FIRMWARE, 2.0, 0.01)],
    ids=["large_am", "crazyflie_firmware"],
)
def test_steady_wind_is_balanced_by_a_tilt(extra, W, hold):
    """LARGE_AM in a steady 3 m/s wind along X (and the Crazyflie in its firmware structure in
    2 m/s): at rest it leans into the wind (nose up, the thesis's positive pitch) by
    tan θ = ½ ρ (C_d A)_x W² / (m g) (small angle: the body-z drag of the tilted vehicle is
    second order)."""
    s = scenario_from_mapping({**HOVER, **extra, "wind": {"mean": [W, 0.0, 0.0]}})
    log = simulate(s)
    assert log.status == "completed"
    np.testing.assert_allclose(log.signals["wind"], np.tile([W, 0, 0], (len(log.t), 1)))
    late = log.t >= 5.0
    x = log.signals["state"][late]
    # at rest in the wind the horizontal thrust cancels the drag: T (R e_z)_X = −(R F_B)_X
    area = s.wind.drag_areas(s.vehicle)
    balance, drag = [], []
    for row, U in zip(x, log.signals["control_actual"][late], strict=True):
        R = rotation_body_to_world(row[3:6])
        F_W = R @ wind_drag(row[6:9], R, [W, 0.0, 0.0], area)
        balance.append(U[0] * R[0, 2] + F_W[0])
        drag.append(F_W[0])
    drag_0 = 0.5 * 1.225 * area[0] * W**2  # N, the drag of the level vehicle at rest
    assert np.mean(drag) == pytest.approx(drag_0, rel=0.01)
    assert np.abs(balance).max() < 0.02 * drag_0
    tilt = np.arctan(drag_0 / (s.vehicle.mass * 9.81))
    assert x[:, 4].mean() == pytest.approx(tilt, rel=0.02)
    assert np.abs(x[:, 0]).max() < hold  # and it holds its place


def test_wind_round_trips_through_the_scenario_file(tmp_path):
    s = scenario_from_mapping({**HOVER, "seed": 3, "wind": {"w20": 4.0, "height": 1.0}})
    path = tmp_path / "s.toml"
    path.write_text(s.to_toml())
    assert load_scenario(path).wind == s.wind
    with pytest.raises(ScenarioError, match="wind"):
        scenario_from_mapping({**HOVER, "wind": {"w2O": 4.0}})
