"""Flight identification (2.92): round trip on generated logs with sensor noise, and bad logs.

The truth for an aerial manipulator is its lumped inertia with the arm at rest (2.19-2.27), the
same properties the generator flies.
"""

import csv
import json
import re

import numpy as np
import pytest

from aerialftc.sysid.common import derivative
from aerialftc.sysid.flight import fit_flight, read_flight_log, run_flight
from aerialftc.sysid.generate import generate_flight_log, generate_rotor_log
from aerialftc.sysid.rotor import fit_rotor, read_rotor_log, run_rotor
from aerialftc.systems.reference_model import lumped_mass_properties
from aerialftc.vehicles import CRAZYFLIE, CRAZYFLIE_AM
from tests.sysid.test_rotor import perturbed

DURATION = 3.0  # s of flight per round trip (≈ 3-4 s to generate at 1 kHz RK4)
CASES = [
    (CRAZYFLIE, 0.02),
    (CRAZYFLIE_AM, 0.02),
    (perturbed(CRAZYFLIE, -1), 0.05),
    pytest.param(perturbed(CRAZYFLIE_AM, +1), 0.05, marks=pytest.mark.slow),
]


def truth(vehicle):
    _, _, I_S = lumped_mass_properties(vehicle)
    return {
        "k": vehicle.k,
        "c_Q": vehicle.c_Q,
        "I_xx": I_S[0, 0],
        "I_yy": I_S[1, 1],
        "I_zz": I_S[2, 2],
    }


@pytest.fixture(scope="module")
def crazyflie_log(tmp_path_factory):
    d = tmp_path_factory.mktemp("cf")
    return generate_flight_log(CRAZYFLIE, d / "flight.csv", seed=11, duration=DURATION)


@pytest.mark.parametrize("vehicle, tol", CASES, ids=lambda c: getattr(c, "name", str(c)))
def test_round_trip_recovers_parameters(vehicle, tol, tmp_path, crazyflie_log):
    """Rotor step test → RotorFit → flight log → k, c_Q, I_xx, I_yy, I_zz within tol."""
    rotor = fit_rotor(read_rotor_log(generate_rotor_log(vehicle, tmp_path / "r.csv", seed=7)))
    path = (
        crazyflie_log
        if vehicle is CRAZYFLIE
        else generate_flight_log(vehicle, tmp_path / "f.csv", seed=11, duration=DURATION)
    )
    fit = fit_flight(read_flight_log(path), vehicle.mass, vehicle.l_f, rotor)
    d = fit.to_json_dict()
    for name, value in truth(vehicle).items():
        assert d[name] == pytest.approx(value, rel=tol), name
        lo, hi = d[name + "_ci"]
        assert lo < d[name] < hi
    assert fit.c_Q_over_I_zz == pytest.approx(vehicle.c_Q / truth(vehicle)["I_zz"], rel=tol)
    assert fit.I_r == pytest.approx(vehicle.I_r, rel=0.1)  # the gyroscopic term's rotor inertia
    # Z-row residual ≈ accelerometer noise 0.01 g times cosθcosφ ≈ 0.098 m/s²
    assert fit.residual_z_rms == pytest.approx(0.0981, rel=0.1)


def test_run_flight_json_table_and_plots(tmp_path, crazyflie_log):
    rotor_json = tmp_path / "rotor.json"
    run_rotor(generate_rotor_log(CRAZYFLIE, tmp_path / "r.csv", seed=7), rotor_json)
    fit = run_flight(
        crazyflie_log,
        CRAZYFLIE.mass,
        0.032,
        rotor_json,
        tmp_path / "fit.json",
        plot_dir=tmp_path / "plots",
    )
    d = json.loads((tmp_path / "fit.json").read_text())
    for key in ("k", "c_Q", "I_xx", "I_yy", "I_zz"):
        assert d[key] == getattr(fit, key) and len(d[key + "_ci"]) == 2
    assert set(d["residuals"]) == {"Z", "roll", "pitch", "yaw"}
    assert d["smoothing"]["method"] == "Savitzky-Golay"
    assert "I_zz" in fit.table()
    pngs = sorted(p.name for p in (tmp_path / "plots").glob("*.png"))
    assert pngs == ["flight_pitch.png", "flight_roll.png", "flight_thrust.png", "flight_yaw.png"]
    assert all((tmp_path / "plots" / p).stat().st_size > 1000 for p in pngs)


def test_pitch_and_gyro_sign_conventions(crazyflie_log):
    """stabilizer.pitch is nose-up positive (thesis), gyro.y right-handed: θ̇ ≈ −gyro.y."""
    log = read_flight_log(crazyflie_log)
    dt = log.t[1] - log.t[0]
    theta_dot = derivative(log.euler[:, 1], 21, 3, dt)  # Savitzky-Golay, 42 ms
    corr = np.corrcoef(theta_dot, -log.gyro[:, 1])[0, 1]
    assert corr > 0.95


