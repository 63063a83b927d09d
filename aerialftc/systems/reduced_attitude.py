"""Flying on past the yaw-held limit: the relaxed hover, its reduced-attitude controller, and the
switch that hands the flight to it on the FDD's estimate (issue 28).

**Source.** Mueller & D'Andrea, "Stability and control of a quadrocopter despite the complete
loss of one, two, or three propellers" (ICRA 2014) and "Relaxed hover solutions for multicopters:
application to algorithmic redundancy and novel vehicles" (IJRR 2016): the vehicle gives up yaw,
spins about a body-fixed *primary axis* n at a constant rate, and keeps n along the thrust it
needs; a linear (LQR) controller about that periodic solution keeps it there. Their two-opposing-
propeller solution is the one taken here, the one the yaw-free limit of
:mod:`aerialftc.systems.feasibility` describes: of the two diagonal pairs, the *weak pair* (the
diagonal with the failed rotor) is set to the least thrust the moment balance allows, the
*strong pair* carries the weight. (Sun et al., T-RO 2021, INDI with reduced attitude, needs the
angular acceleration of an IMU-rate loop and a rotor-speed measurement; the 500 Hz loop here
has neither, and the LQR about the relaxed hover measured stable in both engines, so it was
chosen.)

**The relaxed hover** (thrust T_i = k f_e,i² ω_i² of rotor i at (x_i, y_i), yaw signs s_i of
2.47, centre of mass C at (c_x, c_y), weight W = m g). The thrusts that put no moment about C
are the yaw-free line of :func:`aerialftc.systems.feasibility.thrust_solution`,
T(δ) = T⁰ + δ·(+1 on the weak pair, −1 on the strong pair), with T⁰ the point where the weak
pair's smaller thrust is 0 (one rotor off; a total loss needs exactly that). The rotors then
give no torque about C but the yaw moment U4 = κ Σ s_i T_i (κ = c_Q/k), and the body spins
about its z axis (the primary axis n = e_z: thrust and spin axis along z_B, no precession) at

    r̄ = U4 / γ = κ Σ s_i T_i(δ) / γ                                  (the drag balance)

with γ the body's yaw damping (:attr:`aerialftc.vehicles.Vehicle.yaw_drag`, τ_z = −γ r). A
partial fault may let the weak pair carry δ > 0 (less spin, more margin on the strong pair):
δ = min_j (β·T_max,j(f̂_j) − T⁰_j) over the weak rotors, β = :data:`WEAK_MARGIN`, clipped to
[0, δ_max] with δ_max where r̄ falls to :data:`MIN_SPIN` (the one-input attitude loop below
needs the spin).

**The attitude loop about it** (Mueller & D'Andrea's linear controller). In the body frame,
with d = ^W R_Bᵀ n_des the wanted thrust direction (unit, world n_des from the position loop),
ω = (p, q, r) the right-handed body rates, u the strong pair's thrust difference (T_a + u,
T_b − u: a pure couple b·u, b = (y_a − y_b, −(x_a − x_b), 0)) and u_a the same difference after
the rotor lag (2.88, mean time constant T_c), linearised about ω = (0, 0, r̄), d = e_z:

    I_xx ṗ = b_x u_a + ((I_yy − I_zz) r̄ + I_r ω̄_r) q                (Euler, gyroscopic 2.44)
    I_yy q̇ = b_y u_a + ((I_zz − I_xx) r̄ − I_r ω̄_r) p
    ḋ_x = −q + r̄ d_y,   ḋ_y = p − r̄ d_x                               (ḋ = −ω × d)
    u̇_a = (u − u_a) / T_c

with ω̄_r the rotors' net speed of 2.45 at the equilibrium. One input, four states plus the lag:
controllable only through the spin r̄ ≠ 0 (the rotating input direction). The gain
u = −K (p, q, d_x, d_y, u_a) is the discrete LQR of this model held over the control period
(:func:`design_table`, zero-order hold, Drake's ``DiscreteTimeLinearQuadraticRegulator``);
:data:`LQR_WEIGHTS` are its Q and R. The gains are tabulated over δ for each diagonal and
interpolated at the switch; u_a is the controller's own lag model of its u (a state).

**The four-rotor hover** (a partial loss where the strong pair alone cannot carry T⁰,
:func:`four_rotor_hover`: the Crazyflies, whose strong pair carries 79 % (CRAZYFLIE) and 58 %
(CRAZYFLIE_AM) of the weight). The damaged rotor still spins; every rotor carries: on the same
yaw-free line, δ = ½(need + reach) with need = max T⁰_strong − k ω_max² and reach =
min_weak (k f̂_j² ω_max² − T⁰_j), which leaves the strong and the weak pair the same headroom
h = ½(reach − need) (h ≥ 0 is the yaw-free limit of :mod:`aerialftc.systems.feasibility`).
Closed form, C at the centre, the weak pair reaching f̂² T_max (T_max = k ω_max², W = m g):

    T_w = ½(f̂² T_max + W/2 − T_max),  T_s = W/2 − T_w,  h = ½(T_max (1 + f̂²) − W/2)
    r̄ = ± κ Σ s_i T_i / γ = ± 2 κ T_max (1 − f̂²) / γ,   axis n = e_z            (drag balance)

(+ for the weak pair 1 + 3; h = 0 at f̂² = 2ρ² − 1, the yaw-free limit L* = 1 − √(2ρ² − 1)).
Both pairs' couples are inputs, u on the strong pair and v on the weak one (T_c + v, T_e − v),
so the model above gains the column b_w v_a (b_w = (y_c − y_e, −(x_c − x_e))) and the state
v_a: controllable at r̄ = 0 too, where the body has not spun up (I_zz/γ = 2.9 s for CRAZYFLIE).
Its gain is the discrete LQR with :data:`FOUR_ROTOR_WEIGHTS`, the rates weighed with the
largest scale of :data:`RATE_SCALES` whose closed loop damps the nutation (the fastest-turning
pole, ≈ r̄·√((I_zz − I_xx)(I_zz − I_yy)/(I_xx I_yy)), 17·r̄ for CRAZYFLIE) at least
:data:`NUTATION_DAMPING` (:func:`nutation_damping`), tabulated from T⁰ to the yaw-held hover
(r̄ from its largest to 0) and **scheduled on the measured spin r** (the tabulated hover whose
r̄ is r). The lagged couples u_a, v_a are not the controller's own lag model but
**observed**: a rotor-speed observer (2.88 on the mixer's commands of each period, the mixer
2.47/3.1; :func:`_observe_rotors`) gives k f̂_i² ω̂_i², so the couples the fault's transient
leaves (rotor 3 still at its pre-fault speed, 95 ms to come down) are in the state at the
switch. Allocation: a thrust above W is shared in proportion to each rotor's headroom (equal
headroom: the same on every rotor, no moment) within what :data:`COUPLE_RESERVE` of the couple
raising a rotor leaves it; below W the hover's thrusts scale by F/W, and couples never take
them below min(F/W, :data:`COUPLE_MIN_SCALE`); each rotor is then clipped to
[0, k f̂_i² ω_max²] (the couple realised by the rotor that can move).

**The position loop.** a = K_p e + K_d ė + K_i ∫e + ẍ_ref + g ẑ (e the position error; the
gains :data:`~aerialftc.systems.ftc_kernel.POSITION_GAINS` in the two-rotor hover,
:data:`~aerialftc.systems.ftc_kernel.FOUR_ROTOR_POSITION_GAINS`, stiffer in X and Y, in the
four-rotor one),
tilt of a limited to :data:`MAX_TILT`, n_des = a/|a|, total thrust F = m a·z_B; every thrust of
the relaxed hover is scaled by F/W (the moment balance is linear in T) and the couple added.
U = (ΣT, Σ y_i T_i, Σ x_i T_i, κ Σ s_i T_i) goes to the mixer, which divides by f̂ (3.1).

**The switch** (:func:`ftc_step`, rule stated): while the SMC flies, a rotor whose effectiveness
estimate f̂_i lies below its yaw-held limit 1 − L*_i (:func:`switch_thresholds`, the hover limit
of :func:`aerialftc.systems.feasibility.feasibility_limit`, arm stowed or the scenario's
recovery posture) for :data:`DWELL` seconds hands the flight to the reduced-attitude loop; the
diagonal holding the rotor of the smallest f̂_i / (1 − L*_i) is the weak pair, and where the
flight's table carries the attitude-lost bounds (below) only while both rotors of the other
diagonal, the strong pair, are estimated at or above them: with an adjacent pair faulted the
strong pair is faulted too and the switch cannot help (measured, am-hover-fault, neural FDD,
pair 1+4 losing 30 %: the estimate put rotor 1 below its threshold and rotor 4 at 0.797, the
switch came 0.6 s in and crashed, where the SMC flies it within 3 mm; with the guard it does;
no other flight of the 204-flight 30-100 % grid, the farm-coverage 20 / 29 % losses, or the
Crazyflies' envelopes moved, and with the reactive arm the neural FDD's two failures within the
limit, rotor 3 at 30 % and pair 1+3 at 20 %, now survive). Back never: a
rotor that lost more than the yaw-held limit allows does not come back in a flight. Until the
switch the output is the SMC's U itself (a copy), so a fault within the yaw-held limit flies
bit for bit as without the switch. Only the estimate triggers it, never the injected fault:
the perfect FDD and the neural one alike. With the neural FDD (``fdd="nn"``) the threshold is
1 − L*_i − :data:`NN_SWITCH_MARGIN`: the estimator's own estimate of a partial loss within the
yaw-held limit can sit below 1 − L*_i (measured: 0.678 for 486 ms on a 29 % loss of rotor 4 in
farm-coverage, against rotor 4's 0.6835), and a switch there would change a flight the
sliding-mode controller flies; its total-loss detector's latch (:mod:`aerialftc.fdd.total_loss`:
the lost rotor's estimate at the 1e-3 floor) lies below any threshold. A second rule,
*attitude lost*, fires for both FDDs: the yaw error |ψ − ψ_ref| past :data:`YAW_LOST` or the
tilt past :data:`TILT_LOST` while the rotor j of the smallest ratio is estimated below its
bound (:func:`attitude_lost_bounds`: any reported loss for the perfect FDD, 1 − L*_j +
:data:`YAW_LOST_BAND` for the neural one), the mixer saturates it (its command for the SMC's U
over f̂ leaves [ω_min, ω_max]) and both rotors of the other diagonal are estimated at or above
their bounds (a strong pair the estimate calls healthy: with an adjacent pair faulted the
yaw-free limit is the yaw-held one, and the switch cannot help). It is the symptom of a
sliding-mode controller that is losing the vehicle with a rotor it cannot drive further,
which the estimate alone does not show in two cases: (1) the neural estimator cannot resolve
LARGE_AM's losses of 31-35 %: its estimates sit at 0.67-0.70, within 0.02 of the limits, so it
neither crosses the threshold nor latches the detector (trained from 34 %) for seconds, and the
SMC flies on saturated while the yaw error grows (measured, am-hover-fault, nn: the largest yaw
error of a loss within the limit, 0-30 % and every rotor, 9.0° at rotor 2's 30 %, its limit
30.3 %; beyond it 12° is passed 0.5-0.9 s after the onset, with 10-14° of tilt and 0.1-0.3 m
of sink still recoverable); (2) the Crazyflies' six-DoF SMC (table 7.2 / 7.3 gains, tuned in
the firmware structure) diverges on losses far within the yaw-held limit (CRAZYFLIE from 5 %,
CRAZYFLIE_AM from 5.5 %: tilt past 80° 0.4 s after the onset), where the four-rotor hover of
a small loss, near the yaw-held hover with a slow spin, holds. So a fault within the yaw-held
limit flies bit for bit as without the switch unless the SMC is losing the vehicle (measured:
LARGE_AM's losses of 0-30 % on every rotor and pair, perfect FDD: no switch). The bounds ride
in ``thr[4:8]`` (no elements: the rule off, :func:`design_table`'s default).

Measured (``study envelope cf-relaxed-hover`` and ``cfam-relaxed-hover --diagonal-pairs``:
CRAZYFLIE under AISMC_ph of table7.2, CRAZYFLIE_AM under AISMC_p of table7.3, six-DoF
structure, 1 m hover, perfect FDD, a speed loss at 9 s, fast engine, every rotor and diagonal
pair from 2 %; the Drake diagram agrees to 2e-11 in CRAZYFLIE's pose over a 30 s flight): the
largest loss survived, every smaller one survived too, is 45.5 % for CRAZYFLIE's rotors and
47 % for its pairs (yaw-free limit 48.2 %), 13.5 % (rotors 1, 4, pairs; limit 13.8 %) and
14.5 % (rotors 2, 3; limit 14.9 %) for CRAZYFLIE_AM. What bounds it: the fault's transient
through the 70-95 ms rotor lag (the damaged rotor's partner takes 0.1-0.2 s to come down, the
vehicle sinks 0.4-0.6 m/s) against the thrust margin left, 2(T_max(1 + f̂²) − W/2), 2.7 % of
the weight at 45 %. CRAZYFLIE flies AISMC_ph: under AISMC_p its sign switching holds the
hover in a ±6° tilt limit cycle (8.8° peak before any fault), and a fault in the cycle's wrong
phase tilted the vehicle 27° (rotor 2 then survived only to 44.5 %, and rotors 2, 3 and pair
1 + 3 failed at 20 %, within the yaw-held limit). CRAZYFLIE_AM's pose differs between the
engines by 1e-2 to 6e-2 after a few seconds: AISMC_p's sign function turns the ~1e-20 by
which the two round X's sliding surface at the first control instant into θ_d = ±1.03e-3 rad
(the pose still agrees to 1e-12 there), a difference the discontinuous law keeps.

Ports of :class:`ReducedAttitudeFtc`: inputs ``state`` (21), ``reference`` (12),
``effectiveness_estimate`` (4), ``control`` (4, the primary controller's U); outputs ``control``
(4: the SMC's U before the switch, the reduced-attitude U after) and ``ftc_state``
(:data:`FTC_STATE_NAMES`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from aerialftc.systems.ftc_kernel import (
    ESTIMATE_SLICE,
    FTC_STATE_NAMES,
    FTC_STATE_SIZE,
    U_SLICE,
    ftc_update,
    initial_ftc_state,
    landing_parameters,
    pack_parameters,
)
from aerialftc.vehicles import ROTOR_SPIN, RPM_TO_RAD_S, Vehicle

MIN_SPIN = 8.0  # rad/s, the least relaxed-hover spin the one-input attitude loop is designed at
# the neural FDD's switch threshold lies this far below the yaw-held limit's 1 − L*_i: its
# estimator's lowest estimates of partial losses within the limit were 0.678 on a 29 % loss of
# rotor 4 (limit 0.6835, threshold 0.6685) and 0.696 for rotors 2 and 3 (limit 0.697, threshold
# 0.682); measured (study envelope am-hover-fault, nn, 0-100 %): with only the detector's latch
# switching the diagonal pairs crashed at 35-50 %, with a margin of 0.03 pair 1+3 at 35-50 %
# and the single rotors from 35 %; with 0.015 pair 1+3 fails at 45 % only, pair 2+4 never,
# single rotors from 35-40 % (their estimate falls below the threshold too late, the detector
# latches from 50 %)
NN_SWITCH_MARGIN = 0.015
YAW_LOST_BAND = 0.15  # nn: the rotor's estimate this far above 1 − L*_i at most (a loss ≥ 15 %)
PERFECT_LOST_BOUND = 0.99  # perfect FDD: the rotor's estimate below this (a loss ≥ 1 %)
GRID = 9  # equilibria tabulated over δ per diagonal
# LQR weights on (p, q [rad/s], d_x, d_y [-], u_a [N]) and on u [N]
LQR_WEIGHTS = (np.array([1.0 / 4.0**2, 1.0 / 4.0**2, 1.0 / 0.05**2, 1.0 / 0.05**2, 0.0]),
               1.0 / 0.5**2)  # fmt: skip
# the four-rotor hover's LQR weights on (p, q [rad/s], d_x, d_y [-], the lagged couples of the
# strong and the weak pair [N]) and its input scale: both couples weighed as 1/(share·k·ω_max²)²;
# the rates' weight 1/s² takes the largest s of RATE_SCALES whose closed loop damps the
# nutation (≈ 17·r̄ rad/s for CRAZYFLIE's I_zz/I_xx, through the rotors' 70-95 ms lag) at least
# NUTATION_DAMPING. Measured (hover-CRAZYFLIE): with LARGE_AM's s = 4 (model damping ratio 0.015
# at r̄ = 7) the nutation grew from r ≈ 7 rad/s in a 30 % loss, with s = 0.3 (0.068 at r̄ = 11)
# from r ≈ 10.6 in a 42 % loss, with a model ζ of 0.095 at r̄ = 10 it grew too (the plant
# damps it ≈ 0.1 less than the model: not found); a lighter input weight (share 0.05, d at
# 1/0.07²) flies the fault's transient with less thrust given to the couples: largest losses
# survived 46/44/45.2/46 % against 45.2/43/44/45.2 % with share 0.1 and d at 1/0.05²
FOUR_ROTOR_WEIGHTS = (np.array([1.0, 1.0, 1.0 / 0.07**2, 1.0 / 0.07**2, 0.0, 0.0]), 0.05)
RATE_SCALES = (0.3, 0.2, 0.15, 0.1, 0.07, 0.05)  # rad/s
NUTATION_DAMPING = 0.15
GAIN_SIZE = 12  # gains per tabulated hover: 5 (two rotors, one input), 2 × 6 (four rotors)
_YAW = np.array([-1.0, 1.0, -1.0, 1.0])  # the yaw row of 2.47 over c_Q


@dataclass(frozen=True)
class RelaxedHover:
    """One relaxed-hover equilibrium: thrusts (N), spin r̄ (rad/s), its LQR gain."""

    diagonal: int  # 0: weak pair rotors 1 + 3, 1: weak pair 2 + 4
    delta: float  # N, weak-pair thrust above T⁰
    thrusts: np.ndarray  # (4,) N, effective thrusts T_i at hover
    spin: float  # rad/s, r̄ (signed, about body +z)
    gain: np.ndarray  # (5,) K on (p, q, d_x, d_y, u_a); four rotors (12,): K (2, 6) by rows
    closed_loop_radius: float  # spectral radius of the discrete closed loop (< 1: stable)


def weak_pair(diagonal: int) -> tuple[int, int]:
    """Rotor indices (0-based) of the weak pair of ``diagonal`` (0: rotors 1, 3; 1: 2, 4)."""
    return (0, 2) if diagonal == 0 else (1, 3)


def strong_pair(diagonal: int) -> tuple[int, int]:
    """Rotor indices (0-based) of the strong pair: (1, 3) for diagonal 0, (0, 2) for 1."""
    return (1, 3) if diagonal == 0 else (0, 2)


def base_thrusts(vehicle: Vehicle, diagonal: int, arm_q=None) -> np.ndarray:
    """T⁰: the hover thrusts (N) with no moment about the centre of mass and the weak pair's
    smaller thrust 0 (the yaw-free line of :mod:`aerialftc.systems.feasibility` at its end)."""
    from aerialftc.systems.feasibility import _thrust_rows, required_wrench

    U = required_wrench(vehicle, arm_q=arm_q)
    A = _thrust_rows(vehicle)[:3]
    T_p = np.linalg.lstsq(A, U[:3], rcond=None)[0]
    n = np.array([1.0, -1.0, 1.0, -1.0]) if diagonal == 0 else -np.array([1.0, -1.0, 1.0, -1.0])
    if not np.allclose(A @ n, 0.0, atol=1e-12):  # n: the line's direction, +1 on the weak pair
        raise ValueError(f"{vehicle.name}: the rotor layout has no yaw-free line ±(1, −1, 1, −1)")
    w = weak_pair(diagonal)
    return T_p - min(T_p[w[0]], T_p[w[1]]) * n


def line_direction(diagonal: int) -> np.ndarray:
    """The yaw-free line's direction in thrusts: +1 on the weak pair, −1 on the strong pair."""
    n = np.full(4, -1.0)
    n[list(weak_pair(diagonal))] = 1.0
    return n


