"""``aerialftc sysid rotor|flight|inspect|generate``: the identification commands (wired by
aerialftc.cli).

::

    aerialftc sysid rotor LOG.csv --out FILE.json [--degree 1|2] [--plot DIR]
    aerialftc sysid flight LOG [LOG ...] --mass KG [--arm-length M] [--rotor FILE.json]
                           [--start S] [--end S] [--fit k,I_xx,...] [--fix I_zz=2.93e-5,...]
                           [--bootstrap N] [--max-ci F] --out FILE.json [--plot DIR]
    aerialftc sysid inspect LOG [LOG ...]
    aerialftc sysid generate rotor|flight [--vehicle NAME] [--seed N] [--duration S] --out LOG.csv

A flight LOG is the Crazyflie's SD-card binary or a CSV (:mod:`aerialftc.sysid.logvars`).
Several logs are fitted one by one and their spread is reported
(:func:`aerialftc.sysid.uncertainty.across_logs`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

MAX_SYSID_LOG_S = 3600.0  # s, longest simulated flight log of `sysid generate`
MAX_BOOTSTRAP = 10_000


def _usage(err) -> Exception:
    from aerialftc.errors import UsageError

    return UsageError(str(err).splitlines()[0])


def parse_fit(text: str | None):
    """``k,I_xx`` -> ("k", "I_xx"); None stays None."""
    if text is None:
        return None
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise ValueError(f"--fit needs parameter names, got {text!r}")
    return names


def parse_fix(text: str | None) -> dict:
    """``I_zz=2.93e-5,c_Q=1.5e-12`` -> {"I_zz": 2.93e-5, "c_Q": 1.5e-12}."""
    out = {}
    for item in (text or "").split(","):
        if not item.strip():
            continue
        name, sep, value = item.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = math.nan
        if not sep or not name.strip() or not math.isfinite(number):
            raise ValueError(f"--fix wants NAME=VALUE,..., got {item.strip()!r}")
        out[name.strip()] = number
    return out


def inspect_log(path) -> str:
    """What a log holds and which fits it supports (the text of ``sysid inspect``)."""
    from aerialftc.sysid.flight import EXCITED_BY, MIN_RATE_STD_DPS, RATE_OF
    from aerialftc.sysid.logvars import (
        GROUPS,
        NAMES,
        PWM_SOURCE_TEXT,
        quantities,
        read_flight_log,
        read_log_columns,
    )

    if not Path(path).is_file():
        raise ValueError(f"log {str(path)!r} does not exist")
    try:
        fmt, cols = read_log_columns(path, all_columns=True)
    except ValueError:  # a column outside the name map that is not numeric
        fmt, cols = read_log_columns(path)
    lines = [f"{path}: {fmt}"]
    if set(cols) >= {"timestamp", "pwm", "rpm"}:
        lines.append("rotor step test: `sysid rotor` reads it (timestamp, pwm, rpm)")
    t = np.asarray(cols.get("timestamp", []), dtype=float)
    if len(t) > 1:
        lines.append(
            f"{len(t)} samples over {(t[-1] - t[0]) / 1000:.3f} s (log time "
            f"{t[0] / 1000:.3f}-{t[-1] / 1000:.3f} s), median period "
            f"{np.median(np.diff(t)):.4g} ms"
        )
    q, src = quantities(cols)
    lines.append("quantities (log variable, unit as logged):")
    for group, members in GROUPS.items():
        have = [src[m] for m in members if m in src]
        text = ", ".join(f"{n} ({NAMES[n][2]})" for n in have) if have else "none"
        lines.append(f"  {group:<14}{text}")
    if "vbat" in src:
        lines.append(f"  {'battery':<14}{src['vbat']} (V), listed, not fitted")
    others = sorted(c for c in cols if c != "timestamp" and c not in NAMES)
    if others:
        lines.append(f"not used: {', '.join(others)}")
    try:
        log = read_flight_log(path)
    except ValueError as err:
        lines.append(f"flight fit: not supported ({err})")
        return "\n".join(lines)
    seg = ", ".join(f"{log.t[a]:.3f}-{log.t[b - 1]:.3f} s ({b - a})" for a, b in log.segments)
    gaps = ", ".join(f"{a:.3f}-{b:.3f} s" for a, b in log.gaps) or "none"
    lines.append(f"logging gaps cut: {gaps}; segments (samples): {seg}")
    std = {a: math.degrees(float(np.std(log.gyro[:, j]))) for j, a in enumerate(RATE_OF)}
    lines.append("fits its signals support (`sysid flight` decides what each identifies):")
    if log.pwm_source != "logged":
        lines.append(f"  PWMs: {PWM_SOURCE_TEXT[log.pwm_source]}")
    k_how = "accelerometer" if log.acc_z is not None else "position only (no acc.z; noisy)"
    check = ", a consistency check only (no logged PWMs)" if log.pwm_source != "logged" else ""
    lines.append(f"  k      yes, from the {k_how}{check}")
    for p, axis in EXCITED_BY.items():
        ok = std[axis] >= MIN_RATE_STD_DPS
        sig = log.signal_name(RATE_OF[axis])
        lines.append(
            f"  {p:<7}{'yes' if ok else 'no '} ({axis} excitation: {sig} std {std[axis]:.2g} "
            f"deg/s, {'>=' if ok else '<'} {MIN_RATE_STD_DPS:g})"
        )
    lines.append(
        "  I_r    only with roll or pitch rates while the rotor speeds differ (gyroscopic)"
    )
    return "\n".join(lines)


def _flight(args):
    from aerialftc.outputs import write_json
    from aerialftc.sysid.flight import fit_flight, plot_flight_fit, read_flight_log
    from aerialftc.sysid.rotor import load_rotor_fit
    from aerialftc.sysid.uncertainty import across_logs, format_across

    if not 0 <= args.bootstrap <= MAX_BOOTSTRAP:
        raise ValueError(f"--bootstrap = {args.bootstrap}; allowed: 0 to {MAX_BOOTSTRAP}")
    if not args.max_ci > 0:  # NaN fails too
        raise ValueError(f"--max-ci must be a positive fraction, got {args.max_ci!r}")
    options = {
        "fit": parse_fit(args.fit),
        "fix": parse_fix(args.fix),
        "bootstrap": args.bootstrap,
        "max_rel_ci": args.max_ci,
    }
    rotor = None if args.rotor is None else load_rotor_fit(args.rotor)
    fits, texts = [], []
    for path in args.log:
        log = read_flight_log(path, start=args.start, end=args.end)
        try:
            fit = fit_flight(log, args.mass, args.arm_length, rotor, **options)
        except ValueError as err:
            raise ValueError(f"{path}: {err}") from None
        fits.append((path, log, fit))
        texts.append(f"== {path}\n{fit.table()}" if len(args.log) > 1 else fit.table())
    if len(fits) == 1:
        doc = {"log": str(args.log[0]), **fits[0][2].to_json_dict()}
    else:
        summary = across_logs([f for _, _, f in fits])
        doc = {
            "logs": [{"log": str(p), **f.to_json_dict()} for p, _, f in fits],
            "across_logs": summary,
        }
        texts.append(format_across(summary) if summary else "no parameter fitted in every log")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_json(out, doc)  # strict JSON
    if args.plot is not None:
        for j, (path, log, fit) in enumerate(fits):
            sub = (
                Path(args.plot)
                if len(fits) == 1
                else Path(args.plot) / f"{j + 1}-{Path(path).stem}"
            )
            plot_flight_fit(fit, log, sub)
    return "\n".join(texts)


def cmd_sysid(args) -> int:
    from aerialftc.outputs import check_out_dir, check_out_file
    from aerialftc.sysid.rotor import run_rotor

    try:  # outputs and bounds before anything is read, fitted or written
        if args.sysid_command == "inspect":
            print("\n\n".join(inspect_log(p) for p in args.log))
            return 0
        check_out_file(args.out)
        if getattr(args, "plot", None) is not None:
            check_out_dir(args.plot, "--plot")
        if args.sysid_command == "generate":
            if args.seed < 0:
                raise ValueError(f"--seed must be >= 0, got {args.seed}")
            if not 1.0 <= args.duration <= MAX_SYSID_LOG_S:  # NaN fails too
                raise ValueError(
                    f"--duration = {args.duration!r}; allowed: 1 to {MAX_SYSID_LOG_S:g} s"
                )
        if args.sysid_command == "rotor":
            text = run_rotor(args.log, args.out, args.plot, degree=args.degree).table()
        elif args.sysid_command == "flight":
            text = _flight(args)
        else:  # generate
            from aerialftc.sysid.generate import generate_flight_log, generate_rotor_log
            from aerialftc.vehicles import vehicle_by_name

            vehicle = vehicle_by_name(args.vehicle)
            if args.kind == "rotor":
                generate_rotor_log(vehicle, args.out, args.seed)
            else:
                generate_flight_log(vehicle, args.out, args.seed, duration=args.duration)
            print(f"wrote simulated {args.kind} log of {vehicle.name} to {args.out}")
            return 0
    except (ValueError, OSError) as err:
        raise _usage(err) from None
    print(text)
    print(f"written to {args.out}")
    return 0


def add_sysid_parser(sub) -> None:
    sysid = sub.add_parser("sysid", help="identify rotor and airframe parameters from logs")
    ss = sysid.add_subparsers(dest="sysid_command", required=True, parser_class=type(sysid))
    rotor = ss.add_parser("rotor", help="PWM map (2.86/2.87) and time constants (2.88)")
    rotor.add_argument("log", help="rotor step-test CSV: timestamp (ms), pwm, rpm")
    rotor.add_argument("--out", required=True, help="output JSON")
    rotor.add_argument("--degree", type=int, default=2, choices=(1, 2), help="PWM map degree")
    rotor.add_argument("--plot", help="directory for fit figures")
    flight = ss.add_parser("flight", help="k, c_Q and the inertias from flight logs (2.92)")
    flight.add_argument(
        "log", nargs="+", help="flight log(s): the Crazyflie's SD-card binary or a CSV"
    )
    flight.add_argument("--mass", type=float, required=True, help="flying mass (kg)")
    flight.add_argument("--arm-length", type=float, help="rotor arm length l_f = l_s (m)")
    flight.add_argument("--rotor", help="rotor model JSON from `sysid rotor`")
    flight.add_argument("--start", type=float, help="first time kept (s from the log's start)")
    flight.add_argument("--end", type=float, help="last time kept (s from the log's start)")
    flight.add_argument(
        "--fit", help="parameters to fit, e.g. k,I_xx,I_yy (default all: k,I_xx,I_yy,I_zz,c_Q,I_r)"
    )
    flight.add_argument(
        "--fix", help="held values, e.g. I_zz=2.93e-5,c_Q=1.5e-12,T_c_up=0.03,T_c_down=0.03"
    )
    flight.add_argument(
        "--bootstrap", type=int, default=200, help="block-bootstrap replicates (0: none)"
    )
    flight.add_argument(
        "--max-ci",
        type=float,
        default=0.5,
        help="widest 95%% half-width, as a fraction of the estimate, still reported as "
        "identified (default 0.5)",
    )
    flight.add_argument("--out", required=True, help="output JSON")
    flight.add_argument("--plot", help="directory for fit figures")
    inspect = ss.add_parser("inspect", help="what a log holds and which fits it supports")
    inspect.add_argument("log", nargs="+", help="log file(s), binary or CSV")
    gen = ss.add_parser("generate", help="write a simulated log (for trying the pipeline)")
    gen.add_argument("kind", choices=("rotor", "flight"))
    gen.add_argument("--vehicle", default="CRAZYFLIE")
    gen.add_argument("--seed", type=int, default=0)
    gen.add_argument("--duration", type=float, default=8.0, help="flight log length (s)")
    gen.add_argument("--out", required=True, help="output CSV")
    sysid.set_defaults(func=cmd_sysid)


__all__ = ["add_sysid_parser", "cmd_sysid", "inspect_log", "parse_fit", "parse_fix"]
