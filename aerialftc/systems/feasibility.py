"""The actuator limit of a rotor fault: the largest loss for which the rotors can still give the
wrench the flight needs.

The rotors can only give what the mixer (2.47) maps from speeds in [ω_min, ω_max]. A loss L on a
rotor scales its speed (2.48: ω_actual = f_e·ω, f_e = 1 − L), so its thrust k·(f_e·ω)² and
counter torque c_Q·(f_e·ω)² both scale by (1 − L)²: a 30 % speed loss is a 51 % thrust loss.
In effective thrusts T_i = k·(f_e,i·ω_i)² the four rotors give

    U1 = Σ T_i,   U2 = Σ y_i T_i,   U3 = Σ x_i T_i,   U4 = (c_Q/k) Σ s_i T_i,
    T_i ∈ [k f_e,i² ω_min², k f_e,i² ω_max²],   s = (−1, +1, −1, +1)            (2.47)

with (x_i, y_i) the rotor positions of :attr:`aerialftc.vehicles.Vehicle.rotor_positions`.

**The wrench a flight needs.** Steady flight at load factor n = |a + g ẑ| / g (n = 1 in hover)
with the centre of mass C of the whole vehicle (quadrotor plus arm at its posture, 2.19) at
(c_x, c_y) in the body frame: the thrust is U1 = n·m·g along body z, and the rotor forces must
have no moment about C (gravity and the inertial force act at C), so U2 = c_y·U1, U3 = c_x·U1
(c_z drops out: the thrust is parallel to it). Holding yaw adds U4 = 0.

**Feasibility.** Yaw held: four equations in four thrusts, one solution T = A⁻¹U; feasible when
every T_i lies within its bounds. Yaw free (the vehicle may spin, the "relaxed hover"): three
equations, so the solutions are the line T = T_p + s·n (n ∝ (1, −1, 1, −1) for the cross
frame), and feasible when the bounds leave an interval of s. Both are exact, no optimiser.
:func:`feasibility_limit` finds the first loss at which the set stops being feasible (a scan,
then bisection to ``tol``).

Closed form (symmetric quadrotor, C at the centre, one rotor with loss L, ρ = ω_hover/ω_max):

* yaw held: every rotor must carry m·g/4, so the weak one needs ω_hover/(1 − L) ≤ ω_max:
  **L* = 1 − ρ**;
* yaw free: T_1 = T_3 = t, T_2 = T_4 = m·g/2 − t; the weak rotor can drop to t = 0 while its
  neighbours carry m·g/2 ≤ k·ω_max², so L* = 1 when 2ρ² ≤ 1, else **L* = 1 − √(2ρ² − 1)**.

**PWM faults** (``level="pwm"``, the firmware fault of Ch 7.3: a rotor's desired PWM scaled by
1 − L): the rotor can then reach at most ω((1 − L)·PWM_max) through the PWM map (2.86/2.87), so
the PWM loss L acts as the speed effectiveness f = ω((1 − L)·PWM_max)/ω_max on the rotor's
upper bound (:func:`pwm_loss_effectiveness`). With the Crazyflie's quadratic map (hover at 62 %
of PWM_max) the yaw-held hover limit is 1 − PWM(ω_hover)/PWM_max = 37.5 % of PWM, where a speed
loss allows 20.4 %: a 20 % PWM cut takes only 10.2 % off the top speed.

This is a static limit: it says nothing of the transient after the fault, of the attitude
excursion a controller needs to get there, or (yaw free) of the dynamics of a spinning vehicle.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from aerialftc.vehicles import GRAVITY, Vehicle

YAW_MODES = ("held", "free")
_YAW_SIGN = np.array([-1.0, 1.0, -1.0, 1.0])  # the yaw row of 2.47 divided by c_Q


def centre_of_mass(vehicle: Vehicle, arm_q=None) -> np.ndarray:
    """Body-frame centre of mass (m) of quadrotor plus arm at ``arm_q`` (default: stowed)."""
    if vehicle.arm is None:
        if arm_q is not None and len(arm_q):
            raise ValueError(f"arm_q given but {vehicle.name} has no arm")
        return np.zeros(3)
    from aerialftc.systems.reference_model import arm_mass_properties

    arm = vehicle.arm
    q = np.asarray(arm.stowed if arm_q is None else arm_q, dtype=float)
    if q.shape != (arm.n_dof,) or not np.all(np.isfinite(q)):
        raise ValueError(f"arm_q must be {arm.n_dof} finite joint angles, got {q!r}")
    lo, hi = np.asarray(arm.joint_lower), np.asarray(arm.joint_upper)
    if np.any(q < lo - 1e-12) or np.any(q > hi + 1e-12):
        raise ValueError(
            f"arm_q {q.tolist()} is outside the joint limits {list(arm.joint_lower)} .. "
            f"{list(arm.joint_upper)} rad"
        )
    return np.asarray(arm_mass_properties(q, vehicle)[1], dtype=float)


def required_wrench(vehicle: Vehicle, *, load_factor: float = 1.0, arm_q=None) -> np.ndarray:
    """U1..U4 (N, N·m, thesis signs) of steady flight at ``load_factor`` with yaw held.

    U1 = n·m·g, U2 = c_y·U1, U3 = c_x·U1, U4 = 0 (see the module docstring).
    """
    if not (math.isfinite(load_factor) and load_factor > 0):
        raise ValueError(f"load_factor must be positive and finite, got {load_factor!r}")
    c = centre_of_mass(vehicle, arm_q)
    thrust = load_factor * vehicle.mass * GRAVITY
    return np.array([thrust, c[1] * thrust, c[0] * thrust, 0.0])


def load_factors(trajectory, t, *, force=None, mass: float = 1.0) -> np.ndarray:
    """The load factor n = |a + g ẑ − F/m| / g of a reference trajectory
    (:class:`aerialftc.systems.trajectory.Trajectory`) at times ``t``: the thrust the rotors
    must give, in weights. ``force`` (N, world frame, (3,) or one row per time) is an external
    force on the vehicle of ``mass`` (kg), e.g. the wind's mean drag; default none."""
    from aerialftc.frames import REF_ACC

    a = trajectory.reference(np.atleast_1d(np.asarray(t, dtype=float)))[:, REF_ACC][:, :3]
    a[:, 2] += GRAVITY
    if force is not None:
        a = a - np.asarray(force, dtype=float) / mass
    return np.linalg.norm(a, axis=1) / GRAVITY