def four_rotor_hover(vehicle: Vehicle, diagonal: int, arm_q=None) -> bool:
    """Whether the relaxed hover of ``diagonal`` needs its weak pair: the strong pair alone
    cannot carry T⁰ (a strong rotor of T⁰ above k·ω_max²; the Crazyflies, whose strong pair
    carries 79 % and 58 % of their weight)."""
    T0 = base_thrusts(vehicle, diagonal, arm_q)
    return bool(T0[list(strong_pair(diagonal))].max() > vehicle.k * vehicle.omega_max**2)


def held_delta(vehicle: Vehicle, diagonal: int, arm_q=None) -> float:
    """δ where the yaw-free line meets the yaw-held hover (Σ s_i T_i = 0, r̄ = 0)."""
    T0 = base_thrusts(vehicle, diagonal, arm_q)
    return float(-(_YAW @ T0) / (_YAW @ line_direction(diagonal)))


def spin_rate(vehicle: Vehicle, thrusts) -> float:
    """r̄ = κ Σ s_i T_i / γ (rad/s): the yaw moment of the thrusts balanced by the body's yaw
    damping γ (:attr:`Vehicle.yaw_drag`)."""
    if not vehicle.yaw_drag > 0:
        raise ValueError(f"{vehicle.name}.yaw_drag must be positive for a relaxed hover")
    return float(vehicle.c_Q / vehicle.k * (_YAW @ np.asarray(thrusts)) / vehicle.yaw_drag)


