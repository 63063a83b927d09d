"""The fast engine's compiled step loop: one particle (:func:`fly_one`), all of them
(:func:`fly_population`, ``prange`` over the cores).

Timing, stepping and the monitor are described in :mod:`aerialftc.engine`; every equation is a
kernel of the functional core, called here, not written again.
"""

from __future__ import annotations

import inspect
from collections import namedtuple

import numpy as np
from numba import prange

from aerialftc.fdd.inference import (
    EFFECTIVENESS_FLOOR,
    dense_forward_into,
    two_net_forward_into,
)
from aerialftc.fdd.total_loss import DETECTOR_STATE, any_latched, total_loss_update_into
from aerialftc.frames import (
    euler_rates_into,
    quaternion_rotation_into,
    thesis_euler_of_rotation_into,
    thesis_state_of_plant_into,
)
from aerialftc.jit import cross_into, loop_njit, njit, parallel_njit
from aerialftc.systems.arm_recovery import (
    SLOT_RECOVERY_THEN_STOW,
    SLOT_STOW,
    recovery_output_into,
    recovery_update_into,
    stow_update_into,
)
from aerialftc.systems.clik import clik_step_into, planar_kinematics_into
from aerialftc.systems.crazyflie import (
    CONTROLLER_WORK,
    command_to_control_into,
    crazyflie_controller_step,
    power_distribution_into,
)
from aerialftc.systems.disturbances import noise_index
from aerialftc.systems.faults import apply_faults_into
from aerialftc.systems.ftc_kernel import (
    FTC_STATE_SIZE,
    FTC_WORK_SHAPE,
    T_TOUCHDOWN,
    ftc_step,
)
from aerialftc.systems.monitor import (
    LANDED,
    STATUS_MESSAGES,
    STATUS_NAMES,
    plant_state_status,
)
from aerialftc.systems.reference_model import (
    NEWTON_EULER_WORK,
    REFERENCE_STATE_WORK,
    exact_arm_accelerations_into,
    newton_euler_into,
    reference_state_into,
)
from aerialftc.systems.rne import ArmArrays
from aerialftc.systems.rotors import (
    effectiveness_ratio_into,
    inverse_mix_into,
    mix_into,
    rotor_lag_step,
    rotor_wrench_into,
)
from aerialftc.systems.smc import SMC_WORK, smc_step
from aerialftc.systems.wind import wind_drag_into, wind_index
from aerialftc.vehicles import pwm_to_speed


@loop_njit
def _accelerations(x, R, we, dist, mats, params, arm, arm_q, arm_qd, jref, kp, kd, tau, acc,
                   xdot, work, fb):  # fmt: skip
    """The airframe's derivative at the plant state (kernel): the 12-state ``xdot`` of the
    reference model's layout (as StateOutput reads it) and, with an arm, ``acc`` (6 + n: a_B,
    ω̇, q̈) from the exact coupled base + arm equations with the servo torque of ``jref``.

    Without an arm: 2.81-2.85 (:func:`newton_euler_into`). With one: the rotor wrench
    (:func:`rotor_wrench_into`), the quadrotor's gravity and the disturbance on the body, the
    joint servo τ = kp (q_ref − q) + kd (q̇_ref − q̇) (:class:`aerialftc.systems.plant.JointServo`)
    and :func:`exact_arm_accelerations_into` (the MultibodyPlant's mechanics).
    """
    I_S, I_S_inv, M, Minv, I_Q = mats
    m, I_r, m_Q, g = params[2], params[3], params[12], params[13]
    n = arm_q.shape[0]
    if n == 0:
        newton_euler_into(x, R, we, m, I_S, I_S_inv, dist, M, I_r, xdot, work)
        return
    A, hv, rne_w, w, V, f_B, t_B, g_B, er = fb  # scratch of fly_one
    for i in range(3):
        w[i], V[i] = x[9 + i], x[6 + i]
    rotor_wrench_into(M, I_r, we, w, f_B, t_B)
    for i in range(3):
        g_B[i] = -g * R[2, i]  # ^E R_B^T (0, 0, −g)
        f_B[i] += m_Q * g_B[i] + dist[i]
        t_B[i] += dist[3 + i]
    for j in range(n):
        tau[j] = kp[j] * (jref[j] - arm_q[j]) + kd[j] * (jref[n + j] - arm_qd[j])
    exact_arm_accelerations_into(arm, m_Q, I_Q, arm_q, arm_qd, w, f_B, t_B, g_B, tau, acc, A, hv,
                                 rne_w)  # fmt: skip
    for i in range(3):
        xdot[i] = R[i, 0] * V[0] + R[i, 1] * V[1] + R[i, 2] * V[2]  # 2.12
    euler_rates_into(x[3], x[4], w[0], w[1], w[2], er)  # 2.17
    wxV = g_B  # free now
    cross_into(w, V, wxV)
    for i in range(3):
        xdot[3 + i] = er[i]
        xdot[6 + i] = acc[i] - wxV[i]  # V̇ = a_B − ω × V
        xdot[9 + i] = acc[3 + i]


@loop_njit
def _log_row(log, b, k, values):
    """``log[b, k]`` ← the first ``log.shape[2]`` of ``values`` (kernel; an array assignment
    would need numba's runtime)."""
    for i in range(log.shape[2]):
        log[b, k, i] = values[i]


