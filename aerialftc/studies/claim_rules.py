"""The rules that decide the thesis's claims: each takes a report part's results and returns a
:class:`Verdict` (what was measured, with the numbers, and whether the claim holds).

The claims themselves (section, statement, how measured, which rule decides them) are the table
of :mod:`aerialftc.studies.claims`, which re-exports every rule here and the Chapter 6 rules of
:mod:`aerialftc.studies.claim_rules_ch6`. Every rule is fixed before any result is seen.

Four outcomes
-------------
A verdict is :data:`HOLDS`, :data:`PARTLY`, :data:`FAILS` ("does not hold") or :data:`NOT_RUN`.
Each rule is a set of comparisons, each decided by :func:`compare` into a win, a loss or
``None`` (not run):

* a comparison without its data (nothing flown after the fault onset, a missing index, a
  controller or part not run) is *not run*: it is neither won nor lost;
* a crashed or diverged flight (or one that could not fly) *loses* its comparison: it never
  wins one and it never vanishes (a candidate that failed loses even against a reference that
  failed too);

and :func:`tally` turns the outcomes into the verdict: NOT_RUN when no comparison was measured,
HOLDS when every comparison was measured and won, PARTLY when at least half of the measured
ones were won (or all were won but some were not run), FAILS otherwise.

Seeds: a claim decided on several independent runs (``study ch6 --seeds N``) is "holds in k
of N" by :func:`combine_seeds`, fixed here before any result: HOLDS when it holds in more than
half of the N seeds, FAILS when it does not hold in more than half, NOT_RUN when no seed ran,
else PARTLY.

Evidence rows (:class:`Evidence`) beside a verdict show what else was measured; a row with
``decides=False`` (a wider comparison "beyond the thesis", a second source) decides nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

HOLDS, PARTLY, FAILS, NOT_RUN = "holds", "partly", "does not hold", "not run"
VERDICTS = (HOLDS, PARTLY, FAILS, NOT_RUN)
FAILED_STATUSES = ("crashed", "diverged", "error", "failed")  # a flight that lost


@dataclass(frozen=True)
class Evidence:
    """One row of evidence beside a verdict: what it is, its outcome, the numbers, and whether
    it decides the claim (False: shown only, e.g. a comparison beyond the thesis)."""

    label: str
    status: str
    measured: str
    decides: bool = False

    def as_dict(self) -> dict:
        return {"label": self.label, "status": self.status, "measured": self.measured,
                "decides": self.decides}  # fmt: skip


@dataclass(frozen=True)
class Verdict:
    """What was measured (one line, with the numbers) and whether the claim holds; ``seeds``
    the per-seed statuses where it was decided over seeds, ``evidence`` further rows."""

    measured: str
    status: str
    seeds: tuple = ()
    evidence: tuple = ()

    def __post_init__(self):
        if self.status not in VERDICTS:
            raise ValueError(f"verdict must be one of {VERDICTS}, got {self.status!r}")
        bad = [s for s in self.seeds if s not in VERDICTS]
        if bad:
            raise ValueError(f"seed verdicts must be among {VERDICTS}, got {bad[0]!r}")


def failed(row: dict | None) -> bool:
    """True when the flight of ``row`` was flown and did not complete (crashed, diverged, could
    not fly); False for a completed flight or no row at all (nothing flown: not run)."""
    return row is not None and row.get("status") not in (None, "completed")


def _finite(v) -> bool:
    """A number that is finite (None, text and NaN are not)."""
    try:
        return v is not None and bool(np.isfinite(float(v)))
    except (TypeError, ValueError):
        return False


def compare(a, b, *, a_failed: bool = False, b_failed: bool = False, lower: bool = True):
    """One comparison of candidate value ``a`` against reference ``b``: True (won), False
    (lost) or None (not run).

    A candidate that failed loses (even against a failed reference); a candidate without a
    finite value is not run; a reference that failed loses to a measured candidate; a reference
    without a value is not run; otherwise the lower (``lower=False``: higher) value wins.
    """
    if a_failed:
        return False
    if not _finite(a):
        return None
    if b_failed:
        return True
    if not _finite(b):
        return None
    return float(a) < float(b) if lower else float(a) > float(b)


def tally(outcomes) -> str:
    """The verdict of comparisons (True won, False lost, None not run); see the module
    docstring."""
    outcomes = list(outcomes)
    measured = [bool(o) for o in outcomes if o is not None]
    if not measured:
        return NOT_RUN
    n = sum(measured)
    if n == len(measured):
        return HOLDS if len(measured) == len(outcomes) else PARTLY
    return PARTLY if 2 * n >= len(measured) else FAILS


def _share(flags) -> str:
    """:func:`tally` (kept under its old name for the rules that call it)."""
    return tally(flags)


def _count(outcomes) -> str:
    """"k/n" won of measured, with the not-run ones named."""
    outcomes = list(outcomes)
    measured = [o for o in outcomes if o is not None]
    text = f"{sum(bool(o) for o in measured)}/{len(measured)}"
    missing = len(outcomes) - len(measured)
    return text + (f" ({missing} not run)" if missing else "")


def combine_seeds(verdicts, label: str = "seed") -> Verdict:
    """One verdict from the verdicts of N independent seeds ("holds in k of N"; the rule of the
    module docstring), its ``seeds`` the per-seed statuses, its evidence the per-seed lines."""
    verdicts = list(verdicts)
    statuses = [v.status for v in verdicts]
    n = len(statuses)
    k_holds, k_fails = statuses.count(HOLDS), statuses.count(FAILS)
    if n == 0 or statuses.count(NOT_RUN) == n:
        status = NOT_RUN
    elif 2 * k_holds > n:
        status = HOLDS
    elif 2 * k_fails > n:
        status = FAILS
    else:
        status = PARTLY
    parts = ", ".join(f"{s} {statuses.count(s)}" for s in (PARTLY, FAILS, NOT_RUN)
                      if statuses.count(s))  # fmt: skip
    evidence = tuple(Evidence(f"{label} {i}", v.status, v.measured, decides=True)
                     for i, v in enumerate(verdicts))  # fmt: skip
    return Verdict(f"holds in {k_holds} of {n}" + (f" ({parts})" if parts else ""), status,
                   seeds=tuple(statuses), evidence=evidence)  # fmt: skip


def _rows(results: dict, key: str = "rows") -> dict:
    return {r["controller"]: r for r in results[key]}


# -- Chapter 2.6: system identification ----------------------------------------------------------
REL_TOLERANCE = 0.05  # "partly": every estimate within 5 % of the truth, some outside their CI


def decide_sysid(res: dict) -> Verdict:
    """HOLDS when every true parameter lies in its 95 % interval, PARTLY when all are within
    :data:`REL_TOLERANCE`, else FAILS."""
    inside, close, worst = [], [], ("", 0.0)
    if not any(res.get("parameters", {}).values()):
        return Verdict("no parameter identified", NOT_RUN)
    for vehicle, params in res["parameters"].items():
        for name, p in params.items():
            if not (_finite(p.get("estimate")) and all(_finite(c) for c in p.get("ci", [None]))):
                inside.append(False)  # a fit that gave no estimate loses
                close.append(False)
                worst = (f"{vehicle} {name} (no estimate)", float("inf"))
                continue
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


# -- Chapter 3.4.5 and 4.5: the chattering studies (aerialftc study chatter) ---------------------
# ``res["flights"]`` gives each flight's status; a controller whose flight did not complete loses
# its comparisons (its indices are those of a partial flight), one not flown is not run.
def _failed_flights(res: dict) -> set:
    return {f["controller"] for f in res.get("flights", []) if failed(f)}


def _index(res: dict, controller: str, key: str, table: str = "rows"):
    """(value, failed) of ``controller``'s ``key`` in ``res[table]``; value None when the
    controller or the index is missing."""
    rows = {r["controller"]: r for r in res.get(table, [])}
    r = rows.get(controller)
    return (None if r is None else r.get(key)), controller in _failed_flights(res)


NO_CHATTER_RATIO = 0.1  # "no chattering": IFAP at most a tenth of the chattering controller's


def decide_k1_error(res: dict) -> Verdict:
    """3.4.5: "CSMC_0 has a high pitch error" (k1 matters): CSMC_1's pitch IAE below
    CSMC_0's (:func:`compare`)."""
    (e1, f1), (e0, f0) = _index(res, "CSMC_1", "IAE"), _index(res, "CSMC_0", "IAE")
    o = compare(e1, e0, a_failed=f1, b_failed=f0)
    return Verdict(f"pitch IAE CSMC_0 {_num(e0)}{' (failed)' if f0 else ''} vs CSMC_1 "
                   f"{_num(e1)}{' (failed)' if f1 else ''}", tally([o]))  # fmt: skip