def attitude_model(vehicle: Vehicle, diagonal: int, thrusts, spin: float, *,
                   weak_input: bool = False):  # fmt: skip
    """(A, B) of the linearised attitude loop about the relaxed hover (module docstring): on
    (p, q, d_x, d_y, u_a) with the strong pair's couple u; with ``weak_input`` on (p, q, d_x,
    d_y, u_a, v_a) with the couples (u, v) of both pairs (the four-rotor hover)."""
    a, b = strong_pair(diagonal)
    pos = vehicle.rotor_positions
    bx, by = pos[a, 1] - pos[b, 1], -(pos[a, 0] - pos[b, 0])
    if weak_input:
        A5, B5 = attitude_model(vehicle, diagonal, thrusts, spin)
        c, e = weak_pair(diagonal)
        A, B = np.zeros((6, 6)), np.zeros((6, 2))
        A[:5, :5], B[:5, :1] = A5, B5
        A[0, 5] = (pos[c, 1] - pos[e, 1]) / vehicle.I_xx  # the weak pair's couple v_a
        A[1, 5] = -(pos[c, 0] - pos[e, 0]) / vehicle.I_yy
        A[5, 5], B[5, 1] = A5[4, 4], B5[4, 0]  # the same rotor lag
        return A, B
    omega = np.sqrt(np.maximum(np.asarray(thrusts, float), 0.0) / vehicle.k)  # RPM
    wbar = -float(ROTOR_SPIN @ omega) * RPM_TO_RAD_S  # 2.45
    Ixx, Iyy, Izz, Ir = vehicle.I_xx, vehicle.I_yy, vehicle.I_zz, vehicle.I_r
    Tc = 0.5 * (vehicle.T_c_up + vehicle.T_c_down)
    A = np.zeros((5, 5))
    A[0, 1] = ((Iyy - Izz) * spin + Ir * wbar) / Ixx
    A[0, 4] = bx / Ixx
    A[1, 0] = ((Izz - Ixx) * spin - Ir * wbar) / Iyy
    A[1, 4] = by / Iyy
    A[2, 1], A[2, 3] = -1.0, spin
    A[3, 0], A[3, 2] = 1.0, -spin
    A[4, 4] = -1.0 / Tc
    B = np.zeros((5, 1))
    B[4, 0] = 1.0 / Tc
    return A, B


