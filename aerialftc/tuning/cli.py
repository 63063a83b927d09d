"""``aerialftc tune`` and ``aerialftc pick`` (DESIGN.md, "Command line").

::

    aerialftc tune SCENARIO --controller NAME --algorithm mopso|mopso-literal|nsga2|nsga3|mopso-cd
                   --pop N --gens N --seed N [--workers N | --scheduler ADDRESS]
                   --out DIR [--resume DIR]
    aerialftc pick RUN_DIR [--method knee|weighted|thesis] [--keep F] [--weight NAME=W ...]
                   [--order ch5|ch6] [--out gains.toml]

Defaults for the controller, algorithm, pop, gens and seed come from the scenario's
``[tuning]`` table (``controller`` from ``[controller] name``). ``--resume DIR`` continues a run;
the settings are the run's own. A run that finds no feasible gains (every evaluation crashed,
diverged or failed) writes its directory, says so in one line with the failure counts and exits 1.
"""

from __future__ import annotations

import csv
import json
import math
import pickle
import shutil
import sqlite3
from pathlib import Path


def add_tune_parser(subparsers):
    """Declare ``tune`` on an argparse subparsers object; returns the parser."""
    from aerialftc.tuning.runner import ALGORITHMS

    p = subparsers.add_parser("tune", help="multi-objective gain tuning (Ch 5), resumable")
    p.add_argument("scenario", nargs="?", help="shipped scenario name or TOML file")
    p.add_argument("--controller", help="controller to tune (default the scenario's)")
    p.add_argument("--algorithm", choices=ALGORITHMS, help="default [tuning] algorithm or mopso")
    p.add_argument("--pop", type=int, help="population size (default [tuning] pop or 25)")
    p.add_argument("--gens", type=int, help="generations incl. the first (default 80)")
    p.add_argument("--seed", type=int, help="seed (default [tuning] seed or 0)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=1, help="local processes (default 1)")
    where.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://host:8786")
    p.add_argument("--out", help="run directory (default runs/tune-NAME-TIME)")
    p.add_argument("--resume", metavar="DIR", help="continue the run in DIR")
    p.add_argument("--quiet", action="store_true", help="no per-generation lines")
    p.add_argument(
        "--initial-spread", type=float, metavar="FACTOR",
        help="seed the first population within ×[1/FACTOR, FACTOR] of the scenario's gains "
        "(default [tuning] initial_spread, else uniform in the bounds)",
    )  # fmt: skip
    p.add_argument(
        "--engine", choices=("fast", "drake"),
        help="evaluation engine: fast (compiled, whole population at once) or drake (the full "
        "diagram); default fast where the scenario allows it",
    )  # fmt: skip
    p.add_argument(
        "--checkpoint-every", type=float, metavar="SECONDS",
        help="write the resume checkpoint at most this often (default 10; 0: every "
        "generation); a resume replays later generations from the stored evaluations",
    )  # fmt: skip
    p.set_defaults(func=cmd_tune)
    return p


def _checkpoint(args) -> dict:
    every = getattr(args, "checkpoint_every", None)
    return {} if every is None else {"checkpoint_every_s": every}


def cmd_tune(args) -> int:
    """Run or resume a tuning run; 0 when it finished."""
    import sys
    import time

    from aerialftc.errors import UsageError
    from aerialftc.outputs import check_out_dir, safe_name
    from aerialftc.scenario import load_scenario
    from aerialftc.tuning.runner import EmptyFrontError, tune

    log = None if args.quiet else print
    out, fresh, existed = None, False, False
    try:
        if args.resume:
            if args.out and Path(args.out) != Path(args.resume):
                raise ValueError("--out and --resume name different directories")
            result = tune(
                None,
                out_dir=args.resume,
                resume=True,
                workers=args.workers,
                scheduler=args.scheduler,
                log=log,
                **_checkpoint(args),
            )
        else:
            if not args.scenario:
                raise ValueError("tune needs a SCENARIO (or --resume DIR)")
            scenario = load_scenario(args.scenario)
            stamp = time.strftime("%Y%m%d-%H%M%S")
            default = Path("runs") / f"tune-{safe_name(scenario.name)}-{stamp}"
            out = check_out_dir(args.out if args.out is not None else default)
            # a new run here: what a rejected call wrote is removed again (see _discard_unstarted)
            fresh = not (out / "run.json").exists()
            existed = out.exists()
            result = tune(  # settings not given come from the scenario's [tuning] table
                scenario,
                args.controller,
                algorithm=args.algorithm,
                pop=args.pop,
                gens=args.gens,
                seed=args.seed,
                out_dir=out,
                workers=args.workers,
                scheduler=args.scheduler,
                log=log,
                initial_spread=args.initial_spread,
                engine=getattr(args, "engine", None),
                **_checkpoint(args),
            )
    except EmptyFrontError as err:  # the run finished and is written, but found nothing
        print(f"aerialftc: error: {err}", file=sys.stderr)
        return 1
    except json.JSONDecodeError as err:
        where = f"--resume {args.resume}: run.json" if args.resume else "a JSON file"
        raise UsageError(f"{where} is not valid JSON ({err})") from None
    except (ValueError, OSError) as err:
        if fresh:
            _discard_unstarted(out, existed)
        raise UsageError(str(err).splitlines()[0] if str(err) else repr(err)) from None
    except (sqlite3.DatabaseError, pickle.UnpicklingError, EOFError, KeyError, TypeError,
            AttributeError, ImportError, IndexError) as err:  # fmt: skip
        if not args.resume:
            raise
        first = (str(err).splitlines() or [""])[0]
        raise UsageError(
            f"--resume {args.resume}: the run's files are corrupt or not this version's "
            f"({type(err).__name__}: {first})"
        ) from None
    print(
        f"tune: {result.n_eval} evaluations ({result.n_flown} flown now, "
        f"{result.record['infeasible']} infeasible in the run) in "
        f"{result.wall_time_s:.1f} s; front of {len(result.F)}; written to {result.out_dir}"
    )
    return 0


def _discard_unstarted(out: Path, existed: bool) -> None:
    """Remove what a rejected new run wrote (run.json, scenario.toml, an empty store), so that
    the corrected command is not refused as "already holds a run". Kept when anything was
    evaluated."""
    store = out / "evaluations.sqlite"
    if store.exists():
        try:
            db = sqlite3.connect(store)
            try:
                n = db.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0]
            finally:
                db.close()
        except sqlite3.Error:
            n = 0
        if n:
            return
    if not existed:
        shutil.rmtree(out, ignore_errors=True)
        return
    for name in ("run.json", "scenario.toml", "evaluations.sqlite", "checkpoint.pkl"):
        (out / name).unlink(missing_ok=True)


