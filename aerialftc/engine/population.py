"""The fast engine's Python side: a population of gain sets of one scenario flown at once.

See :mod:`aerialftc.engine` for what it flies and how it steps.
"""

from __future__ import annotations

import hashlib
import pickle
import threading
import time
from dataclasses import dataclass, fields
from types import SimpleNamespace

import numpy as np

from aerialftc.controllers import CONTROLLER_NAMES, gains_from_vector
from aerialftc.engine.step import STATUS_MESSAGES, STATUS_NAMES, FlightArrays, fly_batch
from aerialftc.engine.uncertainty import (
    disturbance_table,
    effectiveness_table,
    fdd_estimate,
    sensor_noise,
    wind_tables,
)
from aerialftc.frames import POSE, STATE_SIZE
from aerialftc.scenario import Scenario, load_scenario, resolve_gains
from aerialftc.schedules import (
    arm_windows,
    attitude_trajectory,
    mission_trajectory,
)
from aerialftc.systems.arm_motion import EndEffectorPathSource, JointScheduleSource
from aerialftc.systems.clik import ClikGains, joint_limit_gradient
from aerialftc.systems.controller import attitude_mission_signals
from aerialftc.systems.faults import fault_schedule, needs_state
from aerialftc.systems.monitor import COS_MAX_TILT, CRASH_DEPTH, plant_steps
from aerialftc.systems.reference_model import ReferenceModel, lumped_mass_properties
from aerialftc.systems.rne import ArmArrays
from aerialftc.systems.rotors import _inverse_mixer_matrix, mixer_matrix
from aerialftc.systems.smc import (
    CTRL_STATE_SIZE,
    DEFAULT_FILTER_OMEGA,
    DEFAULT_MAX_TILT,
    VehicleTerms,
    initial_state,
    pack_gains,
    pack_state,
    structure_codes,
)
from aerialftc.vehicles import GRAVITY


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
        """Particle ``i`` as a :class:`aerialftc.diagrams.flight.FlightLog` of the samples up
        to its end, views of the batch's arrays (no copies: a long flight's log is a few
        hundred MB)."""
        from aerialftc.diagrams.flight import FlightLog

        k = int(np.searchsorted(self.t, self.sim_time_s[i] + 1e-9, side="right"))
        if self.detail:
            state = self.detail["state"][i, :k]
        else:
            state = np.zeros((k, STATE_SIZE))
            state[:, POSE] = self.pose[i, :k]
        signals = {
            "state": state,
            "reference": self.reference[:k],
            "attitude_reference": self.attitude_reference[i, :k],
            "sliding_surface": self.sliding_surface[i, :k],
            "control": self.control[i, :k],
            "control_actual": self.control_actual[i, :k],
        }
        if self.detail:
            signals["effectiveness"] = self.effectiveness[:k]
            for name, a in self.detail.items():
                if name != "state":
                    signals[name] = a[i, :k]
        return FlightLog(self.t[:k], signals, str(self.status[i]), str(self.message[i]),
                         float(self.sim_time_s[i]), self.wall_time_s)  # fmt: skip


def check_supported(scenario: Scenario) -> None:
    """Raise ValueError naming the first field of ``scenario`` the fast engine cannot fly."""
    firmware = scenario.structure == "crazyflie"
    if scenario.structure not in ("six_dof", "crazyflie"):
        raise ValueError(f"controller.structure: the fast engine flies six_dof and crazyflie, "
                         f"not {scenario.structure!r}")  # fmt: skip
    if scenario.controller not in CONTROLLER_NAMES and not (
        firmware and scenario.controller == "Mellinger"
    ):
        raise ValueError(f"controller: the fast engine flies the SMC family (and the firmware "
                         f"Mellinger in the crazyflie structure), not "
                         f"{scenario.controller!r}")  # fmt: skip
    if scenario.fdd not in ("none", "perfect", "nn"):
        raise ValueError(f"fdd: the fast engine flies none, perfect or nn, not {scenario.fdd!r}")
    if firmware and needs_state(scenario.faults):
        raise ValueError("faults: a fault of the crazyflie structure scales the desired PWM "
                         "(loe, total), not lock, float or hard-over")  # fmt: skip
    if scenario.fdd == "nn":
        _neural_net(scenario)
    if not scenario.time_step > 0:
        raise ValueError("plant.time_step: the fast engine needs a discrete plant (> 0)")
    ratio = scenario.control_period / scenario.time_step
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ValueError(
            f"controller.period must be a whole number of plant steps, got "
            f"{scenario.control_period} / {scenario.time_step}"
        )


