"""Persistent, resumable tuning runs: reproducibility, kill -9 + resume, Dask, pick → fly."""

from __future__ import annotations

import csv
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from aerialftc.cli import main
from aerialftc.scenario import load_scenario
from aerialftc.systems.rotors import RotorFault
from aerialftc.tuning.pareto import read_front, select
from aerialftc.tuning.runner import EmptyFrontError, normalised_hypervolume, tune

POP, GENS, SEED = 4, 2, 3


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("scn") / "short.toml"
    s = load_scenario("quad-tuning")
    # uniform initial population, as the tune() calls below: the command line would otherwise
    # take the shipped [tuning] initial_spread
    table = {k: v for k, v in s.tuning.items() if k != "initial_spread"}
    path.write_text(s.replace(duration=0.5, tuning=table).to_toml())
    return path


@pytest.fixture(scope="module")
def reference(scenario_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "reference"
    return tune(str(scenario_file), pop=POP, gens=GENS, seed=SEED, out_dir=out, engine="drake")


def _count(db: Path) -> int:
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True) as con:
            return con.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0]
    except sqlite3.Error:
        return 0


def test_run_writes_its_directory(reference):
    out = reference.out_dir
    assert reference.n_eval == POP * GENS
    assert len(reference.F) >= 1 and reference.F.shape[1] == 18
    rows = list(csv.reader(open(out / "history.csv")))
    assert [int(r[0]) for r in rows[1:]] == [1, 2] and int(rows[-1][1]) == POP * GENS
    _, X, labels, F = read_front(out / "front.csv")
    np.testing.assert_array_equal(F, reference.F)  # repr floats round-trip exactly
    np.testing.assert_array_equal(X, reference.X)
    assert labels[0] == "IAE_X" and (out / "front.png").stat().st_size > 0


@pytest.mark.slow
def test_seed_reproduces_the_front_in_a_process_pool(reference, scenario_file, tmp_path):
    run = tune(
        str(scenario_file), pop=POP, gens=GENS, seed=SEED, out_dir=tmp_path / "r", workers=2,
        engine="drake",
    )  # fmt: skip
    np.testing.assert_array_equal(run.X, reference.X)
    np.testing.assert_array_equal(run.F, reference.F)


def test_kill_9_and_resume_lose_nothing(reference, scenario_file, tmp_path):
    """A fresh process with the same seed, killed and resumed, ends with the reference front."""
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "aerialftc.cli", "tune", str(scenario_file), "--pop", str(POP)]
    cmd += ["--gens", str(GENS), "--seed", str(SEED), "--out", str(out), "--quiet"]
    cmd += ["--engine", "drake"]  # one evaluation at a time, each stored as it finishes
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    # kill once the first generation is checkpointed and the second has stored an evaluation
    while not ((out / "checkpoint.pkl").exists() and _count(out / "evaluations.sqlite") > POP):
        assert proc.poll() is None, proc.stderr.read().decode()
        assert time.monotonic() < deadline
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    stored = _count(out / "evaluations.sqlite")
    total = _count(reference.out_dir / "evaluations.sqlite")  # distinct vectors of the run
    assert POP < stored < total
    run = tune(None, out_dir=out, resume=True)
    assert run.n_flown == total - stored  # no finished evaluation is flown again
    np.testing.assert_array_equal(run.X, reference.X)
    np.testing.assert_array_equal(run.F, reference.F)


@pytest.mark.slow
def test_dask_local_cluster_gives_the_same_front(reference, scenario_file, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True) as cluster:
        run = tune(
            str(scenario_file),
            pop=POP,
            gens=GENS,
            seed=SEED,
            out_dir=tmp_path / "dask",
            scheduler=cluster.scheduler_address,
            engine="drake",
        )
    np.testing.assert_array_equal(run.F, reference.F)


def test_pick_writes_gains_that_fly_accepts(reference, tmp_path):
    gains = tmp_path / "gains.toml"
    assert main(["pick", str(reference.out_dir), "--method", "thesis", "--out", str(gains)]) == 0
    chosen = load_scenario(gains)
    _, X, labels, F = read_front(reference.out_dir / "front.csv")
    row = select(F, labels, "thesis")
    assert chosen.controller == "ISMC_b"
    np.testing.assert_array_equal(chosen.gains["k1"], X[row, :6])  # field-major vector
    np.testing.assert_array_equal(chosen.gains["lam"], X[row, 24:30])
    fly = ["fly", str(gains), "--duration", "0.3", "--quiet", "--out", str(tmp_path / "fly")]
    assert main(fly) == 0