def peak_load_factor(trajectory, *, step: float = 0.01, start: float | None = None,
                     end: float | None = None) -> float:
    """The largest load factor n = |a + g ẑ| / g along a reference trajectory, sampled every
    ``step`` seconds from ``start`` (default its start) to ``end`` (default its end)."""
    if not step > 0:
        raise ValueError(f"step must be positive, got {step!r}")
    t0 = trajectory.start_time if start is None else max(float(start), trajectory.start_time)
    t1 = trajectory.end_time if end is None else float(end)
    return float(np.max(load_factors(trajectory, np.arange(t0, max(t1, t0) + step, step))))


def _thrust_rows(vehicle: Vehicle) -> np.ndarray:
    """The 4×4 map of effective thrusts T_i to (U1, U2, U3, U4·k/c_Q) — 2.47 in thrusts."""
    p = vehicle.rotor_positions
    return np.vstack([np.ones(4), p[:, 1], p[:, 0], _YAW_SIGN])


def thrust_bounds(vehicle: Vehicle, effectiveness) -> tuple[np.ndarray, np.ndarray]:
    """Bounds (N) of each rotor's effective thrust k·(f_e·ω)² for ω in [ω_min, ω_max]."""
    f = np.asarray(effectiveness, dtype=float)
    if f.shape != (4,) or not np.all(np.isfinite(f) & (f >= 0) & (f <= 1)):
        raise ValueError(f"effectiveness must be four numbers in [0, 1], got {f!r}")
    f2 = f * f
    return vehicle.k * f2 * vehicle.omega_min**2, vehicle.k * f2 * vehicle.omega_max**2


