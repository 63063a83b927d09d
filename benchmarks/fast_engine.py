"""The fast evaluation engine (aerialftc.tuning.fast) on quad-tuning: speed and agreement.

Run::

    python benchmarks/fast_engine.py throughput            # evaluations/s at B = 10, 100, 1000
    python benchmarks/fast_engine.py agreement --n 50      # fast vs Drake on n gain vectors
    python benchmarks/fast_engine.py mopso --pop 100 --gens 60   # a 6,000-evaluation run

``throughput`` flies two populations per size: the nominal gains perturbed by ±10 % (flights that
complete, the worst case for the engine) and log-uniform ×[1/3, 3] around them (what
``--initial-spread 3`` seeds; most of these crash early). Times include the objectives.
``agreement`` flies the same vectors through both engines: 50 % log-uniform ×[1/3, 3] around
the nominal gains (most crash), 30 % ×[1/1.3, 1.3] (most complete), 20 % a sweep of the
attitude c1 from nominal to its upper bound (across the stability limit). It reports the worst
relative objective difference where both complete, the status agreement and the share of pairs
whose Pareto relation (i ≺ j, j ≺ i, neither) agrees.
``mopso`` is ``aerialftc tune quad-tuning --engine fast --initial-spread 3`` in a temporary
directory. The thesis's 6,000-evaluation tuning took 5,655.6 s (Ch 5.5).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from aerialftc.scenario import load_scenario
from aerialftc.tuning.fast import FastGainTuningProblem
from aerialftc.tuning.problem import GainTuningProblem

THESIS_S = 5655.6  # s, 6,000 evaluations (Ch 5.5)


def _around(problem, n, spread, rng):
    X = problem.nominal * spread ** rng.uniform(-1.0, 1.0, (n, problem.n_var))
    return np.clip(X, problem.xl, problem.xu)


def throughput(args):
    p = FastGainTuningProblem(args.scenario, chunk=max(args.sizes))
    rng = np.random.default_rng(0)
    for label, spread in (("±10 %", 1.1), ("×[1/3, 3]", 3.0)):
        for B in args.sizes:
            X = _around(p, B, spread, rng)
            t0 = time.perf_counter()
            evs = p.evaluate_population(X)
            wall = time.perf_counter() - t0
            done = sum(e.status == "completed" for e in evs)
            print(
                f"{label:>10} B={B:5d}: {wall:7.2f} s, {B / wall:7.1f} evaluations/s, "
                f"6000 in {6000 * wall / B:6.1f} s, {done}/{B} completed"
            )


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
            f"{rel.max():.2e}, median {np.median(rel):.2e}"
        )
    print(f"Pareto relation agrees on {pairs * 100:.1f} % of {len(iu[0])} pairs")


def mopso(args):
    from aerialftc.tuning.runner import tune

    with tempfile.TemporaryDirectory() as tmp:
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
    print(
        f"MOPSO pop {args.pop} × {args.gens} gens: {run.n_eval} evaluations ({run.n_flown} "
        f"flown) in {wall:.1f} s, front {len(run.F)}; thesis {THESIS_S} s "
        f"({THESIS_S / wall * run.n_eval / 6000:.0f}x per evaluation)"
    )


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("part", choices=("throughput", "agreement", "mopso"))
    ap.add_argument("--scenario", default="quad-tuning")
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000])
    ap.add_argument("--n", type=int, default=50)
    ap.add_argument("--pop", type=int, default=100)
    ap.add_argument("--gens", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    args.scenario = load_scenario(args.scenario)
    {"throughput": throughput, "agreement": agreement, "mopso": mopso}[args.part](args)


if __name__ == "__main__":
    main()
