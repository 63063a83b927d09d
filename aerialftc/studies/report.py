"""``aerialftc report``: the thesis's experiments rerun from scratch, every claim beside its number.

``aerialftc report --out DIR [--quick] [--workers N | --scheduler ADDRESS] [--only PART ...]``
runs the report's parts (:data:`PARTS`, one per thesis experiment), decides every claim of
:mod:`aerialftc.studies.claims` on their results and writes

* ``DIR/report.html``: one self-contained page (figures embedded): the claims table first
  (claim, thesis section, the thesis's statement and number, what was measured, holds / partly /
  does not hold, a link to the evidence), then a section per part with its tables and figures,
  the environment, the package versions and the wall time of each part;
* ``DIR/report.md``: the same in Markdown (figures linked);
* ``DIR/report.json``: the verdicts and the part records, for scripts;
* ``DIR/PART/``: every part's own study folder (run directories, CSV, figures) and
  ``DIR/PART/part.json``, its record.

Resuming. A part's record holds the digest of its inputs: its settings (budgets, seeds) and the
package's source. A finished part whose digest is unchanged is reused as it stands; an
interrupted one (record "running" with the same digest) continues, its tuning runs resumed from
their stores; a part whose inputs changed is flown again from an empty folder. ``--only`` runs
the named parts; the page still shows every other part that has a current record in ``DIR``.

``--quick`` shrinks every budget (shorter logs, fewer flights and evaluations, one seed) for a
smoke run; its digest differs from the full run's, and the page says it is a quick run.
"""

from __future__ import annotations

import base64
import hashlib
import html
import json
import os
import platform
import shutil
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

from aerialftc.studies.claims import FAILS, HOLDS, NOT_RUN, PARTLY, Verdict, all_claims
from aerialftc.studies.report_parts import PART_NAMES, PARTS, Budget, _jsonable, _write_json

PACKAGE_DIR = Path(__file__).resolve().parents[1]


# -- helpers -------------------------------------------------------------------------------------
def source_digest(root: Path = PACKAGE_DIR) -> str:
    """SHA-256 of the package's sources (Python files, shipped scenarios and models)."""
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.is_file() and p.suffix in (".py", ".toml", ".npz") and "__pycache__" not in p.parts:
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()


def _digest(settings: dict, code: str) -> str:
    blob = json.dumps({"settings": _jsonable(settings), "code": code}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


# -- running -------------------------------------------------------------------------------------
@dataclass
class PartRecord:
    """What ``DIR/PART/part.json`` holds."""

    name: str
    digest: str
    status: str  # "running", "done", "failed"
    settings: dict
    results: dict | None = None
    wall_time_s: float | None = None
    error: str | None = None
    finished: str | None = None
    quick: bool = False
    extra: dict = field(default_factory=dict)

    @classmethod
    def read(cls, path: Path) -> PartRecord | None:
        try:
            d = json.loads(path.read_text())
            return cls(**d)
        except (OSError, ValueError, TypeError):
            return None

    def write(self, path: Path) -> None:
        _write_json(path, self.__dict__)


def run_report(
    out,
    *,
    quick: bool = False,
    only=None,
    workers: int = 1,
    scheduler: str | None = None,
    log=print,
) -> dict:
    """Run (or resume) the report into ``out``; returns ``report.json``'s content.

    Parameters
    ----------
    out : path of the report folder (made if missing).
    quick : reduced budgets (a smoke run).
    only : part names to run (default all); others are shown from their current records.
    workers, scheduler : where tuning evaluations run (local processes or a Dask scheduler).
    log : called with one progress line at a time.
    """
    only = tuple(only) if only else PART_NAMES
    unknown = [n for n in only if n not in PART_NAMES]
    if unknown:
        raise ValueError(
            f"--only: unknown part(s) {', '.join(unknown)}; parts: {', '.join(PART_NAMES)}"
        )
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"--workers must be an integer >= 1, got {workers!r}")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out: {out} exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    budget = Budget(quick, workers, scheduler, log)
    code = source_digest()
    wall0 = time.perf_counter()
    records = {}
    for part in PARTS:
        settings = part.settings(quick)
        digest = _digest(settings, code)
        folder = out / part.name
        path = folder / "part.json"
        old = PartRecord.read(path)
        if old is not None and old.digest == digest and old.status == "done":
            records[part.name] = old
            if part.name in only:
                log(f"{part.name}: reused (inputs unchanged)")
            continue
        if part.name not in only:
            continue
        if old is None or old.digest != digest:
            if folder.exists():
                shutil.rmtree(folder)  # inputs changed: nothing in it can be trusted
        folder.mkdir(parents=True, exist_ok=True)
        rec = PartRecord(part.name, digest, "running", settings, quick=quick)
        rec.write(path)
        log(f"{part.name}: {part.title} ...")
        t0 = time.perf_counter()
        try:
            rec.results = _jsonable(part.run(folder, settings, budget))
            rec.status = "done"
        except KeyboardInterrupt:
            raise
        except Exception as err:  # a failed part is reported, the others still run
            rec.status = "failed"
            rec.error = f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"
            (folder / "error.txt").write_text(traceback.format_exc())
        rec.wall_time_s = time.perf_counter() - t0
        rec.finished = time.strftime("%Y-%m-%d %H:%M:%S")
        rec.write(path)
        records[part.name] = rec
        log(
            f"{part.name}: {rec.status} in {rec.wall_time_s:.0f} s"
            + (f" ({rec.error})" if rec.error else "")
        )
    report = _decide(records, quick, time.perf_counter() - wall0)
    _write_json(out / "report.json", report)
    (out / "report.md").write_text(render_markdown(report, records))
    (out / "report.html").write_text(render_html(report, records, out))
    return report


