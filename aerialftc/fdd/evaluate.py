"""Training the three FDD structures and comparing them on held-out flights (Ch 7.3.4).

:func:`train_model` trains one structure (``two_net``, ``one_net``, ``bank``; Figs 3.3-3.5) with
one network kind (feed-forward or cascade, Figs 3.6-3.7) and one algorithm (LM or BR) on an
:class:`~aerialftc.fdd.data.FddDataset`. :func:`evaluate_model` scores a model on held-out
flights, running the same filter as the loop:

* ``rmse``: root-mean-square error of the filtered estimate against f_e, all rows and rotors;
* ``delay_s``: mean over the fault flights of the time after the onset until the faulty rotor's
  estimate first comes within 0.02 of the truth (a flight where it never does counts its whole
  remaining time, so the mean is a lower bound then, and ``undetected`` counts them);
* ``false_alarm_rate``: over the fault-free flights, the fraction of (flight, rotor) pairs whose
  estimate stays below 0.95 for more than 0.5 s at a stretch.

:func:`compare` runs the grid structure × network × algorithm and returns the table rows.
"""

from __future__ import annotations

import csv
import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aerialftc.fdd.data import ACCEL_COLUMNS, FddDataset, longest_run
from aerialftc.fdd.inference import export_weights
from aerialftc.fdd.networks import KINDS, NetworkSpec
from aerialftc.fdd.system import (
    DEFAULT_ALPHA,
    NET_ROLES,
    STRUCTURES,
    FddModel,
    fault_net_inputs,
    filter_estimates,
    sysid_columns,
)
from aerialftc.fdd.training import train

EVAL_ALGORITHMS = ("lm", "br")
DETECT_TOLERANCE = 0.02  # |f̂ − f_e| that counts as detected
ALARM_LEVEL = 0.95  # estimate below this ...
ALARM_DURATION = 0.5  # s ... for longer than this is a false alarm on a fault-free flight
CSV_COLUMNS = ("structure", "network", "training", "rmse", "delay_s", "false_alarm_rate")


@dataclass(frozen=True)
class TrainConfig:
    """Sizes and budgets for :func:`train_model` (small defaults: affordable on 2 cores)."""

    hidden: tuple[int, ...] = (10,)
    sysid_hidden: tuple[int, ...] = (10,)
    epochs: int = 60
    seed: int = 0
    alpha: float = DEFAULT_ALPHA
    val_fraction: float = 0.15  # of the flights, held out for LM early stopping
    num_threads: int = 1

    def __post_init__(self):
        if not isinstance(self.epochs, int) or self.epochs < 1:
            raise ValueError(f"epochs must be a positive integer, got {self.epochs!r}")
        if not 0 <= self.val_fraction < 1:
            raise ValueError(f"val_fraction must lie in [0, 1), got {self.val_fraction!r}")
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        object.__setattr__(self, "sysid_hidden", tuple(int(h) for h in self.sysid_hidden))


def _split_flights(data: FddDataset, fraction: float, seed: int):
    """Boolean row masks (train, val) with whole flights in the validation part."""
    n = data.n_flights
    n_val = int(round(fraction * n)) if n > 2 else 0
    rng = np.random.default_rng(seed)
    val_flights = rng.permutation(n)[:n_val]
    val = np.isin(data.flight, val_flights)
    return ~val, val


def _fit(spec, X, Y, algorithm, cfg, train_mask, val_mask, names, outputs, vehicle):
    kwargs = dict(algorithm=algorithm, epochs=cfg.epochs, seed=cfg.seed,
                  num_threads=cfg.num_threads)  # fmt: skip
    if algorithm == "lm" and val_mask.any():
        kwargs.update(X_val=X[val_mask], Y_val=Y[val_mask])
        X, Y = X[train_mask], Y[train_mask]
    else:
        kwargs.update(val_fraction=0.0)  # BR regularises instead; it trains on every flight
    res = train(spec, X, Y, **kwargs)
    return export_weights(res.model, feature_names=names, output_names=outputs, vehicle=vehicle)


