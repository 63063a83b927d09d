"""Tuning throughput on quad-tuning, and a small Table 5.4 comparison (MOPSO vs NSGA-II).

Run::

    python benchmarks/tuning_throughput.py cost              # one evaluation, broken down
    python benchmarks/tuning_throughput.py rate --n 8        # evaluations/s with 1 and 2 workers
    python benchmarks/tuning_throughput.py compare --pop 10 --gens 10 --workers 2

``rate`` flies the nominal gains perturbed by ±10 % (flights that complete; random gains mostly
diverge early and would flatter the rate). ``compare`` runs both algorithms with the same budget
and seed and reports front size, hypervolume (both fronts normalised with the same ideal and
nadir, the union of their fronts) and wall time.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import multiprocessing as mp
import tempfile
import time
from pathlib import Path

import numpy as np

from aerialftc.controllers import gains_to_vector
from aerialftc.scenario import load_scenario, resolve_gains
from aerialftc.tuning.problem import GainTuningProblem
from aerialftc.tuning.runner import _evaluate_task, normalised_hypervolume, tune


def cost(args):
    from aerialftc.diagrams.flight import make_ftc_diagram, simulate
    from aerialftc.diagrams.report import actual_dof_inputs
    from aerialftc.frames import DOF_NAMES
    from aerialftc.tuning.problem import objective_values

    s = load_scenario(args.scenario)
    p = GainTuningProblem(s)
    x = gains_to_vector(resolve_gains(s))
    t0 = time.perf_counter()
    scn = p.scenario_for(x)
    t1 = time.perf_counter()
    built = make_ftc_diagram(scn)
    t2 = time.perf_counter()
    log = simulate(built)
    t3 = time.perf_counter()
    F = objective_values(
        log.t,
        log.tracking_error(),
        actual_dof_inputs(log, scn.vehicle.mass),
        log.signals["sliding_surface"],
        p.objectives,
        [DOF_NAMES.index(d) for d in p.dofs],
    )
    t4 = time.perf_counter()
    print(
        f"{s.name}: {log.status}, {scn.duration} s flight; scenario {1e3 * (t1 - t0):.1f} ms, "
        f"diagram build {1e3 * (t2 - t1):.1f} ms, simulate {t3 - t2:.2f} s, "
        f"{len(F)} indices {1e3 * (t4 - t3):.0f} ms; total {t4 - t0:.2f} s"
    )


def rate(args):
    s = load_scenario(args.scenario)
    p = GainTuningProblem(s)
    rng = np.random.default_rng(0)
    x0 = gains_to_vector(resolve_gains(s))
    X = np.clip(x0 * rng.uniform(0.9, 1.1, (args.n, x0.size)), p.xl, p.xu)
    t = time.perf_counter()
    evs = [_evaluate_task(p, x) for x in X]
    one = time.perf_counter() - t
    with cf.ProcessPoolExecutor(2, mp_context=mp.get_context("spawn")) as ex:
        list(ex.map(_evaluate_task, [p] * 2, X[:2]))  # warm the workers (imports)
        t = time.perf_counter()
        evs2 = list(ex.map(_evaluate_task, [p] * len(X), X))
        two = time.perf_counter() - t
    ok = sum(e.status == "completed" for e in evs)
    same = all(np.array_equal(a.F, b.F) for a, b in zip(evs, evs2, strict=True))
    print(
        f"{args.n} evaluations ({ok} completed, {s.duration} s flights): 1 worker "
        f"{args.n / one:.3f} eval/s ({one / args.n:.2f} s each), 2 workers {args.n / two:.3f} "
        f"eval/s; identical objectives: {same}"
    )


def compare(args):
    s = load_scenario(args.scenario)
    runs = {}
    with tempfile.TemporaryDirectory() as tmp:
        for algo in ("mopso", "nsga2"):
            t = time.perf_counter()
            r = tune(
                s,
                algorithm=algo,
                pop=args.pop,
                gens=args.gens,
                seed=args.seed,
                out_dir=Path(tmp) / algo,
                workers=args.workers,
            )
            runs[algo] = (r, time.perf_counter() - t)
    fronts = [r.F for r, _ in runs.values() if len(r.F)]
    problem = GainTuningProblem(s)
    union = np.vstack(fronts) if fronts else np.zeros((1, problem.n_obj))
    ideal, nadir = union.min(axis=0), union.max(axis=0)
    n_idx = len(problem.objectives)
    groups = [np.arange(k * n_idx, (k + 1) * n_idx) for k in range(problem.n_obj // n_idx)]
    if not fronts:
        print("no feasible evaluation in either run: every flight crashed or diverged")
    print("| algorithm | pop | gens | evaluations | wall (s) | front size | hypervolume |")
    print("|---|---|---|---|---|---|---|")
    for algo, (r, wall) in runs.items():
        hv = normalised_hypervolume(r.F, ideal, nadir, groups) if len(r.F) else 0.0
        print(
            f"| {algo} | {args.pop} | {args.gens} | {r.n_eval} | {wall:.0f} | {len(r.F)} "
            f"| {hv:.4f} |"
        )


def main():
    p = argparse.ArgumentParser()
    p.add_argument("what", choices=("cost", "rate", "compare"))
    p.add_argument("--scenario", default="quad-tuning")
    p.add_argument("--n", type=int, default=8)
    p.add_argument("--pop", type=int, default=10)
    p.add_argument("--gens", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=2)
    a = p.parse_args()
    {"cost": cost, "rate": rate, "compare": compare}[a.what](a)


if __name__ == "__main__":
    main()