def decide_k1_chatter(res: dict) -> Verdict:
    """3.4.5: "Since CSMC_0 has k1 = 0, no chattering is observed in its control input":
    HOLDS when CSMC_0's IFAP is at most :data:`NO_CHATTER_RATIO` of CSMC_1's, PARTLY when it
    is below it, FAILS otherwise or when CSMC_0's flight failed (a failed CSMC_1 loses)."""
    (c0, f0), (c1, f1) = _index(res, "CSMC_0", "IFAP"), _index(res, "CSMC_1", "IFAP")
    if not f0 and (c0 is None or (c1 is None and not f1)):
        return Verdict("CSMC_0 and CSMC_1 not both flown", NOT_RUN)
    if f0 or f1:
        return Verdict(f"IFAP CSMC_0 {_num(c0)} vs CSMC_1 {_num(c1)}; failed: "
                       + ", ".join(c for c, f in (("CSMC_0", f0), ("CSMC_1", f1)) if f),
                       FAILS if f0 else HOLDS)  # fmt: skip
    ratio = c0 / c1 if c1 > 0 else float("inf")
    status = HOLDS if ratio <= NO_CHATTER_RATIO else PARTLY if ratio < 1 else FAILS
    return Verdict(f"IFAP CSMC_0 {c0:.4g} vs CSMC_1 {c1:.4g} (ratio {ratio:.3g})", status)


