"""The rules of the Chapter 6 claims (Ch 6.3-6.5, ``aerialftc study ch6``): the ten SMCs tuned
passive and active, each claim comparing exactly the controllers, DoFs, modes and indices its
section names (:data:`CH6_SPECS`, with the sentence each implements), decided on the Pareto
fronts and over seeds.

The four outcomes, :func:`compare`, :func:`tally`, :func:`combine_seeds` and the evidence rows
are :mod:`aerialftc.studies.claim_rules`'s; :mod:`aerialftc.studies.claims` re-exports both.
"""

from __future__ import annotations

from dataclasses import dataclass

from aerialftc.studies.claim_rules import (
    NOT_RUN,
    Evidence,
    Verdict,
    _count,
    combine_seeds,
    compare,
    failed,
    tally,
)

# -- Chapter 6.3-6.5: the ten SMCs tuned passive and active (aerialftc study ch6) ----------------
CH6_MODES = ("passive", "active")  # no FDD (6.3), perfect FDD (6.4)
CH6_DOFS = ("X", "Y", "Z", "roll", "pitch", "yaw")
_INTEGRAL = ("ISMC", "ISMC_h", "ISMC_b", "AISMC_p", "AISMC_ph", "AISMC_r", "AISMC_rh")
_SMCS = ("CSMC",) + _INTEGRAL + ("CSTSMC", "ACSTSMC_t")
_ZRPY = ("Z", "roll", "pitch", "yaw")
_XZRPY = ("X", "Z", "roll", "pitch", "yaw")


@dataclass(frozen=True)
class Ch6Group:
    """One statement of the thesis: ``candidate`` below ``reference`` (controller, mode) in
    ``index`` for each of ``dofs``; ``quote`` the sentence it implements."""

    candidate: tuple[str, str]
    reference: tuple[str, str]
    dofs: tuple[str, ...]
    quote: str = ""


@dataclass(frozen=True)
class Ch6Comparison:
    """How a Chapter 6 claim is measured: ``index`` (lower is better) per DoF on the
    ``groups`` its sections compare, exactly; ``beyond`` are wider comparisons, reported as
    rows "beyond the thesis" that decide nothing."""

    index: str
    groups: tuple[Ch6Group, ...]
    beyond: tuple[Ch6Group, ...] = ()
    same_gains: bool = False  # the reaching laws alone on ISMC's gains: an evidence row

    def comparisons(self, beyond: bool = False) -> list[tuple[tuple, tuple, str]]:
        """[((candidate, mode), (reference, mode), dof), ...] of the thesis's groups (or of
        the rows beyond the thesis)."""
        groups = self.beyond if beyond else self.groups
        return [(g.candidate, g.reference, d) for g in groups for d in g.dofs]


def ch6_comparisons(spec: Ch6Comparison, rows, beyond: bool = False) -> list[dict]:
    """Every comparison of ``spec`` on ``rows`` (dicts with ``controller``, ``mode``,
    ``status`` and ``f"{index}_{dof}"`` values): candidate, reference, dof, both values, and
    ``holds`` (:func:`compare`: a run or flight that failed, e.g. "no front" or "crashed",
    loses; a controller not run, or a value missing, gives None)."""
    table = {(r["controller"], r["mode"]): r for r in rows}
    out = []
    for cand, ref, dof in spec.comparisons(beyond):
        label = f"{spec.index}_{dof}"
        ra, rb = table.get(cand), table.get(ref)
        a = None if ra is None else ra.get(label)
        b = None if rb is None else rb.get(label)
        holds = compare(a, b, a_failed=failed(ra), b_failed=failed(rb))
        out.append({"candidate": cand, "reference": ref, "dof": dof, "index": label,
                    "candidate_value": a, "reference_value": b, "holds": holds,
                    "beyond": beyond})  # fmt: skip
    return out


def _ch6_verdict(spec: Ch6Comparison, rows, beyond: bool = False) -> Verdict:
    comps = ch6_comparisons(spec, rows, beyond)
    groups: dict[str, list] = {}
    for c in comps:
        (ca, ma), (cb, mb) = c["candidate"], c["reference"]
        key = f"{ca} {ma}<{mb}" if ca == cb else f"{ca}<{cb} {ma}"
        groups.setdefault(key, []).append(c["holds"])
    flags = [c["holds"] for c in comps]
    status = tally(flags)
    if status == NOT_RUN:
        return Verdict(f"{spec.index}: no comparison measured", NOT_RUN)
    detail = "; ".join(f"{k} {_count(v)}" for k, v in groups.items())
    return Verdict(f"{spec.index} lower in {_count(flags)} ({detail})", status)


