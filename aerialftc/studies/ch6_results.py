"""What ``aerialftc study ch6`` makes of its runs (:mod:`aerialftc.studies.ch6`): the
reaching-law flights on ISMC's picked gains, the tables (comparison, fronts, gains, the
reaching laws), the Chapter 6 claims decided on them, and the figures.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from aerialftc.controllers import PRESETS, controller_spec
from aerialftc.frames import DOF_NAMES
from aerialftc.outputs import write_json
from aerialftc.studies.claims import CH6_SPECS, all_claims, ch6_comparisons

TABLE_6_4 = {"AISMC_ph": "table6.4/AISMC_ph", "AISMC_rh": "table6.4/AISMC_rh"}  # active FTC
# floor of the denominator of the engine-agreement column: objectives that vanish (IAE of a DoF
# the mission never moves, ~1e-18) compare absolutely
ENGINE_ATOL = 1e-9

# -- the reaching laws alone: ISMC's picked gains flown with sgn, tanh and sat ---------------------
REACHING_LAWS = {"ISMC": "sgn", "ISMC_h": "tanh", "ISMC_b": "sat"}


def reaching_law_jobs(out: Path, records, picks, objectives) -> list[tuple]:
    """Flights of ISMC's picked gains (k1, k2, c1, c2 per DoF; the same surface and gains)
    with the tanh (ISMC_h) and saturation (ISMC_b) reaching laws, λ the controllers' default
    (0.3, Table 7.2's continuous λ), into ``flights/reaching-<ISMC key>/<controller>``; the
    ISMC's own flight is its picked member's. Only flights not yet flown."""
    from aerialftc.scenario import load_scenario

    jobs = []
    for rec in records:
        if rec.controller != "ISMC" or picks.get(rec.key) is None:
            continue
        picked = load_scenario(out / "flights" / rec.key / "scenario.toml")
        for law in ("ISMC_h", "ISMC_b"):
            d = out / "flights" / f"reaching-{rec.key}" / law
            if (d / "summary.json").is_file():
                continue
            d.mkdir(parents=True, exist_ok=True)
            same = picked.replace(controller=law, gains=dict(picked.gains), gains_preset="",
                                  name=f"{picked.name}-{law}-same-gains")  # fmt: skip
            (d / "scenario.toml").write_text(same.to_toml())
            jobs.append((str(d / "scenario.toml"), str(d), objectives, False))
    return jobs


def reaching_law_rows(out: Path, records, objectives) -> list[dict]:
    """The same-gain reaching-law table: per ISMC run (mode, seed) the IFAP, IACI and IAE_f of
    each DoF with sgn, tanh and sat on ISMC's picked gains (Drake flights)."""
    rows = []
    for rec in records:
        if rec.controller != "ISMC":
            continue
        dirs = {"ISMC": out / "flights" / rec.key}
        dirs |= {law: out / "flights" / f"reaching-{rec.key}" / law for law in ("ISMC_h", "ISMC_b")}
        for law, d in dirs.items():
            path = d / "summary.json"
            if not path.is_file():
                continue
            summary = json.loads(path.read_text())
            row = {"mode": rec.mode, "seed_index": rec.seed_index, "controller": law,
                   "reaching_law": REACHING_LAWS[law], "status": summary["status"]}  # fmt: skip
            values = summary.get("objectives", {})
            for index in ("IFAP", "IACI", "IAE_f"):
                for dof in DOF_NAMES:
                    row[f"{index}_{dof}"] = values.get(f"{index}_{dof}")
            rows.append(row)
    return rows


# =================================================================================================
# Tables
# =================================================================================================


def collect(out: Path, records, picks, objectives, settings=None) -> dict:
    """The study's tables from its run and flight directories (``settings``: the study's
    :class:`~aerialftc.studies.ch6.StudySettings`, None: seed 0); ``verdicts["seeds"]`` the
    claims' inputs per seed: ``front_rows`` (every run: its front's minima, status "no front"
    when it is empty) and ``drake_rows`` (every picked member's Drake flight, crashed or not)."""
    from aerialftc.tuning.pareto import read_front

    seed0 = 0 if settings is None else settings.seed
    comparison, fronts, gains = [], [], []
    for rec in records:
        _, X, obj_labels, F = read_front(out / "tuning" / rec.key / "front.csv")
        fr = {"controller": rec.controller, "mode": rec.mode, "seed": seed0 + rec.seed_index,
              "seed_index": rec.seed_index, "status": "completed" if len(F) else "no front",
              "front_size": len(F)}  # fmt: skip
        minima = {lab: float(F[:, j].min()) for j, lab in enumerate(obj_labels)} if len(F) else {}
        fr.update({lab: minima.get(lab) for lab in obj_labels})
        fronts.append(fr)
        row = {
            "controller": rec.controller,
            "mode": rec.mode,
            "seed": seed0 + rec.seed_index,
            "seed_index": rec.seed_index,
            "status": "no front",
            "front_size": len(F),
            "pick_row": None,
            "evaluations": rec.pop * rec.gens,
            "tune_wall_s": round(rec.wall_time_s, 1),
            "flight_wall_s": None,
            "max_rel_diff_engine": None,
        }
        p = picks.get(rec.key)
        summary_path = out / "flights" / rec.key / "summary.json"
        if p is not None and summary_path.is_file():
            summary = json.loads(summary_path.read_text())
            values = summary.get("objectives", {})
            row.update(
                status=summary["status"],
                pick_row=p["row"],
                flight_wall_s=round(summary["wall_time_s"], 1),
            )
            if summary["status"] == "completed":
                diffs = [
                    abs(values[k] - v) / max(abs(v), ENGINE_ATOL) for k, v in p["F"].items()
                    if values.get(k) is not None
                ]  # fmt: skip
                row["max_rel_diff_engine"] = max(diffs) if diffs else None
            for label in obj_labels:
                row[label] = values.get(label)
            spec = controller_spec(rec.controller)
            for field in spec.tuned:
                gains.append(
                    {"controller": rec.controller, "mode": rec.mode, "gain": field,
                     "seed": seed0 + rec.seed_index}
                    | {d: p["x"][f"{field}_{d}"] for d in DOF_NAMES}
                )  # fmt: skip
        else:
            for label in obj_labels:
                row[label] = None
        comparison.append(row)
    for controller, key in TABLE_6_4.items():
        if any(g["controller"] == controller for g in gains):
            preset = PRESETS[key].gains
            for field in controller_spec(controller).tuned:
                gains.append(
                    {"controller": controller, "mode": "Table 6.4", "gain": field}
                    | {d: float(v) for d, v in zip(DOF_NAMES, getattr(preset, field), strict=True)}
                )
    n_seeds = 1 + max((r.seed_index for r in records), default=0)
    reaching = reaching_law_rows(out, records, objectives)
    verdicts = {"seeds": [
        {"seed": seed0 + k,
         "front_rows": [r for r in fronts if r["seed_index"] == k],
         "drake_rows": [r for r in comparison if r["seed_index"] == k]}
        for k in range(n_seeds)
    ], "reaching_laws": reaching}  # fmt: skip
    return {
        "comparison": comparison,
        "fronts": fronts,
        "gains": gains,
        "verdicts": verdicts,
        "reaching_laws": reaching,
        "objectives": list(objectives),
        "records": records,
    }


def _fmt(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return "–" if not math.isfinite(v) else f"{v:.4g}"
    return str(v)


def _write_csv(path: Path, rows: list[dict]) -> None:
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, keys)
        w.writeheader()
        w.writerows(rows)


def _md_table(header, rows) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_fmt(v) for v in r) + " |" for r in rows]
    return lines


