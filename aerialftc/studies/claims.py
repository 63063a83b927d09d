"""The thesis's claims, written once as data, and how each is decided from measured numbers.

A :class:`Claim` names the thesis section, the thesis's own statement (and number where it gives
one), what this tool measures to test it, the report part whose results decide it, and the test
that checks the deciding rule (``tests/studies/test_claims.py``). ``aerialftc report`` reads
:func:`all_claims`, the claims table of docs/claims.md is generated from it (``python -m
aerialftc.studies.claims``; a test keeps the page in step), and the tests decide each claim on
hand-made results that must hold and must not.

Every rule is fixed before any result is seen (the rules are
:mod:`aerialftc.studies.claim_rules` and, for Chapter 6,
:mod:`aerialftc.studies.claim_rules_ch6`, both re-exported here): a claim that does not hold
on the measured numbers is reported as not holding, with the numbers. Verdicts are :data:`HOLDS`,
:data:`PARTLY`, :data:`FAILS` ("does not hold") and :data:`NOT_RUN` (a comparison without its
data: its part has no results, e.g. ``report --only`` left it out, nothing was flown after the
fault, an index is missing). A crashed or diverged flight loses its comparison, never wins one
and never vanishes (:func:`claim_rules.compare`); a claim decided over seeds is "holds in k of
N" (:func:`claim_rules.combine_seeds`), and its verdict carries ``seeds`` and ``evidence``.

Results of a part are a JSON-able dict (see each part in :mod:`aerialftc.studies.report`); a
decision function takes the results of every part, keyed by part name, and returns a
:class:`Verdict`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from aerialftc.studies import claim_rules as _rules
from aerialftc.studies import claim_rules_ch6 as _rules_ch6
from aerialftc.studies.claim_rules import *  # noqa: F403 - every rule, re-exported (__all__)
from aerialftc.studies.claim_rules import (  # the rules the table names
    ENVELOPE_GAP_PP,
    ENVELOPE_TOTAL_PP,
    HALF_BAND,
    NO_CHATTER_RATIO,
    NOT_RUN,
    THESIS_IFAP_ORDER,
    Verdict,
    ch7_decider,
    decide_ch7_less_chattering,
    decide_control_effort,
    decide_envelope_arm,
    decide_envelope_arm_reactive,
    decide_envelope_gap,
    decide_envelope_total_loss,
    decide_fdd_structure,
    decide_fdd_training,
    decide_front_chatter,
    decide_front_growth,
    decide_front_size,
    decide_hypervolume,
    decide_ifap_halves,
    decide_ifap_order,
    decide_k1_chatter,
    decide_k1_error,
    decide_lowest_error,
    decide_noise_peaks,
    decide_sysid,
    decide_wall_time,
    decide_window_choice,
)
from aerialftc.studies.claim_rules_ch6 import *  # noqa: F403 - the Chapter 6 rules, re-exported
from aerialftc.studies.claim_rules_ch6 import ch6_decider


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
            return Verdict("part not run", NOT_RUN, seeds=(NOT_RUN,))
        return self.decide(results[self.part])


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
        "The algorithms' own work: each run replayed with every evaluation read from its store "
        "(no flight), MOPSO_i against MOGA_i; the wall time with the flights is an evidence row "
        "(the fast engine's per-generation batches favour NSGA-II's fewer generations); the "
        "thesis's cause (MOGA's feasible initial population) is not reproduced.",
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
        "`study ch6`, on the Pareto fronts (each front's minimum of the index): IAE_f of ISMC "
        "against CSMC, all six DoFs passive (6.3.1), Z active (6.4.1: 'no other significant "
        "differences'); the other integral SMCs are rows beyond the thesis; holds in k of N "
        "seeds.",
        "ch6",
        "tests/studies/test_ch6.py::test_integral_rule_compares_what_6_3_1_and_6_4_1_compare",
        ch6_decider("ch6-integral-iae-f"),
    ),
    Claim(
        "ch6-continuous-ifap",
        "6.3.1-6.3.2, 6.4.1-6.4.2",
        "The continuous reaching laws (tanh, saturation) reduce the chattering of their sgn "
        "counterparts: ISMC_h and ISMC_b that of the ISMC, AISMC_ph and AISMC_rh that of "
        "AISMC_p and AISMC_r.",
        "lower IFAP (Figs 6.9, 6.11, 6.12, 6.15, 6.17, 6.18)",
        "`study ch6`, on the fronts: IFAP, ISMC_h and ISMC_b vs ISMC (all DoFs), AISMC_ph vs "
        "AISMC_p and AISMC_rh vs AISMC_r (X, Z, roll, pitch, yaw passive, 6.3.2; all DoFs "
        "active, 6.4.2); evidence: the three reaching laws on ISMC's picked gains (Drake).",
        "ch6",
        "tests/studies/test_ch6.py::test_continuous_adaptive_and_active_rules_on_the_thesis_dofs",
        ch6_decider("ch6-continuous-ifap"),
    ),
    Claim(
        "ch6-adaptive-iaci",
        "6.3.2, 6.4.2",
        "For the Z, roll, pitch and yaw DoFs the adaptive controllers significantly reduce the "
        "control inputs of the ISMC (and AISMC_rh, AISMC_ph those of ISMC_h).",
        "lower IACI for Z, roll, pitch, yaw (Figs 6.10-6.12, 6.16-6.18)",
        "`study ch6`, on the fronts: IACI of Z, roll, pitch, yaw, AISMC_p and AISMC_r vs ISMC, "
        "AISMC_ph and AISMC_rh vs ISMC_h, passive and active.",
        "ch6",
        "tests/studies/test_ch6.py::test_continuous_adaptive_and_active_rules_on_the_thesis_dofs",
        ch6_decider("ch6-adaptive-iaci"),
    ),
    Claim(
        "ch6-active-iae-f",
        "6.5, 6.7",
        "With a perfect FDD the active FTCs reduce the error during the faulty portion of the "
        "trajectory better than the passive ones (AISMC_rh, AISMC_ph); in most instances they "
        "had better results.",
        "active lower IAE_f (Figs 6.20, 6.21)",
        "`study ch6`, on the fronts: IAE_f per DoF of AISMC_rh and AISMC_ph (6.5's two) with "
        "the perfect FDD against the same controller without FDD; the other eight SMCs are "
        "rows beyond the thesis.",
        "ch6",
        "tests/studies/test_ch6.py::test_claims_over_seeds_are_k_of_n_and_drake_is_evidence",
        ch6_decider("ch6-active-iae-f"),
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
    Claim(
        "envelope-total-loss",
        "8.2 (goal)",
        "Not a thesis claim but this tool's goal past the thesis (issue 28): with a perfect FDD "
        "and the switch to the reduced-attitude controller, every shipped vehicle (LARGE_AM, "
        "CRAZYFLIE, CRAZYFLIE_AM) survives hover faults of one rotor and of a diagonal pair up "
        "to within 3 percentage points of the yaw-free limit (the largest loss the rotors can "
        "hover with when yaw is given up; 100 % for rotors 1 and 4 of LARGE_AM, 48.2 % for "
        "CRAZYFLIE).",
        f"≤ {ENVELOPE_TOTAL_PP:g} pp below the yaw-free limit",
        "`study envelope am-hover-fault --reduced-attitude --diagonal-pairs --duration 30` "
        "(LARGE_AM, AISMC_ph of Table 6.4 until the switch), `study envelope cf-relaxed-hover "
        "--diagonal-pairs` (CRAZYFLIE, six-DoF AISMC_ph of Table 7.2) and `study envelope "
        "cfam-relaxed-hover --diagonal-pairs` (CRAZYFLIE_AM, six-DoF AISMC_p of Table 7.3): "
        "30 s hovers, perfect FDD, each rotor and diagonal pair, losses from 0 to 100 % "
        "(total); survived: within 0.5 m of the hover point from 3 s after the onset to the "
        "end, rotor speeds within their limits, and every smaller loss survived; against "
        "`aerialftc limit --yaw free`.",
        "envelope",
        "tests/studies/test_envelope.py::test_envelope_total_loss_rule",
        decide_envelope_total_loss,
    ),
)


_T7 = "tests/studies/test_ch7.py::test_claim_rules"
CH7_CLAIMS: tuple[Claim, ...] = (
    Claim(
        "ch7-ismc-h-chatter",
        "7.3.1",
        "The ISMC_h reduces the chattering of the ISMC (Crazyflie, firmware structure).",
        "less chattering (Figs 7.8-7.9)",
        "`study ch7`, 7.3.1 (R3 PWM fault, Table 7.2): IFAP of the pitch input (N·m, the DoF "
        "7.3.1 shows; an unreached surface scored on all frames, as tuning does), ISMC_h "
        "against ISMC; not run unless both fly past the fault.",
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
        ch7_decider("mellinger", "7.3.2"),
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
        ch7_decider("mellinger", "7.3.5"),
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
        ch7_decider("better", "7.3.3", "7.3.2"),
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
        ch7_decider("better", "7.3.5", "7.3.2"),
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
        ch7_decider("better", "7.3.3", "7.3.5"),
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
        ch7_decider("better", "7.4.2", "7.4.1"),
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
        ch7_decider("better", "7.4.4", "7.4.1"),
    ),
)


def all_claims() -> tuple[Claim, ...]:
    """Every claim the report decides, in report order; ids are unique."""
    claims = CLAIMS + ENVELOPE_CLAIMS + CH7_CLAIMS
    ids = [c.id for c in claims]
    if len(set(ids)) != len(ids):
        raise ValueError(f"duplicate claim ids: {sorted({i for i in ids if ids.count(i) > 1})}")
    return claims


def write_claims(out, part: str, results: dict, *, not_run_because: str | None = None) -> list:
    """``out/claims.json``: the claims of ``part`` decided on ``results`` (id, section,
    statement, thesis, measure, measured, status, seeds, evidence), as every study writes it;
    the rows are returned. ``not_run_because`` marks every claim not run, with that reason as
    its ``measured`` (a study that flew something other than what the claims are measured on).
    """
    import json
    from pathlib import Path

    rows = []
    for c in all_claims():
        if c.part != part:
            continue
        if not_run_because is None:
            v = c.verdict({part: results})
        else:
            v = Verdict(not_run_because, NOT_RUN)
        rows.append({"id": c.id, "section": c.section, "statement": c.statement,
                     "thesis": c.thesis, "measure": c.measure, "measured": v.measured,
                     "status": v.status, "seeds": list(v.seeds) or [v.status],
                     "evidence": [e.as_dict() for e in v.evidence]})  # fmt: skip
    (Path(out) / "claims.json").write_text(json.dumps(rows, indent=2) + "\n")
    return rows


def markdown_table(claims=None) -> str:
    """The claims table of docs/claims.md: id, section, the thesis's statement, how measured."""
    claims = all_claims() if claims is None else claims
    lines = ["| claim | section | thesis | measured by |", "|---|---|---|---|"]
    for c in claims:
        lines.append(f"| `{c.id}` | {c.section} | {c.statement} | {c.measure} |")
    return "\n".join(lines)


__all__ = [  # the rules of claim_rules, re-exported, and the table
    *_rules.__all__,
    *_rules_ch6.__all__,
    "write_claims",
    "CH7_CLAIMS",
    "CLAIMS",
    "Claim",
    "ENVELOPE_CLAIMS",
    "all_claims",
    "markdown_table",
]


if __name__ == "__main__":
    print(markdown_table())
