"""The fast engine (aerialftc.engine; tuning in aerialftc.tuning.fast): speed and agreement.

Run::

    python benchmarks/fast_engine.py mopso                  # Table 5.4 MOPSO_1: 50 x 120 = 6,000
    python benchmarks/fast_engine.py mopso --pop 100 --gens 60 --drake 0
    python benchmarks/fast_engine.py scaling                # wall time vs population and length
    python benchmarks/fast_engine.py agreement --n 50       # fast vs Drake on n gain vectors
    python benchmarks/fast_engine.py compile                # first call with an empty numba cache
    python benchmarks/fast_engine.py agreement --scenario sample-mission --n 60 \
        --duration 4 --arm-cycle 0.5 2.0 --fault 3:0.1@1.5   # the arm, joint schedule
    python benchmarks/fast_engine.py agreement --scenario am-tuning --n 60 \
        --duration 10 --fault 3:0.1@8.5                      # the arm through CLIK (Ch 6.2)
    python benchmarks/fast_engine.py am-speed               # one AM evaluation, fast vs Drake
    python benchmarks/fast_engine.py cf-speed               # the Crazyflie hovers of Ch 7, both
    python benchmarks/fast_engine.py coverage               # fly farm-coverage with both engines
    python benchmarks/fast_engine.py am-population --baseline 7e9debc   # before and after

``mopso`` is ``aerialftc tune quad-tuning --engine fast --initial-spread 3`` in a temporary
directory (the thesis's 6,000-evaluation MOPSO took 5,655.6 s, Table 5.4); then, in the same
run, ``--drake`` evaluations (default 40) drawn from the vectors the run evaluated are flown
through the Drake diagram: cost per evaluation of both engines, their ratio, and how well the
stored fast objectives agree with Drake's on those vectors.
``scaling`` flies populations of 10 … 1,000 (nominal gains perturbed by ±10 %: most flights
complete, the costly case) for the 6 s mission, and a population of 100 within ±1 % of the
nominal gains for missions of 3 … 24 s (quad-tuning with its final hover held longer; the
nominal gains are not stable in a long hover, so many of these flights end early — the cost
is also given per plant step actually flown); times include the objectives.
``agreement`` flies the same vectors through both engines: 50 % log-uniform ×[1/3, 3] around
the nominal gains (most crash), 30 % ×[1/1.3, 1.3] (most complete), 20 % a sweep of the
attitude c1 from nominal to its upper bound (across the stability limit). It reports the worst
relative objective difference where both complete, the status agreement and the share of pairs
whose Pareto relation (i ≺ j, j ≺ i, neither) agrees.
``--duration`` cuts the scenario, ``--arm-cycle T0 D`` replaces its arm cycles by one from T0
lasting D (so a short flight moves the arm), ``--fault`` replaces its faults.
``am-speed`` flies the whole ``sample-mission`` (48 s, an arm cycle in each of two hovers, a
rotor fault) once through each engine, after one warm-up fast call: wall times and ratio.
``cf-speed`` does the same for the Crazyflie firmware structure of Ch 7: the whole
``cf-hover-fault`` (30 s, ISMC_h, R3's PWM at 80 % from 15 s) and ``cfam-hover-fault`` (30 s,
AISMC_p, the arm cycling, R4 at 90 %), one after the other in the same run, with the load
average before each (speed ratios measured on a shared machine are ratios within one run).
``coverage`` runs ``aerialftc fly farm-coverage --engine fast`` (after a short warm-up call,
so the one-off compile is not timed) and (unless ``--drake 0``: wall and CPU time of the fast
command only) ``--engine drake`` into temporary run directories and
compares their ``summary.json``: status, coverage fraction, samples collected, the sample miss
distances and every index of every DoF (worst relative difference), and the real-time factors.
``am-population`` times a population of ``--pop`` (default 20, Table 6.1) am-tuning evaluations
(``FastGainTuningProblem.evaluate_population``, objectives included; gains within
×[1/1.1, 1.1] of the defaults, seeded, so they complete) and the bare ``simulate_population``
call, the best of ``--repeat`` processes (each after a warm-up call); with ``--baseline REF``
the same in a subprocess on the library at git ref REF (``git archive`` into a temporary
directory), alternating with this tree in the same invocation (the load of a shared machine
drifts), with the largest relative difference of the two versions' objectives.
``compile`` times the first population call in a fresh process with an empty numba cache (what
a fresh checkout pays once; later processes load the cache).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from aerialftc.scenario import load_scenario
from aerialftc.tuning.fast import FastGainTuningProblem
from aerialftc.tuning.problem import GainTuningProblem

THESIS_S = 5655.6  # s, 6,000 evaluations (Ch 5.5)


def _around(problem, n, spread, rng):
    X = problem.nominal * spread ** rng.uniform(-1.0, 1.0, (n, problem.n_var))
    return np.clip(X, problem.xl, problem.xu)


def _timed_population(problem, X):
    """Wall time of one population call, completed flights, and plant steps actually flown
    (a failed flight stops early: t_end = duration·(2 − G), see GainTuningProblem)."""
    t0 = time.perf_counter()
    evs = problem.evaluate_population(X)
    wall = time.perf_counter() - t0
    sc = problem.scenario_for(problem.nominal)
    t_end = np.array([sc.duration * (2.0 - e.G) if e.G > 0 else sc.duration for e in evs])
    return wall, sum(e.status == "completed" for e in evs), np.sum(t_end) / sc.time_step


def scaling(args):
    rng = np.random.default_rng(0)
    p = FastGainTuningProblem(args.scenario, chunk=max(args.sizes))
    _timed_population(p, _around(p, 4, 1.1, rng))  # compile / load the cache outside the timing
    steps = round(args.scenario.duration / args.scenario.time_step)
    print(f"population size ({args.scenario.duration:g} s mission, {steps} plant steps):")
    for B in args.sizes:
        wall, done, flown = _timed_population(p, _around(p, B, 1.1, rng))
        print(
            f"  B={B:5d}: {wall:7.3f} s, {B / wall:7.1f} evaluations/s, "
            f"{wall / flown * 1e6:5.2f} µs per flown particle-step, 6,000 in "
            f"{6000 * wall / B:5.1f} s, {done}/{B} completed"
        )
    print("mission length (B = 100, gains within ±1 % of nominal, final hover held longer):")
    B = 100
    for duration in args.durations:
        s = _longer(args.scenario, duration)
        q = FastGainTuningProblem(s)
        n = round(duration / s.time_step)
        wall, done, flown = _timed_population(q, _around(q, B, 1.01, np.random.default_rng(1)))
        print(
            f"  {duration:5.1f} s ({n:6d} steps): {wall:7.3f} s, {B / wall:6.1f} evaluations/s, "
            f"{wall / flown * 1e6:5.2f} µs per flown particle-step, {done}/{B} completed "
            f"(mean flown {flown / B * s.time_step:.2f} s)"
        )


def _longer(scenario, duration):
    """``scenario`` with its last waypoint held until ``duration`` (and disturbances to it)."""
    wp = np.asarray(scenario.mission.waypoints, dtype=float)
    if duration > wp[-1, 0]:
        wp = np.vstack([wp, np.r_[duration, wp[-1, 1:]]])
    else:
        wp = wp[wp[:, 0] <= duration]
    dist = tuple(replace(d, t_end=max(d.t_end, duration)) for d in scenario.disturbances)
    return scenario.replace(
        duration=duration, mission=replace(scenario.mission, waypoints=wp), disturbances=dist
    )


def compile_time(args):
    code = (
        "import time, numpy as np\n"
        "from aerialftc.tuning.fast import FastGainTuningProblem\n"
        "p = FastGainTuningProblem('quad-tuning')\n"
        "t0 = time.perf_counter(); p.evaluate_population(np.tile(p.nominal, (2, 1)))\n"
        "print(time.perf_counter() - t0)\n"
    )
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for label in ("empty cache", "warm cache"):
            out = subprocess.run(
                [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
            )
            print(f"first population call, {label}: {float(out.stdout.split()[-1]):.1f} s")


def _dominance(F):
    """(n, n) relation: 1 where row i dominates row j, -1 where j dominates i, 0 neither."""
    le = np.all(F[:, None] <= F[None], axis=2) & np.any(F[:, None] < F[None], axis=2)
    return le.astype(int) - le.T.astype(int)


def agreement(args):
    fast = FastGainTuningProblem(args.scenario)
    drake = GainTuningProblem(args.scenario)
    rng = np.random.default_rng(args.seed)
    n_sweep, n_near = args.n // 5, (3 * args.n) // 10
    X = np.vstack(
        [_around(fast, args.n - n_sweep - n_near, 3.0, rng), _around(fast, n_near, 1.3, rng)]
    )
    sweep = np.tile(fast.nominal, (n_sweep, 1))
    for dof in ("roll", "pitch"):
        i = fast.var_labels.index(f"c1_{dof}")
        sweep[:, i] = np.geomspace(fast.nominal[i], fast.xu[i], n_sweep)
    X = np.vstack([X, sweep])
    t0 = time.perf_counter()
    ev_fast = fast.evaluate_population(X)
    wall_fast = time.perf_counter() - t0
    t0 = time.perf_counter()
    ev_drake = [drake.evaluate_gains(x) for x in X]
    wall_drake = time.perf_counter() - t0
    st_f = np.array([e.status for e in ev_fast])
    st_d = np.array([e.status for e in ev_drake])
    both = (st_f == "completed") & (st_d == "completed")
    Ff = np.array([e.F for e in ev_fast])[both]
    Fd = np.array([e.F for e in ev_drake])[both]
    rel = np.abs(Ff - Fd) / np.maximum(np.abs(Fd), 1e-300)
    t_f = np.array([e.G for e in ev_fast])
    t_d = np.array([e.G for e in ev_drake])
    rel_d, rel_f = _dominance(Fd), _dominance(Ff)
    iu = np.triu_indices(both.sum(), 1)
    pairs = (rel_d[iu] == rel_f[iu]).mean() if len(iu[0]) else float("nan")
    print(
        f"{args.n} vectors: fast {wall_fast:.2f} s in one call, Drake {wall_drake:.1f} s "
        f"({wall_drake / args.n:.2f} s per evaluation, {wall_drake / wall_fast:.0f}x)"
    )
    print(
        f"status agrees on {np.mean(st_f == st_d) * 100:.1f} % "
        f"(completed: fast {np.sum(st_f == 'completed')}, Drake {np.sum(st_d == 'completed')});"
        f" max |ΔG| {np.max(np.abs(t_f - t_d)):.2e}"
    )
    if both.any():
        print(
            f"objectives where both complete ({both.sum()}): max relative difference "
            f"{rel.max():.2e}, median {np.median(rel):.2e}; within 1e-6: "
            f"{np.mean(rel <= 1e-6) * 100:.2f} % of {rel.size}"
        )
        labels = np.array(fast.obj_labels)
        for j in np.argsort(rel.max(axis=0))[::-1][:3]:
            i = int(np.argmax(rel[:, j]))
            print(
                f"  worst {labels[j]}: relative {rel[i, j]:.2e} (fast {Ff[i, j]:.6g}, Drake "
                f"{Fd[i, j]:.6g}); that objective's max |Δ| {np.abs(Ff - Fd)[:, j].max():.2e}"
            )
    print(f"Pareto relation agrees on {pairs * 100:.1f} % of {len(iu[0])} pairs")


def mopso(args):
    from aerialftc.tuning.runner import RunStore, tune

    with tempfile.TemporaryDirectory() as tmp:
        warm = FastGainTuningProblem(args.scenario)  # compile / load the cache outside the timing
        warm.evaluate_population(np.tile(warm.nominal, (2, 1)))
        t0 = time.perf_counter()
        run = tune(
            args.scenario,
            algorithm="mopso",
            pop=args.pop,
            gens=args.gens,
            seed=args.seed,
            out_dir=Path(tmp) / "run",
            initial_spread=3.0,
            engine="fast",
        )
        wall = time.perf_counter() - t0
        store = RunStore(Path(tmp) / "run" / "evaluations.sqlite")
        stored = store.evaluations()
        store.close()
    done = sum(e.status == "completed" for e in stored)
    print(
        f"MOPSO pop {args.pop} × {args.gens} gens: {run.n_eval} evaluations ({run.n_flown} "
        f"flown, {done} completed) in {wall:.1f} s, front {len(run.F)}; thesis {THESIS_S} s: "
        f"{THESIS_S / wall * run.n_eval / 6000:.0f}x faster per evaluation"
    )
    if args.drake <= 0:
        return
    rng = np.random.default_rng(args.seed)
    pick = rng.choice(len(stored), size=min(args.drake, len(stored)), replace=False)
    drake = GainTuningProblem(args.scenario)
    t0 = time.perf_counter()
    ref = [drake.evaluate_gains(stored[i].x) for i in pick]
    wall_d = (time.perf_counter() - t0) / len(pick)
    wall_f = wall / run.n_flown
    print(
        f"Drake diagram on {len(pick)} of those vectors: {wall_d:.2f} s per evaluation; the "
        f"fast run {wall_f * 1e3:.2f} ms per evaluation (all costs included): "
        f"{wall_d / wall_f:.0f}x; 6,000 through Drake ≈ {6000 * wall_d:.0f} s"
    )
    st_f = np.array([stored[i].status for i in pick])
    st_d = np.array([e.status for e in ref])
    both = (st_f == "completed") & (st_d == "completed")
    msg = f"status agrees on {np.sum(st_f == st_d)}/{len(pick)}"
    if both.any():
        Ff = np.array([stored[i].F for i in pick])[both]
        Fd = np.array([e.F for e in ref])[both]
        rel = np.abs(Ff - Fd) / np.maximum(np.abs(Fd), 1e-300)
        msg += f"; objectives of the {both.sum()} completed in both: max relative {rel.max():.1e}"
    print(msg)


def am_speed(args):
    from aerialftc import engine
    from aerialftc.diagrams.flight import simulate
    from aerialftc.scenario import resolve_gains

    s = args.scenario
    load = f", load {os.getloadavg()[0]:.1f}" if hasattr(os, "getloadavg") else ""
    engine.fly(s.replace(duration=0.1))  # compile / load the cache outside the timing
    t0 = time.perf_counter()
    lf = engine.fly(s)
    wall_f = time.perf_counter() - t0
    gains = resolve_gains(s)
    t0 = time.perf_counter()
    r = engine.simulate_population(s, _batch_of(gains, args.n))
    wall_pop = time.perf_counter() - t0
    t0 = time.perf_counter()
    ld = simulate(s)
    wall_d = time.perf_counter() - t0
    err = np.abs(lf.signals["state"][:, :6] - ld.signals["state"][:, :6]).max()
    print(
        f"{s.name} ({s.duration:.0f} s{load}): fast {wall_f:.3f} s for one flight "
        f"({s.duration / wall_f:.0f}x real time), {wall_pop / args.n:.2f} s per flight in a "
        f"population of {args.n}; Drake {wall_d:.1f} s ({s.duration / wall_d:.1f}x real time); "
        f"ratio {wall_d / wall_f:.0f}x (one flight), {wall_d * args.n / wall_pop:.0f}x "
        f"(population); status {lf.status} / {ld.status}, max |Δpose| {err:.1e}, "
        f"completed in the population {np.sum(r.status == 'completed')}/{args.n}"
    )


def cf_speed(args):
    for name in ("cf-hover-fault", "cfam-hover-fault"):
        am_speed(argparse.Namespace(**{**vars(args), "scenario": load_scenario(name)}))


def coverage(args):
    import json

    from aerialftc import engine
    from aerialftc.cli import main as cli

    name = args.scenario.name if args.scenario.name != "quad-tuning" else "farm-coverage"
    with tempfile.TemporaryDirectory() as tmp:
        engine.fly(load_scenario(name).replace(duration=0.1))  # compile / load the cache
        summaries, walls, cpus = {}, {}, {}
        for eng in ("fast",) if args.drake <= 0 else ("fast", "drake"):
            out = Path(tmp) / eng
            t0, c0 = time.perf_counter(), time.process_time()
            cli(["fly", name, "--engine", eng, "--out", str(out), "--quiet"])
            walls[eng], cpus[eng] = time.perf_counter() - t0, time.process_time() - c0
            summaries[eng] = json.loads((out / "summary.json").read_text())
    f = summaries["fast"]
    if args.drake <= 0:
        print(
            f"{name} (fast): {f['status']}, {f['sim_time_s']:.1f} s sim; real-time factor "
            f"{f['real_time_factor']:.0f}x (flight), {f['sim_time_s'] / walls['fast']:.0f}x "
            f"(whole command: {walls['fast']:.1f} s wall, {cpus['fast']:.1f} s CPU); load "
            f"average {os.getloadavg()[0]:.2f}"
        )
        return
    d = summaries["drake"]
    worst, where = 0.0, ""
    for dof, idx in d["indices"].items():
        for k, vd in idx.items():
            vf = f["indices"][dof][k]
            if vd is None or vf is None:
                if vd != vf:
                    worst, where = float("inf"), f"{dof} {k}: {vf} vs {vd}"
                continue
            r = abs(vf - vd) / max(abs(vd), 1e-300)
            if r > worst:
                worst, where = r, f"{dof} {k} ({vf:.6g} vs {vd:.6g})"
    miss = np.nanmax(np.abs(np.array(f.get("sample_miss_distance_m") or [np.nan], dtype=float)
                            - np.array(d.get("sample_miss_distance_m") or [np.nan], dtype=float)))
    print(
        f"{name}: status {f['status']} / {d['status']}; coverage {f['coverage_fraction']:.9f} / "
        f"{d['coverage_fraction']:.9f}; samples {f['samples_collected']}/{f['samples_planned']} "
        f"/ {d['samples_collected']}/{d['samples_planned']}; max |Δ miss| {miss:.1e} m; worst "
        f"index relative difference {worst:.2e} at {where}"
    )
    print(
        f"real-time factor: fast {f['real_time_factor']:.0f}x (flight), "
        f"{f['sim_time_s'] / walls['fast']:.0f}x (whole command); Drake "
        f"{d['real_time_factor']:.2f}x; ratio {d['wall_time_s'] / f['wall_time_s']:.0f}x"
    )


_AM_POPULATION = """
import sys, time, numpy as np
from aerialftc.engine import simulate_population
from aerialftc.tuning.fast import FastGainTuningProblem
scenario, out = sys.argv[1], sys.argv[5]
pop, repeat, seed = (int(a) for a in sys.argv[2:5])
p = FastGainTuningProblem(scenario)
spread = 1.1 ** np.random.default_rng(seed).uniform(-1, 1, (pop, p.n_var))
X = np.clip(p.nominal * spread, p.xl, p.xu)
p.evaluate_population(X[:2])
walls, sims = [], []
for _ in range(repeat):
    t0 = time.perf_counter()
    evs = p.evaluate_population(X)
    walls.append(time.perf_counter() - t0)
    sc = p.scenario_for(p.nominal)
    t0 = time.perf_counter()
    simulate_population(sc, X)
    sims.append(time.perf_counter() - t0)