def _zero_order_hold(A, B, period: float):
    """(A_d, B_d) of (A, B) with the input held over ``period``."""
    from scipy.linalg import expm

    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = expm(M * period)
    return E[:n, :n], E[:n, n:]


def lqr_gain(A, B, period: float, weights=LQR_WEIGHTS):
    """The discrete LQR gain (m, n) of (A, B) held over ``period`` (zero-order hold), flat,
    with ``weights`` (Q's diagonal, R: a scalar for every input), and the closed loop's
    spectral radius."""
    from pydrake.systems.controllers import DiscreteTimeLinearQuadraticRegulator

    Ad, Bd = _zero_order_hold(A, B, period)
    n = A.shape[0]
    Q, R = np.diag(weights[0]) + 1e-9 * np.eye(n), weights[1] * np.eye(B.shape[1])
    K, _ = DiscreteTimeLinearQuadraticRegulator(Ad, Bd, Q, R)
    radius = float(np.max(np.abs(np.linalg.eigvals(Ad - Bd @ K))))
    return np.asarray(K).reshape(-1), radius


def nutation_damping(A, B, K, period: float) -> float:
    """The damping ratio of the fastest-turning closed-loop pole of (A, B) under the flat gain
    ``K`` held over ``period``: the discrete pole z mapped to ln(z)/period."""
    Ad, Bd = _zero_order_hold(A, B, period)
    z = np.linalg.eigvals(Ad - Bd @ np.reshape(K, (B.shape[1], A.shape[0])))
    lam = np.log(z.astype(complex)) / period
    fast = lam[np.argmax(np.abs(lam.imag))]
    return float(-fast.real / abs(fast))