def comparison_markdown(comparison: list[dict], objectives) -> str:
    """One table per index: rows controllers, columns each DoF passive | active (Ch 6.3–6.5)."""
    by = {(r["controller"], r["mode"]): r for r in comparison}
    controllers = list(dict.fromkeys(r["controller"] for r in comparison))
    modes = list(dict.fromkeys(r["mode"] for r in comparison))
    lines = [
        "# Chapter 6: the picked gains of every controller flown through the Drake diagram",
        "",
        "Status, front size and the largest relative difference between the tuning engine's "
        "objectives of the picked member and the Drake flight's:",
        "",
    ]
    header = ["controller", "mode", "status", "front", "evaluations", "tune s", "Δ engine"]
    rows = [
        [r["controller"], r["mode"], r["status"], r["front_size"], r["evaluations"],
         r["tune_wall_s"], r["max_rel_diff_engine"]]
        for r in comparison
    ]  # fmt: skip
    lines += _md_table(header, rows)
    for index in objectives:
        lines += ["", f"## {index}", ""]
        header = ["controller"] + [f"{d} {m}" for d in DOF_NAMES for m in modes]
        rows = [
            [c] + [by.get((c, m), {}).get(f"{index}_{d}") for d in DOF_NAMES for m in modes]
            for c in controllers
        ]
        lines += _md_table(header, rows)
    return "\n".join(lines) + "\n"


_ORDER = {"passive": 0, "active": 1, "Table 6.4": 2}


