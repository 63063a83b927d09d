"""User controllers ("package.module:factory"): loading, port checks, gains, flying in the diagram.

The factories below are this module's own (``tests.test_user_controller:...``, importable from the
repository root), plus the documented example ``docs/tutorials/mymod.py``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.framework import LeafSystem

from aerialftc.cli import main
from aerialftc.controllers.user import (
    Gain,
    check_ports,
    declared_gains,
    is_user_controller,
    make_user_controller,
    tunable,
    user_gains,
)
from aerialftc.diagrams.flight import simulate
from aerialftc.scenario import ScenarioError, load_scenario, resolve_gains, scenario_from_mapping
from aerialftc.systems.controller import SlidingModeController
from aerialftc.vehicles import GRAVITY

TUTORIALS = Path(__file__).resolve().parents[1] / "docs" / "tutorials"
HERE = "tests.test_user_controller"


def shipped_aismc(vehicle, period, gains):
    """The shipped AISMC_ph with am-hover-fault's Table 6.4 gains, as a user controller."""
    return SlidingModeController(
        vehicle, "AISMC_ph", resolve_gains(load_scenario("am-hover-fault")), period=period
    )


class _Ports(LeafSystem):
    def __init__(self, inputs, outputs):
        super().__init__()
        for name, size in inputs:
            self.DeclareVectorInputPort(name, size)
        for name, size in outputs:
            self.DeclareVectorOutputPort(
                name, size, lambda c, o: o.SetFromVector(np.zeros(o.size()))
            )


class _Hover(LeafSystem):
    """U = (m g, 0, 0, 0) held: no attitude_reference, no sliding_surface."""

    def __init__(self, vehicle):
        super().__init__()
        self.DeclareVectorInputPort("state", 21)
        self.DeclareVectorInputPort("reference", 12)
        u = np.array([vehicle.mass * GRAVITY, 0.0, 0.0, 0.0])
        self.DeclareVectorOutputPort("control", 4, lambda c, o: o.SetFromVector(u))


def wrong_state_size(vehicle, period, gains):
    return _Ports([("state", 12), ("reference", 12)], [("control", 4)])


def wrong_input_name(vehicle, period, gains):
    return _Ports([("x", 21), ("reference", 12)], [("control", 4)])


def extra_input(vehicle, period, gains):
    return _Ports([("state", 21), ("reference", 12), ("wind", 3)], [("control", 4)])


def no_control(vehicle, period, gains):
    return _Ports([("state", 21), ("reference", 12)], [("u", 4)])


def raises(vehicle, period, gains):
    raise RuntimeError("gain table missing")


def not_a_system(vehicle, period, gains):
    return 42


def hover(vehicle, period, gains):
    return _Hover(vehicle)


@tunable(k=(1.0, 0.5, 2.0))
def with_gain(vehicle, period, gains):
    assert gains == {"k": gains["k"]} and 0.5 <= gains["k"] <= 2.0
    return _Hover(vehicle)


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("am-hover-fault")


def test_names():
    assert is_user_controller("mymod:make") and is_user_controller("a.b_c.d:f1")
    for bad in ("AISMC_ph", "mymod", "a:b:c", "1mod:make", "mod:", ":make", "mod:ma-ke"):
        assert not is_user_controller(bad), bad


