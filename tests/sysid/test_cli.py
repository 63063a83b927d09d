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


def test_sysid_inspect_of_csv_logs(tmp_path, capsys):
    rotor = tmp_path / "rotor.csv"
    rotor.write_text("timestamp,pwm,rpm\n0,20000,9000\n2,20000,9010\n4,20000,9005\n")
    assert main(["sysid", "inspect", str(rotor)]) == 0
    text = capsys.readouterr().out
    assert "rotor step test: `sysid rotor` reads it" in text
    assert "flight fit: not supported (flight log" in text and "lacks column(s)" in text
    cf = tmp_path / "cf.csv"  # a cfclient export: Timestamp, degrees, no PWMs
    rows = ["Timestamp,stabilizer.roll,stabilizer.pitch,stabilizer.yaw,pm.vbat"]
    rows += [f"{10 * i},1.0,2.0,3.0,3.9" for i in range(20)]
    cf.write_text("\n".join(rows) + "\n")
    assert main(["sysid", "inspect", str(cf)]) == 0
    text = capsys.readouterr().out
    assert "20 samples over 0.190 s" in text and "pm.vbat (V), listed, not fitted" in text
    assert "attitude      stabilizer.roll (deg), stabilizer.pitch (deg)" in text
    assert "lacks column(s): stateEstimate.x or stateEstimateZ.x" in text
    assert main(["sysid", "inspect", str(tmp_path / "none.bin")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "does not exist" in err
