"""The fast engine in the Crazyflie firmware structure of Ch 7 against the Drake diagram
(aerialftc.engine vs aerialftc.diagrams.crazyflie).

Both call one kernel per equation: the controller's update is
:func:`aerialftc.systems.crazyflie.crazyflie_controller_step` (SMC on X, Y, Z, ψ or the firmware
Mellinger, the firmware's attitude law, the commands), the rotors are commanded through the
power distribution (7.1) kernel, the PWM fault and the inverse of 2.86, and the plant is
stepped as the discrete MultibodyPlant steps it. So every logged signal agrees to rounding:
measured here within 1e-9 of each signal's scale (max(1, max |x|); the commands are in PWM
units of ~5e4) over 4 s cuts of the shipped scenarios, the PWM fault at 2 s.

The aerial manipulator's cut carries a small constant wrench and a mission that moves every
DoF: at rest, the first updates see surfaces of rounding size (1e-20: the arm's coupling
computed by RNE in the engine, by the MultibodyPlant in Drake), and AISMC_p's sgn reaching law
turns their random signs into a full switching gain (measured without them: 288 PWM apart at
the first update, 2e-3 in the surfaces after 4 s). Off rest the laws see the same signs.
"""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from aerialftc import engine
from aerialftc.diagrams.flight import simulate
from aerialftc.scenario import resolve_gains, scenario_from_mapping
from aerialftc.scenarios import __file__ as _scenarios_init

TOLERANCE = 1e-9  # of each signal's scale max(1, max |x|)


def _cut(name: str, *, controller=None, fdd=None, moving=False, duration=4.0, firmware=None,
         loss=None):  # fmt: skip
    """A shipped Crazyflie scenario cut to ``duration`` s, its PWM fault at 2 s (arm: one
    cycle from 1 s to 3 s); ``moving``: a climb with X, Y and yaw moving and a small constant
    body wrench (module docstring); ``firmware``: the release (its motor saturation rule);
    ``loss``: the fault's size."""
    path = _scenarios_init.replace("__init__.py", f"{name}.toml")
    with open(path, "rb") as f:
        data = tomllib.load(f)
    data["duration"] = duration
    for fault in data.get("faults", []):
        fault["t"] = 2.0
        fault["loss"] = fault["loss"] if loss is None else loss
    if firmware:
        data["controller"]["firmware"] = firmware
    if data["mission"].get("arm_cycles"):
        data["mission"]["arm_cycles"] = [[1.0, 2.0]]
    if controller:
        data["controller"] = {k: v for k, v in data["controller"].items()
                              if k not in ("preset", "gains")}  # fmt: skip
        data["controller"]["name"] = controller
    if moving:
        data["mission"]["waypoints"] = [[0.0, 0.0, 0.0, 0.0, 0.0], [duration, 0.2, 0.1, 1.0, 0.3]]
        data["disturbances"] = [{"t_start": 0.0, "t_end": duration, "force": [0.002, -0.002, 0.001],
                                 "torque": [2e-6, -2e-6, 1e-6]}]  # fmt: skip
    if fdd:
        data["fdd"] = {"mode": fdd}
    return scenario_from_mapping(data)


def _assert_signals_agree(fast, drake):
    assert fast.status == drake.status == "completed"
    np.testing.assert_allclose(fast.t, drake.t, atol=1e-12)
    common = set(fast.signals) & set(drake.signals)
    # Drake alone logs the controller's whole state vector (its held outputs are the signals)
    assert set(drake.signals) - common == {"controller_state"}
    assert set(fast.signals) - common == set()
    for name in sorted(common):
        a, b = np.asarray(fast.signals[name]), np.asarray(drake.signals[name])
        if name == "state":  # accelerations: the model's derivative vs the step's (engine doc)
            a, b = a[:, :12], b[:, :12]
        scale = max(1.0, float(np.max(np.abs(b))))
        worst = float(np.max(np.abs(a - b)))
        assert worst <= TOLERANCE * scale, f"{name}: {worst:.3g} apart (scale {scale:.3g})"