_NETS: dict = {}


def _neural_net(scenario: Scenario):
    """(dense net arrays, two-net layout, EMA weight per control period, detector parameters)
    of the scenario's neural FDD: the model the diagram's :meth:`aerialftc.fdd.system.NeuralFdd.
    from_scenario` loads (and its checks). one_net or a merged bank: one net, an empty layout;
    two_net: the sysid and fault nets' arrays concatenated and the layout [sysid layers, its
    weights, its biases, the columns of :func:`aerialftc.fdd.inference.two_net_forward_into`...];
    a total-loss detector (:mod:`aerialftc.fdd.total_loss`): its arrays after those and the
    parameters [its layers, weights, biases, threshold, confirm], else no parameters;
    ValueError (one line) for a bank whose nets do not merge."""
    from aerialftc.fdd.system import NeuralFdd

    path = NeuralFdd.model_path(scenario)
    try:  # keyed by the file's bytes: a model rewritten at the same path is loaded again
        model_bytes = hashlib.sha256(path.read_bytes()).digest()
    except OSError:
        model_bytes = None  # (load_model below names the missing file)
    key = (model_bytes, str(path), _content_key(scenario.vehicle), scenario.control_period,
           scenario.structure)  # fmt: skip
    if key not in _NETS:
        if len(_NETS) > 8:
            _NETS.clear()
        model = NeuralFdd.from_scenario(scenario).model
        alpha = model.alpha_for(scenario.control_period)
        if model.structure == "two_net":
            sysid, fault, cols, _ = model.two_net_arrays()
            dense = tuple(np.concatenate([a, b]) for a, b in zip(sysid, fault, strict=True))
            layout = np.r_[sysid[2].size, sysid[0].size, sysid[1].size, cols].astype(np.int64)
            _NETS[key] = (dense, layout, alpha)
        else:
            net = model.single_net()
            if net is None:
                raise ValueError(f"fdd.model: the fast engine runs one_net, two_net and "
                                 f"mergeable bank FDD models, not this {model.structure} "
                                 f"(use --engine drake)")  # fmt: skip
            _NETS[key] = (net.dense, np.zeros(0, dtype=np.int64), alpha)
        det = model.detector
        if det is not None:  # its arrays after the net's, its layout in the parameters
            dense, layout, alpha = _NETS[key]
            dd = det.net.dense
            dense = tuple(np.concatenate([a, b]) for a, b in zip(dense, dd, strict=True))
            _NETS[key] = (dense, layout, alpha,
                          np.r_[dd[2].size, dd[0].size, dd[1].size, det.params])  # fmt: skip
        else:
            _NETS[key] = (*_NETS[key], np.zeros(0))
    return _NETS[key]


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


_SCHEDULES: dict[bytes, tuple] = {}


def _content_key(value) -> bytes:
    """A digest of everything ``value`` (a frozen Scenario or Vehicle) holds, for the caches
    below: two scenarios that differ in any field, a vehicle parameter included, differ here
    (their TOML text names the vehicle only)."""
    return hashlib.sha256(pickle.dumps(value, protocol=5)).digest()