def test_selection_methods_on_a_known_front():
    labels = ["IAE_X", "ISCI_X", "IFAP_X"]
    F = np.array(
        [
            [0.0, 10.0, 10.0],  # best error, worst effort and chattering
            [1.0, 0.0, 5.0],
            [1.0, 5.0, 0.0],
            [10.0, 0.0, 0.0],  # worst error
            [2.0, 2.0, 2.0],
        ]
    )
    # thesis, keep 3 of 5 by error (rows 0, 1, 2), then 2 of 3 by control input (rows 1, 2),
    # then the lowest chattering: row 2
    assert select(F, labels, "thesis", keep=0.6) == 2
    # knee: closest to the ideal in normalised objectives, row 4 at (0.2, 0.2, 0.2)
    assert select(F, labels, "knee") == 4
    assert select(F, labels, "weighted", weights={"IAE": 100.0}) == 0
    with pytest.raises(ValueError, match="unknown objective"):
        select(F, labels, "weighted", weights={"IXX": 1.0})


def test_normalised_hypervolume_closed_form():
    # one point at (0.5, 0.5) of the unit box: (1.1 − 0.5)² / 1.1²
    hv = normalised_hypervolume([[0.5, 0.5]], [0.0, 0.0], [1.0, 1.0])
    assert hv == pytest.approx(0.36 / 1.21, rel=1e-12)
    # > 6 objectives: mean of the groups' hypervolumes
    hv8 = normalised_hypervolume(
        [[0.5] * 4 + [0.0] * 4], [0.0] * 8, [1.0] * 8, [[0, 1, 2, 3], [4, 5, 6, 7]]
    )
    assert hv8 == pytest.approx((0.6**4 / 1.1**4 + 1.0) / 2, rel=1e-12)


def test_bad_arguments_are_one_line_usage_errors(reference, scenario_file, tmp_path):
    assert main(["tune", str(scenario_file), "--pop", "0", "--out", str(tmp_path / "x")]) == 2
    assert main(["tune", str(scenario_file), "--out", str(reference.out_dir)]) == 2
    assert main(["tune", "--resume", str(tmp_path)]) == 2
    assert main(["pick", str(tmp_path)]) == 2
    bad = ["--checkpoint-every", "-1", "--out", str(tmp_path / "y")]
    assert main(["tune", str(scenario_file), *bad]) == 2


@pytest.mark.parametrize("name", ["mopso", "nsga2", "nsga3", "mopso-cd"])
def test_checkpoint_of_every_algorithm_resumes_identically(name):
    import pickle

    from pymoo.problems import get_problem
    from pymoo.termination import get_termination

    from aerialftc.tuning.runner import make_algorithm

    algo = make_algorithm(name, 6, 3)
    algo.setup(get_problem("dtlz2"), termination=get_termination("n_gen", 5), seed=2)
    algo.next()
    algo.next()
    copy = pickle.loads(pickle.dumps(algo))
    algo.next()
    copy.next()
    np.testing.assert_array_equal(copy.pop.get("X"), algo.pop.get("X"))
    np.testing.assert_array_equal(copy.opt.get("F"), algo.opt.get("F"))


def test_around_nominal_sampling_seeds_the_population():
    """The first member is the scenario's gains; the rest lie within the spread and the bounds."""
    from aerialftc.tuning.problem import GainTuningProblem
    from aerialftc.tuning.runner import AroundNominalSampling

    problem = GainTuningProblem("quad-tuning")
    X = AroundNominalSampling(2.0).do(problem, 50, random_state=np.random.default_rng(1)).get("X")
    x0 = problem.nominal
    np.testing.assert_allclose(X[0], x0)
    assert np.all(X >= problem.xl) and np.all(X <= problem.xu)
    ratio = X / x0
    assert np.all(ratio >= 0.5 - 1e-12) and np.all(ratio <= 2.0 + 1e-12)
    with pytest.raises(ValueError, match="spread"):
        AroundNominalSampling(0.5)


class _Stop(Exception):
    pass