def decide_ch6_seed(spec: Ch6Comparison, seed: dict) -> Verdict:
    """One seed of ``study ch6``: decided on the Pareto fronts (``seed["front_rows"]``: each
    front's attainable minimum of the index per DoF, :data:`CH6_FRONT_MEASURE`); the Drake
    flights of the picked members (``seed["drake_rows"]``, a crashed pick counts as lost) and
    the comparisons beyond the thesis are evidence rows that decide nothing."""
    front = _ch6_verdict(spec, seed.get("front_rows") or [])
    evidence = [Evidence("Pareto fronts (front minimum)", front.status, front.measured, True)]
    if seed.get("drake_rows") is not None:
        d = _ch6_verdict(spec, seed["drake_rows"])
        evidence.append(Evidence("picked members flown in Drake", d.status, d.measured))
    if spec.beyond:
        w = _ch6_verdict(spec, seed.get("front_rows") or [], beyond=True)
        evidence.append(Evidence("beyond the thesis (fronts)", w.status, w.measured))
    return Verdict(front.measured, front.status, evidence=tuple(evidence))


CH6_FRONT_MEASURE = (
    "each front's attainable minimum of the index in that DoF: the thesis reads 'results in "
    "lower IAE_f indices' off the fronts' sub-figures, where a front is lower when it reaches "
    "lower values; the minimum is one number per front, the front's extent along that "
    "index's axis, and it does not grow with the front's size (a front of 3,000 members and "
    "one of 30 compare on where they reach, not on how many they hold)"
)


def _ch6_seeds(res: dict) -> list[dict]:
    """The seeds of the part's results: ``res["seeds"]`` (each with ``front_rows`` and
    ``drake_rows``), or one seed from the single-seed layout (``rows`` the Drake flights,
    ``front_rows`` the fronts)."""
    if "seeds" in res:
        return list(res["seeds"])
    return [{"front_rows": res.get("front_rows", res.get("rows")), "drake_rows": res.get("rows")}]


def decide_ch6(spec: Ch6Comparison, res: dict) -> Verdict:
    """Every seed by :func:`decide_ch6_seed`, combined as "holds in k of N"
    (:func:`combine_seeds`); evidence: each seed's verdict, then the Drake flights' and the
    beyond-the-thesis rows over the seeds (deciding nothing)."""
    per_seed = [decide_ch6_seed(spec, s) for s in _ch6_seeds(res)]
    v = combine_seeds(per_seed)
    extra = []
    for label in ("picked members flown in Drake", "beyond the thesis (fronts)"):
        rows = [e for p in per_seed for e in p.evidence if e.label == label]
        if rows:
            c = combine_seeds([Verdict(e.measured, e.status) for e in rows])
            extra.append(Evidence(f"{label}, over the seeds", c.status,
                                  c.measured + ": " + " | ".join(e.measured for e in rows)))
    if spec.same_gains and res.get("reaching_laws"):
        extra.append(reaching_law_evidence(res["reaching_laws"]))
    measured = v.measured if len(per_seed) > 1 else per_seed[0].measured
    return Verdict(measured, v.status, seeds=v.seeds, evidence=v.evidence + tuple(extra))


def reaching_law_evidence(rows: list[dict]) -> Evidence:
    """The reaching law alone (deciding nothing): IFAP per DoF of tanh (ISMC_h) and sat
    (ISMC_b) below sgn (ISMC), all three on ISMC's picked gains (the same surface and gains),
    per mode and seed; rows as ``study ch6``'s reaching_laws.csv (:func:`compare`)."""
    table = {(r["mode"], r["seed_index"], r["controller"]): r for r in rows}
    flags, parts = [], []
    for (mode, k, law), r in table.items():
        ref = table.get((mode, k, "ISMC"))
        if law == "ISMC" or ref is None:
            continue
        won = [compare(r.get(f"IFAP_{d}"), ref.get(f"IFAP_{d}"), a_failed=failed(r),
                       b_failed=failed(ref)) for d in CH6_DOFS]  # fmt: skip
        flags += won
        parts.append(f"{law} {mode} seed {k} {_count(won)}")
    return Evidence("reaching law alone (ISMC's picked gains with sgn, tanh, sat; Drake)",
                    tally(flags), "IFAP below sgn's in " + (", ".join(parts) or "no flight"))


def _g(cand, ref, dofs, quote=""):
    return Ch6Group(cand, ref, tuple(dofs), quote)


def _p(c):
    return (c, "passive")


def _a(c):
    return (c, "active")