def relaxed_hover(vehicle: Vehicle, diagonal: int, delta: float = 0.0, *, period: float = 0.002,
                  arm_q=None) -> RelaxedHover:  # fmt: skip
    """The relaxed hover of ``diagonal`` with the weak pair ``delta`` (N) above T⁰; where the
    weak pair must carry (:func:`four_rotor_hover`) its gain is the two-input one (2 × 6,
    :data:`FOUR_ROTOR_WEIGHTS`)."""
    T = base_thrusts(vehicle, diagonal, arm_q) + delta * line_direction(diagonal)
    r = spin_rate(vehicle, T)
    if four_rotor_hover(vehicle, diagonal, arm_q):
        scale = FOUR_ROTOR_WEIGHTS[1] * vehicle.k * vehicle.omega_max**2
        A, B = attitude_model(vehicle, diagonal, T, r, weak_input=True)
        for rate in RATE_SCALES:
            Q = FOUR_ROTOR_WEIGHTS[0] * np.array([1 / rate**2, 1 / rate**2, 1, 1, 1, 1])
            K, radius = lqr_gain(A, B, period, (Q, 1.0 / scale**2))
            if nutation_damping(A, B, K, period) >= NUTATION_DAMPING:
                break
    else:
        K, radius = lqr_gain(*attitude_model(vehicle, diagonal, T, r), period)
    return RelaxedHover(diagonal, float(delta), T, r, K, radius)


