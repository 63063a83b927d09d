# ---
# jupyter:
#   jupytext:
#     formats: py:percent
# ---

# %% [markdown]
# # 2. Write your own controller and fly it beside AISMC_ph
#
# A user controller is a factory `make(vehicle, period, gains) -> LeafSystem`, named
# `"module:factory"` wherever a controller is named (a scenario's `[controller] name`,
# `--controller`). Its ports (checked when the diagram is built, a mismatch is one line):
#
# | port | size | |
# |---|---|---|
# | input `state` | 21 | thesis coordinates (`aerialftc.frames`) |
# | input `reference` | 12 | X, Y, Z, ψ; rates; accelerations |
# | input `effectiveness_estimate` | 4 | optional, the FDD's estimate |
# | output `control` | 4 | U1 [N], U2..U4 [N·m] |
# | output `attitude_reference` | 2 | optional φ_d, θ_d (logged; else zeros) |
# | output `sliding_surface` | 6 | optional (logged; else zeros) |
#
# The example `mymod.py` beside this file is a cascaded PD on the thesis's model terms; its
# folder must be importable (`PYTHONPATH=docs/tutorials`, or `sys.path` as here).

# %%
import sys
from pathlib import Path

here = Path(__file__).resolve().parent if "__file__" in globals() else Path("docs/tutorials")
sys.path.insert(0, str(here))

import inspect  # noqa: E402

import mymod  # noqa: E402

print(inspect.getsource(mymod.make))

# %% [markdown]
# Fly `am-hover-fault` (LARGE_AM at 2 m, rotor 1 at 70 % from 9 s) with both controllers.

# %%
from aerialftc.diagrams.flight import make_ftc_diagram, simulate  # noqa: E402
from aerialftc.scenario import load_scenario  # noqa: E402

base = load_scenario("am-hover-fault")
mine = base.replace(controller="mymod:make", gains={}, gains_preset="")
built = make_ftc_diagram(mine)  # the ports are checked here
print(built.diagram.GetSubsystemByName("controller"))
logs = {"AISMC_ph": simulate(base), "mymod:make": simulate(built)}
for name, log in logs.items():
    e = abs(log.tracking_error()[log.t > 9.0]).max(axis=0)
    print(
        f"{name:11s} {log.status}: max |e| after the fault X {e[0]:.3f} Y {e[1]:.3f} Z {e[2]:.3f} m"
    )
assert all(log.status == "completed" for log in logs.values())

# %% [markdown]
# From the command line the same flight writes a run directory (log, plots, summary.json):
#
# ```
# PYTHONPATH=docs/tutorials aerialftc fly am-hover-fault --controller mymod:make
# ```
#
# The fast engine flies the shipped controllers only; `--engine fast` with a user controller
# is refused in one line.
