"""The claims table: every deciding rule on hand-made results that hold and that do not.

Each rule is fixed before results are seen (aerialftc.studies.claims); these tests pin them, so a
rule cannot be loosened quietly to make a measured claim pass.
"""

import re
from pathlib import Path

import pytest

from aerialftc.studies import claims as cl
from aerialftc.studies.claims import FAILS, HOLDS, NOT_RUN, PARTLY, all_claims

ROOT = Path(__file__).resolve().parents[2]
CLAIMS_PAGE = ROOT / "docs" / "claims.md"  # the claims table's page in the docs


def by_id(claim_id):
    return next(c for c in all_claims() if c.id == claim_id)


def _test_functions(path: Path) -> dict:
    """Top-level ``def test_*`` of a test module: name → source (read by ast, not imported)."""
    import ast

    text = path.read_text()
    tree = ast.parse(text)
    return {n.name: ast.get_source_segment(text, n) for n in tree.body
            if isinstance(n, ast.FunctionDef) and n.name.startswith("test_")}  # fmt: skip


def test_ids_unique_and_tests_exist():
    """Each claim names a test function that exists (a top-level ``def test_…`` of the named
    file, found by ast) and that test names the claim's rule (a named function) or decides
    claims through their verdicts (``Claim.verdict``, which calls the rule)."""
    claims = all_claims()
    assert len({c.id for c in claims}) == len(claims)
    root = ROOT
    for c in claims:
        path, name = c.test.split("::")
        tests = _test_functions(root / path)
        assert name in tests, f"{c.id}: {c.test} is not a test function of {path}"
        rule, src = c.decide.__name__, tests[name]
        named = rule != "<lambda>" and rule in src
        assert named or "verdict" in src, f"{c.id}: {c.test} never names {rule} or a verdict"


def test_missing_part_is_not_run():
    assert by_id("ch4-ifap-order").verdict({}).status == NOT_RUN


def test_docs_list_every_claim():
    """The docs' claims table (docs/claims.md) is the generated one (python -m
    aerialftc.studies.claims)."""
    text = CLAIMS_PAGE.read_text()
    m = re.search(r"<!-- claims:begin -->\n(.*?)\n<!-- claims:end -->", text, re.S)
    assert m, "docs/claims.md has no generated claims table"
    assert m.group(1).strip() == cl.markdown_table().strip()


# -- Ch 2.6 ---------------------------------------------------------------------------------------
def sysid_results(estimate, lo, hi):
    return {"parameters": {"CF": {"k": {"true": 1.0, "estimate": estimate, "ci": [lo, hi]}}}}


def test_sysid_rule():
    assert cl.decide_sysid(sysid_results(1.01, 0.99, 1.03)).status == HOLDS
    assert cl.decide_sysid(sysid_results(1.04, 1.035, 1.045)).status == PARTLY  # 4 %, CI misses
    assert cl.decide_sysid(sysid_results(1.2, 1.19, 1.21)).status == FAILS
    assert cl.decide_sysid(sysid_results(None, 0.9, 1.1)).status == FAILS  # no estimate loses
    assert cl.decide_sysid({"parameters": {}}).status == NOT_RUN


# -- Ch 3.4.5 -------------------------------------------------------------------------------------
def pitch_results(iae0, iae1, ifap0, ifap1, peak_noise, peak_clean):
    rows = [
        {"controller": "CSMC_0", "IAE": iae0, "IFAP": ifap0},
        {"controller": "CSMC_1", "IAE": iae1, "IFAP": ifap1},
    ]
    flights = [
        {"controller": "CSMC_1", "max_abs_u": peak_noise},
        {"controller": "CSMC_1 (no noise)", "max_abs_u": peak_clean},
    ]
    return {"rows": rows, "flights": flights}


