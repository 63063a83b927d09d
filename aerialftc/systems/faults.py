"""Actuator faults: every kind, abrupt, ramped or intermittent — the one fault-schedule
implementation, used by the diagram's :class:`~aerialftc.systems.rotors.FaultInjector`, the
perfect FDD, the fast engine's tables and anything else that injects a fault (e.g. a PWM-level
fault of the Crazyflie structure).

Kinds (:data:`FAULT_KINDS`), acting on a rotor's speed ω after the lag (2.88), as the airframe
sees it (2.48):

* ``loe`` — loss of effectiveness: ω_eff = (1 − loss)·ω (the thesis's fault);
* ``total`` — total loss (propeller gone): ω_eff = 0, no thrust, counter torque or gyroscopic
  term;
* ``float`` — the drive is cut and the rotor free-wheels: it coasts down from its speed at the
  onset as the unpowered lag 2.88 (command 0, fall time constant T_c,down),
  ω_eff = ω_onset·exp(−(t − t_on)/T_c,down), to no thrust within a few T_c,down;
* ``lock`` — lock-in-place: stuck at its speed at the onset, ω_eff = ω_onset;
* ``hardover`` — stuck at full speed, ω_eff = ω_max.

Each fault is ``abrupt`` (``ramp`` = 0) or ``ramped`` (reaches its full effect linearly over
``ramp`` s: ω_eff = (1 − a)·ω + a·x with a = (t − t_on)/ramp clipped to [0, 1] and x the kind's
target above), and permanent or **intermittent**: active from ``t`` to ``until`` (default for
ever), and with ``on`` > 0 only during the first ``on`` s of every ``on + off`` s cycle (each
on-window is a fresh onset: its own ramp and, for lock and float, its own speed at the onset).
Several faults (several rotors, or several on one rotor) apply in the order given, each to the
speed the previous ones left.

API (numba kernels on one vehicle, plain arrays):

* :func:`fault_schedule` (faults) → (n, :data:`FAULT_ROW`) float array, one row per fault;
* :func:`apply_faults_into` (schedule, t, ω, ω_max, T_down, latch, latch_window, out, update) —
  the effective speeds at t. ``latch`` / ``latch_window`` (n each, start at 0 / −1) hold the
  speed at the onset of the current window for ``lock`` and ``float``; they change only with
  ``update`` = True (a discrete update or a step loop), so an output can call it freely;
* :func:`loe_effectiveness_into` (schedule, t, out) and :func:`effectiveness_at` (t, faults) —
  the part of the fault that is a loss of effectiveness (``loe``: 1 − loss·a; ``total`` and
  ``float``: 1 − a; ``lock``, ``hardover``: 1), a function of time only. It is the true f_e for
  ``loe`` and ``total`` faults (so the fast engine's time tables of f_e stay exact for them) and
  what the perfect FDD reports: the compensator of eq 3.1 divides speeds by f̂, which has
  nothing to act on for a rotor stuck at a speed.

Command line (:func:`parse_faults`): ``ROTORS:WHAT@T[,ramp=S][,until=S][,on=S,off=S]`` with
WHAT a loss (``3:0.1@12``, the old form) or a kind (``2:lock@12``), ROTORS one rotor or several
joined by ``+`` (``1+3:0.2@10``: the same fault on rotors 1 and 3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aerialftc.jit import loop_njit, njit

FAULT_KINDS = ("loe", "total", "float", "lock", "hardover")
KIND_CODES = {k: i for i, k in enumerate(FAULT_KINDS)}
LATCHING_KINDS = ("float", "lock")  # need the speed at the onset: state
STATE_KINDS = ("float", "lock", "hardover")  # not a function of time alone
# schedule row layout
F_ROTOR, F_KIND, F_LOSS, F_T, F_RAMP, F_UNTIL, F_ON, F_OFF = range(8)
FAULT_ROW = 8


@dataclass(frozen=True)
class RotorFault:
    """One actuator fault of one rotor (numbered 1..4 as in the thesis); see the module.

    ``loss`` is used by ``kind = "loe"`` only (a fraction of the speed, eq 2.48). ``t`` is the
    onset, ``ramp`` the time to the full effect, ``until`` the end (inf: permanent), ``on`` /
    ``off`` the intermittent cycle (``on`` = 0: not intermittent).
    """

    rotor: int
    loss: float = 0.0
    t: float = 0.0
    ramp: float = 0.0
    kind: str = "loe"
    until: float = math.inf
    on: float = 0.0
    off: float = 0.0

    def __post_init__(self):
        if self.rotor not in (1, 2, 3, 4):
            raise ValueError(f"fault rotor must be 1, 2, 3 or 4, got {self.rotor!r}")
        if self.kind not in FAULT_KINDS:
            raise ValueError(f"fault kind must be one of {', '.join(FAULT_KINDS)}, got "
                             f"{self.kind!r}")  # fmt: skip
        if not (0.0 <= self.loss < 1.0):
            raise ValueError(f"fault loss must be in [0, 1), got {self.loss!r}")
        if not (math.isfinite(self.t) and self.t >= 0.0):
            raise ValueError(f"fault time must be a finite t >= 0, got {self.t!r}")
        if not (math.isfinite(self.ramp) and self.ramp >= 0.0):
            raise ValueError(f"fault ramp must be a finite duration >= 0, got {self.ramp!r}")
        if not (self.until > self.t):
            raise ValueError(f"fault until must be after its onset t = {self.t}, got "
                             f"{self.until!r}")  # fmt: skip
        for name in ("on", "off"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"fault {name} must be a finite duration >= 0, got {v!r}")
        if self.off > 0 and self.on == 0:
            raise ValueError("fault off given without on: an intermittent fault needs on > 0")

    @property
    def intermittent(self) -> bool:
        return self.on > 0.0 and self.off > 0.0

    @classmethod
    def parse(cls, text: str) -> RotorFault:
        """Parse one fault of one rotor (see :func:`parse_faults`), e.g. ``3:0.1@12``."""
        faults = parse_faults(text)
        if len(faults) != 1:
            raise ValueError(f"fault {text!r} names {len(faults)} rotors; expected one")
        return faults[0]

    def as_dict(self) -> dict:
        """The scenario's ``[[faults]]`` keys (defaults left out, the thesis's four kept)."""
        out = {"rotor": self.rotor, "loss": self.loss, "t": self.t, "ramp": self.ramp}
        if self.kind != "loe":
            out["kind"] = self.kind
        if math.isfinite(self.until):
            out["until"] = self.until
        if self.on > 0:
            out["on"], out["off"] = self.on, self.off
        return out


_FORM = "ROTOR:LOSS@T (or ROTOR:KIND@T; ROTOR may be 1+3; options ,ramp=S ,until=S ,on=S,off=S)"


def parse_faults(text: str) -> tuple[RotorFault, ...]:
    """The command-line fault form ``ROTORS:WHAT@T[,ramp=S][,until=S][,on=S,off=S]``.

    ``WHAT`` is a speed loss in [0, 1) (``loe``) or a kind name; ``ROTORS`` is ``2`` or
    ``1+3``. Examples: ``3:0.1@12``, ``2:lock@12,until=20``, ``1+2:0.25@8,ramp=2``,
    ``4:total@5,on=0.5,off=1.5``. ValueError (one line) on anything else.
    """
    head, *options = text.strip().split(",")
    try:
        rotors, rest = head.split(":")
        what, t = rest.split("@")
        rotor_list = [int(r) for r in rotors.split("+")]
        t = float(t)
    except ValueError:
        raise ValueError(f"fault {text!r} is not of the form {_FORM}") from None
    kw: dict = {}
    if what.strip() in FAULT_KINDS:
        kw["kind"] = what.strip()
    else:
        try:
            kw["loss"] = float(what)
        except ValueError:
            raise ValueError(f"fault {text!r}: {what!r} is neither a loss in [0, 1) nor one of "
                             f"{', '.join(FAULT_KINDS)}") from None  # fmt: skip
    for opt in options:
        key, _, value = opt.partition("=")
        key = key.strip()
        if key not in ("ramp", "until", "on", "off") or not value:
            raise ValueError(f"fault {text!r}: unknown option {opt!r}; allowed ramp=, until=, "
                             "on=, off=")  # fmt: skip
        try:
            kw[key] = float(value)
        except ValueError:
            raise ValueError(f"fault {text!r}: {key} = {value!r} is not a number") from None
    if len(set(rotor_list)) != len(rotor_list):
        raise ValueError(f"fault {text!r} names a rotor twice")
    return tuple(RotorFault(rotor=r, t=t, **kw) for r in rotor_list)


def fault_schedule(faults) -> np.ndarray:
    """(n, FAULT_ROW) float rows [rotor index 0..3, kind code, loss, t, ramp, until, on, off]."""
    faults = tuple(faults)
    out = np.zeros((len(faults), FAULT_ROW))
    for j, f in enumerate(faults):
        out[j] = (f.rotor - 1, KIND_CODES[f.kind], f.loss, f.t, f.ramp, f.until, f.on, f.off)
    return out


def needs_state(faults) -> bool:
    """Whether any fault's effect depends on the rotor speed (lock, float, hardover)."""
    return any(f.kind in STATE_KINDS for f in faults)