def add_pick_parser(subparsers):
    """Declare ``pick`` on an argparse subparsers object; returns the parser."""
    from aerialftc.tuning.pareto import METHODS

    p = subparsers.add_parser("pick", help="choose gains from a tuning run's Pareto front")
    p.add_argument("run_dir", help="a tuning run directory (front.csv)")
    p.add_argument("--method", choices=METHODS, default="thesis")
    p.add_argument("--keep", type=float, default=0.25, help="thesis: fraction kept per stage")
    p.add_argument("--weight", action="append", metavar="NAME=W", help="weighted: objective weight")
    p.add_argument(
        "--order", choices=("ch5", "ch6"), default="ch5",
        help="thesis: stage order, ch5 error → control → chattering (Ch 5.5), ch6 error → "
        "chattering → control (Ch 6.6, 7.2.1)",
    )  # fmt: skip
    p.add_argument("--out", help="scenario file written (default RUN_DIR/gains.toml)")
    p.set_defaults(func=cmd_pick)
    return p


def cmd_pick(args) -> int:
    """Write the chosen gains as a scenario ``aerialftc fly`` accepts."""
    from aerialftc.errors import UsageError
    from aerialftc.tuning.pareto import ORDER_CH5, ORDER_CH6, pick

    try:
        weights = {}
        for item in args.weight or ():
            name, sep, value = item.partition("=")
            if not sep:
                raise ValueError(f"--weight {item!r}: expected NAME=W")
            try:
                weights[name] = float(value)
            except ValueError:
                raise ValueError(f"--weight {item!r}: W must be a number") from None
            if not (math.isfinite(weights[name]) and weights[name] >= 0.0):
                raise ValueError(f"--weight {item!r}: W must be a finite number >= 0")
        if weights and not any(weights.values()):
            raise ValueError("--weight: at least one weight must be > 0")
        order = ORDER_CH6 if getattr(args, "order", "ch5") == "ch6" else ORDER_CH5
        if args.out is not None:
            from aerialftc.outputs import check_out_file

            check_out_file(args.out)
        row, _, path = pick(
            args.run_dir, args.method, out=args.out, keep=args.keep, weights=weights, order=order
        )
    except ValueError as err:
        raise UsageError(str(err).splitlines()[0]) from None
    except (OSError, KeyError, IndexError, TypeError, csv.Error) as err:
        first = (str(err).splitlines() or [""])[0]
        raise UsageError(
            f"{args.run_dir}: cannot read the run ({type(err).__name__}: {first})"
        ) from None
    print(
        f"pick: front row {row} ({args.method}) written to {path}; fly it with aerialftc fly {path}"
    )
    return 0


__all__ = ["add_pick_parser", "add_tune_parser", "cmd_pick", "cmd_tune"]