def thrust_solution(vehicle: Vehicle, U, effectiveness, *, yaw: str = "held"):
    """Effective rotor thrusts (4,) realising ``U`` within the rotor limits, or None.

    Yaw held: the one solution of all four rows of 2.47. Yaw free: of the line of solutions of
    rows 1-3 (U4 ignored), the point that leaves the largest margin to the nearest bound.
    """
    if yaw not in YAW_MODES:
        raise ValueError(f"yaw must be one of {', '.join(YAW_MODES)}, got {yaw!r}")
    U = np.asarray(U, dtype=float)
    lo, hi = thrust_bounds(vehicle, effectiveness)
    A = _thrust_rows(vehicle)
    b = np.array([U[0], U[1], U[2], U[3] * vehicle.k / vehicle.c_Q])
    eps = 1e-12 * max(1.0, abs(U[0]))
    if yaw == "held":
        T = np.linalg.solve(A, b)
        return T if np.all(T >= lo - eps) and np.all(T <= hi + eps) else None
    T_p = np.linalg.lstsq(A[:3], b[:3], rcond=None)[0]
    n = np.linalg.svd(A[:3])[2][-1]  # the null direction of rows 1-3
    s_lo, s_hi = -np.inf, np.inf
    for i in range(4):
        if abs(n[i]) < 1e-14:
            if not (lo[i] - eps <= T_p[i] <= hi[i] + eps):
                return None
            continue
        a, c = (lo[i] - T_p[i]) / n[i], (hi[i] - T_p[i]) / n[i]
        s_lo, s_hi = max(s_lo, min(a, c)), min(s_hi, max(a, c))
    if s_lo > s_hi + eps:
        return None
    return T_p + 0.5 * (s_lo + s_hi) * n


LEVELS = ("speed", "pwm")


def pwm_loss_effectiveness(vehicle: Vehicle, loss: float) -> float:
    """The speed effectiveness a PWM loss leaves a rotor: ω((1 − L)·PWM_max)/ω_max through the
    vehicle's PWM map (2.86/2.87), in [0, 1]."""
    from aerialftc.vehicles import pwm_to_speed

    pwm_max = vehicle.pwm_map.pwm_max
    w = pwm_to_speed((1.0 - loss) * pwm_max, *vehicle.pwm_map.quadratic)
    return float(np.clip(w / vehicle.omega_max, 0.0, 1.0))


def _effectiveness(rotors, loss, vehicle=None, level="speed") -> np.ndarray:
    if level not in LEVELS:
        raise ValueError(f"level must be one of {', '.join(LEVELS)}, got {level!r}")
    f_fault = 1.0 - loss if level == "speed" else pwm_loss_effectiveness(vehicle, loss)
    f = np.ones(4)
    for r in rotors:
        f[r - 1] *= f_fault
    return f


def _check_rotors(rotors) -> tuple[int, ...]:
    rotors = tuple(int(r) for r in rotors)
    if not rotors or any(r not in (1, 2, 3, 4) for r in rotors) or len(set(rotors)) != len(rotors):
        raise ValueError(f"rotors must be distinct rotor numbers 1..4, got {rotors!r}")
    return rotors


def is_feasible(vehicle, rotors, loss, *, yaw="held", load_factor=1.0, arm_q=None,
                level="speed") -> bool:
    """Whether the rotors can give the flight's wrench with ``loss`` on every rotor in
    ``rotors`` (a speed loss, eq 2.48, or with ``level="pwm"`` a PWM loss)."""
    if not (0.0 <= loss <= 1.0):
        raise ValueError(f"loss must be in [0, 1], got {loss!r}")
    U = required_wrench(vehicle, load_factor=load_factor, arm_q=arm_q)
    f = _effectiveness(_check_rotors(rotors), loss, vehicle, level)
    return thrust_solution(vehicle, U, f, yaw=yaw) is not None


@dataclass(frozen=True)
class FeasibilityLimit:
    """The limit of one fault set: the largest speed loss L* (eq 2.48) that still leaves a
    rotor-speed solution, and the same as a thrust loss 1 − (1 − L*)²."""

    vehicle: str
    rotors: tuple[int, ...]
    yaw: str
    load_factor: float
    loss: float  # largest feasible loss (speed, or PWM) on each faulted rotor, in [0, 1]; NaN: none
    centre_of_mass: tuple[float, float, float]  # m, body frame
    level: str = "speed"  # what ``loss`` removes: rotor speed (eq 2.48) or the desired PWM

    @property
    def thrust_loss(self) -> float:
        """The loss of the rotor's top thrust (1 − f² of its speed effectiveness f)."""
        if self.level == "pwm":
            from aerialftc.vehicles import vehicle_by_name

            f = pwm_loss_effectiveness(vehicle_by_name(self.vehicle), self.loss)
            return 1.0 - f * f
        return 1.0 - (1.0 - self.loss) ** 2


