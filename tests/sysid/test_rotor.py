"""Rotor identification (2.86-2.88): round trip on generated step tests, and bad logs."""

import csv
import json

import pytest

from aerialftc.sysid.generate import generate_rotor_log
from aerialftc.sysid.rotor import (
    RotorFit,
    fit_rotor,
    load_rotor_fit,
    read_rotor_log,
    run_rotor,
)
from aerialftc.vehicles import CRAZYFLIE, CRAZYFLIE_AM, LARGE_AM, PwmMap


def perturbed(v, sign):
    """±20 % on every identified parameter (the map's coefficients too), still flyable."""
    a2, a1, a0 = v.pwm_map.coeffs
    f = 1.0 + 0.2 * sign
    return v.replace(
        name=v.name + "_PERTURBED",
        k=v.k * f,
        I_xx=v.I_xx / f,
        I_yy=v.I_yy * f,
        I_zz=v.I_zz / f,
        c_Q=v.c_Q * f,
        T_c_up=v.T_c_up * f,
        T_c_down=v.T_c_down * (2.0 - f),
        pwm_map=PwmMap((a2 * 0.8, a1 * 1.2, a0 * 1.2)),
    )


CASES = [
    (CRAZYFLIE, 0.02),
    (CRAZYFLIE_AM, 0.02),
    (perturbed(CRAZYFLIE, -1), 0.05),
    (perturbed(CRAZYFLIE_AM, +1), 0.05),
]


@pytest.mark.parametrize("vehicle, tol", CASES, ids=lambda c: getattr(c, "name", str(c)))
def test_round_trip_recovers_map_and_time_constants(vehicle, tol, tmp_path):
    log = read_rotor_log(generate_rotor_log(vehicle, tmp_path / "steps.csv", seed=3))
    fit = fit_rotor(log)
    assert fit.pwm_coeffs == pytest.approx(vehicle.pwm_map.coeffs, rel=tol)
    assert fit.T_c_up == pytest.approx(vehicle.T_c_up, rel=tol)
    assert fit.T_c_down == pytest.approx(vehicle.T_c_down, rel=tol)
    # the 95 % intervals bracket the estimate and the residual is the RPM noise (30 RPM)
    for c, (lo, hi) in zip(fit.pwm_coeffs, fit.pwm_coeffs_ci, strict=True):
        assert lo < c < hi
    assert fit.residual_rpm_up_rms == pytest.approx(30.0, rel=0.1)


def test_linear_map_of_the_large_vehicle(tmp_path):
    """Eq 2.87 (ESC, linear) with its 10 / 12 ms time constants."""
    log = read_rotor_log(generate_rotor_log(LARGE_AM, tmp_path / "steps.csv", seed=4))
    fit = fit_rotor(log, degree=1)
    assert fit.pwm_coeffs == pytest.approx(LARGE_AM.pwm_map.coeffs, rel=0.02)
    assert (fit.T_c_up, fit.T_c_down) == pytest.approx((0.010, 0.012), rel=0.02)


def test_run_rotor_writes_json_and_plots(tmp_path):
    path = generate_rotor_log(CRAZYFLIE, tmp_path / "steps.csv", seed=5)
    fit = run_rotor(path, tmp_path / "rotor.json", plot_dir=tmp_path / "plots")
    d = json.loads((tmp_path / "rotor.json").read_text())
    assert {"pwm_coeffs", "T_c_up", "T_c_down", "pwm_coeffs_ci"} <= set(d)
    assert d["pwm_coeffs"] == list(fit.pwm_coeffs)
    assert load_rotor_fit(tmp_path / "rotor.json") == RotorFit.from_json_dict(d)
    pngs = sorted(p.name for p in (tmp_path / "plots").glob("*.png"))
    assert pngs == ["rotor_pwm_map.png", "rotor_step_response.png", "rotor_transients.png"]
    assert all((tmp_path / "plots" / p).stat().st_size > 1000 for p in pngs)
    assert "T_c_up" in fit.table()


def test_too_few_levels_is_an_error(tmp_path):
    path = generate_rotor_log(CRAZYFLIE, tmp_path / "s.csv", seed=1, levels=[40000])
    with pytest.raises(ValueError, match="distinct steady PWM levels"):
        fit_rotor(read_rotor_log(path))


def test_no_falling_step_is_an_error(tmp_path):
    path = generate_rotor_log(CRAZYFLIE, tmp_path / "s.csv", seed=1, levels=[30000, 45000, 60000])
    rows = list(csv.reader(path.open()))
    # splice the base level and the three test levels into a rising staircase (1.5 s each)
    kept = [r for r in rows[1:] if (float(r[0]) // 1500) in (0, 1, 3, 5)]
    for i, r in enumerate(kept):
        r[0] = str(2 * i)
    with (tmp_path / "up.csv").open("w", newline="") as fh:
        csv.writer(fh).writerows([rows[0]] + kept)
    log = read_rotor_log(tmp_path / "up.csv")
    with pytest.raises(ValueError, match="no down PWM step"):
        fit_rotor(log)


def test_missing_column_is_named(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("timestamp,pwm\n0,100\n1,100\n")
    with pytest.raises(ValueError, match="lacks column\\(s\\): rpm"):
        read_rotor_log(p)


def test_non_numeric_and_backwards_time(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("timestamp,pwm,rpm\n" + "".join(f"{i},1,x\n" for i in range(12)))
    with pytest.raises(ValueError, match="not a number"):
        read_rotor_log(p)
    p.write_text("timestamp,pwm,rpm\n" + "".join(f"{12 - i},1,1\n" for i in range(12)))
    with pytest.raises(ValueError, match="timestamp must increase"):
        read_rotor_log(p)
