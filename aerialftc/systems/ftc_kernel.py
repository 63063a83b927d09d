"""The reduced-attitude FTC's compiled side (:mod:`aerialftc.systems.reduced_attitude` has the
equations, the design and the LeafSystem): the layouts of its held state
(:data:`FTC_STATE_NAMES`) and of its parameters (:func:`pack_parameters`, then
:func:`landing_parameters`), the switch rule and the reduced-attitude loop (:func:`ftc_step`),
the rotor-speed observer and the emergency landing's reference. The Drake block and the fast
engine (:mod:`aerialftc.engine.step`) call the same kernels.
"""

from __future__ import annotations

import math

import numpy as np

from aerialftc.frames import wrap_angle
from aerialftc.jit import loop_njit, njit
from aerialftc.systems.rotors import _inverse_mixer_matrix, inverse_mix_into, rotor_lag_step
from aerialftc.vehicles import GRAVITY, Vehicle

# β: the weak pair is asked at most this fraction of what f̂ leaves it (the two-rotor hover's
# δ = min_i β k f̂_i² ω_max² − T⁰_i, never below 0); a weak rotor commanded off (LOST_ESTIMATE)
# takes δ to 0. Measured (study envelope am-hover-fault, nn, 30 s, 0.30-1.0 by 1-2 pp, rotors and
# diagonal pairs, 90 flights past the limit): β = 0 (the weak pair at T⁰, the strong pair at 98 %
# of its top thrust) 12 failed, among them rotor 3 at 35-42 % whose estimate switched 0.3-0.7 s
# after the onset (the vehicle sinking 0.5 m/s, 10° of tilt: 4.7 % of thrust left to stop it);
# β = 0.15, 0.2, 0.3, 0.5, 0.7: 8, 7, 6, 6, 7 failed; 0.3 has the smaller transients (largest
# position error 0.51 m against 0.72 m at 0.5). Perfect FDD: no failure at any β. With β = 0.7
# and a detector trained on total losses only, the estimate of a partial loss (through the
# mixer's ω/f̂) put thrust on a weak rotor that had lost more, and 35-70 % crashed.
WEAK_MARGIN = 0.3
# a weak rotor whose estimate at the switch is below this is commanded off (T = 0, so ω = 0
# whatever f̂ is): T⁰ may ask the failed rotor for a little thrust (LARGE_AM's CoM offset: 0.077 N
# of rotor 2 or 3), which through ω/f̂ with f̂ ≈ 0 is the top speed; measured: the neural FDD's
# total-loss detector latching on a 50 % loss of rotor 2 then put 1.05 N on it and crashed the
# flight, and with the rotor off the spinning body balances that small moment (100 % losses of
# rotors 2 and 3 survive with the perfect FDD)
LOST_ESTIMATE = 0.05
DWELL = 0.01  # s, the estimate stays below the yaw-held limit this long before the switch
# the attitude-lost rule (reduced_attitude's module docstring; the second switch rule): its yaw
# error, measured on am-hover-fault (study envelope, nn, 30 s, 30-100 % by 1-2 pp, rotors and
# diagonal pairs): with it every one of 102 flights beyond the yaw-held limit survives, without
# it 6 failed (rotor 1 at 32-35 %, rotor 2 at 32 %, rotor 3 at 32-34 %: the switch came 1.9-7.9 s
# after the onset); the 0-30 % losses fly as without it (their largest yaw error 9.0°)
YAW_LOST = math.radians(12.0)
# the attitude-lost rule's tilt (module docstring of reduced_attitude): measured (hover-CRAZYFLIE,
# AISMC_p of table 7.2 in the six-DoF structure, perfect FDD, 5-20 % on every rotor and diagonal
# pair): without it 21 of 30 flights diverge or crash under the SMC within the yaw-held limit
# (20.4 %); with 20°, 14°, 12°, 10°, 8°: 13, 4, 4, 2, 0 fail (the switch 0.1-0.3 s after the
# onset). 12° because farm-coverage's turns tilt LARGE_AM to 8.3° with a 20 % loss of rotor 2
# or 3 saturating it (with 8° those flights switched at 342 s and landed; with 12° they
# complete, and the 29 % ones, which crash without the rule, switch and land)
TILT_LOST = math.radians(12.0)
COS_TILT_LOST = math.cos(TILT_LOST)
MAX_TILT = math.radians(15.0)  # largest tilt of the wanted thrust direction
ATTITUDE_SHARE = 0.15  # of k·ω_max², the largest couple u the attitude loop may take first
MIN_SCALE = 0.85  # the thrust scale F/W never falls below this to make room for the couple
# the four-rotor hover's thrust above W leaves the couple raising a rotor this share of its
# headroom (the rest may go to the thrust; what does not fit is clipped per rotor); measured
# (42 % loss of rotor 1, Drake): 1 (the couples first) sank the vehicle to the ground, 0 (the thrust
# first) let it drift 1.2 m (late error 0.51 m), 0.5: late error 0.29 m
COUPLE_RESERVE = 0.5
# couples never take the four-rotor hover's thrust below min(F/W, this); measured (45 %): 0.85
# (MIN_SCALE) 0.54 m/s of sink in the fault's transient, 1.0 0.45 m/s
COUPLE_MIN_SCALE = 1.0
# position loop: ω_n = 1 rad/s, ζ = 0.9 (X, Y) and ω_n = 2 rad/s, ζ = 0.9 (Z), slow integrals
POSITION_GAINS = np.array([1.0, 1.0, 4.0, 1.8, 1.8, 3.6, 0.1, 0.1, 1.0])  # K_p, K_d, K_i per axis
# the four-rotor hover's (the Crazyflies'): X, Y at ω_n = 1.22 rad/s, ζ = 0.9; its two-input
# attitude loop (both couples, no spin needed) follows a faster thrust direction than the
# two-rotor one. Measured (study envelope cf-relaxed-hover and cfam-relaxed-hover, perfect FDD,
# every rotor and diagonal pair, 2 % to past the yaw-free limit by 0.5-5 pp): with
# POSITION_GAINS CRAZYFLIE_AM's rotors 1, 4 failed at 5.5 %, where AISMC_p loses the vehicle
# within its yaw-held limit (6.6 %) and the attitude-lost rule switches 1.0-1.2 s after the
# onset with it tilted 15° and moving at 0.3 m/s (drift 0.72 m, 0.51 m off 3 s after the
# onset); with ω_n = 1.41 (K_p 2, K_d 2.6) they held, but CRAZYFLIE's single rotors fell from
# 45.5 % to 45 % (at 45.5 % 0.54 m off: the horizontal demand tilts away the thrust the sink
# needs); with these both hold (the closest: CRAZYFLIE 45.5 % 0.46 m, CRAZYFLIE_AM rotor 4 at
# 5.5 % 0.45 m). ω_n = 1.41 on LARGE_AM's two-rotor hover failed rotors 2, 3 at 80-100 % (nn)
FOUR_ROTOR_POSITION_GAINS = np.array([1.5, 1.5, 4.0, 2.2, 2.2, 3.6, 0.15, 0.15, 1.0])
INTEGRAL_LIMIT = 1.0  # m·s, per axis

