"""The thesis's claims, written once as data, and how each is decided from measured numbers.

A :class:`Claim` names the thesis section, the thesis's own statement (and number where it gives
one), what this tool measures to test it, the report part whose results decide it, and the test
that checks the deciding rule (``tests/studies/test_claims.py``). ``aerialftc report`` reads
:func:`all_claims`, the README's claims table is generated from it (``python -m
aerialftc.studies.claims``; a test keeps the README in step), and the tests decide each claim on
hand-made results that must hold and must not.

Every rule is fixed here, before any result is seen: a claim that does not hold on the measured
numbers is reported as not holding, with the numbers. Verdicts are :data:`HOLDS`,
:data:`PARTLY`, :data:`FAILS` ("does not hold") and :data:`NOT_RUN` (its part has no results,
e.g. ``report --only`` left it out).

Results of a part are a JSON-able dict (see each part in :mod:`aerialftc.studies.report`); a
decision function takes the results of every part, keyed by part name, and returns a
:class:`Verdict`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

HOLDS, PARTLY, FAILS, NOT_RUN = "holds", "partly", "does not hold", "not run"
VERDICTS = (HOLDS, PARTLY, FAILS, NOT_RUN)


@dataclass(frozen=True)
class Verdict:
    """What was measured (one line, with the numbers) and whether the claim holds."""

    measured: str
    status: str

    def __post_init__(self):
        if self.status not in VERDICTS:
            raise ValueError(f"verdict must be one of {VERDICTS}, got {self.status!r}")


@dataclass(frozen=True)
class Claim:
    """One claim of the thesis and the rule that decides it."""

    id: str  # stable, e.g. "ch4-ifap-order"
    section: str  # thesis section, e.g. "4.5.4"
    statement: str  # what the thesis says
    thesis: str  # the thesis's number or wording
    measure: str  # how this tool measures it
    part: str  # report part whose results decide it
    test: str  # the test that checks the rule
    decide: Callable[[dict], Verdict]

    def verdict(self, results: dict) -> Verdict:
        """Decide the claim on ``results`` (part name → results dict); NOT_RUN if absent."""
        if self.part not in results or results[self.part] is None:
            return Verdict("part not run", NOT_RUN)
        return self.decide(results[self.part])


def _share(flags) -> str:
    """HOLDS if every flag is true, PARTLY if at least half are, else FAILS."""
    flags = list(flags)
    n = sum(bool(f) for f in flags)
    if flags and n == len(flags):
        return HOLDS
    return PARTLY if flags and 2 * n >= len(flags) else FAILS


def _rows(results: dict, key: str = "rows") -> dict:
    return {r["controller"]: r for r in results[key]}


# -- Chapter 2.6: system identification ----------------------------------------------------------
REL_TOLERANCE = 0.05  # "partly": every estimate within 5 % of the truth, some outside their CI


def decide_sysid(res: dict) -> Verdict:
    """HOLDS when every true parameter lies in its 95 % interval, PARTLY when all are within
    :data:`REL_TOLERANCE`, else FAILS."""
    inside, close, worst = [], [], ("", 0.0)
    for vehicle, params in res["parameters"].items():
        for name, p in params.items():
            rel = abs(p["estimate"] - p["true"]) / abs(p["true"])
            inside.append(p["ci"][0] <= p["true"] <= p["ci"][1])
            close.append(rel <= REL_TOLERANCE)
            if rel >= worst[1]:
                worst = (f"{vehicle} {name}", rel)
    status = HOLDS if all(inside) else PARTLY if all(close) else FAILS
    return Verdict(
        f"{sum(inside)}/{len(inside)} true values inside their 95 % interval; largest error "
        f"{100 * worst[1]:.2f} % ({worst[0]})",
        status,
    )


# -- Chapter 3.4.5: the k1 = 0 pitch step --------------------------------------------------------
NO_CHATTER_RATIO = 0.1  # "no chattering": IFAP at most a tenth of the chattering controller's


def decide_k1_error(res: dict) -> Verdict:
    r = _rows(res)
    e0, e1 = r["CSMC_0"]["IAE"], r["CSMC_1"]["IAE"]
    return Verdict(f"pitch IAE CSMC_0 {e0:.4g} vs CSMC_1 {e1:.4g}", HOLDS if e0 > e1 else FAILS)


def decide_k1_chatter(res: dict) -> Verdict:
    r = _rows(res)
    c0, c1 = r["CSMC_0"]["IFAP"], r["CSMC_1"]["IFAP"]
    ratio = c0 / c1 if c1 > 0 else float("inf")
    status = HOLDS if ratio <= NO_CHATTER_RATIO else PARTLY if ratio < 1 else FAILS
    return Verdict(f"IFAP CSMC_0 {c0:.4g} vs CSMC_1 {c1:.4g} (ratio {ratio:.3g})", status)


def decide_noise_peaks(res: dict) -> Verdict:
    peak = {f["controller"]: f["max_abs_u"] for f in res["flights"]}
    a, b = peak["CSMC_1"], peak["CSMC_1 (no noise)"]
    return Verdict(f"max |U3| with noise {a:.4g} vs without {b:.4g} N·m", HOLDS if a > b else FAILS)


# -- Chapter 4.5: the chattering indices ---------------------------------------------------------
THESIS_IFAP_ORDER = ("CSMC_1", "CSMC_3", "CSMC_2", "CSMC_4", "CSMC_0")  # 4.5.4, Hann 45 / 90 %
HALF_BAND = (0.375, 0.625)  # "approximately half": 0.5 ± 25 %


def decide_ifap_order(res: dict) -> Verdict:
    """HOLDS for the thesis's whole order, PARTLY for its highest and lowest only."""
    order = tuple(res["ranking_high_to_low"]["IFAP"])
    if order == THESIS_IFAP_ORDER:
        status = HOLDS
    elif order[0] == THESIS_IFAP_ORDER[0] and order[-1] == THESIS_IFAP_ORDER[-1]:
        status = PARTLY
    else:
        status = FAILS
    return Verdict("IFAP high to low: " + " > ".join(order), status)