def gains_markdown(gains: list[dict]) -> str:
    """Per controller: the picked gains per mode (and Table 6.4's where it has them)."""
    lines = ["# Picked gains (thesis rule, Ch 6.6 / 7.2.1) beside Table 6.4", ""]
    for controller in dict.fromkeys(g["controller"] for g in gains):
        lines += [f"## {controller}", ""]
        rows = [
            [g["gain"], g["mode"]] + [g[d] for d in DOF_NAMES]
            for g in sorted(
                (g for g in gains if g["controller"] == controller),
                key=lambda g: (
                    controller_spec(controller).tuned.index(g["gain"]),
                    _ORDER[g["mode"]],
                ),
            )
        ]
        lines += _md_table(["gain", "mode", *DOF_NAMES], rows) + [""]
    return "\n".join(lines)


def ch6_claims() -> list:
    """The claims this study decides (part ``"ch6"`` of :func:`claims.all_claims`)."""
    return [c for c in all_claims() if c.part == "ch6"]


def claim_verdicts(verdicts: dict) -> list[tuple]:
    """[(claim, Verdict), ...]: each Chapter 6 claim decided by its own rule on the study's
    seeds (``verdicts`` as :func:`collect` gives them, the claims' part "ch6")."""
    return [(claim, claim.decide(verdicts)) for claim in ch6_claims()]


def claim_rows(verdicts: dict) -> list[dict]:
    """Rows of claims.csv / claims.json: one per claim, its verdict (decided on the Pareto
    fronts, "holds in k of N" over the seeds), the per-seed statuses and the evidence rows."""
    rows = []
    for claim, v in claim_verdicts(verdicts):
        rows.append({
            "id": claim.id, "section": claim.section, "statement": claim.statement,
            "thesis": claim.thesis, "measured_by": claim.measure, "status": v.status,
            "measured": v.measured, "seeds": list(v.seeds),
            "evidence": [e.as_dict() for e in v.evidence],
        })  # fmt: skip
    return rows


def claims_markdown(rows: list[dict]) -> str:
    from aerialftc.studies.claims import CH6_FRONT_MEASURE

    lines = [
        "# Chapter 6 claims beside the study's numbers",
        "",
        "Each claim compares exactly what its sections compare (aerialftc.studies.claim_rules_ch6, "
        "CH6_SPECS), decided on the Pareto fronts: " + CH6_FRONT_MEASURE + ". A run with an "
        "empty front, or a picked member that crashed, loses its comparisons; a controller "
        "not run gives 'not run'. Over N seeds a claim holds when it holds in more than half "
        "of them. The Drake flights of the picked members, the comparisons beyond the thesis "
        "and the reaching laws on the same gains are evidence rows that decide nothing.",
        "",
    ]
    lines += _md_table(
        ["claim", "section", "thesis", "status", "seeds", "measured"],
        [[r["id"], r["section"], r["statement"], r["status"], ", ".join(r["seeds"]),
          r["measured"]] for r in rows],
    )  # fmt: skip
    lines += ["", "## Evidence", ""]
    for r in rows:
        lines.append(f"- **{r['id']}**: {r['status']} ({r['measured']})")
        for e in r["evidence"]:
            tag = "" if e["decides"] else " (decides nothing)"
            lines.append(f"  - {e['label']}{tag}: {e['status']}; {e['measured']}")
    return "\n".join(lines) + "\n"


def reaching_law_markdown(rows: list[dict]) -> str:
    """The same-gain reaching-law table: IFAP per DoF of sgn, tanh and sat on ISMC's gains."""
    lines = ["# The reaching laws alone: ISMC's picked gains flown with sgn, tanh and sat", "",
             "Drake flights; ISMC_h and ISMC_b take ISMC's picked k1, k2, c1, c2 and the "
             "default lambda 0.3.", ""]  # fmt: skip
    header = ["mode", "seed", "controller", "law", "status"] + [f"IFAP {d}" for d in DOF_NAMES]
    lines += _md_table(header, [[r["mode"], r["seed_index"], r["controller"], r["reaching_law"],
                                 r["status"]] + [r.get(f"IFAP_{d}") for d in DOF_NAMES]
                                for r in rows])  # fmt: skip
    return "\n".join(lines) + "\n"