# ftc_state layout (one discrete state vector; the held U at U_SLICE)
FTC_STATE_NAMES = ("mode", "t_detect", "t_switch", "dwell", "delta", "K_p", "K_q", "K_dx",
                   "K_dy", "K_ua", "T1", "T2", "T3", "T4", "int_X", "int_Y", "int_Z", "u_a",
                   "U1", "U2", "U3", "U4", "weight", "start_X", "start_Y", "start_Z",
                   "t_touchdown", "touchdown_speed", "f1", "f2", "f3", "f4",
                   "u_w", "w1", "w2", "w3", "w4")  # fmt: skip
T_TOUCHDOWN = FTC_STATE_NAMES.index("t_touchdown")
U_W = FTC_STATE_NAMES.index("u_w")  # the four-rotor hover's observed weak-pair couple (N)
# the rotor-speed observer: 2.88 on the mixer's commands of each period, RPM (from 0 at t = 0:
# within 1 % of the rotors' speeds after 5·T_c_down)
ROTOR_SPEED = FTC_STATE_NAMES.index("w1")
FTC_WORK_SHAPE = (8, 4)  # ftc_step's scratch: the rotation, the references, the mixer's output
# the emergency landing of a coverage mission (landing_parameters): after the switch the
# vehicle holds where it is for LAND_HOLD, flies at its height to home (or stays) on a rest-to-
# rest min-snap profile of peak speed LAND_CRUISE, descends to LAND_APPROACH above the take-off
# height on one of peak LAND_DESCENT, then sinks at LAND_FINAL until its height reaches the
# take-off height: the touchdown, which ends the flight with status "landed"
LANDING_CODES = {"none": 0.0, "home": 1.0, "in_place": 2.0}
LAND_HOLD = 2.0  # s
LAND_CRUISE = 1.0  # m/s
LAND_DESCENT = 0.5  # m/s
LAND_APPROACH = 0.4  # m
LAND_FINAL = 0.25  # m/s
PARAMETER_SIZE = 57  # pack_parameters' length: landing_parameters follow
# where pack_parameters holds FOUR_ROTOR_POSITION_GAINS: its last entries
_FOUR_GAINS = PARAMETER_SIZE - FOUR_ROTOR_POSITION_GAINS.size
LANDING_SIZE = 17  # landing_parameters' length: mode, home (3), speeds, hold, approach, c (8)
FTC_STATE_SIZE = len(FTC_STATE_NAMES)
U_SLICE = slice(18, 22)
ESTIMATE_SLICE = slice(28, 32)  # the estimate the mixer divides by: frozen at the switch