def decide_ifap_halves(res: dict) -> Verdict:
    r = _rows(res)
    ratios = (r["CSMC_2"]["IFAP"] / r["CSMC_1"]["IFAP"], r["CSMC_4"]["IFAP"] / r["CSMC_3"]["IFAP"])
    flags = [HALF_BAND[0] <= q <= HALF_BAND[1] for q in ratios]
    status = HOLDS if all(flags) else PARTLY if any(flags) else FAILS
    return Verdict(
        f"IFAP ratios CSMC_2/CSMC_1 {ratios[0]:.3f}, CSMC_4/CSMC_3 {ratios[1]:.3f}", status
    )


def decide_lowest_error(res: dict) -> Verdict:
    spans = {}
    for row in res["error_rows"]:
        spans.setdefault(row["span"], []).append(row)
    best = {s: min(rows, key=lambda r: r["IAE"])["controller"] for s, rows in spans.items()}
    flags = [b == "CSMC_1" for b in best.values()]
    return Verdict(
        "lowest pitch IAE: " + ", ".join(f"{s} {b}" for s, b in best.items()), _share(flags)
    )


def decide_control_effort(res: dict) -> Verdict:
    order = tuple(res["ranking_high_to_low"]["IACI"])
    status = (
        HOLDS if order[:2] == ("CSMC_3", "CSMC_4") else PARTLY if order[0] == "CSMC_3" else FAILS
    )
    return Verdict("IACI high to low: " + " > ".join(order), status)


def kendall_tau(order, reference) -> float:
    """Kendall's rank correlation of two orderings of the same labels (1: identical)."""
    pos = {c: i for i, c in enumerate(order)}
    ref = [pos[c] for c in reference]
    n, s = len(ref), 0
    for i in range(n):
        for j in range(i + 1, n):
            s += 1 if ref[i] < ref[j] else -1
    return 2.0 * s / (n * (n - 1))


def decide_window_choice(res: dict) -> Verdict:
    """HOLDS when Hann / 45 / 90 % orders IFAP closest to the thesis's expected order (ties
    allowed), PARTLY when it is within the best three settings, else FAILS."""
    settings = {}
    for row in res["window_rows"]:
        settings.setdefault((row["window"], row["size"], row["overlap"]), []).append(row)
    tau = {}
    for key, rows in settings.items():
        order = [r["controller"] for r in sorted(rows, key=lambda r: -r["IFAP"])]
        tau[key] = kendall_tau(order, THESIS_IFAP_ORDER)
    chosen = tau[("hann", 45, 0.9)]
    better = sum(t > chosen for t in tau.values())
    best = max(tau, key=tau.get)
    status = HOLDS if better == 0 else PARTLY if better < 3 else FAILS
    return Verdict(
        f"Kendall tau of IFAP order vs the thesis's: Hann/45/90 % {chosen:.2f}; best "
        f"{best[0]}/{best[1]}/{100 * best[2]:.0f} % {tau[best]:.2f}; {better} settings better",
        status,
    )


# -- Chapter 5: MOPSO against NSGA-II (Table 5.4) ------------------------------------------------
def _pairs(res: dict):
    """(MOPSO run, NSGA-II run) of the same layout index and seed."""
    runs = {(r["layout"], r["seed"]): r for r in res["runs"]}
    for (layout, seed), r in runs.items():
        if layout.startswith("MOPSO_"):
            other = runs.get(("MOGA_" + layout.split("_")[1], seed))
            if other is not None:
                yield r, other


def _pair_verdict(res: dict, key: str, smaller: bool, what: str) -> Verdict:
    pairs = list(_pairs(res))
    flags = [(a[key] < b[key]) if smaller else (a[key] > b[key]) for a, b in pairs]
    detail = "; ".join(
        f"{a['layout']}/{b['layout']} s{a['seed']}: {a[key]:.4g} vs {b[key]:.4g}" for a, b in pairs
    )
    return Verdict(f"{what} {sum(flags)}/{len(flags)} pairs ({detail})", _share(flags))


def decide_front_size(res: dict) -> Verdict:
    return _pair_verdict(res, "front_size", False, "MOPSO front larger in")


def decide_wall_time(res: dict) -> Verdict:
    return _pair_verdict(res, "wall_time_s", True, "MOPSO faster in")


def decide_hypervolume(res: dict) -> Verdict:
    return _pair_verdict(res, "hypervolume", False, "MOPSO hypervolume higher in")