def train_model(
    data: FddDataset, structure: str, network: str, algorithm: str, config: TrainConfig = None
) -> FddModel:
    """Train an FDD unit of ``structure`` from ``network`` nets with ``algorithm``.

    ``two_net``: the system-identification net is trained on the fault-free rows (all f_e = 1)
    to predict the accelerations, then the fault net on the residuals and U of every row.
    ``bank``: four single-output nets on the same inputs (so they share the input scaling).

    Example
    -------
    >>> model = train_model(data, "bank", "feedforward", "br", TrainConfig(hidden=(10,)))
    """
    cfg = config or TrainConfig()
    if structure not in STRUCTURES:
        raise ValueError(f"structure must be one of {STRUCTURES}, got {structure!r}")
    if network not in KINDS:
        raise ValueError(f"network must be one of {KINDS}, got {network!r}")
    if algorithm not in ("lm", "br", "adam"):
        raise ValueError(f"algorithm must be lm, br or adam, got {algorithm!r}")
    X, Y = np.asarray(data.X, float), np.asarray(data.Y, float)
    names = data.feature_names
    n = X.shape[1]
    tr, va = _split_flights(data, cfg.val_fraction if algorithm != "br" else 0.0, cfg.seed)
    if algorithm == "br":
        tr, va = np.ones(len(X), bool), np.zeros(len(X), bool)
    rotors = ("f_e1", "f_e2", "f_e3", "f_e4")
    fit = dict(algorithm=algorithm, cfg=cfg, vehicle=data.vehicle)
    nets = {}
    if structure == "one_net":
        spec = NetworkSpec(network, n, cfg.hidden, 4)
        nets["fault"] = _fit(spec, X, Y, train_mask=tr, val_mask=va, names=names,
                             outputs=rotors, **fit)  # fmt: skip
    elif structure == "bank":
        spec = NetworkSpec(network, n, cfg.hidden, 1)
        for i, role in enumerate(NET_ROLES["bank"]):
            nets[role] = _fit(spec, X, Y[:, i : i + 1], train_mask=tr, val_mask=va,
                              names=names, outputs=(rotors[i],), **fit)  # fmt: skip
    else:
        cols = sysid_columns(n)
        healthy = np.all(Y >= 1.0 - 1e-12, axis=1)
        if healthy.sum() < 10:
            raise ValueError("two_net needs fault-free rows to train the identification net")
        A = X[:, list(ACCEL_COLUMNS)]
        spec = NetworkSpec(network, len(cols), cfg.sysid_hidden, len(ACCEL_COLUMNS))
        nets["sysid"] = _fit(spec, X[healthy][:, cols], A[healthy], train_mask=tr[healthy],
                             val_mask=va[healthy], names=tuple(names[c] for c in cols),
                             outputs=("Z_acc", "roll_acc", "pitch_acc", "yaw_acc"),
                             **fit)  # fmt: skip
        Xf = fault_net_inputs(X, nets["sysid"].forward(X[:, cols]))
        spec = NetworkSpec(network, Xf.shape[1], cfg.hidden, 4)
        fnames = ("r_Z_acc", "r_roll_acc", "r_pitch_acc", "r_yaw_acc", "U1", "U2", "U3", "U4")
        nets["fault"] = _fit(spec, Xf, Y, train_mask=tr, val_mask=va, names=fnames,
                             outputs=rotors, **fit)  # fmt: skip
    info = {"network": network, "algorithm": algorithm, "hidden": list(cfg.hidden),
            "sysid_hidden": list(cfg.sysid_hidden), "epochs": cfg.epochs, "seed": cfg.seed,
            "n_samples": int(len(X)), "n_flights": int(data.n_flights),
            "structure": _flown_structure(data)}  # fmt: skip
    period = _control_period(data)
    return FddModel(
        structure=structure,
        nets=nets,
        vehicle=data.vehicle,
        feature_names=names,
        alpha=cfg.alpha,
        period=period,
        info=info,
    )


def _flown_structure(data: FddDataset) -> str:
    """The control structure the data's flights were flown in (six-DoF or Crazyflie)."""
    try:
        return str(data.scenario(0).structure)
    except ValueError:
        return "six_dof"