TIME_TOLERANCE = 1e-9  # s: an instant within this of a window edge counts as past it


@loop_njit
def fault_window(row, t):
    """(k, t_on) of the window of schedule row ``row`` active at ``t``, or (−1, 0.0).

    Edges are taken at t + :data:`TIME_TOLERANCE`, so that two engines whose clocks differ by
    rounding (n·h against a sum of steps) switch at the same step.
    """
    te = t + TIME_TOLERANCE
    t0 = row[F_T]
    if te < t0 or te >= row[F_UNTIL]:
        return -1, 0.0
    on = row[F_ON]
    if on <= 0.0:
        return 0, t0
    cycle = on + row[F_OFF]
    k = int(math.floor((te - t0) / cycle))
    start = t0 + k * cycle
    if te - start >= on:
        return -1, 0.0
    return k, start


@loop_njit
def _ramp_fraction(row, t, start):
    ramp = row[F_RAMP]
    if ramp <= 0.0:
        return 1.0
    return min(max((t - start) / ramp, 0.0), 1.0)


@loop_njit
def _active(row, t):
    """(rotor index, kind code, ramp fraction a, window k, window start) of a schedule row at
    ``t``; rotor index −1 when the fault is not active."""
    k, start = fault_window(row, t)
    if k < 0:
        return -1, 0, 0.0, k, start
    return int(row[F_ROTOR]), int(row[F_KIND]), _ramp_fraction(row, t, start), k, start