def decide_noise_peaks(res: dict) -> Verdict:
    """3.4.5: "CSMC_1 has instances of higher control input than CSMC_1 without noise": the
    largest |U3| with noise above that without (:func:`compare`, higher wins)."""
    a, fa = _index(res, "CSMC_1", "max_abs_u", "flights")
    b, fb = _index(res, "CSMC_1 (no noise)", "max_abs_u", "flights")
    o = compare(a, b, a_failed=fa, b_failed=fb, lower=False)
    return Verdict(f"max |U3| with noise {_num(a)} vs without {_num(b, ' N·m')}", tally([o]))


# -- Chapter 4.5: the chattering indices ---------------------------------------------------------
THESIS_IFAP_ORDER = ("CSMC_1", "CSMC_3", "CSMC_2", "CSMC_4", "CSMC_0")  # 4.5.4, Hann 45 / 90 %
HALF_BAND = (0.375, 0.625)  # "approximately half": 0.5 ± 25 %


def _order_guard(res: dict, named, key: str = "IFAP") -> Verdict | None:
    """NOT_RUN when a named controller is not in the ``key`` ranking (not flown); FAILS when
    one of the named controllers' flights
    failed (a failed flight is never in its place: it loses); else None (decide)."""
    ranked = res.get("ranking_high_to_low", {}).get(key, [])
    missing = [c for c in named if c not in ranked]
    if missing:
        return Verdict(f"not flown: {', '.join(missing)}", NOT_RUN)
    bad = sorted(_failed_flights(res) & set(named))
    if bad:
        return Verdict(f"flights that did not complete lose: {', '.join(bad)}", FAILS)
    return None


def decide_ifap_order(res: dict) -> Verdict:
    """4.5.4: "the CSMC_1 has the highest chattering, followed by the CSMC_3, CSMC_2, CSMC_4
    and CSMC_0": HOLDS for the whole order, PARTLY for its highest and lowest only."""
    guard = _order_guard(res, THESIS_IFAP_ORDER)
    if guard is not None:
        return guard
    order = tuple(res["ranking_high_to_low"]["IFAP"])
    if order == THESIS_IFAP_ORDER:
        status = HOLDS
    elif order[0] == THESIS_IFAP_ORDER[0] and order[-1] == THESIS_IFAP_ORDER[-1]:
        status = PARTLY
    else:
        status = FAILS
    return Verdict("IFAP high to low: " + " > ".join(order), status)