@loop_njit
def _row_into(table, row, out):
    """``out`` ← ``table[row]`` (kernel), without an array view."""
    for i in range(out.shape[0]):
        out[i] = table[row, i]
    return out


@loop_njit
def _effective_speeds(omega, eff, row, fsched, t, omega_max, T_down, latch, window, we, update):
    """The effective speeds the airframe sees at ``t`` (kernel): ω·f_e(t) from row ``row`` of
    the time table ``eff`` for loss-of-effectiveness and total faults (``fsched`` with no rows),
    else the
    fault kernel :func:`aerialftc.systems.faults.apply_faults_into` on the schedule with the
    lock / float latches (stored with ``update``, as the FaultInjector's discrete update)."""
    if fsched.shape[0] == 0:
        for i in range(4):
            we[i] = omega[i] * eff[row, i]
    else:
        apply_faults_into(fsched, t, omega, omega_max, T_down, latch, window, we, update)


@loop_njit
def _disturbance_into(dist, drow, wind, row, v_W, R, drag_area, density, out, drag):
    """The body-frame disturbance the airframe sees: the windows' wrench (row ``drow`` of the
    table ``dist``) plus, with a
    wind table (rows), the drag of :func:`aerialftc.systems.wind.wind_drag_into` at the body's
    world velocity ``v_W`` and attitude ``R`` in the wind of table row ``row`` (as the
    diagram's WindDrag summed with the DisturbanceSource)."""
    for i in range(6):
        out[i] = dist[drow, i]
    if wind.shape[0] > 0:
        wind_drag_into(v_W, R, wind[row], drag_area, density, drag)
        for i in range(3):
            out[i] = dist[drow, i] + drag[i]


@loop_njit
def _neural_fdd_update(nn, px, vd, noise_row, arm_q, arm_qd, U, Minv, M, lo, hi, ema, u_prev,
                       work, fw_cmd, fw_quad, pwm_max):  # fmt: skip
    """One update of the neural FDD (kernel; :class:`aerialftc.fdd.system.NeuralFdd`): the
    measured thesis state of the plant state ``px`` (quaternion, position, ω_W, v_W) and its
    last step's acceleration ``vd`` (:func:`aerialftc.frames.thesis_state_of_plant_into`, as
    ThesisState, plus the sensor noise row), the features of :func:`aerialftc.fdd.data.
    fdd_features` (φ, θ, ψ, rates, angular accelerations, Z̈, the previous commanded U, the
    arm), the net (:func:`aerialftc.fdd.inference.dense_forward_into`; a two_net model,
    ``nn``'s layout not empty: :func:`~aerialftc.fdd.inference.two_net_forward_into` on the
    two nets' parts of the arrays), the commanded U M·clip(ω/f̂)² of the held ``U`` with
    f̂ = clip(EMA) (:func:`aerialftc.fdd.data.commanded_control`; in the crazyflie structure,
    ``fw_cmd`` with rows, the U of the held commands through 7.1 ÷ f̂, 2.86 and 2.47,
    :func:`aerialftc.systems.crazyflie.command_to_control_into`) and the EMA of Ch 3.2.3;
    ``ema`` and ``u_prev`` updated in place. With a total-loss detector (``nn``'s parameters
    beyond [α, hover U]: its layers, weights, biases, threshold and confirm count; its arrays at
    the end of the net's) :func:`aerialftc.fdd.total_loss.total_loss_update_into` runs on the
    same features (state in ``work``); once it latches, the lost rotor's EMA is 0 and the state
    is held, as :class:`~aerialftc.fdd.system.NeuralFdd`."""
    W, c, sizes, widths, par, two = nn
    st, R, feat, seen, raw, fh, om, sat, cw, det, det_z = work
    alpha = par[0]
    has_det = par.shape[0] > 5
    if has_det:
        if any_latched(det):
            return
        L_d, nW_d, nc_d = int(par[5]), int(par[6]), int(par[7])
        W_d, c_d = W[W.shape[0] - nW_d:], c[c.shape[0] - nc_d:]
        sizes_d, widths_d = sizes[sizes.shape[0] - L_d:], widths[widths.shape[0] - L_d:]
        W, c = W[:W.shape[0] - nW_d], c[:c.shape[0] - nc_d]
        sizes, widths = sizes[:sizes.shape[0] - L_d], widths[:widths.shape[0] - L_d]
    thesis_state_of_plant_into(px, vd, 7, st, R)
    for i in range(21):
        st[i] += noise_row[i]
    for i in range(3):
        feat[i], feat[3 + i], feat[6 + i] = st[3 + i], st[9 + i], st[15 + i]
    feat[9] = st[14]
    for i in range(4):
        feat[10 + i] = u_prev[i]
    n_arm = arm_q.shape[0]
    for j in range(n_arm):
        feat[14 + j], feat[14 + n_arm + j] = arm_q[j], arm_qd[j]
    if two.shape[0] > 0:  # Fig 3.3: the sysid net's layers, weights, biases come first
        L, nW, nc = two[0], two[1], two[2]
        two_net_forward_into((W[:nW], c[:nc], sizes[:L], widths[:L]),
                             (W[nW:], c[nc:], sizes[L:], widths[L:]), two[3:], feat, seen,
                             raw)  # fmt: skip
    else:
        dense_forward_into(W, c, sizes, widths, feat, seen, raw)
    for i in range(4):
        fh[i] = min(max(ema[i], EFFECTIVENESS_FLOOR), 1.0)
    if fw_cmd.shape[0] > 0:
        # (the clip rule, as the diagram's NeuralFdd: the commanded U its models were trained on)
        command_to_control_into(fw_cmd, fh, fw_quad[0], fw_quad[1], fw_quad[2], M, pwm_max, 0.0,
                                u_prev, cw)  # fmt: skip
    else:
        inverse_mix_into(Minv, U, fh, lo, hi, om, sat)
        mix_into(M, om, u_prev)
    for i in range(4):
        ema[i] = alpha * raw[i] + (1.0 - alpha) * ema[i]
    if has_det:
        lost = total_loss_update_into(W_d, c_d, sizes_d, widths_d, par[8:10], feat, seen, det_z,
                                      det)  # fmt: skip
        if lost >= 0:
            ema[lost] = 0.0


