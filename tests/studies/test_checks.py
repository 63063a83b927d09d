"""Bad input of ``study``, ``report`` and ``limit``: one line on stderr, exit status 2, before
anything is computed, printed, flown or written (aerialftc.studies.checks and the commands'
argument checks)."""

from __future__ import annotations

import contextlib
import importlib.util
import io

import pytest

from aerialftc.cli import main
from aerialftc.vehicles import CRAZYFLIE, LARGE_AM

HAS_DASK = importlib.util.find_spec("dask") is not None
# with dask missing the scheduler check says so; with it, port 1 on this machine is unreachable
UNREACHABLE = "tcp://127.0.0.1:1"
SCHEDULER_ERROR = "cannot be reached" if HAS_DASK else "--scheduler needs dask[distributed]"
# a flight as short as a study allows, so that a check made after the flights (the bug) would
# still fail the test in seconds, not minutes
SHORT = ["--duration", "0.4", "--onsets", "0.2", "--losses", "0", "--rotors", "1", "--no-pairs"]


def _refused(argv, capsys, message: str) -> None:
    assert main(argv) == 2
    cap = capsys.readouterr()
    err = cap.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("aerialftc: error:"), cap.err
    assert message in err[0], err[0]
    assert cap.out == "", "printed before the error: " + cap.out[:200]


def test_limit_csv_under_a_file_is_refused_before_the_table(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    _refused(["limit", "CRAZYFLIE", "--csv", str(afile / "x.csv")], capsys, "which is a file")
    _refused(["limit", "CRAZYFLIE", "--csv", str(tmp_path)], capsys, "is a directory")


@pytest.mark.parametrize(
    "value, message",
    [
        ("1e308", "beyond CRAZYFLIE's four healthy rotors"),
        ("-1", "positive finite number"),
        ("0", "positive finite number"),
        ("nan", "positive finite number"),
        ("inf", "positive finite number"),
    ],
)
def test_limit_load_factor_out_of_range(value, message, capsys):
    _refused(["limit", "CRAZYFLIE", "--load-factor", value], capsys, message)


def test_load_factor_bound_is_full_speed_on_every_rotor():
    """(ω_max/ω_hover)² is the load factor of all four healthy rotors at ω_max: no vehicle flies
    beyond it (refused), and one with its centre of mass on the axis (the Crazyflie) flies up
    to it (accepted); an offset centre of mass (the LARGE_AM's stowed arm) needs some of the
    rotors below full speed for the moments, so its own limit lies a little below."""
    from aerialftc.studies.limit import check_load_factor
    from aerialftc.systems.feasibility import is_feasible

    for v in (CRAZYFLIE, LARGE_AM):
        top = (v.omega_max / v.hover_omega) ** 2
        below, above = top * (1 - 1e-6), top * (1 + 1e-6)
        check_load_factor([v], below)
        assert is_feasible(v, (1,), 0.0, load_factor=below) == (v is CRAZYFLIE)
        assert not is_feasible(v, (1,), 0.0, load_factor=above)
        with pytest.raises(ValueError, match="beyond"):
            check_load_factor([v], above)


def test_envelope_out_an_existing_file_is_refused_before_flying(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("keep me")
    argv = ["study", "envelope", "cf-hover-fault", *SHORT, "--quiet", "--out", str(afile)]
    _refused(argv, capsys, "is a file, not a directory")
    assert afile.read_text() == "keep me"


@pytest.mark.parametrize(
    "argv",
    [
        ["study", "envelope", "cf-hover-fault", *SHORT, "--quiet"],
        ["study", "ch6", "--quick", "--quiet"],
        ["report", "--quick", "--only", "envelope"],
    ],
)
def test_unreachable_scheduler_is_one_line_before_anything_runs(argv, tmp_path, capsys):
    out = tmp_path / "out"
    _refused([*argv, "--scheduler", UNREACHABLE, "--out", str(out)], capsys, SCHEDULER_ERROR)
    assert not out.exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["study", "ch7"],
        ["study", "ch6", "--quick"],
        ["study", "envelope", "cf-hover-fault", *SHORT],
        ["study", "chatter"],
        ["study", "controllers"],
        ["report", "--quick"],
    ],
)
def test_every_study_out_is_checked_before_it_runs(argv, tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("keep me")
    _refused([*argv, "--out", str(afile / "sub")], capsys, "which is a file")
    _refused([*argv, "--out", str(afile)], capsys, "is a file")
    _refused([*argv, "--out", ""], capsys, "--out is empty")  # never the default folder
    assert afile.read_text() == "keep me"


@pytest.mark.parametrize(
    "flag, value, message",
    [
        ("--rotors", "1.7", "'1.7' is not a rotor number 1..4"),
        ("--rotors", "1,1", "gives 1 twice"),
        ("--rotors", "0", "is not a rotor number"),
        ("--rotors", "", "--rotors is empty"),
        ("--losses", "", "--losses is empty"),
        ("--losses", " , ", "--losses is empty"),
        ("--losses", "0.1,,0.2", "has an empty item"),
        ("--losses", "0.1,0.10", "gives 0.1 twice"),
        ("--losses", "nan", "is not a finite number"),
        ("--losses", "abc", "could not convert"),
        ("--onsets", "", "--onsets is empty"),
        ("--onsets", "1,1", "gives 1.0 twice"),
        ("--fdd", "none,none", "gives 'none' twice"),
        ("--arm-posture", "scenario,scenario", "gives 'scenario' twice"),
    ],
)
def test_envelope_lists_refuse_what_they_would_fly_wrongly(flag, value, message, tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["study", "envelope", "cf-hover-fault", "--quiet", "--out", str(out), flag, value]
    _refused(argv, capsys, message)
    assert not out.exists()


def test_replay_html_that_cannot_be_written_is_one_line(tmp_path, capsys):
    """``replay --html`` under a file or at a directory: refused before the flight is loaded
    (the fuzz found both as tracebacks after the replay was recorded)."""
    afile = tmp_path / "afile"
    afile.write_text("x")
    run = tmp_path / "no-run"  # the --html check comes first: no flight is needed for it
    for html, message in ((afile / "r.html", "which is a file"), (tmp_path, "is a directory")):
        _refused(["replay", str(run), "--no-wait", "--html", str(html)], capsys, message)


def test_replay_window_outside_the_flight_is_one_line(tmp_path, capsys):
    """``replay --from/--to``: a non-finite time, or a window holding no sample of the flight,
    is refused in one line before Meshcat starts."""
    run = tmp_path / "run"
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["fly", "cf-hover-fault", "--duration", "0.1", "--engine", "fast",
                     "--quiet", "--out", str(run)]) == 0  # fmt: skip
    capsys.readouterr()
    for window, message in ((["--from", "nan"], "--from nan is not a finite time"),
                            (["--to", "inf"], "--to inf is not a finite time"),
                            (["--from", "5"], "holds no sample of the flight (0 to 0.1 s)"),
                            (["--from", "0.08", "--to", "0.02"], "holds no sample"),
                            (["--to", "-1"], "[-inf, -1] s holds no sample")):  # fmt: skip
        _refused(["replay", str(run), "--no-wait", *window], capsys, message)
