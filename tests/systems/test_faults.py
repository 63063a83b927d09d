"""Every actuator fault kind through the one fault kernel (aerialftc.systems.faults), the
diagram's FaultInjector, the perfect FDD and the fast engine."""

import json
import math

import numpy as np
import pytest

from aerialftc.diagrams.flight import simulate
from aerialftc.fdd.perfect import PerfectFdd
from aerialftc.scenario import ScenarioError, scenario_from_mapping
from aerialftc.systems.faults import (
    RotorFault,
    abrupt_gain_table,
    edge_threshold,
    effective_speeds,
    effectiveness_at,
    parse_faults,
)
from aerialftc.systems.rotors import (
    FaultGain,
    FaultInjector,
    make_fault_injector,
    mix,
    rotor_lag_step,
)
from aerialftc.vehicles import CRAZYFLIE

W_MAX, T_DOWN = 5000.0, 0.1


def _speeds(faults, t, w):
    return effective_speeds(t, w, faults, omega_max=W_MAX, T_down=T_DOWN)


def test_each_kind_closed_form():
    h = 1e-3
    t = np.arange(0.0, 2.0, h)
    w = 1000.0 + 300.0 * np.sin(t)[:, None] * np.ones(4)  # a moving lagged speed
    faults = parse_faults("1:0.3@0.5") + parse_faults("2:lock@0.5") + parse_faults(
        "3:float@0.5") + parse_faults("4:hardover@0.5")  # fmt: skip
    out = _speeds(faults, t, w)
    before, after = t < 0.5, t >= 0.5
    np.testing.assert_array_equal(out[before], w[before])
    np.testing.assert_allclose(out[after, 0], 0.7 * w[after, 0], rtol=1e-15)
    onset = w[np.argmax(after), 1]
    np.testing.assert_array_equal(out[after, 1], onset)  # stuck at its speed at the onset
    assert np.ptp(w[after, 1]) > 100  # while the lag would have moved
    np.testing.assert_array_equal(out[after, 3], W_MAX)
    # float: the unpowered rotor lag 2.88 (command 0, T_c,down) from the speed at the onset
    coast = [w[np.argmax(after), 2]]
    for _ in range(int(after.sum()) - 1):
        coast.append(rotor_lag_step(coast[-1], 0.0, h, 0.05, T_DOWN))
    np.testing.assert_allclose(out[after, 2], coast, rtol=1e-9)
    total = _speeds(parse_faults("2:total@0.5"), t, w)
    np.testing.assert_array_equal(total[after, 1], 0.0)


def test_ramp_and_intermittent_windows():
    t = np.arange(0.0, 6.0, 0.01)
    w = np.full((t.size, 4), 1000.0) + t[:, None]
    f = parse_faults("1:0.4@1,ramp=2")[0]
    out = _speeds([f], t, w)
    a = np.clip((t - 1.0) / 2.0, 0.0, 1.0)
    np.testing.assert_allclose(out[:, 0], (1 - 0.4 * a) * w[:, 0], rtol=1e-14)
    # on for 0.5 s of every 1.5 s from t = 1 until 5: windows [1, 1.5), [2.5, 3), [4, 4.5)
    g = parse_faults("2:lock@1,on=0.5,off=1,until=5")[0]
    out = _speeds([g], t, w)
    active = np.zeros(t.size, bool)
    for start in (1.0, 2.5, 4.0):
        win = (t >= start - 1e-9) & (t < start + 0.5 - 1e-9)
        active |= win
        np.testing.assert_array_equal(out[win, 1], w[np.argmax(win), 1])  # a fresh latch each
    np.testing.assert_array_equal(out[~active, 1], w[~active, 1])
    # the loss-of-effectiveness view (perfect FDD, fast-engine tables): loe and total only
    eff = effectiveness_at(t, [f, RotorFault(3, t=2.0, kind="total", on=1.0, off=1.0)])
    np.testing.assert_allclose(eff[:, 0], 1 - 0.4 * a, rtol=1e-14)
    np.testing.assert_array_equal(eff[:, 2], np.where((t >= 2) & ((t - 2) % 2 < 1), 0.0, 1.0))
    assert np.all(effectiveness_at(t, [g]) == 1.0)  # a stuck rotor is not a loss