def _drop_column(src, dst, column):
    rows = list(csv.reader(src.open()))
    j = rows[0].index(column)
    with dst.open("w", newline="") as fh:
        csv.writer(fh).writerows([r[:j] + r[j + 1 :] for r in rows])
    return dst


def test_missing_columns_are_named(tmp_path, crazyflie_log):
    """A missing quantity is named with every log variable that could give it."""
    path = _drop_column(crazyflie_log, tmp_path / "a.csv", "gyro.z")
    path = _drop_column(path, tmp_path / "b.csv", "stabilizer.pitch")
    with pytest.raises(
        ValueError,
        match="lacks column\\(s\\): stabilizer.pitch or ctrlLee.rpyy, gyro.z or ctrlLee.omegaz",
    ):
        read_flight_log(path)
    path = _drop_column(crazyflie_log, tmp_path / "c.csv", "motor.m3")
    with pytest.raises(ValueError, match="lacks the motor PWMs \\(motor.m3 or pwm.m3_pwm\\)"):
        read_flight_log(path)


def test_extra_columns_are_ignored(tmp_path, crazyflie_log):
    rows = list(csv.reader(crazyflie_log.open()))
    with (tmp_path / "x.csv").open("w", newline="") as fh:
        csv.writer(fh).writerows([["pm.vbat"] + rows[0]] + [["3.9"] + r for r in rows[1:]])
    a, b = read_flight_log(tmp_path / "x.csv"), read_flight_log(crazyflie_log)
    np.testing.assert_array_equal(a.pwm, b.pwm)


def test_too_few_samples_is_an_error(tmp_path, crazyflie_log):
    rows = list(csv.reader(crazyflie_log.open()))
    with (tmp_path / "short.csv").open("w", newline="") as fh:
        csv.writer(fh).writerows(rows[:400])  # 0.8 s
    with pytest.raises(ValueError, match="without a logging gap; need at least"):
        fit_flight(read_flight_log(tmp_path / "short.csv"), CRAZYFLIE.mass)


def test_no_yaw_excitation_keeps_the_other_parameters(tmp_path, crazyflie_log):
    """The fixture's log with its yaw rate replaced by gyro noise about a constant: I_zz and c_Q
    are reported as not identified, naming the signal; k, I_xx and I_yy are still fitted (k
    exactly as from the unchanged log: the Z row reads no gyro)."""
    rows = list(csv.reader(crazyflie_log.open()))
    j = rows[0].index("gyro.z")
    rng = np.random.default_rng(0)
    for r in rows[1:]:
        r[j] = f"{10.0 + rng.normal(0.0, 0.5):.4f}"
    with (tmp_path / "f.csv").open("w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    fit = fit_flight(read_flight_log(tmp_path / "f.csv"), CRAZYFLIE.mass, bootstrap=0)
    assert fit.estimates["c_Q/I_zz"].status == "not identified"
    assert fit.estimates["c_Q/I_zz"].note == "c_Q is not identified"
    for name in ("I_zz", "c_Q"):
        est = fit.estimates[name]
        assert est.status == "not identified" and est.value is None
        # the std of N(0, 0.5 deg/s) noise over 1000 samples
        assert re.fullmatch(
            r"no yaw excitation \(gyro.z std 0.(4[5-9]|5[0-5]) deg/s < 2\)", est.note
        )
    assert [fit.estimates[p].status for p in ("k", "I_xx", "I_yy")] == ["fitted"] * 3
    clean = fit_flight(read_flight_log(crazyflie_log), CRAZYFLIE.mass, bootstrap=0)
    assert fit.k == pytest.approx(clean.k, rel=1e-12)


def test_hover_only_identifies_k_alone(tmp_path):
    path = generate_flight_log(
        CRAZYFLIE,
        tmp_path / "f.csv",
        seed=2,
        duration=1.6,
        tilt_amplitude=0.0,
        yaw_rate=0.0,
        yaw_rate_amplitude=0.0,
    )
    fit = fit_flight(read_flight_log(path), CRAZYFLIE.mass, bootstrap=0)
    assert fit.k == pytest.approx(CRAZYFLIE.k, rel=0.02)
    assert fit.estimates["I_xx"].note.startswith("no roll excitation (gyro.x std")
    assert fit.estimates["I_yy"].note.startswith("no pitch excitation (gyro.y std")
    assert all(fit.estimates[p].status == "not identified" for p in ("I_xx", "I_yy", "I_zz"))
    with pytest.raises(ValueError, match="identifies none of I_xx, I_yy \\(I_xx: no roll"):
        fit_flight(read_flight_log(path), CRAZYFLIE.mass, fit=("I_xx", "I_yy"))


def test_bad_arguments(crazyflie_log):
    log = read_flight_log(crazyflie_log)
    with pytest.raises(ValueError, match="mass"):
        fit_flight(log, -1.0)
    with pytest.raises(ValueError, match="arm_length"):
        fit_flight(log, 0.03, arm_length=0.0)
    with pytest.raises(ValueError, match="rotor"):
        fit_flight(log, 0.03, rotor={"pwm_coeffs": [1, 2]})