def decide_ifap_halves(res: dict) -> Verdict:
    """4.5.4: CSMC_2 about half the chattering of CSMC_1, CSMC_4 about half of CSMC_3: each
    ratio inside :data:`HALF_BAND`; a ratio with a failed flight is outside."""
    guard = _order_guard(res, ("CSMC_1", "CSMC_2", "CSMC_3", "CSMC_4"))
    if guard is not None and guard.status == NOT_RUN:
        return guard
    bad = _failed_flights(res)
    r = _rows(res)
    flags, ratios = [], []
    for num, den in (("CSMC_2", "CSMC_1"), ("CSMC_4", "CSMC_3")):
        q = r[num]["IFAP"] / r[den]["IFAP"] if r[den]["IFAP"] else float("inf")
        ratios.append(q)
        flags.append(num not in bad and den not in bad and HALF_BAND[0] <= q <= HALF_BAND[1])
    status = HOLDS if all(flags) else PARTLY if any(flags) else FAILS
    failed_text = f"; failed: {', '.join(sorted(bad))}" if bad else ""
    return Verdict(
        f"IFAP ratios CSMC_2/CSMC_1 {ratios[0]:.3f}, CSMC_4/CSMC_3 {ratios[1]:.3f}{failed_text}",
        status,
    )


def decide_lowest_error(res: dict) -> Verdict:
    """4.5.5: CSMC_1 has the lowest error indices in the trajectory and the disturbance part:
    per span, CSMC_1's pitch IAE below every other controller's (:func:`compare`: a failed
    flight loses); :func:`tally` of the spans."""
    spans: dict[str, list] = {}
    for row in res.get("error_rows", []):
        spans.setdefault(row["span"], []).append(row)
    bad = _failed_flights(res)
    flags, parts = [], []
    for span, rows in spans.items():
        mine = next((r for r in rows if r["controller"] == "CSMC_1"), None)
        if mine is None:
            flags.append(None)
            continue
        wins = [compare(mine["IAE"], r["IAE"], a_failed="CSMC_1" in bad,
                        b_failed=r["controller"] in bad) for r in rows if r is not mine]
        flags.append(None if None in wins else all(wins))
        best = min(rows, key=lambda r: (r["controller"] in bad, r["IAE"]))["controller"]
        parts.append(f"{span} {best}")
    return Verdict("lowest pitch IAE: " + (", ".join(parts) or "no span flown"), tally(flags))


def decide_control_effort(res: dict) -> Verdict:
    """4.5.6: "The CSMC_3 has the highest control effort and CSMC_4 the second highest":
    HOLDS for that top two of the IACI ranking, PARTLY for CSMC_3 highest only; a failed
    CSMC_3 or CSMC_4 loses (FAILS), a failed other controller is ranked below them."""
    guard = _order_guard(res, ("CSMC_3", "CSMC_4"), "IACI")
    if guard is not None:
        return guard
    bad = _failed_flights(res)
    order = tuple(c for c in res["ranking_high_to_low"]["IACI"] if c not in bad)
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
    guard = _order_guard(res, THESIS_IFAP_ORDER)
    if guard is not None:
        return guard
    if not res.get("window_rows"):
        return Verdict("window study not run", NOT_RUN)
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


THESIS_MOGA_CAUSE = (
    "the thesis's cause of the gap (5.5: 'A significant amount of time is spent generating "
    "the initial population, since the MOGA requires a large population ... and only gains "
    "that result in feasible outputs are selected for the initial population') is not "
    "reproduced: NSGA-II here takes its initial population as sampled, infeasible members "
    "included"
)


def decide_wall_time(res: dict) -> Verdict:
    """5.5: "The MOPSO algorithm also has much lower completion time for the same number of
    function evaluations than the MOGA."

    Decided on what the algorithms cost, not on batching: ``algorithm_s`` of each run, the run
    replayed with every evaluation read from its store (no flight:
    :func:`aerialftc.studies.report_parts.algorithm_time`), MOPSO_i against MOGA_i of the same
    seed, lower wins. The wall time with the flights (where the fast engine's per-generation
    batch cost favours NSGA-II's 8x fewer generations before any algorithm runs) is an
    evidence row that decides nothing. Runs without ``algorithm_s`` are not run."""
    pairs = list(_pairs(res))
    flags = [compare(a.get("algorithm_s"), b.get("algorithm_s")) for a, b in pairs]
    detail = "; ".join(f"{a['layout']}/{b['layout']} s{a['seed']}: {_num(a.get('algorithm_s'))}"
                       f" vs {_num(b.get('algorithm_s'), ' s')}" for a, b in pairs)  # fmt: skip
    wall = _pair_verdict(res, "wall_time_s", True, "MOPSO faster with its flights in")
    status = tally(flags)
    return Verdict(f"MOPSO's own work (replayed, no flight) lower in {_count(flags)} ({detail}); "
                   + THESIS_MOGA_CAUSE, status,
                   evidence=(Evidence("wall time with the flights", wall.status, wall.measured),
                             ))  # fmt: skip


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
            for dof, v in r["front_min_ifap"].items():  # an empty front (None) loses
                best[family].setdefault(dof, []).append(float(v) if _finite(v) else np.inf)
    flags, parts = [], []
    for dof in ("X", "Y", "Z"):
        if dof in best["MOPSO"] and dof in best["MOGA"]:
            a, b = float(np.mean(best["MOPSO"][dof])), float(np.mean(best["MOGA"][dof]))
            flags.append(a < b)
            parts.append(f"{dof} {a:.3g} vs {b:.3g}")
    if not flags:
        return Verdict("no IFAP objectives on the fronts", NOT_RUN)
    return Verdict("lowest front IFAP, MOPSO vs NSGA-II: " + ", ".join(parts), _share(flags))


