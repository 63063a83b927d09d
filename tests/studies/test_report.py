"""``aerialftc report``: a real part run, reused on a rerun, redone when its inputs change; the
page and the command line."""

import json
import shutil
import subprocess

import pytest

from aerialftc.cli import main
from aerialftc.studies import report as rp
from aerialftc.studies.claims import HOLDS, NOT_RUN, all_claims
from aerialftc.studies.report_parts import Part


@pytest.fixture(scope="module")
def sysid_report(tmp_path_factory):
    """The Ch 2.6 part of a quick report (simulated logs of two vehicles, both fits)."""
    out = tmp_path_factory.mktemp("report")
    lines = []
    report = rp.run_report(out, quick=True, only=["ch2-sysid"], log=lines.append)
    return out, report, lines


def test_part_runs_and_decides_its_claim(sysid_report):
    out, report, _ = sysid_report
    assert report["parts"]["ch2-sysid"]["status"] == "done"
    verdict = {c["id"]: c for c in report["claims"]}
    sysid = verdict["ch2-sysid-roundtrip"]
    assert sysid["verdict"] == HOLDS, sysid["measured"]  # the model's own logs: truth in every CI
    others = [c for c in report["claims"] if c["part"] != "ch2-sysid"]
    assert others and all(c["verdict"] == NOT_RUN for c in others)
    assert len(report["claims"]) == len(all_claims())
    rec = json.loads((out / "ch2-sysid" / "part.json").read_text())
    params = rec["results"]["parameters"]
    assert set(params) == {"CRAZYFLIE", "CRAZYFLIE_AM"}
    k = params["CRAZYFLIE"]["k"]
    assert k["estimate"] == pytest.approx(k["true"], rel=0.02)
    json.loads((out / "report.json").read_text())  # strict JSON


def test_page_and_markdown(sysid_report):
    out, report, _ = sysid_report
    page = (out / "report.html").read_text()
    assert page.index('id="claims-table"') < page.index('id="ch2-sysid"')  # claims first
    assert "Quick run" in page
    assert "data:image/png;base64," in page  # figures embedded: one file
    assert "ch2-sysid/" in page  # evidence link
    md = (out / "report.md").read_text()
    assert "| claim | section | thesis | measured | verdict | seeds | evidence |" in md
    assert md.count("\n| ") >= len(all_claims())


def test_rerun_reuses_and_changed_inputs_rerun(sysid_report, tmp_path):
    out, _, _ = sysid_report
    copy = tmp_path / "r"
    shutil.copytree(out, copy)
    lines = []
    again = rp.run_report(copy, quick=True, only=["ch2-sysid"], log=lines.append)
    assert lines[0] == "ch2-sysid: reused (inputs unchanged)"
    # the page of a resumed report gives what the reused parts took, not only this run's time
    took = json.loads((copy / "ch2-sysid" / "part.json").read_text())["wall_time_s"]
    assert again["parts_wall_time_s"] == pytest.approx(took, rel=1e-12)
    assert took > again["wall_time_s"] + 1.0  # the part flew seconds; reusing it took less
    assert f"the parts took {took:.0f} s in all" in (copy / "report.md").read_text()
    # an interrupted part (its record left "running", the same inputs) runs again in its
    # folder, which is kept: the interruption is a real one, raised from the report's own log
    fresh = tmp_path / "interrupted"

    def interrupt(line):
        if line.startswith("ch2-sysid: System identification"):
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        rp.run_report(fresh, quick=True, only=["ch2-sysid"], log=interrupt)
    assert json.loads((fresh / "ch2-sysid" / "part.json").read_text())["status"] == "running"
    (fresh / "ch2-sysid" / "kept.txt").write_text("from the interrupted run")
    lines = []
    rp.run_report(fresh, quick=True, only=["ch2-sysid"], log=lines.append)
    assert lines[0].startswith("ch2-sysid: System identification")
    assert (fresh / "ch2-sysid" / "kept.txt").is_file()  # same inputs: the folder was kept
    quick = json.loads((fresh / "ch2-sysid" / "part.json").read_text())
    assert quick["status"] == "done" and quick["settings"]["flight_s"] == 3.0
    # changed inputs (the full budget: 8 s flight logs instead of 3 s) empty the folder and
    # run the part again on them
    lines = []
    full = rp.run_report(fresh, quick=False, only=["ch2-sysid"], log=lines.append)
    assert lines[0].startswith("ch2-sysid: System identification")
    assert not (fresh / "ch2-sysid" / "kept.txt").exists()
    rec = json.loads((fresh / "ch2-sysid" / "part.json").read_text())
    assert rec["status"] == "done" and rec["settings"]["flight_s"] == 8.0
    assert rec["digest"] != quick["digest"] and full["parts"]["ch2-sysid"]["status"] == "done"