def test_k1_rules():
    good = pitch_results(2.0, 1.0, 0.05, 1.0, 3.0, 2.0)
    assert cl.decide_k1_error(good).status == HOLDS
    assert cl.decide_k1_chatter(good).status == HOLDS
    assert cl.decide_noise_peaks(good).status == HOLDS
    bad = pitch_results(1.0, 2.0, 2.0, 1.0, 1.0, 2.0)
    assert cl.decide_k1_error(bad).status == FAILS
    assert cl.decide_k1_chatter(bad).status == FAILS
    assert cl.decide_noise_peaks(bad).status == FAILS
    assert cl.decide_k1_chatter(pitch_results(2, 1, 0.5, 1.0, 3, 2)).status == PARTLY
    # not run: the flights missing
    empty = {"rows": [], "flights": []}
    for rule in (cl.decide_k1_error, cl.decide_k1_chatter, cl.decide_noise_peaks):
        assert rule(empty).status == NOT_RUN, rule
    # a crashed flight loses: CSMC_1 crashed cannot have the lower error, a crashed noisy
    # flight has no higher peaks, a crashed CSMC_0 is not chattering-free
    crashed = pitch_results(2.0, 1.0, 0.05, 1.0, 3.0, 2.0)
    crashed["flights"] = [dict(f, status="crashed") for f in crashed["flights"]]
    crashed["flights"].append({"controller": "CSMC_0", "status": "crashed", "max_abs_u": 1.0})
    assert cl.decide_k1_error(crashed).status == FAILS
    assert cl.decide_noise_peaks(crashed).status == FAILS
    assert cl.decide_k1_chatter(crashed).status == FAILS


# -- Ch 4.5 ---------------------------------------------------------------------------------------
def chatter_results(ifap: dict, iaci_order, iae_best="CSMC_1"):
    rows = [{"controller": c, "IFAP": v} for c, v in ifap.items()]
    order = [c for c in sorted(ifap, key=lambda c: -ifap[c])]
    error_rows = [
        {"controller": c, "span": s, "IAE": 0.5 if c == iae_best else 1.0}
        for c in ifap
        for s in ("trajectory", "disturbance")
    ]
    window_rows = []
    for w, size, ov, scale in (("hann", 45, 0.9, 1.0), ("hann", 15, 0.5, -1.0)):
        window_rows += [
            {"controller": c, "window": w, "size": size, "overlap": ov, "IFAP": scale * v}
            for c, v in ifap.items()
        ]
    return {
        "rows": rows,
        "error_rows": error_rows,
        "window_rows": window_rows,
        "ranking_high_to_low": {"IFAP": order, "IACI": list(iaci_order)},
    }


THESIS = {"CSMC_1": 10.0, "CSMC_3": 8.0, "CSMC_2": 5.0, "CSMC_4": 4.0, "CSMC_0": 0.1}


def test_chatter_rules():
    res = chatter_results(THESIS, ("CSMC_3", "CSMC_4", "CSMC_1", "CSMC_2", "CSMC_0"))
    assert cl.decide_ifap_order(res).status == HOLDS
    assert cl.decide_ifap_halves(res).status == HOLDS  # 0.5, 0.5
    assert cl.decide_window_choice(res).status == HOLDS  # Hann/45/90 % has tau 1
    assert cl.decide_lowest_error(res).status == HOLDS
    assert cl.decide_control_effort(res).status == HOLDS
    swapped = dict(THESIS, CSMC_3=4.5, CSMC_4=8.0)  # 1 > 4 > 2 > 3 > 0
    res = chatter_results(swapped, ("CSMC_1", "CSMC_3", "CSMC_4", "CSMC_2", "CSMC_0"),
                          iae_best="CSMC_2")
    assert cl.decide_ifap_order(res).status == PARTLY
    assert cl.decide_ifap_halves(res).status == PARTLY  # 0.5 holds, 8/4.5 does not
    assert cl.decide_lowest_error(res).status == FAILS
    assert cl.decide_control_effort(res).status == FAILS
    reversed_ = {c: 20.0 - v for c, v in THESIS.items()}
    assert cl.decide_ifap_order(chatter_results(reversed_, ("CSMC_3",))).status == FAILS


def test_chatter_rules_not_run_and_crashed():
    """Chapter 4's rules when a controller was not flown (not run) and when a flight crashed
    (it loses: never in its place, never the lowest error)."""
    rules = (cl.decide_ifap_order, cl.decide_ifap_halves, cl.decide_window_choice,
             cl.decide_lowest_error, cl.decide_control_effort)  # fmt: skip
    empty = {"rows": [], "error_rows": [], "window_rows": [], "flights": [],
             "ranking_high_to_low": {"IFAP": [], "IACI": []}}  # fmt: skip
    for rule in rules:
        assert rule(empty).status == NOT_RUN, rule
    res = chatter_results(THESIS, ("CSMC_3", "CSMC_4", "CSMC_1", "CSMC_2", "CSMC_0"))
    res["flights"] = [{"controller": "CSMC_1", "status": "crashed"}]
    for rule in (cl.decide_ifap_order, cl.decide_window_choice, cl.decide_lowest_error):
        assert rule(res).status == FAILS, rule
    assert cl.decide_ifap_halves(res).status == PARTLY  # CSMC_2/CSMC_1 lost, CSMC_4/CSMC_3 held
    assert cl.decide_control_effort(res).status == HOLDS  # CSMC_1 crashed: ranked below
    res["flights"] = [{"controller": "CSMC_4", "status": "crashed"}]
    assert cl.decide_control_effort(res).status == FAILS
    res["flights"] = [{"controller": "CSMC_0", "status": "diverged"}]  # not in the IACI top 2
    assert cl.decide_control_effort(res).status == HOLDS
    assert cl.decide_ifap_halves(res).status == HOLDS  # CSMC_0 is in neither ratio