@loop_njit
def _recovery_slot(par):
    """The form of the recovery slot with parameters ``par`` (kernel): 0 the recovery alone,
    :data:`~aerialftc.systems.arm_recovery.SLOT_STOW` or ``SLOT_RECOVERY_THEN_STOW``."""
    if par.shape[0] > 2:
        if par[2] > 0.5 * (SLOT_STOW + SLOT_RECOVERY_THEN_STOW):
            return SLOT_RECOVERY_THEN_STOW
        if par[2] > 0.5 * SLOT_STOW:
            return SLOT_STOW
    return 0.0


@loop_njit
def _recovery_tick(rec, rstate, t, estimate, mode, mission, rnew, rbuf):
    """The FDD-triggered arm recovery's update at the control instant ``t`` (kernel of
    :class:`aerialftc.systems.arm_recovery.ArmRecovery`): ``rstate`` from the estimate and the
    mission's joint reference at ``t``; nothing when the scenario has no ``[arm_recovery]``.
    In its stow form (``rec``'s parameters [0.5, move time, SLOT_STOW]: :class:`~aerialftc.
    systems.arm_recovery.ArmStow`) the switch's held ``mode`` starts the move to the stowed
    posture; in its recovery-then-stow form ([threshold, move time, SLOT_RECOVERY_THEN_STOW]:
    ArmRecovery then ArmStow, as
    the diagram chains them) ``rstate`` holds both moves' states, the recovery's first, and the
    stow starts from the recovery's reference at ``t`` (from its state before this update)."""
    par, windows, postures, coeffs = rec[0], rec[1], rec[2], rec[3]
    if postures.shape[0] == 0:
        return
    stowed = postures[postures.shape[0] - 1]  # the stow forms' last row
    form = _recovery_slot(par)
    if form == SLOT_RECOVERY_THEN_STOW:
        m = rstate.shape[0] // 2
        recovery_output_into(rstate[:m], t, mission, coeffs, par[1], rbuf)
        stow_update_into(rstate[m:], t, mode, rbuf, stowed, rnew[m:])
        recovery_update_into(rstate[:m], t, estimate, par[0], mission, windows, postures,
                             coeffs, par[1], rnew[:m], rbuf)  # fmt: skip
    elif form == SLOT_STOW:
        stow_update_into(rstate, t, mode, mission, stowed, rnew)
    else:
        recovery_update_into(rstate, t, estimate, par[0], mission, windows, postures, coeffs,
                             par[1], rnew, rbuf)  # fmt: skip
    for j in range(rstate.shape[0]):
        rstate[j] = rnew[j]


@loop_njit
def _recovery_reference(rec, rstate, t, mission, out):
    """The joint reference the servo gets at ``t`` (kernel; :class:`aerialftc.systems.
    arm_recovery.ArmRecovery`'s output): ``mission`` until a recovery move starts; in the
    recovery-then-stow form the recovery's until the stow starts, then the stow's move."""
    if rstate.shape[0] == 0:
        return mission
    if _recovery_slot(rec[0]) == SLOT_RECOVERY_THEN_STOW:
        m = rstate.shape[0] // 2
        if rstate[m] != 0.0:  # the stow has started: its move alone
            recovery_output_into(rstate[m:], t, mission, rec[3], rec[0][1], out)
            return out
        rstate = rstate[:m]
    if rstate[0] == 0.0:
        return mission
    recovery_output_into(rstate, t, mission, rec[3], rec[0][1], out)
    return out


@loop_njit
def _recovery_log_start(rec, rstate):
    """Where the recovery state the log keeps starts in ``rstate`` (the diagram's
    ``recovery_state``: the last block's, the stow's in the recovery-then-stow form)."""
    if _recovery_slot(rec[0]) == SLOT_RECOVERY_THEN_STOW:
        return rstate.shape[0] // 2
    return 0