def decide_front_growth(res: dict) -> Verdict:
    """Mean MOPSO front size must fall from MOPSO_1 to MOPSO_4 (6,000 → 2,000 evaluations)."""
    sizes = {}
    for r in res["runs"]:
        if r["layout"].startswith("MOPSO_"):
            sizes.setdefault(r["layout"], []).append(r["front_size"])
    layouts = sorted(sizes)
    means = [float(np.mean(sizes[k])) for k in layouts]
    if len(means) < 2:
        return Verdict("fewer than two MOPSO layouts flown", NOT_RUN)
    falls = [means[i] > means[i + 1] for i in range(len(means) - 1)]
    return Verdict(
        "mean front size " + ", ".join(f"{k} {m:.0f}" for k, m in zip(layouts, means, strict=True)),
        _share(falls),
    )


def decide_front_chatter(res: dict) -> Verdict:
    """Lowest IFAP on the front, averaged over seeds, for X, Y, Z: MOPSO below NSGA-II."""
    best = {"MOPSO": {}, "MOGA": {}}
    for r in res["runs"]:
        family = r["layout"].split("_")[0]
        if family in best:
            for dof, v in r["front_min_ifap"].items():
                best[family].setdefault(dof, []).append(v)
    flags, parts = [], []
    for dof in ("X", "Y", "Z"):
        if dof in best["MOPSO"] and dof in best["MOGA"]:
            a, b = float(np.mean(best["MOPSO"][dof])), float(np.mean(best["MOGA"][dof]))
            flags.append(a < b)
            parts.append(f"{dof} {a:.3g} vs {b:.3g}")
    if not flags:
        return Verdict("no IFAP objectives on the fronts", NOT_RUN)
    return Verdict("lowest front IFAP, MOPSO vs NSGA-II: " + ", ".join(parts), _share(flags))


# -- Chapter 6.3-6.5: the ten SMCs tuned passive and active (aerialftc study ch6) ----------------
CH6_MODES = ("passive", "active")  # no FDD (6.3), perfect FDD (6.4)
CH6_DOFS = ("X", "Y", "Z", "roll", "pitch", "yaw")
_INTEGRAL = ("ISMC", "ISMC_h", "ISMC_b", "AISMC_p", "AISMC_ph", "AISMC_r", "AISMC_rh")
_SMCS = ("CSMC",) + _INTEGRAL + ("CSTSMC", "ACSTSMC_t")


@dataclass(frozen=True)
class Ch6Comparison:
    """How a Chapter 6 claim is measured: ``index`` per DoF of ``dofs``, candidate against
    reference, lower is better. ``pairs`` are (candidate, reference) controllers compared within
    each mode; ``across_modes`` compares each of ``controllers`` active against passive."""

    index: str
    pairs: tuple[tuple[str, str], ...] = ()
    dofs: tuple[str, ...] = CH6_DOFS
    across_modes: bool = False
    controllers: tuple[str, ...] = ()

    def comparisons(self) -> list[tuple[tuple[str, str], tuple[str, str], str]]:
        """[((candidate, mode), (reference, mode), dof), ...]."""
        if self.across_modes:
            return [((c, "active"), (c, "passive"), d) for c in self.controllers for d in self.dofs]
        return [((a, m), (b, m), d) for m in CH6_MODES for a, b in self.pairs for d in self.dofs]


def _finite(v) -> bool:
    return v is not None and bool(np.isfinite(float(v)))


def ch6_comparisons(spec: Ch6Comparison, rows) -> list[dict]:
    """Every comparison of ``spec`` on ``rows`` (dicts with ``controller``, ``mode`` and
    ``f"{index}_{dof}"`` values): candidate, reference, dof, both values, and ``holds`` (None
    where a value is missing or not finite: a controller not flown, an empty front)."""
    table = {(r["controller"], r["mode"]): r for r in rows}
    out = []
    for cand, ref, dof in spec.comparisons():
        label = f"{spec.index}_{dof}"
        a, b = table.get(cand, {}).get(label), table.get(ref, {}).get(label)
        holds = float(a) < float(b) if _finite(a) and _finite(b) else None
        out.append({"candidate": cand, "reference": ref, "dof": dof, "index": label,
                    "candidate_value": a, "reference_value": b, "holds": holds})  # fmt: skip
    return out


def decide_ch6(spec: Ch6Comparison, res: dict) -> Verdict:
    """:func:`_share` of the measured comparisons of ``res["rows"]`` (NOT_RUN if none), with
    the count per pair (or per controller across modes)."""
    comps = [c for c in ch6_comparisons(spec, res["rows"]) if c["holds"] is not None]
    if not comps:
        return Verdict("no comparison measured", NOT_RUN)
    groups: dict[str, list[bool]] = {}
    for c in comps:
        key = (
            c["candidate"][0]
            if spec.across_modes
            else (f"{c['candidate'][0]}<{c['reference'][0]} {c['candidate'][1]}")
        )
        groups.setdefault(key, []).append(c["holds"])
    flags = [c["holds"] for c in comps]
    detail = "; ".join(f"{k} {sum(v)}/{len(v)}" for k, v in groups.items())
    return Verdict(f"{spec.index} lower in {sum(flags)}/{len(flags)} ({detail})", _share(flags))