def test_command_line_form_is_backwards_compatible():
    assert parse_faults("3:0.1@12") == (RotorFault(3, 0.1, 12.0),)
    assert RotorFault.parse("3:0.1@12") == RotorFault(3, 0.1, 12.0)
    two = parse_faults("1+3:hardover@2,ramp=0.5,until=4")
    assert [f.rotor for f in two] == [1, 3]
    assert two[0] == RotorFault(1, t=2.0, ramp=0.5, kind="hardover", until=4.0)
    i = parse_faults("4:total@5,on=0.5,off=1.5")[0]
    assert i.intermittent and (i.on, i.off) == (0.5, 1.5)
    for bad, match in [
        ("3-0.1@12", "not of the form"),
        ("3:stuck@1", "neither a loss"),
        ("3:0.1@1,ramp", "unknown option"),
        ("3:0.1@1,speed=2", "unknown option"),
        ("1+1:0.1@1", "twice"),
        ("5:0.1@1", "rotor"),
        ("2:0.1@3,until=2", "until"),
        ("2:lock@1,off=1", "needs on"),
    ]:
        with pytest.raises(ValueError, match=match):
            parse_faults(bad)


def test_perfect_fdd_reports_the_loss_of_effectiveness():
    faults = [RotorFault(1, 0.3, 1.0), RotorFault(2, t=1.0, kind="total"),
              RotorFault(3, t=1.0, kind="lock"), RotorFault(4, t=1.0, kind="hardover")]  # fmt: skip
    fdd = PerfectFdd(faults)
    ctx = fdd.CreateDefaultContext()
    ctx.SetTime(1.5)
    f_hat = fdd.GetOutputPort("effectiveness_estimate").Eval(ctx)
    np.testing.assert_allclose(f_hat, [0.7, 1e-3, 1.0, 1.0])


HOVER = {
    "vehicle": "CRAZYFLIE",
    "duration": 2.0,
    "controller": {"name": "ISMC_h"},
    # a move along X and Z, so that the rotor speeds change while the faults act
    "mission": {"waypoints": [[0.0, 0.0, 0.0, 1.0, 0.0], [1.5, 0.2, 0.0, 1.2, 0.0],
                              [2.0, 0.2, 0.0, 1.2, 0.0]]},
}  # fmt: skip


@pytest.mark.parametrize(
    "faults",
    [
        [{"rotor": 1, "kind": "lock", "t": 1.0}],
        [{"rotor": 2, "kind": "float", "t": 1.0, "on": 0.2, "off": 0.3}],
        [{"rotor": 3, "kind": "hardover", "t": 1.5, "ramp": 0.2},
         {"rotor": 1, "loss": 0.1, "t": 1.0}],
    ],
)  # fmt: skip
def test_diagram_flies_the_kernel(faults):
    """The FaultInjector in a flight: the effective speeds it logs are the kernel's replay of
    the logged lagged speeds (same onsets, same latches), and the airframe sees them."""
    s = scenario_from_mapping({**json.loads(json.dumps(HOVER)), "faults": faults})
    log = simulate(s)
    lag = log.signals["rotor_speed"]
    effective = log.signals["effectiveness"] * lag
    replay = effective_speeds(log.t, lag, s.faults, omega_max=CRAZYFLIE.omega_max,
                              T_down=CRAZYFLIE.T_c_down)  # fmt: skip
    np.testing.assert_allclose(effective, replay, rtol=1e-9, atol=1e-6)
    assert np.any(np.abs(effective - lag) > 1.0)  # the fault acted
    k = CRAZYFLIE.k
    np.testing.assert_allclose(log.signals["control_actual"][:, 0],
                               k * (effective**2).sum(axis=1), rtol=1e-9)  # fmt: skip