def test_kendall_tau():
    ref = ("a", "b", "c", "d")
    assert cl.kendall_tau(ref, ref) == 1.0
    assert cl.kendall_tau(ref[::-1], ref) == -1.0
    # one discordant pair of six
    assert cl.kendall_tau(("b", "a", "c", "d"), ref) == pytest.approx(1 - 2 * 1 / 6)


# -- Ch 5 -----------------------------------------------------------------------------------------
def run(layout, seed, size, wall, hv, ifap, algo=None):
    return {
        "layout": layout,
        "seed": seed,
        "front_size": size,
        "wall_time_s": wall,
        "algorithm_s": wall / 10 if algo is None else algo,
        "hypervolume": hv,
        "front_min_ifap": {"X": ifap, "Y": ifap, "Z": ifap},
    }


def test_tuning_rules():
    res = {
        "runs": [
            run("MOPSO_1", 0, 2000, 10.0, 0.6, 0.1),
            run("MOGA_1", 0, 100, 30.0, 0.4, 0.2),
            run("MOPSO_2", 0, 1000, 8.0, 0.5, 0.1),
            run("MOGA_2", 0, 150, 20.0, 0.6, 0.3),
        ]
    }
    assert cl.decide_front_size(res).status == HOLDS
    assert cl.decide_wall_time(res).status == HOLDS
    assert cl.decide_hypervolume(res).status == PARTLY  # one pair of two
    assert cl.decide_front_growth(res).status == HOLDS
    assert cl.decide_front_chatter(res).status == HOLDS
    res = {
        "runs": [
            run("MOPSO_1", 0, 50, 40.0, 0.1, 0.5),
            run("MOGA_1", 0, 100, 30.0, 0.4, 0.2),
            run("MOPSO_2", 0, 80, 8.0, 0.05, 0.5),
            run("MOGA_2", 0, 150, 20.0, 0.6, 0.3),
        ]
    }
    assert cl.decide_front_size(res).status == FAILS
    assert cl.decide_wall_time(res).status == PARTLY
    assert cl.decide_hypervolume(res).status == FAILS
    assert cl.decide_front_growth(res).status == FAILS  # 50 < 80
    assert cl.decide_front_chatter(res).status == FAILS
    # not run: no pair of layouts; an empty front (no IFAP minimum) loses
    empty = {"runs": []}
    for rule in (cl.decide_front_size, cl.decide_hypervolume, cl.decide_front_growth,
                 cl.decide_front_chatter):  # fmt: skip
        assert rule(empty).status == NOT_RUN, rule
    res["runs"][0]["front_min_ifap"] = {"X": None, "Y": None, "Z": None}  # MOPSO_1 empty
    res["runs"][2]["front_min_ifap"] = {"X": None, "Y": None, "Z": None}
    assert cl.decide_front_chatter(res).status == FAILS


def test_wall_time_rule_is_the_algorithms_own_work():
    """ch5-wall-time on algorithm_s (the replay without flights) on all four outcomes; the wall
    time with the flights is an evidence row that decides nothing."""
    def res(*algo):
        layouts = ("MOPSO_1", "MOGA_1", "MOPSO_2", "MOGA_2")
        runs = [run(lay, 0, 10, 1.0 if lay.startswith("MOPSO") else 9.0, 0.1, 0.1)
                for lay in layouts]  # fmt: skip
        for r, a in zip(runs, algo, strict=True):
            r["algorithm_s"] = a
        return {"runs": runs}

    v = cl.decide_wall_time(res(1.0, 2.0, 1.0, 2.0))
    assert v.status == HOLDS and "not reproduced" in v.measured
    assert v.evidence[0].status == HOLDS and not v.evidence[0].decides
    # the flights favour MOPSO everywhere, its own work does not: the work decides
    assert cl.decide_wall_time(res(3.0, 2.0, 3.0, 2.0)).status == FAILS
    assert cl.decide_wall_time(res(1.0, 2.0, 3.0, 2.0)).status == PARTLY
    assert cl.decide_wall_time(res(None, 2.0, None, 2.0)).status == NOT_RUN
    assert cl.decide_wall_time({"runs": []}).status == NOT_RUN


