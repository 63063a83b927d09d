"""The chattering study of Ch 4.5 and the pitch step of Ch 3.4.5.

The Crazyflie flies under altitude-and-attitude control (``mission.attitude``: Z, roll, pitch,
yaw controlled, X and Y free) with the discontinuous CSMC and the thesis's hand-picked gains;
every Chapter 4 index of the **pitch** DoF is computed on the actual control input U3 (after
rotor lag), the pitch error against the commanded pitch and the controller's pitch surface,
as the thesis does (Section 4.5.3: "computed using the actual control inputs").

Studies (:data:`STUDIES`, keyed by the shipped scenario they fly)

* ``pitch-chatter`` (Ch 4.5, Table 4.1): CSMC_0 … CSMC_4, Table 3.2 gains for Z, roll, yaw.
* ``pitch-step`` (Ch 3.4.5, Table 3.1): CSMC_0, CSMC_1, and CSMC_1 without sensor noise.

Gains: Table 4.1's k1 = 0 (and Table 3.2's k1 = 0 for Z, roll, yaw) lie outside the Table 5.3
tuning bounds, so a scenario cannot set them through ``[controller.gains]`` (those are
bound-checked). The scenario names a thesis gain set instead (``[controller] preset =
"table4.1/CSMC_1"``, taken as printed) and the study replaces the preset per flight, so every
run directory's ``scenario.toml`` reproduces its flight with ``aerialftc fly``.

Outputs of :func:`write_study` (``aerialftc study chatter --out DIR``)

* ``indices.csv`` / ``indices.md``: one row per controller, :data:`INDEX_COLUMNS` (pitch DoF,
  whole record, STFT Hann 45 / 90 %, chattering band from 10 % of the Nyquist frequency).
* ``error_indices.csv``: IAE, ITAE, ISE, ITSE per span (before / after the disturbance, Fig 4.14).
* ``flights.json``: status and wall time of each flight; ``runs/LABEL/``: scenario, log.
* figures (``fig4_*.png``) mirroring Figures 4.2–4.7 and 4.11–4.15.
* with ``--window-study``: ``window_study.csv`` (IFAP, IAP, ISP, IFSP for Hann / Hamming /
  Bartlett × 15 / 30 / 45 samples × 50 / 75 / 90 % overlap) and Figures 4.8–4.10.
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aerialftc.tuning import indices as ix
from aerialftc.tuning.indices import INDEX_NAMES, StftSettings

PITCH = 4  # index of the pitch DoF in X, Y, Z, roll, pitch, yaw
INDEX_COLUMNS = ("controller",) + INDEX_NAMES
ERROR_NAMES = ("IAE", "ITAE", "ISE", "ITSE")
STFT_NAMES = ("IFAP", "IAP", "ISP", "IFSP")
WINDOWS = ("hann", "hamming", "bartlett")  # eq 4.7–4.9
WINDOW_SIZES = (15, 30, 45)  # samples (Figures 4.8–4.10)
WINDOW_OVERLAPS = (0.5, 0.75, 0.9)  # fraction of the window
THESIS_STFT = StftSettings("hann", 45, 0.9)  # the thesis's choice (Section 4.5.4)


@dataclass(frozen=True)
class ChatterCase:
    """One flight of a study: a label, the thesis gain set, and whether sensor noise is on."""

    label: str
    preset: str  # key of aerialftc.controllers.PRESETS
    noise: bool = True


STUDIES: dict[str, tuple[ChatterCase, ...]] = {
    "pitch-chatter": tuple(ChatterCase(f"CSMC_{i}", f"table4.1/CSMC_{i}") for i in range(5)),
    "pitch-step": (
        ChatterCase("CSMC_0", "table4.1/CSMC_0"),  # Table 3.1 CSMC_0 = Table 4.1 CSMC_0
        ChatterCase("CSMC_1", "table4.1/CSMC_1"),
        ChatterCase("CSMC_1 (no noise)", "table4.1/CSMC_1", noise=False),
    ),
}


@dataclass
class Flight:
    """A flown case: its resolved scenario and log."""

    case: ChatterCase
    scenario: object
    log: object


# -- pure parts ----------------------------------------------------------------------------------
def pitch_signals(log, scenario) -> dict[str, np.ndarray]:
    """Pitch-DoF signals of a flight: t, error e, actual and desired U3, surface s."""
    e = log.tracking_error()[:, PITCH]
    return {
        "t": log.t,
        "e": e,
        "u": log.signals["control_actual"][:, 2],  # U3 (U1..U4 order) after rotor lag (2.88)
        "u_desired": log.signals["control"][:, 2],
        "s": log.signals["sliding_surface"][:, PITCH],
        "theta": log.signals["state"][:, PITCH],
        "theta_d": log.signals["attitude_reference"][:, 1],
    }


def dof_indices(t, e, u, s, *, span=None, settings: StftSettings = THESIS_STFT) -> dict:
    """Every Chapter 4 index of one DoF as floats (:data:`INDEX_NAMES`).

    A surface that never changes sign gives IFAP = IAP = ISP = IFSP = 0 (no sliding, no
    chattering measured; :mod:`aerialftc.tuning.indices`). Records shorter than one STFT window
    raise ValueError.
    """
    if np.size(t) < settings.size:
        raise ValueError(f"record of {np.size(t)} samples is shorter than the STFT window")
    out = ix.all_indices(t, e, u, s, span=span, settings=settings)
    return {k: float(v) for k, v in out.items()}


def index_rows(flights, *, settings: StftSettings = THESIS_STFT) -> list[dict]:
    """One row per flight: controller label and every pitch index over the whole record."""
    rows = []
    for fl in flights:
        sig = pitch_signals(fl.log, fl.scenario)
        values = dof_indices(sig["t"], sig["e"], sig["u"], sig["s"], settings=settings)
        rows.append({"controller": fl.case.label, **values})
    return rows


def error_spans(scenario, t_end: float) -> list[tuple[str, float, float]]:
    """(name, t0, t1): the trajectory part and, if a disturbance starts inside, the rest."""
    starts = [d.t_start for d in scenario.disturbances if 0.0 < d.t_start < t_end]
    if not starts:
        return [("all", 0.0, t_end)]
    t_d = min(starts)
    return [("trajectory", 0.0, t_d), ("disturbance", t_d, t_end)]


def error_span_rows(flights) -> list[dict]:
    """IAE, ITAE, ISE, ITSE of the pitch error per span (Section 4.5.5, Figure 4.14)."""
    rows = []
    for fl in flights:
        sig = pitch_signals(fl.log, fl.scenario)
        t = sig["t"]
        for name, t0, t1 in error_spans(fl.scenario, float(t[-1])):
            span = (max(t0, float(t[0])), t1)
            row = {"controller": fl.case.label, "span": name, "t0": span[0], "t1": span[1]}
            for k, fn in zip(ERROR_NAMES, (ix.iae, ix.itae, ix.ise, ix.itse), strict=True):
                row[k] = float(fn(t, sig["e"], span=span))
            rows.append(row)
    return rows


def window_study_rows(flights) -> list[dict]:
    """IFAP, IAP, ISP, IFSP per controller for every window, size and overlap (Figs 4.8–4.10)."""
    rows = []
    for window in WINDOWS:
        for size in WINDOW_SIZES:
            for overlap in WINDOW_OVERLAPS:
                settings = StftSettings(window, size, overlap)
                for fl in flights:
                    sig = pitch_signals(fl.log, fl.scenario)
                    v = ix.stft_chattering_indices(sig["t"], sig["u"], sig["s"], settings=settings)
                    rows.append(
                        {
                            "controller": fl.case.label,
                            "window": window,
                            "size": size,
                            "overlap": overlap,
                            **{k: float(v[k]) for k in STFT_NAMES},
                        }
                    )
    return rows


def ranking(rows: list[dict], name: str) -> list[str]:
    """Controller labels from the highest to the lowest value of index ``name``."""
    return [r["controller"] for r in sorted(rows, key=lambda r: -r[name])]


# -- tables --------------------------------------------------------------------------------------
def write_csv(path, rows: list[dict], columns) -> Path:
    """Rows as CSV with the given column order (floats with 6 significant digits)."""
    path = Path(path)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        for r in rows:
            w.writerow([_fmt(r[c]) for c in columns])
    return path


def write_markdown(path, rows: list[dict], columns, *, title: str = "") -> Path:
    """Rows as a Markdown table (one line per row)."""
    lines = [f"# {title}", ""] if title else []
    lines.append("| " + " | ".join(columns) + " |")
    lines.append("|" + "|".join("---" for _ in columns) + "|")
    lines += ["| " + " | ".join(_fmt(r[c]) for c in columns) + " |" for r in rows]
    path = Path(path)
    path.write_text("\n".join(lines) + "\n")
    return path


def _fmt(v) -> str:
    if isinstance(v, float | np.floating):
        return f"{float(v):.6g}"
    return str(v)


# -- flights -------------------------------------------------------------------------------------
def case_scenario(scenario, case: ChatterCase, *, duration: float | None = None):
    """The scenario of one case: the preset's gains, noise on or off, optional duration."""
    from aerialftc.controllers import PRESETS
    from aerialftc.systems.disturbances import NoiseBounds

    if case.preset not in PRESETS:
        raise ValueError(f"unknown preset {case.preset!r} for case {case.label}")
    changes = {
        "controller": PRESETS[case.preset].controller,
        "gains": {},
        "gains_preset": case.preset,
    }
    if not case.noise:
        changes["noise"] = NoiseBounds()
    if duration is not None:
        changes["duration"] = float(duration)
    return scenario.replace(**changes)