def _schedule(scenario: Scenario):
    """Mission reference at the control instants, and f_e and the disturbance at the plant
    instants, for ``scenario`` (shared by every particle; cached by the scenario's content, the
    vehicle's parameters included)."""
    key = _content_key(scenario)
    if key in _SCHEDULES:
        return _SCHEDULES[key]
    h = float(scenario.time_step)
    ratio = int(round(scenario.control_period / h))
    n_steps = plant_steps(scenario.duration, h)
    t_log = np.arange(n_steps + 1) * h  # t_n = n·h, as the step loop forms it
    t_next = t_log[:-1] + h  # t_n + h, where step n evaluates the derivative
    att = attitude_trajectory(scenario) if scenario.structure == "six_dof" else None
    if att is None:  # (the crazyflie structure flies the mission trajectory, as its diagram)
        traj = mission_trajectory(scenario)
        ref = traj.reference_table(t_log[::ratio])
        att_cmd = np.zeros((0, 6))
    else:  # X, Y held at the start (not tracked), Z, ψ and φ_d, θ_d from the attitude rows
        hold = scenario.mission.waypoints[0, 1:3]
        pairs = [attitude_mission_signals(att, hold, float(t)) for t in t_log[::ratio]]
        ref = np.array([r for r, _ in pairs])
        att_cmd = np.array([c for _, c in pairs])
    eff_log = effectiveness_table(scenario.faults, t_log)
    eff_next = effectiveness_table(scenario.faults, t_next)
    dist = disturbance_table(scenario.disturbances, np.r_[0.0, t_next])
    v = scenario.vehicle
    n2 = 2 * v.arm.n_dof if v.arm is not None else 0
    jref, ee_ref = np.zeros((n_steps + 1, n2)), np.zeros((0, 6))
    if v.arm is not None and scenario.mission.ee_target:  # CLIK: the EE path at the ticks
        path = EndEffectorPathSource(arm_windows(scenario), vehicle=v)
        ee_ref = path.reference_table(t_log[::ratio])
    elif v.arm is not None:  # the joint schedule at t = 0 and at each t_n + h
        source = JointScheduleSource(v, arm_windows(scenario))
        jref = source.reference_table(np.r_[0.0, t_next])
    out = (ref, eff_log, eff_next, dist[0], dist[1:], att_cmd, jref[0], jref[1:], ee_ref)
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
        Anything :func:`check_supported` accepts (an SMC controller in either structure, or
        the firmware Mellinger in the crazyflie structure).
    gains_batch : (B, n_var) array or gains dataclass with (B, 6) fields
        Decision vectors in :func:`aerialftc.controllers.tuning_labels` order (fixed gains from
        the scenario), or the scenario controller's gains batched over the first axis. The
        firmware Mellinger has fixed gains: one flight, ``gains_batch`` not read (None).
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
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    check_supported(scenario)
    firmware = scenario.structure == "crazyflie"
    mellinger = scenario.controller == "Mellinger"
    if mellinger:  # the firmware's fixed gains: one flight
        gains, B = None, 1
    else:
        gains, B = _batched_gains(scenario, gains_batch)
    wall0 = time.perf_counter()
    v = scenario.vehicle
    terms = VehicleTerms.from_vehicle(v)
    h = float(scenario.time_step)
    dt_c = float(scenario.control_period)
    ratio = int(round(dt_c / h))
    n_steps = plant_steps(scenario.duration, h)  # the diagram's rule (flight_end)
    n_samples = n_steps // ratio + 1
    m, I_S = lumped_mass_properties(v)[0::2]
    I_S = np.ascontiguousarray(I_S, dtype=float)
    sched = _schedule(scenario)
    ref, eff_log, eff_next, dist0, dist_next, att_cmd, jref0, jref_next, ee_ref = sched

    start = scenario.mission.waypoints[0]
    x0 = np.ascontiguousarray(ReferenceModel.initial_state(start[1:4], yaw=start[4])[:12])
    quat0 = np.array([np.cos(start[4] / 2.0), 0.0, 0.0, np.sin(start[4] / 2.0)])
    omega0 = np.full(4, float(v.hover_omega))
    U0 = np.array([terms.mass * GRAVITY, 0.0, 0.0, 0.0])  # held before the first update
    seeds = np.full(B, scenario.seed) if seeds is None else np.asarray(seeds).reshape(-1)
    if seeds.shape != (B,) or seeds.dtype.kind not in "iu" or np.any(seeds < 0):
        raise ValueError(f"seeds must be {B} integers >= 0, one per particle")
    noise, noise_of = sensor_noise(scenario, seeds, dt_c)
    fdd, fdd_of = fdd_estimate(scenario, seeds, np.arange(n_steps + 1) * h)
    if scenario.fdd == "nn":  # the net in the loop; the table is not read
        (W_nn, c_nn, sizes_nn, widths_nn), two_nn, alpha, det_par = _neural_net(scenario)
    else:
        W_nn, c_nn, alpha, det_par = np.zeros(0), np.zeros(0), 1.0, np.zeros(0)
        sizes_nn, widths_nn = np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        two_nn = np.zeros(0, dtype=np.int64)
    # NeuralFdd's initial state, then the total-loss detector's layout and parameters
    nn_par = np.r_[alpha, v.mass * GRAVITY, 0.0, 0.0, 0.0, det_par]
    est_log = np.zeros((bd_nn := (B if detail and scenario.fdd == "nn" else 0), n_samples, 4))
    wind, wind_of = wind_tables(scenario, seeds)
    stateful = needs_state(scenario.faults)  # lock, float, hard-over: the fault kernel per step
    fsched = fault_schedule(scenario.faults if stateful else ())
    if mellinger:
        G, cs0 = np.zeros((1, 15, 6)), np.zeros((1, CTRL_STATE_SIZE))
    else:
        G = np.ascontiguousarray(pack_gains(gains))
        cs0 = np.ascontiguousarray(pack_state(initial_state(scenario.controller, gains, (B,))))
    fw = _firmware(scenario, cs0, n_samples if detail else 0, eff_log)
    if firmware:  # the fault scales the PWM (fw's table); the rotors' speeds are not faulted
        eff_log = eff_next = np.ones_like(eff_log)

    pose = np.zeros((B, n_samples, 6))
    att_log = np.zeros((B, n_samples, 2))
    s_log = np.zeros((B, n_samples, 6))
    u_log = np.zeros((B, n_samples, 4))
    ua_log = np.zeros((B, n_samples, 4))
    code = np.zeros(B, dtype=np.int64)
    bd = B if detail else 0
    detail = tuple(np.zeros((bd, n_samples, k)) for k in (STATE_SIZE, 4, 4, 4))
    detail += (np.zeros((bd if stateful else 0, n_samples, 4)),)  # the faults' effectiveness
    sim_time = np.full(B, float(n_steps) * h)
    params = np.array([
        h, dt_c, m, v.I_r, v.omega_min, v.omega_max, v.T_c_up, v.T_c_down,
        max_tilt, filter_omega, CRASH_DEPTH, COS_MAX_TILT, v.m_Q, GRAVITY,
        scenario.wind.density, h,  # the wind table's period: the plant step, as WindDrag's
        v.yaw_drag if scenario.body_drag else 0.0,  # the body's yaw damping γ
    ], dtype=float)  # fmt: skip
    if v.arm is not None:
        arm = ArmArrays.of(v.arm)
        q_init = np.asarray(v.arm.stowed, dtype=float)
        kp, kd = (np.asarray(g, dtype=float) for g in (v.arm.servo_kp, v.arm.servo_kd))
    else:
        arm = ArmArrays(np.zeros(0), np.zeros(0), np.zeros((0, 3)), np.eye(3), np.zeros(3))
        q_init, kp, kd = np.zeros(0), np.zeros(0), np.zeros(0)
    n2 = 2 * q_init.size
    arm_logs = tuple(np.zeros((bd if n2 else 0, n_samples, n2)) for _ in range(2))
    clik_on = bd if ee_ref.shape[0] else 0
    arm_logs += (np.zeros((clik_on, n_samples, 6)), np.zeros((clik_on, n_samples, 3)))
    gains_clik = ClikGains()  # ClikController's defaults, as the diagram builds it
    q_min = np.asarray(v.arm.joint_lower if v.arm else (), dtype=float)
    q_max = np.asarray(v.arm.joint_upper if v.arm else (), dtype=float)
    clik = (
        ee_ref,
        np.array([gains_clik.K, gains_clik.damping, float(gains_clik.joint_limit_weighting)]),
        q_min,
        q_max,
        np.abs(joint_limit_gradient(q_init, q_min, q_max)) if v.arm else np.zeros(0),
    )
    rec = _arm_recovery(scenario, bd, n_samples)
    ftc = _reduced_attitude(scenario, bd, n_samples)
    I_S_inv = np.linalg.inv(I_S)
    M, Minv = mixer_matrix(v), _inverse_mixer_matrix(v)
    arrays = FlightArrays(
        codes=np.zeros(4, dtype=np.int64) if mellinger else structure_codes(scenario.controller),
        vt=np.array(terms, dtype=float), G=G, cs0=cs0,
        x0=x0, quat0=quat0, omega0=omega0, U0=U0,
        eff_log=eff_log, eff_next=eff_next, dist0=dist0, dist_next=dist_next, ref=ref,
        noise=noise, noise_of=noise_of,
        I_S=I_S, I_S_inv=I_S_inv, M=M, Minv=Minv,
        I_Q=np.ascontiguousarray(v.inertia, dtype=float), params=params,
        ratio=ratio, n_steps=n_steps,
        pose=pose, att_log=att_log, s_log=s_log, u_log=u_log, ua_log=ua_log,
        state_log=detail[0], rotor_log=detail[1], cmd_log=detail[2], sat_log=detail[3],
        effp_log=detail[4], status=code, sim_time=sim_time,
        arm_L=arm.lengths, arm_m=arm.masses, arm_I=arm.inertia, arm_R=arm.R_B0,
        arm_p0=arm.p0, q_init=q_init, kp=kp, kd=kd,
        jref0=np.ascontiguousarray(jref0), jref_next=np.ascontiguousarray(jref_next),
        fdd=fdd, fdd_of=fdd_of, att_cmd=att_cmd,
        arm_log=arm_logs[0], jref_log=arm_logs[1], ee_ref_log=arm_logs[2],
        ee_pos_log=arm_logs[3],
        ee_ref=clik[0], clik_par=clik[1], q_min=clik[2], q_max=clik[3], grad0=clik[4],
        fsched=fsched, wind=wind, wind_of=wind_of,
        drag_area=np.ascontiguousarray(scenario.wind.drag_areas(v), dtype=float),
        W_nn=W_nn, c_nn=c_nn, sizes_nn=sizes_nn, widths_nn=widths_nn, nn_par=nn_par,
        est_log=est_log, two_nn=two_nn,
        rec_par=rec[0], rec_windows=rec[1], rec_postures=rec[2], rec_coeffs=rec[3],
        rec_log=rec[4],
        fw_par=fw[0], xd0=fw[1], fw_F=fw[2], fw_A=fw[3], fw_units=fw[4], fw_quad=fw[5],
        pwm_eff=fw[6], fwcmd_log=fw[7],
        ftc_base=ftc[0], ftc_deltas=ftc[1], ftc_gains=ftc[2], ftc_thr=ftc[3], ftc_par=ftc[4],
        ftc_log=ftc[5],
    )  # fmt: skip
    fly_batch(B, arrays)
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
        _detail_logs(bd, detail, arm_logs, fdd, fdd_of, ratio, scenario, wind, wind_of,
                     est_log if bd_nn else None, rec[4], fw[-1] if firmware else None,
                     ftc[5]),
        fw[-2][::ratio] if firmware else eff_log[::ratio],
    )