@pytest.mark.parametrize(
    "factory, message",
    [
        ("nomodule_xyz:make", "no module named 'nomodule_xyz' (is its folder on PYTHONPATH?)"),
        (f"{HERE}:nothere", f"module '{HERE}' has no 'nothere'"),
        (f"{HERE}:raises", "the factory raised RuntimeError: gain table missing"),
        (f"{HERE}:not_a_system", "the factory returned int, not a pydrake LeafSystem"),
        (f"{HERE}:wrong_state_size", "input port 'state' has size 12, needs 21"),
        (f"{HERE}:wrong_input_name", "no input port 'state' (size 21); its input ports: x, "),
        (f"{HERE}:extra_input", "input port 'wind' is not one the diagram connects"),
        (f"{HERE}:no_control", "no output port 'control' (size 4); its output ports: u"),
    ],
)
def test_each_failure_is_one_line(scenario, factory, message):
    with pytest.raises(ValueError) as err:
        make_user_controller(factory, scenario.vehicle, 0.002)
    assert message in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(
    "factory, message",
    [
        ("nomodule_xyz:make", "no module named 'nomodule_xyz'"),
        (f"{HERE}:nothere", "has no 'nothere'"),
        (f"{HERE}:raises", "the factory raised RuntimeError"),
        (f"{HERE}:wrong_state_size", "input port 'state' has size 12, needs 21"),
        (f"{HERE}:wrong_input_name", "no input port 'state'"),
    ],
)
def test_cli_one_line_exit_2(tmp_path, capsys, factory, message):
    rc = main(["fly", "am-hover-fault", "--controller", factory, "--out", str(tmp_path / "r"),
               "--quiet"])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and message in err
    assert err.startswith("aerialftc: error: ")
    assert not (tmp_path / "r").exists()


def test_fast_engine_refuses_in_one_line(tmp_path, capsys):
    rc = main(["fly", "am-hover-fault", "--controller", f"{HERE}:hover", "--engine", "fast",
               "--out", str(tmp_path / "r")])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "fast engine flies the SMC family" in err


def test_check_ports_accepts_the_documented_set():
    check_ports(_Ports([("state", 21), ("reference", 12), ("effectiveness_estimate", 4)],
                       [("control", 4), ("attitude_reference", 2), ("sliding_surface", 6),
                        ("debug", 7)]))  # fmt: skip
    with pytest.raises(ValueError, match="output port 'attitude_reference' has size 3, needs 2"):
        check_ports(_Ports([("state", 21), ("reference", 12)],
                           [("control", 4), ("attitude_reference", 3)]))  # fmt: skip


def test_declared_gains_and_bounds():
    name = f"{HERE}:with_gain"
    assert declared_gains(name) == {"k": Gain(1.0, 0.5, 2.0)}
    assert user_gains(name, {}) == {"k": 1.0}
    assert user_gains(name, {"k": 1.5}) == {"k": 1.5}
    with pytest.raises(ValueError, match=r"gain k = 3 outside its bounds \[0.5, 2\]"):
        user_gains(name, {"k": 3.0})
    with pytest.raises(ValueError, match="'kp' is not a declared gain \\(declared: k\\)"):
        user_gains(name, {"kp": 1.0})
    with pytest.raises(ValueError, match="lo < hi and lo <= default <= hi"):
        tunable(k=(3.0, 0.5, 2.0))


def test_scenario_gains_table(scenario):
    data = {"name": "u", "duration": 1.0, "vehicle": "LARGE_AM",
            "controller": {"name": f"{HERE}:with_gain", "gains": {"k": 1.25}},
            "mission": {"waypoints": [[0, 0, 0, 2, 0], [1, 0, 0, 2, 0]]}}  # fmt: skip
    s = scenario_from_mapping(data)
    assert s.gains == {"k": 1.25}
    assert 'name = "tests.test_user_controller:with_gain"' in s.to_toml()
    data["controller"]["gains"] = {"k": 9.0}
    with pytest.raises(ScenarioError, match="outside its bounds"):
        scenario_from_mapping(data)
    data["controller"]["gains"] = {"k": "high"}
    with pytest.raises(ScenarioError, match="k"):
        scenario_from_mapping(data)


def test_shipped_controller_through_the_user_path_flies_identically(scenario):
    """The user path only builds the block: the same LeafSystem named as 'module:factory'
    flies bit for bit as the shipped name (every logged signal)."""
    s = scenario.replace(duration=3.0)
    ref = simulate(s)
    user = simulate(s.replace(controller=f"{HERE}:shipped_aismc", gains={}, gains_preset=""))
    assert ref.status == user.status == "completed"
    assert set(ref.signals) == set(user.signals)
    for name in ref.signals:
        np.testing.assert_array_equal(user.signals[name], ref.signals[name], err_msg=name)


