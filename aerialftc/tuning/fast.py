"""Fast evaluation engine: a whole population of gain sets flown at once in vectorised numpy.

The Drake diagram of :mod:`aerialftc.diagrams.flight` flies one gain set at a time (about 3.7 s
per 6 s flight of ``quad-tuning``). For a vehicle without an arm the same closed loop is a
handful of pure functions, each already the one implementation behind a LeafSystem:

* controller: :func:`aerialftc.systems.smc.smc_update` at the control period, held output, the
  initial state of :func:`~aerialftc.systems.smc.initial_state`, hover thrust held before the
  first update (as :class:`~aerialftc.systems.controller.SlidingModeController`);
* rotors: :func:`~aerialftc.systems.rotors.inverse_mix` (2.47, clipped), the lag
  :func:`~aerialftc.systems.rotors.rotor_lag_step` (2.88) and the faults
  :func:`~aerialftc.systems.rotors.effectiveness_at` (2.48);
* airframe: :func:`aerialftc.systems.reference_model.newton_euler_derivatives` (2.81-2.85, the
  exact rigid body without an arm, rotor wrench of 2.32-2.46) with the controller's 21-element
  ``state`` from :func:`~aerialftc.systems.reference_model.reference_state_output`;
* mission and uncertainty: :func:`aerialftc.diagrams.flight.mission_trajectory` and
  :func:`aerialftc.systems.disturbances.disturbance_at`, sampled once per step for all particles.

Timing follows the diagram's discrete events (measured against it: signals agree to 1e-13 over
the 6 s flight). At plant step n (t_n = n·h, h = ``time_step``) the discrete MultibodyPlant
steps first — the controller's update at t_n already sees its new state x_{n+1} — from the
effective rotor speeds f_e(t_n)·ω_n and the disturbance at t_n; the rotor lag steps from the
mixer of the U held at t_n; every ``control_period / time_step`` steps the controller updates
from x_{n+1} and the reference at t_n. The airframe step is Drake's semi-implicit Euler in
Drake's coordinates: world velocities v_{n+1} = v_n + h·a(x_n), ω_{n+1} = ω_n + h·α(x_n)
(a, α from the body-frame V̇, ω̇ of 2.82/2.85), then p_{n+1} = p_n + h·v_{n+1} and the
quaternion q_{n+1} = q_n + (h/2)·(0, ω_{n+1}) ⊗ q_n, read back as thesis angles through the
rotation matrix as :class:`aerialftc.systems.plant.StateOutput` does (stepping the Euler angles
and body velocities instead differs from Drake by O(h), up to 10 % in the chattering indices).
Signals are kept at the control rate, as the diagram's loggers publish them: the values held at
t_k, before that instant's updates.

A particle whose state turns non-finite, whose Z goes below −0.2 m (crash) or whose tilt passes
80° (:data:`aerialftc.diagrams.flight.CRASH_DEPTH`, :data:`~aerialftc.diagrams.flight.MAX_TILT`)
is frozen at that step with the diagram's status and message; the others fly on.

Objectives (:class:`FastGainTuningProblem`) use the Drake path's own code on the batch:
:meth:`aerialftc.diagrams.flight.FlightLog.tracking_error`,
:func:`aerialftc.diagrams.report.actual_dof_inputs` and
:func:`aerialftc.tuning.problem.objective_values` (one call per chunk, the particles' DoFs
side by side as columns), with :data:`~aerialftc.tuning.problem.PENALTY` and
G = 1 + (1 − t_end / duration) for a flight that did not complete, as
:class:`~aerialftc.tuning.problem.GainTuningProblem` does.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, fields

import numpy as np

from aerialftc.controllers import CONTROLLER_NAMES, gains_from_vector
from aerialftc.frames import (
    DOF_NAMES,
    POSE,
    REFERENCE_SIZE,
    STATE_SIZE,
    quaternion_rotation,
    thesis_euler,
)
from aerialftc.scenario import Scenario, load_scenario, resolve_gains
from aerialftc.systems.disturbances import disturbance_at
from aerialftc.systems.reference_model import (
    ReferenceModel,
    lumped_mass_properties,
    newton_euler_derivatives,
    reference_state_output,
)
from aerialftc.systems.rne import _cross
from aerialftc.systems.rotors import effectiveness_at, inverse_mix, mix, rotor_lag_step
from aerialftc.systems.smc import (
    DEFAULT_FILTER_OMEGA,
    DEFAULT_MAX_TILT,
    VehicleTerms,
    initial_state,
    smc_update,
    structure_of,
)
from aerialftc.tuning.problem import PENALTY, Evaluation, GainTuningProblem, objective_values
from aerialftc.vehicles import GRAVITY

DEFAULT_CHUNK = 200  # particles per simulate_population call inside the problem (memory)


@dataclass(frozen=True)
class BatchResult:
    """Signals of B flights at the control rate (N samples), as the diagram logs them.

    Attributes
    ----------
    t : (N,) sample times, s.
    pose : (B, N, 6) X, Y, Z, φ, θ, ψ (thesis coordinates).
    reference : (N, 12) the mission reference (shared).
    attitude_reference : (B, N, 2) held φ_d, θ_d of 3.6-3.7.
    sliding_surface : (B, N, 6) held s.
    control : (B, N, 4) held desired U1..U4.
    control_actual : (B, N, 4) U1..U4 of the effective rotor speeds (2.47-2.48).
    status : (B,) "completed" | "crashed" | "diverged".
    message : (B,) the diagram monitor's message ("" when completed).
    sim_time_s : (B,) time at which each flight ended, s.
    wall_time_s : float, for the whole batch.
    """

    t: np.ndarray
    pose: np.ndarray
    reference: np.ndarray
    attitude_reference: np.ndarray
    sliding_surface: np.ndarray
    control: np.ndarray
    control_actual: np.ndarray
    status: np.ndarray
    message: np.ndarray
    sim_time_s: np.ndarray
    wall_time_s: float

    @property
    def size(self) -> int:
        return int(self.status.shape[0])

    def flight_log(self, i: int):
        """Particle ``i`` as a :class:`aerialftc.diagrams.flight.FlightLog` (finite part)."""
        return _as_log(self, np.array([i]))


def _as_log(result: BatchResult, rows):
    """Particles ``rows`` stacked sample after sample into one FlightLog ((len(rows)·N, ·))."""
    from aerialftc.diagrams.flight import FlightLog

    b, n = len(rows), result.t.size
    state = np.zeros((b, n, STATE_SIZE))
    state[..., POSE] = result.pose[rows]
    signals = {
        "state": state.reshape(b * n, STATE_SIZE),
        "reference": np.broadcast_to(result.reference, (b, n, REFERENCE_SIZE)).reshape(b * n, -1),
        "attitude_reference": result.attitude_reference[rows].reshape(b * n, 2),
        "sliding_surface": result.sliding_surface[rows].reshape(b * n, 6),
        "control": result.control[rows].reshape(b * n, 4),
        "control_actual": result.control_actual[rows].reshape(b * n, 4),
    }
    t = np.tile(result.t, b)
    if b == 1:
        i = int(rows[0])
        keep = result.t <= result.sim_time_s[i] + 1e-9
        signals = {k: v[keep] for k, v in signals.items()}
        t = t[keep]
        return FlightLog(
            t,
            signals,
            str(result.status[i]),
            str(result.message[i]),
            float(result.sim_time_s[i]),
            result.wall_time_s,
        )
    return FlightLog(t, signals, "completed", "", float(result.t[-1]), result.wall_time_s)


def check_supported(scenario: Scenario) -> None:
    """Raise ValueError naming the first field of ``scenario`` the fast engine cannot fly."""
    if scenario.vehicle.arm is not None:
        raise ValueError(f"vehicle: the fast engine needs a vehicle without an arm, got "
                         f"{scenario.vehicle.name}")  # fmt: skip
    if scenario.controller not in CONTROLLER_NAMES:
        raise ValueError(f"controller: the fast engine flies the SMC family, not "
                         f"{scenario.controller!r}")  # fmt: skip
    if scenario.fdd != "none":
        raise ValueError(f"fdd: the fast engine flies passive FTC only, got {scenario.fdd!r}")
    if scenario.noise.active:
        raise ValueError("noise: the fast engine flies without sensor noise")
    if scenario.mission.attitude is not None:
        raise ValueError("mission: the fast engine does not fly attitude missions")
    if not scenario.time_step > 0:
        raise ValueError("plant.time_step: the fast engine needs a discrete plant (> 0)")
    ratio = scenario.control_period / scenario.time_step
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ValueError(
            f"controller.period must be a whole number of plant steps, got "
            f"{scenario.control_period} / {scenario.time_step}"
        )


def _batched_gains(scenario: Scenario, gains_batch):
    """A gains dataclass with (B, 6) fields from decision vectors (B, n) or batched gains."""
    if hasattr(gains_batch, "controller"):
        gains = gains_batch
    else:
        x = np.asarray(gains_batch, dtype=float)
        if x.ndim != 2:
            raise ValueError(f"gains_batch must be (B, n_var) vectors, got shape {x.shape}")
        gains = gains_from_vector(
            scenario.controller, x, scenario.vehicle.name, fixed=resolve_gains(scenario)
        )
    if gains.controller != scenario.controller:
        raise ValueError(
            f"gains_batch: gains for {gains.controller}, scenario flies {scenario.controller}"
        )
    values = {f.name: np.asarray(getattr(gains, f.name), dtype=float) for f in fields(gains)}
    values = {k: v for k, v in values.items() if v.ndim}
    batch = np.broadcast_shapes(*(v.shape for v in values.values()))
    if len(batch) != 2 or batch[1] != 6:
        raise ValueError(f"gains_batch: fields must be (B, 6), got {batch}")
    return _Gains({k: np.broadcast_to(v, batch).copy() for k, v in values.items()}), batch[0]


class _Gains:
    """Attribute view of (B, 6) gain arrays that can be narrowed to surviving particles."""

    def __init__(self, values):
        self._values = values
        self.__dict__.update(values)

    def take(self, rows):
        return _Gains({k: v[rows] for k, v in self._values.items()})


def _omega_times_quat(w, q):
    """(0, ω) ⊗ q: twice q̇ for a world-frame angular velocity ω (the quaternion mobilizer)."""
    out = np.empty_like(q)
    out[..., 0] = -np.einsum("...i,...i->...", w, q[..., 1:])
    out[..., 1:] = q[..., 0:1] * w + _cross(w, q[..., 1:])
    return out


def _model_state(p_W, R, v_W, w_W):
    """The reference model's 12-state (X, Y, Z, thesis angles, body V, body rates) of the plant's
    state (R of the quaternion), the conversion of :class:`aerialftc.systems.plant.StateOutput`."""
    rpy = np.stack(
        [
            np.arctan2(R[..., 2, 1], R[..., 2, 2]),
            np.arctan2(-R[..., 2, 0], np.hypot(R[..., 0, 0], R[..., 1, 0])),
            np.arctan2(R[..., 1, 0], R[..., 0, 0]),
        ],
        axis=-1,
    )
    Rt = np.swapaxes(R, -1, -2)
    return np.concatenate(
        [
            p_W,
            thesis_euler(rpy),
            np.einsum("...ij,...j->...i", Rt, v_W),
            np.einsum("...ij,...j->...i", Rt, w_W),
        ],
        axis=-1,
    )


def simulate_population(
    scenario: Scenario | str,
    gains_batch,
    *,
    max_tilt: float = DEFAULT_MAX_TILT,
    filter_omega: float = DEFAULT_FILTER_OMEGA,
) -> BatchResult:
    """Fly ``scenario`` once per gain set, all B at once.

    Parameters
    ----------
    scenario : Scenario or str
        A vehicle without an arm, an SMC controller, no FDD, no sensor noise.
    gains_batch : (B, n_var) array or gains dataclass with (B, 6) fields
        Decision vectors in :func:`aerialftc.controllers.tuning_labels` order (fixed gains from
        the scenario), or the scenario controller's gains batched over the first axis.
    max_tilt, filter_omega : float
        Guards of :func:`aerialftc.systems.smc.smc_update`, as the controller block.

    Returns
    -------
    BatchResult

    Example
    -------
    >>> p = GainTuningProblem("quad-tuning")
    >>> r = simulate_population(p.scenario, np.tile(p.nominal, (10, 1)))
    >>> r.pose.shape
    (10, 3001, 6)
    """
    from aerialftc.diagrams.flight import CRASH_DEPTH, MAX_TILT, mission_trajectory

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    check_supported(scenario)
    gains, B = _batched_gains(scenario, gains_batch)
    wall0 = time.perf_counter()
    v = scenario.vehicle
    structure = structure_of(scenario.controller)
    terms = VehicleTerms.from_vehicle(v)
    h = float(scenario.time_step)
    dt_c = float(scenario.control_period)
    ratio = int(round(dt_c / h))
    n_steps = int(round(scenario.duration / h))
    n_samples = n_steps // ratio + 1
    mass_props = lumped_mass_properties(v)[0::2]
    traj = mission_trajectory(scenario)
    faults, windows = tuple(scenario.faults), tuple(scenario.disturbances)
    cos_max_tilt = np.cos(MAX_TILT)

    start = scenario.mission.waypoints[0]
    x = np.tile(ReferenceModel.initial_state(start[1:4], yaw=start[4]), (B, 1))
    p_W, v_W, w_W = x[:, 0:3].copy(), np.zeros((B, 3)), np.zeros((B, 3))
    quat = np.tile([np.cos(start[4] / 2.0), 0.0, 0.0, np.sin(start[4] / 2.0)], (B, 1))
    R = quaternion_rotation(quat)
    omega = np.full((B, 4), v.hover_omega)
    U = np.tile([terms.mass * GRAVITY, 0.0, 0.0, 0.0], (B, 1))  # held before the first update
    s_held = np.zeros((B, 6))
    att_held = np.zeros((B, 2))
    ctrl = initial_state(structure, gains, (B,))

    t = np.arange(n_samples) * dt_c
    pose = np.zeros((B, n_samples, 6))
    reference = np.zeros((n_samples, REFERENCE_SIZE))
    att_log = np.zeros((B, n_samples, 2))
    s_log = np.zeros((B, n_samples, 6))
    u_log = np.zeros((B, n_samples, 4))
    ua_log = np.zeros((B, n_samples, 4))
    status = np.full(B, "completed", dtype=object)
    message = np.full(B, "", dtype=object)
    sim_time = np.full(B, float(n_steps) * h)

    alive = np.arange(B)  # rows of the full arrays still flying; working arrays are compacted
    g = gains
    xdot = newton_euler_derivatives(x, omega * effectiveness_at(0.0, faults), v, mass_props,
                                    disturbance_at(0.0, windows) if windows else None)  # fmt: skip
    with np.errstate(all="ignore"):
        for n in range(n_steps + 1):
            tn = n * h
            tick = n % ratio == 0
            if tick:  # the loggers publish the values held at t_n, before its updates
                k = n // ratio
                reference[k] = ref = traj.reference_at(tn)
                pose[alive, k] = x[:, 0:6]
                att_log[alive, k] = att_held
                s_log[alive, k] = s_held
                u_log[alive, k] = U
                ua_log[alive, k] = mix(omega * effectiveness_at(tn, faults), v)  # 2.47-2.48
            if n == n_steps:
                break
            # airframe first (Drake steps the discrete MultibodyPlant before the other blocks
            # at t_n): semi-implicit Euler in the plant's own coordinates (world velocities,
            # quaternion) with the wrench of f_e(t_n)·ω_n and the disturbance at t_n
            v_W = v_W + h * np.einsum(
                "...ij,...j->...i", R, xdot[:, 6:9] + _cross(x[:, 9:12], x[:, 6:9])
            )
            w_W = w_W + h * np.einsum("...ij,...j->...i", R, xdot[:, 9:12])
            p_W = p_W + h * v_W
            quat = quat + (0.5 * h) * _omega_times_quat(w_W, quat)
            R = quaternion_rotation(quat)
            x = _model_state(p_W, R, v_W, w_W)
            # rotors: the mixer of the U held at t_n (before this instant's controller update)
            omega_cmd, _ = inverse_mix(U, v)
            omega = rotor_lag_step(omega, omega_cmd, h, v.T_c_up, v.T_c_down)  # 2.88
            t1 = tn + h
            d = disturbance_at(t1, windows) if windows else None
            xdot = newton_euler_derivatives(
                x, omega * effectiveness_at(t1, faults), v, mass_props, d
            )
            if tick:  # the controller sees the airframe already stepped (see the docstring)
                U, s_held, att_held, ctrl = smc_update(
                    structure,
                    terms,
                    g,
                    reference_state_output(x, xdot),
                    ref,
                    ctrl,
                    dt_c,
                    max_tilt=max_tilt,
                    filter_omega=filter_omega,
                )
            # the diagram's monitor, after the step
            finite = np.isfinite(x.sum(axis=1))
            crashed = finite & (x[:, 2] < -CRASH_DEPTH)
            tilted = finite & ~crashed & (np.cos(x[:, 3]) * np.cos(x[:, 4]) < cos_max_tilt)
            dead = ~finite | crashed | tilted
            if dead.any():
                sim_time[alive[dead]] = t1
                for mask, st, msg in (
                    (~finite, "diverged", "diverged: non-finite plant state"),
                    (crashed, "crashed", "crashed: below the ground"),
                    (tilted, "diverged", "diverged: tilt beyond 80 degrees"),
                ):
                    status[alive[mask]], message[alive[mask]] = st, msg
                keep = ~dead
                alive = alive[keep]
                if alive.size == 0:
                    break
                x, xdot, omega, U = x[keep], xdot[keep], omega[keep], U[keep]
                p_W, quat, v_W, w_W, R = p_W[keep], quat[keep], v_W[keep], w_W[keep], R[keep]
                s_held, att_held = s_held[keep], att_held[keep]
                ctrl = type(ctrl)(*(np.asarray(a)[keep] for a in ctrl))
                g = gains.take(alive)
    return BatchResult(
        t,
        pose,
        reference,
        att_log,
        s_log,
        u_log,
        ua_log,
        status,
        message,
        sim_time,
        time.perf_counter() - wall0,
    )


def batch_objectives(result: BatchResult, objectives, dofs, t_fault=None, mass=None):
    """(B, n_obj) objectives of the completed flights (NaN rows for the others).

    The Drake path's own functions on the batch: ``FlightLog.tracking_error``,
    ``actual_dof_inputs`` and ``objective_values`` with each particle's DoFs as columns.
    """
    from aerialftc.diagrams.report import actual_dof_inputs

    if mass is None:
        raise ValueError("mass: the vehicle's total mass is needed for U_x, U_y (3.4-3.5)")
    B, n = result.size, result.t.size
    cols = list(dofs)
    F = np.full((B, len(cols) * len(objectives)), np.nan)
    done = np.flatnonzero(result.status == "completed")
    if done.size == 0:
        return F
    log = _as_log(result, done) if done.size > 1 else result.flight_log(int(done[0]))

    def side_by_side(a):  # (b·N, 6) → (N, b·6)
        return a.reshape(done.size, n, 6).transpose(1, 0, 2).reshape(n, done.size * 6)

    e = side_by_side(log.tracking_error())
    u = side_by_side(actual_dof_inputs(log, mass))
    s = side_by_side(log.signals["sliding_surface"])
    all_cols = [6 * b + c for b in range(done.size) for c in cols]
    with np.errstate(all="ignore"):
        values = objective_values(result.t, e, u, s, objectives, all_cols, t_fault)
    F[done] = values.reshape(done.size, -1)
    return F


class _PopulationRunner:
    """Default runner of :class:`FastGainTuningProblem`: the whole population in one call."""

    def __call__(self, f, X):
        from aerialftc.tuning.runner import _out

        return [_out(ev) for ev in f.problem.evaluate_population(X)]


class _PopulationCall:
    """What a runner receives as ``f``: the problem, and ``f(x)`` for one vector."""

    def __init__(self, problem):
        self.problem = problem

    def __call__(self, x):
        from aerialftc.tuning.runner import _out

        return _out(self.problem.evaluate_population(np.asarray(x)[None])[0])


class FastGainTuningProblem(GainTuningProblem):
    """:class:`~aerialftc.tuning.problem.GainTuningProblem` flown by the fast engine.

    Same decision vector, bounds, objectives (names, order), ``G``, penalty and outputs
    (``F``, ``G``, ``status``, ``message``, ``wall_time_s``); a vectorised pymoo problem
    (``elementwise=False``): ``_evaluate`` hands the whole population to ``elementwise_runner``
    in one call — by default straight to :meth:`evaluate_population`, in a tuning run the
    :class:`aerialftc.tuning.runner.PersistentRunner`, which stores every row in SQLite and
    flies the vectors it has not seen in one :meth:`evaluate_population` call.

    Parameters
    ----------
    scenario, controller, objectives, dofs
        As :class:`~aerialftc.tuning.problem.GainTuningProblem`; the scenario must pass
        :func:`check_supported`.
    chunk : int
        Particles per :func:`simulate_population` call (memory: about 0.5 MB per particle of a
        6 s flight).

    Example
    -------
    >>> p = FastGainTuningProblem("quad-tuning")
    >>> p.n_var, p.n_obj
    (30, 18)
    """

    def __init__(
        self, scenario, controller=None, *, objectives=None, dofs=None, chunk=DEFAULT_CHUNK
    ):
        super().__init__(
            scenario,
            controller,
            objectives=objectives,
            dofs=dofs,
            elementwise=False,
            elementwise_runner=_PopulationRunner(),
        )
        check_supported(self.scenario_for(self.nominal))
        if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
            raise ValueError(f"chunk must be an integer >= 1, got {chunk!r}")
        self.chunk = chunk

    def __getstate__(self):
        state = self.__dict__.copy()
        state["elementwise_runner"] = _PopulationRunner()
        return state

    def evaluate_gains(self, x) -> Evaluation:
        """Fly one decision vector (a population of one); never raises."""
        return self.evaluate_population(np.asarray(x, dtype=float)[None])[0]

    def evaluate_population(self, X) -> list[Evaluation]:
        """One :class:`~aerialftc.tuning.problem.Evaluation` per row of ``X`` (B, n_var)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        scenario = self.scenario_for(self.nominal)
        t_fault = min((f.t for f in scenario.faults), default=None)
        dof_idx = [DOF_NAMES.index(d) for d in self.dofs]
        out: list[Evaluation] = []
        for lo in range(0, X.shape[0], self.chunk):
            Xc = X[lo : lo + self.chunk]
            w0 = time.perf_counter()
            try:
                res = simulate_population(scenario, Xc)
            except ValueError as err:  # e.g. a vector outside the bounds
                msg = str(err).splitlines()[0]
                wall = (time.perf_counter() - w0) / len(Xc)
                out += [Evaluation(x, np.full(self.n_obj, PENALTY), 2.0, "error", msg, wall)
                        for x in Xc]  # fmt: skip
                continue
            F = batch_objectives(res, self.objectives, dof_idx, t_fault, scenario.vehicle.mass)
            wall = (time.perf_counter() - w0) / len(Xc)
            for i, x in enumerate(Xc):
                status, message = str(res.status[i]), str(res.message[i])
                if status == "completed" and not np.all(np.isfinite(F[i])):
                    status, message = "diverged", "non-finite index"
                if status == "completed":
                    Fi, G = F[i], 0.0
                else:
                    Fi, G = (
                        np.full(self.n_obj, PENALTY),
                        1.0 + (1.0 - res.sim_time_s[i] / scenario.duration),
                    )
                out.append(Evaluation(x.copy(), Fi, float(G), status, message, wall))
        return out

    def _evaluate(self, X, out, *args, **kwargs):
        rows = self.elementwise_runner(_PopulationCall(self), X)
        out["F"] = np.array([r["F"] for r in rows])
        out["G"] = np.array([r["G"] for r in rows])
        for key in ("status", "message", "wall_time_s"):
            out[key] = np.array(
                [r[key] for r in rows], dtype=object if key != "wall_time_s" else float
            )


__all__ = [
    "BatchResult",
    "FastGainTuningProblem",
    "batch_objectives",
    "check_supported",
    "simulate_population",
]