def feasibility_limit(
    vehicle: Vehicle,
    rotors,
    *,
    yaw: str = "held",
    load_factor: float = 1.0,
    arm_q=None,
    tol: float = 1e-10,
    scan: int = 200,
    level: str = "speed",
) -> FeasibilityLimit:
    """The largest loss L (the same on each rotor of ``rotors``) such that every loss in
    [0, L] leaves a rotor-speed solution in [ω_min, ω_max] for the flight's wrench.

    Parameters
    ----------
    vehicle : Vehicle
    rotors : sequence of int
        The faulted rotors (1..4), all with the same loss.
    yaw : "held" | "free"
        Whether the yaw moment must be zero (U4 = 0) or may be given up.
    load_factor : float
        n = |a + g ẑ| / g of the flight condition (1 = hover).
    arm_q : sequence of float, optional
        Arm joint angles (default: stowed); they set the centre of mass.
    tol : float
        Bisection tolerance on L.
    scan : int
        Grid points in [0, 1] scanned for the first infeasible loss before bisecting (the
        feasible set need not shrink monotonically when ω_min > 0).
    level : "speed" | "pwm"
        What the loss removes: rotor speed (eq 2.48) or the desired PWM (the Ch 7.3 fault).

    Returns
    -------
    FeasibilityLimit
        ``loss`` is NaN when even the fault-free vehicle cannot give the wrench.

    Example
    -------
    >>> from aerialftc.vehicles import CRAZYFLIE
    >>> round(feasibility_limit(CRAZYFLIE, [1]).loss, 4)  # 1 − ω_hover/ω_max
    0.2036
    """
    rotors = _check_rotors(rotors)
    c = tuple(float(x) for x in centre_of_mass(vehicle, arm_q))

    def ok(L):
        return is_feasible(vehicle, rotors, L, yaw=yaw, load_factor=load_factor, arm_q=arm_q,
                           level=level)  # fmt: skip

    def result(L):
        return FeasibilityLimit(vehicle.name, rotors, yaw, float(load_factor), float(L), c,
                                level)  # fmt: skip

    if not ok(0.0):
        return result(math.nan)
    grid = np.linspace(0.0, 1.0, scan + 1)
    good = 0.0
    for L in grid[1:]:
        if not ok(L):
            bad = L
            break
        good = L
    else:
        return result(1.0)
    while bad - good > tol:
        mid = 0.5 * (good + bad)
        good, bad = (mid, bad) if ok(mid) else (good, mid)
    return result(good)


def yaw_held_effectiveness(vehicle: Vehicle, arm_q=None, level: str = "speed") -> np.ndarray:
    """1 − L*_i (4,): the effectiveness at each rotor's yaw-held hover limit L*_i
    (:func:`feasibility_limit` of that rotor alone, the arm at ``arm_q``, default stowed; in the
    Crazyflie structure ``level="pwm"``, the PWM factor its faults and its FDD's estimate scale).
    The reduced-attitude switch's thresholds and the detector's evaluation read it."""
    return np.array([1.0 - feasibility_limit(vehicle, [i], yaw="held", arm_q=arm_q,
                                             level=level).loss for i in range(1, 5)])  # fmt: skip


def weak_rotor_share(vehicle: Vehicle, rotors, arm_q, *, load_factor: float = 1.0) -> float:
    """The largest yaw-held hover thrust (N) of the rotors in ``rotors`` at posture ``arm_q``:
    what the weak rotors must give (the fault-free solution of 2.47)."""
    U = required_wrench(vehicle, load_factor=load_factor, arm_q=arm_q)
    T = np.linalg.solve(_thrust_rows(vehicle), np.array([U[0], U[1], U[2], 0.0]))
    return float(max(T[r - 1] for r in rotors))


