"""Choosing gains from a Pareto front (Ch 5.5, 7.2.1).

Objectives are first normalised over the front to [0, 1] (min → 0, max → 1; a constant
objective → 0). The methods:

``thesis``
    The thesis's sequence of ranges over three families of indices: ``error`` (IAE, ITAE, ISE,
    ITSE, any span), ``control`` (IACI, ITACI, ISCI, ITSCI) and ``chattering`` (every other
    index: IFAP, IFACO, ...). Each stage but the last keeps the fraction ``keep`` of the
    remaining members with the smallest worst normalised index of its family (any DoF); the
    last returns the member with the smallest sum of its family's normalised indices. A stage
    without objectives of its family is skipped. The order is ``order``:

    * Ch 5.5 (the default, :data:`ORDER_CH5`): "a desired error range for each DoF could be
      selected using the IAE indices. A desired range of the control input indices ... From
      this range, the particle resulting in the low chattering": error, control, chattering.
    * Ch 6.6 and 7.2.1 (:data:`ORDER_CH6`): "first selecting a small error range, based on the
      IAE_n and IAE_f indices for each DoF and then choosing controller gains that result in
      low chattering using the IFAP indices, and low control inputs using the IACI indices";
      7.2.1: low ITAE_n / ITAE_f first, then low IFAP and IFACO: error, chattering, control.
``knee``
    The member closest (Euclidean) to the ideal point in normalised objectives.
``weighted``
    The smallest weighted sum of normalised objectives (equal weights unless given).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from aerialftc.tuning.problem import parse_objective

METHODS = ("thesis", "knee", "weighted")
FAMILIES = ("error", "control", "chattering")
ORDER_CH5 = ("error", "control", "chattering")  # Ch 5.5
ORDER_CH6 = ("error", "chattering", "control")  # Ch 6.6, 7.2.1
_ERROR = ("IAE", "ITAE", "ISE", "ITSE")
_CONTROL = ("IACI", "ITACI", "ISCI", "ITSCI")


def index_family(name: str) -> str:
    """``"error"``, ``"control"`` or ``"chattering"`` for an index name (``"IAE"``)."""
    if name in _ERROR:
        return "error"
    if name in _CONTROL:
        return "control"
    return "chattering"


def read_front(path) -> tuple[list[str], np.ndarray, list[str], np.ndarray]:
    """(variable labels, X (n, d), objective labels, F (n, m)) of a front.csv."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise ValueError(f"{path}: empty front file")
    header = rows[0]
    n_obj = sum(1 for h in header if _is_objective(h))
    data = np.array([[float(v) for v in r] for r in rows[1:]], dtype=float).reshape(-1, len(header))
    d = len(header) - n_obj
    return header[:d], data[:, :d], header[d:], data[:, d:]


def _is_objective(label: str) -> bool:
    base = label.rsplit("_", 1)[0]
    try:
        parse_objective(base)
    except ValueError:
        return False
    return True


def _index_name(label: str) -> str:
    return parse_objective(label.rsplit("_", 1)[0])[0]


def normalise(F: np.ndarray) -> np.ndarray:
    """Each column to [0, 1] over the front (a constant column → 0)."""
    F = np.asarray(F, float)
    lo, hi = F.min(axis=0), F.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    return (F - lo) / span