def _reduced_attitude(scenario: Scenario, bd: int, n_samples: int) -> tuple:
    """The reduced-attitude switch's arrays for the step loop (:mod:`aerialftc.systems.
    reduced_attitude`, :func:`~aerialftc.systems.reduced_attitude.cached_design_table`): T⁰,
    the δ grid, the gains, the thresholds (no elements: off), the parameters, and the log of
    its state (``bd`` rows when on)."""
    from aerialftc.systems.ftc_kernel import FTC_STATE_SIZE, scenario_parameters
    from aerialftc.systems.reduced_attitude import cached_design_table

    if not scenario.reduced_attitude:
        return (np.zeros((2, 4)), np.zeros((2, 1)), np.zeros((2, 1, 5)), np.zeros(0),
                np.zeros(1), np.zeros((0, n_samples, FTC_STATE_SIZE)))  # fmt: skip
    t = cached_design_table(scenario.vehicle, float(scenario.control_period), scenario.fdd,
                            tuple(scenario.ftc_arm_posture))
    return (t.base, t.deltas, t.gains, t.thresholds, scenario_parameters(scenario),
            np.zeros((bd, n_samples, FTC_STATE_SIZE)))  # fmt: skip


def _arm_recovery(scenario: Scenario, bd: int, n_samples: int) -> tuple:
    """The FDD-triggered arm recovery's arrays for the step loop (:mod:`aerialftc.systems.
    arm_recovery`): [threshold, move time], the sampling windows, the recovery postures (no
    rows: off), the min-snap profile, and the log of its state (``bd`` rows when on); with
    ``[ftc] arm_posture`` under the reduced-attitude switch, the stow at the switch instead
    (:class:`~aerialftc.systems.arm_recovery.ArmStow`: [0.5, move time, SLOT_STOW], the
    stowed posture as the one row); with ``[arm_recovery]`` under the switch the recovery,
    then the stow at the switch ([threshold, move time, SLOT_RECOVERY_THEN_STOW], the stowed
    posture as a 17th row)."""
    from aerialftc.systems.arm_recovery import (
        SLOT_RECOVERY_THEN_STOW,
        SLOT_STOW,
        blend_coefficients,
        window_table,
    )
    from aerialftc.systems.feasibility import recovery_posture_table

    spec, v = scenario.arm_recovery, scenario.vehicle
    n = v.arm.n_dof if v.arm is not None else 0
    stowed = np.asarray(v.arm.stowed, dtype=float).reshape(1, n) if v.arm is not None else None
    if scenario.reduced_attitude and scenario.ftc_arm_posture and v.arm is not None:
        # the stow at the switch (ArmStow): the same move, started by the switch's mode
        return (np.array([0.5, spec.move_time, SLOT_STOW]), np.zeros((0, 2)), stowed,
                blend_coefficients(), np.zeros((bd, n_samples, 3 + 2 * n)))  # fmt: skip
    if not spec.active or v.arm is None:
        return (np.zeros(2), np.zeros((0, 2)), np.zeros((0, n)), blend_coefficients(),
                np.zeros((0, 1, 3 + 2 * n)))  # fmt: skip
    postures = np.ascontiguousarray(recovery_posture_table(v))
    par = np.array([spec.threshold, spec.move_time])
    if scenario.reduced_attitude:  # the recovery, then the stow at the switch (the last row)
        postures = np.vstack([postures, stowed])
        par = np.array([spec.threshold, spec.move_time, SLOT_RECOVERY_THEN_STOW])
    return (par, window_table(arm_windows(scenario)), postures, blend_coefficients(),
            np.zeros((bd, n_samples, 3 + 2 * n)))  # fmt: skip