def _weak_rotor_shares(vehicle: Vehicle, rotors, Q, load_factor: float) -> np.ndarray:
    """:func:`weak_rotor_share` at each posture of ``Q`` (k, n) inside the joint limits, in
    one batch (the grid of :func:`recovery_posture`)."""
    from aerialftc.systems.reference_model import arm_mass_properties

    c = np.asarray(arm_mass_properties(Q, vehicle)[1], dtype=float)
    thrust = load_factor * vehicle.mass * GRAVITY
    b = np.stack([np.full(len(c), thrust), c[:, 1] * thrust, c[:, 0] * thrust,
                  np.zeros(len(c))])  # fmt: skip
    T = np.linalg.solve(_thrust_rows(vehicle), b)  # (4, k)
    return T[[r - 1 for r in rotors]].max(axis=0)


def recovery_posture(vehicle: Vehicle, rotors, *, load_factor: float = 1.0, grid: int = 41):
    """The arm posture (joint angles within the limits) that moves the centre of mass so that
    the faulted ``rotors`` carry the least thrust in yaw-held steady flight (8.2).

    With yaw held every rotor's thrust is fixed by the wrench: T_i = (U1/4)(1 + y_i c_y / l_f²
    + x_i c_x / l_s²) for the cross frame, so the best posture minimises the largest x_i c_x +
    y_i c_y of the weak rotors over the joint box. A grid of ``grid`` points per joint, then a
    bounded local refinement (L-BFGS-B) from the best grid point.

    Returns
    -------
    q : ndarray (n_dof,)
        The posture.
    limit : FeasibilityLimit
        The yaw-held limit of ``rotors`` at that posture (compare the stowed one).
    """
    from scipy.optimize import minimize

    arm = vehicle.arm
    if arm is None:
        raise ValueError(f"{vehicle.name} has no arm to move")
    rotors = _check_rotors(rotors)
    if not (isinstance(grid, int) and grid >= 2):
        raise ValueError(f"grid must be an integer >= 2, got {grid!r}")
    lo, hi = np.asarray(arm.joint_lower, float), np.asarray(arm.joint_upper, float)
    axes = [np.linspace(a, b, grid) for a, b in zip(lo, hi, strict=True)]
    mesh = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, arm.n_dof)

    def share(q):
        return weak_rotor_share(vehicle, rotors, np.clip(q, lo, hi), load_factor=load_factor)

    best = mesh[int(np.argmin(_weak_rotor_shares(vehicle, rotors, mesh, load_factor)))]
    res = minimize(share, best, method="L-BFGS-B", bounds=list(zip(lo, hi, strict=True)))
    q = np.clip(res.x, lo, hi) if res.fun <= share(best) else best
    return q, feasibility_limit(vehicle, rotors, load_factor=load_factor, arm_q=q)


@functools.lru_cache(maxsize=8)
def recovery_posture_table(vehicle: Vehicle) -> np.ndarray:
    """(16, n) the :func:`recovery_posture` (hover) of every set of weak rotors, row = the set
    as a bit mask (rotor i → bit i − 1); row 0 (no weak rotor) is the stowed posture. Cached
    per vehicle: the table the FDD-triggered arm recovery (:mod:`aerialftc.systems.
    arm_recovery`) reads in both engines. The best posture does not depend on the load factor
    (every thrust of 2.47 scales with U1), so hover's serves the whole flight."""
    if vehicle.arm is None:
        raise ValueError(f"{vehicle.name} has no arm to move")
    table = np.empty((16, vehicle.arm.n_dof))
    table[0] = vehicle.arm.stowed
    for mask in range(1, 16):
        rotors = [r for r in (1, 2, 3, 4) if mask >> (r - 1) & 1]
        table[mask] = recovery_posture(vehicle, rotors)[0]
    table.flags.writeable = False
    return table


__all__ = [
    "FeasibilityLimit",
    "LEVELS",
    "YAW_MODES",
    "centre_of_mass",
    "feasibility_limit",
    "is_feasible",
    "load_factors",
    "peak_load_factor",
    "pwm_loss_effectiveness",
    "recovery_posture",
    "recovery_posture_table",
    "required_wrench",
    "thrust_bounds",
    "thrust_solution",
    "weak_rotor_share",
    "yaw_held_effectiveness",
]