def test_failed_part_is_recorded_and_others_go_on(tmp_path, monkeypatch):
    def broken(folder, settings, budget):
        raise RuntimeError("flight diverged at 1.2 s")

    parts = tuple(
        Part(p.name, p.chapter, p.title, p.settings, broken) if p.name == "ch6-farm" else p
        for p in rp.PARTS
    )
    monkeypatch.setattr(rp, "PARTS", parts)
    report = rp.run_report(tmp_path, quick=True, only=["ch6-farm"], log=lambda s: None)
    assert report["parts"]["ch6-farm"]["status"] == "failed"
    assert report["parts"]["ch6-farm"]["error"] == "RuntimeError: flight diverged at 1.2 s"
    assert (tmp_path / "ch6-farm" / "error.txt").is_file()
    assert "flight diverged" in (tmp_path / "report.html").read_text()


@pytest.mark.parametrize(
    "args, words",
    [
        (["--only", "ch9"], "unknown part"),
        (["--workers", "0"], "--workers"),
    ],
)
def test_bad_arguments_exit_2(tmp_path, capsys, args, words):
    assert main(["report", "--out", str(tmp_path / "r"), "--quick", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("aerialftc: error:") and words in err and "\n" not in err


def test_out_that_is_a_file_exits_2(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["report", "--out", str(f), "--only", "ch2-sysid"]) == 2


@pytest.mark.slow
def test_quick_report_in_a_browser(tmp_path):
    """The whole quick report, then headless Chromium shows the claims table and a figure."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("chromium is not installed (apt-get install -y chromium)")
    out = tmp_path / "report"
    assert main(["report", "--out", str(out), "--quick"]) in (0, 1)
    report = json.loads((out / "report.json").read_text())
    assert all(p["status"] == "done" for p in report["parts"].values()), report["parts"]
    shot = tmp_path / "shot.png"
    subprocess.run(
        [
            chromium,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            f"--screenshot={shot}",
            "--window-size=1200,12000",
            (out / "report.html").as_uri(),
        ],
        check=True,
        timeout=120,
        capture_output=True,
    )
    from matplotlib.image import imread

    img = imread(shot)
    assert img.shape[0] == 12000
    rgb = (img[..., :3] * 255).round()

    def count(colour, rows=slice(None)):
        return int((abs(rgb[rows] - colour).max(axis=-1) <= 2).sum())

    # the claims table comes first: its verdict cells are coloured (holds green, fails red)
    top = slice(0, 3000)
    assert count((204, 255, 204), top) + count((255, 204, 204), top) > 500
    # at least one figure is drawn: matplotlib's first line colour (#1f77b4) on the page
    assert count((31, 119, 180)) > 500


def test_tuning_part_small_budget(tmp_path):
    """The Table 5.4 part with tiny layouts: fronts read back, one hypervolume normalisation
    for all runs, and a second call reuses the finished runs (nothing flown again)."""
    from aerialftc.studies.report_parts import Budget, _run_tuning

    s = {
        "scenario": "quad-tuning",
        "engine": "fast",
        "layouts": [["MOPSO_t", "mopso", 6, 3], ["MOGA_t", "nsga2", 6, 3]],
        "seeds": [0],
    }
    res = rp._jsonable(_run_tuning(tmp_path, s, Budget(log=lambda line: None)))
    assert [r["layout"] for r in res["runs"]] == ["MOPSO_t", "MOGA_t"]
    assert res["engine_load_s"] >= 0.0  # the kernels loaded before the first timed run
    for r in res["runs"]:
        assert r["evaluations"] == 18
        front = (tmp_path / f"{r['layout']}-seed0" / "front.csv").read_text().splitlines()
        assert r["front_size"] == len(front) - 1
        assert 0.0 <= r["hypervolume"] <= 1.0
        # the algorithm's own work: the run replayed from its store, no flight, far cheaper
        assert 0.0 < r["algorithm_s"] < r["wall_time_s"]
    assert not list(tmp_path.glob(".replay-*"))  # the replay's copies are gone
    mtime = (tmp_path / "MOPSO_t-seed0" / "run.json").stat().st_mtime_ns
    again = rp._jsonable(_run_tuning(tmp_path, s, Budget(log=lambda line: None)))
    assert again["runs"] == res["runs"]
    assert (tmp_path / "MOPSO_t-seed0" / "run.json").stat().st_mtime_ns == mtime
