"""The thesis's pick rule: Ch 5.5 (error, control, chattering) and Ch 6.6 / 7.2.1 orders."""

import numpy as np
import pytest

from aerialftc.tuning.pareto import ORDER_CH5, ORDER_CH6, index_family, select

LABELS = ["IAE_n_X", "IAE_f_X", "IACI_X", "IFAP_X"]
FRONT = np.array(
    [
        [0.0, 0.0, 10.0, 10.0],  # best errors, worst control input and chattering
        [1.0, 1.0, 0.0, 6.0],  # low control input
        [1.0, 1.0, 6.0, 0.0],  # low chattering
        [10.0, 10.0, 0.0, 0.0],  # worst errors
        [2.0, 2.0, 3.0, 3.0],
    ]
)


def test_families_of_the_ch6_objectives():
    assert [index_family(n) for n in ("IAE", "IACI", "IFAP", "IFACO")] == [
        "error", "control", "chattering", "chattering",
    ]  # fmt: skip


def test_ch6_order_ranges_errors_then_chattering_then_picks_low_control_input():
    # keep 3 of 5 by the worse of IAE_n, IAE_f (normalised 0, 0.1, 0.1, 1, 0.2): rows 0, 1, 2
    # Ch 6.6: then 2 of 3 by IFAP (1, 0.6, 0): rows 2, 1; then the lowest IACI: row 1
    assert select(FRONT, LABELS, "thesis", keep=0.6, order=ORDER_CH6) == 1
    # Ch 5.5: then 2 of 3 by IACI (1, 0, 0.6): rows 1, 2; then the lowest IFAP: row 2
    assert select(FRONT, LABELS, "thesis", keep=0.6, order=ORDER_CH5) == 2
    assert select(FRONT, LABELS, "thesis", keep=0.6) == 2  # Ch 5.5 is the default
    # keep everything: the last stage alone decides
    assert select(FRONT, LABELS, "thesis", keep=1.0, order=ORDER_CH6) in (1, 3)
    assert FRONT[select(FRONT, LABELS, "thesis", keep=1.0, order=ORDER_CH6), 2] == 0.0


def test_a_family_without_objectives_is_skipped_and_a_bad_order_refused():
    cols = [0, 1, 3]  # no control-input index: errors, then the lowest IFAP
    assert select(FRONT[:, cols], [LABELS[c] for c in cols], "thesis", keep=0.6,
                  order=ORDER_CH6) == 2  # fmt: skip
    with pytest.raises(ValueError, match="order must name"):
        select(FRONT, LABELS, "thesis", order=("error", "control"))


def test_pick_writes_a_scenario_that_loads_with_alpha_max_at_infinity(tmp_path):
    """Plestan gains carry α_max = +inf ("no ceiling"), which a scenario file cannot hold: the
    picked file leaves it out and still resolves to the chosen gains."""
    import csv
    import json

    from aerialftc.scenario import load_scenario, resolve_gains
    from aerialftc.tuning.pareto import pick
    from aerialftc.tuning.problem import GainTuningProblem

    base = load_scenario("am-tuning").replace(controller="AISMC_p", gains={})
    problem = GainTuningProblem(base, "AISMC_p")
    x = problem.nominal
    (tmp_path / "scenario.toml").write_text(base.to_toml())
    (tmp_path / "run.json").write_text(json.dumps({"controller": "AISMC_p"}))
    with open(tmp_path / "front.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(problem.var_labels + problem.obj_labels)
        w.writerow([repr(float(v)) for v in (*x, *np.arange(problem.n_obj, dtype=float))])
    row, scenario, path = pick(tmp_path, out=tmp_path / "gains.toml", order=ORDER_CH6)
    assert row == 0 and np.all(np.isinf(scenario.gains["alpha_max"]))
    gains = resolve_gains(load_scenario(path))
    assert np.all(np.isinf(gains.alpha_max))
    np.testing.assert_array_equal(gains.alpha_i, x[-6:])  # α_i is the last tuned field
