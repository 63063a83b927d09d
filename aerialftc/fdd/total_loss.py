"""The neural FDD's total-loss detector (issue 28): a small net beside the effectiveness
estimator that diagnoses a rotor lost whole (propeller gone, ``kind = "total"``) and latches.

Why a second net. The shipped estimators (the bank of Fig 3.5) were trained on losses up to
30 % of a rotor's speed, the yaw-held limit; after a total loss their estimate of the lost rotor
falls only slowly (LARGE_AM, ``am-hover-fault``, rotor 1 lost at 9 s: 0.77 after 0.1 s, 0.52
after 0.3 s) and the vehicle diverges 0.49 s after the onset under the sliding-mode controllers.
Retraining the estimators would change every neural-FDD flight; the detector leaves them as
they are (a flight in which it does not fire is bit for bit today's) and overrides only the
lost rotor's estimate.

Inputs: the estimator's own features (:func:`aerialftc.fdd.data.fdd_features`: φ, θ, ψ, their
rates and angular accelerations, Z̈, the previous commanded U1..U4, the arm's q, q̇), at the
same control instants. Network: one feed-forward net (tanh hidden layer, linear output; min-max
input scaling folded into the weights, :class:`~aerialftc.fdd.inference.NumpyNet`) with 4
outputs, the logits z_i of "rotor i is lost whole", trained with PyTorch on a binary
cross-entropy (:func:`train_detector`). LARGE_AM's is trained to report a severe partial loss
(34-95 %, past the yaw-held limit, where the estimator's estimate saturates and an
estimate-triggered switch comes late or never) as lost too: the vehicle then flies as after a
total loss, the rotor commanded off (:mod:`aerialftc.fdd.detector`).

Rule (:func:`total_loss_update_into`, one kernel for the Drake block and the fast engine):

* per rotor, a count of consecutive updates with z_i > ``threshold`` (reset to 0 by an update
  at or below it);
* when a count reaches ``confirm`` the rotor is diagnosed lost (of several at once, the one of
  largest z_i), and the detector **latches**: a total loss does not heal in these scenarios
  (no scenario's ``total`` fault has an ``until`` or on/off cycle here; an intermittent total
  loss is outside what the detector is for), so the diagnosis is held to the end of the flight;
* from the latch on, the FDD's whole state is held: the lost rotor's EMA is set to 0 (its
  estimate is then clip(0) = :data:`~aerialftc.fdd.inference.EFFECTIVENESS_FLOOR` = 1e-3, what
  the perfect FDD gives for a total loss), the other three keep the estimate they had at the
  latch (their nets were trained on yaw-held flight, and the reduced-attitude flight that
  follows a total loss is outside their data), and neither the estimator nor the detector runs
  again. One total loss per flight: a second rotor lost after the first (or a pair lost at
  once) is diagnosed as the one rotor whose count first reaches ``confirm``.

The detector is stored in the FDD model bundle beside the estimator's nets
(:class:`aerialftc.fdd.system.FddModel`, ``detector``); a bundle without one flies as before.
The shipped one is made by ``aerialftc fdd ship-detector VEHICLE`` from the recipe in
:mod:`aerialftc.fdd.ship` and measured on held-out flights by ``aerialftc fdd evaluate-detector
VEHICLE`` (:func:`aerialftc.fdd.detector.evaluate_detector`). Training: fast-engine flights
with the estimator in the loop (random 4 s flights and whole long missions, 55 % with a total
loss of a random rotor — for LARGE_AM half of them a severe partial loss of 34-95 % instead and
a quarter of both a diagonal pair, reported lost alike —, 30 % a partial loss up to the
yaw-held limit, 15 % none), Adam on a
binary cross-entropy, 16 tanh neurons; ``confirm`` = 5 updates (10 ms) and the threshold 5
logits above the largest value 5 consecutive logits reach in the training flights that must
not fire. Measured on the recipes' held-out flights (fast engine): LARGE_AM 65 of 65 total
losses latched, latency median 11 ms, worst 19 ms, 54 of 54 severe ones (12 / 714 ms), no
false alarm in 1.73 flight-hours;
CRAZYFLIE 148 of 148, 19 / 24 ms, none in 0.59 h; CRAZYFLIE_AM 147 of 149, 20 / 24 ms, 3 false
alarms in 0.57 h, all in flights whose vehicle diverges without any fault (docs/commands.md,
DESIGN-NOTES.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from aerialftc.fdd.inference import EFFECTIVENESS_FLOOR, NumpyNet, dense_forward_into
from aerialftc.jit import loop_njit

DETECTOR_STATE = 8  # per rotor: the count of updates above the threshold (4), latched (4)


@dataclass(frozen=True)
class TotalLossDetector:
    """A trained total-loss detector: ``net`` (n_features → 4 logits), the logit
    ``threshold``, the number ``confirm`` of consecutive updates above it that latch, and
    ``info`` (provenance: the recipe, the data, the measured figures)."""

    net: NumpyNet
    threshold: float
    confirm: int
    info: dict = field(default_factory=dict)

    def __post_init__(self):
        if not isinstance(self.net, NumpyNet):
            raise ValueError(f"TotalLossDetector.net must be a NumpyNet, got "
                             f"{type(self.net).__name__}")  # fmt: skip
        if self.net.spec.n_out != 4:
            raise ValueError(f"TotalLossDetector.net must have 4 outputs (one logit per rotor), "
                             f"got {self.net.spec.n_out}")  # fmt: skip
        if not np.isfinite(self.threshold):
            raise ValueError(f"TotalLossDetector.threshold must be finite, got {self.threshold!r}")
        if isinstance(self.confirm, bool) or int(self.confirm) != self.confirm or self.confirm < 1:
            raise ValueError(f"TotalLossDetector.confirm must be a positive integer, got "
                             f"{self.confirm!r}")  # fmt: skip
        object.__setattr__(self, "threshold", float(self.threshold))
        object.__setattr__(self, "confirm", int(self.confirm))

    @property
    def params(self) -> np.ndarray:
        """[threshold, confirm] as :func:`total_loss_update_into` takes them."""
        return np.array([self.threshold, float(self.confirm)])

    def logits(self, features) -> np.ndarray:
        """z (4,) or (B, 4) for features (n,) or (B, n)."""
        return self.net.forward(features)

    def replay(self, features) -> tuple[int, int]:
        """(update index of the latch, rotor 0..3) of the rule run over a flight's feature rows
        (N, n), or (-1, -1) when it does not fire (offline, on logged features)."""
        X = np.ascontiguousarray(np.asarray(features, dtype=float).reshape(-1,
                                                                           self.net.spec.n_in))
        W, c, sizes, widths = self.net.dense
        par, seen, z = self.params, np.empty(int(widths[-1])), np.empty(4)
        state = np.zeros(DETECTOR_STATE)
        for k in range(len(X)):  # the in-loop kernel, update after update
            lost = total_loss_update_into(W, c, sizes, widths, par, X[k], seen, z, state)
            if lost >= 0:
                return k, int(lost)
        return -1, -1


@loop_njit
def total_loss_update_into(W, c, sizes, widths, par, x, seen, z, state):
    """One update of the total-loss rule (kernel; module docstring): the net's logits of the
    features ``x`` into ``z`` (4,), the counts ``state[0:4]`` and the latch flags
    ``state[4:8]`` updated in place; ``par`` = [threshold, confirm]. Returns the rotor index
    (0..3) latched by this update, else -1. Call it only while nothing is latched."""
    dense_forward_into(W, c, sizes, widths, x, seen, z)
    threshold, confirm = par[0], par[1]
    best, best_z = -1, 0.0
    for i in range(4):
        if z[i] > threshold:
            state[i] += 1.0
        else:
            state[i] = 0.0
        if state[i] >= confirm and (best < 0 or z[i] > best_z):
            best, best_z = i, z[i]
    if best >= 0:
        state[4 + best] = 1.0
    return best


@loop_njit
def any_latched(state) -> bool:
    """Whether the detector state (8,) holds a latched rotor (kernel)."""
    for i in range(4):
        if state[4 + i] > 0.5:
            return True
    return False


def latch_times(estimate, t) -> np.ndarray:
    """Per rotor, the first time of a logged estimate (N, 4) at the latched value (the floor,
    which the EMA of an estimator never reaches while its net's output stays above it), NaN
    where none: when a flown detector fired, read from its flight log."""
    est = np.asarray(estimate, dtype=float)
    out = np.full(4, np.nan)
    for i in range(4):
        hit = np.flatnonzero(est[:, i] <= EFFECTIVENESS_FLOOR)
        if hit.size:
            out[i] = float(np.asarray(t)[hit[0]])
    return out


__all__ = ["DETECTOR_STATE", "TotalLossDetector", "any_latched", "latch_times",
           "total_loss_update_into"]  # fmt: skip