def _decide(records: dict, quick: bool, wall: float) -> dict:
    results = {n: r.results for n, r in records.items() if r.status == "done"}
    claims = []
    for c in all_claims():
        rec = records.get(c.part)
        if rec is not None and rec.status == "failed":
            v = Verdict(f"part failed: {rec.error}", NOT_RUN)
        else:
            try:
                v = c.verdict(results)
            except (KeyError, ValueError, ZeroDivisionError, TypeError) as err:
                v = Verdict(
                    f"cannot decide from the results ({type(err).__name__}: {err})", NOT_RUN
                )
        claims.append(
            {
                "id": c.id,
                "section": c.section,
                "statement": c.statement,
                "thesis": c.thesis,
                "measure": c.measure,
                "part": c.part,
                "test": c.test,
                "measured": v.measured,
                "verdict": v.status,
                "status": v.status,
                "seeds": list(v.seeds) or [v.status],
                "evidence": [ev.as_dict() for ev in v.evidence],
            }
        )
    counts = {s: sum(c["verdict"] == s for c in claims) for s in (HOLDS, PARTLY, FAILS, NOT_RUN)}
    return {
        "quick": quick,
        "wall_time_s": wall,
        # a resumed report reuses parts: what they took when they ran, summed
        "parts_wall_time_s": sum(r.wall_time_s or 0.0 for r in records.values()),
        "generated": time.strftime("%Y-%m-%d %H:%M:%S"),
        "counts": counts,
        "claims": claims,
        "environment": environment(),
        "parts": {
            n: {
                "status": r.status,
                "wall_time_s": r.wall_time_s,
                "quick": r.quick,
                "error": r.error,
                "finished": r.finished,
            }
            for n, r in records.items()
        },
    }


def environment() -> dict:
    """Machine, Python and the versions of the packages the results depend on."""
    from importlib import metadata

    versions = {}
    for name in ("aerialftc", "drake", "numpy", "scipy", "numba", "pymoo", "torch", "matplotlib"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "versions": versions,
    }


