"""The ``aerialftc`` command line (DESIGN.md, "Command line").

Every error in arguments or files prints one line ``aerialftc: error: ...`` and exits with
status 2; a flight that crashes or diverges still writes its run directory and exits 1.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


class UsageError(Exception):
    """A bad argument or input file: one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own errors: one line, exit 2
        self.exit(2, f"aerialftc: error: {message}\n")


def _default_out(kind: str, name: str) -> Path:
    import time

    return Path("runs") / f"{kind}-{name}-{time.strftime('%Y%m%d-%H%M%S')}"


def cmd_fly(args) -> int:
    import numpy as np

    from aerialftc.diagrams.flight import make_ftc_diagram, simulate
    from aerialftc.diagrams.report import write_plots, write_summary
    from aerialftc.scenario import ScenarioError, load_scenario
    from aerialftc.systems.rotors import RotorFault

    try:
        scenario = load_scenario(args.scenario)
        changes = {}
        if args.controller:
            changes["controller"] = args.controller
            changes["gains"] = {} if args.controller != scenario.controller else scenario.gains
        if args.fdd:
            changes["fdd"] = args.fdd
        if args.fault:
            changes["faults"] = tuple(RotorFault.parse(f) for f in args.fault)
        if args.seed is not None:
            if args.seed < 0:
                raise ScenarioError(f"--seed must be >= 0, got {args.seed}")
            changes["seed"] = args.seed
        if args.duration is not None:
            changes["duration"] = args.duration
        if changes:
            scenario = scenario.replace(**changes)
    except ValueError as err:
        raise UsageError(str(err).splitlines()[0]) from None
    out = Path(args.out) if args.out else _default_out("fly", scenario.name)
    out.mkdir(parents=True, exist_ok=True)
    (out / "scenario.toml").write_text(scenario.to_toml())
    meshcat = None
    if args.meshcat:
        from pydrake.geometry import StartMeshcat

        meshcat = StartMeshcat()
    built = make_ftc_diagram(scenario, meshcat=meshcat)
    if meshcat is not None:
        built.meshcat_visualizer.StartRecording()
    log = simulate(built, progress=not args.quiet)
    if meshcat is not None:
        built.meshcat_visualizer.StopRecording()
        built.meshcat_visualizer.PublishRecording()
        (out / "replay.html").write_text(meshcat.StaticHtml())
    log.save(out / "log.npz")
    summary = write_summary(out / "summary.json", log, scenario)
    write_plots(out, log, scenario)
    err = summary["max_abs_error"]
    print(
        f"{scenario.name}: {log.status} after {log.sim_time_s:.2f} s sim in "
        f"{log.wall_time_s:.1f} s wall ({summary['real_time_factor'] or 0:.2f}x real time); "
        "max |e| "
        + ", ".join(f"{k} {v:.4f}" for k, v in err.items() if v is not None)
        + f"; written to {out}"
    )
    del np
    return 0 if log.status == "completed" else 1


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="aerialftc", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    fly = sub.add_parser("fly", help="fly a scenario and write its run directory")
    fly.add_argument("scenario", help="a shipped scenario name or a TOML file")
    fly.add_argument("--controller", help="thesis controller name (e.g. ISMC_h, AISMC_ph)")
    fly.add_argument("--fdd", choices=("none", "perfect"), help="fault detection and diagnosis")
    fly.add_argument(
        "--fault",
        action="append",
        metavar="ROTOR:LOSS@T",
        help="rotor fault (repeatable); replaces the scenario's faults",
    )
    fly.add_argument("--seed", type=int)
    fly.add_argument("--duration", type=float, help="override the scenario's duration (s)")
    fly.add_argument("--meshcat", action="store_true", help="record a Meshcat replay.html")
    fly.add_argument("--out", help="run directory (default runs/fly-NAME-TIME)")
    fly.add_argument("--quiet", action="store_true", help="no progress bar")
    fly.set_defaults(func=cmd_fly)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except UsageError as err:
        print(f"aerialftc: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("aerialftc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