def max_delta(vehicle: Vehicle, diagonal: int, arm_q=None) -> float:
    """δ_max: where the spin |r̄| falls to :data:`MIN_SPIN` (0 if it starts below)."""
    T0 = base_thrusts(vehicle, diagonal, arm_q)
    y0 = abs(float(_YAW @ T0))  # |Σ s_i T_i| falls by 4 per unit δ
    return max(0.0, (y0 - MIN_SPIN * vehicle.yaw_drag * vehicle.k / vehicle.c_Q) / 4.0)


@dataclass(frozen=True)
class DesignTable:
    """The arrays :func:`ftc_step` reads: per diagonal T⁰ (2, 4), the δ grid (2, GRID), the
    gains (2, GRID, :data:`GAIN_SIZE`: the two-rotor hover's 5 first, then zeros); the switch
    thresholds (4; then the attitude-lost rule's bounds, 4, in the flights' tables) and the scalar
    parameters (see :func:`pack_parameters`)."""

    base: np.ndarray
    deltas: np.ndarray
    gains: np.ndarray
    thresholds: np.ndarray
    params: np.ndarray


def switch_thresholds(vehicle: Vehicle, arm_q=None, fdd: str = "perfect") -> np.ndarray:
    """1 − L*_i: the effectiveness at each rotor's yaw-held hover limit (the switch fires
    below it); for the neural FDD (``fdd="nn"``) :data:`NN_SWITCH_MARGIN` lower (module
    docstring)."""
    from aerialftc.systems.feasibility import yaw_held_effectiveness

    return yaw_held_effectiveness(vehicle, arm_q) - (NN_SWITCH_MARGIN if fdd == "nn" else 0.0)


