"""The total-loss detector's flights, training and held-out evaluation (issue 28; the detector
and its rule: :mod:`aerialftc.fdd.total_loss`).

Flights (:func:`detector_flights`), all flown by the fast engine (:func:`aerialftc.engine.fly`)
with the vehicle's neural FDD estimator in the loop (``fdd = "nn"``, the estimator's nets alone:
the data does not depend on an earlier detector):

* short random flights from a base scenario (:func:`aerialftc.fdd.generate.random_flight`: a
  hover or a manoeuvre to a random waypoint, an arm cycle, a controller drawn from a list), each
  with a total loss of a random rotor at a random onset (55 %), a partial loss of a random
  rotor up to the recipe's ``partial_max`` (the yaw-held limit; 30 %), or no fault (15 %);
  where the recipe gives ``severe_losses`` (lo, hi), half the total losses are instead a
  **severe** loss, uniform in [lo, hi): past the yaw-held limit, where the estimator's estimate
  saturates (it was trained up to that limit) and the switch to the reduced-attitude loop
  would come late or never, the detector reports the rotor lost and the vehicle flies as
  after a total loss (the rotor commanded off);
* whole long missions (``farm-coverage``) with the same three kinds of fault at a random onset
  and a controller drawn from the list.

Flight ``i`` is drawn from ``numpy.random.default_rng([seed, i])`` (the long missions from
``[seed, 10000 + i]``), so a recipe's training seed and its held-out seed never share a flight.

Training (:func:`train_detector`, PyTorch): the features of every flight
(:func:`aerialftc.fdd.data.log_features`), labelled 1 for rotor i from the first control instant
after a total (or severe) loss of rotor i on; a feed-forward net with a binary cross-entropy per
rotor, Adam, seeded; then the threshold is set ``margin`` logits above the largest value that
``confirm`` consecutive logits of one rotor all exceed in any fault-free or partial-loss
training flight that completes or before the onset of a total loss (no such training flight
fires; a partial-loss flight that diverges anyway is not held against the detector).

Evaluation (:func:`evaluate_detector`): held-out flights (the recipe's ``test_seed``, and the
named ones of :func:`named_flights`) flown with the detector in the loop. Detection latency =
the first control instant at which the lost rotor's estimate is latched, minus the onset; a
missed detection = the flight ends (completed, or diverged under a controller that cannot hold
a vehicle without the rotor) unlatched; a false alarm = a latch in a fault-free or
partial-loss flight, or before the onset of a total loss; the rate is per flight-hour flown
(and the false alarms in flights whose vehicle diverges or crashes without the fault too —
flown again fault-free to see — are counted apart). A latch before the onset of a total loss
counts as a false alarm (and that flight's outcome as ``wrong``).
"""

from __future__ import annotations

import json
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from aerialftc.fdd.data import feature_names, log_features, longest_run
from aerialftc.fdd.generate import random_flight, with_controller
from aerialftc.fdd.inference import EFFECTIVENESS_FLOOR
from aerialftc.fdd.total_loss import TotalLossDetector, latch_times
from aerialftc.systems.rotors import RotorFault

KINDS = ("total", "severe", "partial", "none")
LOST_KINDS = ("total", "severe")  # what the detector must report: the rotor lost


@dataclass(frozen=True)
class DetectorFlight:
    """One flight of the detector's data: its scenario, and its fault (kind ``total``,
    ``severe``, ``partial`` or ``none``, or ``beyond`` for the named flights between the limits;
    rotor 1..4, 0 for none; the loss; the onset, inf for none)."""

    scenario: object
    kind: str
    rotor: int
    loss: float
    onset: float
    source: str  # "random", or the long mission's name
    partner: int = 0  # a diagonal pair's second rotor lost alike (0: one rotor)


