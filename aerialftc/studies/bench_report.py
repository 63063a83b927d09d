"""The files of ``aerialftc bench`` (:mod:`aerialftc.studies.bench`) and its command line.

:func:`write_bench` writes ``bench.csv`` (one row per flight), ``bench.json`` (everything),
``envelope.png`` (survival against rotor 1's loss per controller, the computed limit marked)
and ``bench.html`` (the score table, the suite and the plot inlined: one self-contained file).
"""

from __future__ import annotations

import base64
import csv
import html
import io
from pathlib import Path

from aerialftc.outputs import write_json

CSV_COLUMNS = ("controller", "case", "group", "rotor", "loss", "engine", "status", "survived",
               "max_position_error", "IAE_f", "IACI", "IFAP", "saturation_fraction",
               "sim_time_s", "wall_time_s", "message")  # fmt: skip
SCORE_COLUMNS = (
    ("survival", "survived", "{:.0%}"),
    ("largest_loss", "largest loss survived", "{:.0%}"),
    ("IAE_f", "IAE_f X+Y+Z [m·s]", "{:.3g}"),
    ("IACI", "IACI Z [N·s]", "{:.4g}"),
    ("IFAP", "IFAP Z", "{:.3g}"),
    ("saturation", "saturated", "{:.1%}"),
    ("wall_time_s", "wall [s]", "{:.1f}"),
)


def _cell(fmt: str, value) -> str:
    return "–" if value is None else fmt.format(value)


def format_scores(result: dict) -> str:
    """The score table as text: one line per controller, the named ones first."""
    head = ["controller", *(label for _, label, _ in SCORE_COLUMNS)]
    lines = [head]
    for c in result["controllers"]:
        s = result["scores"][c]
        lines.append([c + (" *" if c in result["named"] else ""),
                      *(_cell(fmt, s[k]) for k, _, fmt in SCORE_COLUMNS)])  # fmt: skip
    widths = [max(len(row[i]) for row in lines) for i in range(len(head))]
    return "\n".join("  ".join(x.ljust(w) for x, w in zip(row, widths, strict=True)).rstrip()
                     for row in lines)  # fmt: skip


def envelope_figure(result: dict):
    """The envelope plot: per controller, survived (1) or not (0) against rotor 1's loss."""
    from aerialftc.diagrams.report import pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    n = len(result["controllers"])
    for k, c in enumerate(result["controllers"]):
        rows = sorted((r for r in result["rows"] if r["controller"] == c and
                       r["group"] == "envelope"), key=lambda r: r["loss"])  # fmt: skip
        losses = [r["loss"] for r in rows]
        ys = [k] * len(rows)
        colors = ["tab:green" if r["survived"] else "tab:red" for r in rows]
        ax.scatter(losses, ys, c=colors, s=40 if c in result["named"] else 25,
                   marker="s" if c in result["named"] else "o")  # fmt: skip
    limit = result["limit"]
    ax.axvline(limit["hover_held"], color="k", ls="--", lw=1)
    ax.text(limit["hover_held"], n - 0.4, f" limit (yaw held) {limit['hover_held']:.0%}",
            fontsize=8, va="bottom")  # fmt: skip
    ax.set_yticks(range(n), [c + (" *" if c in result["named"] else "")
                             for c in result["controllers"]])  # fmt: skip
    ax.set_ylim(-0.7, n - 0.1)
    ax.set_xlabel("rotor 1 speed loss (green survived, red failed)")
    ax.set_title("Loss envelope in hover")
    ax.xaxis.set_major_formatter(plt.FuncFormatter(lambda x, _: f"{x:.0%}"))
    fig.tight_layout()
    return fig


def write_bench(out, result: dict) -> list[Path]:
    """bench.csv, bench.json, envelope.png and bench.html in ``out`` (created)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "bench.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=CSV_COLUMNS, extrasaction="ignore")
        w.writeheader()
        w.writerows(result["rows"])
    write_json(out / "bench.json", result)
    fig = envelope_figure(result)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    fig.savefig(out / "envelope.png", dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    (out / "bench.html").write_text(bench_html(result, buf.getvalue()), encoding="utf-8")
    return [out / n for n in ("bench.csv", "bench.json", "envelope.png", "bench.html")]


_STYLE = """body{font-family:system-ui,sans-serif;margin:2em;max-width:1100px;color:#222}
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:4px 8px;
text-align:right}th{background:#f2f2f2}td:first-child,th:first-child{text-align:left;white-space:nowrap}
tr.named{background:#fff7d6;font-weight:600}.ok{color:#17803d}.bad{color:#b3261e}
img{max-width:100%}td.ok,td.bad{text-align:center}"""


def bench_html(result: dict, png: bytes) -> str:
    """The self-contained page: the scores, the plot (inlined) and every flight's outcome."""
    e = html.escape
    head = "".join(f"<th>{e(label)}</th>" for _, label, _ in SCORE_COLUMNS)
    body = []
    for c in result["controllers"]:
        s = result["scores"][c]
        cls = ' class="named"' if c in result["named"] else ""
        cells = "".join(f"<td>{e(_cell(fmt, s[k]))}</td>" for k, _, fmt in SCORE_COLUMNS)
        mark = " *" if c in result["named"] else ""
        body.append(f"<tr{cls}><td>{e(c + mark)}</td>{cells}</tr>")
    cases = [c["name"] for c in result["suite"]]
    grid = ["<tr><th>case</th>" + "".join(f"<th>{e(c)}</th>" for c in result["controllers"])
            + "</tr>"]  # fmt: skip
    by = {(r["controller"], r["case"]): r for r in result["rows"]}
    for case in cases:
        cells = []
        for c in result["controllers"]:
            r = by.get((c, case))
            ok = r is not None and r["survived"]
            tip = "" if r is None else f"{r['status']}, max |e_pos| {r['max_position_error']:.3f} m"
            cells.append(f'<td class="{"ok" if ok else "bad"}" title="{e(tip)}">'
                         f'{"✓" if ok else "✗"}</td>')  # fmt: skip
        grid.append(f"<tr><td>{e(case)}</td>{''.join(cells)}</tr>")
    lim = result["limit"]
    img = base64.b64encode(png).decode("ascii")
    mode = "quick" if result["quick"] else "full"
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>aerialftc bench</title>
<style>{_STYLE}</style></head><body>
<h1>aerialftc bench ({mode} suite)</h1>
<p>{len(result["suite"])} flights per controller on LARGE_AM hovering at 2 m: the same faults,
seeds and scoring for each. Named controllers (<b>*</b>, highlighted) beside the shipped ones.
Survived: completed with the position error within {result["position_error_limit_m"]:g} m.
Indices are means over the fault flights that completed. Computed limit of rotor 1's loss in
hover: {lim["hover_held"]:.1%} (yaw held), {lim["hover_free"]:.1%} (yaw free).
Wall time {result["wall_time_s"]:.0f} s.</p>
<table><tr><th>controller</th>{head}</tr>
{"".join(body)}</table>
<h2>Loss envelope</h2>
<img alt="envelope" src="data:image/png;base64,{img}">
<h2>Every flight</h2>
<p>✓ survived, ✗ not (hover over a cell for the status and the largest position error).</p>
<div style="overflow-x:auto"><table>{"".join(grid)}</table></div>
</body></html>
"""


__all__ = ["CSV_COLUMNS", "bench_html", "envelope_figure", "format_scores", "write_bench"]