@pytest.mark.parametrize(
    "name, options",
    [
        ("cf-hover-fault", {}),  # ISMC_h, R3's PWM at 80 % from 2 s
        ("cf-hover-fault", {"fdd": "perfect"}),  # active: PWM / f̂ (Fig 7.3)
        ("cf-hover-fault", {"controller": "Mellinger"}),  # the whole firmware Mellinger
        ("cfam-hover-fault", {"moving": True}),  # AISMC_p, the arm cycling, R4 at 90 %
        ("cf-hover-fault", {"fdd": "nn"}),  # the shipped CRAZYFLIE bank (Fig 7.3)
        ("cfam-hover-fault", {"moving": True, "fdd": "nn"}),  # the shipped CRAZYFLIE_AM bank
    ],
    ids=["cf-ISMC_h", "cf-perfect-fdd", "cf-Mellinger", "cfam-AISMC_p", "cf-nn", "cfam-nn"],
)
def test_fast_engine_flies_the_firmware_structure_as_the_diagram(name, options):
    scenario = _cut(name, **options)
    _assert_signals_agree(engine.fly(scenario), simulate(scenario))


def test_a_population_flies_each_gain_set_as_its_own_flight():
    """Three gain sets at once (as tuning flies them): particle 1, the scenario's gains, is the
    single flight, bit for bit; the PWM fault factor is the effectiveness logged."""
    from aerialftc.controllers import tuning_labels
    from aerialftc.tuning.fast import FastGainTuningProblem

    scenario = _cut("cf-hover-fault", duration=3.0)
    problem = FastGainTuningProblem(scenario)
    x = np.clip(problem.nominal * np.array([[0.9], [1.0], [1.1]]), problem.xl, problem.xu)
    batch = engine.simulate_population(problem.scenario, problem.full_vector(x))
    single = engine.simulate_population(
        problem.scenario, problem.full_vector(problem.nominal[None])
    )
    # roll and pitch are the Mellinger's: not decision variables (4 of 6 columns per field)
    assert problem.n_var == len(tuning_labels(scenario.controller)) * 4 // 6
    assert not any(lab.endswith(("_roll", "_pitch")) for lab in problem.var_labels)
    evals = problem.evaluate_population(x)
    assert [e.status for e in evals] == ["completed"] * 3
    # the flown scenario's four-entry lists resolve to the gains of the vector (pick's check)
    again = resolve_gains(problem.scenario_for(x[0])).as_dict()
    for key, value in problem.gains(x[0]).as_dict().items():
        np.testing.assert_array_equal(again[key], value)
    np.testing.assert_array_equal(batch.pose[1], single.pose[0])
    np.testing.assert_array_equal(batch.control[1], single.control[0])
    assert np.all(batch.status == "completed")
    assert np.max(np.abs(batch.pose[0] - batch.pose[1])) > 1e-6  # other gains, another flight
    f = batch.effectiveness
    np.testing.assert_array_equal(f[batch.t < 2.0 - 1e-9], 1.0)
    np.testing.assert_allclose(f[batch.t > 2.0 + 1e-9, 2], 0.8)  # R3's PWM at 80 %


@pytest.mark.parametrize(
    "change, message",
    [
        ({"faults": [{"rotor": 1, "kind": "lock", "t": 1.0}]}, "scales the desired PWM"),
        ({"controller": {"name": "PID", "structure": "crazyflie"}}, "SMC family"),
    ],
    ids=["lock-fault", "pid"],
)
def test_what_the_engine_cannot_fly_in_the_firmware_structure_is_one_line(change, message):
    path = _scenarios_init.replace("__init__.py", "cf-hover-fault.toml")
    with open(path, "rb") as f:
        data = tomllib.load(f)
    data.update(change)
    try:
        scenario = scenario_from_mapping(data)
    except ValueError as err:  # the schema may refuse it first: also one line
        assert "\n" not in str(err)
        return
    with pytest.raises(ValueError, match=message) as err:
        engine.check_supported(scenario)
    assert "\n" not in str(err.value)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["cf-hover-fault", "cf-sysid"])
def test_whole_shipped_flights_agree_with_the_diagram(name):
    """The whole 30 s hover (PWM fault at 15 s) and the 24 s identification flight."""
    from aerialftc.scenario import load_scenario

    scenario = load_scenario(name)
    _assert_signals_agree(engine.fly(scenario), simulate(scenario))


def test_the_2026_saturation_rule_flies_the_same_in_both_engines():
    """controller.firmware = "2026.08": the power distribution takes the largest overshoot off
    all four motors (firmware commit d92c7205). A 15 % PWM fault on the arm-cycling AM saturates
    the motors (hover needs 86 % of the register), so the rule acts, in both engines alike."""
    scenario = _cut("cfam-hover-fault", moving=True, loss=0.15, firmware="2026.08")
    fast = engine.fly(scenario)
    assert fast.signals["saturated"].mean() > 0.05
    _assert_signals_agree(fast, simulate(scenario))