def pack_parameters(vehicle: Vehicle, period: float) -> np.ndarray:
    """The kernel's scalars (:data:`PARAMETER_SIZE`): m, g, κ, k·ω_max², T_c, dwell steps,
    max tilt, β, the position gains (9), the integral limit, the rotor positions x (4), y (4),
    the yaw damping γ, k, ω_min, ω_max, T_c_up, T_c_down, the mixer's inverse M⁻¹ (16, by
    rows; the rotor-speed observer) and the four-rotor hover's position gains (9)."""
    pos = vehicle.rotor_positions
    head = [vehicle.mass, GRAVITY, vehicle.c_Q / vehicle.k, vehicle.k * vehicle.omega_max**2,
            0.5 * (vehicle.T_c_up + vehicle.T_c_down), max(1.0, round(DWELL / period)),
            MAX_TILT, WEAK_MARGIN]  # fmt: skip
    rotor = [vehicle.yaw_drag, vehicle.k, vehicle.omega_min, vehicle.omega_max, vehicle.T_c_up,
             vehicle.T_c_down]  # fmt: skip
    out = np.concatenate([head, POSITION_GAINS, [INTEGRAL_LIMIT], pos[:, 0], pos[:, 1], rotor,
                          _inverse_mixer_matrix(vehicle).ravel(),
                          FOUR_ROTOR_POSITION_GAINS])  # fmt: skip
    assert out.size == PARAMETER_SIZE
    return out