def fly_study(scenario, cases=None, *, duration=None, progress=False) -> list[Flight]:
    """Fly every case of the study (default :data:`STUDIES` [scenario.name]) one after another."""
    from aerialftc.diagrams.flight import simulate

    if scenario.mission.attitude is None:
        raise ValueError(f"scenario {scenario.name!r} has no mission.attitude (needs Z, φ, θ, ψ)")
    if cases is None:
        if scenario.name not in STUDIES:
            raise ValueError(
                f"no case list for scenario {scenario.name!r}; known: {', '.join(STUDIES)}"
            )
        cases = STUDIES[scenario.name]
    flights = []
    for case in cases:
        s = case_scenario(scenario, case, duration=duration)
        flights.append(Flight(case, s, simulate(s, progress=progress)))
    return flights


def write_study(out, flights, *, window_study: bool = False, figures: bool = True) -> dict:
    """Write the tables (and figures) of a flown study into ``out``; returns the index rows."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = index_rows(flights)
    write_csv(out / "indices.csv", rows, INDEX_COLUMNS)
    name = flights[0].scenario.name if flights else ""
    write_markdown(
        out / "indices.md",
        rows,
        INDEX_COLUMNS,
        title=f"{name}: pitch-DoF indices (actual U3; STFT Hann 45, 90 %; band from 10 %)",
    )
    span_rows = error_span_rows(flights)
    write_csv(
        out / "error_indices.csv", span_rows, ("controller", "span", "t0", "t1") + ERROR_NAMES
    )
    runs = out / "runs"
    info = []
    for fl in flights:
        d = runs / fl.case.label.replace(" ", "_").replace("(", "").replace(")", "")
        d.mkdir(parents=True, exist_ok=True)
        (d / "scenario.toml").write_text(fl.scenario.to_toml())
        fl.log.save(d / "log.npz")
        info.append(
            {
                "controller": fl.case.label,
                "preset": fl.case.preset,
                "noise": fl.case.noise,
                "status": fl.log.status,
                "message": fl.log.message,
                "sim_time_s": fl.log.sim_time_s,
                "wall_time_s": fl.log.wall_time_s,
                "max_abs_pitch_error": float(np.abs(pitch_signals(fl.log, fl.scenario)["e"]).max()),
            }
        )
    summary = {
        "study": "chatter",
        "scenario": name,
        "flights": info,
        "ranking_high_to_low": {k: ranking(rows, k) for k in INDEX_NAMES},
    }
    win_rows = None
    if window_study:
        win_rows = window_study_rows(flights)
        write_csv(
            out / "window_study.csv",
            win_rows,
            ("controller", "window", "size", "overlap") + STFT_NAMES,
        )
    (out / "flights.json").write_text(json.dumps(summary, indent=2) + "\n")
    if figures:
        write_figures(out, flights, rows, span_rows, win_rows)
    return {"rows": rows, "error_rows": span_rows, "window_rows": win_rows, "summary": summary}


# -- figures -------------------------------------------------------------------------------------
CLAIM_PARTS = {"pitch-step": "ch3-pitch-step", "pitch-chatter": "ch4-chatter"}  # claims' parts


def claim_results(result: dict, flights) -> dict:
    """The results the claims of part ``ch3-pitch-step`` / ``ch4-chatter`` are decided on,
    from :func:`write_study`'s ``result`` and the flights: index rows, span rows and window
    rows, each with its flight's status (a flight that did not complete stays, with its
    status, and loses its comparisons), the flights (status, largest |U3|) and the rankings."""
    info = result["summary"]["flights"]
    for entry, fl in zip(info, flights, strict=True):
        entry["max_abs_u"] = float(np.abs(pitch_signals(fl.log, fl.scenario)["u"]).max())
    status = {f["controller"]: f["status"] for f in info}
    for r in result["rows"] + result["error_rows"]:
        r["status"] = status.get(r["controller"])
    return {
        "rows": result["rows"],
        "error_rows": result["error_rows"],
        "window_rows": result["window_rows"] or [],
        "flights": info,
        "ranking_high_to_low": result["summary"]["ranking_high_to_low"],
    }


def write_figures(out, flights, rows, span_rows, win_rows=None) -> list[Path]:
    """PNG figures like Figures 4.2–4.15 of the thesis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    paths = []
    sigs = [(fl.case.label, pitch_signals(fl.log, fl.scenario)) for fl in flights]
    n = len(sigs)

    def stacked(key, ylabel, title, fname):
        fig, axes = plt.subplots(n, 1, figsize=(9, 1.9 * n + 0.6), sharex=True, squeeze=False)
        for ax, (label, sig) in zip(axes[:, 0], sigs, strict=True):
            ax.plot(sig["t"], sig[key], lw=0.6)
            ax.set_ylabel(f"{label}\n{ylabel}", fontsize=8)
        axes[0, 0].set_title(title)
        axes[-1, 0].set_xlabel("t [s]")
        paths.append(_save(fig, out / fname))

    stacked("e", "e_θ [rad]", "Pitch tracking error (Fig 4.2)", "fig4_2_errors.png")
    stacked("u_desired", "U3 [N·m]", "Desired control input (Fig 4.3)", "fig4_3_desired_u.png")
    stacked("u", "U3 [N·m]", "Actual control input (Fig 4.4)", "fig4_4_actual_u.png")
    stacked("s", "s_θ [rad/s]", "Sliding surface (Fig 4.5)", "fig4_5_surfaces.png")

    fig, axes = plt.subplots(n, 1, figsize=(9, 1.9 * n + 0.6), sharex=True, squeeze=False)
    for ax, (label, sig) in zip(axes[:, 0], sigs, strict=True):
        f, a = ix.amplitude_spectrum(sig["t"], sig["u"])
        ax.semilogy(f[1:], a[1:], lw=0.5)
        ax.axvline(ix.THESIS_BAND[0] * f[-1], color="r", lw=0.8, ls="--")
        ax.set_ylabel(f"{label}\n|A|", fontsize=8)
    axes[0, 0].set_title("FFT of the actual U3; dashed: start of the chattering band (Fig 4.6)")
    axes[-1, 0].set_xlabel("f [Hz]")
    paths.append(_save(fig, out / "fig4_6_fft.png"))

    settings = THESIS_STFT
    fig, axes = plt.subplots(n, 1, figsize=(9, 1.9 * n + 0.6), sharex=True, squeeze=False)
    for ax, (label, sig) in zip(axes[:, 0], sigs, strict=True):
        f, tf, mag = ix.stft_magnitude(sig["t"], sig["u"], settings=settings)
        ax.pcolormesh(tf, f, np.log10(mag + 1e-12), shading="nearest")
        ax.set_ylabel(f"{label}\nf [Hz]", fontsize=8)
    axes[0, 0].set_title("STFT |y| of the actual U3, Hann 45, 90 % (log10, Fig 4.11)")
    axes[-1, 0].set_xlabel("t [s]")
    paths.append(_save(fig, out / "fig4_11_stft.png"))

    fig, ax = plt.subplots(figsize=(9, 4))
    for label, sig in sigs:
        f, p_bar, r, _ = ix.mean_surface_spectrum(sig["t"], sig["u"], sig["s"], settings=settings)
        ax.semilogy(f[1:], np.maximum(p_bar[1:], 1e-12), label=f"{label} (r = {int(r)})")
    ax.set_xlabel("f [Hz]")
    ax.set_ylabel("P̄")
    ax.set_title("STFT mean spectrum at the surface crossings (Fig 4.12)")
    ax.legend(fontsize=8)
    paths.append(_save(fig, out / "fig4_12_stft_mean.png"))

    def bars(ax, table, names, title):
        labels = [r["controller"] for r in table]
        width = 0.8 / max(len(labels), 1)
        x = np.arange(len(names))
        for j, r in enumerate(table):
            vals = []
            for k in names:
                top = max(abs(q[k]) for q in table) or 1.0
                vals.append(r[k] / top)
            ax.bar(x + (j - (len(labels) - 1) / 2) * width, vals, width, label=labels[j])
        ax.set_xticks(x, names)
        ax.set_ylabel("index / max")
        ax.set_title(title, fontsize=9)

    fig, ax = plt.subplots(figsize=(8, 4))
    bars(ax, rows, ("IFAFA", "IAFA", "ISFA", "IFSFA"), "FFT chattering indices (Fig 4.7)")
    ax.legend(fontsize=8)
    paths.append(_save(fig, out / "fig4_7_fft_indices.png"))
    fig, ax = plt.subplots(figsize=(8, 4))
    bars(ax, rows, STFT_NAMES, "STFT chattering indices, Hann 45, 90 % (Fig 4.13)")
    ax.legend(fontsize=8)
    paths.append(_save(fig, out / "fig4_13_stft_indices.png"))

    spans = list(dict.fromkeys(r["span"] for r in span_rows))
    fig, axes = plt.subplots(1, len(spans), figsize=(5 * len(spans), 4), squeeze=False)
    for ax, sp in zip(axes[0], spans, strict=True):
        bars(ax, [r for r in span_rows if r["span"] == sp], ERROR_NAMES, f"error indices: {sp}")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Trajectory tracking error indices (Fig 4.14)")
    paths.append(_save(fig, out / "fig4_14_error_indices.png"))

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    bars(a1, rows, ("IACI", "ITACI", "ISCI", "ITSCI"), "control input indices")
    bars(a2, rows, ("IFACO", "IACO", "ISCO", "IFSCO"), "control input oscillation indices")
    a1.legend(fontsize=8)
    fig.suptitle("Control input indices (Fig 4.15)")
    paths.append(_save(fig, out / "fig4_15_control_indices.png"))

    if win_rows:
        for number, window in zip((8, 9, 10), WINDOWS, strict=True):
            fig, axes = plt.subplots(3, 3, figsize=(12, 9), squeeze=False)
            for i, size in enumerate(WINDOW_SIZES):
                for j, overlap in enumerate(WINDOW_OVERLAPS):
                    table = [
                        r
                        for r in win_rows
                        if r["window"] == window and r["size"] == size and r["overlap"] == overlap
                    ]
                    bars(axes[i, j], table, STFT_NAMES, f"size {size}, overlap {overlap:.0%}")
            axes[0, 0].legend(fontsize=7)
            fig.suptitle(f"{window.title()} window size and overlap (Fig 4.{number})")
            paths.append(_save(fig, out / f"fig4_{number}_{window}_window.png"))
    plt.close("all")
    return paths


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