def _fault(rng, kind, onset_range, partial_max, severe=()):
    """(rotor, partner, loss, onset, faults) of one drawn flight; with ``severe`` losses a
    quarter of the total and severe ones hit a diagonal pair (the rotor and its partner alike:
    both labelled lost), drawn after the rest so a recipe without them draws as before."""
    rotor = int(rng.integers(1, 5))
    onset = float(rng.uniform(*onset_range))
    if kind == "total":
        loss, make = 1.0, lambda r: RotorFault(rotor=r, kind="total", t=onset)
    elif kind in ("partial", "severe"):
        lo, hi = (0.0, partial_max) if kind == "partial" else severe
        loss = float(rng.uniform(lo, hi))
        make = lambda r: RotorFault(rotor=r, loss=loss, t=onset)  # noqa: E731
    else:
        return 0, 0, 0.0, np.inf, ()
    partner = 0
    if severe and kind in LOST_KINDS and rng.random() < 0.25:
        partner = (rotor + 1) % 4 + 1  # 1 ↔ 3, 2 ↔ 4
    faults = (make(rotor),) + ((make(partner),) if partner else ())
    return rotor, partner, loss, onset, faults


def _kind(rng, severe=()) -> str:
    """The fault's kind; with ``severe`` losses, half the total losses become severe ones
    (one more draw, so a recipe without them draws its flights as before)."""
    u = rng.random()
    kind = "total" if u < 0.55 else ("partial" if u < 0.85 else "none")
    if kind == "total" and severe and rng.random() < 0.5:
        return "severe"
    return kind


def detector_flights(recipe, seed: int, n_random: int, n_long: int,
                     model_path) -> list[DetectorFlight]:  # fmt: skip
    """The flights of ``recipe`` (:class:`aerialftc.fdd.ship.DetectorRecipe`) for ``seed``:
    ``n_random`` random flights from its scenario and ``n_long`` of its long mission, each
    flown with the neural FDD of ``model_path`` (module docstring)."""
    from aerialftc.scenario import load_scenario

    base = load_scenario(recipe.scenario)
    out = []
    for i in range(n_random):
        rng = np.random.default_rng([seed, i])
        s = random_flight(base, rng, duration=recipe.duration, controllers=recipe.controllers,
                          fault_free=True, seed=seed * 1000 + i, name=f"det-{seed}-{i}",
                          moves=recipe.moves)  # fmt: skip
        kind = _kind(rng, recipe.severe_losses)
        rotor, partner, loss, onset, faults = _fault(
            rng,
            kind,
            (0.25 * recipe.duration, 0.8 * recipe.duration),
            recipe.partial_max,
            recipe.severe_losses,
        )
        s = s.replace(fdd="nn", fdd_model=str(model_path), faults=faults)
        out.append(DetectorFlight(s, kind, rotor, loss, onset, "random", partner))
    if recipe.long_scenario:
        long = load_scenario(recipe.long_scenario)
        for i in range(n_long):
            rng = np.random.default_rng([seed, 10_000 + i])
            s = with_controller(long, str(rng.choice(list(recipe.controllers))))
            kind = _kind(rng, recipe.severe_losses)
            rotor, partner, loss, onset, faults = _fault(rng, kind, (5.0, long.duration - 5.0),
                                                         recipe.partial_max,
                                                         recipe.severe_losses)  # fmt: skip
            s = s.replace(name=f"det-{seed}-long-{i}", fdd="nn", fdd_model=str(model_path),
                          faults=faults, seed=seed * 1000 + 500 + i)  # fmt: skip
            out.append(DetectorFlight(s, kind, rotor, loss, onset, long.name, partner))
    return out


def named_flights(recipe, model_path) -> list[DetectorFlight]:
    """Held-out flights named by the issue: the recipe's hover scenario (``am-hover-fault``)
    with a total loss of each rotor at its fault's onset and with each rotor at the yaw-held
    limit's ``partial_max``, and its long mission with a total loss of rotor 1 at
    ``recipe.long_onset`` and fault-free; and, kind ``beyond`` (reported, neither a detection
    owed nor a false alarm), rotor 1 losing each of ``recipe.beyond_losses`` in the hover —
    losses between the yaw-held and the yaw-free limits, which the detector was not trained
    on."""
    from aerialftc.scenario import load_scenario

    out = []
    hover = load_scenario(recipe.hover_scenario)
    t0 = hover.faults[0].t if hover.faults else 0.5 * hover.duration
    for r in range(1, 5):
        for kind, loss in (("total", 1.0), ("partial", recipe.partial_max)):
            f = (RotorFault(rotor=r, kind="total", t=t0) if kind == "total"
                 else RotorFault(rotor=r, loss=loss, t=t0))  # fmt: skip
            s = hover.replace(fdd="nn", fdd_model=str(model_path), faults=(f,))
            out.append(DetectorFlight(s, kind, r, loss, t0, hover.name))
    for loss in recipe.beyond_losses:  # between the two limits: reported, not scored
        s = hover.replace(fdd="nn", fdd_model=str(model_path),
                          faults=(RotorFault(rotor=1, loss=loss, t=t0),))  # fmt: skip
        out.append(DetectorFlight(s, "beyond", 1, loss, t0, hover.name))
    if recipe.long_scenario:
        long = load_scenario(recipe.long_scenario)
        t1 = recipe.long_onset
        s = long.replace(fdd="nn", fdd_model=str(model_path),
                         faults=(RotorFault(rotor=1, kind="total", t=t1),))  # fmt: skip
        out.append(DetectorFlight(s, "total", 1, 1.0, t1, long.name))
        s = long.replace(fdd="nn", fdd_model=str(model_path), faults=())
        out.append(DetectorFlight(s, "none", 0, 0.0, np.inf, long.name))
    return out