CH6_SPECS = {
    "ch6-integral-iae-f": Ch6Comparison("IAE_f", pairs=tuple((c, "CSMC") for c in _INTEGRAL)),
    "ch6-continuous-ifap": Ch6Comparison(
        "IFAP",
        pairs=(
            ("ISMC_h", "ISMC"),
            ("ISMC_b", "ISMC"),
            ("AISMC_ph", "AISMC_p"),
            ("AISMC_rh", "AISMC_r"),
        ),
    ),  # fmt: skip
    "ch6-adaptive-iaci": Ch6Comparison(
        "IACI",
        pairs=(
            ("AISMC_p", "ISMC"),
            ("AISMC_r", "ISMC"),
            ("AISMC_ph", "ISMC_h"),
            ("AISMC_rh", "ISMC_h"),
        ),
        dofs=("Z", "roll", "pitch", "yaw"),
    ),  # fmt: skip
    "ch6-active-iae-f": Ch6Comparison("IAE_f", across_modes=True, controllers=_SMCS),
}


def _ch6_decider(claim_id: str):
    spec = CH6_SPECS[claim_id]
    return lambda res: decide_ch6(spec, res)


# -- Chapter 7.3.4 / 8.1: the neural FDD structures -----------------------------------------------
def _best_by(rows, key):
    best = {}
    for r in rows:
        k = r[key]
        if k not in best or r["rmse"] < best[k]["rmse"]:
            best[k] = r
    return best


def decide_fdd_structure(res: dict) -> Verdict:
    best = _best_by(res["rows"], "structure")
    winner = min(best, key=lambda s: best[s]["rmse"])
    return Verdict(
        "best held-out rmse per structure: "
        + ", ".join(f"{s} {r['rmse']:.4f}" for s, r in best.items()),
        HOLDS if winner == "bank" else FAILS,
    )


def decide_fdd_training(res: dict) -> Verdict:
    """Bank structure: BR's rmse below LM's for each network type (mean when several)."""
    rows = [r for r in res["rows"] if r["structure"] == "bank"]
    flags, parts = [], []
    for net in sorted({r["network"] for r in rows}):
        by = {r["training"]: r["rmse"] for r in rows if r["network"] == net}
        if "br" in by and "lm" in by:
            flags.append(by["br"] < by["lm"])
            parts.append(f"{net} BR {by['br']:.4f} vs LM {by['lm']:.4f}")
    if not flags:
        return Verdict("bank structure not trained with both algorithms", NOT_RUN)
    return Verdict("; ".join(parts), _share(flags))


# -- Chapter 7: the Crazyflie and the Crazyflie AM in the firmware structure ----------------------
# ``res["rows"]`` are the flight rows of ``study ch7`` (aerialftc.studies.ch7.fly_one): experiment,
# controller, status, max_e_f_<DoF> (largest |e| after the fault), IAE_f_<DoF>, IFAP_<DoF>.
def _ch7_table(res: dict) -> dict:
    return {(r["experiment"], r["controller"]): r for r in res["rows"]}


def ch7_position_error(row: dict) -> float:
    """The largest position error after the fault, max over X, Y, Z of max |e| (inf when a
    flight did not complete or has no sample after the fault)."""
    if row.get("status") != "completed":
        return float("inf")
    vals = [row.get(f"max_e_f_{d}") for d in ("X", "Y", "Z")]
    return max(float(v) if _finite(v) else float("inf") for v in vals)


def decide_ch7_better(better: str, worse: str, res: dict) -> Verdict:
    """Per controller flown in both experiments: the position error after the fault of
    ``better`` below that of ``worse``; :func:`_share` of the controllers."""
    table = _ch7_table(res)
    pairs = [(c, table[(better, c)], table[(worse, c)]) for (e, c) in table
             if e == better and (worse, c) in table]  # fmt: skip
    if not pairs:
        return Verdict(f"experiments {better} and {worse} not both flown", NOT_RUN)
    flags, parts = [], []
    for c, a, b in pairs:
        ea, eb = ch7_position_error(a), ch7_position_error(b)
        flags.append(ea < eb)
        parts.append(f"{c} {ea:.3g} vs {eb:.3g} m")
    return Verdict(f"max position error after the fault, {better} vs {worse}: "
                   + "; ".join(parts), _share(flags))  # fmt: skip


def decide_ch7_beat_mellinger(experiment: str, res: dict) -> Verdict:
    """IAE_f summed over X, Y, Z: each AISMC (AISMC_r, AISMC_p) flown in ``experiment`` below
    the Mellinger's; a flight that did not complete counts as not better."""
    table = _ch7_table(res)
    mel = table.get((experiment, "Mellinger"))
    smcs = [c for c in ("AISMC_r", "AISMC_p") if (experiment, c) in table]
    if mel is None or not smcs:
        return Verdict(f"Mellinger and an AISMC not both flown in {experiment}", NOT_RUN)

    def iae(r):
        if r.get("status") != "completed":
            return float("inf")
        return sum(float(r[f"IAE_f_{d}"]) if _finite(r.get(f"IAE_f_{d}")) else float("inf")
                   for d in ("X", "Y", "Z"))  # fmt: skip

    ref = iae(mel)
    flags = [iae(table[(experiment, c)]) < ref for c in smcs]
    parts = [f"{c} {iae(table[(experiment, c)]):.4g}" for c in smcs]
    return Verdict(f"IAE_f X+Y+Z ({experiment}): {', '.join(parts)} vs Mellinger {ref:.4g}",
                   _share(flags))  # fmt: skip