def _firmware(scenario: Scenario, cs0, n_log: int, pwm_eff) -> tuple:
    """The ``fw`` arguments of :func:`aerialftc.engine.step.fly_population` (flags, initial
    controller states, Mellinger gains, units, the 2.86 map, the PWM fault table, the command
    log): taken from the diagram's own :class:`aerialftc.systems.crazyflie.CrazyflieController`
    (its kernel's constant arguments and initial state), the SMC block of each particle's state
    from ``cs0``. For the six-DoF structure the flag is off and the arrays empty."""
    B = cs0.shape[0]
    if scenario.structure != "crazyflie":
        return (np.zeros(3), np.zeros((B, 0)), np.zeros(0), np.zeros(0), np.zeros(5),
                np.zeros(3), np.zeros((0, 4)), np.zeros((0, 0, 4)))  # fmt: skip
    from aerialftc.systems.crazyflie import HELD_SIZE, CrazyflieController

    smc = scenario.controller != "Mellinger"
    ctrl = CrazyflieController(scenario.vehicle, scenario.controller,
                               resolve_gains(scenario) if smc else None,
                               period=scenario.control_period,
                               release=scenario.firmware)  # fmt: skip
    _codes, _vt, _G, F, A, units, yaw_per_nm, quad, _M = ctrl.kernel_arrays()
    xd0 = np.tile(ctrl.initial_state(), (B, 1))
    if smc:
        xd0[:, HELD_SIZE : HELD_SIZE + CTRL_STATE_SIZE] = cs0
    log = np.zeros((B if n_log else 0, n_log, 4))
    return (np.array([1.0, float(smc), yaw_per_nm]), np.ascontiguousarray(xd0), F, A, units,
            quad, np.ascontiguousarray(pwm_eff), log)  # fmt: skip


