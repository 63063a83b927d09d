"""The fault envelope flown against the actuator limit: ``aerialftc study envelope``.

``aerialftc study envelope SCENARIO`` flies a grid of faults and compares the flown survival
boundary with the limit (:func:`run_study`; the report's "envelope" part runs it). This module
holds the cases, the scenario each flies, the computed limits of each and the flights; the
results (boundaries, files, heatmaps) are :mod:`aerialftc.studies.envelope_tables` and the
limit table (``aerialftc limit``) :mod:`aerialftc.studies.limit`. Both are re-exported here.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass

from aerialftc.studies.envelope_tables import (
    ENVELOPE_COLUMNS,
    POSTURES,
    boundary_rows,
    envelope_groups,
    first_failure,
    format_boundaries,
    read_rows,
    survival_boundary,
    write_envelope,
)
from aerialftc.studies.limit import (
    add_limit_parser,
    cmd_limit,
    fault_sets,
    format_limit_table,
    limit_rows,
    pair_kind,
)
from aerialftc.systems.feasibility import YAW_MODES, centre_of_mass, feasibility_limit

DEFAULT_LOSSES = tuple(round(0.05 * i, 2) for i in range(13))  # 0 … 60 %
POSITION_ERROR_LIMIT = 0.2  # m: a flight that completes farther than this from its path failed
# issue 28's rule with the reduced-attitude switch (--reduced-attitude): from SETTLE_TIME after
# the onset to the end the position stays within SETTLED_ERROR_LIMIT of the reference, and
# every rotor speed stays within its limits; a loss of 1 (100 %) is the fault kind "total"
SETTLE_TIME = 3.0  # s
SETTLED_ERROR_LIMIT = 0.5  # m
REACTIVE = "reactive"  # the arm moved to the recovery posture when the FDD reports the loss
# the study's trigger: the FDD reports a loss larger than the thesis's own 10 % fault (Ch 6)
RECOVERY_THRESHOLD = 0.9


@dataclass(frozen=True)
class EnvelopeCase:
    """One flight of the study: the same speed loss (eq 2.48) on ``rotors`` from ``onset``,
    with the arm as the scenario moves it (``posture = "scenario"``), held at a posture from
    before the onset: ``"stowed"``, ``"recovery"`` (:func:`recovery_posture` of ``rotors``) or
    joint angles ``"q1;q2"`` (rad), or ``"reactive"``: as the scenario moves it until the FDD
    reports a rotor's estimate below ``recovery_threshold``, then moved over
    ``recovery_time`` s to the recovery posture of the rotors it reports
    (:mod:`aerialftc.systems.arm_recovery`; with the FDD ``none`` nothing triggers it, so
    :func:`envelope_cases` leaves that pairing out)."""

    fdd: str
    rotors: tuple[int, ...]
    loss: float
    onset: float
    posture: str = "scenario"
    recovery_threshold: float = RECOVERY_THRESHOLD
    recovery_time: float = 1.5  # s, ArmRecoverySpec's default


def envelope_cases(
    fdds,
    rotors,
    losses,
    onsets,
    *,
    pairs=True,
    postures=("scenario",),
    recovery_threshold=RECOVERY_THRESHOLD,
    recovery_time=1.5,
):
    """Every single rotor × loss × onset, and (``pairs``) every pair × loss at the first
    onset, for each FDD mode and arm posture (``"reactive"`` with an FDD only, triggered at
    ``recovery_threshold``, moving over ``recovery_time`` s)."""
    cases = []
    rec = {"recovery_threshold": float(recovery_threshold), "recovery_time": float(recovery_time)}
    for fdd in fdds:
        for posture in postures:
            if posture == REACTIVE and fdd == "none":
                continue
            for r in rotors:
                for onset in onsets:
                    cases += [EnvelopeCase(fdd, (r,), float(L), float(onset), posture, **rec)
                              for L in losses]  # fmt: skip
            if pairs:
                for pair in itertools.combinations((1, 2, 3, 4), 2):
                    cases += [EnvelopeCase(fdd, pair, float(L), float(onsets[0]), posture, **rec)
                              for L in losses]  # fmt: skip
    return cases


def posture_angles(scenario, rotors, posture: str):
    """Joint angles (ndarray) of a held ``posture`` for faults on ``rotors``."""
    import numpy as np

    from aerialftc.systems.feasibility import recovery_posture

    arm = scenario.vehicle.arm
    if arm is None:
        raise ValueError(f"an arm posture needs a vehicle with an arm, not {scenario.vehicle.name}")
    if posture == "stowed":
        return np.asarray(arm.stowed, dtype=float)
    if posture in ("recovery", REACTIVE):  # reactive: where the move ends
        return recovery_posture(scenario.vehicle, rotors)[0]
    try:
        q = np.array([float(x) for x in posture.split(";")])
    except ValueError:
        raise ValueError(f"arm posture {posture!r}: give {', '.join(POSTURES)} or joint angles "
                         "q1;q2 (rad)") from None  # fmt: skip
    centre_of_mass(scenario.vehicle, q)  # checks the count, finiteness and joint limits
    return q


def hold_posture(scenario, q):
    """``scenario`` with its arm cycles replaced by one that extends to ``q`` over the first
    two thirds of the flight (min snap) and holds it to the end: the flight's last third sees
    the posture held. Every fault must start after the extension (checked by the caller)."""
    from aerialftc.scenario import ArmCycle

    d = scenario.duration / 0.6  # extend 40 % of d = 2/3 of the flight, hold 20 % = the rest
    mission = dataclasses.replace(scenario.mission, arm_target=tuple(float(x) for x in q),
                                  arm_cycles=(ArmCycle(0.0, d),), ee_target=())  # fmt: skip
    return scenario.replace(mission=mission)


def held_from(scenario) -> float:
    """The time from which :func:`hold_posture` holds the posture (s)."""
    return 0.4 * scenario.duration / 0.6


def case_scenario(scenario, case: EnvelopeCase):
    """The scenario flown for ``case`` (its faults replaced; its arm held at the posture)."""
    from aerialftc.systems.faults import RotorFault

    faults = tuple(RotorFault(r, case.loss, case.onset) if case.loss < 1.0
                   else RotorFault(r, 0.0, case.onset, kind="total")
                   for r in case.rotors if case.loss > 0)  # fmt: skip
    s = scenario.replace(faults=faults, fdd=case.fdd)
    if case.posture == REACTIVE:
        from aerialftc.systems.arm_recovery import ArmRecoverySpec

        if scenario.vehicle.arm is None:
            raise ValueError(f"--arm-posture reactive needs a vehicle with an arm, not "
                             f"{scenario.vehicle.name}")  # fmt: skip
        spec = ArmRecoverySpec(case.recovery_threshold, case.recovery_time)
        return s.replace(arm_recovery=spec)
    if case.posture != "scenario":
        if case.onset < held_from(scenario) - 1e-9:
            raise ValueError(f"a held arm posture needs onsets after {held_from(scenario):g} s "
                             f"(two thirds of the flight), got {case.onset:g} s")  # fmt: skip
        q = posture_angles(scenario, case.rotors, case.posture)
        s = hold_posture(s, q)
        if s.reduced_attitude:  # the switch's thresholds and the hover: the held posture's
            s = s.replace(ftc_arm_posture=tuple(float(x) for x in q))
    return s


def arm_posture_at(scenario, t: float):
    """The arm's joint-space reference at time ``t`` (stowed outside its cycles); None when
    the vehicle has no arm or the mission moves it in task space (CLIK) at ``t``."""
    import numpy as np

    from aerialftc.schedules import arm_windows

    arm = scenario.vehicle.arm
    if arm is None:
        return None
    for t0, motion in arm_windows(scenario):
        if t0 <= t < t0 + motion.duration:
            return None if motion.space != "joint" else np.asarray(motion.evaluate(t - t0)[0])
    return np.asarray(arm.stowed, dtype=float)


def fault_level(scenario) -> str:
    """What a scenario's fault loss removes: the desired PWM in the Crazyflie firmware
    structure (Ch 7.3), else rotor speed (eq 2.48)."""
    return "pwm" if scenario.structure == "crazyflie" else "speed"


def mean_drag(scenario, velocities):
    """The mean wind's drag (N, world frame, one row per velocity) on the vehicle flying level
    at ``velocities`` (world, m/s) — :func:`aerialftc.systems.wind.wind_drag` with the body
    frame level; None when the scenario has no wind."""
    import numpy as np

    from aerialftc.systems.wind import wind_drag

    wind = scenario.wind
    if not wind.active:
        return None
    area, level = wind.drag_areas(scenario.vehicle), np.eye(3)
    return np.array([wind_drag(v, level, wind.mean, area, wind.density) for v in velocities])


def flight_limits(scenario, rotors, onset: float, *, step: float = 0.01, posture=None) -> dict:
    """The computed limits of a fault on ``rotors`` from ``onset`` in ``scenario``.

    ``hover_{yaw}``: hover (load factor 1, or with a wind the thrust that also balances its mean
    drag on the vehicle at rest) with the arm where it is at the onset — the limit of a fault
    in hover. ``flight_{yaw}``: the smallest limit over the rest of the flight —
    what the post-fault flight allows in steady state: at every ``step`` s from the onset the
    reference's load factor (with the mean wind's drag at the reference velocity, body level)
    and arm posture; the instants are grouped by posture (to 0.01 rad)
    and each group is decided at its largest load factor (the limit falls as the load rises).
    ``load_factor``: the largest load factor after the onset. ``level``: the loss is of
    speed or of PWM (:func:`fault_level`). ``posture`` (joint angles), when given, is the arm's
    from the onset on (the reactive recovery's end posture: the limit the move reaches).
    """
    import numpy as np

    from aerialftc.frames import REF_VEL
    from aerialftc.schedules import mission_trajectory
    from aerialftc.systems.feasibility import load_factors
    from aerialftc.vehicles import GRAVITY

    v = scenario.vehicle
    level = fault_level(scenario)
    fixed = None if posture is None else np.asarray(posture, dtype=float)
    q0 = arm_posture_at(scenario, onset) if fixed is None else fixed
    times = np.append(np.arange(onset, scenario.duration, step), scenario.duration)
    traj = mission_trajectory(scenario)
    drag = mean_drag(scenario, traj.reference(times)[:, REF_VEL][:, :3])
    n = load_factors(traj, times, force=drag, mass=v.mass)
    f_rest = mean_drag(scenario, np.zeros((1, 3)))
    n_hover = 1.0 if f_rest is None else float(np.linalg.norm([0, 0, GRAVITY] - f_rest[0] / v.mass)
                                               / GRAVITY)  # fmt: skip
    worst_at = {}  # posture key → (load factor, posture)
    for t, n_t in zip(times, n, strict=True):
        q = arm_posture_at(scenario, float(t)) if fixed is None else fixed
        key = None if q is None else tuple(np.round(q, 2))
        if key not in worst_at or n_t > worst_at[key][0]:
            worst_at[key] = (float(n_t), q)
    out = {"load_factor": float(n.max()), "posture": None if q0 is None else q0.tolist(),
           "level": level, "hover_load_factor": n_hover}  # fmt: skip
    for yaw in YAW_MODES:
        out[f"hover_{yaw}"] = feasibility_limit(
            v, rotors, yaw=yaw, arm_q=q0, level=level, load_factor=n_hover
        ).loss
        out[f"flight_{yaw}"] = min(
            feasibility_limit(v, rotors, yaw=yaw, load_factor=n_t, arm_q=q, scan=50,
                              tol=1e-7, level=level).loss
            for n_t, q in worst_at.values()
        )  # fmt: skip
    return out


def fly_case(scenario, case: EnvelopeCase, engine: str = "auto") -> dict:
    """Fly one case (fast engine where it can, else the diagram) and return its CSV row."""
    import time

    import numpy as np

    from aerialftc.diagrams.missions import arm_recovery_record, mission_metrics
    from aerialftc.diagrams.report import flight_indices

    s = case_scenario(scenario, case)
    used = engine
    if engine in ("auto", "fast"):
        from aerialftc.engine.population import check_supported, fly

        try:
            check_supported(s)
            used = "fast"
        except ValueError:
            if engine == "fast":
                raise
            used = "drake"
    w0 = time.perf_counter()
    if used == "fast":
        log = fly(s)
    else:
        from aerialftc.diagrams.flight import simulate

        log = simulate(s)
    wall = time.perf_counter() - w0
    indices, _, max_err = flight_indices(log, s)
    metrics = mission_metrics(log, s) if log.status in ("completed", "landed") else {}
    iae_f = [indices[d]["IAE_f"] for d in ("X", "Y", "Z")]
    pos_err = max((max_err[d] or 0.0) for d in ("X", "Y", "Z"))
    planned = metrics.get("samples_planned", len(getattr(s.mission.coverage, "hovers", ())))
    collected = metrics.get("samples_collected", 0)
    survived = (log.status == "completed" and pos_err <= POSITION_ERROR_LIMIT
                and collected == planned)  # fmt: skip
    st, ref = log.signals["state"], log.signals["reference"]
    late = log.t >= case.onset + SETTLE_TIME
    settled = (float(np.linalg.norm(st[late, 0:3] - ref[late, 0:3], axis=1).max())
               if late.any() else None)  # fmt: skip
    speeds = log.signals.get("rotor_speed")
    speed_ratio = (float(np.max(speeds) / s.vehicle.omega_max) if speeds is not None
                   and len(speeds) else None)  # fmt: skip
    switched = None
    if s.reduced_attitude:  # issue 28's rule (module constants)
        survived = (log.status == "completed" and settled is not None
                    and settled <= SETTLED_ERROR_LIMIT and collected == planned
                    and (speed_ratio is None or speed_ratio <= 1.0 + 1e-9))  # fmt: skip
        fs = log.signals.get("ftc_state")
        if fs is not None and len(fs) and fs[-1, 0] > 0.5:
            switched = float(fs[-1, 2])
    sat = log.signals.get("saturated")
    moved = arm_recovery_record(log, s).get("arm_recovery", {})  # reactive: when, for which
    return {
        "fdd": case.fdd,
        "posture": case.posture,
        "rotors": "+".join(map(str, case.rotors)),
        "kind": pair_kind(case.rotors),
        "loss": case.loss,
        "onset": case.onset,
        "engine": used,
        "status": log.status,
        "sim_time_s": float(log.sim_time_s),
        "survived": bool(survived),
        "IAE_f_position": float(sum(iae_f)) if all(v is not None for v in iae_f) else None,
        "max_position_error": float(pos_err),
        "saturation_fraction": float(np.mean(sat)) if sat is not None and len(sat) else None,
        "samples_collected": int(collected),
        "samples_planned": int(planned),
        "wall_time_s": wall,
        "message": log.message,
        "arm_moved_at": moved.get("moved_at_s"),
        "arm_rotors": "+".join(map(str, moved.get("rotors", ()))),
        "settled_position_error": settled,
        "max_rotor_speed_ratio": speed_ratio,
        "switched_at": switched,
    }


def _fly_case_args(args):
    return fly_case(*args)


def run_envelope(scenario, cases, *, engine="auto", workers=1, scheduler=None, progress=None):
    """Rows of :func:`fly_case` for every case, in order: one process, a local process pool
    (``workers`` > 1) or a Dask cluster (``scheduler`` address)."""
    jobs = [(scenario, c, engine) for c in cases]
    if scheduler:
        from dask.distributed import Client

        with Client(scheduler) as client:
            futures = client.map(_fly_case_args, jobs, pure=False)
            return client.gather(futures)
    if workers > 1:
        from aerialftc.jit import process_pool

        with process_pool(workers) as pool:
            return list(pool.map(_fly_case_args, jobs))
    rows = []
    for i, job in enumerate(jobs):
        rows.append(_fly_case_args(job))
        if progress:
            progress(i + 1, len(jobs), rows[-1])
    return rows


def _items(text: str, name: str, parse=str.strip) -> tuple:
    """The comma-separated items of ``text``, each through ``parse`` (ValueError to refuse it);
    an empty list, an empty item or an item given twice (which would fly twice) is refused."""
    parts = [x.strip() for x in text.split(",")]
    if not any(parts):
        raise ValueError(f"{name} is empty; give comma-separated values")
    if not all(parts):
        raise ValueError(f"{name} {text!r} has an empty item")
    try:
        values = tuple(parse(x) for x in parts)
    except ValueError as err:
        raise ValueError(f"{name} {text!r}: {str(err).splitlines()[0]}") from None
    twice = next((x for k, x in enumerate(values) if x in values[:k]), None)
    if twice is not None:
        raise ValueError(f"{name} {text!r} gives {twice!r} twice")
    return values


def _finite(x: str) -> float:
    value = float(x)  # ValueError for what is not a number
    if not math.isfinite(value):
        raise ValueError(f"{x!r} is not a finite number")
    return value


def _rotor(x: str) -> int:
    if x not in ("1", "2", "3", "4"):
        raise ValueError(f"{x!r} is not a rotor number 1..4")
    return int(x)


def add_envelope_arguments(kinds):
    """Declare ``aerialftc study envelope``."""
    p = kinds.add_parser(
        "envelope", help="fly a grid of rotor faults and compare the survival boundary with the "
        "computed actuator limit",
    )  # fmt: skip
    p.add_argument("scenario", help="a shipped scenario or a TOML file")
    p.add_argument(
        "--controller",
        help="thesis controller name, Mellinger, PID or a user "
        "controller 'package.module:factory' (default: the scenario's)",
    )
    p.add_argument(
        "--preset",
        help="gains preset (e.g. table6.4/AISMC_ph; default: the "
        "scenario's, or the controller's default gains with --controller)",
    )
    p.add_argument("--fdd", default="none",
                   help="none, perfect, nn, or several comma-separated (side by side)")  # fmt: skip
    p.add_argument("--rotors", default="1,2,3,4", help="rotors faulted one at a time")
    p.add_argument("--losses", help="comma-separated speed losses in [0, 1] (1: the rotor "
                   "lost, kind total; default 0, 0.05, …, 0.6)")  # fmt: skip
    p.add_argument("--onsets", help="comma-separated fault times, s (default: the scenario's "
                   "first fault time, else a third of the flight)")  # fmt: skip
    p.add_argument("--no-pairs", action="store_true", help="skip the two-rotor faults")
    p.add_argument("--diagonal-pairs", action="store_true",
                   help="of the two-rotor faults, fly the diagonal pairs 1+3 and 2+4 only")
    p.add_argument("--reduced-attitude", action="store_true",
                   help="past the yaw-held limit switch to the reduced-attitude controller on "
                   "the FDD's estimate (issue 28; with the plant's yaw damping); survival is "
                   f"then within {SETTLED_ERROR_LIMIT:g} m of the reference from {SETTLE_TIME:g} s "
                   "after the onset, rotor speeds within their limits")  # fmt: skip
    p.add_argument("--arm-posture", default="scenario", metavar="P[,P...]",
                   help="scenario (the arm as the mission moves it), stowed, recovery (the "
                   "posture that unloads the faulted rotors, 8.2) or joint angles q1;q2 (rad), "
                   "several side by side; a held posture is reached over the first two thirds "
                   "of the flight and held to its end (onsets must come after); reactive: the "
                   "mission's arm until the FDD reports a loss, then moved to the recovery "
                   "posture of the rotors it reports (perfect and nn FDDs only)")  # fmt: skip
    p.add_argument(
        "--recovery-threshold",
        type=float,
        default=RECOVERY_THRESHOLD,
        help="reactive: move when a rotor's estimated effectiveness drops below this "
        f"(default {RECOVERY_THRESHOLD:g}: a loss beyond the thesis's 10 %% fault)",
    )
    p.add_argument(
        "--recovery-time",
        type=float,
        default=1.5,
        help="reactive: seconds the move to the recovery posture takes (default 1.5)",
    )
    p.add_argument(
        "--engine",
        choices=("auto", "fast", "drake"),
        default="auto",
        help="auto: the fast engine where it can fly the scenario, else the diagram",
    )
    p.add_argument("--duration", type=float, help="shorten every flight (s)")
    p.add_argument("--wind", type=float, metavar="W20",
                   help="wind level: MIL-F-8785C low-altitude Dryden turbulence and a mean "
                   "wind of W20 m/s along X at the mission's start height (replaces [wind])",
                   )  # fmt: skip
    group = p.add_mutually_exclusive_group()
    group.add_argument("--workers", type=int, default=1, help="local processes")
    group.add_argument("--scheduler", help="Dask scheduler address (e.g. tcp://host:8786)")
    p.add_argument("--out", help="output directory (default runs/study-envelope-TIME)")
    p.add_argument("--quiet", action="store_true", help="no progress output")


def cmd_envelope(args) -> int:
    """Run the envelope study; 0 when it ran (whatever the flights did)."""
    from aerialftc.errors import UsageError

    try:
        return _envelope(args)
    except (ValueError, OSError) as err:
        raise UsageError(str(err).splitlines()[0]) from None


def study_scenario(scenario, *, controller=None, preset=None, duration=None, wind=None,
                   reduced_attitude=False):  # fmt: skip
    """``scenario`` with the study's changes: another controller (its default gains), a gains
    preset, a shorter flight, a wind level W20 (m/s: MIL-F-8785C low-altitude turbulence and a
    mean wind along X at the mission's start height; 0 removes the wind), the switch to the
    reduced-attitude controller past the yaw-held limit (with the plant's yaw damping)."""
    changes = {}
    if reduced_attitude:  # each case sets its FDD (perfect or nn: the switch needs one)
        changes.update(reduced_attitude=True, body_drag=True,
                       fdd="perfect" if scenario.fdd == "none" else scenario.fdd)
    if controller and controller != scenario.controller:
        changes.update(controller=controller, gains={}, gains_preset="")
    if preset:
        from aerialftc.controllers import PRESETS

        if preset not in PRESETS:
            raise ValueError(f"--preset {preset!r}: choose from {', '.join(PRESETS)}")
        changes.update(gains={}, gains_preset=preset)
    if duration is not None:
        changes["duration"] = duration
    if wind is not None:
        from aerialftc.systems.wind import WindSpec

        if not (math.isfinite(wind) and 0.0 <= wind <= 100.0):
            raise ValueError(f"--wind must be a wind speed in [0, 100] m/s, got {wind}")
        height = max(float(scenario.mission.waypoints[0, 3]), 0.1)
        changes["wind"] = WindSpec.low_altitude(wind, height) if wind else WindSpec()
    return scenario.replace(**changes) if changes else scenario


def study_limits(scenario, cases) -> dict:
    """:func:`flight_limits` of every (posture, fault set, onset) among ``cases``."""
    limits = {}
    for key in sorted({(c.posture, c.rotors, c.onset) for c in cases}):
        posture, rs, onset = key
        s, fixed = scenario, None
        if posture == REACTIVE:  # the limit at the posture the move ends in
            fixed = posture_angles(scenario, rs, posture)
        elif posture != "scenario":
            s = hold_posture(scenario, posture_angles(scenario, rs, posture))
        limits[(posture, "+".join(map(str, rs)), onset)] = flight_limits(
            s, rs, onset, posture=fixed
        )
    return limits


def run_study(
    scenario, cases, out, *, engine="auto", workers=1, scheduler=None, progress=None, extra=None
) -> dict:
    """Fly ``cases``, write the study into ``out`` (:func:`write_envelope`) and return its
    summary (``extra`` is added to it)."""
    import json
    import time

    limits = study_limits(scenario, cases)
    w0 = time.perf_counter()
    rows = run_envelope(scenario, cases, engine=engine, workers=workers, scheduler=scheduler,
                        progress=progress)  # fmt: skip
    summary = write_envelope(out, scenario, rows, limits=limits,
                             wall_time_s=time.perf_counter() - w0)  # fmt: skip
    if extra:
        summary.update(extra)
        (out / "envelope.json").write_text(json.dumps(summary, indent=2))
    summary["rows"] = rows
    return summary


def _claim_signature(scenario) -> str:
    """What decides whether a study flew what the envelope claims are measured on: the whole
    scenario but its FDD mode (each case sets its own)."""
    return scenario.replace(fdd="perfect").to_toml()


# What the envelope claims are measured on: the report's envelope part flies these (its
# "hover" and "total" studies, report_parts._envelope_settings); a study decides the claims
# only where it flew the same scenario (:func:`write_study_claims`).
CLAIM_STUDIES = {
    "hover": {"scenario": "am-hover-fault"},  # as shipped: AISMC_ph, Table 6.4, 12 s
    "total": {"scenario": "am-hover-fault", "duration": 30.0, "reduced_attitude": True},
    "total_cf": {"scenario": "cf-relaxed-hover"},  # as shipped: six-DoF AISMC_ph, 30 s, switch
    "total_cfam": {"scenario": "cfam-relaxed-hover"},  # six-DoF AISMC_p (Table 7.3), 30 s
}


def write_study_claims(out, scenario, summary) -> list[dict]:
    """``out/claims.json``: the envelope claims (part ``"envelope"``), decided on this study
    where it flew what they are measured on (:data:`CLAIM_STUDIES`): ``am-hover-fault`` as
    shipped for the yaw-held claims (its summary is the part's ``hover``), the same hover with
    ``--reduced-attitude --duration 30`` for ``envelope-total-loss`` (``total``), or
    ``cf-relaxed-hover`` / ``cfam-relaxed-hover`` as shipped (``total_cf``, ``total_cfam``: that
    claim decided on that vehicle alone). A claim whose
    flights this study does not hold (no perfect-FDD rows, no recovery posture) is not run;
    a study of another scenario, controller, gains, length or wind decides none, and says so."""
    from aerialftc.scenario import load_scenario
    from aerialftc.studies.claims import write_claims

    mine = _claim_signature(scenario)
    for key, spec in CLAIM_STUDIES.items():
        ref = study_scenario(load_scenario(spec["scenario"]), duration=spec.get("duration"),
                             reduced_attitude=spec.get("reduced_attitude", False))  # fmt: skip
        if _claim_signature(ref) == mine:
            return write_claims(out, "envelope", {key: summary})
    why = (f"not measured: this study flew {scenario.name} ({scenario.controller}, "
           f"{scenario.duration:g} s{', reduced attitude' if scenario.reduced_attitude else ''});"
           " the envelope claims are measured on am-hover-fault as shipped, or with "
           "--reduced-attitude --duration 30 for envelope-total-loss, or on cf-relaxed-hover "
           "and cfam-relaxed-hover as shipped")  # fmt: skip
    return write_claims(out, "envelope", {}, not_run_because=why)


def _envelope(args) -> int:
    import time

    from aerialftc.scenario import FDD_MODES, load_scenario
    from aerialftc.studies.checks import check_outputs

    out = check_outputs(  # before anything is flown or written
        out=args.out,
        default=time.strftime("runs/study-envelope-%Y%m%d-%H%M%S"),
        scheduler=args.scheduler,
    )
    scenario = study_scenario(
        load_scenario(args.scenario),
        controller=args.controller,
        preset=args.preset,
        duration=args.duration,
        wind=args.wind,
        reduced_attitude=args.reduced_attitude,
    )
    fdds = _items(args.fdd, "--fdd")
    bad = [f for f in fdds if f not in FDD_MODES]
    if bad:
        raise ValueError(f"--fdd {bad[0]!r}: choose from {', '.join(FDD_MODES)}")
    if args.reduced_attitude and "none" in fdds:
        raise ValueError("--reduced-attitude switches on the FDD's estimate: give --fdd perfect "
                         "or nn, not none")  # fmt: skip
    rotors = _items(args.rotors, "--rotors", _rotor)
    losses = DEFAULT_LOSSES if args.losses is None else _items(args.losses, "--losses", _finite)
    if any(not 0.0 <= L <= 1.0 for L in losses):
        raise ValueError("--losses must lie in [0, 1] (1: the rotor lost, fault kind total)")
    if args.onsets is not None:
        onsets = _items(args.onsets, "--onsets", _finite)
    else:
        first = min((f.t for f in scenario.faults), default=scenario.duration / 3.0)
        onsets = (first,)
    if any(not 0.0 <= t < scenario.duration for t in onsets):
        raise ValueError(f"--onsets must lie in [0, {scenario.duration:g}) s")
    postures = _items(args.arm_posture, "--arm-posture")
    if REACTIVE in postures:
        from aerialftc.systems.arm_recovery import ArmRecoverySpec

        ArmRecoverySpec(args.recovery_threshold, args.recovery_time)  # one line if bad
        if all(f == "none" for f in fdds):
            raise ValueError("--arm-posture reactive needs --fdd perfect or nn (the FDD moves "
                             "the arm)")  # fmt: skip
    for p in postures:
        if p == REACTIVE:
            posture_angles(scenario, (1,), p)  # needs an arm
        elif p != "scenario":
            posture_angles(scenario, (1,), p)  # a bad posture: one line now, not mid-study
            if min(onsets) < held_from(scenario) - 1e-9:
                raise ValueError(f"--arm-posture {p}: the arm holds its posture from "
                                 f"{held_from(scenario):g} s (two thirds of the flight); "
                                 "give --onsets after it")  # fmt: skip
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    cases = envelope_cases(fdds, rotors, losses, onsets, pairs=not args.no_pairs,
                           postures=postures, recovery_threshold=args.recovery_threshold,
                           recovery_time=args.recovery_time)  # fmt: skip
    if args.diagonal_pairs:  # of the pairs, the diagonal ones only (1+3, 2+4)
        cases = [c for c in cases if len(c.rotors) == 1 or c.rotors in ((1, 3), (2, 4))]

    def progress(i, n, row):
        if not args.quiet:
            print(f"[{i}/{n}] fdd {row['fdd']} arm {row['posture']} rotors {row['rotors']} "
                  f"loss {row['loss']:.2f} @ {row['onset']:g} s: {row['status']}"
                  f"{'' if row['survived'] else ' (failed)'}", flush=True)  # fmt: skip

    extra = {} if args.wind is None else {"wind_w20_m_s": args.wind}
    if REACTIVE in postures:
        extra.update(recovery_threshold=args.recovery_threshold, recovery_time_s=args.recovery_time)
    summary = run_study(scenario, cases, out, engine=args.engine, workers=args.workers,
                        scheduler=args.scheduler, progress=progress, extra=extra)  # fmt: skip
    print(
        f"{len(summary['rows'])} flights in {summary['wall_time_s']:.1f} s "
        f"({summary['wall_time_per_flight_s']:.2f} s each, {', '.join(summary['engines'])})"
    )
    print(format_boundaries(summary["boundaries"]))
    summary.pop("rows")
    for c in write_study_claims(out, scenario, summary):
        print(f"{c['id']}: {c['status']} ({c['measured']})")
    print(f"written to {out}")
    return 0


__all__ = [
    "CLAIM_STUDIES",
    "ENVELOPE_COLUMNS",
    "add_limit_parser",
    "cmd_limit",
    "envelope_groups",
    "fault_sets",
    "format_limit_table",
    "limit_rows",
    "pair_kind",
    "EnvelopeCase",
    "add_envelope_arguments",
    "arm_posture_at",
    "boundary_rows",
    "case_scenario",
    "cmd_envelope",
    "envelope_cases",
    "first_failure",
    "fault_level",
    "flight_limits",
    "mean_drag",
    "fly_case",
    "format_boundaries",
    "hold_posture",
    "posture_angles",
    "read_rows",
    "run_envelope",
    "run_study",
    "study_limits",
    "study_scenario",
    "survival_boundary",
    "write_envelope",
    "write_study_claims",
]