def attitude_lost_bounds(vehicle: Vehicle, arm_q=None, fdd: str = "perfect") -> np.ndarray:
    """The estimates (4) below which a rotor may fire the attitude-lost rule (module
    docstring): :data:`PERFECT_LOST_BOUND` for the perfect FDD (a rotor it reports faulted at
    all), 1 − L*_i + :data:`YAW_LOST_BAND` for the neural one (its estimates of healthy rotors
    scatter a few hundredths below 1)."""
    if fdd == "nn":
        return switch_thresholds(vehicle, arm_q) + YAW_LOST_BAND
    return np.full(4, PERFECT_LOST_BOUND)


def design_table(vehicle: Vehicle, period: float, *, arm_q=None,
                 thresholds=None) -> DesignTable:  # fmt: skip
    """Tabulate the relaxed hovers and LQR gains of both diagonals over δ ∈ [0, δ_max]; a
    four-rotor hover (:func:`four_rotor_hover`) over δ from T⁰ to the yaw-held hover
    (:func:`held_delta`, r̄ from its largest to 0: its gain is scheduled on the spin).
    ``thresholds``: the table's (default :func:`switch_thresholds`: 4, the attitude-lost rule
    off; :func:`cached_design_table` appends that rule's bounds)."""
    base, deltas = np.zeros((2, 4)), np.zeros((2, GRID))
    gains = np.zeros((2, GRID, GAIN_SIZE))
    for d in (0, 1):
        base[d] = base_thrusts(vehicle, d, arm_q)
        top = (held_delta(vehicle, d, arm_q) if four_rotor_hover(vehicle, d, arm_q)
               else max_delta(vehicle, d, arm_q))  # fmt: skip
        deltas[d] = np.linspace(0.0, top, GRID)
        for j, delta in enumerate(deltas[d]):
            K = relaxed_hover(vehicle, d, delta, period=period, arm_q=arm_q).gain
            gains[d, j, :K.size] = K
    thr = switch_thresholds(vehicle, arm_q) if thresholds is None else np.asarray(thresholds)
    return DesignTable(base, deltas, gains, thr.astype(float), pack_parameters(vehicle, period))


@functools.lru_cache(maxsize=32)
def cached_design_table(vehicle: Vehicle, period: float, fdd: str = "perfect",
                        arm_q: tuple = ()) -> DesignTable:  # fmt: skip
    """:func:`design_table` of the stowed arm with the switch thresholds of ``fdd`` and of
    the arm posture ``arm_q`` (a scenario's held ``[ftc] arm_posture``; empty: stowed;
    :func:`switch_thresholds`), once per (vehicle, period, fdd, posture) in a process (the fast
    engine's populations and studies build it per flight). The relaxed hovers and LQR gains,
    which depend on neither, are the stowed arm's, tabulated once per (vehicle, period): with a
    held posture the arm is stowed at the switch (:class:`aerialftc.systems.arm_recovery.
    ArmStow`), where the posture's own relaxed hover saturates a strong rotor (DESIGN-NOTES)."""
    table = _stowed_design_table(vehicle, period)
    q = np.asarray(arm_q, dtype=float) if len(arm_q) else None
    thr = np.concatenate([switch_thresholds(vehicle, q, fdd=fdd),
                          attitude_lost_bounds(vehicle, q, fdd)])  # fmt: skip
    return replace(table, thresholds=thr.astype(float))