CH6_SPECS = {
    # 6.3.1 passive: "the ISMC results in lower IAE_f indices for all of the DoFs"; 6.4.1
    # active: "From the Z DoF results, it can be seen that the ISMC^AFTC is capable of
    # producing lower errors than the CSMC^AFTC ... There are no other significant differences"
    "ch6-integral-iae-f": Ch6Comparison(
        "IAE_f",
        groups=(
            _g(_p("ISMC"), _p("CSMC"), CH6_DOFS, "6.3.1: the ISMC results in lower IAE_f "
               "indices for all of the DoFs"),
            _g(_a("ISMC"), _a("CSMC"), ("Z",), "6.4.1: From the Z DoF results ... the "
               "ISMC^AFTC is capable of producing lower errors than the CSMC^AFTC"),
        ),
        beyond=(_g(_a("ISMC"), _a("CSMC"), ("X", "Y", "roll", "pitch", "yaw")),)
        + tuple(_g((c, m), ("CSMC", m), CH6_DOFS) for c in _INTEGRAL[1:] for m in CH6_MODES),
    ),
    "ch6-continuous-ifap": Ch6Comparison(
        "IFAP",
        groups=(
            _g(_p("ISMC_h"), _p("ISMC"), CH6_DOFS, "6.3.1: Both the ISMC_h and ISMC_b are able "
               "to reduce the chattering experienced by the ISMC, as evidenced by the "
               "sub-figures showing the IFAP indices"),
            _g(_p("ISMC_b"), _p("ISMC"), CH6_DOFS),
            _g(_p("AISMC_rh"), _p("AISMC_r"), _XZRPY, "6.3.2: The AISMC_rh is able to reduce "
               "the chattering experienced by the AISMC_r. This is especially evident from "
               "sub-figures showing the IFAP indices for the X, Z, roll, pitch and yaw DoFs"),
            _g(_p("AISMC_ph"), _p("AISMC_p"), _XZRPY, "6.3.2: The AISMC_ph reduces the "
               "chattering experienced by the AISMC_p as can be seen from sub-figures of the "
               "IFAP indices for the X, Z, roll, pitch and yaw DoFs"),
            _g(_a("ISMC_h"), _a("ISMC"), CH6_DOFS, "6.4.1: Both the ISMC_h^AFTC and ISMC_b^AFTC "
               "are able to reduce the chattering experienced by the discontinuous ISMC^AFTC "
               "as can be seen from the sub-figures for the IFAP indices"),
            _g(_a("ISMC_b"), _a("ISMC"), CH6_DOFS),
            _g(_a("AISMC_rh"), _a("AISMC_r"), CH6_DOFS, "6.4.2: The AISMC_rh^AFTC is also able "
               "to reduce the high chattering that can be experienced by the AISMC_r^AFTC as "
               "can be seen by the sub-figures for the IFAP indices"),
            _g(_a("AISMC_ph"), _a("AISMC_p"), CH6_DOFS, "6.4.2: The AISMC_ph^AFTC also "
               "significantly reduces the high chattering that can be experienced by the "
               "AISMC_p^AFTC as can be seen from the sub-figures for the IFAP indices"),
        ),
        beyond=(_g(_p("AISMC_rh"), _p("AISMC_r"), ("Y",)),
                _g(_p("AISMC_ph"), _p("AISMC_p"), ("Y",))),
        same_gains=True,
    ),  # fmt: skip
    "ch6-adaptive-iaci": Ch6Comparison(
        "IACI",
        groups=tuple(
            _g((c, m), (ref, m), _ZRPY, q if c == "AISMC_p" else "")
            for m, q in (("passive", "6.3.2: For the Z, roll, pitch, and yaw DoFs, the "
                          "adaptive controllers significantly reduce the control inputs "
                          "experienced by the ISMC; the AISMC_rh (AISMC_ph) reduces the "
                          "control inputs experienced by the ISMC_h ... IACI indices for the "
                          "Z, roll, pitch and yaw DoFs"),
                         ("active", "6.4.2: Both the AISMC_r^AFTC and AISMC_p^AFTC produce "
                          "lower control inputs than the ISMC^AFTC ... IACI indices for the Z, "
                          "roll, pitch and yaw DoFs; the AISMC_rh^AFTC (AISMC_ph^AFTC) "
                          "significantly reduces the control input compared to the "
                          "ISMC_h^AFTC"))
            for c, ref in (("AISMC_p", "ISMC"), ("AISMC_r", "ISMC"), ("AISMC_rh", "ISMC_h"),
                           ("AISMC_ph", "ISMC_h"))
        ),
        beyond=tuple(_g((c, m), (ref, m), ("X", "Y")) for m in CH6_MODES
                     for c, ref in (("AISMC_p", "ISMC"), ("AISMC_r", "ISMC"),
                                    ("AISMC_rh", "ISMC_h"), ("AISMC_ph", "ISMC_h"))),
    ),  # fmt: skip
    "ch6-active-iae-f": Ch6Comparison(
        "IAE_f",
        groups=(
            _g(_a("AISMC_rh"), _p("AISMC_rh"), CH6_DOFS, "6.5: As can be seen from the "
               "sub-figures for the IAE_f indices, the AISMC_rh^AFTC is better able to reduce "
               "the error during the faulty portion of the trajectory than the AISMC_rh"),
            _g(_a("AISMC_ph"), _p("AISMC_ph"), CH6_DOFS, "6.5: ... the AISMC_ph^AFTC is better "
               "able to reduce the error during the faulty portion of the trajectory than the "
               "AISMC_ph"),
        ),
        beyond=tuple(_g(_a(c), _p(c), CH6_DOFS) for c in _SMCS
                     if c not in ("AISMC_rh", "AISMC_ph")),
    ),  # fmt: skip
}


def ch6_decider(claim_id: str):
    spec = CH6_SPECS[claim_id]
    return lambda res: decide_ch6(spec, res)


__all__ = [
    "ch6_comparisons",
    "ch6_decider",
    "CH6_DOFS",
    "CH6_FRONT_MEASURE",
    "CH6_MODES",
    "CH6_SPECS",
    "Ch6Comparison",
    "Ch6Group",
    "decide_ch6",
    "decide_ch6_seed",
    "reaching_law_evidence",
]