def fly_flight(f: DetectorFlight, engine: str = "fast"):
    """The flight log of ``f`` (fast engine, or ``engine="drake"``)."""
    if engine == "drake":
        from aerialftc.diagrams.flight import simulate

        return simulate(f.scenario)
    from aerialftc.engine import fly

    return fly(f.scenario)


def estimator_only(model_path, out_dir) -> Path:
    """The model of ``model_path`` without its detector, written into ``out_dir``."""
    from aerialftc.fdd.system import load_model

    m = load_model(model_path)
    return replace(m, detector=None).save(Path(out_dir) / "estimator.npz")


def flight_data(flights, *, stride: int = 2, long_stride: int = 10, window: float = 0.3,
                progress: bool = False):  # fmt: skip
    """Fly ``flights`` and return (X, Y, per-flight full-rate features, per-flight times):
    ``X``/``Y`` the training rows (every ``stride``-th, ``long_stride``-th in a long mission,
    and every row from ``window`` s before a total or severe loss's onset on), ``Y`` (N, 4) 1
    for the lost rotor from the first control instant after the onset."""
    X, Y, full, times, statuses = [], [], [], [], []
    for j, f in enumerate(flights):
        log = fly_flight(f)
        statuses.append(log.status)
        x, _ = log_features(log, f.scenario.vehicle)
        t = np.asarray(log.t, dtype=float)
        y = np.zeros((len(t), 4))
        if f.kind in LOST_KINDS:
            y[t > f.onset, f.rotor - 1] = 1.0
            if f.partner:
                y[t > f.onset, f.partner - 1] = 1.0
        s = stride if f.source == "random" else long_stride
        keep = np.zeros(len(t), dtype=bool)
        keep[::s] = True
        if f.kind in LOST_KINDS:
            keep |= t >= f.onset - window
        X.append(x[keep])
        Y.append(y[keep])
        full.append(x)
        times.append(t)
        if progress and (j + 1) % 25 == 0:
            print(f"  flown {j + 1}/{len(flights)}", flush=True)
    return np.concatenate(X), np.concatenate(Y), full, times, statuses


def _negative_peak(det_net, x, t, f, confirm: int, status: str) -> float:
    """The largest value that ``confirm`` consecutive logits of one rotor all exceed in the
    part of flight ``f`` that must not fire (all of it, or before a total loss's onset; none
    of a fault-free or partial-loss flight that did not complete: a vehicle lost anyway)."""
    if f.kind not in LOST_KINDS and status != "completed":
        return -np.inf
    if f.kind in LOST_KINDS:
        x = x[t <= f.onset]
    if len(x) < confirm:
        return -np.inf
    z = det_net.forward(x)
    win = np.lib.stride_tricks.sliding_window_view(z, confirm, axis=0).min(axis=-1)
    return float(win.max())