F = np.array([e.F for e in evs])
np.save(out, F)
import aerialftc
done = sum(e.status == "completed" for e in evs)
print(aerialftc.__file__, min(walls), min(sims), sc.duration, done)
"""


def am_population(args):
    trees = {"this tree": Path(__file__).resolve().parents[1]}
    with tempfile.TemporaryDirectory(prefix="am-population-") as tmp:
        if args.baseline:
            rev = subprocess.run(["git", "rev-parse", "--short", args.baseline], check=True,
                                 capture_output=True, text=True).stdout.strip()  # fmt: skip
            base = Path(tmp) / rev
            base.mkdir()
            archive = subprocess.Popen(["git", "archive", rev], stdout=subprocess.PIPE)
            subprocess.run(["tar", "-x", "-C", str(base)], stdin=archive.stdout, check=True)
            archive.wait()
            trees = {rev: base, **trees}
        F, best = {}, {}
        for _ in range(args.repeat):  # alternate the versions: the machine's load drifts
            for label, tree in trees.items():
                out = Path(tmp) / f"F-{label.replace(' ', '-')}.npy"
                res = subprocess.run(
                    [sys.executable, "-c", _AM_POPULATION, args.scenario.name, str(args.pop),
                     "1", str(args.seed), str(out)],
                    env={**os.environ, "PYTHONPATH": str(tree)}, cwd=tmp, check=True,
                    capture_output=True, text=True,
                )  # fmt: skip
                where, wall, sim, duration, done = res.stdout.split()[-5:]
                assert where.startswith(str(tree)), (where, tree)
                F[label] = np.load(out)
                old = best.get(label, (np.inf, np.inf))
                best[label] = (min(old[0], float(wall)), min(old[1], float(sim)))
                duration = float(duration)
        for label, (wall, sim) in best.items():
            print(
                f"[{label}] {args.scenario.name}, population {args.pop}: {wall:.3f} s "
                f"({wall / args.pop * 1e3:.1f} ms per evaluation, objectives included; "
                f"{args.pop * duration / wall:.0f}x real time), simulate_population {sim:.3f} s; "
                f"completed {done}/{args.pop} (best of {args.repeat})"
            )
        if len(best) == 2:
            (wb, sb), (wt, st) = best.values()
            print(f"this tree is {wb / wt:.2f}x faster per evaluation "
                  f"({sb / st:.2f}x in simulate_population)")  # fmt: skip
    if len(F) == 2:
        a, b = F.values()
        ok = np.isfinite(a) & np.isfinite(b)
        rel = np.abs(a - b)[ok] / np.maximum(np.abs(b[ok]), 1e-300)
        print(f"objectives, this tree vs {args.baseline}: max relative difference "
              f"{rel.max() if rel.size else float('nan'):.1e} over {rel.size}")  # fmt: skip
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at the end")


def _batch_of(gains, n):
    from dataclasses import fields

    values = {f.name: getattr(gains, f.name) for f in fields(gains)}
    batched = {k: np.tile(np.asarray(v, dtype=float), (n, 1)) if np.ndim(v) else v
               for k, v in values.items()}  # fmt: skip
    return replace(gains, **batched)


def _adjust(args):
    """--duration, --arm-cycle, --fault applied to the scenario."""
    from aerialftc.scenario import ArmCycle
    from aerialftc.systems.rotors import RotorFault

    s = args.scenario
    changes = {}
    if args.duration:
        changes["duration"] = args.duration
    if args.arm_cycle:
        changes["mission"] = replace(s.mission, arm_cycles=(ArmCycle(*args.arm_cycle),))
    if args.fault:
        changes["faults"] = tuple(RotorFault.parse(f) for f in args.fault)
    return s.replace(**changes) if changes else s


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "part",
        choices=("scaling", "agreement", "mopso", "compile", "am-speed", "cf-speed", "coverage",
                 "am-population"),
    )  # fmt: skip
    ap.add_argument("--scenario", default="quad-tuning")
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 30, 100, 300, 1000])
    ap.add_argument("--durations", type=float, nargs="+", default=[3.0, 6.0, 12.0, 24.0])
    ap.add_argument("--drake", type=int, default=40, help="Drake evaluations after mopso")
    ap.add_argument("--n", type=int, default=50)
    ap.add_argument("--pop", type=int, default=50)
    ap.add_argument("--gens", type=int, default=120)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--arm-cycle", type=float, nargs=2, default=None, metavar=("T0", "D"))
    ap.add_argument("--fault", action="append", default=None, metavar="ROTOR:LOSS@T")
    ap.add_argument("--baseline", metavar="REF", help="am-population: also measure git ref REF")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    if args.part == "am-population":
        args.pop = args.pop if "--pop" in (argv or sys.argv) else 20
        if args.scenario == "quad-tuning":
            args.scenario = "am-tuning"
    if args.part == "am-speed" and args.scenario == "quad-tuning":
        args.scenario, args.n = "sample-mission", min(args.n, 20)
    if args.part == "cf-speed":
        args.n = min(args.n, 20)
    args.scenario = _adjust(argparse.Namespace(**{**vars(args),
                                                  "scenario": load_scenario(args.scenario)}))
    parts = {"scaling": scaling, "agreement": agreement, "mopso": mopso, "compile": compile_time,
             "am-speed": am_speed, "cf-speed": cf_speed, "coverage": coverage,
             "am-population": am_population}
    parts[args.part](args)


if __name__ == "__main__":
    main()
