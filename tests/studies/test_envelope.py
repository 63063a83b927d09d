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


def test_envelope_study_against_the_limit(tmp_path, capsys):
    """A Crazyflie hover, rotor 2 and the pair 1+3 at 0 %, 10 % and 55 % speed loss (fast
    engine): no fault flies; 55 % lies beyond even the yaw-free limit (48.2 %), where no rotor
    speeds can give the hover wrench at all, so it cannot survive."""
    import json

    from aerialftc.systems.feasibility import feasibility_limit

    scenario = tmp_path / "hover.toml"
    scenario.write_text(
        'name = "cf-hover"\nvehicle = "CRAZYFLIE"\nduration = 3.0\n[controller]\n'
        'name = "ISMC_h"\n[mission]\nwaypoints = [[0.0, 0.0, 0.0, 1.0, 0.0], '
        "[3.0, 0.0, 0.0, 1.0, 0.0]]\n"
    )
    out = tmp_path / "env"
    argv = ["study", "envelope", str(scenario), "--rotors", "2", "--losses", "0,0.1,0.55",
            "--onsets", "1.0", "--engine", "fast", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    rows = list(csv.DictReader((out / "envelope.csv").open()))
    assert len(rows) == 3 + 6 * 3  # rotor 2, and every pair, at each loss
    by = {(r["rotors"], float(r["loss"])): r for r in rows}
    assert by[("2", 0.0)]["survived"] == "True" and by[("2", 0.0)]["engine"] == "fast"
    assert by[("2", 0.55)]["survived"] == "False"
    assert by[("1+3", 0.55)]["survived"] == "False"
    summary = json.loads((out / "envelope.json").read_text())
    b2 = next(b for b in summary["boundaries"] if b["rotors"] == "2")
    assert b2["limit_yaw_held"] == pytest.approx(feasibility_limit(CRAZYFLIE, [2]).loss)
    assert b2["survived_up_to"] in (0.0, 0.1)
    assert (out / "envelope_onset_1.png").is_file()
    assert main(["study", "envelope", str(scenario), "--fdd", "psychic"]) == 2
    assert "--fdd" in capsys.readouterr().err
    assert main(["study", "envelope", str(scenario), "--wind", "-3"]) == 2
    assert "--wind" in capsys.readouterr().err