@loop_njit
def apply_faults_into(sched, t, omega, omega_max, T_down, latch, latch_window, out, update):
    """Write the effective speeds (RPM) at ``t`` of lagged speeds ``omega`` into ``out``
    (kernel; the module docstring). With ``update`` the lock / float latches are stored."""
    for i in range(4):
        out[i] = omega[i]
    for j in range(sched.shape[0]):
        r, kind, a, k, start = _active(sched[j], t)
        if r < 0:
            continue
        w = out[r]
        if kind == 0:  # loe
            target = (1.0 - sched[j, F_LOSS]) * w
        elif kind == 1:  # total
            target = 0.0
        elif kind == 4:  # hardover
            target = omega_max
        else:  # float (2), lock (3): the speed at this window's onset
            held = latch[j] if latch_window[j] == k else w
            if update:
                latch[j], latch_window[j] = held, k
            target = held if kind == 3 else held * math.exp(-(t - start) / T_down)
        out[r] = (1.0 - a) * w + a * target


@njit
def _apply_batch(sched, times, omega, omega_max, T_down, out):
    latch, window = np.zeros(sched.shape[0]), np.full(sched.shape[0], -1.0)
    for n in range(times.size):
        apply_faults_into(sched, times[n], omega[n], omega_max, T_down, latch, window, out[n],
                          False)  # fmt: skip


def stateless_effective_speeds(times, omega, sched, *, omega_max, T_down) -> np.ndarray:
    """Effective speeds (n, 4) of lagged speeds ``omega`` (n, 4) at ``times`` (n,) for a
    schedule without latching kinds (no lock, no float): each row the kernel's value at its
    instant, as the FaultInjector's output evaluated there (a log's samples, after a flight)."""
    if any(FAULT_KINDS[int(k)] in LATCHING_KINDS for k in sched[:, F_KIND]):
        raise ValueError("stateless_effective_speeds: lock and float faults need every step")
    omega = np.ascontiguousarray(omega, dtype=float).reshape(-1, 4)
    times = np.ascontiguousarray(times, dtype=float).reshape(-1)
    if times.size != omega.shape[0]:
        raise ValueError(f"{times.size} times for {omega.shape[0]} speed rows")
    out = np.empty_like(omega)
    _apply_batch(np.ascontiguousarray(sched, dtype=float), times, omega, float(omega_max),
                 float(T_down), out)  # fmt: skip
    return out


def edge_threshold(edge: float) -> float:
    """The smallest float t with t + TIME_TOLERANCE ≥ ``edge`` in floating point: the instant
    from which :func:`fault_window` counts ``edge`` as passed (a breakpoint that switches a
    table at exactly the step where the kernel switches)."""
    t = edge - TIME_TOLERANCE
    while t + TIME_TOLERANCE >= edge:
        t = math.nextafter(t, -math.inf)
    while t + TIME_TOLERANCE < edge:
        t = math.nextafter(t, math.inf)
    return t


TABLE_HORIZON = 1e12  # s: a switching edge later than this never comes (flights last ≤ 3600 s)