def landing_parameters(mode: str = "none", home=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The landing's scalars the kernel reads after :func:`pack_parameters`: the mode
    (:data:`LANDING_CODES`: none holds the mission's reference, home, in place), the take-off
    point (m), the profile's speeds, hold and approach, and the min-snap profile's c_0..c_7
    (:func:`aerialftc.systems.arm_recovery.blend_coefficients`)."""
    from aerialftc.systems.arm_recovery import blend_coefficients

    if mode not in LANDING_CODES:
        raise ValueError(f"landing must be one of {', '.join(LANDING_CODES)}, got {mode!r}")
    out = np.concatenate([[LANDING_CODES[mode]], np.asarray(home, float).reshape(3),
                          [LAND_CRUISE, LAND_DESCENT, LAND_HOLD, LAND_FINAL, LAND_APPROACH],
                          blend_coefficients(), [ATTITUDE_SHARE, MIN_SCALE]])  # fmt: skip
    assert out.size == LANDING_SIZE + 2
    return out


def scenario_parameters(scenario) -> np.ndarray:
    """:func:`pack_parameters` then :func:`landing_parameters` of ``scenario``: a coverage
    mission lands (``[ftc] landing``: at its take-off point or where it is), any other holds
    its mission's reference after the switch."""
    mode = scenario.landing if scenario.mission.coverage is not None else "none"
    home = scenario.mission.waypoints[0, 1:4]
    return np.concatenate([pack_parameters(scenario.vehicle, scenario.control_period),
                           landing_parameters(mode, home)])  # fmt: skip


@loop_njit
def _profile(c, u, T, out):
    """The rest-to-rest profile s(u), ds/dt, d²s/dt² at u = t/T ∈ [0, 1] (clipped) into
    ``out[0:3]`` (kernel): the polynomial Σ c_j u^j and its derivatives."""
    u = min(max(u, 0.0), 1.0)
    p = dp = ddp = 0.0
    for j in range(c.shape[0] - 1, -1, -1):  # Horner, with the derivatives
        ddp = ddp * u + 2.0 * dp
        dp = dp * u + p
        p = p * u + c[j]
    out[0], out[1], out[2] = p, dp / T, ddp / (T * T)


@loop_njit
def _landing_reference(lp, s, t, out):
    """The emergency landing's position, velocity and acceleration references (rows 0-2 of
    ``out``, (3, 3)) at ``t`` after the switch of the state ``s`` (kernel; module constants
    LAND_*). Returns whether the final sink has begun."""
    mode, hx, hy, hz = lp[0], lp[1], lp[2], lp[3]
    cruise, descent, hold, final, approach = lp[4], lp[5], lp[6], lp[7], lp[8]
    c = lp[9:]
    sx, sy, sz = s[23], s[24], s[25]
    tx, ty = (hx, hy) if mode < 1.5 else (sx, sy)
    dist = math.sqrt((tx - sx) ** 2 + (ty - sy) ** 2)
    T1 = max(2.0, 2.1875 * dist / cruise)  # the min-snap profile's peak rate is 35/16
    z1 = hz + approach
    T2 = max(2.0, 2.1875 * abs(sz - z1) / descent)
    tau = t - s[2]
    for i in range(3):
        for j in range(3):
            out[i, j] = 0.0
    out[0, 0], out[0, 1], out[0, 2] = sx, sy, sz
    if tau <= hold:
        return False
    prof = out[2]  # scratch row, rewritten below
    _profile(c, (tau - hold) / T1, T1, prof)
    a0, a1, a2 = prof[0], prof[1], prof[2]
    out[0, 0], out[0, 1] = sx + (tx - sx) * a0, sy + (ty - sy) * a0
    out[1, 0], out[1, 1] = (tx - sx) * a1, (ty - sy) * a1
    out[2, 0], out[2, 1], out[2, 2] = (tx - sx) * a2, (ty - sy) * a2, 0.0
    tau2 = tau - hold - T1
    if tau2 <= 0.0:
        return False
    if tau2 <= T2:
        ax, ay = out[2, 0], out[2, 1]
        _profile(c, tau2 / T2, T2, prof)
        b0, b1, b2 = prof[0], prof[1], prof[2]
        out[2, 0], out[2, 1] = ax, ay
        out[0, 2], out[1, 2], out[2, 2] = sz + (z1 - sz) * b0, (z1 - sz) * b1, (z1 - sz) * b2
        return False
    out[0, 2], out[1, 2], out[2, 2] = z1 - final * (tau2 - T2), -final, 0.0
    return True


def landing_reference(scenario, ftc_state, t) -> np.ndarray:
    """(len(t), 3) positions of the emergency landing's reference at times ``t`` after the
    switch recorded in ``ftc_state`` (the kernel's :func:`_landing_reference`; for a log)."""
    lp = scenario_parameters(scenario)[PARAMETER_SIZE:PARAMETER_SIZE + LANDING_SIZE]
    out, buf = np.empty((len(t), 3)), np.empty((3, 3))
    s = np.asarray(ftc_state, dtype=float)
    for i, ti in enumerate(np.asarray(t, dtype=float)):
        _landing_reference(lp, s, float(ti), buf)
        out[i] = buf[0]
    return out


def initial_ftc_state() -> np.ndarray:
    """Mode 0 (the primary controller flies), no detection, no switch, no touchdown."""
    s = np.zeros(FTC_STATE_SIZE)
    s[1] = s[2] = s[T_TOUCHDOWN] = -1.0
    return s


@loop_njit
def _rotation_of_thesis_euler(phi, theta, psi, R):
    """^W R_B (ZYX) from the thesis's φ, θ (= −θ_rh, :mod:`aerialftc.frames`), ψ (kernel)."""
    th = -theta
    cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(th), math.sin(th),
                              math.cos(psi), math.sin(psi))  # fmt: skip
    R[0, 0], R[0, 1], R[0, 2] = cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf
    R[1, 0], R[1, 1], R[1, 2] = sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf
    R[2, 0], R[2, 1], R[2, 2] = -st, ct * sf, ct * cf


@loop_njit
def _observe_rotors(par, U, est, s, s_new, dt, w_cmd, saturated):
    """The rotor-speed observer (kernel): the mixer's commands for ``U`` over the estimate
    ``est`` (2.47, 3.1; :func:`aerialftc.systems.rotors.inverse_mix_into`) through the rotor lag
    2.88 (:func:`aerialftc.systems.rotors.rotor_lag_step`, exact for a command held over
    ``dt``) from ``s``'s speeds into ``s_new``'s; ``w_cmd``, ``saturated`` (4) scratch."""
    inverse_mix_into(par[32:48].reshape((4, 4)), U, est, par[28], par[29], w_cmd, saturated)
    for i in range(4):
        j = ROTOR_SPEED + i
        s_new[j] = rotor_lag_step(s[j], w_cmd[i], dt, par[30], par[31])


@loop_njit
def _control_of_thrusts(T, xs, ys, kappa, s_new):
    """U = (ΣT, Σ y_i T_i, Σ x_i T_i, κ Σ s_i T_i) of the rotor thrusts ``T`` (4) into the held
    U ``s_new[18:22]`` (kernel; 2.47 with the thesis's signs)."""
    U1 = U2 = U3 = U4 = 0.0
    for i in range(4):
        U1 += T[i]
        U2 += ys[i] * T[i]
        U3 += xs[i] * T[i]
        U4 += (1.0 if i % 2 == 1 else -1.0) * T[i]
    s_new[18], s_new[19], s_new[20], s_new[21] = U1, U2, U3, kappa * U4


@loop_njit
def _strong_pair_short(base, d, tmax):
    """Whether the strong pair of diagonal ``d`` cannot carry T⁰ alone (kernel;
    :func:`four_rotor_hover`)."""
    a, b = (1, 3) if d == 0 else (0, 2)
    return max(base[d, a], base[d, b]) > tmax


@loop_njit
def _four_rotor_step(base, deltas, gains, par, d, state, dx, dy, F, s_new, thrusts):
    """The four-rotor hover's attitude loop and allocation at one control instant (kernel;
    module docstring): the two-input LQR gain at the measured spin r on the couples the
    observed rotors give (into u_a, u_w), the couples u (strong pair) and v (weak pair) within
    ATTITUDE_SHARE of their pair's top thrust, the thrust scale F/W within every rotor's top
    k f̂_i² ω_max² less its couple (at least MIN_SCALE), each rotor's thrust clipped to
    [0, k f̂_i² ω_max²] into ``thrusts`` (4, scratch); U into ``s_new[18:22]``."""
    kappa, tmax, gamma, k = par[2], par[3], par[26], par[27]
    xs, ys = par[18:22], par[22:26]
    ia, ib = (1, 3) if d == 0 else (0, 2)
    wa, wb = (0, 2) if d == 0 else (1, 3)
    # the tabulated hover whose spin κ Σ s_i T_i(δ) / γ is the measured r: Σ s_i T_i(δ) = y0 + c δ
    y0 = c = 0.0
    for i in range(4):
        si = 1.0 if i % 2 == 1 else -1.0
        y0 += si * base[d, i]
        c += si * (1.0 if i == wa or i == wb else -1.0)
    G = deltas.shape[1]
    top = deltas[d, G - 1]
    de = min(max((gamma * state[20] / kappa - y0) / c, 0.0), top)
    pos = de * (G - 1) / top if top > 0.0 else 0.0
    lo = min(int(pos), G - 2)
    f = pos - lo
    # the couples the rotors give now (the observer's thrusts k f̂² ω̂², less the hover's own)
    w = s_new[ROTOR_SPEED:ROTOR_SPEED + 4]
    Th = s_new[28:32]  # the estimate the mixer divides by
    ua = 0.5 * k * ((Th[ia] * w[ia]) ** 2 - (Th[ib] * w[ib]) ** 2) - 0.5 * (
        s_new[10 + ia] - s_new[10 + ib])  # fmt: skip
    va = 0.5 * k * ((Th[wa] * w[wa]) ** 2 - (Th[wb] * w[wb]) ** 2) - 0.5 * (
        s_new[10 + wa] - s_new[10 + wb])  # fmt: skip
    s_new[17], s_new[U_W] = ua, va
    p, q = state[18], -state[19]  # q_rh = −q_thesis
    u = v = 0.0
    for col in range(6):
        x = p if col == 0 else q if col == 1 else dx if col == 2 else dy if col == 3 else (
            ua if col == 4 else va)  # fmt: skip
        u -= ((1.0 - f) * gains[d, lo, col] + f * gains[d, lo + 1, col]) * x
        v -= ((1.0 - f) * gains[d, lo, 6 + col] + f * gains[d, lo + 1, 6 + col]) * x
    # the couples first: a thrust above the hover's W is shared in proportion to each rotor's
    # headroom h_i (equal headroom: the same on every rotor, no moment) within what the couple
    # raising a rotor leaves it; below W (or where a couple needs it) the hover's thrusts
    # scale by F/W (at least MIN_SCALE); what still does not fit is clipped per rotor (the
    # couple realised by the rotor that can move: the fault's transient)
    W = s_new[22]
    h_sum = 0.0
    for i in range(4):
        h_sum += max(tmax * s_new[28 + i] ** 2 - s_new[10 + i], 0.0)
    dF = F - W
    for i in range(4):
        cpl = u if i == ia else -u if i == ib else v if i == wa else -v
        h = max(tmax * s_new[28 + i] ** 2 - s_new[10 + i], 0.0)
        if h > 0.0:
            dF = min(dF, (h - COUPLE_RESERVE * max(cpl, 0.0)) * h_sum / h)
    scale = 1.0 if dF >= 0.0 else max((W + dF) / W, min(F / W, COUPLE_MIN_SCALE))
    for i in range(4):
        T = scale * s_new[10 + i]
        if dF > 0.0 and h_sum > 0.0:  # none: every rotor at its reach (past the yaw-free limit)
            T += dF * max(tmax * s_new[28 + i] ** 2 - s_new[10 + i], 0.0) / h_sum
        if i == ia:
            T += u
        elif i == ib:
            T -= u
        elif i == wa:
            T += v
        else:
            T -= v
        thrusts[i] = min(max(T, 0.0), tmax * s_new[28 + i] ** 2)  # each within its reach
    _control_of_thrusts(thrusts, xs, ys, kappa, s_new)


@loop_njit
def ftc_step(base, deltas, gains, thr, par, state, ref, est, U_primary, s, t, dt, s_new, R):
    """One control instant of the switch and the reduced-attitude loop (kernel; the module
    docstring has the equations). ``s`` the held ftc state (:data:`FTC_STATE_NAMES`), written
    updated into ``s_new``; ``R`` (:data:`FTC_WORK_SHAPE`) scratch. Its held U (``s_new[18:22]``) is
    ``U_primary`` itself while the mode is 0. ``par`` is :func:`pack_parameters` then
    :func:`landing_parameters` (a coverage mission's emergency landing, whose touchdown instant
    and speed it records in the state, and the attitude's share of the strong rotors)."""
    for i in range(s.shape[0]):
        s_new[i] = s[i]
    m, g, kappa, tmax, Tc, dwell, max_tilt, beta = (par[0], par[1], par[2], par[3], par[4],
                                                     par[5], par[6], par[7])  # fmt: skip
    # the rotor-speed observer on what the mixer had over the last period (its U and estimate)
    on = s[0] >= 0.5
    _observe_rotors(par, s[18:22] if on else U_primary, s[28:32] if on else est, s, s_new, dt,
                    R[6], R[7])  # fmt: skip
    if s[0] < 0.5:  # the primary controller flies: the switch rule
        below, worst, j = False, 1e300, 0
        for i in range(4):
            ratio = est[i] / thr[i]
            if est[i] < thr[i]:
                below = True
            if ratio < worst:
                worst, j = ratio, i
        # both rules need the other diagonal (the strong pair) estimated at its bounds; attitude
        # lost (the second rule): the yaw error past YAW_LOST or the tilt past TILT_LOST
        # (cos φ cos θ below its cosine) while the rotor nearest its limit is estimated below
        # its bound and the mixer saturates it
        k0, k1 = (1, 3) if j % 2 == 0 else (0, 2)  # the strong pair, were j's diagonal weak
        strong_ok = thr.shape[0] <= 4 or (est[k0] >= thr[4 + k0] and est[k1] >= thr[4 + k1])
        if below and not strong_ok:
            below = False  # an adjacent pair: the relaxed hover's strong pair is faulted too
        elif not below and thr.shape[0] > 4 and est[j] < thr[4 + j] and R[7, j] > 0.5:
            if strong_ok and (abs(wrap_angle(state[5] - ref[3])) > YAW_LOST
                              or math.cos(state[3]) * math.cos(state[4]) < COS_TILT_LOST):
                below = True
        if below:
            if s[1] < 0.0:
                s_new[1] = t
            s_new[3] = s[3] + 1.0
        else:
            s_new[1], s_new[3] = -1.0, 0.0
        if s_new[3] < dwell:
            for i in range(4):
                s_new[18 + i] = U_primary[i]
                s_new[28 + i] = est[i]
            return
        for i in range(4):  # the mixer divides by the estimate of the switch from now on
            s_new[28 + i] = est[i]
        d = j % 2  # rotors 1, 3 (0-based 0, 2) → diagonal 0; rotors 2, 4 → diagonal 1
        w0, w1 = (0, 2) if d == 0 else (1, 3)
        four = _strong_pair_short(base, d, tmax)
        if four:  # equal headroom on the strong pair and on the weak pair at f̂'s reach
            s0, s1 = (1, 3) if d == 0 else (0, 2)
            need = max(base[d, s0], base[d, s1]) - tmax
            reach = min(tmax * est[w0] * est[w0] - base[d, w0],
                        tmax * est[w1] * est[w1] - base[d, w1])  # fmt: skip
            delta = 0.5 * (need + reach)
        else:
            delta = min(beta * tmax * est[w0] * est[w0] - base[d, w0],
                        beta * tmax * est[w1] * est[w1] - base[d, w1])  # fmt: skip
        delta = min(max(delta, 0.0), deltas[d, deltas.shape[1] - 1])
        G = deltas.shape[1]
        step = deltas[d, G - 1] / (G - 1) if G > 1 else 0.0
        pos = delta / step if step > 0.0 else 0.0
        lo = min(int(pos), G - 2) if G > 1 else 0
        f = pos - lo if G > 1 else 0.0
        for c in range(5):  # the two-rotor hover's gain (the four-rotor one: on the spin)
            s_new[5 + c] = 0.0 if four else ((1.0 - f) * gains[d, lo, c]
                                             + f * gains[d, min(lo + 1, G - 1), c])  # fmt: skip
        for i in range(4):
            weak = (i == w0) or (i == w1)
            s_new[10 + i] = base[d, i] + (delta if weak else -delta)
            if weak and est[i] < LOST_ESTIMATE:
                s_new[10 + i] = 0.0
        s_new[0], s_new[2], s_new[4] = 1.0 + d, t, delta
        s_new[14] = s_new[15] = s_new[16] = s_new[17] = 0.0
        s_new[23], s_new[24], s_new[25] = state[0], state[1], state[2]
        wsum = 0.0
        for i in range(4):
            wsum += s_new[10 + i]
        s_new[22] = wsum
    # the reduced-attitude loop
    d = int(s_new[0] + 0.5) - 1
    four = _strong_pair_short(base, d, tmax)
    g0 = _FOUR_GAINS if four else 8  # the position gains of the hover flown
    kp, kd, ki, ilim = par[g0:g0 + 3], par[g0 + 3:g0 + 6], par[g0 + 6:g0 + 9], par[17]
    xs, ys = par[18:22], par[22:26]
    lp = par[PARAMETER_SIZE:PARAMETER_SIZE + LANDING_SIZE]
    rf = R[3:6]  # rows: position, velocity, acceleration references
    if lp[0] > 0.5:  # a coverage mission: the emergency landing
        sinking = _landing_reference(lp, s_new, t, rf)
        if sinking and s_new[T_TOUCHDOWN] < 0.0 and state[2] <= lp[3]:
            s_new[T_TOUCHDOWN] = t
            s_new[T_TOUCHDOWN + 1] = math.sqrt(state[6] ** 2 + state[7] ** 2 + state[8] ** 2)
    else:
        for i in range(3):
            rf[0, i], rf[1, i], rf[2, i] = ref[i], ref[4 + i], ref[8 + i]
    ax = ay = az = 0.0
    for i in range(3):
        e = rf[0, i] - state[i]
        ev = rf[1, i] - state[6 + i]
        integ = min(max(s[14 + i] + dt * e, -ilim), ilim) if s[0] >= 0.5 else 0.0
        s_new[14 + i] = integ
        acc = kp[i] * e + kd[i] * ev + ki[i] * integ + rf[2, i]
        if i == 0:
            ax = acc
        elif i == 1:
            ay = acc
        else:
            az = acc + g
    az = max(az, 0.3 * g)
    h = math.sqrt(ax * ax + ay * ay)
    hmax = math.tan(max_tilt) * az
    if h > hmax:
        ax, ay = ax * hmax / h, ay * hmax / h
    na = math.sqrt(ax * ax + ay * ay + az * az)
    nx, ny, nz = ax / na, ay / na, az / na
    _rotation_of_thesis_euler(state[3], state[4], state[5], R)
    dx = R[0, 0] * nx + R[1, 0] * ny + R[2, 0] * nz  # d = ^W R_Bᵀ n_des
    dy = R[0, 1] * nx + R[1, 1] * ny + R[2, 1] * nz
    F = m * (R[0, 2] * ax + R[1, 2] * ay + R[2, 2] * az)
    F = max(F, 0.0)
    if four:
        _four_rotor_step(base, deltas, gains, par, d, state, dx, dy, F, s_new, R[6])
        return
    p, q, ua = state[18], -state[19], s[17] if s[0] >= 0.5 else 0.0  # q_rh = −q_thesis
    u = -(s_new[5] * p + s_new[6] * q + s_new[7] * dx + s_new[8] * dy + s_new[9] * ua)
    # the attitude first: the couple may use ATTITUDE_SHARE of the strong rotors' top thrust;
    # the thrust scale F/W then takes what is left (at least MIN_SCALE of the hover thrust)
    ia, ib = (1, 3) if d == 0 else (0, 2)
    t_hi = max(s_new[10 + ia], s_new[10 + ib])
    t_lo = min(s_new[10 + ia], s_new[10 + ib])
    u_max = par[PARAMETER_SIZE + LANDING_SIZE] * tmax
    u = min(max(u, -u_max), u_max)
    scale = min(F / s_new[22], (tmax - abs(u)) / t_hi)
    scale = max(scale, par[PARAMETER_SIZE + 1 + LANDING_SIZE])
    room = max(min(tmax - scale * t_hi, scale * t_lo), 0.0)
    u = min(max(u, -room), room)
    s_new[17] = ua + (u - ua) * (1.0 - math.exp(-dt / Tc))
    for i in range(4):
        T = scale * s_new[10 + i]
        if i == ia:
            T += u
        elif i == ib:
            T -= u
        R[6, i] = T
    _control_of_thrusts(R[6], xs, ys, kappa, s_new)


@njit
def ftc_update(table, state, ref, est, U_primary, s, t, dt):
    """:func:`ftc_step` on fresh buffers (the LeafSystem's and the tests' entry): the new state."""
    s_new = np.empty_like(s)
    ftc_step(table[0], table[1], table[2], table[3], table[4], state, ref, est, U_primary, s, t,
             dt, s_new, np.empty(FTC_WORK_SHAPE))  # fmt: skip
    return s_new


__all__ = [
    "ESTIMATE_SLICE",
    "FTC_STATE_NAMES",
    "FTC_STATE_SIZE",
    "FTC_WORK_SHAPE",
    "LANDING_CODES",
    "PARAMETER_SIZE",
    "LANDING_SIZE",
    "T_TOUCHDOWN",
    "U_SLICE",
    "ftc_step",
    "ftc_update",
    "initial_ftc_state",
    "landing_parameters",
    "landing_reference",
    "pack_parameters",
    "scenario_parameters",
]
