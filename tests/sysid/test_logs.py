"""Real and realistic logs: the Crazyflie's SD-card binary, logging gaps, trimming, missing
PWMs, partial fits, the bootstrap and the spread across logs.

The real log is crazyswarm2-tools' log206 (MIT, see tests/sysid/data/README.md): a yaw spin of a
0.0419 kg Crazyflie with the Lee controller, no motor PWMs.
"""

import csv
import json
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

from aerialftc.cli import main
from aerialftc.sysid.flight import fit_flight, read_flight_log
from aerialftc.sysid.generate import generate_flight_log
from aerialftc.sysid.logvars import (
    LEE_ARM,
    LEE_PWM_TO_THRUST,
    LEE_THRUST_TO_TORQUE,
    lee_power_distribution,
)
from aerialftc.sysid.uncertainty import across_logs, block_bootstrap
from aerialftc.sysid.usdlog import is_usd_log, read_usd_log, write_usd_log
from aerialftc.vehicles import CRAZYFLIE
from tests.sysid.test_flight import DURATION, truth

LOG206 = Path(__file__).parent / "data" / "log206"
MASS_206, ARM_206 = 0.0419, 0.0325  # kg with the payload (info206.yaml); m, 0.707 × 0.046


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory):
    d = tmp_path_factory.mktemp("sim")
    return generate_flight_log(CRAZYFLIE, d / "flight.csv", seed=11, duration=DURATION)


def _rows(path):
    return list(csv.reader(Path(path).open()))