def train_detector(recipe, flights=None, *, progress: bool = False, model_path=None):
    """Fly the recipe's training flights (or take ``flights``), train the detector and set its
    threshold (module docstring). Returns (detector, flights). Needs PyTorch."""
    from aerialftc.fdd import require_torch

    require_torch("the total-loss detector")
    import torch

    from aerialftc.fdd.inference import export_weights
    from aerialftc.fdd.networks import build_network
    from aerialftc.fdd.spec import NetworkSpec
    from aerialftc.fdd.system import shipped_model_path

    model_path = shipped_model_path(recipe.vehicle) if model_path is None else Path(model_path)
    with tempfile.TemporaryDirectory() as tmp:
        est = estimator_only(model_path, tmp)
        if flights is None:
            flights = detector_flights(recipe, recipe.seed, recipe.flights,
                                       recipe.long_flights, est)  # fmt: skip
        X, Y, full, times, statuses = flight_data(flights, progress=progress)
    torch.set_num_threads(1)
    torch.manual_seed(recipe.train_seed)
    gen = torch.Generator().manual_seed(recipe.train_seed)
    spec = NetworkSpec("feedforward", X.shape[1], tuple(recipe.hidden), 4)
    net = build_network(spec, generator=gen)
    net.fit_normalisation(X, Y)
    with torch.no_grad():  # logits: no output scaling
        net.y_offset.fill_(-1.0)
        net.y_gain.fill_(1.0)
    xt, yt = torch.as_tensor(X), torch.as_tensor(Y)
    pos = yt.sum(0).clamp_min(1.0)
    loss_fn = torch.nn.BCEWithLogitsLoss(pos_weight=(len(yt) - pos) / pos)
    opt = torch.optim.Adam(net.core.parameters(), lr=recipe.lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, recipe.epochs)
    n = len(xt)
    for epoch in range(recipe.epochs):
        perm = torch.randperm(n, generator=gen)
        total = 0.0
        for k in range(0, n, recipe.batch):
            idx = perm[k : k + recipe.batch]
            opt.zero_grad()
            loss = loss_fn(net(xt[idx]), yt[idx])
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        sched.step()
        if progress and (epoch + 1) % 10 == 0:
            print(f"  epoch {epoch + 1}/{recipe.epochs}: loss {total / n:.4f}", flush=True)
    numpy_net = export_weights(net, feature_names=feature_names(flights[0].scenario.vehicle),
                               output_names=("lost1", "lost2", "lost3", "lost4"),
                               vehicle=recipe.vehicle)  # fmt: skip
    peaks = [_negative_peak(numpy_net, x, t, f, recipe.confirm, st)
             for x, t, f, st in zip(full, times, flights, statuses, strict=True)]  # fmt: skip
    threshold = max(peaks) + recipe.margin
    info = {"command": recipe.command(), "recipe": recipe.to_dict(),
            "n_samples": int(len(X)), "n_positive": int(Y.sum()),
            "training_flights": {k: sum(f.kind == k for f in flights) for k in KINDS},
            "negative_peak_logit": max(peaks)}  # fmt: skip
    return TotalLossDetector(numpy_net, threshold, recipe.confirm, info), flights


def score_flight(f: DetectorFlight, log) -> dict:
    """One flown flight's detector outcome: the latched rotor (0: none), its time, the latency
    after the onset of a total loss, and the flown time."""
    est = log.signals["effectiveness_estimate"]
    lt = latch_times(est, log.t)
    fired = np.flatnonzero(np.isfinite(lt))
    rotor = int(fired[np.argmin(lt[fired])]) + 1 if fired.size else 0
    t_latch = float(np.nanmin(lt)) if fired.size else float("nan")
    hit = rotor != 0 and rotor in (f.rotor, f.partner)  # a pair's: on either rotor
    row = {"source": f.source, "kind": f.kind, "rotor": f.rotor, "partner": f.partner,
           "loss": round(f.loss, 4), "onset": f.onset, "controller": f.scenario.controller,
           "status": log.status, "flown_s": float(log.t[-1]), "latched_rotor": rotor,
           "latch_t": t_latch}  # fmt: skip
    if f.kind in LOST_KINDS:
        row["latency_s"] = t_latch - f.onset if hit else float("nan")
        row["outcome"] = ("detected" if hit and t_latch > f.onset else
                          ("missed" if rotor == 0 else "wrong"))  # fmt: skip
    else:
        row["latency_s"] = float("nan")
        row["outcome"] = ("fired" if rotor else "quiet") if f.kind == "beyond" else (
            "false alarm" if rotor else "quiet")  # fmt: skip
    if f.kind in ("partial", "beyond", "severe"):  # the estimator's lowest estimate of it
        after = log.t >= f.onset
        row["min_estimate"] = float(est[after, f.rotor - 1].min()) if after.any() else 1.0
    # the longest time an estimate stays below its rotor's yaw-held limit 1 - L*_i (hover, arm
    # stowed) without a latch: what an estimate-triggered switch past that limit would see
    thr = yaw_held_thresholds(f.scenario.vehicle, f.scenario.structure)
    unl = est > EFFECTIVENESS_FLOOR
    row["below_limit_s"] = max(longest_run((est[:, i] < thr[i]) & unl[:, i], log.t)
                               for i in range(4))  # fmt: skip
    return row