def decide_ch7_less_chattering(res: dict) -> Verdict:
    """IFAP summed over Z and yaw (the SMC-controlled inputs) in 7.3.1: ISMC_h below ISMC."""
    table = _ch7_table(res)
    a, b = table.get(("7.3.1", "ISMC_h")), table.get(("7.3.1", "ISMC"))
    if a is None or b is None:
        return Verdict("ISMC and ISMC_h not both flown in 7.3.1", NOT_RUN)
    ia, ib = (sum(float(r[f"IFAP_{d}"] or 0.0) for d in ("Z", "yaw")) for r in (a, b))
    return Verdict(f"IFAP Z+yaw ISMC_h {ia:.4g} vs ISMC {ib:.4g}", HOLDS if ia < ib else FAILS)


def _ch7(kind: str, *args):
    rule = {"better": decide_ch7_better, "mellinger": decide_ch7_beat_mellinger}[kind]
    return lambda res: rule(*args, res)


# -- the table ------------------------------------------------------------------------------------
_T = "tests/studies/test_claims.py::"

CLAIMS: tuple[Claim, ...] = (
    Claim(
        "ch2-sysid-roundtrip",
        "2.6",
        "The rotor PWM map, rotor time constants, thrust and torque factors and the moments of "
        "inertia are identified from step-test and flight logs (Tables 2.2, 2.3).",
        "Tables 2.2-2.3 parameters",
        "Simulated Crazyflie and Crazyflie AM logs (the shipped models, sensor noise) through "
        "`sysid rotor` and `sysid flight`: the true value against each 95 % interval.",
        "ch2-sysid",
        _T + "test_sysid_rule",
        decide_sysid,
    ),
    Claim(
        "ch3-k1-error",
        "3.4.5",
        "CSMC_0 (k1 = 0) has a high pitch error: k1 matters for tracking and rejecting the "
        "disturbance.",
        "CSMC_0 error higher than CSMC_1 (Fig 3.9a)",
        "Pitch IAE over the whole step of CSMC_0 against CSMC_1 (Table 3.1 gains, Drake).",
        "ch3-pitch-step",
        _T + "test_k1_rules",
        decide_k1_error,
    ),
    Claim(
        "ch3-k1-chatter",
        "3.4.5",
        "Since CSMC_0 has k1 = 0, no chattering is observed in its control input; CSMC_1 "
        "chatters once it reaches the surface.",
        "no chattering for CSMC_0 (Fig 3.9c)",
        f"IFAP of the actual U3: CSMC_0 at most {NO_CHATTER_RATIO:g} x CSMC_1 (partly: below it).",
        "ch3-pitch-step",
        _T + "test_k1_rules",
        decide_k1_chatter,
    ),
    Claim(
        "ch3-noise-peaks",
        "3.4.5",
        "CSMC_1 has instances of higher control input than CSMC_1 without noise, due to the "
        "sensor noise.",
        "higher U3 peaks with noise (Fig 3.9c)",
        "Largest |U3| (actual) of CSMC_1 with and without sensor noise.",
        "ch3-pitch-step",
        _T + "test_k1_rules",
        decide_noise_peaks,
    ),
    Claim(
        "ch4-ifap-order",
        "4.5.4",
        "With a Hann window of 45 samples and 90 % overlap, IFAP ranks CSMC_1 highest, then "
        "CSMC_3, CSMC_2, CSMC_4 and CSMC_0.",
        " > ".join(THESIS_IFAP_ORDER),
        "IFAP of the actual U3 per controller (Table 4.1 gains, wind, noise); partly: the "
        "highest and lowest agree.",
        "ch4-chatter",
        _T + "test_chatter_rules",
        decide_ifap_order,
    ),
    Claim(
        "ch4-ifap-halves",
        "4.5.4",
        "CSMC_2 has about half the chattering of CSMC_1, and CSMC_4 about half of CSMC_3.",
        "ratios ~0.5",
        f"IFAP ratios inside {HALF_BAND[0]}-{HALF_BAND[1]} (0.5 ± 25 %).",
        "ch4-chatter",
        _T + "test_chatter_rules",
        decide_ifap_halves,
    ),
    Claim(
        "ch4-window",
        "4.5.4",
        "The Hann window of 45 samples with 90 % overlap gives the best chattering results of "
        "the windows, sizes and overlaps compared.",
        "Hann, 45, 90 % (Figs 4.8-4.10)",
        "Kendall tau of each setting's IFAP order against the thesis's expected order; holds "
        "when no setting is closer, partly when fewer than three are.",
        "ch4-chatter",
        _T + "test_chatter_rules",
        decide_window_choice,
    ),
    Claim(
        "ch4-lowest-error",
        "4.5.5",
        "CSMC_1 has the lowest error indices in the trajectory part and in the disturbance part.",
        "CSMC_1 lowest (Fig 4.14)",
        "Pitch IAE per span (before / after the wind starts).",
        "ch4-chatter",
        _T + "test_chatter_rules",
        decide_lowest_error,
    ),
    Claim(
        "ch4-control-effort",
        "4.5.6",
        "CSMC_3 has the highest control effort and CSMC_4 the second highest.",
        "CSMC_3 > CSMC_4 > others (Fig 4.15a)",
        "IACI of the actual U3; partly: CSMC_3 highest only.",
        "ch4-chatter",
        _T + "test_chatter_rules",
        decide_control_effort,
    ),
    Claim(
        "ch5-front-size",
        "5.5",
        "MOPSO gives more particles on the Pareto front than NSGA-II for the same number of "
        "evaluations.",
        "2128/1381/1126/910 vs 131/154/86/100 (Table 5.4)",
        "Front size of MOPSO_i against MOGA_i (same evaluations) per seed, quad-tuning, fast "
        "engine.",
        "ch5-tuning",
        _T + "test_tuning_rules",
        decide_front_size,
    ),
    Claim(
        "ch5-wall-time",
        "5.5",
        "MOPSO has a much lower completion time than NSGA-II for the same number of evaluations.",
        "5655.6 s vs 17908.6 s for 6,000 (Table 5.4)",
        "Wall time of each run pair on this machine (flights dominate both; the fast engine's "
        "one-off compile is done before the first run).",
        "ch5-tuning",
        _T + "test_tuning_rules",
        decide_wall_time,
    ),
    Claim(
        "ch5-front-growth",
        "5.5",
        "For MOPSO, more evaluations (larger population or more generations) give a larger front.",
        "2128 > 1381 > 1126 > 910 (Table 5.4)",
        "Mean MOPSO front size over seeds, MOPSO_1 (6,000) to MOPSO_4 (2,000).",
        "ch5-tuning",
        _T + "test_tuning_rules",
        decide_front_growth,
    ),
    Claim(
        "ch5-front-chatter",
        "5.5",
        "The MOPSO front reaches lower chattering indices than NSGA-II's for X, Y and Z.",
        "lower IFAP (Figs 5.6-5.8)",
        "Lowest IFAP on each front per DoF, mean over the paired runs.",
        "ch5-tuning",
        _T + "test_tuning_rules",
        decide_front_chatter,
    ),
    Claim(
        "ch5-better-front",
        "5.6",
        "MOPSO produces better Pareto fronts than NSGA-II when tuning many gains and objectives.",
        "MOPSO selected for Ch 6 and 7",
        "Hypervolume of each front under one normalisation for all runs (per-DoF mean), pair by "
        "pair; the thesis judged by front size and spread.",
        "ch5-tuning",
        _T + "test_tuning_rules",
        decide_hypervolume,
    ),
    Claim(
        "ch6-integral-iae-f",
        "6.3.1, 6.4.1",
        "The ISMC results in lower IAE_f indices for all of the DoFs than the CSMC: it is better "
        "at decreasing the tracking errors caused by rotor loss of effectiveness faults.",
        "ISMC lower IAE_f, all DoFs (Figs 6.8, 6.14)",
        "`study ch6`: IAE_f per DoF of each integral first-order SMC (ISMC, ISMC_h, ISMC_b, "
        "AISMC_p, AISMC_ph, AISMC_r, AISMC_rh) against CSMC, passive and active.",
        "ch6",
        "tests/studies/test_ch6.py::test_claim_rules_on_hand_made_tables",
        _ch6_decider("ch6-integral-iae-f"),
    ),
    Claim(
        "ch6-continuous-ifap",
        "6.3.1-6.3.2, 6.4.1-6.4.2",
        "The continuous reaching laws (tanh, saturation) reduce the chattering of their sgn "
        "counterparts: ISMC_h and ISMC_b that of the ISMC, AISMC_ph and AISMC_rh that of "
        "AISMC_p and AISMC_r.",
        "lower IFAP (Figs 6.9, 6.11, 6.12, 6.15, 6.17, 6.18)",
        "`study ch6`: IFAP per DoF, ISMC_h and ISMC_b vs ISMC, AISMC_ph vs AISMC_p, AISMC_rh "
        "vs AISMC_r, passive and active.",
        "ch6",
        "tests/studies/test_ch6.py::test_claim_rules_on_hand_made_tables",
        _ch6_decider("ch6-continuous-ifap"),
    ),
    Claim(
        "ch6-adaptive-iaci",
        "6.3.2, 6.4.2",
        "For the Z, roll, pitch and yaw DoFs the adaptive controllers significantly reduce the "
        "control inputs of the ISMC (and AISMC_rh, AISMC_ph those of ISMC_h).",
        "lower IACI for Z, roll, pitch, yaw (Figs 6.10-6.12, 6.16-6.18)",
        "`study ch6`: IACI of Z, roll, pitch, yaw, AISMC_p and AISMC_r vs ISMC, AISMC_ph and "
        "AISMC_rh vs ISMC_h, passive and active.",
        "ch6",
        "tests/studies/test_ch6.py::test_claim_rules_on_hand_made_tables",
        _ch6_decider("ch6-adaptive-iaci"),
    ),
    Claim(
        "ch6-active-iae-f",
        "6.5, 6.7",
        "With a perfect FDD the active FTCs reduce the error during the faulty portion of the "
        "trajectory better than the passive ones (AISMC_rh, AISMC_ph); in most instances they "
        "had better results.",
        "active lower IAE_f (Figs 6.20, 6.21)",
        "`study ch6`: IAE_f per DoF of each of the ten SMCs with the perfect FDD against the "
        "same controller without FDD.",
        "ch6",
        "tests/studies/test_ch6.py::test_claim_rules_on_hand_made_tables",
        _ch6_decider("ch6-active-iae-f"),
    ),
    Claim(
        "fdd-structure",
        "7.3.4 / 8.1",
        "The most effective FDD structure is the one with four neural networks, one per rotor.",
        "four networks best (Fig 7.22)",
        "Held-out rmse of the effectiveness estimates, best network and training per "
        "structure (LARGE_AM sample-mission flights).",
        "fdd",
        _T + "test_fdd_rules",
        decide_fdd_structure,
    ),
    Claim(
        "fdd-training",
        "7.3.4",
        "For the four-network structure, Bayesian regularisation gives better results than "
        "Levenberg-Marquardt on average.",
        "BR better on average",
        "Held-out rmse of the bank structure, BR against LM, per network type.",
        "fdd",
        _T + "test_fdd_rules",
        decide_fdd_training,
    ),
)


