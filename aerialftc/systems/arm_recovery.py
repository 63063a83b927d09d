"""The arm as a fault-recovery actuator (8.2), moved when the FDD reports a loss.

When the FDD's estimate f̂_i of some rotor's effectiveness drops below a threshold, the arm's
joint reference leaves the mission's (the CLIK's, or the joint schedule's) and moves to the
posture that unloads the diagnosed rotors most, :func:`aerialftc.systems.feasibility.
recovery_posture` (from the mixer 2.47 and the arm's mass properties, within the joint limits),
and holds it to the end of the flight. Scenario table ``[arm_recovery]``::

    [arm_recovery]
    threshold = 0.8    # move when some f̂_i < 0.8 (default: off; needs fdd perfect or nn)
    move_time = 1.5    # s, the move from the reference at the trigger to the posture

**The rule, at every control instant t_k** (discrete state, updated every control period):

* *diagnosed* ← diagnosed ∪ {i : f̂_i(t_k) < threshold} — latched: a rotor once diagnosed stays
  so (an intermittent fault or a noisy estimate that rises again does not move the arm back);
* when the diagnosed set differs from the one the arm is moving to, a move starts at t_k:
  from the joint reference the servo gets at t_k (the mission's, or the move in progress, where
  the arm is at t_k, not the move's target) to the recovery posture of the diagnosed set; the
  first move waits while t_k is inside a sampling window of the mission (t0 ≤ t_k < t0 +
  duration of an arm cycle), a later re-plan (a second rotor diagnosed) does not, since the
  later cycles are given up once the arm has moved. A re-plan starts from rest (the segment is
  rest-to-rest), so the reference rate steps to zero at t_k during a move in progress.

**The sample task:** a loss diagnosed during a sampling cycle lets that cycle finish (the arm
follows the mission's extend / hold / retract, the sample is taken) and the arm moves at the
first control instant after the window. Once it has moved, the later sampling cycles of the
mission are given up: the vehicle comes before the task, and the recovery posture is held to
the end (the log's ``samples_collected`` says what that costs).

**The move** is the rest-to-rest minimum-snap segment of eq 3.2-3.3 (the arm cycles' own
profile, :func:`aerialftc.systems.trajectory.minsnap_segment` on [0, 1]) in joint space:
q(t) = q_from + (q_to − q_from)·s((t − t_start)/T), q̇ = (q_to − q_from)·s'(·)/T, T =
``move_time``; the largest joint rate is 35/16·|q_to − q_from|/T (at mid-move). Both ends lie
within the joint limits and s runs monotonically through [0, 1], so every q(t) does too.

Functional core: :func:`recovery_update_into` (the discrete update) and
:func:`recovery_output_into` (the reference at t) are the kernels both engines call: the
:class:`ArmRecovery` LeafSystem here, and the fast engine's step loop
(:mod:`aerialftc.engine.step`). State layout (:func:`initial_state`, 3 + 2n): [target mask,
diagnosed mask, t_start, q_from (n), q_to (n)]; target mask 0: the mission's reference passes
through.

**The stow at the reduced-attitude switch** (:class:`ArmStow`, :func:`stow_update_into`): with
a held posture (``[ftc] arm_posture``) or after :class:`ArmRecovery` (an active
``[arm_recovery]`` under the switch) the same move starts at the control instant after the
switch fires, from the reference then to the stowed posture, under the stowed arm's relaxed
hover (:mod:`aerialftc.systems.reduced_attitude`).

System
------
``ArmRecovery(vehicle, spec, windows, *, period)``
    Inputs ``joint_reference`` (2n: the mission's q then q̇) and ``effectiveness_estimate``
    (4, the FDD's). Output ``joint_reference`` (2n, to the servo) and ``recovery_state``
    (3 + 2n, the state above).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from aerialftc.jit import loop_njit

STATE_HEAD = 3  # target mask, diagnosed mask, t_start
# the fast engine's recovery slot (its parameters' third entry; absent: the recovery alone):
# the stow at the switch alone (ArmStow under a held posture), or the recovery then the stow
# (ArmRecovery then ArmStow under the switch)
SLOT_STOW = 1.0
SLOT_RECOVERY_THEN_STOW = 2.0


@dataclass(frozen=True)
class ArmRecoverySpec:
    """The scenario's ``[arm_recovery]``: ``threshold`` None (off) or in (0, 1); ``move_time``
    (s, > 0)."""

    threshold: float | None = None
    move_time: float = 1.5  # s, chosen: about the arm cycles' extension (40 % of 4-4.6 s)

    def __post_init__(self):
        t = self.threshold
        if t is not None and not (isinstance(t, int | float) and 0.0 < t < 1.0):
            raise ValueError(f"arm_recovery.threshold must be in (0, 1), got {t!r}")
        m = self.move_time
        if not (isinstance(m, int | float) and math.isfinite(m) and m > 0):
            raise ValueError(f"arm_recovery.move_time must be positive and finite, got {m!r}")

    @property
    def active(self) -> bool:
        return self.threshold is not None

    def as_dict(self) -> dict:
        return {} if not self.active else {"threshold": self.threshold,
                                           "move_time": self.move_time}  # fmt: skip


def blend_coefficients() -> np.ndarray:
    """c_0..c_7 of the rest-to-rest min-snap profile s on [0, 1] (eq 3.2-3.3, s(0) = 0,
    s(1) = 1, derivatives up to the jerk zero at both ends)."""
    from aerialftc.systems.trajectory import minsnap_segment

    return np.ascontiguousarray(minsnap_segment(0.0, 1.0, 1.0), dtype=float)


def initial_state(n: int) -> np.ndarray:
    """The state before any diagnosis (3 + 2n zeros: nothing diagnosed, the mission's
    reference passing through)."""
    return np.zeros(STATE_HEAD + 2 * n)


def window_table(windows) -> np.ndarray:
    """(k, 2) [t_start, t_end] of the mission's arm windows ((t_start, ArmMotion) pairs of
    :func:`aerialftc.schedules.arm_windows`)."""
    rows = [(float(t0), float(t0) + float(m.duration)) for t0, m in windows]
    return np.array(rows, dtype=float).reshape(-1, 2)


@loop_njit
def recovery_output_into(state, t, reference, coeffs, move_time, out):
    """The joint reference (2n) the servo gets at ``t`` into ``out`` (kernel): the mission's
    ``reference`` while no move has started, else the min-snap move of ``state`` from q_from
    to q_to (held at q_to, zero rate, after it ends)."""
    m = out.shape[0]
    n = m // 2
    if state[0] == 0.0:
        for j in range(m):
            out[j] = reference[j]
        return
    tau = min(max((t - state[2]) / move_time, 0.0), 1.0)
    s, ds = 0.0, 0.0
    for i in range(coeffs.shape[0] - 1, -1, -1):  # Horner: s and s'
        ds = ds * tau + s
        s = s * tau + coeffs[i]
    for j in range(n):
        d = state[STATE_HEAD + n + j] - state[STATE_HEAD + j]
        out[j] = state[STATE_HEAD + j] + d * s
        out[n + j] = d * ds / move_time


@loop_njit
def recovery_update_into(state, t, estimate, threshold, reference, windows, postures, coeffs,
                         move_time, new_state, scratch):  # fmt: skip
    """The discrete update at the control instant ``t`` (kernel; the rule of the module
    docstring): ``new_state`` from ``state``, the FDD's ``estimate`` (4) and the mission's
    joint ``reference`` (2n) at ``t``; ``windows`` (k, 2) the sampling windows, ``postures``
    (16, n) the recovery posture of each diagnosed set (bit mask), ``scratch`` 2n floats."""
    n = postures.shape[1]
    for j in range(new_state.shape[0]):
        new_state[j] = state[j]
    diagnosed = int(state[1])
    for i in range(4):
        if estimate[i] < threshold:
            diagnosed |= 1 << i
    new_state[1] = float(diagnosed)
    if diagnosed == int(state[0]):
        return
    if state[0] == 0.0:  # the arm still follows the mission: a sampling cycle finishes first
        for w in range(windows.shape[0]):
            if windows[w, 0] <= t < windows[w, 1]:
                return
    # (once the arm has moved, the later cycles are given up: a re-plan does not wait for them)
    recovery_output_into(state, t, reference, coeffs, move_time, scratch)
    new_state[0] = float(diagnosed)
    new_state[2] = t
    for j in range(n):
        new_state[STATE_HEAD + j] = scratch[j]
        new_state[STATE_HEAD + n + j] = postures[diagnosed, j]


@loop_njit
def stow_update_into(state, t, mode, reference, stowed, new_state):
    """The stow at the reduced-attitude switch (kernel; :class:`ArmStow` and the fast
    engine): at the control instant ``t``, once the switch's ``mode`` (its ftc state's mode,
    held before ``t``) is past 0.5, a move starts from the ``reference`` (2n) the servo gets
    at ``t`` to the ``stowed`` posture (n), in :func:`recovery_output_into`'s state layout
    (target mask 1, t_start, q_from, q_to); it starts once and holds the stowed posture after."""
    n = stowed.shape[0]
    for j in range(new_state.shape[0]):
        new_state[j] = state[j]
    if state[0] != 0.0 or mode < 0.5:
        return
    new_state[0], new_state[1], new_state[2] = 1.0, 1.0, t
    for j in range(n):
        new_state[STATE_HEAD + j] = reference[j]
        new_state[STATE_HEAD + n + j] = stowed[j]


class _ArmMove(LeafSystem):
    """What :class:`ArmRecovery` and :class:`ArmStow` share: the ``joint_reference`` input
    (2n), the move's discrete state (3 + 2n, updated every control period by the subclass's
    rule, ``update``), the ``joint_reference`` output (the input, or the move:
    :func:`recovery_output_into`) and ``recovery_state``."""

    def _declare_move(self, n: int, period: float, move_time: float, update) -> None:
        self._move_time = float(move_time)
        self._coeffs = blend_coefficients()
        self._new = np.empty(STATE_HEAD + 2 * n)
        self._reference = self.DeclareVectorInputPort("joint_reference", 2 * n)
        self._xd = self.DeclareDiscreteState(BasicVector(initial_state(n)))
        self.DeclarePeriodicDiscreteUpdateEvent(float(period), 0.0, update)
        self.DeclareVectorOutputPort(
            "joint_reference", 2 * n, self._calc_reference,
            prerequisites_of_calc={self.time_ticket(), self.xd_ticket(),
                                   self.input_port_ticket(self._reference.get_index())},
        )  # fmt: skip
        self.DeclareVectorOutputPort(
            "recovery_state", STATE_HEAD + 2 * n, self._calc_state,
            prerequisites_of_calc={self.xd_ticket()},
        )  # fmt: skip

    def _calc_reference(self, context, output) -> None:
        state = context.get_discrete_state(self._xd).get_value()
        reference = self._reference.Eval(context) if state[0] == 0.0 else self._new[:0]
        recovery_output_into(state, context.get_time(), reference, self._coeffs,
                             self._move_time, output.get_mutable_value())  # fmt: skip

    def _calc_state(self, context, output) -> None:
        output.SetFromVector(context.get_discrete_state(self._xd).get_value())


class ArmRecovery(_ArmMove):
    """The FDD-triggered arm reference (see the module docstring for the rule and the ports).

    Parameters
    ----------
    vehicle : Vehicle
        With an arm.
    spec : ArmRecoverySpec
        Active (a threshold given).
    windows : sequence of (t_start, ArmMotion)
        The mission's sampling windows (:func:`aerialftc.schedules.arm_windows`).
    period : float
        The control period (s): the trigger is decided at its instants.
    """

    def __init__(self, vehicle, spec: ArmRecoverySpec, windows, *, period: float):
        super().__init__()
        from aerialftc.systems.feasibility import recovery_posture_table

        if vehicle.arm is None:
            raise ValueError(f"vehicle {vehicle.name!r} has no arm to move")
        if not (isinstance(spec, ArmRecoverySpec) and spec.active):
            raise ValueError("ArmRecovery needs an active ArmRecoverySpec (a threshold)")
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f"period must be positive and finite, got {period!r}")
        n = vehicle.arm.n_dof
        self._n = n
        self._threshold = float(spec.threshold)
        self._windows = window_table(windows)
        self._postures = np.ascontiguousarray(recovery_posture_table(vehicle))
        self._scratch = np.empty(2 * n)
        self._declare_move(n, period, spec.move_time, self._update)
        self._estimate = self.DeclareVectorInputPort("effectiveness_estimate", 4)

    @property
    def postures(self) -> np.ndarray:
        """(16, n) the recovery posture of each diagnosed set (bit mask)."""
        return self._postures

    def _update(self, context, discrete_state) -> None:
        state = context.get_discrete_state(self._xd).get_value()
        recovery_update_into(state, context.get_time(), self._estimate.Eval(context),
                             self._threshold, self._reference.Eval(context), self._windows,
                             self._postures, self._coeffs, self._move_time, self._new,
                             self._scratch)  # fmt: skip
        discrete_state.get_mutable_vector(self._xd).set_value(self._new)


class ArmStow(_ArmMove):
    """The arm's return to its stowed posture at the reduced-attitude switch (issue 28): a
    held posture (``[ftc] arm_posture``, e.g. the recovery posture of 8.2) moves the centre of
    mass off the strong pair's axis, where the relaxed hover saturates a strong rotor; stowed,
    the relaxed hover is the stowed arm's (DESIGN-NOTES); after :class:`ArmRecovery` (an active
    ``[arm_recovery]`` under the switch) it stows from the recovery's reference. Inputs
    ``joint_reference`` (2n) and ``ftc_state`` (the switch's, ``ftc_size`` long, its mode
    first); outputs ``joint_reference`` (2n: the input until the switch, then the min-snap
    move of ``move_time`` s to the stowed posture) and ``recovery_state`` (3 + 2n,
    :func:`recovery_output_into`'s layout)."""

    def __init__(self, vehicle, *, move_time: float, period: float, ftc_size: int):
        super().__init__()
        if vehicle.arm is None:
            raise ValueError(f"vehicle {vehicle.name!r} has no arm to stow")
        self._stowed = np.ascontiguousarray(vehicle.arm.stowed, dtype=float)
        self._declare_move(vehicle.arm.n_dof, period, move_time, self._update)
        self._ftc = self.DeclareVectorInputPort("ftc_state", int(ftc_size))

    def _update(self, context, discrete_state) -> None:
        state = context.get_discrete_state(self._xd).get_value()
        stow_update_into(state, context.get_time(), float(self._ftc.Eval(context)[0]),
                         self._reference.Eval(context), self._stowed, self._new)  # fmt: skip
        discrete_state.get_mutable_vector(self._xd).set_value(self._new)


__all__ = [
    "ArmRecovery",
    "ArmRecoverySpec",
    "ArmStow",
    "SLOT_RECOVERY_THEN_STOW",
    "SLOT_STOW",
    "stow_update_into",
    "blend_coefficients",
    "initial_state",
    "recovery_output_into",
    "recovery_update_into",
    "window_table",
]