def _write(path, rows):
    with Path(path).open("w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    return path


# ---------------------------------------------------------------------------------- real log
def test_real_log_206_is_read_from_its_binary():
    assert is_usd_log(LOG206)
    events = read_usd_log(LOG206)
    assert list(events) == ["fixedFrequency"]
    cols = events["fixedFrequency"]
    assert len(cols) == 45 and len(cols["timestamp"]) == 1483  # timestamp + 44 variables
    assert cols["timestamp"][0] == pytest.approx(84046.814, abs=1e-9)  # µs / 1000
    assert cols["timestamp"][-1] == pytest.approx(89974.025, abs=1e-9)
    # physics of a hover at the 1 m set point: the specific force 1 g within 1 %, the height
    # (stateEstimateZ in mm) within 5 mm of the set point ctrltargetZ.z (mm)
    assert np.mean(cols["acc.z"]) == pytest.approx(1.0, abs=0.01)
    assert np.mean(cols["stateEstimateZ.z"]) == pytest.approx(
        np.mean(cols["ctrltargetZ.z"]), abs=5.0
    )
    log = read_flight_log(LOG206)
    assert log.segments == ((0, 3), (3, 1483))  # 3 records, then a 55 ms pause
    assert log.gaps[0] == pytest.approx((0.008193, 0.063433), abs=1e-6)
    assert log.pwm_source == "lee" and log.signal_name("q") == "ctrlLee.omegay"
    # ctrlLee.rpyy is right-handed: the thesis's pitch is its negative
    np.testing.assert_array_equal(log.euler[:, 1], -cols["ctrlLee.rpyy"])
    np.testing.assert_array_equal(log.position[:, 2], cols["stateEstimateZ.z"] * 1e-3)


def test_real_log_206_gives_the_roll_and_pitch_inertias():
    """The issue's closing check: I_xx and I_yy within 1.0-3.5e-5 kg·m² (Förster 1.66e-5 and
    1.67e-5 for a bare Crazyflie 2.0), fitted with k; k a consistency check only."""
    fit = fit_flight(read_flight_log(LOG206), MASS_206, ARM_206, fit=("k", "I_xx", "I_yy"))
    for name in ("I_xx", "I_yy"):
        est = fit.estimates[name]
        assert est.status == "fitted"
        assert 1.0e-5 <= est.value <= 3.5e-5, name
        assert est.ci[0] < est.value < est.ci[1] and est.ci_bootstrap is not None
    assert fit.estimates["I_zz"].status == "held" and fit.estimates["I_zz"].held == 2.93e-5
    assert "consistency check" in fit.notes[0]
    assert fit.mass_sensitivity["k"] == pytest.approx(1.0, abs=1e-6)  # k = m g acc.z / Σω²
    assert fit.dropped == ((0.0, pytest.approx(0.008193, abs=1e-6)),)  # the 3-record stretch


def test_cli_flight_and_inspect_on_the_real_log(tmp_path, capsys):
    out = tmp_path / "fit.json"
    argv = ["sysid", "flight", str(LOG206), "--mass", str(MASS_206), "--arm-length",
            str(ARM_206), "--fit", "k,I_xx,I_yy", "--bootstrap", "50",
            "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "CRAZYFLIE_F2015" in text and "consistency check" in text
    d = json.loads(out.read_text())
    assert d["parameters"]["I_xx"]["status"] == "fitted" and d["rotor"]["pwm_source"] == "lee"
    assert main(["sysid", "inspect", str(LOG206)]) == 0
    text = capsys.readouterr().out
    assert "SD-card binary (cfusdlog)" in text and "logging gaps cut: 0.008-0.063 s" in text
    assert "acc.z (g)" in text and "ctrlLee.omegaz std 46 deg/s" in text


# ------------------------------------------------------------------------------ binary format
def _binary_copy(csv_path, path, version):
    rows = _rows(csv_path)
    cols = {h: np.array([float(r[j]) for r in rows[1:]]) for j, h in enumerate(rows[0])}
    return write_usd_log(path, {"fixedFrequency": cols}, version=version)


@pytest.mark.parametrize("version", [1, 2])
def test_binary_log_reads_as_its_csv(tmp_path, sim_log, version):
    path = _binary_copy(sim_log, tmp_path / "log.bin", version)
    a, b = read_flight_log(path), read_flight_log(sim_log)
    np.testing.assert_array_equal(a.t, b.t)  # whole ms, exact in both versions
    for name in ("position", "euler", "gyro", "acc_z", "pwm"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-6, atol=1e-7)
    fa, fb = (fit_flight(x, CRAZYFLIE.mass, bootstrap=0) for x in (a, b))
    for name in ("k", "I_xx", "I_yy", "I_zz", "c_Q"):  # float32 storage only
        assert fa.estimates[name].value == pytest.approx(fb.estimates[name].value, rel=1e-3)


def test_damaged_binary_is_named(tmp_path, sim_log):
    good = _binary_copy(sim_log, tmp_path / "log.bin", 2).read_bytes()
    bad = bytearray(good)
    bad[len(bad) // 2] ^= 0xFF
    (tmp_path / "flip.bin").write_bytes(bytes(bad))
    with pytest.raises(ValueError, match="CRC-32 does not match"):
        read_flight_log(tmp_path / "flip.bin")
    (tmp_path / "cut.bin").write_bytes(good[:-10])
    with pytest.raises(ValueError, match="CRC-32 does not match"):
        read_usd_log(tmp_path / "cut.bin")
    body = bytearray(good[:-4]) + struct.pack("<HQ", 7, 0)  # a record of event id 7
    (tmp_path / "id.bin").write_bytes(bytes(body) + struct.pack("<I", zlib.crc32(body)))
    with pytest.raises(ValueError, match=r"record at byte \d+ has unknown event id 7"):
        read_usd_log(tmp_path / "id.bin")


# ---------------------------------------------------------------------- gaps, jitter, trimming
def test_a_logging_gap_is_cut_and_the_fit_still_recovers(tmp_path, sim_log):
    rows = _rows(sim_log)
    path = _write(tmp_path / "gap.csv", rows[:701] + rows[761:])  # 120 ms missing after 1.398 s
    log = read_flight_log(path)
    assert log.segments == ((0, 700), (700, 1440))
    assert log.gaps == ((pytest.approx(1.398), pytest.approx(1.52)),)
    fit = fit_flight(log, CRAZYFLIE.mass, trim=0.1, bootstrap=0)
    assert len(fit.segments) == 2 and fit.n_samples == 1440 - 4 * 50
    for name, value in truth(CRAZYFLIE).items():
        assert fit.estimates[name].value == pytest.approx(value, rel=0.03), name


def test_jitter_inside_a_segment_names_the_sample(tmp_path, sim_log):
    rows = _rows(sim_log)
    rows[301][0] = "600.6"  # sample 300 at 600.6 ms instead of 600: periods 2.6 and 1.4 ms
    with pytest.raises(
        ValueError,
        match=r"sample period 2.6 ms at sample 300 \(t = 600.600 ms\) is more than 10% off the "
        r"median 2 ms",
    ):
        read_flight_log(_write(tmp_path / "j.csv", rows))


def test_start_and_end_trim_the_log(sim_log):
    log = read_flight_log(sim_log, start=0.5, end=2.0)
    assert log.t[0] == pytest.approx(0.5) and log.t[-1] == pytest.approx(2.0)
    assert len(log.t) == 751
    with pytest.raises(ValueError, match=r"0 samples between --start and --end \(the log spans"):
        read_flight_log(sim_log, start=2.5, end=1.0)


def test_cfclient_timestamp_header(tmp_path, sim_log):
    rows = _rows(sim_log)
    rows[0][0] = "Timestamp"  # cfclient's spelling
    a, b = read_flight_log(_write(tmp_path / "c.csv", rows)), read_flight_log(sim_log)
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.gyro, b.gyro)


# ------------------------------------------------------------------ PWMs from controller outputs
def test_lee_power_distribution_gives_back_thrust_and_torques():
    """The reconstructed PWMs, through the firmware's thrust curve f = A u² + B u, give back the
    commanded thrust and torques (the inverse of the force-torque distribution)."""
    rng = np.random.default_rng(3)
    thrust = rng.uniform(0.3, 0.45, 50)
    torque = rng.normal(0.0, 2e-4, (50, 3))
    pwm = lee_power_distribution(thrust, torque)
    u = pwm / 65535.0
    a, b = LEE_PWM_TO_THRUST
    f = a * u**2 + b * u
    np.testing.assert_allclose(f.sum(axis=1), thrust, rtol=1e-12)
    np.testing.assert_allclose(LEE_ARM * (f @ [-1, -1, 1, 1]), torque[:, 0], atol=1e-15)
    np.testing.assert_allclose(LEE_ARM * (f @ [-1, 1, 1, -1]), torque[:, 1], atol=1e-15)
    np.testing.assert_allclose(
        LEE_THRUST_TO_TORQUE * (f @ [-1, 1, -1, 1]), torque[:, 2], atol=1e-15
    )
    capped = lee_power_distribution(np.array([0.9]), np.array([[3e-3, 0.0, 0.0]]))
    assert capped.max() == pytest.approx(65535.0)  # highest capped, all four lowered alike


def test_mellinger_outputs_give_the_pwms_of_eq_7_1(tmp_path, sim_log):
    rows = _rows(sim_log)
    head = [h for h in rows[0] if not h.startswith("motor.")]
    keep = [rows[0].index(h) for h in head]
    cmd = (30000.0, 1000.0, -2000.0, 500.0)  # cmd_thrust, cmd_roll, cmd_pitch, cmd_yaw
    new = [
        head + ["ctrlMel.cmd_thrust", "ctrlMel.cmd_roll", "ctrlMel.cmd_pitch", "ctrlMel.cmd_yaw"]
    ]
    new += [[r[j] for j in keep] + [str(c) for c in cmd] for r in rows[1:]]
    log = read_flight_log(_write(tmp_path / "mel.csv", new))
    T, r, p, y = cmd
    expected = [T - r / 2 + p / 2 - y, T - r / 2 - p / 2 + y, T + r / 2 - p / 2 - y,
                T + r / 2 + p / 2 + y]  # fmt: skip
    assert log.pwm_source == "mellinger"
    np.testing.assert_allclose(log.pwm, np.tile(expected, (len(log.t), 1)))


# ------------------------------------------------------------------------------ partial fits
def test_partial_fit_with_fixed_values(sim_log):
    t = truth(CRAZYFLIE)
    fix = {"k": t["k"], "I_zz": t["I_zz"], "c_Q": t["c_Q"], "I_r": CRAZYFLIE.I_r}
    fit = fit_flight(read_flight_log(sim_log), CRAZYFLIE.mass, fit=("I_xx", "I_yy"), fix=fix,
                     bootstrap=0)  # fmt: skip
    for name in ("I_xx", "I_yy"):
        assert fit.estimates[name].value == pytest.approx(t[name], rel=0.02)
    assert fit.estimates["k"].status == "fixed" and fit.estimates["k"].value == t["k"]
    assert fit.mass_sensitivity == {"I_xx": 0.0, "I_yy": 0.0}  # k fixed: the mass drops out
    log = read_flight_log(sim_log)
    for kwargs, message in [
        ({"fit": ("k",), "fix": {"k": 1e-10}}, "k is both fitted and fixed"),
        ({"fit": ("I_zx",)}, "cannot fit 'I_zx'"),
        ({"fix": {"I_zz": -1.0}}, "fixed I_zz must be a positive number"),
        ({"fix": {"mass": 1.0}}, "cannot fix 'mass'"),
    ]:
        with pytest.raises(ValueError, match=message):
            fit_flight(log, CRAZYFLIE.mass, **kwargs)


def test_every_estimate_scales_with_the_mass(sim_log):
    """k = m g acc.z / Σω², and the rotational rows are homogeneous in (k, I, c_Q, I_r, b): a
    mass 10 % larger gives every parameter 10 % larger, d ln p / d ln m = 1."""
    log = read_flight_log(sim_log)
    a = fit_flight(log, CRAZYFLIE.mass, bootstrap=0)
    b = fit_flight(log, 1.1 * CRAZYFLIE.mass, bootstrap=0)
    for name in ("k", "I_xx", "I_yy", "I_zz", "c_Q", "I_r"):
        assert b.estimates[name].value == pytest.approx(1.1 * a.estimates[name].value, rel=1e-6)
        assert a.mass_sensitivity[name] == pytest.approx(1.0, abs=1e-4)


def test_flipped_gyro_y_names_the_parameter_and_the_signal(tmp_path, sim_log):
    rows = _rows(sim_log)
    j = rows[0].index("gyro.y")
    for r in rows[1:]:
        r[j] = repr(-float(r[j]))
    fit = fit_flight(read_flight_log(_write(tmp_path / "f.csv", rows)), CRAZYFLIE.mass,
                     bootstrap=0)  # fmt: skip
    est = fit.estimates["I_yy"]
    assert est.status == "not identified"
    assert est.note.startswith("non-physical I_yy = -")
    assert (
        "from the pitch row: gyro.y (right-handed body rate q) disagrees with the torque; "
        "check its sign" in est.note
    )


# ------------------------------------------------------------------------------- uncertainty
def test_block_bootstrap_of_a_mean_matches_its_standard_error():
    """White N(0, 1) samples: the bootstrap spread of the mean is 1/√n (±10 % at 400 replicates)."""
    y = np.random.default_rng(0).normal(size=2000)
    reps = block_bootstrap([1200, 800], 20, 400, lambda idx: np.array([y[idx].mean()]), seed=1)
    assert reps.shape == (400, 1)
    assert reps.std() == pytest.approx(1 / np.sqrt(2000), rel=0.1)


def test_spread_across_logs(tmp_path, sim_log, capsys):
    other = generate_flight_log(CRAZYFLIE, tmp_path / "b.csv", seed=12, duration=DURATION)
    fits = [fit_flight(read_flight_log(p), CRAZYFLIE.mass, bootstrap=0) for p in (sim_log, other)]
    summary = across_logs(fits)
    t = truth(CRAZYFLIE)
    for name in ("k", "I_xx", "I_yy", "I_zz", "c_Q"):
        s = summary[name]
        assert s["n"] == 2 and s["mean"] == pytest.approx(t[name], rel=0.02)
        lo, hi = s["prediction_interval"]
        assert all(lo <= v <= hi for v in s["values"])
    out = tmp_path / "both.json"
    argv = ["sysid", "flight", str(sim_log), str(other), "--mass", str(CRAZYFLIE.mass),
            "--bootstrap", "0", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    d = json.loads(out.read_text())
    assert len(d["logs"]) == 2 and d["across_logs"]["k"]["n"] == 2
    assert "across logs" in capsys.readouterr().out


def test_cli_bad_fit_and_fix_exit_2(tmp_path, sim_log, capsys):
    base = ["sysid", "flight", str(sim_log), "--mass", "0.03", "--out", str(tmp_path / "o.json")]
    for extra, word in [(["--fix", "I_zz"], "--fix wants NAME=VALUE"),
                        (["--fit", "k,foo"], "cannot fit 'foo'"),
                        (["--start", "9", "--end", "10"], "0 samples between"),
                        (["--bootstrap", "-1"], "--bootstrap"),
                        (["--max-ci", "0"], "--max-ci must be a positive fraction")]:  # fmt: skip
        assert main(base + extra) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and word in err
    assert not (tmp_path / "o.json").exists()


def test_a_parameter_the_data_do_not_constrain_is_not_identified(tmp_path, sim_log):
    """Equal PWMs on all four rotors make the yaw torque regressor zero: c_Q has a zero Jacobian
    column, so its interval is unbounded (the pseudo-inverse's zero variance would have
    reported the start value as fitted, with an interval of zero width)."""
    rows = _rows(sim_log)
    cols = [rows[0].index(f"motor.m{j}") for j in range(1, 5)]
    for r in rows[1:]:
        for j in cols:
            r[j] = r[cols[0]]
    log = read_flight_log(_write(tmp_path / "same.csv", rows))
    fit = fit_flight(log, CRAZYFLIE.mass, fit=("k", "c_Q"), bootstrap=0)
    assert fit.estimates["k"].status == "fitted"
    assert fit.estimates["c_Q"].status == "not identified"
    assert fit.estimates["c_Q"].note.startswith("the log does not constrain c_Q (95% CI unbounded)")
    with pytest.raises(ValueError, match=r"identifies none of c_Q \(c_Q: the log does not"):
        fit_flight(log, CRAZYFLIE.mass, fit=("c_Q",), bootstrap=0)