def test_scenario_fault_keys_are_checked():
    base = json.loads(json.dumps(HOVER))
    s = scenario_from_mapping({**base, "faults": [{"rotor": 2, "kind": "lock", "t": 1.0,
                                                   "until": 1.5}]})  # fmt: skip
    assert s.faults[0] == RotorFault(2, t=1.0, kind="lock", until=1.5)
    again = scenario_from_mapping(__import__("tomllib").loads(s.to_toml()))
    assert again.faults == s.faults
    for bad, match in [
        ({"rotor": 2, "t": 1.0}, "loss is required"),
        ({"rotor": 2, "t": 1.0, "kind": "lock", "loss": 0.2}, "for kind 'loe' only"),
        ({"rotor": 2, "t": 1.0, "kind": "stuck"}, "kind"),
        ({"rotor": 2, "t": 1.0, "loss": 0.1, "until": 0.5}, "until"),
    ]:
        with pytest.raises(ScenarioError, match=match):
            scenario_from_mapping({**base, "faults": [bad]})
    assert math.isinf(RotorFault(1, 0.1, 1.0).until)


def test_fast_engine_agrees_on_ramped_and_intermittent_losses():
    """loe and total faults are functions of time: the fast engine's f_e tables (the same
    kernel) fly them as the diagram does (the kinds that hold a speed run the injector's kernel in
    the step loop, tests/engine/test_faults_wind.py)."""
    from aerialftc.engine.population import check_supported, fly

    faults = [{"rotor": 1, "loss": 0.15, "t": 0.6, "ramp": 0.4},
              {"rotor": 3, "kind": "total", "t": 1.0, "on": 0.04, "off": 0.3}]  # fmt: skip
    s = scenario_from_mapping({**json.loads(json.dumps(HOVER)), "faults": faults})
    drake, fast = simulate(s), fly(s)
    assert drake.status == fast.status == "completed"
    np.testing.assert_allclose(fast.signals["effectiveness"], drake.signals["effectiveness"])
    assert drake.signals["effectiveness"][:, 2].min() == 0.0
    np.testing.assert_allclose(fast.signals["state"][:, :12], drake.signals["state"][:, :12],
                               atol=1e-8)  # fmt: skip
    stuck = s.replace(faults=(RotorFault(2, t=1.0, kind="lock"),))
    check_supported(stuck)  # flown through the fault kernel: tests/engine/test_faults_wind.py


def _edge_times(edges, h=1e-3, n=3000):
    """Plant-step instants k·h and, around every edge, the instants one float either side."""
    times = [k * h for k in range(n)]
    for e in edges:
        for t in (e, e - 1e-9, edge_threshold(e)):
            times += [t, math.nextafter(t, -math.inf), math.nextafter(t, math.inf)]
    return times


def test_fault_gain_is_the_injector_to_the_bit():
    """FaultGain (C++: a time table of gains times the lagged speed) gives the FaultInjector's
    numbers exactly, at every step and at the floats either side of every switching instant
    (t + 1e-9 ≥ onset, the kernel's edge rule): one fault per rotor, loe and total, permanent
    and ended, onsets on and off the 1 ms grid."""
    faults = [RotorFault(3, 0.1, 1.0), RotorFault(1, 0.37, 0.4573, until=2.2001),
              RotorFault(2, kind="total", t=0.0),
              RotorFault(4, 0.9999, 2.5, until=2.7)]  # fmt: skip
    gain, injector = FaultGain(faults), FaultInjector(faults, vehicle=CRAZYFLIE)
    cg, ci = gain.CreateDefaultContext(), injector.CreateDefaultContext()
    rng = np.random.default_rng(1)
    times = _edge_times([1.0, 0.4573, 2.2001, 0.0, 2.5, 2.7])
    switched = 0
    for t in times:
        w = rng.uniform(100.0, W_MAX, 4)
        for ctx, block in ((cg, gain), (ci, injector)):
            ctx.SetTime(t)
            block.GetInputPort("rotor_speed").FixValue(ctx, w)
        for port in ("rotor_speed", "effectiveness"):
            a = gain.GetOutputPort(port).Eval(cg)
            b = injector.GetOutputPort(port).Eval(ci)
            assert np.array_equal(a, b), (t, port, a - b)
        switched += gain.GetOutputPort("effectiveness").Eval(cg)[0] != 1.0
    assert switched > 100  # rotor 1's window was crossed
    assert make_fault_injector(faults).__class__ is FaultGain
    for other in ([RotorFault(1, 0.1, 1.0, ramp=0.5)], [RotorFault(1, t=1.0, kind="lock")],
                  [RotorFault(1, 0.1, 1.0), RotorFault(1, 0.2, 2.0)],
                  [RotorFault(2, 0.1, 1.0, on=0.2, off=0.3)]):  # fmt: skip
        assert abrupt_gain_table(other) is None
        assert isinstance(make_fault_injector(other, vehicle=CRAZYFLIE), FaultInjector)
        with pytest.raises(ValueError, match="FaultGain takes"):
            FaultGain(other)


