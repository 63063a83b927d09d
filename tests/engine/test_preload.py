"""``engine.preload``: the kernels of a flight loaded in a thread before the flight.

The fresh process matters (a test process has loaded the kernels already), so the check runs
in one: after ``preload(...).join()`` the step loop has exactly the signature the real flight
calls, which the flight then finds (it adds none), and the flight is the same as without it.
"""

import subprocess
import sys

import numpy as np

from aerialftc import engine
from aerialftc.scenario import load_scenario

_FRESH = """
from aerialftc import engine
from aerialftc.engine.step import fly_population
from aerialftc.scenario import load_scenario
sc = load_scenario("sample-mission").replace(duration=0.5)
assert len(fly_population.signatures) == 0, fly_population.signatures
engine.preload(sc).join()
loaded = list(fly_population.signatures)
log = engine.fly(sc)
print(len(loaded), len(fly_population.signatures), log.status)
"""


def test_preload_loads_the_flights_own_kernel_in_a_fresh_process():
    run = subprocess.run([sys.executable, "-c", _FRESH], capture_output=True, text=True,
                         timeout=600)  # fmt: skip
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.split() == ["1", "1", "completed"]


def test_a_preloaded_flight_is_the_same_flight():
    sc = load_scenario("am-hover-fault").replace(duration=0.4)
    before = engine.fly(sc)
    engine.preload(sc).join()
    after = engine.fly(sc)
    for name, a in before.signals.items():
        np.testing.assert_array_equal(after.signals[name], a, err_msg=name)


def test_preload_of_a_scenario_the_engine_refuses_says_nothing():
    sc = load_scenario("quad-tuning").replace(controller="PID", gains={}, gains_preset="")
    thread = engine.preload(sc)
    thread.join(timeout=60)
    assert not thread.is_alive()
    try:
        engine.fly(sc)
    except ValueError as err:  # the flight names the problem, in one line
        assert "controller" in str(err) and "\n" not in str(err)
    else:
        raise AssertionError("the fast engine flew a PID controller")
