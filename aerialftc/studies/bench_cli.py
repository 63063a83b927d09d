"""``aerialftc bench CONTROLLER [...] --out DIR [--quick]``: the parser and the command.

The suite, its scoring and its files are :mod:`aerialftc.studies.bench` and
:mod:`aerialftc.studies.bench_report`.
"""

from __future__ import annotations


def add_bench_parser(sub) -> None:
    """The ``bench`` subcommand."""
    p = sub.add_parser(
        "bench",
        help="score controllers on the standard FTC suite beside the shipped ones",
        description="Fly the standard FTC suite (hover, a short mission, every rotor with "
        "abrupt, ramped and intermittent losses, lock, float and hard-over, wind, sensor "
        "noise, the loss envelope against the limit) with each named controller and the "
        "shipped ones, and write bench.csv, bench.json, envelope.png and bench.html.",
    )
    p.add_argument(
        "controllers",
        nargs="*",
        metavar="CONTROLLER",
        help="a shipped controller or a user controller 'package.module:factory' (its folder "
        "on PYTHONPATH)",
    )
    p.add_argument("--out", help="output directory (default runs/bench-TIME)")
    p.add_argument("--quick", action="store_true", help="the short suite (6 s flights, rotor 1 "
                   "with every fault kind, rotors 2-4 abrupt, a coarser envelope)")  # fmt: skip
    p.add_argument("--no-shipped", action="store_true",
                   help="fly the named controllers only, not the shipped set")  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=cmd_bench)


def cmd_bench(args) -> int:
    """Run the bench; 0 when it ran (whatever the flights did), 2 for bad input."""
    import time

    from aerialftc.errors import UsageError
    from aerialftc.studies.bench import run_bench
    from aerialftc.studies.bench_report import format_scores
    from aerialftc.studies.checks import check_outputs

    if not args.controllers and args.no_shipped:
        raise UsageError("bench --no-shipped needs at least one CONTROLLER")

    def progress(i, n, row):
        if not args.quiet:
            print(f"[{i}/{n}] {row['controller']} {row['case']}: {row['status']}"
                  f"{'' if row['survived'] else ' (failed)'} {row['wall_time_s']:.1f} s",
                  flush=True)  # fmt: skip

    try:
        out = check_outputs(out=args.out, default=time.strftime("runs/bench-%Y%m%d-%H%M%S"))
        result = run_bench(args.controllers, out, quick=args.quick,
                           shipped=not args.no_shipped, progress=progress)  # fmt: skip
    except (ValueError, OSError) as err:
        raise UsageError(str(err).splitlines()[0]) from None
    print(format_scores(result))
    print(f"{len(result['rows'])} flights in {result['wall_time_s']:.1f} s; written to {out}")
    return 0


__all__ = ["add_bench_parser", "cmd_bench"]
