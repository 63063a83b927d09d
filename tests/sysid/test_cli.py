"""`aerialftc sysid`: a simulated rotor log through the command line, and bad input."""

import json

import pytest

from aerialftc.cli import main
from aerialftc.vehicles import CRAZYFLIE


def test_sysid_rotor_round_trip_through_the_cli(tmp_path, capsys):
    log = tmp_path / "rotor.csv"
    assert (
        main(
            [
                "sysid",
                "generate",
                "rotor",
                "--vehicle",
                "CRAZYFLIE",
                "--seed",
                "3",
                "--out",
                str(log),
            ]
        )
        == 0
    )
    out = tmp_path / "rotor.json"
    assert main(["sysid", "rotor", str(log), "--out", str(out)]) == 0
    fit = json.loads(out.read_text())
    for got, true in zip(fit["pwm_coeffs"], CRAZYFLIE.pwm_map.coeffs, strict=True):
        assert got == pytest.approx(true, rel=0.02)  # eq 2.86 within 2 %
    assert fit["T_c_up"] == pytest.approx(CRAZYFLIE.T_c_up, rel=0.02)
    assert fit["T_c_down"] == pytest.approx(CRAZYFLIE.T_c_down, rel=0.02)
    assert "T_c_up" in capsys.readouterr().out


def test_sysid_bad_input_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("timestamp,pwm\n0,1000\n1,1000\n")
    assert main(["sysid", "rotor", str(bad), "--out", str(tmp_path / "r.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "rpm" in err
    assert (
        main(
            [
                "sysid",
                "flight",
                str(tmp_path / "none.csv"),
                "--mass",
                "0.03",
                "--out",
                str(tmp_path / "f.json"),
            ]
        )
        == 2
    )