# -- issue 18: the fault envelope -----------------------------------------------------------------
ENVELOPE_GAP_PP = 2.0  # the goal: the active controller survives to within 2 pp of the limit


def _envelope_boundaries(res: dict, fdd: str, posture: str) -> list[dict]:
    return [b for b in res["hover"]["boundaries"]
            if b["fdd"] == fdd and b["posture"] == posture and b["kind"] == "single"]  # fmt: skip


def decide_envelope_gap(res: dict) -> Verdict:
    """HOLDS when, with the perfect FDD and the arm as the scenario holds it, every single-rotor
    hover fault survives to within :data:`ENVELOPE_GAP_PP` of its yaw-held limit (a boundary
    beyond the limit counts as within), PARTLY when at least half do, else FAILS."""
    rows = _envelope_boundaries(res, "perfect", "scenario")
    gaps = [b["gap_hover_pp"] for b in rows]
    ok = [g is not None and g <= ENVELOPE_GAP_PP for g in gaps]
    parts = ", ".join(
        f"rotor {b['rotors']} {_pct(b['survived_up_to'])} vs {_pct(b['limit_hover_yaw_held'])}"
        for b in rows
    )
    return Verdict(f"survived to (limit): {parts}", _share(ok) if rows else FAILS)


def _decide_arm(res: dict, posture: str, label: str) -> Verdict:
    """HOLDS when the arm ``posture`` raises the flown boundary (perfect FDD, hover) of every
    single rotor flown above the scenario's (stowed) arm's, PARTLY when it raises at least
    half, else FAILS."""
    stowed = {b["rotors"]: b for b in _envelope_boundaries(res, "perfect", "scenario")}
    posed = {b["rotors"]: b for b in _envelope_boundaries(res, "perfect", posture)}
    common = sorted(set(stowed) & set(posed))
    up, parts = [], []
    for r in common:
        a, b = stowed[r]["survived_up_to"], posed[r]["survived_up_to"]
        up.append(a is not None and b is not None and b > a)
        la, lb = stowed[r]["limit_hover_yaw_held"], posed[r]["limit_hover_yaw_held"]
        parts.append(f"rotor {r} {_pct(a)} → {_pct(b)} (limit {_pct(la)} → {_pct(lb)})")
    return Verdict(f"survived to, stowed → {label}: " + "; ".join(parts),
                   _share(up) if common else FAILS)  # fmt: skip


