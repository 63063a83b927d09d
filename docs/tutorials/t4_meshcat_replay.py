# ---
# jupyter:
#   jupytext:
#     formats: py:percent
# ---

# %% [markdown]
# # 4. Open a flight in Meshcat and replay it
#
# Meshcat is started by you (a notebook or the command line), never inside the library. A flight
# recorded in a `FlightLog` is drawn (the mission) and replayed as a Meshcat animation; the
# animation saves as one self-contained HTML file.

# %%
import tempfile
from pathlib import Path

from pydrake.geometry import StartMeshcat

from aerialftc.diagrams.flight import simulate
from aerialftc.diagrams.visual import draw_mission, record_replay, replay_html
from aerialftc.scenario import load_scenario

scenario = load_scenario("am-hover-fault").replace(duration=10.0)
log = simulate(scenario)
meshcat = StartMeshcat()
print("open", meshcat.web_url())
draw_mission(meshcat, scenario, log)
record_replay(meshcat, scenario, log)
out = Path(tempfile.mkdtemp(prefix="aerialftc-replay-")) / "replay.html"
out.write_text(replay_html(meshcat, scenario, log))
print(f"replay saved: {out} ({out.stat().st_size / 1e6:.1f} MB)")
assert out.stat().st_size > 10_000

# %% [markdown]
# From the command line: `aerialftc fly am-hover-fault --meshcat` writes `replay.html` in the
# run directory, and `aerialftc replay RUN_DIR` re-opens a saved flight in a live Meshcat
# (`--from S --to S` cut it to a window, e.g. the seconds after a fault).