def table_breaks(edges) -> list[float]:
    """The breakpoints of a zero-order-hold table that switches at ``edges``: one second before
    the first (or at −1 s), the finite edges up to :data:`TABLE_HORIZON` in increasing order, and
    a last break 1e9 s on, from which the last value holds for ever (an edge at 1e30 or ∞ is
    "never" and would otherwise make the breaks not increase: Drake refuses that)."""
    edges = sorted({float(e) for e in edges if math.isfinite(e) and e <= TABLE_HORIZON})
    breaks = [min([-1.0] + [e - 1.0 for e in edges])] + edges
    return breaks + [max(breaks[-1], 0.0) + 1e9]


def abrupt_gain_table(faults):
    """For abrupt (``ramp`` = 0), non-intermittent ``loe`` and ``total`` faults, at most one per
    rotor: the effective speed is the lagged one times a gain per rotor that is piecewise
    constant in time — 1, 1 − loss (the kernel's (1 − a)·ω + a·(1 − loss)·ω at a = 1, the
    same product) or 0. Returns (breaks (m,), gains (m, 4)): the gains from ``breaks[i]`` on,
    switching at the kernel's steps (:func:`edge_threshold`), the last row held for ever
    (:func:`table_breaks`); None for any other schedule."""
    faults = tuple(faults)
    rotors = [f.rotor for f in faults]
    if len(set(rotors)) != len(rotors) or any(
        f.kind not in ("loe", "total") or f.ramp != 0.0 or f.on != 0.0 for f in faults
    ):
        return None
    sched = fault_schedule(faults)
    # table_breaks drops the edges past its horizon; ∞ (a permanent fault) has no threshold
    edges = [edge_threshold(e) for f in faults for e in (f.t, f.until) if math.isfinite(e)]
    breaks = table_breaks(edges)
    gains = np.ones((len(breaks), 4))
    for i, b in enumerate(breaks):
        for j, f in enumerate(faults):
            if fault_window(sched[j], b)[0] >= 0:
                gains[i, f.rotor - 1] = 1.0 - f.loss if f.kind == "loe" else 0.0
    return np.array(breaks), gains


@njit
def loe_effectiveness_into(sched, t, out):
    """The loss-of-effectiveness part of the faults at ``t`` into ``out`` (4,) (kernel)."""
    for i in range(4):
        out[i] = 1.0
    for j in range(sched.shape[0]):
        r, kind, a, _, _ = _active(sched[j], t)
        if r < 0:
            continue
        if kind == 0:
            out[r] *= 1.0 - sched[j, F_LOSS] * a
        elif kind == 1 or kind == 2:
            out[r] *= 1.0 - a


@njit
def _loe_batch(sched, times, out):
    for i in range(times.size):
        loe_effectiveness_into(sched, times[i], out[i])


def effectiveness_at(t, faults) -> np.ndarray:
    """The loss-of-effectiveness f_e(t) of ``faults`` (4,), or (..., 4) for an array of times.

    The true f_e for ``loe`` and ``total`` faults; see the module for the other kinds.
    """
    sched = fault_schedule(faults)
    times = np.asarray(t, dtype=float)
    flat = np.ascontiguousarray(times.reshape(-1))
    out = np.empty((flat.size, 4))
    _loe_batch(sched, flat, out)
    return out[0] if times.ndim == 0 else out.reshape(times.shape + (4,))


def effective_speeds(times, omega, faults, *, omega_max, T_down) -> np.ndarray:
    """Effective speeds (n, 4) of lagged speeds ``omega`` (n, 4) at increasing ``times`` (n,),
    latching as a step loop does — for tests and post-processing."""
    sched = fault_schedule(faults)
    latch, window = np.zeros(len(sched)), np.full(len(sched), -1, dtype=np.int64)
    omega = np.asarray(omega, dtype=float)
    out = np.empty_like(omega)
    for n, t in enumerate(np.asarray(times, dtype=float)):
        apply_faults_into(sched, float(t), omega[n], float(omega_max), float(T_down), latch,
                          window, out[n], True)  # fmt: skip
    return out


__all__ = [
    "FAULT_KINDS",
    "abrupt_gain_table",
    "edge_threshold",
    "stateless_effective_speeds",
    "FAULT_ROW",
    "LATCHING_KINDS",
    "RotorFault",
    "STATE_KINDS",
    "apply_faults_into",
    "effective_speeds",
    "effectiveness_at",
    "fault_schedule",
    "fault_window",
    "loe_effectiveness_into",
    "needs_state",
    "parse_faults",
]
