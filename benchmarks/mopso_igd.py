"""IGD of the thesis MOPSO beside pymoo's NSGA-II and MOPSO-CD at equal evaluations.

MOPSO runs twice: with this package's default boundary rule (``boundary="clip"``: an escaping
coordinate is put on the bound, its velocity kept) and with the rule of the thesis's
implementation [171] and Coello & Lechuga (``boundary="reflect"``: the velocity is also
reversed) — the measured reason the default departs from the thesis.

Problems: ZDT1, ZDT2, ZDT3 (30 variables, 10 000 evaluations) and DTLZ2 with 3 objectives
(12 variables, 20 000 evaluations). Every algorithm runs with 100 individuals / particles, an
``("n_eval", budget)`` termination and the same seeds. IGD is measured against pymoo's reference
front (for DTLZ2 the sphere sampled at Das-Dennis directions, 30 partitions, 496 points).

Run from the repository root (one process, a few minutes on one core)::

    python benchmarks/mopso_igd.py --seeds 5 --out benchmarks/results/mopso_igd.md

``--algorithms`` picks a subset (by the column names' first word: MOPSO, MOPSO-literal,
NSGA-II, MOPSO-CD).
"""

from __future__ import annotations

import argparse
import pathlib
import time

import numpy as np
from pymoo.algorithms.moo.mopso_cd import MOPSO_CD
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.indicators.igd import IGD
from pymoo.optimize import minimize
from pymoo.problems import get_problem
from pymoo.util.ref_dirs import get_reference_directions

from aerialftc.tuning.mopso import MOPSO

POP_SIZE = 100
# problem name -> (pymoo problem, evaluation budget, reference front)
CASES = {
    "ZDT1": lambda: (get_problem("zdt1"), 10_000, None),
    "ZDT2": lambda: (get_problem("zdt2"), 10_000, None),
    "ZDT3": lambda: (get_problem("zdt3"), 10_000, None),
    "DTLZ2 (3 obj)": lambda: (
        get_problem("dtlz2", n_var=12, n_obj=3),
        20_000,
        get_reference_directions("das-dennis", 3, n_partitions=30),
    ),
}
ALGORITHMS = {
    "MOPSO (Table 5.1, clip: default)": lambda: MOPSO(pop_size=POP_SIZE),
    "MOPSO-literal (Table 5.1, reflect: [171])": lambda: MOPSO(
        pop_size=POP_SIZE, boundary="reflect"
    ),
    "NSGA-II": lambda: NSGA2(pop_size=POP_SIZE),
    "MOPSO-CD (pymoo)": lambda: MOPSO_CD(pop_size=POP_SIZE),
}


def run_case(case: str, n_seeds: int) -> dict[str, list[float]]:
    problem, budget, ref_dirs = CASES[case]()
    front = problem.pareto_front() if ref_dirs is None else problem.pareto_front(ref_dirs)
    igd = IGD(front)
    scores: dict[str, list[float]] = {}
    for name, make in ALGORITHMS.items():
        if SELECTED and name.split()[0] not in SELECTED:
            continue
        values = []
        for seed in range(1, n_seeds + 1):
            res = minimize(problem, make(), ("n_eval", budget), seed=seed)
            values.append(float(igd(res.F)) if res.F is not None else float("nan"))
        scores[name] = values
    return scores


SELECTED: set[str] = set()


def markdown_table(results: dict[str, dict[str, list[float]]], n_seeds: int) -> str:
    names = [n for n in ALGORITHMS if n in next(iter(results.values()))]
    lines = [
        f"IGD (mean ± std over {n_seeds} seeds, lower is better); {POP_SIZE} individuals; "
        "ZDT: 10 000 evaluations, DTLZ2: 20 000 evaluations.",
        "",
        "| Problem | " + " | ".join(names) + " |",
        "|---|" + "---|" * len(names),
    ]
    for case, scores in results.items():
        cells = [f"{np.mean(scores[n]):.4f} ± {np.std(scores[n]):.4f}" for n in names]
        lines.append(f"| {case} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="number of seeds (>= 1)")
    parser.add_argument(
        "--out",
        type=pathlib.Path,
        default=pathlib.Path("benchmarks/results/mopso_igd.md"),
        help="Markdown file to write",
    )
    parser.add_argument(
        "--algorithms", nargs="+", metavar="NAME", help="subset of the columns (first word)"
    )
    args = parser.parse_args(argv)
    SELECTED.update(args.algorithms or ())
    if args.seeds < 1:
        parser.error("--seeds must be >= 1")
    start = time.perf_counter()
    results = {case: run_case(case, args.seeds) for case in CASES}
    table = markdown_table(results, args.seeds)
    table += f"\nWall time {time.perf_counter() - start:.0f} s.\n"
    print(table)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(table)


if __name__ == "__main__":
    main()