def _detail_logs(bd, detail, arm_logs, fdd, fdd_of, ratio, scenario, wind, wind_of,
                 est_log=None, rec_log=None, command=None, ftc_log=None) -> dict:
    """The detail signals of :class:`BatchResult` (empty unless flown with ``detail=True``)."""
    if not bd:
        return {}
    out = dict(zip(("state", "rotor_speed", "rotor_command", "saturated"), detail[:4],
                   strict=True))  # fmt: skip
    if detail[4].shape[0]:  # lock, float, hard-over: effective / lagged speed per particle
        out["effectiveness"] = detail[4]
    if wind.shape[1]:  # the world wind at the control instants, as the WindDrag's port
        n = detail[0].shape[1]
        rows = np.minimum((np.arange(n) * ratio + 1e-9).astype(np.int64), wind.shape[1] - 1)
        out["wind"] = wind[:, rows][wind_of]
    if arm_logs[0].shape[0]:
        out["arm_state"], out["joint_reference"] = arm_logs[0:2]
    if arm_logs[2].shape[0]:
        out["ee_reference"], out["ee_position"] = arm_logs[2:4]
    if rec_log is not None and rec_log.shape[0]:
        out["recovery_state"] = rec_log
    if ftc_log is not None and ftc_log.shape[0]:
        out["ftc_state"] = ftc_log
    if est_log is not None:  # the neural FDD's, logged in the loop
        out["effectiveness_estimate"] = est_log
    elif scenario.fdd != "none":
        out["effectiveness_estimate"] = fdd[:, ::ratio][fdd_of]  # (the samples, then a copy)
    if command is not None:  # the crazyflie structure: its ports that are functions of the log
        from aerialftc.systems.crazyflie import firmware_derived_signals

        out["command"] = command
        t = np.arange(command.shape[1]) * scenario.control_period
        for name, f in firmware_derived_signals(scenario.vehicle, scenario.faults,
                                                scenario.firmware).items():  # fmt: skip
            if name != "effectiveness":
                out[name] = f(t, out)
    return out


