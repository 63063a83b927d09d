"""``engine.preload``: the kernels of a flight loaded in a thread before the flight.

The fresh process matters (a test process has loaded the kernels already), so the flights run
in fresh processes: after ``preload(...).join()`` the step loop has exactly the signature the
real flight calls, which the flight then finds (it adds none); and the preloaded flight is, to
the bit, the flight of another fresh process that never preloaded.
"""

import subprocess
import sys

import numpy as np
import pytest

from aerialftc import engine
from aerialftc.scenario import load_scenario

# argv: scenario, duration, "preload" or "plain", the .npz to write the flight's signals to
_FRESH = """
import sys
import numpy as np
from aerialftc import engine
from aerialftc.engine.step import fly_population
from aerialftc.scenario import load_scenario
name, duration, mode, out = sys.argv[1:]
sc = load_scenario(name).replace(duration=float(duration))
assert len(fly_population.signatures) == 0, fly_population.signatures
if mode == "preload":
    engine.preload(sc).join()
loaded = list(fly_population.signatures)
log = engine.fly(sc)
np.savez(out, **log.signals)
print(len(loaded), len(fly_population.signatures), log.status)
"""


def _fresh_flight(tmp_path, name, duration, mode):
    out = tmp_path / f"{mode}.npz"
    run = subprocess.run([sys.executable, "-c", _FRESH, name, str(duration), mode, str(out)],
                         capture_output=True, text=True, timeout=600)  # fmt: skip
    assert run.returncode == 0, run.stderr[-2000:]
    with np.load(out) as d:
        return run.stdout.split(), {k: d[k] for k in d.files}


def test_preload_loads_the_flights_own_kernel_in_a_fresh_process(tmp_path):
    counts, _ = _fresh_flight(tmp_path, "sample-mission", 0.5, "preload")
    assert counts == ["1", "1", "completed"]


@pytest.mark.parametrize("name", ["am-hover-fault", "cf-hover-fault"])
def test_a_preloaded_flight_is_a_fresh_unpreloaded_processs_flight(tmp_path, name):
    """Two fresh processes, one preloading and one not: the same signals, bit for bit (a
    preload that left state behind in the kernels, or flew another variant, would differ)."""
    counts, preloaded = _fresh_flight(tmp_path, name, 0.4, "preload")
    assert counts[1:] == ["1", "completed"]
    counts, plain = _fresh_flight(tmp_path, name, 0.4, "plain")
    assert counts == ["0", "1", "completed"]
    assert set(preloaded) == set(plain)
    for key, a in plain.items():
        np.testing.assert_array_equal(preloaded[key], a, err_msg=key)


def test_preload_of_a_scenario_the_engine_refuses_says_nothing(capfd):
    sc = load_scenario("quad-tuning").replace(controller="PID", gains={}, gains_preset="")
    capfd.readouterr()
    thread = engine.preload(sc)
    thread.join(timeout=60)
    assert not thread.is_alive()
    out, err = capfd.readouterr()  # the thread's own failure: neither printed nor raised
    assert out == "" and err == ""
    with pytest.raises(ValueError) as raised:  # the flight names the problem, in one line
        engine.fly(sc)
    assert "controller" in str(raised.value) and "\n" not in str(raised.value)