# -- Chapter 7.3.4 / 8.1: the neural FDD structures -----------------------------------------------
def _best_by(rows, key):
    best = {}
    for r in rows:
        k = r[key]
        if k not in best or r["rmse"] < best[k]["rmse"]:
            best[k] = r
    return best


def decide_fdd_structure(res: dict) -> Verdict:
    """7.3.4 / 8.1: the four-network structure ("bank") has the lowest held-out rmse of the
    structures' best networks; NOT_RUN when the bank or no other structure was trained, a
    structure whose rmse is not finite loses."""
    rows = [r for r in res.get("rows", []) if _finite(r.get("rmse"))]
    structures = {r["structure"] for r in res.get("rows", [])}
    if "bank" not in structures or len(structures) < 2:
        return Verdict("the bank and another structure not both trained", NOT_RUN)
    if not any(r["structure"] == "bank" for r in rows):
        return Verdict("the bank structure gave no finite rmse", FAILS)
    best = _best_by(rows, "structure")
    winner = min(best, key=lambda s: best[s]["rmse"])
    return Verdict(
        "best held-out rmse per structure: "
        + ", ".join(f"{s} {r['rmse']:.4f}" for s, r in best.items()),
        HOLDS if winner == "bank" else FAILS,
    )


def decide_fdd_training(res: dict) -> Verdict:
    """Bank structure: BR's rmse below LM's for each network type (mean when several)."""
    rows = [r for r in res.get("rows", []) if r["structure"] == "bank"]
    flags, parts = [], []
    for net in sorted({r["network"] for r in rows}):
        by = {r["training"]: r["rmse"] for r in rows if r["network"] == net}
        if "br" in by and "lm" in by:
            flags.append(compare(by["br"], by["lm"], a_failed=not _finite(by["br"]),
                                 b_failed=not _finite(by["lm"])))  # fmt: skip
            parts.append(f"{net} BR {_num(by['br'])} vs LM {_num(by['lm'])}")
    if not flags:
        return Verdict("bank structure not trained with both algorithms", NOT_RUN)
    return Verdict("; ".join(parts), _share(flags))


# -- Chapter 7: the Crazyflie and the Crazyflie AM in the firmware structure ----------------------
# ``res["rows"]`` are the flight rows of ``study ch7`` (aerialftc.studies.ch7.fly_one): experiment,
# controller, status, max_e_f_<DoF> (largest |e| after the fault; None when nothing was flown
# after it), IAE_f_<DoF>, IFAP_<DoF>, IFAP_all_frames_<DoF> (the tuning's convention).
def _ch7_table(res: dict) -> dict:
    return {(r["experiment"], r["controller"]): r for r in res["rows"]}


def ch7_position_error(row: dict) -> float | None:
    """The largest position error after the fault, max over X, Y, Z of max |e|: inf when the
    flight did not complete, None when it has no sample after the fault (not run)."""
    if failed(row):
        return float("inf")
    vals = [row.get(f"max_e_f_{d}") for d in ("X", "Y", "Z")]
    if not all(_finite(v) for v in vals):
        return None
    return max(float(v) for v in vals)


def _ch7_iae_f(row: dict) -> float | None:
    """IAE_f summed over X, Y, Z (None when any is missing: nothing flown after the fault)."""
    vals = [row.get(f"IAE_f_{d}") for d in ("X", "Y", "Z")]
    if failed(row) or not all(_finite(v) for v in vals) or not _finite(row.get("max_e_f_X")):
        return None
    return sum(float(v) for v in vals)