def preload(scenario: Scenario) -> threading.Thread:
    """Start loading the compiled kernels that flying ``scenario`` calls, in a thread; join it
    before :func:`fly` (``fly --engine fast``).

    A fresh process pays once for numba to load the step loop and the schedule's kernels from
    its cache (about 0.2 s here; a fresh checkout compiles them). The thread flies the first
    0.1 s of ``scenario`` (or less, as its duration allows), which loads exactly the kernels
    and argument types of the flight to come, while the caller does its other start-up work
    (the command imports its plotting modules meanwhile); llvmlite releases the GIL while it
    loads, so the two overlap. Any error is left to the real flight to report.
    """

    def load():
        try:
            simulate_population(scenario.replace(duration=min(0.1, scenario.duration)),
                                None if scenario.controller == "Mellinger"
                                else resolve_gains(scenario), detail=True)  # fmt: skip
        except Exception:  # noqa: BLE001, S110 - the flight itself raises it, in one line
            pass

    thread = threading.Thread(target=load, name="aerialftc-preload", daemon=True)
    thread.start()
    return thread


def fly(scenario: Scenario | str):
    """Fly one scenario with its own gains through the fast engine (``fly --engine fast``).

    Returns the :class:`aerialftc.diagrams.flight.FlightLog` the Drake path would write, with
    the signals this engine has: ``state``, ``reference``, ``control``, ``control_actual``,
    ``rotor_speed``, ``rotor_command``, ``saturated``, ``effectiveness``, ``sliding_surface``,
    ``attitude_reference`` (and, as the scenario has them, the arm's, the FDD's estimate and
    the wind; in the crazyflie structure also ``command`` and ``pwm``). Raises ValueError (one
    line) for a scenario it cannot fly.

    Pose, rates, body rates, controls and rotor signals equal the diagram's to rounding. The
    accelerations in ``state`` (columns 12-17) are the model's derivative at t_n; the discrete
    MultibodyPlant reports the last step's (v_n − v_{n−1})/h instead (zero at t = 0), so these
    columns differ by one plant step (measured: up to 0.07 rad/s² on ``quad-tuning``).
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    check_supported(scenario)
    gains = None if scenario.controller == "Mellinger" else resolve_gains(scenario)
    return simulate_population(scenario, gains, detail=True).flight_log(0)
