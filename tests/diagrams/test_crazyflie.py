"""The Crazyflie firmware-structure diagram (Figs 7.2, 7.3): wiring, a short hover, bad input."""

import numpy as np
import pytest

from aerialftc.cli import main
from aerialftc.diagrams.flight import make_ftc_diagram, simulate
from aerialftc.scenario import ScenarioError, load_scenario
from aerialftc.systems.crazyflie import power_distribution
from aerialftc.systems.rotors import RotorFault
from aerialftc.vehicles import CRAZYFLIE


@pytest.fixture(scope="module")
def short_flight():
    s = load_scenario("cf-hover-fault").replace(
        duration=1.5, faults=(RotorFault(rotor=3, loss=0.2, t=1.0),)
    )
    return s, simulate(s)


def test_short_hover_completes_and_the_loop_is_wired_as_fig_7_2(short_flight):
    s, log = short_flight
    assert log.status == "completed"
    assert make_ftc_diagram(s).diagram.GetSubsystemByName("power_distribution") is not None
    e = log.tracking_error()
    assert np.abs(e[log.t < 1.0, 2]).max() < 0.005  # climbing, healthy: below 5 mm
    assert np.abs(e[:, 2]).max() < 0.05  # the 20 % PWM fault at 1 s: a few cm
    assert np.abs(e[log.t < 1.0][:, [0, 1, 5]]).max() < 1e-6  # healthy: no X, Y, ψ motion
    assert np.abs(e[:, [0, 1]]).max() < 0.05
    sig = log.signals
    # the PWM is 7.1 of the commands; the speed asked for is 2.86⁻¹ of the faulty PWM
    np.testing.assert_allclose(sig["pwm"], power_distribution(sig["command"])[0], rtol=1e-12)
    f = sig["effectiveness"]
    assert f[log.t < 0.99, 2].min() == 1.0 and f[log.t > 1.01, 2].max() == pytest.approx(0.8)
    np.testing.assert_allclose(
        sig["rotor_command"], CRAZYFLIE.pwm_map.omega(f * sig["pwm"]), rtol=1e-12
    )


def test_perfect_fdd_divides_the_pwm():
    s = load_scenario("cf-hover-fault").replace(
        duration=0.3, fdd="perfect", faults=(RotorFault(rotor=2, loss=0.25, t=0.1),)
    )
    log = simulate(s)
    assert log.status == "completed"
    late = log.t > 0.15
    f_hat = log.signals["effectiveness_estimate"][late]
    np.testing.assert_allclose(f_hat[:, 1], 0.75)
    pwm = power_distribution(log.signals["command"][late], f_hat)[0]
    np.testing.assert_allclose(log.signals["pwm"][late], pwm, rtol=1e-12)