@loop_njit
def _fly(b, codes, vt, G, sched, noise, mats, params, ratio, n_steps, logs, detail, status,
         sim_time, arm, arm_tabs, fdd, att_cmd, arm_logs, clik, faults_wind, nn, rec, fw,
         bufs, ftc):  # fmt: skip
    """The step loop of :func:`fly_one` on the buffers ``bufs`` it allocated, the state ones at
    their initial values (kernel, no reference counting: :data:`aerialftc.jit.loop_njit`)."""
    ftc_base, ftc_deltas, ftc_gains, ftc_thr, ftc_par, ftc_log = ftc
    use_ftc = ftc_thr.shape[0] > 0  # the reduced-attitude switch (systems.reduced_attitude)
    fs, fs_new, est_pre, u_pre, R_ftc = bufs[6]
    yaw_drag = params[16]  # the body's yaw damping γ (0: the thesis's plant)
    eff_log, eff_next, dist0, dist_next, ref = sched
    h, dt_c, m, I_r, lo, hi, T_up, T_down = params[0:8]
    max_tilt, filter_omega, crash_depth, cos_max_tilt = params[8:12]
    M, Minv = mats[2], mats[3]
    pose, att_log, s_log, u_log, ua_log = logs
    state_log, rotor_log, cmd_log, sat_log, effp_log = detail
    fsched, wind, drag_area = faults_wind
    density, w_period = params[14], params[15]
    n_wind = wind.shape[0]
    W_nn, c_nn, sizes_nn, widths_nn, nn_par, est_log, two_nn = nn
    use_nn = sizes_nn.shape[0] > 0
    fw_par, _, fw_F, fw_A, fw_units, fw_quad, pwm_eff, fwcmd_log = fw  # (xd0: in xd)
    use_fw, fw_smc, yaw_per_nm = fw_par[0] > 0.5, fw_par[1] > 0.5, fw_par[2]
    q_init, kp, kd, jref0, jref_next = arm_tabs
    arm_log, jref_log, ee_ref_log, ee_pos_log = arm_logs
    ee_ref, clik_par, q_min, q_max, _ = clik  # (the initial |∂H/∂q|: in cgrad)
    use_clik = ee_ref.shape[0] > 0
    K_clik, lam_clik, weighting = clik_par[0], clik_par[1], clik_par[2] > 0.5
    n_arm = q_init.shape[0]
    has_cmd = att_cmd.shape[0] > 0
    nn_args = (W_nn, c_nn, sizes_nn, widths_nn, nn_par, two_nn)
    rec_log = rec[4]
    (latch, window, dist, drag, ema, u_prev, f_nn, px, vd, v_prev, w_prev, xd, xd_new, w_fw, pwm,
     pwm_sat, x, xdot, p_W, v_W, w_W, quat, dq, omega, omega_cmd, sat, we, U, s_held, att_held,
     cs, cs_new, state, a_B, no_cmd, w_ne, w_ref, w_smc, arm_q, arm_qd, tau, acc, jbuf, eul,
     jcur, cgrad, rstate, rnew, rbuf, rout, cq, cqd, cgrad_new, p_ee, w_clik) = bufs[0]  # fmt: skip
    R, J_ee, nn_work, fb, pstate = bufs[1], bufs[2], bufs[3], bufs[4], bufs[5]
    quaternion_rotation_into(quat, R)
    for j in range(n_arm):
        jcur[j], jcur[n_arm + j] = q_init[j], 0.0
    _effective_speeds(omega, eff_log, 0, fsched, 0.0, hi, T_down, latch, window, we, True)
    _disturbance_into(dist0.reshape((1, 6)), 0, wind, 0, v_W, R, drag_area, density, dist, drag)
    if yaw_drag != 0.0:  # −γ r on the yaw torque, as the diagram's RotorForces
        dist[5] = dist[5] - yaw_drag * x[11]
    _accelerations(x, R, we, dist, mats, params, arm, arm_q, arm_qd,
                   jcur if use_clik else jref0, kp, kd, tau, acc, xdot, w_ne, fb)  # fmt: skip
    k = 0
    stopped = landed = False
    for n in range(n_steps + 1):
        tick = n % ratio == 0
        if tick:  # the loggers publish the values held at t_n, before its updates
            k = n // ratio
            _log_row(pose, b, k, x)  # X, Y, Z, φ, θ, ψ: the first six
            _log_row(att_log, b, k, att_held)
            _log_row(s_log, b, k, s_held)
            _log_row(u_log, b, k, U)
            _effective_speeds(omega, eff_log, n, fsched, n * h, hi, T_down, latch, window, we,
                              False)  # fmt: skip
            mix_into(M, we, ua_log[b, k])  # 2.47-2.48
            if effp_log.shape[0] > 0:
                effectiveness_ratio_into(omega, we, effp_log[b, k])
            if state_log.shape[0] > 0:
                reference_state_into(x, R, xdot, state_log[b, k], w_ref)
                _log_row(rotor_log, b, k, omega)
                inverse_mix_into(Minv, U, fs[28:32] if use_ftc and fs[0] > 0.5 else
                                 (f_nn if use_nn else fdd[n]), lo, hi, cmd_log[b, k],
                                 sat_log[b, k])  # fmt: skip
            if est_log.shape[0] > 0:
                _log_row(est_log, b, k, f_nn)
            if fwcmd_log.shape[0] > 0:
                for i in range(4):
                    fwcmd_log[b, k, i] = xd[4 + i]
            if arm_log.shape[0] > 0:
                for j in range(n_arm):
                    arm_log[b, k, j], arm_log[b, k, n_arm + j] = arm_q[j], arm_qd[j]
                if use_clik:
                    _log_row(jref_log, b, k, _recovery_reference(rec, rstate, n * h, jcur, rout))
                    _log_row(ee_ref_log, b, k, ee_ref[k])
                    planar_kinematics_into(arm.lengths, arm_q, ee_pos_log[b, k], J_ee)
                else:
                    mission = jref0 if n == 0 else _row_into(jref_next, n - 1, jbuf)
                    _log_row(jref_log, b, k, _recovery_reference(rec, rstate, n * h, mission,
                                                                 rout))  # fmt: skip
            if rec_log.shape[0] > 0:
                _log_row(rec_log, b, k, rstate[_recovery_log_start(rec, rstate):])
            if ftc_log.shape[0] > 0:
                _log_row(ftc_log, b, k, fs)
        if n == n_steps or stopped:
            break
        for i in range(3):  # the neural FDD reads the step's acceleration (v_{n+1} − v_n)/h
            v_prev[i], w_prev[i] = v_W[i], w_W[i]
        # airframe first: semi-implicit Euler in the plant's coordinates (world velocities,
        # quaternion, joint angles) with the wrench of f_e(t_n)·ω_n and the disturbance at t_n
        if n_arm == 0:
            w0, w1, w2, V0, V1, V2 = x[9], x[10], x[11], x[6], x[7], x[8]
            a_B[0] = xdot[6] + (w1 * V2 - w2 * V1)  # a_B = V̇ + ω × V (as cross_into)
            a_B[1] = xdot[7] + (w2 * V0 - w0 * V2)
            a_B[2] = xdot[8] + (w0 * V1 - w1 * V0)
        else:
            for i in range(3):
                a_B[i] = acc[i]
            for j in range(n_arm):
                arm_qd[j] += h * acc[6 + j]
                arm_q[j] += h * arm_qd[j]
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
        thesis_euler_of_rotation_into(R, eul)
        x[3], x[4], x[5] = eul[0], eul[1], eul[2]
        # rotors: the mixer of the U held at t_n (before this instant's controller update)
        if not use_nn:
            for i in range(4):
                f_nn[i] = fdd[n, i]  # the estimate at t_n (a copy: no array view per step)
        if tick and rstate.shape[0]:  # the arm recovery, before CLIK's and the FDD's updates
            _recovery_tick(rec, rstate, n * h, f_nn, fs[0] if use_ftc else 0.0,
                           jcur if use_clik else
                           (jref0 if n == 0 else _row_into(jref_next, n - 1, jbuf)), rnew,
                           rbuf)  # fmt: skip
        if use_fw:  # 7.1 (PWM / f̂), the PWM fault f(t_n)·PWM, the inverse of 2.86
            power_distribution_into(xd[4:8], f_nn, fw_units[3], fw_units[4], pwm, pwm_sat)
            for i in range(4):
                omega_cmd[i] = max(pwm_to_speed(pwm_eff[n, i] * pwm[i], fw_quad[0], fw_quad[1],
                                                fw_quad[2]), lo)  # fmt: skip
        else:
            # past the switch the mixer divides by the estimate of the switch instant
            inverse_mix_into(Minv, U, fs[28:32] if use_ftc and fs[0] > 0.5 else f_nn, lo, hi,
                             omega_cmd, sat)  # fmt: skip
        for i in range(4):
            omega[i] = rotor_lag_step(omega[i], omega_cmd[i], h, T_up, T_down)  # 2.88
        _effective_speeds(omega, eff_next, n, fsched, n * h + h, hi, T_down, latch, window, we,
                          True)  # fmt: skip
        _disturbance_into(dist_next, n, wind, wind_index(n * h + h, w_period, n_wind) if n_wind
                          else 0, v_W, R, drag_area, density, dist, drag)  # fmt: skip
        if yaw_drag != 0.0:
            dist[5] = dist[5] - yaw_drag * x[11]
        if tick and use_clik:  # CLIK sees the arm already stepped (3.93-3.102)
            planar_kinematics_into(arm.lengths, arm_q, p_ee, J_ee)
            clik_step_into(jcur[:n_arm], ee_ref[k, 0:2], ee_ref[k, 3:5], p_ee[0:2], J_ee[0:2],
                           K_clik, lam_clik, weighting, dt_c, q_min, q_max, cgrad, True, cq,
                           cqd, cgrad_new, w_clik)  # fmt: skip
            for j in range(n_arm):
                jcur[j], jcur[n_arm + j], cgrad[j] = cq[j], cqd[j], cgrad_new[j]
        _accelerations(x, R, we, dist, mats, params, arm, arm_q, arm_qd,
                       _recovery_reference(rec, rstate, n * h + h, jcur if use_clik
                                           else _row_into(jref_next, n, jbuf), rout),
                       kp, kd, tau, acc, xdot, w_ne, fb)  # fmt: skip
        if tick:  # the controller sees the airframe already stepped
            row = noise_index(n * h, dt_c, noise.shape[0])
            if use_ftc:  # the switch reads the estimate and the U held before the updates
                for i in range(4):
                    est_pre[i], u_pre[i] = f_nn[i], U[i]
            if use_nn:  # the FDD too, with the controller's held U (simultaneous updates)
                for i in range(4):
                    px[i] = quat[i]
                for i in range(3):
                    px[4 + i], px[7 + i], px[10 + i] = p_W[i], w_W[i], v_W[i]
                    vd[i], vd[3 + i] = (w_W[i] - w_prev[i]) / h, (v_W[i] - v_prev[i]) / h
                _neural_fdd_update(nn_args, px, vd, noise[row], arm_q, arm_qd, U, Minv, M, lo,
                                   hi, ema, u_prev, nn_work, xd[4:8] if use_fw else xd[0:0],
                                   fw_quad, fw_units[3])  # fmt: skip
                for i in range(4):
                    f_nn[i] = min(max(ema[i], EFFECTIVENESS_FLOOR), 1.0)
            reference_state_into(x, R, xdot, state, w_ref)
            for i in range(21):
                state[i] += noise[row, i]
            if use_fw:  # the firmware-structure controller of Fig 7.2
                crazyflie_controller_step(fw_smc, codes, vt, G, fw_F, fw_A, fw_units, yaw_per_nm,
                                          fw_quad, M, xd, state, ref[k], dt_c, xd_new,
                                          w_fw)  # fmt: skip
                for i in range(xd.shape[0]):
                    xd[i] = xd_new[i]
                for i in range(4):
                    U[i] = xd[i]
                for i in range(6):
                    s_held[i] = xd[8 + i]
                att_held[0], att_held[1] = xd[14], xd[15]
            else:
                cmd = att_cmd[k] if has_cmd else no_cmd
                smc_step(codes, vt, G, state, ref[k], cs, dt_c, max_tilt, filter_omega, has_cmd,
                         cmd, U, s_held, att_held, cs_new, w_smc)  # fmt: skip
                for i in range(cs.shape[0]):
                    cs[i] = cs_new[i]
                if use_ftc:  # past the yaw-held limit: the reduced-attitude U instead
                    ftc_step(ftc_base, ftc_deltas, ftc_gains, ftc_thr, ftc_par, state, ref[k],
                             est_pre, u_pre, fs, n * h, dt_c, fs_new, R_ftc)  # fmt: skip
                    for i in range(fs.shape[0]):
                        fs[i] = fs_new[i]
                    if fs[0] > 0.5:
                        for i in range(4):
                            U[i] = fs[18 + i]
                    if fs[T_TOUCHDOWN] >= 0.0:  # the emergency landing's touchdown
                        landed = True
        # the diagram's monitor, after the step, on the MultibodyPlant's state layout
        for i in range(4):
            pstate[i] = quat[i]
        for i in range(3):
            pstate[4 + i], pstate[7 + n_arm + i], pstate[10 + n_arm + i] = p_W[i], w_W[i], v_W[i]
        for j in range(n_arm):
            pstate[7 + j], pstate[13 + n_arm + j] = arm_q[j], arm_qd[j]
        code = LANDED if landed else plant_state_status(pstate, crash_depth, cos_max_tilt)
        if code:
            status[b] = code
            sim_time[b] = n * h + h
            if (n + 1) % ratio != 0:
                return
            stopped = True  # t_{n+1} is a control instant: its sample is logged, as the
            # diagram's loggers publish at the instant its monitor stops the flight