@functools.lru_cache(maxsize=32)
def _stowed_design_table(vehicle: Vehicle, period: float) -> DesignTable:
    return design_table(vehicle, period)


class ReducedAttitudeFtc(LeafSystem):
    """The switch from the primary controller to the reduced-attitude loop (module docstring).

    ``landing``: :func:`landing_parameters` (default: mode none, the mission's reference held).
    ``fdd``: the FDD whose estimate comes in ("perfect" or "nn"; :func:`switch_thresholds`).
    Input ports: ``state`` (21), ``reference`` (12), ``effectiveness_estimate`` (4),
    ``control`` (4, the primary controller's U). Output ports: ``control`` (4; before the switch
    the ``control`` input itself, a direct feedthrough, so a fault within the yaw-held limit
    flies bit for bit as without this block), ``effectiveness_estimate`` (4, for the mixer: the
    input itself before the switch, the estimate of the switch instant after it — the FDD's
    estimate of a spinning vehicle, out of anything it was trained on, does not reach the
    rotors), ``ftc_state`` (:data:`FTC_STATE_NAMES`).
    """

    def __init__(self, vehicle: Vehicle, *, period: float = 0.002, landing=None,
                 fdd: str = "perfect", arm_q=()):  # fmt: skip
        super().__init__()
        if not vehicle.yaw_drag > 0:
            raise ValueError(f"reduced-attitude FTC needs {vehicle.name}.yaw_drag > 0")
        self._dt = float(period)
        self._table = cached_design_table(vehicle, self._dt, fdd,
                                          tuple(float(q) for q in arm_q))  # fmt: skip
        t = self._table
        landing = landing_parameters() if landing is None else landing
        par = np.concatenate([t.params, landing])
        self._arrays = (t.base, t.deltas, t.gains, t.thresholds, par)
        self._state = self.DeclareVectorInputPort("state", 21)
        self._ref = self.DeclareVectorInputPort("reference", 12)
        self._est = self.DeclareVectorInputPort("effectiveness_estimate", 4)
        self._u = self.DeclareVectorInputPort("control", 4)
        self._xd = self.DeclareDiscreteState(initial_ftc_state())
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)
        xd_ticket = {self.discrete_state_ticket(self._xd)}
        self.DeclareVectorOutputPort(
            "control", 4, self._calc_control,
            prerequisites_of_calc=xd_ticket | {self.input_port_ticket(self._u.get_index())},
        )  # fmt: skip
        self.DeclareVectorOutputPort(
            "effectiveness_estimate", 4, self._calc_estimate,
            prerequisites_of_calc=xd_ticket | {self.input_port_ticket(self._est.get_index())},
        )  # fmt: skip
        self.DeclareVectorOutputPort("ftc_state", FTC_STATE_SIZE, self._calc_state,
                                     prerequisites_of_calc=xd_ticket)  # fmt: skip

    @property
    def table(self) -> DesignTable:
        return self._table

    @staticmethod
    def ftc_state_names() -> tuple[str, ...]:
        return FTC_STATE_NAMES

    def _update(self, context, discrete_state):
        s = context.get_discrete_state(self._xd).get_value()
        new = ftc_update(self._arrays, self._state.Eval(context), self._ref.Eval(context),
                         self._est.Eval(context), self._u.Eval(context), s,
                         context.get_time(), self._dt)  # fmt: skip
        discrete_state.get_mutable_vector(self._xd).SetFromVector(new)

    def _calc_control(self, context, output: BasicVector):
        s = context.get_discrete_state(self._xd).get_value()
        if s[0] < 0.5:
            output.SetFromVector(self._u.Eval(context))
        else:
            output.SetFromVector(s[U_SLICE])

    def _calc_estimate(self, context, output: BasicVector):
        s = context.get_discrete_state(self._xd).get_value()
        if s[0] < 0.5:
            output.SetFromVector(self._est.Eval(context))
        else:
            output.SetFromVector(s[ESTIMATE_SLICE])

    def _calc_state(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(self._xd).get_value())


__all__ = [
    "DesignTable",
    "ReducedAttitudeFtc",
    "RelaxedHover",
    "base_thrusts",
    "design_table",
    "relaxed_hover",
    "spin_rate",
    "switch_thresholds",
    "attitude_lost_bounds",
]