def _num(v, unit: str = "") -> str:
    return "not run" if v is None else f"{v:.3g}{unit}"


def decide_ch7_better(better: str, worse: str, res: dict) -> Verdict:
    """7.3.6 / 7.4.5, e.g. "The active FTC versions with a perfect FDD have better results than
    the passive versions, for all of the controllers": per controller flown in both
    experiments, the largest position error after the fault of ``better`` below that of
    ``worse`` (:func:`compare`: a flight that did not complete loses); :func:`tally`."""
    table = _ch7_table(res)
    pairs = [(c, table[(better, c)], table[(worse, c)]) for (e, c) in table
             if e == better and (worse, c) in table]  # fmt: skip
    if not pairs:
        return Verdict(f"experiments {better} and {worse} not both flown", NOT_RUN)
    flags, parts = [], []
    for c, a, b in pairs:
        ea, eb = ch7_position_error(a), ch7_position_error(b)
        flags.append(compare(ea, eb, a_failed=failed(a), b_failed=failed(b)))
        parts.append(f"{c} {_num(ea)} vs {_num(eb, ' m')}")
    status = tally(flags)
    why = " (nothing flown after the fault)" if status == NOT_RUN else ""
    return Verdict(f"max position error after the fault, {better} vs {worse}: "
                   + "; ".join(parts) + why, status)  # fmt: skip


def decide_ch7_beat_mellinger(experiment: str, res: dict) -> Verdict:
    """7.3.2: "As can be seen from Figure 7.14, the AISMCs are better able to recover from the
    fault than the on-board Mellinger controller." IAE_f summed over X, Y, Z: each AISMC
    (AISMC_r, AISMC_p) flown in ``experiment`` below the Mellinger's (:func:`compare`)."""
    table = _ch7_table(res)
    mel = table.get((experiment, "Mellinger"))
    smcs = [c for c in ("AISMC_r", "AISMC_p") if (experiment, c) in table]
    if mel is None or not smcs:
        return Verdict(f"Mellinger and an AISMC not both flown in {experiment}", NOT_RUN)
    ref = _ch7_iae_f(mel)
    flags, parts = [], []
    for c in smcs:
        row = table[(experiment, c)]
        flags.append(compare(_ch7_iae_f(row), ref, a_failed=failed(row), b_failed=failed(mel)))
        parts.append(f"{c} {'failed' if failed(row) else _num(_ch7_iae_f(row))}")
    status = tally(flags)
    why = " (nothing flown after the fault)" if status == NOT_RUN else ""
    mel_text = "failed" if failed(mel) else _num(ref)
    return Verdict(f"IAE_f X+Y+Z ({experiment}): {', '.join(parts)} vs Mellinger {mel_text}"
                   + why, status)  # fmt: skip


def decide_ch7_less_chattering(res: dict) -> Verdict:
    """7.3.1: "The results of the physical experiments show that the ISMC_h is able to reduce
    the chattering experienced by the ISMC. This is especially evident by the reduced pitch
    error oscillations experienced by the ISMC_h compared to the ISMC."

    IFAP of the pitch input (N·m) over the flight, scored as tuning scores it (a surface never
    reached on all frames, ``IFAP_all_frames_pitch``), ISMC_h below ISMC; not run unless both
    flights reach past the fault (the experiment is a passive-FTC one: 0.5 s before a 15 s
    fault shows nothing of it); a flight that did not complete loses."""
    table = _ch7_table(res)
    a, b = table.get(("7.3.1", "ISMC_h")), table.get(("7.3.1", "ISMC"))
    if a is None or b is None:
        return Verdict("ISMC and ISMC_h not both flown in 7.3.1", NOT_RUN)

    def value(r):
        if not _finite(r.get("max_e_f_pitch")):
            return None  # nothing flown after the fault
        return r.get("IFAP_all_frames_pitch")

    ia, ib = value(a), value(b)
    outcome = compare(ia, ib, a_failed=failed(a), b_failed=failed(b))
    text = {True: "", False: "", None: " (not both flown past the fault)"}[outcome]
    fa = "failed" if failed(a) else _num(ia)
    fb = "failed" if failed(b) else _num(ib)
    return Verdict(f"IFAP pitch (N·m, surface unreached scored on all frames) ISMC_h {fa} vs "
                   f"ISMC {fb}{text}", tally([outcome]))  # fmt: skip