def yaw_held_thresholds(vehicle, structure: str = "six_dof") -> np.ndarray:
    """1 − L*_i (4,): the effectiveness at each rotor's yaw-held hover limit (arm stowed;
    :func:`aerialftc.systems.feasibility.feasibility_limit`; in the Crazyflie structure the
    PWM-level limit, the factor its faults and its FDD's estimate scale)."""
    from aerialftc.systems.feasibility import yaw_held_effectiveness

    return yaw_held_effectiveness(vehicle, level="pwm" if structure == "crazyflie" else "speed")


def _detections(rows, prefix: str = "") -> dict:
    """The detection figures of the loss flights ``rows`` (keys after ``prefix``): detected,
    missed, wrong rotor, and the latency's median, worst and best."""
    lat = np.array([r["latency_s"] for r in rows if r["outcome"] == "detected"])
    return {
        f"{prefix}detected": int(lat.size),
        f"{prefix}missed": sum(1 for r in rows if r["outcome"] == "missed"),
        f"{prefix}wrong_rotor": sum(1 for r in rows if r["outcome"] == "wrong"),
        f"{prefix}latency_median_s": float(np.median(lat)) if lat.size else float("nan"),
        f"{prefix}latency_worst_s": float(lat.max()) if lat.size else float("nan"),
        f"{prefix}latency_best_s": float(lat.min()) if lat.size else float("nan"),
    }


def summarise(rows) -> dict:
    """The figures of :func:`evaluate_detector` from its rows."""
    tot = [r for r in rows if r["kind"] == "total"]
    sev = [r for r in rows if r["kind"] == "severe"]
    neg = [r for r in rows if r["kind"] in ("partial", "none")]
    hours = sum(r["flown_s"] for r in neg) / 3600.0
    # a total- or severe-loss flight's time before its onset is fault-free flight too
    pre = sum(min(r["onset"], r["flown_s"]) for r in tot + sev) / 3600.0
    early = sum(1 for r in tot + sev if r["latched_rotor"] and r["latch_t"] <= r["onset"])
    fa = sum(1 for r in neg if r["outcome"] == "false alarm") + early
    # of them, in flights whose vehicle diverges or crashes even without the fault
    fa_lost = sum(1 for r in rows if r.get("fault_free_status", "completed") != "completed"
                  and (r["outcome"] == "false alarm" or r["latched_rotor"]
                       and r["latch_t"] <= r["onset"]))  # fmt: skip
    partial = [r for r in neg if r["kind"] == "partial"]
    return {
        "total_loss_flights": len(tot),
        **_detections(tot),
        "severe_loss_flights": len(sev),
        "severe_loss_range": ([min(r["loss"] for r in sev), max(r["loss"] for r in sev)]
                              if sev else []),  # fmt: skip
        **_detections(sev, "severe_"),
        "negative_flights": len(neg),
        "fault_free_flights": sum(1 for r in neg if r["kind"] == "none"),
        "partial_flights": len(partial),
        "partial_loss_range": ([min(r["loss"] for r in partial), max(r["loss"] for r in partial)]
                               if partial else []),  # fmt: skip
        "false_alarms": fa,
        "false_alarms_in_flights_lost_anyway": fa_lost,
        "negative_flight_hours": hours + pre,
        "false_alarms_per_flight_hour": fa / (hours + pre) if hours + pre > 0 else float("nan"),
        "lowest_partial_estimate": (min(r["min_estimate"] for r in partial) if partial
                                    else float("nan")),  # fmt: skip
        "longest_below_limit_s": max((r["below_limit_s"] for r in neg), default=float("nan")),
        "below_limit_10ms_flights": sum(1 for r in neg if r["below_limit_s"] >= 0.01),
        "beyond_limit": [{"loss": r["loss"], "latched_rotor": r["latched_rotor"],
                          "after_s": r["latch_t"] - r["onset"], "status": r["status"]}
                         for r in rows if r["kind"] == "beyond"],  # fmt: skip
    }