def select(
    F: np.ndarray,
    labels,
    method: str = "thesis",
    *,
    keep: float = 0.25,
    weights=None,
    order=ORDER_CH5,
) -> int:
    """Row of the chosen member of a front.

    Parameters
    ----------
    F : (n, m) array
        Objectives of the front.
    labels : sequence of str
        Objective labels (``"IAE_X"``, ``"IAE_n_Z"``, ...).
    method : {"thesis", "knee", "weighted"}
    keep : float in (0, 1]
        Fraction kept by each range stage of the thesis method (at least one member).
    weights : mapping, optional
        Weighted method: index name (``"IAE"``) or full label → weight; missing → 1.
    order : sequence of {"error", "control", "chattering"}
        Thesis method: the order of the stages (module docstring), each family once.

    Returns
    -------
    int
    """
    F = np.atleast_2d(np.asarray(F, float))
    if len(F) == 0:
        raise ValueError("front: no members to choose from")
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if not (0.0 < keep <= 1.0):
        raise ValueError(f"keep must lie in (0, 1], got {keep!r}")
    order = tuple(order)
    if sorted(order) != sorted(FAMILIES):
        raise ValueError(f"order must name {', '.join(FAMILIES)} once each, got {order!r}")
    Fn = normalise(F)
    names = [_index_name(lab) for lab in labels]
    if method == "knee":
        return int(np.argmin(np.linalg.norm(Fn, axis=1)))
    if method == "weighted":
        weights = dict(weights or {})
        unknown = sorted(set(weights) - set(names) - set(labels))
        if unknown:
            raise ValueError(f"weights: unknown objective(s) {', '.join(unknown)}")
        w = np.array(
            [weights.get(lab, weights.get(n, 1.0)) for lab, n in zip(labels, names, strict=True)]
        )
        return int(np.argmin(Fn @ w))
    rows = np.arange(len(F))
    families = [index_family(n) for n in names]
    stages = [[j for j, f in enumerate(families) if f == family] for family in order]
    stages = [cols for cols in stages if cols]  # a family without objectives is skipped
    for cols in stages[:-1]:
        worst = Fn[np.ix_(rows, cols)].max(axis=1)
        n_keep = max(1, int(np.ceil(keep * len(rows))))
        rows = rows[np.argsort(worst, kind="stable")[:n_keep]]
    if not stages:
        return int(rows[0])
    return int(rows[np.argmin(Fn[np.ix_(rows, stages[-1])].sum(axis=1))])


def pick(
    run_dir, method: str = "thesis", *, out=None, keep: float = 0.25, weights=None, order=ORDER_CH5
):
    """Choose gains from ``run_dir/front.csv`` and write a scenario that ``aerialftc fly`` flies.

    The file is the run's scenario (``run_dir/scenario.toml``) with the chosen gains as
    ``[controller] name`` and ``[controller.gains]``, headed by a comment naming the member.

    Returns
    -------
    (row, scenario, path)
    """
    from aerialftc.scenario import load_scenario
    from aerialftc.tuning.user import gains_mapping, tuning_problem

    run = Path(run_dir)
    if not (run / "front.csv").is_file() or not (run / "run.json").is_file():
        raise ValueError(f"{run} is not a finished tuning run (front.csv, run.json)")
    import json

    settings = json.loads((run / "run.json").read_text())
    var_labels, X, obj_labels, F = read_front(run / "front.csv")
    if len(X) == 0:
        raise ValueError(f"{run}/front.csv has no feasible members")
    row = select(F, obj_labels, method, keep=keep, weights=weights, order=order)
    base = load_scenario(run / "scenario.toml")
    problem = tuning_problem(base, settings["controller"])  # a user controller's too
    scenario = problem.scenario_for(X[row])
    # A scenario file holds finite numbers only: a fixed gain at +inf (α_max, "no ceiling") is
    # left out and resolves to the default again; the round trip is checked below.
    finite = {k: v for k, v in scenario.gains.items() if np.all(np.isfinite(v))}
    written = scenario.replace(gains=finite)
    path = Path(out) if out else run / "gains.toml"
    summary = ", ".join(f"{lab} {v:.4g}" for lab, v in zip(obj_labels, F[row], strict=True))
    header = (
        f"# gains chosen from {run / 'front.csv'} row {row} by the {method!r} method\n# {summary}\n"
    )
    path.write_text(header + written.to_toml())
    chosen = problem.gains(X[row])  # a dict for a user controller, else the dataclass
    again, chosen = gains_mapping(load_scenario(path)), getattr(chosen, "as_dict", lambda: chosen)()
    for key, value in chosen.items():
        if not np.array_equal(np.asarray(again[key], float), np.asarray(value, float)):
            raise ValueError(f"pick: {path} does not reproduce gain {key} of row {row}")
    return row, scenario, path


__all__ = [
    "FAMILIES",
    "METHODS",
    "ORDER_CH5",
    "ORDER_CH6",
    "index_family",
    "normalise",
    "pick",
    "read_front",
    "select",
]
