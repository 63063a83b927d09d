# ---
# jupyter:
#   jupytext:
#     formats: py:percent
# ---

# %% [markdown]
# # 3. Tune your controller (Drake engine) and score it with `bench`
#
# `mymod.make` declares its gains with `@tunable(name=(default, lo, hi), ...)`; `tune --engine
# drake` searches them within the bounds, flying the full diagram for each candidate. A small
# budget here (4 particles, 1 generation, a 10 s flight with the fault at 6 s).

# %%
import sys
import tempfile
from pathlib import Path

here = Path(__file__).resolve().parent if "__file__" in globals() else Path("docs/tutorials")
sys.path.insert(0, str(here))

from aerialftc.scenario import load_scenario  # noqa: E402
from aerialftc.systems.faults import RotorFault  # noqa: E402
from aerialftc.tuning.pareto import pick  # noqa: E402
from aerialftc.tuning.runner import tune  # noqa: E402

work = Path(tempfile.mkdtemp(prefix="aerialftc-tutorial-"))
s = load_scenario("am-hover-fault").replace(
    controller="mymod:make",
    gains={},
    gains_preset="",
    duration=10.0,
    faults=(RotorFault(rotor=1, loss=0.3, t=6.0),),
)
result = tune(s, algorithm="mopso", pop=4, gens=1, seed=0, out_dir=work / "tune", engine="drake")
row, tuned, path = pick(work / "tune", "knee")
print("picked:", {k: round(v, 3) for k, v in tuned.gains.items()})

# %% [markdown]
# `aerialftc tune SCENARIO --controller mymod:make --engine drake` and `aerialftc pick DIR` do
# the same from the command line.
#
# Now the standard suite: the same faults, seed and scoring for every controller; `bench`
# flies each controller with its default gains, so the tuned gains become the defaults of a
# second factory, `mymod:make_tuned` (made here, in this process). With `shipped=False` only
# the named controllers fly (the command line flies the ten SMCs, Mellinger and PID beside
# them: `aerialftc bench mymod:make --quick`).

# %%
import mymod  # noqa: E402

from aerialftc.controllers.user import tunable  # noqa: E402
from aerialftc.studies.bench import run_bench  # noqa: E402
from aerialftc.studies.bench_report import format_scores  # noqa: E402

declared = mymod.make.tunable_gains
mymod.make_tuned = tunable(**{k: (tuned.gains[k], g.lo, g.hi) for k, g in declared.items()})(
    lambda vehicle, period, gains: mymod.CascadedPD(vehicle, period, gains)
)
result = run_bench(["mymod:make_tuned", "AISMC_ph"], work / "bench", quick=True, shipped=False)
print(format_scores(result))
print("files:", sorted(p.name for p in (work / "bench").iterdir()))
assert (work / "bench" / "bench.html").is_file()