# -- rendering -----------------------------------------------------------------------------------
def _cell(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return "" if v is None else str(v)


def _wall_text(report: dict) -> str:
    """ "wall time N s", and the parts' own sum where parts were reused from earlier runs."""
    wall, parts = report["wall_time_s"], report.get("parts_wall_time_s")
    text = f"wall time {wall:.0f} s"
    if parts is not None and parts > wall + 1.0:
        text += f" (parts reused from earlier runs; the parts took {parts:.0f} s in all)"
    return text


def _seeds_text(c: dict) -> str:
    """"holds in k of N" where a claim was decided over several seeds, else ""."""
    seeds = c.get("seeds") or []
    if len(seeds) < 2:
        return ""
    return f"holds in {seeds.count(HOLDS)} of {len(seeds)}: " + ", ".join(seeds)


def render_markdown(report: dict, records: dict) -> str:
    """``report.md``: claims table, then each part's tables, figures (linked), environment."""
    lines = [
        "# aerialftc report" + (" (quick run: reduced budgets)" if report["quick"] else ""),
        "",
        f"Generated {report['generated']}; {_wall_text(report)}; "
        + ", ".join(f"{n} {s}" for s, n in report["counts"].items()),
        "",
        "## Claims",
        "",
        "| claim | section | thesis | measured | verdict | seeds | evidence |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in report["claims"]:
        lines.append(
            f"| {c['statement']} | {c['section']} | {c['thesis']} | {c['measured']} | "
            f"**{c['verdict']}** | {_seeds_text(c)} | [{c['part']}]({c['part']}/) |"
        )
    rows = [(c, ev) for c in report["claims"] for ev in c.get("evidence", [])]
    if rows:
        lines += ["", "### Evidence rows", "",
                  "| claim | evidence | decides | status | measured |", "|---|---|---|---|---|"]
        lines += [f"| `{c['id']}` | {ev['label']} | {'yes' if ev['decides'] else 'no'} | "
                  f"{ev['status']} | {ev['measured']} |" for c, ev in rows]  # fmt: skip
    for part in PARTS:
        rec = records.get(part.name)
        lines += ["", f"## {part.chapter} {part.title} (`{part.name}`)", ""]
        if rec is None:
            lines.append("Not run.")
            continue
        lines.append(
            f"Status {rec.status}; {rec.wall_time_s or 0:.0f} s"
            + ("; quick budgets" if rec.quick else "")
            + (f"; error: {rec.error}" if rec.error else "")
        )
        for t in (rec.results or {}).get("tables", []):
            lines += [
                "",
                f"**{t['title']}**",
                "",
                "| " + " | ".join(t["columns"]) + " |",
                "|" + "---|" * len(t["columns"]),
            ]
            lines += ["| " + " | ".join(_cell(v) for v in row) + " |" for row in t["rows"]]
        for f in (rec.results or {}).get("figures", []):
            lines += ["", f"![{f}]({part.name}/{f})"]
    env = report["environment"]
    lines += [
        "",
        "## Environment",
        "",
        f"Python {env['python']} on {env['platform']}, {env['cpus']} CPUs",
        "",
    ]
    lines += [f"- {k} {v}" for k, v in env["versions"].items()]
    return "\n".join(lines) + "\n"


_CSS = """body{font-family:sans-serif;margin:2em;max-width:1200px}table{border-collapse:collapse;
margin:1em 0}td,th{border:1px solid #bbb;padding:4px 8px;vertical-align:top;font-size:14px}
th{background:#eee}.holds{background:#cfc}.partly{background:#ffd}.fails{background:#fcc}
.notrun{background:#ddd}img{max-width:100%;border:1px solid #ccc;margin:.5em 0}
.banner{background:#ffd;padding:.5em;border:1px solid #cc9}"""
_CLASS = {HOLDS: "holds", PARTLY: "partly", FAILS: "fails", NOT_RUN: "notrun"}


def render_html(report: dict, records: dict, out: Path) -> str:
    """``report.html``: one page, every figure embedded as a data URI."""
    e = html.escape
    body = ["<h1>aerialftc report</h1>"]
    if report["quick"]:
        body.append(
            '<p class="banner">Quick run: reduced budgets (a smoke run, not the '
            "thesis's budgets).</p>"
        )
    body.append(
        f"<p>Generated {e(report['generated'])}; {e(_wall_text(report))}; "
        + ", ".join(f"{n} {e(s)}" for s, n in report["counts"].items())
        + "</p>"
    )
    body.append(
        '<h2 id="claims">Claims</h2><table id="claims-table"><tr><th>claim</th>'
        "<th>section</th><th>thesis</th><th>measured</th><th>verdict</th>"
        "<th>evidence</th></tr>"
    )
    for c in report["claims"]:
        rows = "".join(
            f"<li>{e(ev['label'])}{'' if ev['decides'] else ' (decides nothing)'}: "
            f"<b>{e(ev['status'])}</b>; {e(ev['measured'])}</li>"
            for ev in c.get("evidence", [])
        )
        seeds = _seeds_text(c)
        body.append(
            f"<tr><td>{e(c['statement'])}<br><small><code>{e(c['id'])}</code>; "
            f"{e(c['measure'])}</small></td><td>{e(c['section'])}</td><td>{e(c['thesis'])}</td>"
            f'<td>{e(c["measured"])}' + (f"<ul><small>{rows}</small></ul>" if rows else "")
            + f'</td><td class="{_CLASS[c["verdict"]]}">{e(c["verdict"])}'
            + (f"<br><small>{e(seeds)}</small>" if seeds else "")
            + f'</td><td><a href="#{e(c["part"])}">{e(c["part"])}</a> '
            f'(<a href="{e(c["part"])}/">folder</a>)</td></tr>'
        )
    body.append("</table>")
    for part in PARTS:
        rec = records.get(part.name)
        body.append(f'<h2 id="{e(part.name)}">{e(part.chapter)} {e(part.title)}</h2>')
        if rec is None:
            body.append("<p>Not run.</p>")
            continue
        body.append(
            f"<p>Status {e(rec.status)}; {rec.wall_time_s or 0:.0f} s"
            + ("; quick budgets" if rec.quick else "")
            + (f"; error: {e(rec.error)}" if rec.error else "")
            + "</p>"
        )
        for t in (rec.results or {}).get("tables", []):
            body.append(
                f"<h3>{e(t['title'])}</h3><table><tr>"
                + "".join(f"<th>{e(c)}</th>" for c in t["columns"])
                + "</tr>"
            )
            for row in t["rows"]:
                body.append("<tr>" + "".join(f"<td>{e(_cell(v))}</td>" for v in row) + "</tr>")
            body.append("</table>")
        for f in (rec.results or {}).get("figures", []):
            p = out / part.name / f
            if p.is_file():
                data = base64.b64encode(p.read_bytes()).decode()
                body.append(
                    f'<figure><img alt="{e(f)}" src="data:image/png;base64,{data}">'
                    f"<figcaption>{e(f)}</figcaption></figure>"
                )
    env = report["environment"]
    body.append(
        f"<h2>Environment</h2><p>Python {e(env['python'])} on {e(env['platform'])}, "
        f"{env['cpus']} CPUs</p><ul>"
        + "".join(f"<li>{e(k)} {e(str(v))}</li>" for k, v in env["versions"].items())
        + "</ul><h2>Wall time per part</h2><ul>"
        + "".join(
            f"<li>{e(n)}: {p['status']}, {p['wall_time_s'] or 0:.0f} s</li>"
            for n, p in report["parts"].items()
        )
        + "</ul>"
    )
    return (
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>aerialftc report</title>"
        f"<style>{_CSS}</style></head><body>" + "\n".join(body) + "</body></html>\n"
    )


# -- command line --------------------------------------------------------------------------------
def add_report_parser(subparsers) -> None:
    """Declare ``aerialftc report``."""
    p = subparsers.add_parser("report", help="rerun the thesis's experiments; claims vs numbers")
    p.add_argument("--out", required=True, help="report folder (resumed if it holds one)")
    p.add_argument("--quick", action="store_true", help="reduced budgets (a smoke run)")
    p.add_argument("--only", nargs="+", metavar="PART", help="parts: " + ", ".join(PART_NAMES))
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=1, help="local processes for tuning")
    g.add_argument("--scheduler", help="Dask scheduler address for tuning")
    p.set_defaults(func=cmd_report)


def cmd_report(args) -> int:
    """0 when every part that ran finished, 1 when one failed; bad arguments exit 2."""
    from aerialftc.errors import UsageError
    from aerialftc.studies.checks import check_outputs

    try:
        check_outputs(out=args.out, scheduler=args.scheduler)  # before any part runs
        report = run_report(
            args.out,
            quick=args.quick,
            only=args.only,
            workers=args.workers,
            scheduler=args.scheduler,
        )
    except ValueError as err:
        raise UsageError(str(err).splitlines()[0]) from None
    c = report["counts"]
    print(
        f"report: {c[HOLDS]} hold, {c[PARTLY]} partly, {c[FAILS]} do not hold, "
        f"{c[NOT_RUN]} not run; {_wall_text(report)}; "
        f"{Path(args.out) / 'report.html'}"
    )
    failed = [n for n, p in report["parts"].items() if p["status"] == "failed"]
    return 1 if failed else 0
