"""The arm's sampling motions and the sources that play them (Ch 3.8, 3.3.1's min-snap).

A sampling motion is rest → target → rest, min-snap each way with a hold between
(:class:`ArmMotion`), in task space (the EE in the arm base frame O_0, flown through the CLIK
of :mod:`aerialftc.systems.clik`) or in joint space (the 1-DoF Crazyflie arm). Targets are
checked for reach and the arm plane here (:func:`check_reachable`, :func:`planar_ik`).

Systems
-------
``EndEffectorPathSource(windows)``
    Output ``ee_reference`` (6) in O_0: the stowed EE position at rest, and in each sampling
    window the min-snap extend / hold / retract path of :func:`arm_sampling_motion`.
``JointScheduleSource(vehicle, windows)``
    Output ``joint_reference`` (2n) directly, from :func:`arm_joint_motion` windows — the 1-DoF
    Crazyflie arm is positioned by its one joint angle (Ch 2.3.1), no inverse kinematics needed.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from aerialftc.systems.clik import PLANE_TOL, ArmKinematics
from aerialftc.systems.trajectory import (
    eval_poly,
    eval_segment_into,
    minsnap_segment,
    poly_derivative,
)
from aerialftc.vehicles import ArmParams, Vehicle

# -- sampling motions ----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ArmMotion:
    """Rest → target → rest, min-snap (eqs 3.2-3.3, rest-to-rest) each way with a hold between.

    ``space`` is "task" (positions in O_0, m) or "joint" (angles, rad). Local time τ runs from 0
    (start of the extension) to :attr:`duration`; outside it the motion rests at ``rest``.
    """

    space: str
    rest: np.ndarray
    target: np.ndarray
    t_extend: float  # s
    t_hold: float  # s
    t_retract: float  # s
    _extend: np.ndarray = field(init=False, repr=False)
    _retract: np.ndarray = field(init=False, repr=False)
    _extend_rate: np.ndarray = field(init=False, repr=False)  # poly_derivative of each, once
    _retract_rate: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        if self.space not in ("task", "joint"):
            raise ValueError(f"ArmMotion.space must be 'task' or 'joint', got {self.space!r}")
        for name in ("t_extend", "t_retract"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive and finite, got {v!r}")
        if not (np.isfinite(self.t_hold) and self.t_hold >= 0):
            raise ValueError(f"t_hold must be non-negative and finite, got {self.t_hold!r}")
        rest = np.array(self.rest, dtype=float)
        target = np.array(self.target, dtype=float)
        for a in (rest, target):
            a.flags.writeable = False
        object.__setattr__(self, "rest", rest)
        object.__setattr__(self, "target", target)
        object.__setattr__(self, "_extend", minsnap_segment(rest, target, self.t_extend))
        object.__setattr__(self, "_retract", minsnap_segment(target, rest, self.t_retract))
        object.__setattr__(self, "_extend_rate", poly_derivative(self._extend, 1))
        object.__setattr__(self, "_retract_rate", poly_derivative(self._retract, 1))

    @property
    def duration(self) -> float:
        return self.t_extend + self.t_hold + self.t_retract

    def evaluate(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity at local time ``tau`` (s)."""
        out = np.empty(2 * self.rest.size)
        self.evaluate_into(float(tau), out)
        return out[: self.rest.size], out[self.rest.size :]

    def evaluate_into(self, tau: float, out) -> None:
        """:meth:`evaluate` at ``tau`` written into ``out`` (2k: position, then velocity): one
        compiled Horner pass (:func:`eval_segment_into`) per piece, :meth:`evaluate_many`'s
        numbers to the bit; the per-step path of the arm's sources."""
        k = self.rest.size
        if tau <= 0.0 or tau >= self.duration:
            out[:k], out[k:] = self.rest, 0.0
        elif tau < self.t_extend:
            eval_segment_into(self._extend, self._extend_rate, tau, out)
        elif tau - (self.t_extend + self.t_hold) <= 0.0:
            out[:k], out[k:] = self.target, 0.0
        else:
            tau -= self.t_extend + self.t_hold
            eval_segment_into(self._retract, self._retract_rate, tau, out)

    def evaluate_many(self, tau) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`evaluate` at each of the local times ``tau`` (m,): positions and velocities
        (m, k), the same arithmetic elementwise (one Horner pass per piece, not a Python loop
        per time)."""
        tau = np.asarray(tau, dtype=float)
        k = self.rest.size
        p, v = np.tile(self.rest, (tau.size, 1)), np.zeros((tau.size, k))
        ext = (tau > 0.0) & (tau < self.t_extend)
        local = tau - (self.t_extend + self.t_hold)
        hold = (tau >= self.t_extend) & (local <= 0.0)
        ret = (local > 0.0) & (tau < self.duration)
        p[hold] = self.target
        for mask, seg, x in ((ext, self._extend, tau), (ret, self._retract, local)):
            if mask.any():
                p[mask] = eval_poly(seg, x[mask, None])
                v[mask] = eval_poly(seg, x[mask, None], 1)
        return p, v


def planar_ik(arm: ArmParams, target) -> np.ndarray:
    """Both elbow solutions (2, 2) of the 2-DoF arm reaching ``target`` (x_0, y_0), rad.

    Closed form of the DH forward kinematics x = L1 c1 + L2 c12, y = L1 s1 + L2 s12; rows are
    the elbow-negative (q2 ≤ 0) and elbow-positive solutions. Used for validation only.
    """
    L1, L2 = arm.link_lengths
    x, y = float(target[0]), float(target[1])
    c2 = np.clip((x * x + y * y - L1 * L1 - L2 * L2) / (2.0 * L1 * L2), -1.0, 1.0)
    sols = []
    for q2 in (-np.arccos(c2), np.arccos(c2)):
        q1 = np.arctan2(y, x) - np.arctan2(L2 * np.sin(q2), L1 + L2 * np.cos(q2))
        sols.append((np.pi - np.mod(np.pi - q1, 2 * np.pi), q2))
    return np.array(sols)


def check_reachable(arm: ArmParams, target, rest=None) -> np.ndarray:
    """Validate an EE target of the 2-DoF arm in O_0; returns it as an array, ValueError if not.

    Rejected: off the arm plane by more than 1 mm, farther from the shoulder than L1 + L2,
    nearer than |L1 − L2|, reachable only outside the joint limits, or (with ``rest``) a straight
    path from ``rest`` that passes inside the inner radius |L1 − L2|.
    """
    p = np.asarray(target, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"target_base_frame must be 3 finite numbers, got {target!r}")
    if arm.n_dof != 2:
        raise ValueError(f"a task-space target needs a 2-DoF arm, this one has {arm.n_dof}")
    L1, L2 = arm.link_lengths
    r, r_min, r_max = float(np.hypot(p[0], p[1])), abs(L1 - L2), L1 + L2
    if abs(p[2]) > PLANE_TOL:
        raise ValueError(f"target_base_frame {p.tolist()} is {abs(p[2]):.4g} m off the arm plane")
    if r > r_max:
        raise ValueError(
            f"target_base_frame {p.tolist()} is out of reach: {r:.4g} m from the shoulder "
            f"> L1 + L2 = {r_max:.4g} m"
        )
    if r < r_min:
        raise ValueError(
            f"target_base_frame {p.tolist()} is out of reach: {r:.4g} m from the shoulder "
            f"< |L1 - L2| = {r_min:.4g} m"
        )
    lo, hi = np.asarray(arm.joint_lower), np.asarray(arm.joint_upper)
    sols = planar_ik(arm, p)
    if not np.any(np.all((sols >= lo) & (sols <= hi), axis=1)):
        raise ValueError(f"target_base_frame {p.tolist()} needs joint angles beyond the limits")
    if rest is not None:
        a, b = np.asarray(rest, dtype=float)[:2], p[:2]
        d = b - a
        s = np.clip(-(a @ d) / max(d @ d, 1e-30), 0.0, 1.0)
        closest = float(np.linalg.norm(a + s * d))
        if closest < r_min - 1e-9:
            raise ValueError(
                f"the path to target_base_frame {p.tolist()} passes {closest:.4g} m from the "
                f"shoulder, inside the inner reach |L1 - L2| = {r_min:.4g} m"
            )
    return p


def stowed_ee_position(vehicle: Vehicle) -> np.ndarray:
    """EE position (3, m) in O_0 at the stowed joint angles."""
    return ArmKinematics(vehicle).position(np.asarray(vehicle.arm.stowed, dtype=float))


def arm_sampling_motion(
    vehicle: Vehicle, target_base_frame, t_extend: float, t_hold: float, t_retract: float
) -> ArmMotion:
    """Task-space sampling motion of the 2-DoF arm: stowed EE → ``target`` → stowed (min snap).

    Parameters
    ----------
    vehicle : Vehicle
        With a 2-DoF arm (LARGE_AM).
    target_base_frame : array_like, shape (3,)
        EE target in O_0 (m); z_0 within 1 mm of 0. For LARGE_AM x_0 points down, so
        (0.16, 0, 0) is 16 cm below the shoulder.
    t_extend, t_hold, t_retract : float
        Durations (s).

    Raises
    ------
    ValueError
        One line, if the target is out of reach (see :func:`check_reachable`).
    """
    if vehicle.arm is None:
        raise ValueError(f"vehicle {vehicle.name!r} has no arm")
    rest = stowed_ee_position(vehicle)
    target = check_reachable(vehicle.arm, target_base_frame, rest=rest)
    return ArmMotion("task", rest, target, t_extend, t_hold, t_retract)


def arm_joint_motion(
    vehicle: Vehicle, q_target, t_extend: float, t_hold: float, t_retract: float
) -> ArmMotion:
    """Joint-space sampling motion: stowed → ``q_target`` (rad) → stowed, min snap each way."""
    arm = vehicle.arm
    if arm is None:
        raise ValueError(f"vehicle {vehicle.name!r} has no arm")
    q = np.atleast_1d(np.asarray(q_target, dtype=float))
    if q.shape != (arm.n_dof,) or not np.all(np.isfinite(q)):
        raise ValueError(f"q_target must be {arm.n_dof} finite angles, got {q_target!r}")
    if np.any(q < arm.joint_lower) or np.any(q > arm.joint_upper):
        raise ValueError(
            f"q_target {q.tolist()} is outside the joint limits "
            f"[{list(arm.joint_lower)}, {list(arm.joint_upper)}]"
        )
    return ArmMotion("joint", np.asarray(arm.stowed, dtype=float), q, t_extend, t_hold, t_retract)


def _check_windows(windows, space: str, rest) -> tuple[list[float], list[ArmMotion]]:
    pairs = sorted(((float(t), m) for t, m in windows), key=lambda p: p[0])
    for t, m in pairs:
        if not isinstance(m, ArmMotion) or m.space != space:
            raise ValueError(f"windows must pair a start time with a {space}-space ArmMotion")
        if not np.isfinite(t):
            raise ValueError(f"window start time must be finite, got {t!r}")
        if rest is not None and not np.allclose(m.rest, rest, atol=1e-12):
            raise ValueError("windows must all rest at the same (stowed) position")
    for (t0, m0), (t1, _) in zip(pairs[:-1], pairs[1:], strict=True):
        if t1 < t0 + m0.duration:
            raise ValueError(
                f"sampling windows overlap: one starts at {t1} before {t0 + m0.duration}"
            )
    return [t for t, _ in pairs], [m for _, m in pairs]


def _motion_table(starts, motions, rest, times) -> np.ndarray:
    """(len(times), 2·k) [p | ṗ] of :func:`_motion_at` at each of ``times``: the rest pose with
    zero rate outside the windows, each window's motion evaluated only at its own times."""
    times = np.asarray(times, dtype=float)
    out = np.zeros((times.size, 2 * rest.size))
    out[:, : rest.size] = rest
    for t0, motion in zip(starts, motions, strict=True):
        inside = np.flatnonzero((times > t0) & (times < t0 + motion.duration))
        p, v = motion.evaluate_many(times[inside] - t0)  # as _motion_at(t) for t inside
        out[inside, : rest.size], out[inside, rest.size :] = p, v
    return out