def _control_period(data: FddDataset) -> float:
    try:
        return float(data.scenario(0).control_period)
    except ValueError:
        return 0.002


def flight_estimates(model: FddModel, data: FddDataset, i: int):
    """``(t, estimate, truth)`` of flight ``i``, filtered as the loop does at the data's rate."""
    rows = data.flight_rows(i)
    t = data.t[rows]
    dt = float(np.median(np.diff(t))) if len(t) > 1 else model.period
    est = filter_estimates(model.raw_estimate(data.X[rows]), model.alpha_for(dt))
    return t, est, data.Y[rows]


def evaluate_model(model: FddModel, data: FddDataset) -> dict:
    """``rmse``, ``delay_s``, ``false_alarm_rate`` (see the module docstring), ``undetected``."""
    if model.vehicle != data.vehicle:
        raise ValueError(f"model is for {model.vehicle!r}, data for {data.vehicle!r}")
    sq, count, delays, undetected, alarms, pairs = 0.0, 0, [], 0, 0, 0
    for i in range(data.n_flights):
        t, est, truth = flight_estimates(model, data, i)
        if len(t) == 0:
            continue
        sq += float(((est - truth) ** 2).sum())
        count += est.size
        rotor, t_f = int(data.fault_rotor[i]), float(data.fault_t[i])
        if rotor == 0:
            for r in range(4):
                pairs += 1
                alarms += longest_run(est[:, r] < ALARM_LEVEL, t) > ALARM_DURATION
        elif t_f < t[-1]:
            after = t >= t_f
            ok = np.abs(est[after, rotor - 1] - truth[after, rotor - 1]) <= DETECT_TOLERANCE
            if ok.any():
                delays.append(float(t[after][np.argmax(ok)] - t_f))
            else:
                delays.append(float(t[-1] - t_f))
                undetected += 1
    return {
        "rmse": float(np.sqrt(sq / count)) if count else float("nan"),
        "delay_s": float(np.mean(delays)) if delays else float("nan"),
        "false_alarm_rate": float(alarms / pairs) if pairs else float("nan"),
        "undetected": undetected,
    }


def compare(
    train_data: FddDataset,
    test_data: FddDataset,
    *,
    structures=STRUCTURES,
    networks=KINDS,
    algorithms=EVAL_ALGORITHMS,
    config: TrainConfig = None,
    progress: bool = False,
) -> tuple[list[dict], dict]:
    """Train and score every structure × network × algorithm; ``(rows, models)``.

    The held-out flights must come from other seeds than the training flights (checked).
    """
    shared = set(train_data.seeds) & set(test_data.seeds)
    if shared:
        raise ValueError(f"test flights share seeds with the training flights: {sorted(shared)}")
    rows, models = [], {}
    for s, n, a in itertools.product(structures, networks, algorithms):
        model = train_model(train_data, s, n, a, config)
        scores = evaluate_model(model, test_data)
        rows.append({"structure": s, "network": n, "training": a, **scores})
        models[(s, n, a)] = model
        if progress:
            print(f"  {s:8s} {n:11s} {a}: rmse {scores['rmse']:.4f}, delay "
                  f"{scores['delay_s']:.3f} s, false alarms {scores['false_alarm_rate']:.2f}",
                  flush=True)  # fmt: skip
    return rows, models


def format_table(rows) -> str:
    """The comparison as a fixed-width text table."""
    head = f"{'structure':9s} {'network':11s} {'training':8s} {'rmse':>8s} {'delay_s':>8s} "
    head += f"{'false_alarm':>11s}"
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r['structure']:9s} {r['network']:11s} {r['training']:8s} {r['rmse']:8.4f} "
            f"{r['delay_s']:8.3f} {r['false_alarm_rate']:11.2f}"
        )
    return "\n".join(lines)


def write_csv(rows, path) -> Path:
    path = Path(path)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: r[k] for k in CSV_COLUMNS})
    return path


def best_row(rows) -> dict:
    """The row with the lowest RMSE."""
    return min(rows, key=lambda r: np.nan_to_num(r["rmse"], nan=np.inf))
