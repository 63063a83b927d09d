"""`aerialftc bench`: the suite, the scoring and the files."""

from __future__ import annotations

import csv
import json
import math

import pytest

from aerialftc.cli import main
from aerialftc.studies.bench import (
    FAULT_KINDS,
    SHIPPED,
    bench_cases,
    bench_limit,
    case_scenario,
    engine_for,
    run_bench,
    score,
)
from aerialftc.systems.feasibility import feasibility_limit
from aerialftc.vehicles import vehicle_by_name


def test_the_suite():
    full, quick = bench_cases(), bench_cases(quick=True)
    # 4 nominal/wind/noise + 4 rotors x 6 kinds + losses 0.10 ... 0.60 by 0.05
    assert len(full) == 4 + 24 + 11
    # rotor 1 x 6 kinds + rotors 2-4 abrupt + losses 0.1 ... 0.6
    assert len(quick) == 4 + 6 + 3 + 6
    names = {c.name for c in full}
    for rotor in (1, 2, 3, 4):
        for kind in FAULT_KINDS:
            assert f"rotor{rotor}-{kind}" in names
    for c in full:
        s = case_scenario("ISMC_h", c)  # every case is a valid scenario
        assert s.duration == 12.0 and s.seed == 0 and s.vehicle.name == "LARGE_AM"
        assert all(f.t == 6.0 for f in s.faults)
    wind = case_scenario("ISMC_h", next(c for c in quick if c.name == "wind"))
    assert wind.wind.active and not case_scenario("ISMC_h", quick[0]).wind.active
    assert engine_for("AISMC_ph") == "fast" and engine_for("PID") == "drake"
    assert engine_for("mymod:make") == "drake"
    assert len(SHIPPED) == 12


def _row(group, survived, loss=None, status="completed", iae=1.0):
    return {"group": group, "survived": survived, "loss": loss, "status": status, "IAE_f": iae,
            "IACI": 2.0, "IFAP": 3.0, "saturation_fraction": 0.5, "wall_time_s": 1.0}  # fmt: skip


def test_score_closed_form():
    rows = [
        _row("nominal", True),
        _row("fault", True, iae=1.0),
        _row("fault", False, iae=3.0),  # completed but too far: in the means
        _row("fault", False, status="crashed", iae=100.0),  # not completed: not in the means
        *(
            _row("envelope", s, loss=L)
            for L, s in ((0.1, True), (0.2, True), (0.3, False), (0.4, True))
        ),  # fmt: skip
    ]
    s = score(rows)
    assert s["flights"] == 8 and s["survived"] == 5
    assert s["survival"] == pytest.approx(5 / 8, abs=0)
    assert s["largest_loss"] == 0.2  # 0.4 survived, but 0.3 did not
    assert s["IAE_f"] == pytest.approx(2.0, abs=1e-15)
    assert s["saturation"] == 0.5 and s["wall_time_s"] == 8.0
    assert score([_row("envelope", False, loss=0.1)])["largest_loss"] == 0.0


def test_limit_is_the_closed_form():
    """The hover limit of rotor 1 (yaw held) is feasibility_limit's on LARGE_AM at the
    suite's onset posture."""
    lim = bench_limit(quick=True)
    v = vehicle_by_name("LARGE_AM")
    assert 0.0 < lim["hover_held"] <= lim["hover_free"] <= 1.0  # yaw free: 3 rotors hover
    direct = feasibility_limit(v, (1,), yaw="held", arm_q=None).loss
    assert lim["hover_held"] == pytest.approx(direct, abs=0.02)


def test_bad_controllers_one_line(capsys, tmp_path):
    for name, message in (("NOPE", "is neither shipped"),
                          ("nomodule_xyz:make", "no module named 'nomodule_xyz'"),
                          ("tests.test_user_controller:wrong_state_size",
                           "input port 'state' has size 12, needs 21")):  # fmt: skip
        rc = main(["bench", name, "--quick", "--out", str(tmp_path / "b"), "--quiet"])
        err = capsys.readouterr().err
        assert rc == 2 and err.count("\n") == 1 and message in err, err
    assert main(["bench", "--no-shipped", "--out", str(tmp_path / "c")]) == 2
    assert "needs at least one CONTROLLER" in capsys.readouterr().err
    assert main(["bench", "ISMC_h", "--quick", "--out", ""]) == 2  # not the default folder
    assert "--out is empty" in capsys.readouterr().err


def test_quick_bench_writes_its_files(tmp_path):
    """ISMC_h alone (the fast engine) over the quick suite: it hovers, rides out the abrupt 30 %
    loss and every file agrees with the rows."""
    out = tmp_path / "bench"
    result = run_bench(["ISMC_h"], out, quick=True, shipped=False)
    rows = result["rows"]
    assert len(rows) == len(bench_cases(quick=True)) == 19
    by = {r["case"]: r for r in rows}
    assert by["hover"]["survived"] and by["hover"]["max_position_error"] < 0.05
    assert by["rotor1-abrupt"]["status"] == "completed"
    assert result["scores"]["ISMC_h"] == score(rows)
    with open(out / "bench.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert [r["case"] for r in table] == [r["case"] for r in rows]
    saved = json.loads((out / "bench.json").read_text())
    assert saved["scores"]["ISMC_h"]["survived"] == result["scores"]["ISMC_h"]["survived"]
    page = (out / "bench.html").read_text()
    assert "data:image/png;base64," in page and "http" not in page  # self-contained
    assert (out / "envelope.png").stat().st_size > 1000
    largest = result["scores"]["ISMC_h"]["largest_loss"]
    assert 0.0 <= largest <= 0.6 and math.isfinite(result["limit"]["hover_held"])