def decide_envelope_arm(res: dict) -> Verdict:
    """HOLDS when the recovery posture, held from before the fault, raises the flown boundary
    (perfect FDD, hover) of every single rotor flown, PARTLY when it raises at least half, else
    FAILS."""
    return _decide_arm(res, "recovery", "recovery posture")


def decide_envelope_arm_reactive(res: dict) -> Verdict:
    """HOLDS when the arm moved to the recovery posture when the FDD reports the loss
    (``--arm-posture reactive``) raises the flown boundary (perfect FDD, hover) of every single
    rotor flown, PARTLY when it raises at least half, else FAILS."""
    return _decide_arm(res, "reactive", "arm moved on the FDD's report")


def _pct(x) -> str:
    return "none" if x is None else f"{100 * x:.1f} %"


ENVELOPE_CLAIMS: tuple[Claim, ...] = (
    Claim(
        "envelope-hover-gap",
        "6.5 (goal)",
        "Not a thesis claim but this tool's goal for the fault envelope: with a perfect FDD the "
        "active controller survives one-rotor hover faults up to within 2 percentage points of "
        "the computed actuator limit (the largest loss the rotors can still hover with, yaw "
        "held).",
        f"≤ {ENVELOPE_GAP_PP:g} pp below the limit",
        "`study envelope am-hover-fault`: LARGE_AM hovering, AISMC_ph (Table 6.4), perfect FDD, "
        "each rotor, speed losses in 1 pp steps near the limit (fast engine); the largest loss "
        "survived (completed within 0.2 m of the path) against `aerialftc limit`.",
        "envelope",
        "tests/studies/test_envelope.py::test_envelope_claim_rules",
        decide_envelope_gap,
    ),
    Claim(
        "envelope-arm-recovery",
        "8.2",
        "Future work: moving the arm to shift the centre of mass of the vehicle can help it "
        "recover from a rotor fault.",
        "proposed, not tested (8.2)",
        "The same hover faults with the arm held at the posture that unloads the faulted rotor "
        "(`--arm-posture recovery`): the largest loss survived against the stowed arm's.",
        "envelope",
        "tests/studies/test_envelope.py::test_envelope_claim_rules",
        decide_envelope_arm,
    ),
    Claim(
        "envelope-arm-reactive",
        "8.2",
        "Future work: when the FDD reports a rotor fault, moving the arm to shift the centre of "
        "mass can help the vehicle recover from it.",
        "proposed, not tested (8.2)",
        "The same hover faults with the mission's arm until the FDD reports a loss (estimate "
        "below 0.9), then moved over 1.5 s to the posture that unloads the reported rotors "
        "(`--arm-posture reactive`, `[arm_recovery]`): the largest loss survived against the "
        "stowed arm's.",
        "envelope",
        "tests/studies/test_envelope.py::test_envelope_claim_rules",
        decide_envelope_arm_reactive,
    ),
)