# -- command line --------------------------------------------------------------------------------
def add_study_parser(subparsers):
    """Declare ``aerialftc study chatter ...`` (room for further studies under ``study``)."""
    study = subparsers.add_parser("study", help="run a thesis study (several flights, tables)")
    kinds = study.add_subparsers(dest="study", required=True, parser_class=type(study))
    ch = kinds.add_parser(
        "chatter", help="Ch 4.5 chattering study (CSMC_0..4) or the Ch 3.4.5 pitch step"
    )
    ch.add_argument(
        "--scenario",
        default="pitch-chatter",
        help="pitch-chatter (Table 4.1, default), pitch-step (Table 3.1) or a TOML file",
    )
    ch.add_argument("--out", help="output directory (default runs/study-chatter-TIME)")
    ch.add_argument(
        "--window-study",
        action="store_true",
        help="also compare Hann/Hamming/Bartlett × 15/30/45 × 50/75/90 %% (Figs 4.8-4.10)",
    )
    ch.add_argument("--duration", type=float, help="shorten every flight (s)")
    ch.add_argument("--no-figures", action="store_true", help="tables only")
    ch.add_argument("--quiet", action="store_true", help="no progress output")
    from aerialftc.studies.ch6 import add_ch6_arguments
    from aerialftc.studies.ch7 import add_ch7_arguments
    from aerialftc.studies.controllers import add_controllers_arguments
    from aerialftc.studies.envelope import add_envelope_arguments

    add_controllers_arguments(kinds)
    add_ch6_arguments(kinds)
    add_ch7_arguments(kinds)
    add_envelope_arguments(kinds)
    study.set_defaults(func=cmd_study)
    return study