def test_resume_replays_the_generations_after_a_sparse_checkpoint(scenario_file, tmp_path):
    """With checkpoints far apart, a run stopped after generation 2 of 3 holds the checkpoint of
    generation 1 only; the resume replays generation 2 from SQLite (fast engine, one commit per
    batch) and ends with the front of an uninterrupted run."""
    import pickle

    args = dict(pop=POP, gens=3, seed=SEED, engine="fast")
    whole = tune(str(scenario_file), out_dir=tmp_path / "whole", **args)
    out = tmp_path / "stopped"

    def stop_after_generation_2(line):
        if line.startswith("gen 2/"):
            raise _Stop

    with pytest.raises(_Stop):
        tune(str(scenario_file), out_dir=out, checkpoint_every_s=1e9, log=stop_after_generation_2,
             **args)  # fmt: skip
    assert pickle.loads((out / "checkpoint.pkl").read_bytes()).n_gen == 2  # after generation 1
    stored = _count(out / "evaluations.sqlite")
    total = _count(tmp_path / "whole" / "evaluations.sqlite")
    assert POP < stored < total
    run = tune(None, out_dir=out, resume=True)
    assert run.n_flown == total - stored  # generation 2 came from the store
    np.testing.assert_array_equal(run.X, whole.X)
    np.testing.assert_array_equal(run.F, whole.F)
    # generation, evaluations, hypervolume, front size as in the uninterrupted run
    assert [h[:4] for h in run.history] == [h[:4] for h in whole.history]
    assert [h[0] for h in run.history] == [1, 2, 3]
    with pytest.raises(ValueError, match="checkpoint_every_s"):
        tune(str(scenario_file), out_dir=tmp_path / "x", checkpoint_every_s=-1.0)


def _all_failing(tmp_path, tuning):
    """quad-tuning, 0.5 s, rotor 1 gone from t = 0: every flight diverges."""
    s = load_scenario("quad-tuning")
    path = tmp_path / "failing.toml"
    s = s.replace(duration=0.5, faults=(RotorFault(rotor=1, loss=0.99, t=0.0),), tuning=tuning)
    path.write_text(s.to_toml())
    return path


def test_tune_applies_the_tuning_table_and_an_all_failing_run_raises(tmp_path):
    table = {"objectives": ["IAE", "IFAP"], "pop": 3, "gens": 2, "seed": 5, "initial_spread": 2.0}
    out = tmp_path / "run"
    with pytest.raises(EmptyFrontError, match=r"no feasible gains in \d+ distinct .*diverged"):
        tune(str(_all_failing(tmp_path, table)), out_dir=out, engine="fast")
    settings = json.loads((out / "run.json").read_text())
    for key in ("pop", "gens", "seed", "initial_spread"):  # from [tuning], not the defaults
        assert settings[key] == table[key]
    assert settings["objectives"] == ["IAE", "IFAP"]
    rec = settings["record"]
    assert rec["evaluations"] == 3 * 2  # pop × gens
    assert rec["front_size"] == 0 and rec["hypervolume"] == 0.0
    assert rec["infeasible"] == rec["evaluations_stored"] == rec["statuses"]["diverged"]
    assert rec["flown"] == rec["evaluations_stored"]  # one call: every distinct vector flown
    assert (out / "front.csv").read_text().count("\n") == 1  # the header only
    # the command line: one line, exit 1
    code = main(["tune", str(_all_failing(tmp_path, table)), "--pop", "2", "--gens", "1",
                 "--out", str(tmp_path / "cli"), "--quiet"])  # fmt: skip
    assert code == 1


def test_run_json_carries_the_record(reference):
    rec = json.loads((reference.out_dir / "run.json").read_text())["record"]
    assert rec == reference.record
    assert rec["evaluations"] == POP * GENS and rec["front_size"] == len(reference.F)
    assert rec["flown"] + rec["from_store"] >= rec["evaluations_stored"]
    assert rec["evaluations_stored"] == _count(reference.out_dir / "evaluations.sqlite")
    assert rec["infeasible"] == sum(v for k, v in rec["statuses"].items() if k != "completed")
    last = list(csv.reader(open(reference.out_dir / "history.csv")))[-1]
    assert rec["hypervolume"] == float(last[2])
    assert 0 < rec["wall_time_s"] <= rec["wall_time_total_s"] + 1e-3
