"""The experiments of ``aerialftc report`` (:mod:`aerialftc.studies.report`), one :class:`Part`
each: its settings (what decides reuse) and the function that runs it into its folder.

Each part flies or tunes through the project's own studies and commands (sysid, ``study
chatter``, ``tune``, ``fdd eval``, ``fly``) and returns the results its claims
(:mod:`aerialftc.studies.claims`) are decided on, with the tables and figures of its section of
the page. ``quick`` settings are the smoke-run budgets.
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aerialftc.outputs import strict_json, write_json


@dataclass(frozen=True)
class Budget:
    """How a report runs: quick or full, and where its tuning evaluations go."""

    quick: bool = False
    workers: int = 1
    scheduler: str | None = None
    log: Callable[[str], None] = print


@dataclass(frozen=True)
class Part:
    """One experiment of the report.

    ``settings(quick)`` returns the JSON-able inputs that decide reuse; ``run(folder, settings,
    budget)`` writes the part's study folder and returns its results: a JSON-able dict read by
    the claims, with optional ``tables`` (``[{"title", "columns", "rows"}]``) and ``figures``
    (paths relative to the folder) for the page.
    """

    name: str
    chapter: str
    title: str
    settings: Callable[[bool], dict]
    run: Callable[[Path, dict, Budget], dict]


# -- helpers -------------------------------------------------------------------------------------
def _jsonable(x):
    """``x`` as strict JSON data: numpy as Python, non-finite numbers as None."""
    return strict_json(x)[0]


def _write_json(path: Path, data) -> None:
    write_json(path, _jsonable(data))


def _table(title: str, rows: list[dict], columns) -> dict:
    return {
        "title": title,
        "columns": list(columns),
        "rows": [[r.get(c) for c in columns] for r in rows],
    }


# -- Ch 2.6: system identification round trip ------------------------------------------------------
def _sysid_settings(quick: bool) -> dict:
    return {
        "vehicles": ["CRAZYFLIE", "CRAZYFLIE_AM"],
        "flight_s": 3.0 if quick else 8.0,
        "rotor_seed": 7,
        "flight_seed": 11,
    }


def _run_sysid(folder: Path, s: dict, budget: Budget) -> dict:
    from aerialftc.sysid.flight import fit_flight, plot_flight_fit, read_flight_log
    from aerialftc.sysid.generate import generate_flight_log, generate_rotor_log
    from aerialftc.sysid.rotor import fit_rotor, plot_rotor_fit, read_rotor_log
    from aerialftc.systems.reference_model import lumped_mass_properties
    from aerialftc.vehicles import vehicle_by_name

    params, rows, figures = {}, [], []
    for name in s["vehicles"]:
        v = vehicle_by_name(name)
        d = folder / name
        d.mkdir(parents=True, exist_ok=True)
        rlog = read_rotor_log(generate_rotor_log(v, d / "rotor.csv", seed=s["rotor_seed"]))
        rotor = fit_rotor(rlog)
        flog_path = generate_flight_log(v, d / "flight.csv", s["flight_seed"], s["flight_s"])
        flog = read_flight_log(flog_path)
        fit = fit_flight(flog, v.mass, v.l_f, rotor)
        (d / "rotor.json").write_text(json.dumps(rotor.to_json_dict(), indent=2) + "\n")
        (d / "flight.json").write_text(json.dumps(fit.to_json_dict(), indent=2) + "\n")
        plots = plot_rotor_fit(rotor, rlog, d) + plot_flight_fit(fit, flog, d)
        figures += [str(p.relative_to(folder)) for p in plots[:1]]
        _, _, I_S = lumped_mass_properties(v)  # the truth of an AM: the arm at rest (2.19-2.27)
        truth = {
            "T_c_up": v.T_c_up,
            "T_c_down": v.T_c_down,
            "k": v.k,
            "c_Q": v.c_Q,
            "I_xx": I_S[0, 0],
            "I_yy": I_S[1, 1],
            "I_zz": I_S[2, 2],
        }
        est = {
            "T_c_up": (rotor.T_c_up, rotor.T_c_up_ci),
            "T_c_down": (rotor.T_c_down, rotor.T_c_down_ci),
        }
        for j, (c, ci) in enumerate(zip(rotor.pwm_coeffs, rotor.pwm_coeffs_ci, strict=True)):
            key = f"pwm_a{len(rotor.pwm_coeffs) - 1 - j}"
            truth[key] = v.pwm_map.coeffs[j]
            est[key] = (c, ci)
        for key in ("k", "c_Q", "I_xx", "I_yy", "I_zz"):
            est[key] = (getattr(fit, key), getattr(fit, key + "_ci"))
        params[name] = {}
        for key, (value, ci) in est.items():
            p = {"true": float(truth[key]), "estimate": float(value), "ci": [float(c) for c in ci]}
            params[name][key] = p
            rows.append(
                {
                    "vehicle": name,
                    "parameter": key,
                    **p,
                    "error_%": 100 * abs(p["estimate"] - p["true"]) / abs(p["true"]),
                    "inside_ci": p["ci"][0] <= p["true"] <= p["ci"][1],
                }
            )
    for r in rows:
        r["ci"] = f"[{r['ci'][0]:.5g}, {r['ci'][1]:.5g}]"
    columns = ("vehicle", "parameter", "true", "estimate", "ci", "error_%", "inside_ci")
    return {
        "parameters": params,
        "tables": [_table("Identified against true parameters", rows, columns)],
        "figures": figures,
    }


# -- Ch 3.4.5 and Ch 4.5: the chattering studies ------------------------------------------------
def _chatter_settings(scenario: str, window_study: bool):
    def settings(quick: bool) -> dict:
        return {"scenario": scenario, "window_study": window_study}

    return settings


def _run_chatter(folder: Path, s: dict, budget: Budget) -> dict:
    from aerialftc.scenario import load_scenario
    from aerialftc.studies.chatter import INDEX_COLUMNS, claim_results, fly_study, write_study

    flights = fly_study(load_scenario(s["scenario"]))
    out = write_study(folder, flights, window_study=s["window_study"])
    res = claim_results(out, flights)  # a failed flight stays, with its status, and loses
    info = res["flights"]
    shown = ("controller", "status", "IAE", "ITAE", "IACI", "IFAP", "IAP", "IFAFA", "IAFA")
    figures = sorted(p.name for p in folder.glob("fig*.png"))
    return {
        **res,
        "tables": [
            _table("Pitch-DoF indices (actual U3)", out["rows"], shown),
            _table(
                "Error indices per span",
                out["error_rows"],
                ("controller", "span", "IAE", "ITAE", "ISE", "ITSE"),
            ),
            _table(
                "Flights",
                info,
                ("controller", "status", "wall_time_s", "max_abs_pitch_error", "max_abs_u"),
            ),
        ],
        "figures": figures,
        "all_columns": list(INDEX_COLUMNS),
    }


# -- Ch 5: MOPSO against NSGA-II (Table 5.4) -----------------------------------------------------
TABLE_5_4 = (  # label, algorithm, population, generations (Table 5.4)
    ("MOPSO_1", "mopso", 50, 120),
    ("MOPSO_2", "mopso", 50, 80),
    ("MOPSO_3", "mopso", 25, 120),
    ("MOPSO_4", "mopso", 25, 80),
    ("MOGA_1", "nsga2", 400, 15),
    ("MOGA_2", "nsga2", 400, 10),
    ("MOGA_3", "nsga2", 200, 15),
    ("MOGA_4", "nsga2", 200, 10),
    ("MOPSO-literal_1", "mopso-literal", 50, 120),  # [171]'s boundary rule beside the default
)
QUICK_LAYOUTS = (
    ("MOPSO_q", "mopso", 20, 10),
    ("MOGA_q", "nsga2", 40, 5),
    ("MOPSO-literal_q", "mopso-literal", 20, 10),
)


def _tuning_settings(quick: bool) -> dict:
    return {
        "scenario": "quad-tuning",
        "engine": "fast",
        "layouts": [list(x) for x in (QUICK_LAYOUTS if quick else TABLE_5_4)],
        "seeds": [0] if quick else [0, 1, 2],
    }


def _tuned_run(d: Path, scenario, algorithm, pop, gens, seed, engine, budget: Budget) -> dict:
    """The run directory ``d`` finished (tuned, resumed, or as found); its run.json record."""
    from aerialftc.tuning.runner import EmptyFrontError, tune

    settings = d / "run.json"
    if settings.is_file() and "record" in json.loads(settings.read_text()):
        return json.loads(settings.read_text())
    resume = settings.is_file()
    if not resume and d.exists():
        shutil.rmtree(d)  # a run that never wrote its settings: start again
    try:
        tune(
            scenario,
            algorithm=algorithm,
            pop=pop,
            gens=gens,
            seed=seed,
            out_dir=d,
            resume=resume,
            engine=engine,
            workers=budget.workers,
            scheduler=budget.scheduler,
        )
    except EmptyFrontError:
        pass  # a finished run with no feasible gains: its front is empty, the record says why
    return json.loads(settings.read_text())


def algorithm_time(run: Path) -> dict:
    """The algorithm's own work in run directory ``run``: the run replayed from scratch (same
    seed, no checkpoint) in a copy of it, every evaluation served from its store
    (``flown`` 0). ``algorithm_s`` is the sum of the replay's generation times (history.csv):
    the algorithm's step (sampling, selection, archive or non-dominated sorting, crowding)
    with one store read per evaluation instead of a flight, and the runner's per-generation
    front extraction and hypervolume; the call's set-up and the front's plot are left out
    (``replay_call_s`` is the whole call). Kept in ``run/algorithm_time.json`` (a finished run
    is measured once).

    ValueError if the replay flew anything or did not rebuild the same front (then its time
    would not be the algorithm's)."""
    from aerialftc.tuning.runner import EmptyFrontError, tune

    done = run / "algorithm_time.json"  # measured once per finished run
    if done.is_file():
        return json.loads(done.read_text())
    copy = run.parent / f".replay-{run.name}"
    if copy.exists():
        shutil.rmtree(copy)
    shutil.copytree(run, copy)
    try:
        (copy / "checkpoint.pkl").unlink(missing_ok=True)
        info = json.loads((copy / "run.json").read_text())
        front_size = info.pop("record")["front_size"]
        (copy / "run.json").write_text(json.dumps(info))
        try:
            record = tune(None, out_dir=copy, resume=True).record
        except EmptyFrontError as err:
            record = err.result.record
        if record["flown"] != 0 or record["front_size"] != front_size:
            raise ValueError(f"{run.name}: the replay flew {record['flown']} evaluations and "
                             f"rebuilt a front of {record['front_size']} (not {front_size})")
        import csv

        with open(copy / "history.csv", newline="") as fh:  # the replay's own generations
            generations_s = sum(float(r["wall_time_s"]) for r in csv.DictReader(fh))
        result = {"algorithm_s": round(generations_s, 3), "replay_call_s": record["wall_time_s"],
                  "replayed_front_size": front_size}  # fmt: skip
        write_json(done, result)
        return result
    finally:
        shutil.rmtree(copy, ignore_errors=True)


def _run_tuning(folder: Path, s: dict, budget: Budget) -> dict:
    from aerialftc.scenario import load_scenario
    from aerialftc.tuning.pareto import read_front
    from aerialftc.tuning.runner import normalised_hypervolume

    scenario = load_scenario(s["scenario"])
    load_s = None
    if s["engine"] == "fast":  # the kernels' one-off compile / load, charged to no run's time
        from aerialftc import engine

        t0 = time.perf_counter()
        engine.preload(scenario).join()
        load_s = time.perf_counter() - t0
    runs, fronts = [], []
    for label, algorithm, pop, gens in s["layouts"]:
        for seed in s["seeds"]:
            d = folder / f"{label}-seed{seed}"
            budget.log(f"  {label} seed {seed}: {algorithm} {pop} x {gens}")
            info = _tuned_run(d, scenario, algorithm, pop, gens, seed, s["engine"], budget)
            algo = algorithm_time(d)  # the algorithm's own work, no flight
            _, _, labels, F = read_front(d / "front.csv")
            fronts.append(F)
            rec = info["record"]
            runs.append(
                {
                    "layout": label,
                    "algorithm": algorithm,
                    "pop": pop,
                    "gens": gens,
                    "seed": seed,
                    "evaluations": rec["evaluations"],
                    "infeasible": rec["infeasible"],
                    "wall_time_s": rec["wall_time_total_s"],
                    "algorithm_s": algo["algorithm_s"],
                    "front_size": len(F),
                    "front_min_ifap": {
                        lab.split("_", 1)[1]: float(F[:, j].min()) if len(F) else None
                        for j, lab in enumerate(labels)
                        if lab.startswith("IFAP_")
                    },
                }
            )
    # one normalisation for every front, so that hypervolumes compare across runs
    n_obj = fronts[0].shape[1]
    allF = np.vstack(fronts)
    per_dof = len(scenario.tuning.get("objectives", ("IAE", "ISCI", "IFAP")))
    groups = [np.arange(k, k + per_dof) for k in range(0, n_obj, per_dof)]
    for r, F in zip(runs, fronts, strict=True):
        r["hypervolume"] = (
            normalised_hypervolume(F, allF.min(axis=0), allF.max(axis=0), groups=groups)
            if len(F)
            else 0.0
        )
    columns = (
        "layout",
        "algorithm",
        "pop",
        "gens",
        "seed",
        "evaluations",
        "infeasible",
        "wall_time_s",
        "algorithm_s",
        "front_size",
        "hypervolume",
    )
    title = ("Table 5.4 on this machine (wall_time_s: the run with its flights; algorithm_s: "
             "the run replayed with every evaluation read from its store, no flight)")
    if load_s is not None:
        title += f" (the fast engine's kernels compiled or loaded first, in {load_s:.0f} s)"
    return {
        "runs": runs,
        "engine_load_s": load_s,
        "tables": [_table(title, runs, columns)],
        "figures": [],
    }


# -- Ch 7.3.4: the neural FDD structures ---------------------------------------------------------
def _fdd_settings(quick: bool) -> dict:
    return {
        "scenario": "sample-mission",
        "train_flights": 6 if quick else 16,
        "test_flights": 4 if quick else 10,
        "duration": 4.0,
        "epochs": 20 if quick else 60,
        "networks": ["feedforward"] if quick else ["feedforward", "cascade"],
        "algorithms": ["lm", "br"],
    }


def _run_fdd(folder: Path, s: dict, budget: Budget) -> dict:
    from aerialftc.fdd import STRUCTURES, require_torch

    require_torch("the FDD part")
    from aerialftc.fdd import evaluate as ev
    from aerialftc.fdd.data import FddDataset
    from aerialftc.fdd.generate import generate_dataset
    from aerialftc.scenario import load_scenario

    base = load_scenario(s["scenario"])
    data = {}
    for which, n, seed in (("train", s["train_flights"], 1), ("test", s["test_flights"], 2)):
        path = folder / f"{which}.npz"
        if path.is_file():
            data[which] = FddDataset.load(path)
        else:
            data[which] = generate_dataset(
                base, n, seed=seed, duration=s["duration"], fault_free=max(1, n // 4)
            )
            data[which].save(path)
    cfg = ev.TrainConfig(epochs=s["epochs"])
    rows, _ = ev.compare(
        data["train"],
        data["test"],
        structures=STRUCTURES,
        networks=tuple(s["networks"]),
        algorithms=tuple(s["algorithms"]),
        config=cfg,
    )
    ev.write_csv(rows, folder / "fdd_eval.csv")
    columns = ("structure", "network", "training", "rmse", "delay_s", "false_alarm_rate")
    return {"rows": rows, "tables": [_table("Held-out FDD scores", rows, columns)], "figures": []}


# -- Ch 6.6: the farm survey -----------------------------------------------------------------------
def _farm_settings(quick: bool) -> dict:
    return {"scenario": "farm-coverage"}


def _run_farm(folder: Path, s: dict, budget: Budget) -> dict:
    from aerialftc.diagrams.flight import simulate
    from aerialftc.diagrams.missions import mission_metrics
    from aerialftc.diagrams.report import write_plots, write_summary
    from aerialftc.scenario import load_scenario

    scenario = load_scenario(s["scenario"])
    log = simulate(scenario)
    (folder / "scenario.toml").write_text(scenario.to_toml())
    log.save(folder / "log.npz")
    summary = write_summary(
        folder / "summary.json", log, scenario, **mission_metrics(log, scenario)
    )
    plots = write_plots(folder, log, scenario)
    keys = (
        "status",
        "sim_time_s",
        "wall_time_s",
        "real_time_factor",
        "coverage_fraction",
        "samples_collected",
        "samples_planned",
        "saturation_fraction",
    )
    row = {k: summary.get(k) for k in keys}
    return {
        "summary": {k: summary.get(k) for k in summary if k != "all_indices"},
        "tables": [
            _table(
                "farm-coverage (Table 6.4 gains, AISMC_ph, perfect FDD)",
                [row],
                [k for k in keys if k in summary],
            )
        ],
        "figures": [p.name for p in plots if "field" in p.name or "path" in p.name][:2],
    }


# -- Ch 6.3-6.5: the ten SMCs tuned, passive and active (study ch6) ------------------------------
QUICK_CH6_CONTROLLERS = ("CSMC", "ISMC", "ISMC_h", "AISMC_p", "AISMC_ph")


CH6_SEEDS = {False: 5, True: 2}  # independent tunings per controller: full, --quick


def _ch6_settings(quick: bool) -> dict:
    from aerialftc.controllers import CONTROLLER_NAMES
    from aerialftc.studies.ch6 import DEFAULT_SCENARIO

    return {
        "scenario": DEFAULT_SCENARIO,
        "controllers": list(QUICK_CH6_CONTROLLERS if quick else CONTROLLER_NAMES),
        "quick": quick,
        "seed": 0,
        "seeds": CH6_SEEDS[quick],
    }


def _run_ch6(folder: Path, s: dict, budget: Budget) -> dict:
    """``study ch6`` into ``folder/study`` (resumable on its own, seed by seed: an interrupted
    report resumes its tuning runs); the claims of part "ch6" are decided as the study's own
    claims are: on the Pareto fronts of every seed, "holds in k of N", with the Drake flights
    of the picked members and the same-gain reaching laws as evidence."""
    from aerialftc.frames import DOF_NAMES
    from aerialftc.studies.ch6 import StudySettings, claim_rows, run_study

    settings = StudySettings(
        scenario=s["scenario"], controllers=tuple(s["controllers"]), quick=s["quick"],
        seed=s["seed"], seeds=s.get("seeds", 1),
    )  # fmt: skip
    study = folder / "study"
    tables = run_study(
        settings, study, workers=budget.workers, scheduler=budget.scheduler, log=budget.log
    )
    comparison = tables["comparison"]
    runs = ("controller", "mode", "seed", "status", "front_size", "evaluations", "tune_wall_s",
            "max_rel_diff_engine")  # fmt: skip
    result_tables = [_table("Tuning runs and the Drake flight of each picked member", comparison,
                            [c for c in runs if any(c in r for r in comparison)])]  # fmt: skip
    if tables["reaching_laws"]:
        cols = ["mode", "seed_index", "controller", "reaching_law", "status"]
        cols += [f"IFAP_{d}" for d in DOF_NAMES]
        result_tables.append(_table("The reaching laws alone: ISMC's picked gains flown with "
                                    "sgn, tanh (ISMC_h) and sat (ISMC_b), lambda 0.3 (Drake)",
                                    tables["reaching_laws"], cols))  # fmt: skip
    for index in tables["objectives"]:
        cols = ["controller", "mode", "seed"] + [f"{index}_{d}" for d in DOF_NAMES]
        result_tables.append(_table(f"{index} per DoF (Drake flights of the picked gains)",
                                    comparison, cols))  # fmt: skip
    figures = [f"study/{p.name}" for p in sorted(study.glob("fig6_*.png"))]
    return {
        **tables["verdicts"],
        "claims": claim_rows(tables["verdicts"]),
        "tables": result_tables,
        "figures": figures,
    }


# -- issue 18: the fault envelope against the computed actuator limit -----------------------------
ENVELOPE_NEAR_LIMIT = tuple(round(0.01 * i, 2) for i in range(26, 39))  # 1 pp steps, 26–38 %


def _total_spec(key: str, quick: bool, fdds, quick_losses, losses) -> dict:
    """A reduced-attitude envelope study of the report (``key`` of ``CLAIM_STUDIES``): every
    rotor and the diagonal pairs (quick: rotors 1, 2), onset 9 s, the scenario's arm."""
    from aerialftc.studies.envelope import CLAIM_STUDIES

    return {**CLAIM_STUDIES[key], "fdd": list(fdds), "rotors": [1, 2] if quick else [1, 2, 3, 4],
            "losses": list(quick_losses if quick else losses), "onsets": [9.0],
            "postures": ["scenario"], "pairs": not quick, "diagonal": True}  # fmt: skip


def _envelope_settings(quick: bool) -> dict:
    from aerialftc.studies.envelope import CLAIM_STUDIES  # what the envelope claims name

    hover_losses = (0.0, 0.2) + ENVELOPE_NEAR_LIMIT
    return {
        "hover": {
            **CLAIM_STUDIES["hover"],
            "fdd": ["none", "perfect", "nn"],
            "rotors": [1, 2] if quick else [1, 2, 3, 4],
            "losses": list(hover_losses if quick else hover_losses + (0.45,)),
            "onsets": [9.0],
            "postures": ["scenario", "recovery", "reactive"],
            "pairs": not quick,
        },
        "mission": None if quick else {
            "scenario": "sample-mission",
            "controller": "AISMC_ph",
            "preset": "table6.4/AISMC_ph",
            "fdd": ["none", "perfect", "nn"],
            "rotors": [1, 2, 3, 4],
            "losses": [0.0, 0.1, 0.2, 0.25, *ENVELOPE_NEAR_LIMIT[:10], 0.4, 0.5],
            "onsets": [23.0],
            "postures": ["scenario", "reactive"],  # a held posture needs onsets after 32 s
            "pairs": False,
        },
        # issue 28: past the yaw-held limit with the reduced-attitude switch, to 100 % and on
        # the diagonal pairs, 30 s flights (envelope-total-loss)
        "total": _total_spec("total", quick, ["perfect"] if quick else ["perfect", "nn"],
                             [0.0, 0.3, 0.5, 1.0],
                             [0.0, 0.2, 0.3, *(round(0.35 + 0.05 * i, 2) for i in range(14))]),
        # the Crazyflies in the six-DoF structure, as shipped (perfect FDD: the shipped neural
        # FDDs were trained in the firmware structure and refuse this one); the losses step
        # finer near each yaw-free limit (CRAZYFLIE 48.2 %; CRAZYFLIE_AM 13.8 %, 14.9 %)
        "total_cf": _total_spec("total_cf", quick, ["perfect"], [0.0, 0.2, 0.455, 1.0],
                                [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.44, 0.45,
                                 0.455, 0.46, 0.47, 0.48, 0.5, 1.0]),
        "total_cfam": _total_spec("total_cfam", quick, ["perfect"], [0.0, 0.06, 0.135, 1.0],
                                  [0.0, 0.02, 0.04, 0.05, 0.055, 0.06, 0.065, 0.07, 0.08, 0.1,
                                   0.12, 0.13, 0.135, 0.14, 0.145, 0.15, 0.2, 1.0]),
    }  # fmt: skip


def _run_envelope(folder: Path, s: dict, budget: Budget) -> dict:
    from aerialftc.scenario import load_scenario
    from aerialftc.studies.envelope import envelope_cases, run_study, study_scenario

    results, tables, figures = {}, [], []
    columns = ("fdd", "posture", "rotors", "kind", "survived_up_to", "first_failed",
               "limit_hover_yaw_held", "limit_yaw_held", "limit_hover_yaw_free", "gap_hover_pp",
               "gap_pp")  # fmt: skip
    for key in ("hover", "mission", "total", "total_cf", "total_cfam"):
        spec = s.get(key)
        if spec is None:
            continue
        scenario = study_scenario(
            load_scenario(spec["scenario"]),
            controller=spec.get("controller"),
            preset=spec.get("preset"),
            duration=spec.get("duration"),
            reduced_attitude=spec.get("reduced_attitude", False),
        )
        cases = envelope_cases(spec["fdd"], spec["rotors"], spec["losses"], spec["onsets"],
                               pairs=spec["pairs"], postures=spec["postures"])  # fmt: skip
        if spec.get("diagonal"):  # of the pairs, 1+3 and 2+4 only
            cases = [c for c in cases if len(c.rotors) == 1 or c.rotors in ((1, 3), (2, 4))]
        budget.log(f"  {spec['scenario']}: {len(cases)} flights")
        summary = run_study(scenario, cases, folder / key, workers=budget.workers,
                            scheduler=budget.scheduler)  # fmt: skip
        summary.pop("rows")
        figures += [f"{key}/{name}" for name in summary.pop("figures")]
        results[key] = summary
        tables.append(_table(
            f"{spec['scenario']} ({scenario.controller}): survival against the computed limit "
            f"({summary['flights']} flights, {summary['wall_time_s']:.0f} s, "
            f"{summary['flight_wall_time_per_flight_s']:.2f} s per flight, "
            f"{'/'.join(summary['engines'])} engine)",
            summary["boundaries"], columns))  # fmt: skip
    from aerialftc.studies.limit import fault_sets, limit_rows
    from aerialftc.vehicles import VEHICLES

    limits = limit_rows(list(VEHICLES.values()), fault_sets())
    for level in ("pwm",):  # the Ch 7.3 firmware fault, for the Crazyflies
        for row, pwm in zip(limits, limit_rows(list(VEHICLES.values()), fault_sets(),
                                               level=level), strict=True):  # fmt: skip
            row[f"{level}_loss_yaw_held"] = pwm[f"{level}_loss_yaw_held"]
    tables.insert(0, _table(
        "The computed limit: the largest loss of one rotor still flyable in hover (aerialftc "
        "limit; speed loss eq 2.48, PWM loss the Ch 7.3 fault)", limits,
        ("vehicle", "rotors", "hover_speed_fraction", "speed_loss_yaw_held",
         "speed_loss_yaw_free", "thrust_loss_yaw_held", "pwm_loss_yaw_held")))  # fmt: skip
    return {**results, "limits": limits, "tables": tables, "figures": figures}


# -- Ch 7: the Crazyflie and the Crazyflie AM in the firmware structure ---------------------------
CH7_QUICK = {"duration": 10.0, "t_fault": 6.0, "controllers": ["ISMC", "ISMC_h", "AISMC_p",
                                                             "Mellinger"]}  # fmt: skip


def _ch7_settings(quick: bool) -> dict:
    import hashlib

    from aerialftc.fdd.system import shipped_model_path

    models = {}  # the neural FDDs flown: a retrained model reruns the part
    for vehicle in ("CRAZYFLIE", "CRAZYFLIE_AM"):
        path = shipped_model_path(vehicle)
        models[vehicle] = hashlib.sha256(path.read_bytes()).hexdigest()[:16] if path.is_file() \
            else None  # fmt: skip
    base = {"sets": ["thesis"], "duration": None, "t_fault": None, "controllers": None}
    return {**base, **(CH7_QUICK if quick else {}), "fdd_models": models}


def _run_ch7(folder: Path, s: dict, budget: Budget) -> dict:
    from aerialftc.studies.ch7 import ch7_claims, run_ch7
    from aerialftc.studies.claims import ch7_position_error

    rows = run_ch7(folder, tuple(s["sets"]), workers=budget.workers, duration=s["duration"],
                   t_fault=s["t_fault"], controllers=s["controllers"],
                   progress=False)  # fmt: skip
    shown = []
    for r in rows:
        shown.append({**r, "max_position_error_m": ch7_position_error(r),
                      "max_yaw_error_rad": r.get("max_e_f_yaw")})  # fmt: skip
    columns = ("experiment", "vehicle", "controller", "fdd", "rotor", "status",
               "max_position_error_m", "max_yaw_error_rad", "wall_time_s")  # fmt: skip
    figures = sorted(p.name for p in folder.glob("*_errors.png"))
    figures += sorted(p.name for p in folder.glob("*_fdd.png"))
    return {
        "rows": rows,
        "claims": ch7_claims(rows),
        "tables": [
            _table(
                "Hover with a PWM fault, firmware structure (largest error after the fault)",
                shown,
                columns,
            )
        ],  # fmt: skip
        "figures": figures,
    }


# -- the report's parts, in report order ------------------------------------------------------
PARTS: tuple[Part, ...] = (
    Part("ch2-sysid", "2.6", "System identification round trip", _sysid_settings, _run_sysid),
    Part(
        "ch3-pitch-step",
        "3.4.5",
        "Pitch step with k1 = 0 (Table 3.1)",
        _chatter_settings("pitch-step", False),
        _run_chatter,
    ),
    Part(
        "ch4-chatter",
        "4.5",
        "Chattering indices and the window study (Table 4.1)",
        _chatter_settings("pitch-chatter", True),
        _run_chatter,
    ),
    Part(
        "ch5-tuning", "5.4-5.5", "MOPSO against NSGA-II (Table 5.4)", _tuning_settings, _run_tuning
    ),
    Part("fdd", "7.3.4", "Neural FDD structures, networks and training", _fdd_settings, _run_fdd),
    Part(
        "ch6", "6.3-6.5", "The ten SMCs tuned by MOPSO, passive and active", _ch6_settings, _run_ch6
    ),
    Part("ch6-farm", "6.6", "Farm coverage and plant samples", _farm_settings, _run_farm),
    Part(
        "envelope",
        "8.2",
        "The fault envelope against the actuator limit (issue 18)",
        _envelope_settings,
        _run_envelope,
    ),  # fmt: skip
    Part(
        "ch7",
        "7.3-7.4",
        "The Crazyflie and the Crazyflie AM (firmware structure, Figs 7.2-7.3)",
        _ch7_settings,
        _run_ch7,
    ),  # fmt: skip
)
PART_NAMES = tuple(p.name for p in PARTS)
