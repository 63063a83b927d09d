"""The Crazyflie firmware's Mellinger controller (``controller_mellinger.c``): gains and kernels.

Mellinger & Kumar (ICRA 2011) with the firmware's integral terms and angular-velocity D term,
re-expressed in physical units (N, N·m) and right-handed SO(3) geometry: position PID → desired
force vector F_des → thrust F_des·z_B and desired rotation R_d from z_d = F_des/|F_des| and the
yaw reference → attitude error on SO(3) → PD (+I) moments. Two halves, each a kernel on one
vehicle with a batched numpy side: :func:`mellinger_force_into` / :func:`mellinger_force` (the
position law) and :func:`mellinger_attitude_into` / :func:`mellinger_attitude` (the attitude
law); :func:`mellinger_update` is the whole law in physical units (the six-DoF baseline
:class:`aerialftc.systems.baselines.MellingerController`), and the Crazyflie firmware structure
(:mod:`aerialftc.systems.crazyflie`) calls the two kernels in the firmware's command units.

Signs
-----
Internally everything is right-handed (Drake / firmware-physical): R = ^E R_B (2.11, which
:func:`aerialftc.frames.rotation_body_to_world` builds from thesis angles), body rates
ω = (p, q_rh, r) with q_rh = −q_thesis, moments τ = (τ_x, τ_y, τ_z). At the boundary the outputs
become the thesis's: U2 = τ_x, U3 = −τ_y, U4 = τ_z, θ_d,thesis = −θ_d,rh.

Gains: firmware defaults → physical units → each vehicle
--------------------------------------------------------
Firmware constants used (Crazyflie 2.x, ``platform_defaults_cf2.h``, ``controller_mellinger.c``,
``power_distribution_quadrotor.c``): mass m_CF = 0.027 kg (CF_MASS of every release up to
2025.02, the firmware the default gains were tuned with and the thesis flew; 2025.09 and later
say 0.029, :data:`CF2_MASS_2025`), ``massThrust`` = 132000 PWM per newton of *total* thrust,
arm length 0.046 m (so a moment arm l = 0.046/√2 per axis), ``THRUST2TORQUE`` κ_τ = 0.005964552
m, inertia I_CF = diag(1.657e-5, 1.666e-5, 2.926e-5) kg·m² (Förster's identification, the usual
CF 2.x value). The legacy power distribution adds ∓roll/2, ±pitch/2, ±yaw to each motor's PWM,
and the firmware's own thrust model (the one ``massThrust`` encodes) is linear,
f_motor = PWM/(4·132000):

* a roll/pitch command unit is κ_rp = l/(2·massThrust) = 1.232e-7 N·m;
* a yaw command unit is κ_y = κ_τ/massThrust = 4.519e-8 N·m;
* a PID thrust unit (``control->thrust``, PWM per motor) is 1/massThrust N of total thrust.

The physical CF gain G_CF = (firmware gain) × (unit conversion): :func:`mellinger_gains_cf2`.
:meth:`MellingerGains.for_vehicle` then scales them for another vehicle, an option the firmware
does not have (its gains are the same numbers on every airframe; only its ``mass`` parameter
changes): G_vehicle = G_CF × (m_vehicle/m_ref) for kp, kd, ki (position → F = m·a, so the
closed-loop accelerations, natural frequencies and damping ratios are the CF's; m_ref
``reference_mass``, default :data:`CF2_MASS`) and G_vehicle = G_CF × (I_vehicle/I_CF) per axis
for the moment gains (θ̈ = τ/I, same natural frequency and damping as the firmware on its own
CF). The six-DoF baseline uses the scaled gains; the firmware structure of Ch 7 the firmware's.

Mellinger specifics. The firmware's eR is vee(R_dᵀR − RᵀR_d) *without* the ½ (the "slow
version" comment in ``controller_mellinger.c``); here e_R = ½·vee(R_dᵀR − RᵀR_d), so the
physical k_R is 2·kR_fw·κ. Per unit inertia on the CF: k_R/I = 1038 s⁻², k_ω/I = 148 s⁻¹
(ω_n ≈ 32 rad/s, ζ ≈ 2.3; with the kd_omega_rp term below, which adds 1.48·I of effective
inertia, ω_n ≈ 20 rad/s, ζ ≈ 1.5) for roll/pitch; 185 s⁻² and 18.5 s⁻¹ (ω_n ≈ 13.6 rad/s, ζ ≈ 0.68)
for yaw. Position gains per unit mass: kp/m = 14.8 s⁻², kd/m = 7.4 s⁻¹ (ω_n ≈ 3.85 rad/s,
ζ ≈ 0.96) in x, y and 46.3 s⁻², 14.8 s⁻¹ (ω_n ≈ 6.8 rad/s, ζ ≈ 1.09) in z; ki = 0.05 N/(m·s)
in x, y and z (every release from 2018.10 to 2026.08). The firmware's angular-acceleration term
``kd_omega_rp`` = 200 is 1.48·I_xx N·m·s²/rad. Its loop gain (1.48) exceeds 1, so the
firmware's raw difference quotient makes a lag-free discrete loop diverge (the firmware relies
on motor lag); the derivative here goes through a first-order filter (``d_filter_hz``, 30 Hz by
default, not in the firmware; ``inf`` restores the raw quotient).
``for_vehicle(..., kd_omega_rp=False)`` drops the term. Like the firmware, the Mellinger law
has no tilt limit: a 1 m position step (kp/m = 14.8 s⁻²) tilts the vehicle by about 41°; the
firmware is normally fed smooth trajectories.

As the firmware (checked against ``controller_mellinger.c`` of 2022.09 and 2026.08 compiled
unchanged, tests/systems/test_baselines.py): integrators advance first and are used in the same
step; while the thrust F·z_B ≤ 0 the moments are 0 *and* all six integrals (∫e_p, ∫e_R) are
reset to 0 (``controllerMellingerReset``); the D term's previous rate error starts at 0, so the
first step sees the jump (e_ω − 0)/dt (the state's ``started`` is 1 from the start; 0 gives a
zero D term on the first step instead).

Uncertain constants: the CF 2.x inertia (identified values, not in the firmware) and the linear
PWM→thrust model (the firmware's own, via massThrust). Moment gains scale with the quadrotor
body inertia only (Vehicle.I_xx, …; the arm's inertia is not added), force gains with the total
mass.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from aerialftc.frames import (
    BODY_RATE,
    PITCH_SIGN,
    pose_errors,
    rotation_body_to_world,
)
from aerialftc.jit import batch_rows, loop_njit, njit, vectorize
from aerialftc.systems.smc import VehicleTerms

# -- Crazyflie 2.x firmware constants (see the module docstring) --------------------------------
CF2_MASS = 0.027  # kg, CF_MASS up to release 2025.02 (the default gains were tuned with it)
CF2_MASS_2025 = 0.029  # kg, CF_MASS from release 2025.09 (firmware commit 0555cb12)
CF2_INERTIA = np.array([1.657e-5, 1.666e-5, 2.926e-5])  # kg·m², CF 2.x (Förster 2015)
CF2_MASS_THRUST = 132000.0  # PWM per N of total thrust, controller_mellinger.c massThrust
CF2_ARM_LENGTH = 0.046  # m, ARM_LENGTH, platform_defaults_cf2.h
CF2_THRUST2TORQUE = 0.005964552  # m, THRUST2TORQUE, platform_defaults_cf2.h
ROLL_PITCH_UNIT = CF2_ARM_LENGTH / math.sqrt(2.0) / (2.0 * CF2_MASS_THRUST)  # N·m per unit
YAW_UNIT = CF2_THRUST2TORQUE / CF2_MASS_THRUST  # N·m per unit
MOMENT_UNIT = np.array([ROLL_PITCH_UNIT, ROLL_PITCH_UNIT, YAW_UNIT])
THRUST_UNIT = 1.0 / CF2_MASS_THRUST  # N of total thrust per PWM unit (control->thrust)
DEFAULT_D_FILTER_HZ = 30.0  # Hz, first-order filter on rate derivative terms (not in firmware)
_MIN_NORM = 1e-9
_AXES = ("x", "y", "z")


# -- validated gain dataclasses (shared with the PID's, aerialftc.systems.baselines) -------------
def _validate(obj, spec):
    """Coerce every field to a read-only float array and check shape and bounds (ValueError)."""
    cls = type(obj).__name__
    for f in dataclasses.fields(obj):
        vector, lower, strict, may_be_inf = spec[f.name]
        value = np.array(getattr(obj, f.name), dtype=float)
        if vector and (value.ndim == 0 or value.shape[-1] != 3):
            raise ValueError(f"{cls}.{f.name} must have 3 entries (x, y, z), got {value.shape}")
        bad = np.isnan(value) | np.isneginf(value)
        if not may_be_inf:
            bad |= np.isposinf(value)
        bad |= (value <= lower) if strict else (value < lower)
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            where = f"[{_AXES[i % 3]}]" if vector and value.ndim == 1 else ""
            rng = f"{'>' if strict else '≥'} {lower:g}" + ("" if may_be_inf else " and finite")
            raise ValueError(f"{cls}.{f.name}{where} = {float(value.flat[i])!r} must be {rng}")
        value.setflags(write=False)
        object.__setattr__(obj, f.name, value)


class _GainsBase:
    _spec: ClassVar[dict]

    def __post_init__(self):
        _validate(self, self._spec)

    def replace(self, **changes):
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name).tolist() for f in dataclasses.fields(self)}


@dataclass(frozen=True, eq=False)
class MellingerGains(_GainsBase):
    """Gains of :func:`mellinger_update`, physical units for one vehicle; per-axis (x, y, z).

    Every vector field has shape (..., 3); a leading batch axis gives one gain set per row.
    """

    kp: np.ndarray  # N/m, position error → force
    kd: np.ndarray  # N·s/m, velocity error → force
    ki: np.ndarray  # N/(m·s), position-error integral → force
    i_range: np.ndarray  # m·s, limit of the position-error integral
    kR: np.ndarray  # N·m/rad, attitude error e_R (with the ½) → moment
    kw: np.ndarray  # N·m·s/rad, angular-velocity error → moment
    ki_m: np.ndarray  # N·m/(rad·s), ∫e_R → moment
    i_range_m: np.ndarray  # rad·s, limit of ∫e_R
    kd_omega: np.ndarray  # N·m·s²/rad, filtered d/dt of the angular-velocity error → moment
    d_filter_hz: np.ndarray  # Hz, scalar, cutoff of that derivative's filter (inf = none)

    _spec: ClassVar[dict] = {
        "kp": (True, 0.0, True, False),
        "kd": (True, 0.0, True, False),
        "ki": (True, 0.0, False, False),
        "i_range": (True, 0.0, False, True),
        "kR": (True, 0.0, True, False),
        "kw": (True, 0.0, True, False),
        "ki_m": (True, 0.0, False, False),
        "i_range_m": (True, 0.0, False, True),
        "kd_omega": (True, 0.0, False, False),
        "d_filter_hz": (False, 0.0, True, True),
    }

    @classmethod
    def for_vehicle(cls, vehicle, *, kd_omega_rp: bool = True,
                    reference_mass: float = CF2_MASS) -> MellingerGains:  # fmt: skip
        """The firmware defaults (:func:`mellinger_gains_cf2`) scaled by mass and inertia.

        kp, kd, ki × m_vehicle/``reference_mass`` (total mass; default :data:`CF2_MASS`, the
        firmware's CF_MASS up to 2025.02; :data:`CF2_MASS_2025` that of 2025.09 on), moment
        gains × I_vehicle/I_CF per axis: an option of this project (the six-DoF baseline's
        default); the firmware itself flies :func:`mellinger_gains_cf2`'s numbers on every
        airframe. ``kd_omega_rp=False`` drops the firmware's angular-acceleration D term.
        """
        if not (math.isfinite(reference_mass) and reference_mass > 0):
            raise ValueError(f"reference_mass must be positive and finite, got {reference_mass!r}")
        return _scaled(mellinger_gains_cf2(kd_omega_rp=kd_omega_rp), vehicle, MELLINGER_FORCE,
                       reference_mass)  # fmt: skip


# which fields scale with mass (all axes, or z only) and which with inertia
MELLINGER_FORCE = {
    "mass": ("kp", "kd", "ki"),
    "mass_z": (),
    "inertia": ("kR", "kw", "ki_m", "kd_omega"),
}


def _scaled(cf_gains, vehicle, which, reference_mass=CF2_MASS):
    mass_ratio = vehicle.mass / reference_mass
    inertia_ratio = np.array([vehicle.I_xx, vehicle.I_yy, vehicle.I_zz]) / CF2_INERTIA
    z_only = np.array([1.0, 1.0, mass_ratio])
    changes = {n: getattr(cf_gains, n) * mass_ratio for n in which["mass"]}
    changes |= {n: getattr(cf_gains, n) * z_only for n in which["mass_z"]}
    changes |= {n: getattr(cf_gains, n) * inertia_ratio for n in which["inertia"]}
    return cf_gains.replace(**changes)


def mellinger_gains_cf2(*, kd_omega_rp: bool = True) -> MellingerGains:
    """controller_mellinger.c defaults converted to physical units for the CF 2.x itself."""
    return MellingerGains(
        kp=[0.4, 0.4, 1.25],  # N/m, kp_xy, kp_z (already newtons: F = m a + kp e)
        kd=[0.2, 0.2, 0.4],  # N·s/m, kd_xy, kd_z
        ki=[0.05, 0.05, 0.05],  # N/(m·s), ki_xy, ki_z
        i_range=[2.0, 2.0, 0.4],  # m·s, i_range_xy, i_range_z
        # the firmware's eR lacks the ½: physical gain per our e_R is 2·k_fw·(N·m per unit)
        kR=2.0 * np.array([70000.0, 70000.0, 60000.0]) * MOMENT_UNIT,  # kR_xy, kR_z
        kw=np.array([20000.0, 20000.0, 12000.0]) * MOMENT_UNIT,  # kw_xy, kw_z
        ki_m=2.0 * np.array([0.0, 0.0, 500.0]) * MOMENT_UNIT,  # ki_m_xy, ki_m_z
        i_range_m=np.array([1.0, 1.0, 1500.0]) / 2.0,  # rad·s, i_range_m_xy, i_range_m_z
        kd_omega=(200.0 if kd_omega_rp else 0.0) * np.array([1.0, 1.0, 0.0]) * MOMENT_UNIT,
        d_filter_hz=DEFAULT_D_FILTER_HZ,
    )


# -- controller states ---------------------------------------------------------------------------
class MellingerState(NamedTuple):
    """States advanced by :func:`mellinger_update`; each (..., 3) except ``started`` (...,)."""

    pos_integral: np.ndarray  # ∫(p − p_d) dt, m·s, clamped to ±i_range
    att_integral: np.ndarray  # ∫e_R dt, rad·s, clamped to ±i_range_m
    prev_rate_error: np.ndarray  # e_ω at the previous step, rad/s
    rate_error_derivative: np.ndarray  # filtered d e_ω/dt, rad/s²
    started: np.ndarray  # 1: the D term differences e_ω against prev_rate_error (the firmware
    # from its first step, prev 0); 0 on a first update gives a zero D term; 1 after any update


def initial_mellinger_state(batch_shape=(), *, started: float = 1.0) -> MellingerState:
    """The firmware's initial state: integrals and the previous rate error 0, ``started`` 1 (its
    D term differences against that 0 on the first step); ``started=0`` gives a zero first D."""
    z = np.zeros(tuple(batch_shape) + (3,))
    return MellingerState(z, z.copy(), z.copy(), z.copy(), np.full(batch_shape, float(started)))


# -- building blocks (kernels on one vehicle, numpy wrappers batched) ---------------------------
@loop_njit
def desired_rotation_into(force, yaw, R_d):
    """R_d = [x_d y_d z_d] with z_d = F/|F| (ẑ for |F| ≤ 1e-9) and x_d in the plane of z_d and
    (cos ψ, sin ψ, 0) (kernel; ``R_d`` (3, 3))."""
    norm = np.sqrt(force[0] * force[0] + force[1] * force[1] + force[2] * force[2])
    if norm > _MIN_NORM:
        d = max(norm, _MIN_NORM)
        z0, z1, z2 = force[0] / d, force[1] / d, force[2] / d
    else:
        z0, z1, z2 = 0.0, 0.0, 1.0
    c0, c1, c2 = np.cos(yaw), np.sin(yaw), 0.0
    y0, y1, y2 = z1 * c2 - z2 * c1, z2 * c0 - z0 * c2, z0 * c1 - z1 * c0  # z_d × x_c
    ny = max(np.sqrt(y0 * y0 + y1 * y1 + y2 * y2), _MIN_NORM)
    y0, y1, y2 = y0 / ny, y1 / ny, y2 / ny
    R_d[0, 0], R_d[1, 0], R_d[2, 0] = y1 * z2 - y2 * z1, y2 * z0 - y0 * z2, y0 * z1 - y1 * z0
    R_d[0, 1], R_d[1, 1], R_d[2, 1] = y0, y1, y2
    R_d[0, 2], R_d[1, 2], R_d[2, 2] = z0, z1, z2


@loop_njit
def attitude_error_into(R_d, R, e_R):
    """e_R = ½·vee(R_dᵀR − RᵀR_d) on SO(3) (kernel): with E = R_dᵀR, E_ij = col_i(R_d)·col_j(R),
    e_R = ½ (E21 − E12, E02 − E20, E10 − E01)."""
    e21 = R_d[0, 2] * R[0, 1] + R_d[1, 2] * R[1, 1] + R_d[2, 2] * R[2, 1]
    e12 = R_d[0, 1] * R[0, 2] + R_d[1, 1] * R[1, 2] + R_d[2, 1] * R[2, 2]
    e02 = R_d[0, 0] * R[0, 2] + R_d[1, 0] * R[1, 2] + R_d[2, 0] * R[2, 2]
    e20 = R_d[0, 2] * R[0, 0] + R_d[1, 2] * R[1, 0] + R_d[2, 2] * R[2, 0]
    e10 = R_d[0, 1] * R[0, 0] + R_d[1, 1] * R[1, 0] + R_d[2, 1] * R[2, 0]
    e01 = R_d[0, 0] * R[0, 1] + R_d[1, 0] * R[1, 1] + R_d[2, 0] * R[2, 1]
    e_R[0], e_R[1], e_R[2] = 0.5 * (e21 - e12), 0.5 * (e02 - e20), 0.5 * (e10 - e01)


@loop_njit
def thesis_roll_pitch_into(R, out):
    """(φ, θ_thesis) of a rotation ^E R_B (kernel): φ = atan2(R21, R22), θ = asin(R20)."""
    out[0] = np.arctan2(R[2, 1], R[2, 2])
    out[1] = np.arcsin(min(max(R[2, 0], -1.0), 1.0))


@vectorize
def filter_coefficient(cutoff_hz, dt):
    """a = dt·ω_c/(1 + dt·ω_c) of the first-order derivative filter; cutoff inf → 1 (the raw
    difference quotient)."""
    wc_dt = 2.0 * np.pi * cutoff_hz * dt
    return wc_dt / (1.0 + wc_dt) if np.isfinite(wc_dt) else 1.0


@vectorize
def filtered_step(e, e_prev, d_prev, started, a, dt):
    """d_k = d_{k−1} + a·((e_k − e_{k−1})/dt − d_{k−1}); 0 before the first update
    (``started`` ≤ 0)."""
    if started > 0.0:
        return d_prev + a * ((e - e_prev) / dt - d_prev)
    return 0.0


@njit
def _rotation_rows_batch(force, yaw, out):
    for i in range(force.shape[0]):
        desired_rotation_into(force[i], yaw[i, 0], out[i])


@njit
def _attitude_error_batch(R_d, R, out):
    for i in range(R.shape[0]):
        attitude_error_into(R_d[i].reshape((3, 3)), R[i].reshape((3, 3)), out[i])


@njit
def _roll_pitch_batch(R, out):
    for i in range(R.shape[0]):
        thesis_roll_pitch_into(R[i].reshape((3, 3)), out[i])


def _matrix_rows(*mats):
    return [np.asarray(m, dtype=float).reshape(np.shape(m)[:-2] + (9,)) for m in mats]


def attitude_error(R_d, R):
    """e_R = ½·vee(R_dᵀR − RᵀR_d) on SO(3) (Lee et al. 2010; Mellinger & Kumar 2011), (..., 3);
    :func:`attitude_error_into` batched."""
    (a, b), lead = batch_rows(*_matrix_rows(R_d, R), widths=(9, 9))
    out = np.empty((a.shape[0], 3))
    _attitude_error_batch(a, b, out)
    return out.reshape(lead + (3,))


def desired_rotation(force, yaw):
    """R_d with z_d = F/|F| and x_d in the plane of z_d and (cos ψ, sin ψ, 0), (..., 3, 3);
    :func:`desired_rotation_into` batched."""
    (f, y), lead = batch_rows(force, np.asarray(yaw, dtype=float)[..., None], widths=(3, 1))
    out = np.empty((f.shape[0], 3, 3))
    _rotation_rows_batch(f, y, out)
    return out.reshape(lead + (3, 3))


def thesis_roll_pitch(R):
    """(φ, θ_thesis) of a rotation ^E R_B, (..., 2): φ = atan2(R21, R22), θ = asin(R20)."""
    (r,), lead = batch_rows(*_matrix_rows(R), widths=(9,))
    out = np.empty((r.shape[0], 2))
    _roll_pitch_batch(r, out)
    return out.reshape(lead + (2,))


def filtered_difference(e, e_prev, d_prev, started, dt, cutoff_hz):
    """First-order-filtered (e − e_prev)/dt; zero before the first update. Shapes (..., 3).

    d_k = d_{k−1} + a·((e_k − e_{k−1})/dt − d_{k−1}), a = dt·ω_c/(1 + dt·ω_c); cutoff inf → a = 1
    (the firmware's raw difference quotient). :func:`filtered_step` with
    :func:`filter_coefficient`, the ufuncs the Mellinger kernel calls.
    """
    a = filter_coefficient(np.asarray(cutoff_hz, dtype=float), float(dt))
    on = np.asarray(started, dtype=float)
    return filtered_step(e, e_prev, d_prev, on[..., None], np.asarray(a)[..., None], float(dt))


def _clamp(x, limit):
    return np.minimum(np.maximum(x, -limit), limit)


def _unpack(vt, state, reference):
    state = np.asarray(state, dtype=float)
    reference = np.asarray(reference, dtype=float)
    R = rotation_body_to_world(state[..., 3:6])  # ^E R_B, eq 2.11 (right-handed matrix)
    w = state[..., BODY_RATE] * PITCH_SIGN  # right-handed body rates
    mass = np.asarray(vt.mass, dtype=float)[..., None]
    return state, reference, R, w, mass


def _control(thrust, tau):
    """Thesis U = (U1, U2, U3, U4) from thrust and right-handed moments: U3 = −τ_y."""
    U = np.empty(np.broadcast_shapes(np.shape(thrust), tau.shape[:-1]) + (4,))
    U[..., 0] = thrust
    U[..., 1:4] = tau * PITCH_SIGN
    return U


# -- the two control laws ------------------------------------------------------------------------
def mellinger_update(
    gains: MellingerGains,
    vehicle_terms: VehicleTerms,
    state,
    reference,
    ctrl_state: MellingerState,
    dt: float,
):
    """One period of the firmware's Mellinger controller (controller_mellinger.c), physical units.

    Integrators advance first and are used in the same step, as in the firmware.

    F_des = m(a_ref + g ẑ) − kp·e_p − kd·e_v − ki·∫e_p;  T = F_des·z_B, U1 = max(T, 0);
    R_d from z_d = F_des/|F_des| and ψ_ref;  e_R = ½ vee(R_dᵀR − RᵀR_d);
    e_ω = ω − ω_d with ω_d = (0, 0, ψ̇_ref);  τ = −kR·e_R − kw·e_ω − ki_m·∫e_R − kd_omega·ė_ω
    (ė_ω filtered); while T ≤ 0, τ = 0 and ∫e_p, ∫e_R are reset to 0 (the firmware's
    ``controllerMellingerReset``). The kernel is :func:`mellinger_into`.

    Parameters
    ----------
    gains : MellingerGains
    vehicle_terms : VehicleTerms
        Total mass and g (the inertias are already in the gains).
    state : array (..., 21)
        Thesis ``state`` (frames.py).
    reference : array (..., 12)
    ctrl_state : MellingerState
    dt : float
        Control period, s.

    Returns
    -------
    U : (..., 4) U1 [N], U2, U3, U4 [N·m], thesis signs.
    errors : (..., 6) e = x − x_d (X, Y, Z, φ, θ, ψ), φ_d, θ_d from R_d.
    attitude_reference : (..., 2) φ_d, θ_d (thesis signs) of R_d.
    new_state : MellingerState

    Example
    -------
    >>> g = MellingerGains.for_vehicle(LARGE_AM)
    >>> U, e, att, st = mellinger_update(g, VehicleTerms.from_vehicle(LARGE_AM), x, r,
    ...                                  initial_mellinger_state(), 0.002)
    """
    F, A = pack_mellinger_gains(gains)
    state, reference, R, w, mass = _unpack(vehicle_terms, state, reference)
    S = _pack_state(ctrl_state, with_position=True)
    (F, A, m, x, r, R9, w, S), lead = batch_rows(
        F, A, mass, state, reference, R.reshape(R.shape[:-2] + (9,)), w, S,
        widths=(MELLINGER_FORCE_GAINS, MELLINGER_ATTITUDE_GAINS, 1, 21, 12, 9, 3,
                MELLINGER_STATE),
    )  # fmt: skip
    n = x.shape[0]
    S_out, tau, att_d, thrust = np.empty_like(S), np.empty((n, 3)), np.empty((n, 2)), np.empty(n)
    _mellinger_batch(F, A, m, float(vehicle_terms.gravity), x, r, R9, w, S, float(dt), S_out,
                     tau, att_d, thrust)  # fmt: skip
    S_out = S_out.reshape(lead + (MELLINGER_STATE,))
    new = MellingerState(S_out[..., 0:3], S_out[..., 3:6], S_out[..., 6:9], S_out[..., 9:12],
                         S_out[..., 12])  # fmt: skip
    thrust, tau, att_d = thrust.reshape(lead), tau.reshape(lead + (3,)), att_d.reshape(lead + (2,))
    U = _control(np.maximum(thrust, 0.0), tau)
    return U, pose_errors(state, reference, att_d), att_d, new


# Packed Mellinger gains and state for the kernels (rows of (3,) fields, x, y, z):
MELLINGER_FORCE_FIELDS = ("kp", "kd", "ki", "i_range")
MELLINGER_ATTITUDE_FIELDS = ("kR", "kw", "ki_m", "i_range_m", "kd_omega")
MELLINGER_FORCE_GAINS = 12  # kp | kd | ki | i_range
MELLINGER_ATTITUDE_GAINS = 16  # kR | kw | ki_m | i_range_m | kd_omega | d_filter_hz
MELLINGER_ATTITUDE_STATE = 10  # att_integral | prev_rate_error | rate_error_derivative | started
MELLINGER_STATE = 13  # pos_integral | the attitude state: the MellingerState fields in order


def pack_mellinger_gains(gains: MellingerGains):
    """(force gains (..., 12), attitude gains (..., 16)): the packed rows the kernels read."""
    force = np.concatenate([np.asarray(getattr(gains, f)) for f in MELLINGER_FORCE_FIELDS],
                           axis=-1)  # fmt: skip
    att = [np.asarray(getattr(gains, f)) for f in MELLINGER_ATTITUDE_FIELDS]
    lead = np.broadcast_shapes(*(a.shape[:-1] for a in att), np.shape(gains.d_filter_hz))
    att = [np.broadcast_to(a, lead + (3,)) for a in att]
    att.append(np.broadcast_to(np.asarray(gains.d_filter_hz, dtype=float), lead)[..., None])
    return np.ascontiguousarray(force, dtype=float), np.ascontiguousarray(
        np.concatenate(att, axis=-1), dtype=float)  # fmt: skip


@loop_njit
def mellinger_force_into(F, mass, gravity, state, reference, pos_integral, dt, force_out,
                         pos_integral_out):  # fmt: skip
    """The position half of the Mellinger law on one vehicle (kernel; :func:`mellinger_force`):
    F_des = m(a_ref + g ẑ) − kp·e_p − kd·e_v − ki·∫e_p, the integral advanced first and
    clamped to ±i_range. ``F`` packed by :func:`pack_mellinger_gains`."""
    for i in range(3):
        e_p = state[i] - reference[i]
        e_v = state[6 + i] - reference[4 + i]
        lim = F[9 + i]
        p_int = min(max(pos_integral[i] + dt * e_p, -lim), lim)
        pos_integral_out[i] = p_int
        ez = 1.0 if i == 2 else 0.0
        force_out[i] = (mass * (reference[8 + i] + gravity * ez) - F[i] * e_p - F[3 + i] * e_v
                        - F[6 + i] * p_int)  # fmt: skip


@loop_njit
def mellinger_attitude_into(A, R, w, force, yaw, yaw_rate, S, dt, S_out, tau, att_d, work):
    """The attitude half of the Mellinger law on one vehicle (kernel; :func:`mellinger_attitude`).

    ``A`` the packed attitude gains (:func:`pack_mellinger_gains`), ``R`` ^E R_B, ``w`` the
    right-handed body rates, ``force`` the desired force (world), ``S`` / ``S_out`` the packed
    attitude state (∫e_R, e_ω of the last update, filtered ė_ω, started). Writes ``tau``
    (right-handed N·m), ``att_d`` (φ_d, θ_d of R_d, thesis signs); returns the thrust F·z_B,
    negative when z_B points away from F as the firmware's ``current_thrust``. While it is ≤ 0,
    τ = 0 and ∫e_R is reset to 0 (the firmware's ``controllerMellingerReset``, which
    :func:`mellinger_into` completes with ∫e_p). ``work`` ≥ 12 floats.
    """
    thrust = force[0] * R[0, 2] + force[1] * R[1, 2] + force[2] * R[2, 2]
    R_d, e_R = work[0:9].reshape((3, 3)), work[9:12]
    desired_rotation_into(force, yaw, R_d)
    attitude_error_into(R_d, R, e_R)
    a = filter_coefficient(A[15], dt)
    for i in range(3):
        e_w = w[i] - (yaw_rate if i == 2 else 0.0)  # ω_d = (0, 0, ψ̇_d), as the firmware
        lim = A[9 + i]
        att_int = min(max(S[i] + dt * e_R[i], -lim), lim)
        d_e_w = filtered_step(e_w, S[3 + i], S[6 + i], S[9], a, dt)
        t = -A[i] * e_R[i] - A[3 + i] * e_w - A[6 + i] * att_int - A[12 + i] * d_e_w
        tau[i] = t if thrust > 0.0 else 0.0
        S_out[i] = att_int if thrust > 0.0 else 0.0
        S_out[3 + i], S_out[6 + i] = e_w, d_e_w
    S_out[9] = 1.0
    thesis_roll_pitch_into(R_d, att_d)
    return thrust


@loop_njit
def mellinger_into(F, A, mass, gravity, state, reference, R, w, S, dt, S_out, tau, att_d, work):
    """The whole firmware Mellinger on one vehicle (kernel; :func:`mellinger_update`):
    :func:`mellinger_force_into` then :func:`mellinger_attitude_into` on the reference's ψ, ψ̇;
    ``S`` / ``S_out`` the packed state (:data:`MELLINGER_STATE`: ∫e_p, then the attitude
    state). While the thrust is ≤ 0 both integrals are reset to 0, as the firmware's
    ``controllerMellingerReset`` (2018.10 to 2026.08). Returns the thrust F·z_B (may be
    negative). ``work`` ≥ 15 floats."""
    force = work[0:3]
    mellinger_force_into(F, mass, gravity, state, reference, S[0:3], dt, force, S_out[0:3])
    thrust = mellinger_attitude_into(A, R, w, force, reference[3], reference[7], S[3:13], dt,
                                     S_out[3:13], tau, att_d, work[3:15])  # fmt: skip
    if thrust <= 0.0:
        for i in range(3):
            S_out[i] = 0.0
    return thrust


@njit
def _mellinger_batch(F, A, mass, gravity, state, ref, R, w, S, dt, S_out, tau, att_d, thrust):
    work = np.empty(15)
    for i in range(state.shape[0]):
        thrust[i] = mellinger_into(F[i], A[i], mass[i, 0], gravity, state[i], ref[i],
                                   R[i].reshape((3, 3)), w[i], S[i], dt, S_out[i], tau[i],
                                   att_d[i], work)  # fmt: skip


def _pack_state(st: MellingerState, *, with_position: bool):
    """The kernels' packed state rows: [∫e_p |] ∫e_R | e_ω | ė_ω | started."""
    names = MellingerState._fields[:-1] if with_position else MellingerState._fields[1:-1]
    parts = [np.asarray(getattr(st, f), dtype=float) for f in names]
    started = np.asarray(st.started, dtype=float)
    lead = np.broadcast_shapes(*(a.shape[:-1] for a in parts), started.shape)
    return np.concatenate([np.broadcast_to(a, lead + (3,)) for a in parts]
                          + [np.broadcast_to(started, lead)[..., None]], axis=-1)  # fmt: skip


@njit
def _mellinger_force_batch(F, mass, gravity, state, reference, pos_int, dt, force, pos_out):
    for i in range(state.shape[0]):
        mellinger_force_into(F[i], mass[i, 0], gravity, state[i], reference[i], pos_int[i], dt,
                             force[i], pos_out[i])  # fmt: skip


@njit
def _mellinger_attitude_batch(A, R, w, force, yaw, yaw_rate, S, dt, S_out, tau, att_d, thrust):
    work = np.empty(12)
    for i in range(w.shape[0]):
        thrust[i] = mellinger_attitude_into(A[i], R[i].reshape((3, 3)), w[i], force[i], yaw[i, 0],
                                            yaw_rate[i, 0], S[i], dt, S_out[i], tau[i], att_d[i],
                                            work)  # fmt: skip


def mellinger_force(gains: MellingerGains, mass, gravity, state, reference, pos_integral, dt):
    """The position half of the Mellinger law: the desired force vector (N, world frame).

    F_des = m(a_ref + g ẑ) − kp·e_p − kd·e_v − ki·∫e_p, the integral advanced first and clamped
    to ±i_range (:func:`mellinger_force_into`, batched). ``mass`` broadcasts against (..., 1).
    Returns (F_des (..., 3), new ∫e_p).
    """
    F, _ = pack_mellinger_gains(gains)
    mass = np.asarray(mass, dtype=float)
    mass = mass if mass.ndim else mass[None]
    (F, m, x, r, p), lead = batch_rows(F, mass, state, reference, pos_integral,
                                       widths=(MELLINGER_FORCE_GAINS, 1, 21, 12, 3))  # fmt: skip
    force, pos_out = np.empty((x.shape[0], 3)), np.empty((x.shape[0], 3))
    _mellinger_force_batch(F, m, float(gravity), x, r, p, float(dt), force, pos_out)
    return force.reshape(lead + (3,)), pos_out.reshape(lead + (3,))


def mellinger_attitude(gains: MellingerGains, R, w, force, yaw, yaw_rate, ctrl_state, dt):
    """The attitude half of the Mellinger law: thrust and moments for a desired force vector.

    T = F·z_B (negative when z_B points away from F, as the firmware's); R_d from z_d = F/|F|
    and ψ_d; e_R = ½ vee(R_dᵀR − RᵀR_d); e_ω = ω − (0, 0, ψ̇_d);
    τ = −kR·e_R − kw·e_ω − ki_m·∫e_R − kd_omega·ė_ω (ė_ω filtered); while T ≤ 0, τ = 0 and ∫e_R
    is reset to 0. It is what the Crazyflie structure of Fig 7.2 keeps of the firmware's
    Mellinger controller, fed there by the SMC's force (U_TX, U_TY, U_TZ) and ψ_d. The kernel
    is :func:`mellinger_attitude_into`; this is its batched numpy side.

    Parameters
    ----------
    gains : MellingerGains (only kR, kw, ki_m, i_range_m, kd_omega, d_filter_hz are read)
    R : (..., 3, 3) ^E R_B;  w : (..., 3) right-handed body rates (rad/s)
    force : (..., 3) desired force F (N, world frame);  yaw, yaw_rate : ψ_d (rad), ψ̇_d (rad/s)
    ctrl_state : MellingerState (its attitude fields are read; pos_integral is passed through)

    Returns
    -------
    thrust (...,) N (T, not clipped), tau (..., 3) right-handed N·m, att_d (..., 2) φ_d, θ_d of
    R_d (thesis signs), new MellingerState.
    """
    _, A = pack_mellinger_gains(gains)
    st = ctrl_state
    S = _pack_state(st, with_position=False)
    R = np.asarray(R, dtype=float)
    (A, R9, w, F, yw, yr, S), lead = batch_rows(
        A, R.reshape(R.shape[:-2] + (9,)), w, force, np.asarray(yaw, dtype=float)[..., None],
        np.asarray(yaw_rate, dtype=float)[..., None], S,
        widths=(MELLINGER_ATTITUDE_GAINS, 9, 3, 3, 1, 1, MELLINGER_ATTITUDE_STATE),
    )  # fmt: skip
    n = w.shape[0]
    S_out, tau, att_d, thrust = np.empty_like(S), np.empty((n, 3)), np.empty((n, 2)), np.empty(n)
    _mellinger_attitude_batch(A, R9, w, F, yw, yr, S, float(dt), S_out, tau, att_d, thrust)
    S_out = S_out.reshape(lead + (MELLINGER_ATTITUDE_STATE,))
    new = MellingerState(st.pos_integral, S_out[..., 0:3], S_out[..., 3:6], S_out[..., 6:9],
                         S_out[..., 9])  # fmt: skip
    return thrust.reshape(lead), tau.reshape(lead + (3,)), att_d.reshape(lead + (2,)), new


__all__ = [
    "CF2_INERTIA",
    "CF2_MASS",
    "CF2_MASS_2025",
    "CF2_MASS_THRUST",
    "MellingerGains",
    "MellingerState",
    "attitude_error",
    "attitude_error_into",
    "desired_rotation",
    "desired_rotation_into",
    "filter_coefficient",
    "filtered_difference",
    "filtered_step",
    "initial_mellinger_state",
    "mellinger_attitude",
    "mellinger_attitude_into",
    "mellinger_force",
    "mellinger_force_into",
    "mellinger_gains_cf2",
    "mellinger_into",
    "mellinger_update",
    "pack_mellinger_gains",
    "thesis_roll_pitch",
    "thesis_roll_pitch_into",
]