def evaluate_detector(recipe, model_path=None, *, n_random=None, n_long=None,
                      named: bool = True, seed=None,
                      progress: bool = False) -> tuple[list, dict]:  # fmt: skip
    """Fly the recipe's held-out flights (``test_seed``; ``n_random`` / ``n_long`` default
    to the recipe's ``test_flights`` / ``test_long_flights``; ``seed`` to its ``test_seed``
    — another seed gives other flights, never a training one unless it is the recipe's
    ``seed``; with ``named``, also
    :func:`named_flights`) with the model of ``model_path`` (default: the vehicle's shipped
    one) in the loop; returns (rows, summary)."""
    from aerialftc.fdd.system import load_model, shipped_model_path

    model_path = shipped_model_path(recipe.vehicle) if model_path is None else Path(model_path)
    if load_model(model_path).detector is None:
        raise ValueError(f"FDD model {model_path} has no total-loss detector")
    n_random = recipe.test_flights if n_random is None else n_random
    n_long = recipe.test_long_flights if n_long is None else n_long
    seed = recipe.test_seed if seed is None else seed
    flights = detector_flights(recipe, seed, n_random, n_long, model_path)
    if named:
        flights += named_flights(recipe, model_path)
    rows = []
    for j, f in enumerate(flights):
        row = score_flight(f, fly_flight(f))
        if row["outcome"] in ("false alarm", "wrong"):  # is the vehicle lost without a fault?
            row["fault_free_status"] = fly_flight(replace(f, scenario=f.scenario.replace(
                faults=()))).status  # fmt: skip
        rows.append(row)
        if progress and (j + 1) % 25 == 0:
            print(f"  flown {j + 1}/{len(flights)}", flush=True)
    return rows, summarise(rows)


def write_evaluation(rows, summary, out_dir) -> Path:
    """DIR/detector_eval.csv (one row per flight) and DIR/detector_eval.json (the summary)."""
    import csv

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(out / "detector_eval.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    (out / "detector_eval.json").write_text(json.dumps(summary, indent=2) + "\n")
    return out


def format_summary(s: dict) -> str:
    """The evaluation's figures as text lines."""
    return "\n".join([
        f"total losses: {s['total_loss_flights']} flights, {s['detected']} detected, "
        f"{s['missed']} missed, {s['wrong_rotor']} wrong rotor",
        f"latency: median {1e3 * s['latency_median_s']:.0f} ms, worst "
        f"{1e3 * s['latency_worst_s']:.0f} ms, best {1e3 * s['latency_best_s']:.0f} ms",
        *([f"severe losses {s['severe_loss_range']}: {s['severe_loss_flights']} flights, "
           f"{s['severe_detected']} detected, {s['severe_missed']} missed, "
           f"{s['severe_wrong_rotor']} wrong rotor; latency median "
           f"{1e3 * s['severe_latency_median_s']:.0f} ms, worst "
           f"{1e3 * s['severe_latency_worst_s']:.0f} ms"] if s.get("severe_loss_flights")
          else []),
        f"false alarms: {s['false_alarms']} ({s['false_alarms_in_flights_lost_anyway']} in "
        f"flights that diverge or crash without the fault too) in "
        f"{s['negative_flight_hours']:.2f} flight-hours "
        f"({s['fault_free_flights']} fault-free, {s['partial_flights']} partial-loss flights, "
        f"losses {s['partial_loss_range']}, and the total-loss flights before their onset)",
        f"lowest estimate of a partially lost rotor: {s['lowest_partial_estimate']:.3f}; "
        f"{s['below_limit_10ms_flights']} fault-free or partial-loss flights hold an estimate "
        f"below its rotor's yaw-held limit for 10 ms or more (longest "
        f"{1e3 * s['longest_below_limit_s']:.0f} ms)",
        *(f"beyond the yaw-held limit: rotor 1 losing {b['loss']:.0%}: "
          + (f"latched rotor {b['latched_rotor']} {1e3 * b['after_s']:.0f} ms after the onset"
             if b["latched_rotor"] else "not latched") + f" ({b['status']})"
          for b in s["beyond_limit"]),
    ])  # fmt: skip


__all__ = ["DetectorFlight", "detector_flights", "evaluate_detector", "flight_data",
           "format_summary", "named_flights", "score_flight", "summarise", "train_detector",
           "write_evaluation"]  # fmt: skip