def test_edge_threshold_is_the_kernels_switching_instant():
    for edge in (0.0, 1.0, 14.5, 23.0, 0.4573, 1e3 / 3):
        t = edge_threshold(edge)
        assert t + 1e-9 >= edge and math.nextafter(t, -math.inf) + 1e-9 < edge


@pytest.mark.parametrize(
    "faults",
    [
        [{"rotor": 1, "loss": 0.2, "t": 0.5, "ramp": 0.3},
         {"rotor": 3, "kind": "hardover", "t": 1.2, "until": 1.4}],
        [{"rotor": 2, "loss": 0.3, "t": 0.7}, {"rotor": 4, "kind": "total", "t": 1.5}],
    ],
)  # fmt: skip
def test_logged_effectiveness_is_the_injectors_port(faults):
    """Without lock or float faults, ``effectiveness`` and ``control_actual`` are computed after
    the flight from the logged lagged speed (flight.derived_signals): at each logged instant
    they are the FaultInjector's ``effectiveness`` port and eq 2.47 of its ``rotor_speed``
    port, evaluated on that instant and speed, to the bit."""
    s = scenario_from_mapping({**json.loads(json.dumps(HOVER)), "faults": faults})
    log = simulate(s)
    injector = FaultInjector(s.faults, vehicle=CRAZYFLIE)
    ctx = injector.CreateDefaultContext()
    rows = range(0, len(log.t), 7)
    port_eff, port_speed = [], []
    for n in rows:
        ctx.SetTime(log.t[n])
        injector.GetInputPort("rotor_speed").FixValue(ctx, log.signals["rotor_speed"][n])
        port_eff.append(injector.GetOutputPort("effectiveness").Eval(ctx))
        port_speed.append(injector.GetOutputPort("rotor_speed").Eval(ctx))
    np.testing.assert_array_equal(log.signals["effectiveness"][rows], port_eff)
    np.testing.assert_array_equal(log.signals["control_actual"][rows],
                                  mix(np.array(port_speed), CRAZYFLIE))  # fmt: skip
    assert np.any(np.array(port_eff) < 0.9)  # the faults acted


@pytest.mark.parametrize("fault", [RotorFault(1, 0.1, 1.0, until=1e30), RotorFault(2, 0.3, 1e30),
                                   RotorFault(3, kind="total", t=0.5, until=math.inf)])
def test_fault_gain_takes_edges_that_never_come(fault):
    """An onset or end beyond any flight (1e30 s, ∞) is "never": the table is built (Drake
    refuses breaks that do not increase, and 1e30 + 1e9 == 1e30) and gives the injector's
    numbers before and long after the other edge."""
    gain, injector = FaultGain([fault]), FaultInjector([fault], vehicle=CRAZYFLIE)
    cg, ci = gain.CreateDefaultContext(), injector.CreateDefaultContext()
    w = np.array([900.0, 1000.0, 1100.0, 1200.0])
    for t in (0.0, 0.9, 1.0, 2.0, 3600.0, 1e8):
        for ctx, block in ((cg, gain), (ci, injector)):
            ctx.SetTime(t)
            block.GetInputPort("rotor_speed").FixValue(ctx, w)
        for port in ("rotor_speed", "effectiveness"):
            assert np.array_equal(gain.GetOutputPort(port).Eval(cg),
                                  injector.GetOutputPort(port).Eval(ci)), (t, port)  # fmt: skip


def test_a_fault_edge_that_never_comes_flies_on_the_command_line(tmp_path):
    from aerialftc.cli import main

    out = tmp_path / "fly"
    args = ["fly", "quad-tuning", "--fault", "1:0.1@0.1,until=1e30", "--duration", "0.2",
            "--quiet", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    assert (out / "summary.json").is_file()