def _motion_at(starts, motions, rest, t):
    k = bisect.bisect_right(starts, t) - 1
    if k < 0:
        return rest, np.zeros_like(rest)
    return motions[k].evaluate(t - starts[k])


def _motion_into(starts, motions, rest, t, out) -> None:
    """[p | ṗ] of :func:`_motion_at` at ``t`` into ``out`` (2·k), the rest pose written directly
    outside the windows (0 < t − t0 < duration, :meth:`ArmMotion.evaluate`'s own test): the
    per-step path of the sources, which are at rest most of a flight."""
    k, n = bisect.bisect_right(starts, t) - 1, rest.size
    if k >= 0 and 0.0 < t - starts[k] < motions[k].duration:
        motions[k].evaluate_into(t - starts[k], out)
    else:
        out[:n], out[n:] = rest, 0.0


# -- Drake systems -------------------------------------------------------------------------------


class EndEffectorPathSource(LeafSystem):
    """``ee_reference`` (6: position in O_0, velocity) from task-space sampling windows.

    Parameters
    ----------
    windows : sequence of (t_start, ArmMotion)
        Non-overlapping windows from :func:`arm_sampling_motion`; between them the output holds
        the stowed EE position with zero velocity.
    vehicle : Vehicle, optional
        Needed only when ``windows`` is empty (to know the stowed position).
    """

    def __init__(self, windows: Sequence, *, vehicle: Vehicle | None = None):
        super().__init__()
        windows = list(windows)
        if windows:
            rest = np.asarray(windows[0][1].rest, dtype=float)
        elif vehicle is not None:
            rest = stowed_ee_position(vehicle)
        else:
            raise ValueError("EndEffectorPathSource needs windows or a vehicle")
        self._starts, self._motions = _check_windows(windows, "task", rest)
        self._rest = rest
        self.DeclareVectorOutputPort(
            "ee_reference", 6, self._calc, prerequisites_of_calc={self.time_ticket()}
        )

    def reference_at(self, t: float) -> np.ndarray:
        p, v = _motion_at(self._starts, self._motions, self._rest, float(t))
        return np.concatenate([p, v])

    def reference_table(self, times) -> np.ndarray:
        """(len(times), 6) :meth:`reference_at` at each of ``times``."""
        return _motion_table(self._starts, self._motions, self._rest, times)

    def _calc(self, context: Context, output: BasicVector) -> None:
        _motion_into(self._starts, self._motions, self._rest, context.get_time(),
                     output.get_mutable_value())  # fmt: skip