def _write(tmp_path, gains_line="", fault_loss=0.2, structure="crazyflie", kind="loe",
           firmware=None):  # fmt: skip
    text = load_scenario("cf-hover-fault").to_toml()
    if firmware is not None:
        text = text.replace('structure = "crazyflie"',
                            f'structure = "crazyflie"\nfirmware = "{firmware}"')  # fmt: skip
    if kind != "loe":  # a loss belongs to kind loe only
        text = text.replace("loss = 0.2\n", f'kind = "{kind}"\n')
    text = text.replace('structure = "crazyflie"', f'structure = "{structure}"')
    text = text.replace("loss = 0.2", f"loss = {fault_loss}")
    if gains_line:
        text = text.replace("[plant]", f"[controller.gains]\n{gains_line}\n\n[plant]")
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"gains_line": "k2 = [5, 5, 7, 3, 3, 16.8]"}, "crazyflie structure's SMC controls"),
        ({"fault_loss": 1.0}, "loss = 1.0 is out of range"),
        ({"fault_loss": -0.1}, "loss = -0.1 is out of range"),
        ({"structure": "hexa"}, "hexa"),
        ({"kind": "lock"}, "kind 'lock'"),
        ({"firmware": "2023.01"}, "firmware = '2023.01'"),
    ],
)
def test_bad_input_one_line_exit_2(kwargs, needle, tmp_path, capsys):
    path = _write(tmp_path, **kwargs)
    with pytest.raises(ScenarioError):
        load_scenario(path)
    rc = main(["fly", str(path), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err


def test_four_dof_gains_are_x_y_z_yaw(tmp_path):
    s = load_scenario(_write(tmp_path, gains_line="k2 = [4.0, 4.5, 6.0, 12.0]"))
    from aerialftc.scenario import resolve_gains

    k2 = resolve_gains(s).k2
    np.testing.assert_allclose(k2[[0, 1, 2, 5]], [4.0, 4.5, 6.0, 12.0])
    again = load_scenario_from_text(s.to_toml(), tmp_path)
    np.testing.assert_allclose(resolve_gains(again).k2, k2)


def load_scenario_from_text(text, tmp_path):
    path = tmp_path / "again.toml"
    path.write_text(text)
    return load_scenario(path)


def test_cfclient_log_of_a_flight(short_flight, tmp_path):
    from aerialftc.diagrams.crazyflie import write_cfclient_log
    from aerialftc.frames import BODY_RATE, PITCH_SIGN
    from aerialftc.sysid.flight import read_flight_log

    s, log = short_flight
    flight = read_flight_log(write_cfclient_log(log, s, tmp_path / "cf.csv"))
    assert len(flight.t) == len(log.t)
    # the PWM the motors received: 7.1 of the commands, scaled by the PWM fault, as integers
    np.testing.assert_array_equal(
        flight.pwm, np.round(log.signals["pwm"] * log.signals["effectiveness"])
    )
    np.testing.assert_allclose(flight.acc_z[:10], 1.0, rtol=0.01)  # hover: ≈ 1 g
    x = log.signals["state"]
    np.testing.assert_allclose(flight.euler[:, :2], x[:, 3:5], atol=1e-6)  # thesis angles
    np.testing.assert_allclose(flight.gyro, x[:, BODY_RATE] * PITCH_SIGN, atol=1e-6)


@pytest.mark.slow
def test_sysid_round_trip_of_the_crazyflie_structure(tmp_path):
    """Ch 2.6.3: the cf-sysid flight of the firmware structure, logged in the cfclient columns
    with the PWM of the power distribution, gives back k, c_Q and the inertias of Table 2.3."""
    from aerialftc.diagrams.crazyflie import write_cfclient_log

    s = load_scenario("cf-sysid")
    log = simulate(s)
    assert log.status == "completed"
    path = write_cfclient_log(log, s, tmp_path / "cf.csv")
    out = tmp_path / "fit.json"
    assert main(["sysid", "flight", str(path), "--mass", str(s.vehicle.mass), "--out",
                 str(out)]) == 0  # fmt: skip
    import json

    fit = json.loads(out.read_text())
    v = s.vehicle
    for name in ("k", "c_Q", "I_xx", "I_yy", "I_zz"):
        assert fit[name] == pytest.approx(getattr(v, name), rel=0.01), name


def test_the_firmware_release_key_sets_the_power_distributions_rule(tmp_path):
    """controller.firmware (default 2022.09, the thesis's firmware): the diagram's power
    distribution, the logged pwm and the resolved scenario follow it."""
    default = load_scenario("cf-hover-fault")
    assert default.firmware == "2022.09" and "firmware" not in default.to_toml()
    s = load_scenario(_write(tmp_path, firmware="2026.08"))
    assert s.firmware == "2026.08"
    assert load_scenario_from_text(s.to_toml(), tmp_path).firmware == "2026.08"
    from aerialftc.diagrams.flight import make_ftc_diagram

    d = make_ftc_diagram(s.replace(duration=0.1))
    power = d.diagram.GetSubsystemByName("power_distribution")
    ctx = power.CreateDefaultContext()
    power.GetInputPort("command").FixValue(ctx, [70000.0, 20000.0, 0.0, 0.0])
    np.testing.assert_array_equal(power.GetOutputPort("pwm").Eval(ctx),
                                  [45535, 45535, 65535, 65535])  # fmt: skip
    assert d.controller.units.saturation == "reduce"


def test_a_firmware_release_outside_the_crazyflie_structure_is_refused(tmp_path, capsys):
    text = (
        load_scenario("sample-mission")
        .to_toml()
        .replace('structure = "six_dof"', 'structure = "six_dof"\nfirmware = "2026.08"')
    )
    path = tmp_path / "six.toml"
    path.write_text(text)
    rc = main(["fly", str(path), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert "firmware '2026.08' is read by structure 'crazyflie' only" in err
