"""Rotor models: the mixer (2.47) and its inverse with fault compensation (3.1), the rotor lag
(2.88), loss-of-effectiveness faults (2.48), and the rotor wrench on the body (2.32-2.46).

Pure functions first (batched over a leading axis), then the LeafSystems that wrap them:

* :class:`Mixer` — ``control`` (U1..U4) → ``rotor_speed_command`` (RPM, clipped to the rotor
  limits) and ``saturated`` (1.0 where a rotor hit a limit). With the optional
  ``effectiveness_estimate`` input connected it is the active-FTC fault compensator: each speed
  from the inverse mixer is divided by the estimated effectiveness f̂_i before clipping, which is
  what eq 3.1 means (its printed rows 2-3 carry other signs than 2.47; the mixer is 2.47).
* :class:`RotorLag` — discrete first-order lag, exact for a command held over each step (2.88),
  separate rise and fall time constants (a small diagram of Drake's C++ systems: it runs every
  plant step).
* :class:`FaultInjector` — actuator faults of every kind (loss of effectiveness 2.48, total
  loss, float, lock-in-place, hard-over; abrupt, ramped, intermittent) through the one fault
  kernel of :mod:`aerialftc.systems.faults`; outputs the ``rotor_speed`` the airframe sees and
  the ``effectiveness`` (effective / lagged speed).
* :class:`FaultGain` — the same ports for abrupt loss-of-effectiveness and total faults (one per
  rotor, the thesis's faults): the effective speed is the lagged one times a gain per rotor,
  piecewise constant in time, so it is Drake's C++ systems (it runs every plant step), with the
  kernel's arithmetic. :func:`make_fault_injector` picks one of the two.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from pydrake.systems.framework import BasicVector, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import (
    Adder,
    Gain,
    LinearSystem,
    Saturation,
    TrajectoryLinearSystem,
)
from pydrake.trajectories import PiecewisePolynomial

from aerialftc.jit import batch_rows, loop_njit, njit, vectorize
from aerialftc.systems.faults import (  # noqa: F401  (RotorFault, effectiveness_at re-exported)
    LATCHING_KINDS,
    RotorFault,
    abrupt_gain_table,
    apply_faults_into,
    effectiveness_at,
    fault_schedule,
    needs_state,
)
from aerialftc.vehicles import ROTOR_SPIN, RPM_TO_RAD_S, Vehicle


# --------------------------------------------------------------------------------------------
# Functional core
# --------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=64)
def mixer_matrix(vehicle: Vehicle) -> np.ndarray:
    """The 4×4 matrix of eq 2.47 mapping squared rotor speeds (RPM²) to U1..U4 (read-only)."""
    k, lf, ls, cq = vehicle.k, vehicle.l_f, vehicle.l_s, vehicle.c_Q
    M = np.array(
        [
            [k, k, k, k],
            [-k * lf, -k * lf, k * lf, k * lf],
            [k * ls, -k * ls, -k * ls, k * ls],
            [-cq, cq, -cq, cq],
        ]
    )
    M.flags.writeable = False
    return M


@functools.lru_cache(maxsize=64)
def _inverse_mixer_matrix(vehicle: Vehicle) -> np.ndarray:
    Minv = np.ascontiguousarray(np.linalg.inv(mixer_matrix(vehicle)))
    Minv.flags.writeable = False
    return Minv


@loop_njit
def mix_row(M, w, r):
    """U_r, row ``r`` of eq 2.47 (M·ω², ``M`` from :func:`mixer_matrix`), of speeds ``w``."""
    acc = 0.0
    for c in range(4):
        acc += M[r, c] * (w[c] * w[c])
    return acc


@loop_njit
def mix_into(M, w, out):
    """Write U1..U4 = M·ω² (eq 2.47) into ``out`` (kernel)."""
    for r in range(4):
        out[r] = mix_row(M, w, r)


@njit
def _mix_batch(M, w, out):
    for i in range(w.shape[0]):
        mix_into(M, w[i], out[i])


_ONES4 = np.ones(4)


def mix(omega, vehicle: Vehicle) -> np.ndarray:
    """U1..U4 from rotor speeds ω (RPM), eq 2.47. Shape (..., 4) → (..., 4)."""
    (w,), lead = batch_rows(omega, widths=(4,))
    out = np.empty_like(w)
    _mix_batch(mixer_matrix(vehicle), w, out)
    return out.reshape(lead + (4,))


@loop_njit
def inverse_mix_into(Minv, U, effectiveness, lo, hi, omega_out, saturated_out):
    """Clipped rotor-speed commands realising U (2.47 inverted, ``Minv`` = M⁻¹) with the fault
    compensation of eq 3.1 (each speed divided by f̂_i, clipped to [1e-3, 1]); writes
    ``omega_out`` and ``saturated_out`` (1.0 where the unclipped command left [lo, hi]) (kernel).
    """
    for r in range(4):
        w2 = 0.0
        for c in range(4):
            w2 += Minv[r, c] * U[c]
        w = np.sqrt(max(w2, 0.0)) / min(max(effectiveness[r], 1e-3), 1.0)
        saturated_out[r] = 1.0 if (w2 < lo * lo) or (w > hi) or (w < lo) else 0.0
        omega_out[r] = min(max(w, lo), hi)


@njit
def _inverse_mix_batch(Minv, U, eff, lo, hi, out, sat):
    for i in range(U.shape[0]):
        inverse_mix_into(Minv, U[i], eff[i], lo, hi, out[i], sat[i])


def inverse_mix(U, vehicle: Vehicle, effectiveness=None):
    """Rotor-speed commands (RPM) realising U1..U4, with the fault compensation of eq 3.1.

    Parameters
    ----------
    U : array_like, shape (..., 4)
        Desired thrust (N) and moments (N·m), thesis signs.
    vehicle : Vehicle
    effectiveness : array_like, shape (..., 4), optional
        Estimated remaining effectiveness f̂_i in (0, 1]; each speed is divided by it.

    Returns
    -------
    omega_cmd : ndarray, shape (..., 4)
        Commands clipped to [omega_min, omega_max].
    saturated : ndarray of bool, shape (..., 4)
        True where the unclipped command lay outside the limits (including a negative ω²).
    """
    eff = _ONES4 if effectiveness is None else effectiveness
    (Ur, er), lead = batch_rows(U, eff, widths=(4, 4))
    out, sat = np.empty_like(Ur), np.empty_like(Ur)
    lo, hi = float(vehicle.omega_min), float(vehicle.omega_max)
    _inverse_mix_batch(_inverse_mixer_matrix(vehicle), Ur, er, lo, hi, out, sat)
    return out.reshape(lead + (4,)), sat.reshape(lead + (4,)) > 0.5


@vectorize
def rotor_lag_step(omega, omega_cmd, dt, T_up, T_down):
    """One step of the rotor lag 2.88: ω + (ω_des − ω)(1 − exp(−Δt/T_c)).

    T_c is ``T_up`` where the command is above the current speed, ``T_down`` otherwise. The step
    is the exact solution of Tω̇ = ω_des − ω over Δt for a command held constant. A ufunc: any
    shapes that broadcast.
    """
    T = T_up if omega_cmd >= omega else T_down
    return omega + (omega_cmd - omega) * (1.0 - np.exp(-dt / T))


@loop_njit
def rotor_wrench_into(M, I_r, w, wb, force_out, torque_out):
    """Write the body-frame force and torque of the four rotors (2.32-2.46) into ``force_out``
    and ``torque_out`` (3,) from effective speeds ``w`` (RPM) and right-handed body rates ``wb``
    (rad/s); ``M`` from :func:`mixer_matrix`, ``I_r`` the rotor inertia (kernel)."""
    wbar = 0.0
    for i in range(4):
        wbar -= ROTOR_SPIN[i] * w[i]
    wbar *= RPM_TO_RAD_S  # 2.45 in rad/s
    force_out[0] = 0.0
    force_out[1] = 0.0
    force_out[2] = mix_row(M, w, 0)
    torque_out[0] = mix_row(M, w, 1) + I_r * wb[1] * wbar
    torque_out[1] = -mix_row(M, w, 2) - I_r * wb[0] * wbar
    torque_out[2] = mix_row(M, w, 3)


@njit
def _rotor_wrench_batch(M, I_r, w, wb, force, torque):
    for i in range(w.shape[0]):
        rotor_wrench_into(M, I_r, w[i], wb[i], force[i], torque[i])


def rotor_wrench(omega, body_rate_rh, vehicle: Vehicle):
    """Body-frame force and torque of the four rotors (2.32-2.46).

    Parameters
    ----------
    omega : (..., 4) effective rotor speeds f_e·ω (RPM), the speeds the airframe sees (2.48).
    body_rate_rh : (..., 3) right-handed body angular velocity (rad/s).

    Returns
    -------
    force_B, torque_B : (..., 3) each, right-handed body frame. The thrust is k·Σω² along +z
    (2.33); the torque is Σ r_i × F_i (2.39-2.40; τ_y = −U3, see aerialftc.frames), the yaw
    reaction −Σ s_i c_Q ω_i² (2.41-2.43) and the gyroscopic moment I_r(q ω̄, −p ω̄, 0) with
    ω̄ = −ω1 + ω2 − ω3 + ω4 converted to rad/s (2.44-2.46).
    """
    (wr, br), lead = batch_rows(omega, body_rate_rh, widths=(4, 3))
    force, torque = np.empty_like(br), np.empty_like(br)
    _rotor_wrench_batch(mixer_matrix(vehicle), float(vehicle.I_r), wr, br, force, torque)
    return force.reshape(lead + (3,)), torque.reshape(lead + (3,))


# --------------------------------------------------------------------------------------------
# Fault schedule: aerialftc.systems.faults (every kind), re-exported here
# --------------------------------------------------------------------------------------------
# --------------------------------------------------------------------------------------------
# LeafSystems
# --------------------------------------------------------------------------------------------
class Mixer(LeafSystem):
    """U1..U4 → clipped rotor-speed commands; the fault compensator when f̂ is connected.

    Input ports: ``control`` (4), ``effectiveness_estimate`` (4, optional).
    Output ports: ``rotor_speed_command`` (4, RPM), ``saturated`` (4, 1.0 where clipped).
    """

    def __init__(self, vehicle: Vehicle):
        super().__init__()
        self._vehicle = vehicle
        self._Minv = _inverse_mixer_matrix(vehicle)
        self._lo, self._hi = float(vehicle.omega_min), float(vehicle.omega_max)
        self._control = self.DeclareVectorInputPort("control", 4)
        self._estimate = self.DeclareVectorInputPort("effectiveness_estimate", 4)
        inputs = {self.input_port_ticket(p.get_index()) for p in (self._control, self._estimate)}
        # functions of the inputs only: recomputed when U (held at the control rate) or f̂ change
        self.DeclareVectorOutputPort(
            "rotor_speed_command", 4, self._calc_command, prerequisites_of_calc=inputs
        )
        self.DeclareVectorOutputPort(
            "saturated", 4, self._calc_saturated, prerequisites_of_calc=inputs
        )

    def _mix_into(self, context, omega_out, saturated_out):
        # inverse_mix's kernel on this step's arrays (no batching on the per-step path)
        f_hat = self._estimate.Eval(context) if self._estimate.HasValue(context) else _ONES4
        inverse_mix_into(
            self._Minv, self._control.Eval(context), f_hat, self._lo, self._hi,
            omega_out, saturated_out,
        )  # fmt: skip

    def _calc_command(self, context, output):
        self._mix_into(context, output.get_mutable_value(), np.empty(4))

    def _calc_saturated(self, context, output):
        self._mix_into(context, np.empty(4), output.get_mutable_value())


class RotorLag(Diagram):
    """Discrete rotor lag (2.88) at ``period``; state and output ``rotor_speed`` (RPM).

    Input port ``rotor_speed_command`` (4). The initial speed is ``initial`` (e.g. hover).

    It runs every plant step, so it is built of Drake's C++ systems rather than a Python update:
    with d = ω_des − ω, the step ω ← ω + d·(1 − exp(−Δt/T_c)) is ω + a_up·max(d, 0) +
    a_down·min(d, 0) (one of the two terms is exactly zero, so the arithmetic is that of the
    formula), held in a discrete ``LinearSystem`` (x ← x + u, y = x). Subsystems: ``speed``
    (the state), ``negate``, ``error`` (d), ``rising`` / ``falling`` (the two saturations),
    ``gain_up`` / ``gain_down`` and ``step``.
    """

    def __init__(self, vehicle: Vehicle, *, period: float = 1e-3, initial=None):
        super().__init__()
        if not period > 0:
            raise ValueError(f"RotorLag period must be positive, got {period!r}")
        self._vehicle = vehicle
        self._period = period
        # 2.88 with the two time constants; the exponentials are precomputed for the period
        decay_up = 1.0 - math.exp(-period / vehicle.T_c_up)
        decay_down = 1.0 - math.exp(-period / vehicle.T_c_down)
        x0 = np.full(4, vehicle.hover_omega) if initial is None else np.asarray(initial, float)
        if x0.shape != (4,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"RotorLag initial must be 4 finite speeds, got {initial!r}")
        b = DiagramBuilder()
        eye, zero = np.eye(4), np.zeros((4, 4))
        speed = b.AddNamedSystem("speed", LinearSystem(eye, eye, eye, zero, period))
        speed.configure_default_state(x0)
        negate = b.AddNamedSystem("negate", Gain(-1.0, 4))
        error = b.AddNamedSystem("error", Adder(2, 4))
        rising = b.AddNamedSystem("rising", Saturation(np.zeros(4), np.full(4, np.inf)))
        falling = b.AddNamedSystem("falling", Saturation(np.full(4, -np.inf), np.zeros(4)))
        gain_up = b.AddNamedSystem("gain_up", Gain(decay_up, 4))
        gain_down = b.AddNamedSystem("gain_down", Gain(decay_down, 4))
        step = b.AddNamedSystem("step", Adder(2, 4))
        b.ExportInput(error.get_input_port(0), "rotor_speed_command")
        b.Connect(speed.get_output_port(), negate.get_input_port())
        b.Connect(negate.get_output_port(), error.get_input_port(1))
        b.Connect(error.get_output_port(), rising.get_input_port())
        b.Connect(error.get_output_port(), falling.get_input_port())
        b.Connect(rising.get_output_port(), gain_up.get_input_port())
        b.Connect(falling.get_output_port(), gain_down.get_input_port())
        b.Connect(gain_up.get_output_port(), step.get_input_port(0))
        b.Connect(gain_down.get_output_port(), step.get_input_port(1))
        b.Connect(step.get_output_port(), speed.get_input_port())
        b.ExportOutput(speed.get_output_port(), "rotor_speed")
        b.BuildInto(self)


@loop_njit
def effectiveness_ratio_into(omega, effective, out):
    """Effective over lagged speed per rotor into ``out`` (4,), 1 for a stopped rotor
    (FaultInjector's ``effectiveness``; kernel)."""
    for i in range(4):
        out[i] = effective[i] / omega[i] if omega[i] > 0.0 else 1.0


@njit
def _ratio_batch(omega, effective, out):
    for n in range(omega.shape[0]):
        effectiveness_ratio_into(omega[n], effective[n], out[n])


def effectiveness_ratio(omega, effective) -> np.ndarray:
    """:func:`effectiveness_ratio_into` over (..., 4) arrays of lagged and effective speeds."""
    (w, e), lead = batch_rows(omega, effective, widths=(4, 4), names=("omega", "effective"))
    out = np.empty_like(w)
    _ratio_batch(w, e, out)
    return out.reshape(lead + (4,))


class FaultInjector(LeafSystem):
    """Actuator faults of every kind (2.48 and :mod:`aerialftc.systems.faults`).

    Input port ``rotor_speed`` (4, RPM, after the lag). Output ports ``rotor_speed`` (4, the
    effective speeds the airframe sees) and ``effectiveness`` (4, effective / lagged speed; 1
    for a stopped rotor). Lock-in-place and float faults keep the speed at each onset as
    discrete state, latched every ``period`` (the plant step); the other kinds are stateless.
    ``vehicle`` gives ω_max (hard-over) and T_c,down (float); it is needed for those kinds.
    """

    def __init__(self, faults=(), *, vehicle: Vehicle | None = None, period: float = 1e-3):
        super().__init__()
        self._faults = tuple(faults)
        self._sched = fault_schedule(self._faults)
        if needs_state(self._faults) and vehicle is None:
            raise ValueError("FaultInjector: lock, float and hard-over faults need the vehicle")
        self._omega_max = float(vehicle.omega_max) if vehicle is not None else math.inf
        self._T_down = float(vehicle.T_c_down) if vehicle is not None else 1.0
        n = len(self._faults)
        self._n = n
        self._no_latch = (np.zeros(n), np.full(n, -1.0))
        self._out = np.empty(4)
        self._speed = self.DeclareVectorInputPort("rotor_speed", 4)
        self._latch = None
        if any(f.kind in LATCHING_KINDS for f in self._faults):
            if not period > 0:
                raise ValueError(f"FaultInjector period must be positive, got {period!r}")
            x0 = np.concatenate([np.zeros(n), np.full(n, -1.0)])  # latched speeds, windows
            self._latch = self.DeclareDiscreteState(BasicVector(x0))
            self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("rotor_speed", 4, self._calc_speed)
        self.DeclareVectorOutputPort("effectiveness", 4, self._calc_effectiveness)

    @property
    def faults(self):
        return self._faults

    def _latched(self, context):
        """Copies of the latched speeds and windows (the kernel writes them on an update)."""
        if self._latch is None:
            return self._no_latch
        x = context.get_discrete_state(self._latch).get_value()
        return x[: self._n].copy(), x[self._n :].copy()

    def _update(self, context, discrete_state):
        latch, window = self._latched(context)
        omega, t = self._speed.Eval(context), context.get_time()
        apply_faults_into(self._sched, t, omega, self._omega_max, self._T_down, latch, window,
                          self._out, True)  # fmt: skip
        discrete_state.get_mutable_vector(self._latch).set_value(np.concatenate([latch, window]))

    def _calc_speed(self, context, output):
        latch, window = self._latched(context)  # not written without an update
        apply_faults_into(self._sched, context.get_time(), self._speed.Eval(context),
                          self._omega_max, self._T_down, latch, window,
                          output.get_mutable_value(), False)  # fmt: skip

    def _calc_effectiveness(self, context, output):
        latch, window = self._latched(context)
        omega = self._speed.Eval(context)
        apply_faults_into(self._sched, context.get_time(), omega, self._omega_max,
                          self._T_down, latch, window, self._out, False)  # fmt: skip
        effectiveness_ratio_into(omega, self._out, output.get_mutable_value())


class SpeedRatio(LeafSystem):
    """``effectiveness`` (4) = ``effective_speed`` / ``rotor_speed`` per rotor, 1 for a stopped
    rotor (:func:`effectiveness_ratio_into`; FaultGain's ``effectiveness``)."""

    def __init__(self):
        super().__init__()
        self._speed = self.DeclareVectorInputPort("rotor_speed", 4)
        self._effective = self.DeclareVectorInputPort("effective_speed", 4)
        inputs = {self.input_port_ticket(p.get_index()) for p in (self._speed, self._effective)}
        self.DeclareVectorOutputPort("effectiveness", 4, self._calc, prerequisites_of_calc=inputs)

    def _calc(self, context, output):
        effectiveness_ratio_into(self._speed.Eval(context), self._effective.Eval(context),
                                 output.get_mutable_value())  # fmt: skip


class FaultGain(Diagram):
    """Abrupt loss-of-effectiveness and total faults, at most one per rotor, as Drake's C++
    systems: the :class:`FaultInjector`'s ports and numbers, no Python call per plant step.

    Input port ``rotor_speed`` (4, RPM, after the lag); output ports ``rotor_speed`` (4, the
    effective speeds) and ``effectiveness`` (4, effective / lagged speed, 1 for a stopped rotor).
    For these faults the kernel's effective speed (1 − a)·ω + a·x at a ∈ {0, 1} is ω times a
    gain g_i(t) ∈ {1, 1 − loss, 0}, switched at the kernel's steps
    (:func:`aerialftc.systems.faults.abrupt_gain_table`): ``gain`` is a C++
    ``TrajectoryLinearSystem`` without state, y = diag(g(t))·ω, the gains a zero-order-hold
    table (each product g_i·ω_i plus exact zeros: the kernel's number). ``ratio``
    (:class:`SpeedRatio`, Python) computes ``effectiveness`` only when that port is evaluated.
    """

    def __init__(self, faults=()):
        super().__init__()
        self._faults = tuple(faults)
        table = abrupt_gain_table(self._faults)
        if table is None:
            raise ValueError("FaultGain takes abrupt loe and total faults, one per rotor; "
                             "use FaultInjector (make_fault_injector) for the others")  # fmt: skip
        breaks, gains = table
        mats = [np.diag(g) for g in gains]
        zero = PiecewisePolynomial(np.zeros((0, 0)))
        b = DiagramBuilder()
        gain = b.AddNamedSystem(
            "gain",
            TrajectoryLinearSystem(
                zero, PiecewisePolynomial(np.zeros((0, 4))), PiecewisePolynomial(np.zeros((4, 0))),
                PiecewisePolynomial.ZeroOrderHold(breaks, mats), 0.0,
            ),
        )  # fmt: skip
        ratio = b.AddNamedSystem("ratio", SpeedRatio())
        b.ExportInput(gain.get_input_port(), "rotor_speed")
        b.ConnectInput("rotor_speed", ratio.GetInputPort("rotor_speed"))
        b.Connect(gain.get_output_port(), ratio.GetInputPort("effective_speed"))
        b.ExportOutput(gain.get_output_port(), "rotor_speed")
        b.ExportOutput(ratio.GetOutputPort("effectiveness"), "effectiveness")
        b.BuildInto(self)

    @property
    def faults(self):
        return self._faults


def make_fault_injector(faults=(), *, vehicle: Vehicle | None = None, period: float = 1e-3):
    """The fault block of ``faults``: :class:`FaultGain` (C++, no Python call per plant step)
    where it applies, else :class:`FaultInjector`; the same ports and numbers either way."""
    if abrupt_gain_table(faults) is not None:
        return FaultGain(faults)
    return FaultInjector(faults, vehicle=vehicle, period=period)

