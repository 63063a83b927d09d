"""The results of ``aerialftc study envelope``: the flown rows read back, the survival boundary
of each fault set against the computed limits, and the files the study writes
(``envelope.csv``, ``envelope.json``, ``boundaries.md`` and one heatmap per onset).

The flights themselves are :mod:`aerialftc.studies.envelope`; the limit table is
:mod:`aerialftc.studies.limit`.
"""

from __future__ import annotations

import math

from aerialftc.studies.limit import pair_kind

ENVELOPE_COLUMNS = (
    "fdd", "posture", "rotors", "kind", "loss", "onset", "engine", "status", "sim_time_s",
    "survived", "IAE_f_position", "max_position_error", "saturation_fraction",
    "samples_collected", "samples_planned", "wall_time_s", "message", "arm_moved_at",
    "arm_rotors", "settled_position_error", "max_rotor_speed_ratio", "switched_at",
)  # fmt: skip
POSTURES = ("scenario", "stowed", "recovery", "reactive")  # or joint angles "q1;q2"


def read_rows(path) -> list[dict]:
    """The rows of an ``envelope.csv`` with their types back (numbers, booleans, None)."""
    import csv

    def value(key, text):
        if key in ("fdd", "posture", "rotors", "kind", "engine", "status", "message", "arm_rotors"):
            return text
        if key == "survived":
            return text == "True"
        if text == "":
            return None
        return int(text) if key.startswith("samples_") else float(text)

    with open(path, newline="") as fh:
        rows = [{k: value(k, v) for k, v in r.items()} for r in csv.DictReader(fh)]
    for r in rows:
        r.setdefault("posture", "scenario")
    return rows


def _selection(rows, fdd, rotors, onset=None, posture=None):
    return sorted((r for r in rows if r["fdd"] == fdd and r["rotors"] == rotors
                   and (onset is None or r["onset"] == onset)
                   and (posture is None or r.get("posture", "scenario") == posture)),
                  key=lambda r: r["loss"])  # fmt: skip


def survival_boundary(rows, fdd, rotors, onset=None, posture=None) -> float | None:
    """The largest loss below which every flown loss of (fdd, rotors[, onset, posture])
    survived; None when even the smallest flown loss failed."""
    best = None
    for r in _selection(rows, fdd, rotors, onset, posture):
        if not r["survived"]:
            break
        best = r["loss"]
    return best


def first_failure(rows, fdd, rotors, onset=None, posture=None) -> float | None:
    """The smallest flown loss of (fdd, rotors[, onset, posture]) that did not survive."""
    return next((r["loss"] for r in _selection(rows, fdd, rotors, onset, posture)
                 if not r["survived"]), None)  # fmt: skip


def _pp(limit, survived):
    if limit is None or survived is None or not math.isfinite(limit):
        return None
    return 100.0 * (limit - survived)


def envelope_groups(rows):
    """(fdd, posture, rotors, onset) of every fault set and onset flown, in table order."""
    fdds = sorted({r["fdd"] for r in rows})
    postures = sorted({r.get("posture", "scenario") for r in rows}, key=_posture_order)
    sets = sorted({r["rotors"] for r in rows}, key=lambda s: (len(s), s))
    out = []
    for fdd in fdds:
        for posture in postures:
            for rs in sets:
                for onset in sorted({r["onset"] for r in rows if r["rotors"] == rs}):
                    if _selection(rows, fdd, rs, onset, posture):
                        out.append((fdd, posture, rs, onset))
    return out


def _posture_order(p):
    return (POSTURES.index(p) if p in POSTURES else len(POSTURES), p)


def boundary_rows(rows, limits) -> list[dict]:
    """Per fault set: the largest loss survived, the first that failed, and the computed
    limits (``limits[(posture, rotors, onset)]`` of :func:`flight_limits`) with the gaps in
    percentage points (limit − survived)."""
    out = []
    for fdd, posture, rs, onset in envelope_groups(rows):
        b = survival_boundary(rows, fdd, rs, onset, posture)
        lim = limits.get((posture, rs, onset), {})
        out.append({
            "fdd": fdd, "posture": posture, "rotors": rs,
            "kind": pair_kind(int(x) for x in rs.split("+")), "onset": onset, "survived_up_to": b,
            "first_failed": first_failure(rows, fdd, rs, onset, posture),
            "limit_hover_yaw_held": lim.get("hover_held"),
            "limit_hover_yaw_free": lim.get("hover_free"),
            "limit_yaw_held": lim.get("flight_held"), "limit_yaw_free": lim.get("flight_free"),
            "load_factor": lim.get("load_factor"),
            "gap_hover_pp": _pp(lim.get("hover_held"), b),
            "gap_pp": _pp(lim.get("flight_held"), b),
        })  # fmt: skip
    return out