def cmd_study(args) -> int:
    """Run the study named by ``args.study``; 0 when every flight completed, else 1."""
    from aerialftc.errors import UsageError

    if args.study == "controllers":
        from aerialftc.studies.controllers import cmd_controllers

        return cmd_controllers(args)
    if args.study == "ch6":
        from aerialftc.studies.ch6 import cmd_ch6

        try:
            return cmd_ch6(args)
        except ValueError as err:  # bad input: one line, exit 2
            raise UsageError(str(err).splitlines()[0]) from None
    if args.study == "ch7":
        from aerialftc.studies.ch7 import cmd_ch7

        return cmd_ch7(args)
    if args.study == "envelope":
        from aerialftc.studies.envelope import cmd_envelope

        return cmd_envelope(args)
    if args.study != "chatter":
        raise UsageError(
            f"unknown study {args.study!r}; choose chatter, controllers, ch6, ch7 or envelope"
        )
    from aerialftc.outputs import staged_dir
    from aerialftc.scenario import check_field, load_scenario
    from aerialftc.studies.checks import check_outputs

    try:
        scenario = load_scenario(args.scenario)
        if args.duration is not None:
            check_field("duration", args.duration, "--duration")
        if scenario.mission.attitude is None:
            raise ValueError(f"scenario {scenario.name!r} has no mission.attitude")
        if scenario.name not in STUDIES:
            raise ValueError(f"--scenario must be one of {', '.join(STUDIES)} (by its name)")
        out = check_outputs(
            out=args.out,
            default=Path("runs") / f"study-chatter-{time.strftime('%Y%m%d-%H%M%S')}",
            replace=True,  # a staged run directory, replaced whole
        )
    except ValueError as err:
        raise UsageError(str(err).splitlines()[0]) from None
    wall0 = time.perf_counter()
    flights = fly_study(scenario, duration=args.duration, progress=not args.quiet)
    with staged_dir(out, discard=(UsageError,)) as tmp:  # moved into place whole
        try:
            result = write_study(
                tmp, flights, window_study=args.window_study, figures=not args.no_figures
            )
        except ValueError as err:  # e.g. a --duration too short for the STFT window
            raise UsageError(str(err).splitlines()[0]) from None
        from aerialftc.studies.claims import write_claims

        claims = write_claims(tmp, CLAIM_PARTS[scenario.name], claim_results(result, flights))
    if not args.quiet:
        for c in claims:
            print(f"{c['id']}: {c['status']} ({c['measured']})")
        for fl in flights:
            print(f"{fl.case.label}: {fl.log.status} ({fl.log.wall_time_s:.1f} s wall)")
        print("IFAP high to low: " + " > ".join(result["summary"]["ranking_high_to_low"]["IFAP"]))
        print(f"written to {out} in {time.perf_counter() - wall0:.0f} s")
    return 0 if all(fl.log.status == "completed" for fl in flights) else 1


__all__ = [
    "CLAIM_PARTS",
    "ChatterCase",
    "ERROR_NAMES",
    "Flight",
    "INDEX_COLUMNS",
    "STUDIES",
    "THESIS_STFT",
    "add_study_parser",
    "case_scenario",
    "claim_results",
    "cmd_study",
    "dof_indices",
    "error_span_rows",
    "fly_study",
    "index_rows",
    "pitch_signals",
    "ranking",
    "window_study_rows",
    "write_csv",
    "write_figures",
    "write_markdown",
    "write_study",
]