class JointScheduleSource(LeafSystem):
    """``joint_reference`` (2n: q then q̇) from joint-space sampling windows (the 1-DoF arm).

    Parameters
    ----------
    vehicle : Vehicle
    windows : sequence of (t_start, ArmMotion)
        Non-overlapping windows from :func:`arm_joint_motion`; between them the stowed angles.
    """

    def __init__(self, vehicle: Vehicle, windows: Sequence):
        super().__init__()
        if vehicle.arm is None:
            raise ValueError(f"vehicle {vehicle.name!r} has no arm")
        rest = np.asarray(vehicle.arm.stowed, dtype=float)
        self._starts, self._motions = _check_windows(list(windows), "joint", rest)
        self._rest = rest
        self.DeclareVectorOutputPort(
            "joint_reference", 2 * rest.size, self._calc, prerequisites_of_calc={self.time_ticket()}
        )

    def reference_at(self, t: float) -> np.ndarray:
        q, qd = _motion_at(self._starts, self._motions, self._rest, float(t))
        return np.concatenate([q, qd])

    def reference_table(self, times) -> np.ndarray:
        """(len(times), 2n) :meth:`reference_at` at each of ``times``."""
        return _motion_table(self._starts, self._motions, self._rest, times)

    def _calc(self, context: Context, output: BasicVector) -> None:
        _motion_into(self._starts, self._motions, self._rest, context.get_time(),
                     output.get_mutable_value())  # fmt: skip


__all__ = [
    "ArmMotion",
    "EndEffectorPathSource",
    "JointScheduleSource",
    "arm_joint_motion",
    "arm_sampling_motion",
    "check_reachable",
    "planar_ik",
    "stowed_ee_position",
]
