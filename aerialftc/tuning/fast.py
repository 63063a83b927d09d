"""Fast evaluation engine: a whole population of gain sets flown at once, compiled.

The Drake diagram of :mod:`aerialftc.diagrams.flight` flies one gain set at a time (about 3.7 s
per 6 s flight of ``quad-tuning``). For a vehicle without an arm the same closed loop is a
handful of kernels of the functional core, each the one implementation behind a LeafSystem's
numpy function; the step loop here (:func:`_fly_one`, numba) calls them per particle, and
``prange`` spreads the particles over the cores. Why numba: the vectorised-numpy version of this
loop (the engine's first version) paid about 0.75 ms of fixed dispatch overhead per 1 ms plant
step whatever the population size, which made a 6,000-evaluation MOPSO (60 generations of 100)
take 414 s; compiled, a particle-step costs 0.8-1.1 µs of wall time on this 2-core machine
(both cores) and nothing is fixed per step, so that tuning takes about 30 s
(benchmarks/fast_engine.py). torch on the CPU has a larger per-operation overhead than
numpy for arrays this small, so it was not a candidate for the step loop.

* controller: :func:`aerialftc.systems.smc.smc_step` (the kernel of ``smc_update``) at the
  control period, held output, the initial state of :func:`~aerialftc.systems.smc.initial_state`,
  hover thrust held before the first update (as
  :class:`~aerialftc.systems.controller.SlidingModeController`);
* rotors: :func:`~aerialftc.systems.rotors.inverse_mix_into` (2.47, clipped), the lag
  :func:`~aerialftc.systems.rotors.rotor_lag_step` (2.88) and the faults
  :func:`~aerialftc.systems.rotors.effectiveness_at` (2.48);
* airframe: :func:`aerialftc.systems.reference_model.newton_euler_into` (2.81-2.85, the
  exact rigid body without an arm, rotor wrench of 2.32-2.46) with the controller's 21-element
  ``state`` from :func:`~aerialftc.systems.reference_model.reference_state_into`;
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
from types import SimpleNamespace

import numpy as np
from numba import prange

from aerialftc.controllers import CONTROLLER_NAMES, gains_from_vector
from aerialftc.frames import (
    DOF_NAMES,
    POSE,
    REFERENCE_SIZE,
    STATE_SIZE,
    quaternion_rotation_into,
    thesis_euler_of_rotation_into,
)
from aerialftc.jit import cross_into, njit, parallel_njit
from aerialftc.scenario import Scenario, load_scenario, resolve_gains
from aerialftc.systems.disturbances import disturbance_at, noise_index, noise_table
from aerialftc.systems.reference_model import (
    NEWTON_EULER_WORK,
    REFERENCE_STATE_WORK,
    ReferenceModel,
    lumped_mass_properties,
    newton_euler_into,
    reference_state_into,
)
from aerialftc.systems.rotors import (
    _inverse_mixer_matrix,
    effectiveness_at,
    inverse_mix_into,
    mix_into,
    mixer_matrix,
    rotor_lag_step,
)
from aerialftc.systems.smc import (
    DEFAULT_FILTER_OMEGA,
    DEFAULT_MAX_TILT,
    SMC_WORK,
    VehicleTerms,
    initial_state,
    pack_gains,
    pack_state,
    smc_step,
    structure_codes,
)
from aerialftc.tuning.problem import (
    PENALTY,
    Evaluation,
    GainTuningProblem,
    combine_seeds,
    flight_evaluation,
    objective_values,
)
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
    detail : dict name → (B, N, k): ``state`` (21), ``rotor_speed``, ``rotor_command``,
        ``saturated`` (4 each), when flown with ``detail=True``; else empty.
    effectiveness : (N, 4) the fault schedule f_e(t) (shared).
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
    detail: dict
    effectiveness: np.ndarray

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
    if result.detail:
        signals["state"] = result.detail["state"][rows].reshape(b * n, STATE_SIZE)
        signals["effectiveness"] = np.tile(result.effectiveness, (b, 1))
        for name in ("rotor_speed", "rotor_command", "saturated"):
            signals[name] = result.detail[name][rows].reshape(b * n, 4)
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
    values = {k: (v[None] if v.ndim == 1 else v) for k, v in values.items() if v.ndim}
    batch = np.broadcast_shapes(*(v.shape for v in values.values()))
    if len(batch) != 2 or batch[1] != 6:
        raise ValueError(f"gains_batch: fields must be (B, 6), got {batch}")
    batched = {k: np.broadcast_to(v, batch).copy() for k, v in values.items()}
    return SimpleNamespace(**batched), batch[0]


STATUS_NAMES = ("completed", "diverged", "crashed", "diverged")
STATUS_MESSAGES = (
    "",
    "diverged: non-finite plant state",
    "crashed: below the ground",
    "diverged: tilt beyond 80 degrees",
)


@njit
def _fly_one(b, codes, vt, G, cs0, init, sched, noise, mats, params, ratio, n_steps, logs,
             detail, status, sim_time):  # fmt: skip
    """Fly particle ``b`` for ``n_steps`` plant steps (kernel; see :func:`simulate_population`).

    ``detail`` holds the logs of the full ``state``, rotor speeds, commands and saturation flags,
    written only where their first axis is not empty. ``noise`` is this particle's sensor-noise
    table (:func:`aerialftc.systems.disturbances.noise_table`), added to the state the
    controller sees, as the diagram's SensorNoise block does.
    """
    x0, quat0, omega0, U0 = init
    eff_log, eff_next, dist0, dist_next, ref = sched
    I_S, I_S_inv, M, Minv = mats
    h, dt_c, m, I_r, lo, hi, T_up, T_down = params[0:8]
    max_tilt, filter_omega, crash_depth, cos_max_tilt = params[8:12]
    pose, att_log, s_log, u_log, ua_log = logs
    state_log, rotor_log, cmd_log, sat_log = detail
    x, xdot = x0.copy(), np.empty(12)
    p_W, v_W, w_W = x0[0:3].copy(), np.zeros(3), np.zeros(3)
    quat, dq, R = quat0.copy(), np.empty(4), np.empty((3, 3))
    quaternion_rotation_into(quat, R)
    omega, omega_cmd, sat, we = omega0.copy(), np.empty(4), np.empty(4), np.empty(4)
    U, s_held, att_held = U0.copy(), np.zeros(6), np.zeros(2)
    cs, cs_new = cs0.copy(), np.empty(cs0.size)
    state, a_B, wxV, ones, no_cmd = np.empty(21), np.empty(3), np.empty(3), np.ones(4), np.zeros(6)
    w_ne, w_ref, w_smc = (
        np.empty(NEWTON_EULER_WORK),
        np.empty(REFERENCE_STATE_WORK),
        np.empty(SMC_WORK),
    )
    for i in range(4):
        we[i] = omega[i] * eff_log[0, i]
    newton_euler_into(x, R, we, m, I_S, I_S_inv, dist0, M, I_r, xdot, w_ne)
    k = 0
    for n in range(n_steps + 1):
        tick = n % ratio == 0
        if tick:  # the loggers publish the values held at t_n, before its updates
            k = n // ratio
            pose[b, k] = x[0:6]
            att_log[b, k] = att_held
            s_log[b, k] = s_held
            u_log[b, k] = U
            for i in range(4):
                we[i] = omega[i] * eff_log[n, i]
            mix_into(M, we, ua_log[b, k])  # 2.47-2.48
            if state_log.shape[0] > 0:
                reference_state_into(x, R, xdot, state_log[b, k], w_ref)
                rotor_log[b, k] = omega
                inverse_mix_into(Minv, U, ones, lo, hi, cmd_log[b, k], sat_log[b, k])
        if n == n_steps:
            break
        # airframe first: semi-implicit Euler in the plant's coordinates (world velocities,
        # quaternion) with the wrench of f_e(t_n)·ω_n and the disturbance at t_n
        cross_into(x[9:12], x[6:9], wxV)
        for i in range(3):
            a_B[i] = xdot[6 + i] + wxV[i]
        for i in range(3):
            v_W[i] += h * (R[i, 0] * a_B[0] + R[i, 1] * a_B[1] + R[i, 2] * a_B[2])
            w_W[i] += h * (R[i, 0] * xdot[9] + R[i, 1] * xdot[10] + R[i, 2] * xdot[11])
        for i in range(3):
            p_W[i] += h * v_W[i]
        dq[0] = -(w_W[0] * quat[1] + w_W[1] * quat[2] + w_W[2] * quat[3])  # (0, ω) ⊗ q
        dq[1] = quat[0] * w_W[0] + (w_W[1] * quat[3] - w_W[2] * quat[2])
        dq[2] = quat[0] * w_W[1] + (w_W[2] * quat[1] - w_W[0] * quat[3])
        dq[3] = quat[0] * w_W[2] + (w_W[0] * quat[2] - w_W[1] * quat[1])
        for i in range(4):
            quat[i] += (0.5 * h) * dq[i]
        quaternion_rotation_into(quat, R)
        # the reference model's 12-state of the plant's, as StateOutput reads it
        for i in range(3):
            x[i] = p_W[i]
            x[6 + i] = R[0, i] * v_W[0] + R[1, i] * v_W[1] + R[2, i] * v_W[2]
            x[9 + i] = R[0, i] * w_W[0] + R[1, i] * w_W[1] + R[2, i] * w_W[2]
        thesis_euler_of_rotation_into(R, x[3:6])
        # rotors: the mixer of the U held at t_n (before this instant's controller update)
        inverse_mix_into(Minv, U, ones, lo, hi, omega_cmd, sat)
        for i in range(4):
            omega[i] = rotor_lag_step(omega[i], omega_cmd[i], h, T_up, T_down)  # 2.88
            we[i] = omega[i] * eff_next[n, i]
        newton_euler_into(x, R, we, m, I_S, I_S_inv, dist_next[n], M, I_r, xdot, w_ne)
        if tick:  # the controller sees the airframe already stepped
            reference_state_into(x, R, xdot, state, w_ref)
            row = noise_index(n * h, dt_c, noise.shape[0])
            for i in range(21):
                state[i] += noise[row, i]
            smc_step(codes, vt, G, state, ref[k], cs, dt_c, max_tilt, filter_omega, False,
                     no_cmd, U, s_held, att_held, cs_new, w_smc)  # fmt: skip
            cs[:] = cs_new
        # the diagram's monitor, after the step
        finite = True
        for i in range(12):
            if not np.isfinite(x[i]):
                finite = False
        code = 0
        if not finite:
            code = 1
        elif x[2] < -crash_depth:
            code = 2
        elif np.cos(x[3]) * np.cos(x[4]) < cos_max_tilt:
            code = 3
        if code:
            status[b] = code
            sim_time[b] = n * h + h
            return


@parallel_njit
def _fly_population(n_particles, codes, vt, G, cs0, x0, quat0, omega0, U0, eff_log, eff_next,
                    dist0, dist_next, ref, noise, noise_of, I_S, I_S_inv, M, Minv, params,
                    ratio, n_steps,
                    pose, att_log, s_log, u_log, ua_log, state_log, rotor_log, cmd_log, sat_log,
                    status, sim_time):  # fmt: skip
    """All particles, spread over the cores (plain array arguments: numba's parfor lowering
    does not take tuples)."""
    for b in prange(n_particles):
        _fly_one(b, codes, vt, G[b], cs0[b], (x0, quat0, omega0, U0),
                 (eff_log, eff_next, dist0, dist_next, ref), noise[noise_of[b]],
                 (I_S, I_S_inv, M, Minv), params,
                 ratio, n_steps, (pose, att_log, s_log, u_log, ua_log),
                 (state_log, rotor_log, cmd_log, sat_log), status, sim_time)  # fmt: skip


_SCHEDULES: dict[str, tuple] = {}


def _schedule(scenario: Scenario):
    """Mission reference at the control instants, and f_e and the disturbance at the plant
    instants, for ``scenario`` (shared by every particle; cached per scenario text)."""
    from aerialftc.diagrams.flight import mission_trajectory

    key = scenario.to_toml()
    if key in _SCHEDULES:
        return _SCHEDULES[key]
    h = float(scenario.time_step)
    ratio = int(round(scenario.control_period / h))
    n_steps = int(round(scenario.duration / h))
    traj = mission_trajectory(scenario)
    faults, windows = tuple(scenario.faults), tuple(scenario.disturbances)
    t_log = [n * h for n in range(n_steps + 1)]  # t_n, as the step loop forms it
    t_next = [t + h for t in t_log[:-1]]  # t_n + h, where step n evaluates the derivative
    ref = np.array([traj.reference_at(t) for t in t_log[::ratio]])
    eff_log = np.array([effectiveness_at(t, faults) for t in t_log])
    eff_next = np.array([effectiveness_at(t, faults) for t in t_next])
    dist = np.array([disturbance_at(t, windows) for t in [0.0] + t_next])
    out = (ref, eff_log, eff_next, dist[0], dist[1:])
    if len(_SCHEDULES) > 16:
        _SCHEDULES.clear()
    _SCHEDULES[key] = out
    return out


def simulate_population(
    scenario: Scenario | str,
    gains_batch,
    *,
    max_tilt: float = DEFAULT_MAX_TILT,
    filter_omega: float = DEFAULT_FILTER_OMEGA,
    detail: bool = False,
    seeds=None,
) -> BatchResult:
    """Fly ``scenario`` once per gain set, all B at once (compiled, every core).

    Parameters
    ----------
    scenario : Scenario or str
        A vehicle without an arm, an SMC controller, no FDD, no attitude mission.
    gains_batch : (B, n_var) array or gains dataclass with (B, 6) fields
        Decision vectors in :func:`aerialftc.controllers.tuning_labels` order (fixed gains from
        the scenario), or the scenario controller's gains batched over the first axis.
    max_tilt, filter_omega : float
        Guards of :func:`aerialftc.systems.smc.smc_update`, as the controller block.
    detail : bool
        Also log the whole 21-element ``state``, the rotor speeds, commands and saturation flags
        (``BatchResult.detail``) — for single flights (``fly --engine fast``); tuning needs
        only the pose.
    seeds : (B,) ints, optional
        Sensor-noise seed of each particle (default the scenario's seed for all); used only
        when the scenario has ``[noise]``.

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
    from aerialftc.diagrams.flight import CRASH_DEPTH, MAX_TILT

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    check_supported(scenario)
    gains, B = _batched_gains(scenario, gains_batch)
    wall0 = time.perf_counter()
    v = scenario.vehicle
    terms = VehicleTerms.from_vehicle(v)
    h = float(scenario.time_step)
    dt_c = float(scenario.control_period)
    ratio = int(round(dt_c / h))
    n_steps = int(round(scenario.duration / h))
    n_samples = n_steps // ratio + 1
    m, I_S = lumped_mass_properties(v)[0::2]
    I_S = np.ascontiguousarray(I_S, dtype=float)
    ref, eff_log, eff_next, dist0, dist_next = _schedule(scenario)

    start = scenario.mission.waypoints[0]
    x0 = np.ascontiguousarray(ReferenceModel.initial_state(start[1:4], yaw=start[4])[:12])
    quat0 = np.array([np.cos(start[4] / 2.0), 0.0, 0.0, np.sin(start[4] / 2.0)])
    omega0 = np.full(4, float(v.hover_omega))
    U0 = np.array([terms.mass * GRAVITY, 0.0, 0.0, 0.0])  # held before the first update
    seeds = np.full(B, scenario.seed) if seeds is None else np.asarray(seeds).reshape(-1)
    if seeds.shape != (B,) or seeds.dtype.kind not in "iu" or np.any(seeds < 0):
        raise ValueError(f"seeds must be {B} integers >= 0, one per particle")
    if scenario.noise.active:
        unique, noise_of = np.unique(seeds, return_inverse=True)
        noise = np.stack([noise_table(scenario.noise, seed=int(sd), period=dt_c,
                                      duration=scenario.duration) for sd in unique])  # fmt: skip
    else:  # a table of zeros: adds nothing
        noise, noise_of = np.zeros((1, 1, STATE_SIZE)), np.zeros(B, dtype=np.int64)
    noise_of = np.ascontiguousarray(noise_of, dtype=np.int64)
    G = np.ascontiguousarray(pack_gains(gains))
    cs0 = np.ascontiguousarray(pack_state(initial_state(scenario.controller, gains, (B,))))

    pose = np.zeros((B, n_samples, 6))
    att_log = np.zeros((B, n_samples, 2))
    s_log = np.zeros((B, n_samples, 6))
    u_log = np.zeros((B, n_samples, 4))
    ua_log = np.zeros((B, n_samples, 4))
    code = np.zeros(B, dtype=np.int64)
    bd = B if detail else 0
    detail = tuple(np.zeros((bd, n_samples, k)) for k in (STATE_SIZE, 4, 4, 4))
    sim_time = np.full(B, float(n_steps) * h)
    params = np.array([
        h, dt_c, m, v.I_r, v.omega_min, v.omega_max, v.T_c_up, v.T_c_down,
        max_tilt, filter_omega, CRASH_DEPTH, np.cos(MAX_TILT),
    ], dtype=float)  # fmt: skip
    _fly_population(
        B,
        structure_codes(scenario.controller),
        np.array(terms, dtype=float),
        G,
        cs0,
        *(x0, quat0, omega0, U0),
        *(eff_log, eff_next, dist0, dist_next, ref),
        noise,
        noise_of,
        *(I_S, np.linalg.inv(I_S), mixer_matrix(v), _inverse_mixer_matrix(v)),
        params,
        ratio,
        n_steps,
        *(pose, att_log, s_log, u_log, ua_log),
        *detail,
        code,
        sim_time,
    )
    status = np.array(STATUS_NAMES, dtype=object)[code]
    message = np.array(STATUS_MESSAGES, dtype=object)[code]
    return BatchResult(
        np.arange(n_samples) * dt_c,
        pose,
        ref,
        att_log,
        s_log,
        u_log,
        ua_log,
        status,
        message,
        sim_time,
        time.perf_counter() - wall0,
        dict(zip(("state", "rotor_speed", "rotor_command", "saturated"), detail, strict=True))
        if bd
        else {},
        eff_log[::ratio],
    )


def fly(scenario: Scenario | str):
    """Fly one scenario with its own gains through the fast engine (``fly --engine fast``).

    Returns the :class:`aerialftc.diagrams.flight.FlightLog` the Drake path would write, with
    the signals this engine has: ``state``, ``reference``, ``control``, ``control_actual``,
    ``rotor_speed``, ``rotor_command``, ``saturated``, ``effectiveness``, ``sliding_surface``,
    ``attitude_reference``. Raises ValueError (one line) for a scenario it cannot fly.

    Pose, rates, body rates, controls and rotor signals equal the diagram's to rounding. The
    accelerations in ``state`` (columns 12-17) are the model's derivative at t_n; the discrete
    MultibodyPlant reports the last step's (v_n − v_{n−1})/h instead (zero at t = 0), so these
    columns differ by one plant step (measured: up to 0.07 rad/s² on ``quad-tuning``).
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    check_supported(scenario)
    return simulate_population(scenario, resolve_gains(scenario), detail=True).flight_log(0)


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
        """One :class:`~aerialftc.tuning.problem.Evaluation` per row of ``X`` (B, n_var).

        With ``[tuning] seeds = S`` each row flies S times (noise seeds ``seed … seed + S − 1``)
        in the same batch, combined by :func:`aerialftc.tuning.problem.combine_seeds`.
        """
        X = np.atleast_2d(np.asarray(X, dtype=float))
        scenario = self.scenario_for(self.nominal)
        t_fault = min((f.t for f in scenario.faults), default=None)
        dof_idx = [DOF_NAMES.index(d) for d in self.dofs]
        n_seeds = len(self.seeds)
        per_chunk = max(1, self.chunk // n_seeds)
        out: list[Evaluation] = []
        for lo in range(0, X.shape[0], per_chunk):
            Xc = X[lo : lo + per_chunk]
            w0 = time.perf_counter()
            flights = np.repeat(Xc, n_seeds, axis=0)  # row i, seed k at i·S + k
            seeds = np.tile(np.asarray(self.seeds, dtype=np.int64), len(Xc))
            try:
                res = simulate_population(scenario, flights, seeds=seeds)
            except ValueError as err:  # e.g. a vector outside the bounds
                msg = str(err).splitlines()[0]
                wall = (time.perf_counter() - w0) / len(Xc)
                out += [Evaluation(x, np.full(self.n_obj, PENALTY), 2.0, "error", msg, wall)
                        for x in Xc]  # fmt: skip
                continue
            F = batch_objectives(res, self.objectives, dof_idx, t_fault, scenario.vehicle.mass)
            wall = (time.perf_counter() - w0) / len(Xc)
            for i, x in enumerate(Xc):
                one = [
                    flight_evaluation(
                        x,
                        F[j],
                        str(res.status[j]),
                        str(res.message[j]),
                        float(res.sim_time_s[j]),
                        scenario.duration,
                        self.n_obj,
                        wall,
                    )  # fmt: skip
                    for j in range(i * n_seeds, (i + 1) * n_seeds)
                ]
                out.append(combine_seeds(x.copy(), one, self.n_obj, wall))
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
    "fly",
    "FastGainTuningProblem",
    "batch_objectives",
    "check_supported",
    "simulate_population",
]