@njit
def fly_one(b, codes, vt, G, cs0, init, sched, noise, mats, params, ratio, n_steps, logs,
            detail, status, sim_time, arm, arm_tabs, fdd, att_cmd, arm_logs, clik,
            faults_wind, nn, rec, fw, ftc):  # fmt: skip
    """Fly particle ``b`` for ``n_steps`` plant steps (kernel; see
    :func:`aerialftc.engine.population.simulate_population`).

    ``detail`` holds the logs of the full ``state``, rotor speeds, commands and saturation flags,
    written only where their first axis is not empty. ``noise`` is this particle's sensor-noise
    table (:func:`aerialftc.systems.disturbances.noise_table`), added to the state the
    controller sees, as the diagram's SensorNoise block does. ``arm`` (ArmArrays, n links; n = 0
    without an arm) and ``arm_tabs`` (initial joint angles, servo gains, the joint reference at
    t = 0 and at each t_n + h) fly the arm; ``fdd`` (n_steps + 1, 4) is the effectiveness
    estimate the mixer divides by (ones for passive FTC); ``att_cmd`` (n_samples, 6) the
    attitude command of an altitude-and-attitude mission (no rows: none); ``arm_logs`` the
    arm's logs (q, q̇, the joint reference, the EE reference and position, where their first
    axis is not empty); ``clik`` the CLIK of a task-space arm mission (the EE reference at the
    control instants — no rows: the joint schedule of ``arm_tabs`` instead —, K, λ, the
    weighting flag, the joint limits and the initial |∂H/∂q|), updated at the control instants
    from the stepped arm as :class:`aerialftc.systems.clik.ClikController`. ``faults_wind``:
    the fault schedule (:func:`aerialftc.systems.faults.fault_schedule`; rows only when a
    fault kind holds state — lock, float, hard-over —, else the f_e tables of ``sched``
    serve), this particle's wind table (world wind per plant step; no rows: no wind) and the
    drag areas (C_d A)_x, y, z; the air density and the table period are ``params[14:16]``.
    ``detail``'s fifth log, where not empty, is the effectiveness (effective / lagged speed)
    of such faults at the control instants. ``nn``: the neural FDD (the net's dense weights,
    biases, sizes and widths, its EMA weight per control period and the hover U it starts
    from; no layers: none, ``fdd`` is the estimate) and its estimate's log; it updates at the
    control instants from the stepped plant (:func:`_neural_fdd_update`) and the mixer divides
    by clip(EMA) held between them, as the diagram's NeuralFdd block. ``rec``: the
    FDD-triggered arm recovery (threshold and move time, the sampling windows, the recovery
    postures — no rows: none —, the min-snap profile, and its state's log), updated at the
    control instants from the estimate the mixer uses at t_n and the mission's joint
    reference (:func:`_recovery_tick`), between the mission's reference and the servo
    (:func:`_recovery_reference`).
    ``fw``: the Crazyflie
    firmware structure of Ch 7 (:mod:`aerialftc.systems.crazyflie`; ``fw[0][0]`` 0: the six-DoF
    SMC instead): flags (on, SMC rather than the firmware Mellinger, ψ commands per N·m), the
    controller's initial state vector, the Mellinger position and attitude gains, the firmware
    units, the 2.86 coefficients, the PWM fault factor f(t_n) (n_steps + 1, 4) and the log of
    the commands. The controller is :func:`aerialftc.systems.crazyflie.
    crazyflie_controller_step` at the control instants; the rotors are commanded through the
    power distribution (7.1, PWM / f̂), the PWM fault (f(t_n)·PWM) and the inverse of 2.86
    (at least ω_min), as the diagram's PowerDistribution, PwmFault and PwmToSpeed blocks; the
    speed-fault tables of ``sched`` are then ones. ``ftc``: the reduced-attitude switch
    (:mod:`aerialftc.systems.reduced_attitude`: T⁰, the δ grid, the gains, the thresholds —
    no elements: off —, the parameters, and its state's log), :func:`~aerialftc.systems.
    ftc_kernel.ftc_step` after the SMC at the control instants on the estimate and the U
    held before them; past the switch its U is the one held. ``params[16]`` is the plant's
    yaw damping γ (−γ r on the yaw torque with the disturbance, as the diagram's RotorForces).

    The buffers are allocated here and the steps run in :func:`_fly`, compiled without
    reference counting.
    """
    n_arm = arm_tabs[0].shape[0]
    widths_nn, n_fs, n_rec = nn[3], faults_wind[0].shape[0], rec[2].shape[0]
    n_nn = int(widths_nn.max()) + 22 + 2 * n_arm if nn[2].shape[0] > 0 else 1
    e, z = np.empty, np.zeros  # scratch, and the state buffers at their initial values
    x0, quat0, omega0, U0 = init
    n_xd, n2 = fw[1].shape[0], 2 * n_arm
    n_r = (3 + n2) * (2 if _recovery_slot(rec[0]) == SLOT_RECOVERY_THEN_STOW else 1) if n_rec else 0
    flat = (z(n_fs), np.full(n_fs, -1.0), e(6), e(3), np.ones(4), nn[4][1:5].copy(), np.ones(4),
            e(13), e(6), e(3), e(3), fw[1].copy(), e(n_xd), e(CONTROLLER_WORK), e(4), e(4),
            x0.copy(), e(12), x0[0:3].copy(), z(3), z(3), quat0.copy(), e(4), omega0.copy(), e(4),
            e(4), e(4), U0.copy(), z(6), z(2), cs0.copy(), e(cs0.size), e(21), e(3), z(6),
            e(max(NEWTON_EULER_WORK, 12)), e(REFERENCE_STATE_WORK), e(SMC_WORK),  # w_ne …
            arm_tabs[0].copy(), z(n_arm), e(n_arm), z(6 + n_arm), e(n2), e(3), e(n2),
            clik[4].copy(), z(n_r), e(n_r), e(n2), e(n2), e(n_arm), e(n_arm), e(n_arm), e(3),
            e(8 + n2))  # fmt: skip
    nn_work = (e(21), e((3, 3)), e(14 + n2), e(n_nn), e(4), e(4), e(4), e(4), e(12),
               z(DETECTOR_STATE), e(4))  # (the total-loss detector's state, from 0)
    fb = (e((6 + n_arm, 6 + n_arm)), e(6 + n_arm), e((4 * n_arm + 12, 3)), e(3), e(3), e(3), e(3),
          e(3), e(3))  # fmt: skip
    fs0 = z(FTC_STATE_SIZE)
    fs0[1] = fs0[2] = fs0[T_TOUCHDOWN] = -1.0  # initial_ftc_state: mode 0, nothing yet
    _fly(b, codes, vt, G, sched, noise, mats, params, ratio, n_steps, logs, detail, status,
         sim_time, arm, arm_tabs, fdd, att_cmd, arm_logs, clik, faults_wind, nn, rec, fw,
         (flat, e((3, 3)), e((3, n_arm)), nn_work, fb, e(13 + n2),
          (fs0, e(FTC_STATE_SIZE), e(4), e(4), e(FTC_WORK_SHAPE))), ftc)  # fmt: skip


