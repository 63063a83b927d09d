"""`aerialftc limit`: the table of the computed actuator limit."""

import csv
import math

import pytest

from aerialftc.cli import main
from aerialftc.studies.envelope import fault_sets, limit_rows, pair_kind
from aerialftc.vehicles import CRAZYFLIE


def test_limit_command_prints_the_closed_form(capsys, tmp_path):
    out = tmp_path / "limit.csv"
    assert main(["limit", "CRAZYFLIE", "--yaw", "held", "--csv", str(out)]) == 0
    text = capsys.readouterr().out
    expected = 100 * (1 - CRAZYFLIE.hover_omega / CRAZYFLIE.omega_max)
    assert f"{expected:.1f} %" in text
    rows = list(csv.DictReader(out.open()))
    assert [r["rotors"] for r in rows] == ["1", "2", "3", "4"]
    assert float(rows[0]["speed_loss_yaw_held"]) == pytest.approx(expected / 100, abs=1e-9)


def test_pairs_and_kinds():
    sets = fault_sets(pairs=True)
    assert len(sets) == 10
    assert pair_kind((1, 3)) == "diagonal" and pair_kind((1, 4)) == "adjacent"
    rows = limit_rows([CRAZYFLIE], [(1, 2)], yaw_modes=("free",))
    rho = CRAZYFLIE.hover_omega / CRAZYFLIE.omega_max
    assert rows[0]["speed_loss_yaw_free"] == pytest.approx(1 - rho, abs=1e-9)
    assert math.isclose(rows[0]["hover_speed_fraction"], rho)


@pytest.mark.parametrize(
    "argv",
    [
        ["limit", "NOPE"],
        ["limit", "CRAZYFLIE", "--rotor", "7"],
        ["limit", "CRAZYFLIE", "--posture", "0.1"],
        ["limit", "LARGE_AM", "--posture", "9", "0"],
        ["limit", "CRAZYFLIE", "--load-factor", "-2"],
        ["limit", "CRAZYFLIE", "--scenario", "sample-mission"],
    ],
)
def test_bad_arguments_exit_2_with_one_line(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("aerialftc: error:")
