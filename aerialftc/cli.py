"""The ``aerialftc`` command line (DESIGN.md, "Command line").

Every error in arguments or files prints one line ``aerialftc: error: ...`` and exits with
status 2; a flight that crashes or diverges still writes its run directory and exits 1.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from aerialftc.errors import UsageError  # re-exported: ``aerialftc.cli.UsageError`` still works


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own errors: one line, exit 2
        self.exit(2, f"aerialftc: error: {message}\n")


def _default_out(kind: str, name: str) -> Path:
    import time

    return Path("runs") / f"{kind}-{name}-{time.strftime('%Y%m%d-%H%M%S')}"


def cmd_fly(args) -> int:
    from aerialftc.diagrams.flight import make_ftc_diagram, simulate
    from aerialftc.outputs import staged_dir
    from aerialftc.scenario import check_field, load_scenario
    from aerialftc.systems.faults import parse_faults

    try:
        for field, value in (("controller", args.controller), ("seed", args.seed),
                             ("duration", args.duration)):  # fmt: skip
            if value is not None:
                check_field(field, value, f"--{field}")
        scenario = load_scenario(args.scenario)
        changes = {}
        if args.controller:
            changes["controller"] = args.controller
            if args.controller != scenario.controller:  # the scenario's gains are another's
                changes["gains"], changes["gains_preset"] = {}, ""
        if args.fdd:
            changes["fdd"] = args.fdd
        if args.fdd_model:
            changes["fdd_model"] = args.fdd_model
        if args.fault:
            changes["faults"] = tuple(x for f in args.fault for x in parse_faults(f))
        if args.reduced_attitude:  # the switch past the yaw-held limit, on the plant's drag
            changes["reduced_attitude"] = changes["body_drag"] = True
        if args.seed is not None:
            changes["seed"] = args.seed
        if args.duration is not None:
            changes["duration"] = args.duration
        if changes:
            scenario = scenario.replace(**changes)
    except ValueError as err:
        raise UsageError(str(err).splitlines()[0]) from None
    try:
        if args.engine == "fast":
            from aerialftc import engine

            engine.check_supported(scenario)
            preload = engine.preload(scenario)  # the kernels load while the plots' modules
            from aerialftc.diagrams.report import pyplot  # import (a fresh process)

            pyplot()
        else:
            built = make_ftc_diagram(scenario)  # loads e.g. the FDD model: a bad file is named
        out = _out_dir(args.out, "fly", scenario.name)
    except ValueError as err:
        raise UsageError(str(err).splitlines()[0]) from None
    with staged_dir(out) as tmp:  # moved to ``out`` whole, also if a later step fails
        (tmp / "scenario.toml").write_text(scenario.to_toml(), encoding="utf-8")
        if args.engine == "fast":
            try:
                preload.join()
                log = engine.fly(scenario)
            except KeyboardInterrupt:
                raise UsageError("interrupted before the fast engine finished") from None
        else:
            log = simulate(built, progress=not args.quiet, stop_on_interrupt=True)
        summary, failures = _write_flight(tmp, log, scenario, meshcat=args.meshcat)
    err = summary.get("max_abs_error") or {}
    print(
        f"{scenario.name} ({args.engine}): {log.status} after {log.sim_time_s:.2f} s sim in "
        f"{log.wall_time_s:.1f} s wall ({summary.get('real_time_factor') or 0:.2f}x real time); "
        "max |e| "
        + ", ".join(f"{k} {v:.4f}" for k, v in err.items() if v is not None)
        + f"; written to {out}"
    )
    if summary.get("samples_planned") and summary.get("coverage_fraction") is not None:
        print(
            f"coverage {summary['coverage_fraction']:.3f}, samples collected "
            f"{summary['samples_collected']}/{summary['samples_planned']}"
        )
    if log.status == "error":
        print(f"aerialftc: error: the flight failed: {log.message}", file=sys.stderr)
    for step, message in failures.items():
        print(f"aerialftc: error: {step} failed after the flight ({message}); the log and "
              f"summary.json are in {out}", file=sys.stderr)  # fmt: skip
    if log.status == "interrupted" or "interrupted" in failures.values():
        return 130
    return 0 if log.status == "completed" and not failures else 1


def _out_dir(given, kind: str, name: str) -> Path:
    """The checked ``--out`` (ValueError naming the problem), or runs/KIND-NAME-TIME."""
    from aerialftc.outputs import check_out_dir, safe_name

    if given is None:
        given = _default_out(kind, safe_name(name))
    return check_out_dir(given)


def _write_flight(out: Path, log, scenario, *, meshcat: bool = False) -> tuple[dict, dict]:
    """log.npz, the plots, replay.html and summary.json of a flight; (summary, failures).

    Each step after the flight runs on its own: one that fails is recorded in summary.json's
    ``"failures"`` ({step: message}) and the others are still written.
    """
    from aerialftc.diagrams.missions import mission_metrics
    from aerialftc.diagrams.report import write_plots, write_summary
    from aerialftc.outputs import write_json

    failures: dict[str, str] = {}

    def attempt(step, fn, default=None):
        try:
            return fn()
        except KeyboardInterrupt:
            failures[step] = "interrupted"
        except Exception as err:  # noqa: BLE001 - recorded, the other outputs still written
            failures[step] = f"{type(err).__name__}: {(str(err).splitlines() or [''])[0]}"
        return default

    attempt("log", lambda: log.save(out / "log.npz"))
    metrics = attempt("mission metrics", lambda: mission_metrics(log, scenario), {})
    attempt("plots", lambda: write_plots(out, log, scenario))
    if meshcat:
        attempt("replay", lambda: _write_replay(out, log, scenario))
    extra = {**metrics, "failures": failures}
    path = out / "summary.json"
    summary = attempt("summary", lambda: write_summary(path, log, scenario, **extra))
    if summary is None:  # the indices could not be computed: the record of what happened
        summary = {"scenario": scenario.name, "status": log.status, "message": log.message,
                   "sim_time_s": log.sim_time_s, "wall_time_s": log.wall_time_s,
                   "failures": failures}  # fmt: skip
        write_json(out / "summary.json", summary)
    return summary, failures


def _write_replay(out: Path, log, scenario) -> None:
    from pydrake.geometry import StartMeshcat

    from aerialftc.diagrams.visual import draw_mission, record_replay, replay_html

    meshcat = StartMeshcat()
    draw_mission(meshcat, scenario, log)
    record_replay(meshcat, scenario, log)
    (out / "replay.html").write_text(replay_html(meshcat, scenario, log))


def cmd_replay(args) -> int:
    import time

    from aerialftc.diagrams.flight import FlightLog
    from aerialftc.outputs import check_out_file
    from aerialftc.scenario import load_scenario

    run = Path(args.run_dir)
    for flag, value in (("--from", args.start), ("--to", args.stop)):
        if value is not None and not math.isfinite(value):
            raise UsageError(f"{flag} {value!r} is not a finite time (s)")
    if args.html is not None:  # before the flight is loaded or Meshcat started
        try:
            check_out_file(args.html, "--html")
        except ValueError as err:
            raise UsageError(str(err)) from None
    if not (run / "log.npz").is_file() or not (run / "scenario.toml").is_file():
        raise UsageError(f"{run} is not a flight directory (needs log.npz and scenario.toml)")
    try:
        scenario = load_scenario(run / "scenario.toml")
        log = FlightLog.load(run / "log.npz")
    except (ValueError, OSError, KeyError) as err:
        raise UsageError(f"{run}: {str(err).splitlines()[0]}") from None
    from pydrake.geometry import StartMeshcat

    from aerialftc.diagrams.visual import draw_mission, record_replay, replay_html, replay_window

    try:
        replay_window(log, args.start, args.stop)  # before Meshcat starts
    except ValueError as err:
        raise UsageError(f"--from/--to: {err}") from None
    meshcat = StartMeshcat()
    draw_mission(meshcat, scenario, log)
    record_replay(meshcat, scenario, log, start=args.start, stop=args.stop)
    if args.html:
        Path(args.html).write_text(
            replay_html(meshcat, scenario, log, start=args.start, stop=args.stop)
        )
    print(f"replaying {run} at {meshcat.web_url()} (use the animation controls)")
    if args.no_wait:
        return 0
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        return 0


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="aerialftc", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    fly = sub.add_parser("fly", help="fly a scenario and write its run directory")
    fly.add_argument("scenario", help="a shipped scenario name or a TOML file")
    fly.add_argument(
        "--controller",
        help="thesis controller name (e.g. ISMC_h, AISMC_ph), Mellinger, PID, or a user "
        "controller 'package.module:factory' (its folder on PYTHONPATH; Drake engine only)",
    )
    fly.add_argument(
        "--fdd", choices=("none", "perfect", "nn"), help="fault detection and diagnosis"
    )
    fly.add_argument("--fdd-model", help="neural FDD model file (default: the shipped one)")
    fly.add_argument(
        "--fault",
        action="append",
        metavar="ROTORS:WHAT@T",
        help="rotor fault (repeatable), replacing the scenario's: WHAT a speed loss or a kind "
        "(total, float, lock, hardover); options ,ramp=S ,until=S ,on=S,off=S; ROTORS e.g. 2 "
        "or 1+3. E.g. 3:0.1@12, 2:lock@12,until=20, 4:total@5,on=0.5,off=1.5",
    )
    fly.add_argument(
        "--engine",
        choices=("drake", "fast"),
        default="drake",
        help="drake: the full diagram (MultibodyPlant); fast: the compiled engine of tuning, "
        "the same run directory in a fraction of the time (the SMC family and the firmware "
        "Mellinger, arms, perfect and neural FDD, every mission; not the six-DoF Mellinger/PID "
        "baselines: those are refused in one line)",
    )
    fly.add_argument(
        "--reduced-attitude",
        action="store_true",
        help="past the yaw-held limit switch to the reduced-attitude controller on the FDD's "
        "estimate (the scenario's [ftc] reduced_attitude; turns on the plant's yaw damping)",
    )
    fly.add_argument("--seed", type=int)
    fly.add_argument("--duration", type=float, help="override the scenario's duration (s)")
    fly.add_argument(
        "--meshcat", action="store_true", help="record the flight to Meshcat and save replay.html"
    )
    fly.add_argument("--out", help="run directory (default runs/fly-NAME-TIME)")
    fly.add_argument("--quiet", action="store_true", help="no progress bar")
    fly.set_defaults(func=cmd_fly)
    replay = sub.add_parser("replay", help="re-open a saved flight in a live Meshcat")
    replay.add_argument("run_dir", help="a directory written by `aerialftc fly`")
    replay.add_argument("--html", help="also save a standalone replay file here")
    replay.add_argument("--no-wait", action="store_true", help="return instead of serving")
    replay.add_argument(
        "--from",
        dest="start",
        type=float,
        metavar="S",
        help="replay from this flight time (s); the replay's clock starts here",
    )
    replay.add_argument("--to", dest="stop", type=float, metavar="S",
                        help="replay up to this flight time (s)")  # fmt: skip
    replay.set_defaults(func=cmd_replay)
    from aerialftc.sysid.cli import add_sysid_parser

    add_sysid_parser(sub)
    from aerialftc.studies.limit import add_limit_parser

    add_limit_parser(sub)
    from aerialftc.studies.chatter import add_study_parser

    add_study_parser(sub)
    from aerialftc.tuning.cli import add_pick_parser, add_tune_parser

    add_tune_parser(sub)
    add_pick_parser(sub)
    from aerialftc.fdd.cli import add_fdd_parser

    add_fdd_parser(sub)
    from aerialftc.studies.report import add_report_parser

    add_report_parser(sub)
    from aerialftc.studies.bench_cli import add_bench_parser

    add_bench_parser(sub)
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