def ch7_decider(kind: str, *args):
    rule = {"better": decide_ch7_better, "mellinger": decide_ch7_beat_mellinger}[kind]
    return lambda res: rule(*args, res)


# -- issue 18: the fault envelope -----------------------------------------------------------------
ENVELOPE_GAP_PP = 2.0  # the goal: the active controller survives to within 2 pp of the limit


def _envelope_boundaries(res: dict, fdd: str, posture: str) -> list[dict]:
    return [b for b in (res.get("hover") or {}).get("boundaries", ())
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
    return Verdict(f"survived to (limit): {parts}" if rows else "no single-rotor boundary flown "
                   "(perfect FDD, the scenario's arm)", tally(ok))  # fmt: skip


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
    if not common:
        return Verdict(f"no rotor flown both stowed and with the {label}", NOT_RUN)
    return Verdict(f"survived to, stowed → {label}: " + "; ".join(parts), tally(up))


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


ENVELOPE_TOTAL_PP = 3.0  # issue 28's goal: within 3 pp of the yaw-free limit, past the switch


def decide_envelope_total_loss(res: dict) -> Verdict:
    """HOLDS when, with the perfect FDD and the reduced-attitude switch (the parts ``total``,
    LARGE_AM on am-hover-fault, and ``total_cf``, ``total_cfam``, the Crazyflies on
    cf-relaxed-hover and cfam-relaxed-hover: the hover envelope flown up to 100 % and on the
    diagonal pairs), every fault set flown on every vehicle survives to within
    :data:`ENVELOPE_TOTAL_PP` of its yaw-free hover limit (a boundary at or beyond the limit
    counts as within), PARTLY when at least half do, else FAILS; NOT_RUN without such a part.
    The verdict names the vehicles it was decided on."""
    parts = {k: v for k, v in res.items() if k == "total" or k.startswith("total_")} \
        if isinstance(res, dict) else {}  # fmt: skip
    ok, texts = [], []
    for key in sorted(parts, key=lambda k: (k != "total", k)):
        part = parts[key] or {}
        rows = [b for b in part.get("boundaries", ())
                if b["fdd"] == "perfect" and b["posture"] == "scenario"]  # fmt: skip
        if not rows:
            continue
        shown = []
        for b in rows:
            lim, got = b.get("limit_hover_yaw_free"), b.get("survived_up_to")
            if lim is None:
                ok.append(None)
                continue
            ok.append(got is not None and 100.0 * (lim - got) <= ENVELOPE_TOTAL_PP + 1e-9)
            shown.append(f"rotors {b['rotors']} {_pct(got)} vs {_pct(lim)}")
        texts.append(f"{part.get('vehicle', key)}: " + ", ".join(shown))
    if not texts:
        return Verdict("no reduced-attitude envelope flown (perfect FDD)", NOT_RUN)
    return Verdict("survived to (yaw-free limit): " + "; ".join(texts), tally(ok))


__all__ = [
    "ENVELOPE_GAP_PP",
    "ENVELOPE_TOTAL_PP",
    "Evidence",
    "FAILED_STATUSES",
    "FAILS",
    "HALF_BAND",
    "HOLDS",
    "NOT_RUN",
    "NO_CHATTER_RATIO",
    "PARTLY",
    "REL_TOLERANCE",
    "THESIS_IFAP_ORDER",
    "THESIS_MOGA_CAUSE",
    "VERDICTS",
    "Verdict",
    "combine_seeds",
    "compare",
    "ch7_decider",
    "ch7_position_error",
    "decide_ch7_beat_mellinger",
    "decide_ch7_better",
    "decide_ch7_less_chattering",
    "decide_control_effort",
    "decide_envelope_arm",
    "decide_envelope_arm_reactive",
    "decide_envelope_gap",
    "decide_envelope_total_loss",
    "decide_fdd_structure",
    "decide_fdd_training",
    "decide_front_chatter",
    "decide_front_growth",
    "decide_front_size",
    "decide_hypervolume",
    "decide_ifap_halves",
    "decide_ifap_order",
    "decide_k1_chatter",
    "decide_k1_error",
    "decide_lowest_error",
    "decide_noise_peaks",
    "decide_sysid",
    "decide_wall_time",
    "decide_window_choice",
    "failed",
    "kendall_tau",
    "tally",
]