def test_missing_optional_outputs_log_zeros(scenario):
    s = scenario.replace(controller=f"{HERE}:hover", gains={}, gains_preset="", duration=0.2,
                         faults=())  # fmt: skip
    log = simulate(s)
    assert log.status == "completed"
    np.testing.assert_array_equal(log.signals["attitude_reference"], 0.0)
    np.testing.assert_array_equal(log.signals["sliding_surface"], 0.0)
    # the held U1 is m g exactly (the vehicle's total mass, quadrotor and arm)
    np.testing.assert_allclose(log.signals["control"][:, 0], s.vehicle.mass * GRAVITY, rtol=0)


def test_documented_example_holds_hover(scenario, monkeypatch):
    """docs/tutorials/mymod.py flies am-hover-fault's hover: before the fault (t < 9 s) the
    height stays within 5 cm of 2 m and U1 averages the weight m g within 1 % (a PD with no
    integral: the arm's motion is its only disturbance)."""
    monkeypatch.syspath_prepend(str(TUTORIALS))
    sys.modules.pop("mymod", None)
    s = scenario.replace(controller="mymod:make", gains={}, gains_preset="")
    log = simulate(s)
    assert log.status == "completed"
    before = (log.t > 1.0) & (log.t < 9.0)
    assert np.max(np.abs(log.signals["state"][before, 2] - 2.0)) < 0.05
    u1 = log.signals["control"][before, 0]
    assert abs(np.mean(u1) / (s.vehicle.mass * GRAVITY) - 1.0) < 0.01
    # the logged attitude reference is the controller's own output, not zeros
    assert np.max(np.abs(log.signals["attitude_reference"][log.t > 9.5])) > 1e-3


def test_tuning_problem_flies_the_declared_gains(scenario, monkeypatch):
    """UserGainTuningProblem's decision vector is the declared gains within their bounds, and
    an evaluation is the Drake flight of the scenario with those gains (same objectives)."""
    from aerialftc.tuning.problem import log_objectives
    from aerialftc.tuning.user import UserGainTuningProblem

    monkeypatch.syspath_prepend(str(TUTORIALS))
    s = scenario.replace(duration=2.0, faults=(), gains={}, gains_preset="",
                         controller="mymod:make")  # fmt: skip
    p = UserGainTuningProblem(s)
    assert p.var_labels == ["kp_xy", "kd_xy", "kp_z", "kd_z", "kp_att", "kd_att"]
    np.testing.assert_array_equal(p.xl, [0.2, 0.2, 0.5, 0.5, 10.0, 2.0])
    np.testing.assert_array_equal(p.xu, [10.0, 10.0, 30.0, 20.0, 800.0, 80.0])
    np.testing.assert_array_equal(p.nominal, [2.0, 2.5, 6.0, 4.0, 150.0, 20.0])
    x = p.nominal * 1.5
    ev = p.evaluate_gains(x)
    flown = p.scenario_for(x)
    assert flown.gains == dict(zip(p.var_labels, x, strict=True))
    log = simulate(flown)
    assert ev.status == log.status == "completed"
    np.testing.assert_array_equal(ev.F, log_objectives(log, flown, p.objectives, p.dofs))


def test_tune_and_pick_a_user_controller(tmp_path, capsys, monkeypatch):
    monkeypatch.syspath_prepend(str(TUTORIALS))
    toml = load_scenario("am-hover-fault").replace(duration=2.0, faults=()).to_toml()
    path = tmp_path / "short.toml"
    path.write_text(toml)
    out = tmp_path / "tune"
    rc = main(["tune", str(path), "--controller", "mymod:make", "--engine", "drake",
               "--pop", "2", "--gens", "1", "--out", str(out)])  # fmt: skip
    assert rc == 0, capsys.readouterr().err
    assert main(["pick", str(out), "--method", "knee", "--out", str(tmp_path / "g.toml")]) == 0
    picked = load_scenario(tmp_path / "g.toml")
    assert picked.controller == "mymod:make" and set(picked.gains) == {
        "kp_xy", "kd_xy", "kp_z", "kd_z", "kp_att", "kd_att"}  # fmt: skip
    rc = main(["tune", str(path), "--controller", "mymod:make", "--engine", "fast",
               "--out", str(tmp_path / "t2")])  # fmt: skip
    assert rc == 2 and "tuned with --engine drake" in capsys.readouterr().err