def write_outputs(out: Path, tables: dict, settings) -> None:
    """CSV, Markdown and figures of the study (:mod:`aerialftc.studies.ch6`'s docstring;
    ``settings``: its :class:`~aerialftc.studies.ch6.StudySettings`)."""
    objectives = tables["objectives"]
    _write_csv(out / "comparison.csv", tables["comparison"])
    (out / "comparison.md").write_text(comparison_markdown(tables["comparison"], objectives))
    _write_csv(out / "fronts.csv", tables["fronts"])
    _write_csv(out / "gains.csv", tables["gains"])
    (out / "gains.md").write_text(gains_markdown(tables["gains"]))
    rows = claim_rows(tables["verdicts"])
    write_json(out / "claims.json", rows)
    _write_csv(out / "claims.csv", [
        {**r, "seeds": " ".join(s.replace(" ", "_") for s in r["seeds"]),
         "evidence": " | ".join(f"{e['label']}: {e['status']}; {e['measured']}"
                                for e in r["evidence"])} for r in rows])  # fmt: skip
    (out / "claims.md").write_text(claims_markdown(rows))
    if tables["reaching_laws"]:
        _write_csv(out / "reaching_laws.csv", tables["reaching_laws"])
        (out / "reaching_laws.md").write_text(reaching_law_markdown(tables["reaching_laws"]))
    detail = []
    for seed in tables["verdicts"]["seeds"]:
        for source in ("front_rows", "drake_rows"):
            for claim in ch6_claims():
                spec = CH6_SPECS[claim.id]
                for beyond in (False, True):
                    for c in ch6_comparisons(spec, seed[source], beyond):
                        detail.append({
                            "claim": claim.id, "seed": seed["seed"],
                            "source": source.split("_")[0], **c,
                            "candidate": " ".join(c["candidate"]),
                            "reference": " ".join(c["reference"]),
                        })  # fmt: skip
    _write_csv(out / "claims_detail.csv", detail)
    plot_indices(out, [r for r in tables["comparison"] if r["seed_index"] == 0], objectives)
    plot_fronts(out / "fig6_fronts.png", out, [r for r in tables["records"] if r.seed_index == 0])


def plot_indices(out: Path, comparison: list[dict], objectives) -> list[Path]:
    """fig6_INDEX.png: per DoF, the Drake-flight index of each controller, passive and active."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    controllers = list(dict.fromkeys(r["controller"] for r in comparison))
    modes = list(dict.fromkeys(r["mode"] for r in comparison))
    by = {(r["controller"], r["mode"]): r for r in comparison}
    paths = []
    x = np.arange(len(controllers))
    width = 0.8 / max(1, len(modes))
    for index in objectives:
        fig, axes = plt.subplots(2, 3, figsize=(15, 7), squeeze=False)
        for k, dof in enumerate(DOF_NAMES):
            ax = axes[k // 3, k % 3]
            for j, mode in enumerate(modes):
                vals = [by.get((c, mode), {}).get(f"{index}_{dof}") for c in controllers]
                vals = [np.nan if v is None else v for v in vals]
                ax.bar(x + (j - (len(modes) - 1) / 2) * width, vals, width, label=mode)
            ax.set_title(f"{index}, {dof}")
            ax.set_xticks(x, controllers, rotation=60, fontsize=7)
            if k == 0:
                ax.legend(fontsize=7)
        fig.suptitle(f"{index} of the picked gains, Drake flights")
        fig.tight_layout()
        path = out / f"fig6_{index}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        paths.append(path)
    return paths


def plot_fronts(path: Path, out: Path, records, dof: str = "Z") -> Path:
    """IAE_f against IFAP and against IACI of ``dof`` over every run's front (Figs 6.8–6.21)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from aerialftc.tuning.pareto import read_front

    modes = list(dict.fromkeys(r.mode for r in records))
    fig, axes = plt.subplots(len(modes), 2, figsize=(11, 4.5 * len(modes)), squeeze=False)
    for i, mode in enumerate(modes):
        for rec in (r for r in records if r.mode == mode):
            _, _, labels, F = read_front(out / "tuning" / rec.key / "front.csv")
            if not len(F) or f"IAE_f_{dof}" not in labels:
                continue
            col = {lab: j for j, lab in enumerate(labels)}
            for ax, other in zip(axes[i], ("IFAP", "IACI"), strict=True):
                if f"{other}_{dof}" in col:
                    ax.scatter(
                        F[:, col[f"IAE_f_{dof}"]], F[:, col[f"{other}_{dof}"]], s=8,
                        label=rec.controller,
                    )  # fmt: skip
        for ax, other in zip(axes[i], ("IFAP", "IACI"), strict=True):
            ax.set_xlabel(f"IAE_f {dof}")
            ax.set_ylabel(f"{other} {dof}")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_title(f"Pareto fronts, {mode}")
        axes[i, 0].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


__all__ = [
    "ENGINE_ATOL",
    "REACHING_LAWS",
    "TABLE_6_4",
    "ch6_claims",
    "claim_rows",
    "claim_verdicts",
    "claims_markdown",
    "collect",
    "comparison_markdown",
    "gains_markdown",
    "plot_fronts",
    "plot_indices",
    "reaching_law_jobs",
    "reaching_law_markdown",
    "reaching_law_rows",
    "write_outputs",
]