_T7 = "tests/studies/test_ch7.py::test_claim_rules"
CH7_CLAIMS: tuple[Claim, ...] = (
    Claim(
        "ch7-ismc-h-chatter",
        "7.3.1",
        "The ISMC_h reduces the chattering of the ISMC (Crazyflie, firmware structure).",
        "less chattering (Figs 7.8-7.9)",
        "`study ch7`, 7.3.1 (R3 PWM fault, Table 7.2): IFAP summed over Z and yaw, the inputs "
        "the SMC drives, ISMC_h against ISMC.",
        "ch7",
        _T7,
        decide_ch7_less_chattering,
    ),
    Claim(
        "ch7-aismc-beat-mellinger",
        "7.3.2",
        "The AISMCs are better able to recover from the fault than the on-board Mellinger "
        "controller (quadrotor, passive FTC).",
        "AISMC_r, AISMC_p better than Mellinger (Figs 7.12-7.13)",
        "`study ch7`, 7.3.2 (R2): IAE_f summed over X, Y, Z of AISMC_r and AISMC_p against "
        "the firmware Mellinger.",
        "ch7",
        _T7,
        _ch7("mellinger", "7.3.2"),
    ),
    Claim(
        "ch7-nn-aismc-beat-mellinger",
        "7.3.5",
        "With the neural-network FDD, AISMC_r and AISMC_p are better able to recover from the "
        "fault than the Mellinger controller.",
        "AISMC_r^AFTCnn, AISMC_p^AFTCnn better than MEL^AFTCnn (Fig 7.24)",
        "`study ch7`, 7.3.5 (R2, the shipped CRAZYFLIE neural FDD): IAE_f summed over X, Y, Z "
        "against the Mellinger's.",
        "ch7",
        _T7,
        _ch7("mellinger", "7.3.5"),
    ),
    Claim(
        "ch7-perfect-beats-passive",
        "7.3.6",
        "The active FTC versions with a perfect FDD have better results than the passive "
        "versions, for all of the controllers (quadrotor).",
        "active (perfect FDD) best (Figs 7.27-7.30)",
        "`study ch7`, 7.3.3 against 7.3.2 (R2): the largest position error after the fault "
        "(max over X, Y, Z), per controller.",
        "ch7",
        _T7,
        _ch7("better", "7.3.3", "7.3.2"),
    ),
    Claim(
        "ch7-nn-beats-passive",
        "7.3.6",
        "The active FTC versions with the neural-network FDD significantly improve on the "
        "results of the passive FTCs (quadrotor).",
        "AFTCnn better than passive (Figs 7.27-7.30)",
        "`study ch7`, 7.3.5 against 7.3.2 (R2): the same position error per controller.",
        "ch7",
        _T7,
        _ch7("better", "7.3.5", "7.3.2"),
    ),
    Claim(
        "ch7-perfect-beats-nn",
        "7.3.6",
        "The active FTC versions with a perfect FDD have the best results: better than those "
        "with the neural-network FDD (quadrotor).",
        "perfect FDD best (Figs 7.27-7.30)",
        "`study ch7`, 7.3.3 against 7.3.5 (R2): the same position error per controller.",
        "ch7",
        _T7,
        _ch7("better", "7.3.3", "7.3.5"),
    ),
    Claim(
        "ch7-am-perfect-beats-passive",
        "7.4.5",
        "The active controllers with a perfect FDD have the best results and the passive the "
        "worst, for every controller (aerial manipulator; magnitudes compared, the faulty rotors "
        "differ).",
        "active (perfect FDD) best (Figs 7.41-7.43)",
        "`study ch7`, 7.4.2 (R1) against 7.4.1 (R4), Table 7.3, arm cycling: the same position "
        "error per controller.",
        "ch7",
        _T7,
        _ch7("better", "7.4.2", "7.4.1"),
    ),
    Claim(
        "ch7-am-nn-beats-passive",
        "7.4.5",
        "The active controllers with the neural-network FDD significantly improve on the "
        "results of the passive controllers (aerial manipulator).",
        "AFTCnn better than passive (Figs 7.41-7.43)",
        "`study ch7`, 7.4.4 (R2, the shipped CRAZYFLIE_AM neural FDD) against 7.4.1 (R4): the "
        "same position error per controller.",
        "ch7",
        _T7,
        _ch7("better", "7.4.4", "7.4.1"),
    ),
)


def all_claims() -> tuple[Claim, ...]:
    """Every claim the report decides, in report order; ids are unique."""
    claims = CLAIMS + ENVELOPE_CLAIMS + CH7_CLAIMS
    ids = [c.id for c in claims]
    if len(set(ids)) != len(ids):
        raise ValueError(f"duplicate claim ids: {sorted({i for i in ids if ids.count(i) > 1})}")
    return claims


def markdown_table(claims=None) -> str:
    """The README's claims table: id, section, the thesis's statement, how it is measured."""
    claims = all_claims() if claims is None else claims
    lines = ["| claim | section | thesis | measured by |", "|---|---|---|---|"]
    for c in claims:
        lines.append(f"| `{c.id}` | {c.section} | {c.statement} | {c.measure} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(markdown_table())