@parallel_njit
def fly_population(n_particles, codes, vt, G, cs0, x0, quat0, omega0, U0, eff_log, eff_next,
                   dist0, dist_next, ref, noise, noise_of, I_S, I_S_inv, M, Minv, I_Q, params,
                   ratio, n_steps,
                   pose, att_log, s_log, u_log, ua_log, state_log, rotor_log, cmd_log, sat_log,
                   effp_log, status, sim_time,
                   arm_L, arm_m, arm_I, arm_R, arm_p0, q_init, kp, kd, jref0, jref_next,
                   fdd, fdd_of, att_cmd, arm_log, jref_log, ee_ref_log, ee_pos_log,
                   ee_ref, clik_par, q_min, q_max, grad0, fsched, wind, wind_of,
                   drag_area, W_nn, c_nn, sizes_nn, widths_nn, nn_par, est_log, two_nn,
                   rec_par, rec_windows, rec_postures, rec_coeffs, rec_log, fw_par, xd0,
                   fw_F, fw_A, fw_units, fw_quad, pwm_eff, fwcmd_log,
                   ftc_base, ftc_deltas, ftc_gains, ftc_thr, ftc_par, ftc_log):  # fmt: skip
    """All particles, spread over the cores (plain array arguments: numba's parfor lowering
    does not take tuples)."""
    for b in prange(n_particles):
        fly_one(b, codes, vt, G[b], cs0[b], (x0, quat0, omega0, U0),
                (eff_log, eff_next, dist0, dist_next, ref), noise[noise_of[b]],
                (I_S, I_S_inv, M, Minv, I_Q), params,
                ratio, n_steps, (pose, att_log, s_log, u_log, ua_log),
                (state_log, rotor_log, cmd_log, sat_log, effp_log), status, sim_time,
                ArmArrays(arm_L, arm_m, arm_I, arm_R, arm_p0), (q_init, kp, kd, jref0, jref_next),
                fdd[fdd_of[b]], att_cmd, (arm_log, jref_log, ee_ref_log, ee_pos_log),
                (ee_ref, clik_par, q_min, q_max, grad0),
                (fsched, wind[wind_of[b]], drag_area),
                (W_nn, c_nn, sizes_nn, widths_nn, nn_par, est_log, two_nn),
                (rec_par, rec_windows, rec_postures, rec_coeffs, rec_log),
                (fw_par, xd0[b], fw_F, fw_A, fw_units, fw_quad, pwm_eff, fwcmd_log),
                (ftc_base, ftc_deltas, ftc_gains, ftc_thr, ftc_par, ftc_log))  # fmt: skip