# -- FDD ------------------------------------------------------------------------------------------
def fdd_row(structure, network, training, rmse):
    return {"structure": structure, "network": network, "training": training, "rmse": rmse}


def test_fdd_rules():
    res = {
        "rows": [
            fdd_row("bank", "feedforward", "br", 0.02),
            fdd_row("bank", "feedforward", "lm", 0.03),
            fdd_row("one_net", "feedforward", "br", 0.04),
        ]
    }
    assert cl.decide_fdd_structure(res).status == HOLDS
    assert cl.decide_fdd_training(res).status == HOLDS
    res = {
        "rows": [
            fdd_row("bank", "feedforward", "br", 0.05),
            fdd_row("bank", "feedforward", "lm", 0.03),
            fdd_row("one_net", "feedforward", "br", 0.025),
        ]
    }
    assert cl.decide_fdd_structure(res).status == FAILS
    assert cl.decide_fdd_training(res).status == FAILS
    # not run: nothing trained, or the bank without another structure / training
    assert cl.decide_fdd_structure({"rows": []}).status == NOT_RUN
    assert cl.decide_fdd_training({"rows": []}).status == NOT_RUN
    assert cl.decide_fdd_structure({"rows": res["rows"][:2]}).status == NOT_RUN
    # a training that diverged (rmse not finite) loses; two networks, one each: partly
    nan = float("nan")
    res = {"rows": [fdd_row("bank", "feedforward", "br", nan),
                    fdd_row("bank", "feedforward", "lm", 0.03),
                    fdd_row("bank", "cascade", "br", 0.02),
                    fdd_row("bank", "cascade", "lm", 0.03),
                    fdd_row("one_net", "feedforward", "br", 0.025)]}  # fmt: skip
    assert cl.decide_fdd_training(res).status == PARTLY
    assert cl.decide_fdd_structure(res).status == HOLDS  # the cascade bank's 0.02


def test_four_outcomes_compare_tally_and_seeds():
    """The machinery every rule uses: a comparison is won, lost or not run; a failed flight
    loses (never wins, never vanishes); the tally's four outcomes; seeds as k of N."""
    from aerialftc.studies import claims as cl

    FAILS, HOLDS, NOT_RUN, PARTLY, Verdict = cl.FAILS, cl.HOLDS, cl.NOT_RUN, cl.PARTLY, cl.Verdict
    combine_seeds, compare, failed, tally = cl.combine_seeds, cl.compare, cl.failed, cl.tally

    assert compare(1.0, 2.0) is True and compare(2.0, 1.0) is False
    assert compare(2.0, 1.0, lower=False) is True
    assert compare(None, 1.0) is None and compare(1.0, None) is None
    assert compare(float("nan"), 1.0) is None
    assert compare(0.0, 1.0, a_failed=True) is False  # a crashed candidate never wins
    assert compare(0.0, None, a_failed=True, b_failed=True) is False  # not even a crashed ref
    assert compare(5.0, 1.0, b_failed=True) is True  # a crashed reference loses
    assert compare(None, 1.0, b_failed=True) is None  # ... to a measured candidate only
    assert failed({"status": "crashed"}) and failed({"status": "error"})
    assert not failed({"status": "completed"}) and not failed(None)
    assert tally([]) == NOT_RUN and tally([None, None]) == NOT_RUN
    assert tally([True, True]) == HOLDS
    assert tally([True, None]) == PARTLY  # all won, one not run: not "holds"
    assert tally([True, False]) == PARTLY and tally([True, False, False]) == FAILS
    assert tally([False, None]) == FAILS
    v = combine_seeds([Verdict("a", HOLDS), Verdict("b", HOLDS), Verdict("c", FAILS)])
    assert v.status == HOLDS and v.seeds == (HOLDS, HOLDS, FAILS)
    assert v.measured.startswith("holds in 2 of 3")
    assert combine_seeds([Verdict("a", HOLDS), Verdict("b", PARTLY)]).status == PARTLY
    assert combine_seeds([Verdict("a", HOLDS), Verdict("b", FAILS)]).status == PARTLY
    assert combine_seeds([Verdict("a", FAILS), Verdict("b", FAILS)]).status == FAILS
    assert combine_seeds([Verdict("a", NOT_RUN), Verdict("b", NOT_RUN)]).status == NOT_RUN
    assert combine_seeds([Verdict("a", HOLDS), Verdict("b", NOT_RUN)]).status == PARTLY
    assert combine_seeds([]).status == NOT_RUN