def write_envelope(out, scenario, rows, *, limits, wall_time_s) -> dict:
    """``envelope.csv``, ``envelope.json`` (boundaries against the limits) and heatmaps."""
    import csv
    import json
    from pathlib import Path

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with (out / "envelope.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(ENVELOPE_COLUMNS))
        w.writeheader()
        w.writerows(rows)
    boundaries = boundary_rows(rows, limits)
    flight_time = sum(r["wall_time_s"] for r in rows)
    summary = {
        "scenario": scenario.name,
        "vehicle": scenario.vehicle.name,
        "controller": scenario.controller,
        "gains_preset": scenario.gains_preset,
        "flights": len(rows),
        "engines": sorted({r["engine"] for r in rows}),
        "wall_time_s": wall_time_s,
        "wall_time_per_flight_s": wall_time_s / max(len(rows), 1),
        "flight_wall_time_per_flight_s": flight_time / max(len(rows), 1),
        "simulated_s": sum(r["sim_time_s"] for r in rows),
        "boundaries": boundaries,
    }
    (out / "envelope.json").write_text(json.dumps(summary, indent=2))
    (out / "boundaries.md").write_text(format_boundaries(boundaries) + "\n")
    summary["figures"] = [p.name for p in _heatmaps(out, rows, limits)]
    return summary


def format_boundaries(boundaries) -> str:
    """A Markdown table of :func:`boundary_rows`."""

    def pct(x):
        return "–" if x is None or not math.isfinite(x) else f"{100 * x:.1f} %"

    def pp(x):
        return "–" if x is None else f"{x:+.1f}"

    head = ["fdd", "arm", "rotors", "onset (s)", "survived to", "failed at",
            "limit hover (held / free)", "limit flight (held)", "gap hover (pp)",
            "gap flight (pp)"]  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for b in boundaries:
        rs = b["rotors"] if b["kind"] == "single" else f"{b['rotors']} ({b['kind']})"
        lines.append("| " + " | ".join([
            b["fdd"], b["posture"], rs, f"{b['onset']:g}", pct(b["survived_up_to"]),
            pct(b["first_failed"]),
            f"{pct(b['limit_hover_yaw_held'])} / {pct(b['limit_hover_yaw_free'])}",
            pct(b["limit_yaw_held"]), pp(b["gap_hover_pp"]), pp(b["gap_pp"]),
        ]) + " |")  # fmt: skip
    return "\n".join(lines)


def _heatmaps(out, rows, limits) -> list:
    """One figure per onset: a panel per (fdd, posture), a row per fault set, the outcome per
    loss; the computed limits drawn on each row (solid: hover, dashed: the rest of the flight,
    yaw held)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    groups = envelope_groups(rows)
    panels = sorted({(f, p) for f, p, _, _ in groups}, key=lambda k: (k[0], _posture_order(k[1])))
    onsets = sorted({o for _, _, rs, o in groups if "+" not in rs})
    pair_onset = {rs: o for _, _, rs, o in groups if "+" in rs}  # pairs fly at one onset
    sets = sorted({rs for _, _, rs, _ in groups}, key=lambda s: (len(s), s))
    losses = sorted({r["loss"] for r in rows})
    code = {"completed": 0, "crashed": 2, "diverged": 3}
    cmap = matplotlib.colors.ListedColormap(["#4caf50", "#ffc107", "#e53935", "#8e24aa"])
    x = np.asarray(losses)  # cell edges halfway between the flown losses
    pad = 0.5 * (np.diff(x).min() if x.size > 1 else 0.05)
    edges = np.concatenate([[x[0] - pad], 0.5 * (x[1:] + x[:-1]), [x[-1] + pad]])
    paths = []
    for onset in onsets:
        fig, axes = plt.subplots(1, len(panels), figsize=(4.5 * len(panels),
                                 0.45 * len(sets) + 2.0), squeeze=False)  # fmt: skip
        for ax, (fdd, posture) in zip(axes[0], panels, strict=True):
            grid = np.full((len(sets), len(losses)), np.nan)
            for r in rows:
                if r["fdd"] != fdd or r.get("posture", "scenario") != posture:
                    continue
                if "+" not in r["rotors"] and r["onset"] != onset:
                    continue
                value = code.get(r["status"], 3)
                if value == 0 and not r["survived"]:
                    value = 1  # completed but off the path or missed samples
                grid[sets.index(r["rotors"]), losses.index(r["loss"])] = value
            ax.pcolormesh(edges, np.arange(len(sets) + 1) - 0.5, np.ma.masked_invalid(grid),
                          cmap=cmap, vmin=-0.5, vmax=3.5)  # fmt: skip
            ax.invert_yaxis()
            for i, rs in enumerate(sets):
                o = onset if "+" not in rs else pair_onset.get(rs)
                lim = limits.get((posture, rs, o), {})
                for key, style in (("hover_held", "-"), ("flight_held", "--")):
                    value = lim.get(key)
                    if value is not None and math.isfinite(value):
                        ax.plot([value, value], [i - 0.45, i + 0.45], color="k", lw=2.0,
                                ls=style)  # fmt: skip
            ax.set_yticks(range(len(sets)), sets)
            ax.set_xlabel("speed loss (eq 2.48)")
            arm = "" if posture == "scenario" else f", arm {posture}"
            ax.set_title(f"fdd = {fdd}{arm}, onset {onset:g} s", fontsize=9)
        legend = "green survived · amber completed off the task · red crashed · purple diverged"
        fig.suptitle(legend + "\nblack: the computed limit, yaw held (solid: hover at the onset's "
                     "arm posture; dashed: the rest of the flight)", fontsize=8)  # fmt: skip
        fig.tight_layout()
        path = out / f"envelope_onset_{onset:g}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


__all__ = [
    "ENVELOPE_COLUMNS",
    "POSTURES",
    "boundary_rows",
    "envelope_groups",
    "first_failure",
    "format_boundaries",
    "read_rows",
    "survival_boundary",
    "write_envelope",
]