# The arguments of fly_population after n_particles, by name: the Python side builds them by
# keyword (a misspelt, missing or extra name is a TypeError before anything runs) and passes
# them in this order, so two arrays of the same type cannot change places unseen.
FlightArrays = namedtuple(
    "FlightArrays", list(inspect.signature(fly_population.py_func).parameters)[1:]
)
FlightArrays.__doc__ = (
    "The named arguments of :func:`fly_population` (after ``n_particles``); see "
    ":func:`fly_one` for what each group holds and :func:`fly_batch` for the call."
)


def fly_batch(n_particles: int, arrays: FlightArrays) -> None:
    """Fly ``n_particles`` particles of ``arrays`` (:func:`fly_population`, in parallel); the
    logs, ``status`` and ``sim_time`` of ``arrays`` are written in place.

    Checks first what a compiled kernel cannot (it does not bounds-check): the record's type,
    one row per particle where the loop indexes by particle, and the arm's arrays of one size.
    """
    if not isinstance(arrays, FlightArrays):
        raise TypeError(f"fly_batch: arrays must be a FlightArrays, not {type(arrays).__name__}")
    a = arrays
    per_particle = ("G", "cs0", "noise_of", "fdd_of", "wind_of", "xd0", "status", "sim_time",
                    "pose")  # fmt: skip
    for name in per_particle:
        rows = getattr(a, name).shape[0]
        if rows != n_particles:
            raise ValueError(f"fly_batch: {name} has {rows} rows for {n_particles} particles")
    n_arm = a.q_init.shape[0]
    for name in ("kp", "kd", "arm_L", "arm_m", "q_min", "q_max") if n_arm else ():
        if getattr(a, name).shape[0] != n_arm:
            raise ValueError(f"fly_batch: {name} has {getattr(a, name).shape[0]} entries for "
                             f"an arm of {n_arm} joints")  # fmt: skip
    for name, table in (("noise", a.noise), ("fdd", a.fdd), ("wind", a.wind)):
        of = getattr(a, name + "_of")
        if of.size and (of.min() < 0 or of.max() >= table.shape[0]):
            raise ValueError(f"fly_batch: {name}_of indexes rows outside {name}")
    fly_population(n_particles, *a)


__all__ = [
    "STATUS_MESSAGES",
    "STATUS_NAMES",
    "FlightArrays",
    "fly_batch",
    "fly_one",
    "fly_population",
]
