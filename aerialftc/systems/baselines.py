"""The Crazyflie firmware's controllers as six-DoF baselines, with the ports of the SMC.

Two controllers of the Crazyflie firmware (bitcraze/crazyflie-firmware, ``src/modules/src/
controller``), re-expressed in physical units (N, N·m) and right-handed SO(3) geometry:

* :class:`MellingerController` — :func:`aerialftc.systems.mellinger.mellinger_update`
  (``controller_mellinger.c``; its law, gains and kernels live in :mod:`aerialftc.systems.
  mellinger`, re-exported here);
* :func:`pid_update` / :class:`PidController` — ``controller_pid.c`` with
  ``position_controller_pid.c`` and ``attitude_pid_controller.c``: position P(I) → velocity PI →
  desired roll/pitch (thrust tilt) and thrust; attitude PID → rate PID → moments.

Ports (identical to :class:`aerialftc.systems.controller.SlidingModeController`)
--------------------------------------------------------------------------------
inputs:  ``state`` (21, thesis coordinates, :mod:`aerialftc.frames`), ``reference`` (12).
outputs: ``control`` (4: U1 [N], U2, U3, U4 [N·m], thesis signs: U3 is the moment about −y),
``sliding_surface`` (6: for these baselines the tracking errors e = x − x_d for X, Y, Z, φ, θ, ψ,
with φ_d, θ_d the controller's own desired attitude and ψ − ψ_d wrapped), ``attitude_reference``
(2: φ_d, θ_d, thesis signs) and ``controller_state`` (the whole discrete state; labels from
``controller_state_names()``). One Drake discrete state vector holds the held outputs, the
integrators and the previous errors; a periodic update at ``period`` (500 Hz, the firmware's
``ATTITUDE_RATE``) advances it and the outputs read it (zero-order hold, no direct feedthrough).
Signs, units and the gain conversion are :mod:`aerialftc.systems.mellinger`'s.

Gains: the firmware defaults in physical units (:func:`mellinger_gains_cf2`,
:func:`pid_gains_cf2`) scaled for each vehicle by ``for_vehicle``: force gains × m/m_CF, moment
gains × I/I_CF per axis, kinematic gains unchanged.

PID specifics (``platform_defaults_cf2.h``): position kp 2 s⁻¹ (z: ki 0.5 s⁻²), velocity limit
1.1 m/s (1.0 m/s × the firmware's 1.1 overhead); velocity xy kp 25 °/(m/s), ki 1 °/m → tilt,
limit 20°; velocity z kp 25, ki 15 in units of 1000 PWM → 0.189 N·s/m and 0.114 N/m on the CF,
hover feed-forward m·g (the firmware's thrustBase 36000 ≈ 1.03·m_CF·g), floor 20000/36000 of
hover; attitude kp 6 s⁻¹, ki 3 s⁻² (yaw: 6, 1, kd 0.35), integral limits 20° s (yaw 360° s);
rate kp 250, ki 500, kd 2.5 per °/s (yaw: 120, 16.7, 0) → k/I = 106 s⁻¹, 212 s⁻², 1.06 for roll
and pitch, 10.6 s⁻¹, 1.48 s⁻² for yaw; rate integral limits 33.3° (yaw 166.7°). Position and
velocity integral limits are the firmware's DEFAULT_PID_INTEGRATION_LIMIT 5000. The rate D term
(loop gain 1.06 > 1: a lag-free discrete loop diverges on the raw quotient) goes through the
same first-order filter as the Mellinger's (30 Hz by default). DEFAULT_PID_INTEGRATION_LIMIT =
5000 is from memory of pid.h.

Deviations from the firmware, all deliberate: one loop rate for every stage (the firmware runs
the position loops at 100 Hz); the reference velocity is fed forward into the PID's velocity
setpoint (the newest firmware's position mode drops it); rate limits ``max_rate`` on the PID's
attitude-loop output (the firmware has none); no sensor or setpoint low-pass filters; physical
units, no int16 saturation (the mixer and rotors saturate).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np
from pydrake.systems.framework import LeafSystem

from aerialftc.frames import DOF_NAMES, REF_POS, REF_VEL, pose_errors, rh_euler, wrap_angle
from aerialftc.systems.controller import HeldStateController
from aerialftc.systems.mellinger import (  # (re-exported: the old import path)
    _AXES,
    CF2_INERTIA,
    CF2_MASS,
    CF2_MASS_2025,
    CF2_MASS_THRUST,
    DEFAULT_D_FILTER_HZ,
    MOMENT_UNIT,
    ROLL_PITCH_UNIT,
    THRUST_UNIT,
    YAW_UNIT,
    MellingerGains,
    MellingerState,
    _clamp,
    _control,
    _GainsBase,
    _scaled,
    _unpack,
    attitude_error,
    desired_rotation,
    filtered_difference,
    initial_mellinger_state,
    mellinger_attitude,
    mellinger_attitude_into,
    mellinger_force,
    mellinger_force_into,
    mellinger_gains_cf2,
    mellinger_update,
    pack_mellinger_gains,
    thesis_roll_pitch,
)
from aerialftc.systems.smc import VehicleTerms

DEG = math.pi / 180.0
PID_INTEGRATION_LIMIT = 5000.0  # DEFAULT_PID_INTEGRATION_LIMIT of pid.h


@dataclass(frozen=True, eq=False)
class PidGains(_GainsBase):
    """Gains of :func:`pid_update`, physical units for one vehicle; per-axis (x, y, z).

    x, y of the position and velocity stages act in the yaw-aligned frame, z in the world frame.
    The velocity stage's x, y outputs are tilt angles (rad), its z output thrust (N).
    """

    kp_pos: np.ndarray  # 1/s, position error → velocity setpoint
    ki_pos: np.ndarray  # 1/s², its integral
    i_range_pos: np.ndarray  # m·s
    max_vel: np.ndarray  # m/s, velocity-setpoint limit
    kp_vel: np.ndarray  # x, y: rad·s/m (tilt); z: N·s/m (thrust)
    ki_vel: np.ndarray  # x, y: rad/m; z: N/m
    i_range_vel: np.ndarray  # m
    max_tilt: np.ndarray  # rad, scalar, limit of the desired roll and pitch
    thrust_min: np.ndarray  # N, scalar, floor of U1
    kp_att: np.ndarray  # 1/s, attitude error → body-rate setpoint
    ki_att: np.ndarray  # 1/s²
    kd_att: np.ndarray  # dimensionless (rad/s per rad/s)
    i_range_att: np.ndarray  # rad·s
    max_rate: np.ndarray  # rad/s, body-rate-setpoint limit
    kp_rate: np.ndarray  # N·m·s/rad
    ki_rate: np.ndarray  # N·m/rad
    kd_rate: np.ndarray  # N·m·s²/rad, on the filtered derivative of the rate error
    i_range_rate: np.ndarray  # rad
    d_filter_hz: np.ndarray  # Hz, scalar, cutoff of the rate-derivative filter (inf = none)

    _spec: ClassVar[dict] = {
        "kp_pos": (True, 0.0, True, False),
        "ki_pos": (True, 0.0, False, False),
        "i_range_pos": (True, 0.0, False, True),
        "max_vel": (True, 0.0, True, True),
        "kp_vel": (True, 0.0, True, False),
        "ki_vel": (True, 0.0, False, False),
        "i_range_vel": (True, 0.0, False, True),
        "max_tilt": (False, 0.0, True, False),
        "thrust_min": (False, 0.0, False, False),
        "kp_att": (True, 0.0, True, False),
        "ki_att": (True, 0.0, False, False),
        "kd_att": (True, 0.0, False, False),
        "i_range_att": (True, 0.0, False, True),
        "max_rate": (True, 0.0, True, True),
        "kp_rate": (True, 0.0, True, False),
        "ki_rate": (True, 0.0, False, False),
        "kd_rate": (True, 0.0, False, False),
        "i_range_rate": (True, 0.0, False, True),
        "d_filter_hz": (False, 0.0, True, True),
    }

    def __post_init__(self):
        super().__post_init__()
        if np.any(self.max_tilt >= np.pi / 2):
            raise ValueError(f"PidGains.max_tilt must be below π/2, got {self.max_tilt!r}")

    @classmethod
    def for_vehicle(cls, vehicle) -> PidGains:
        """The firmware defaults (:func:`pid_gains_cf2`) scaled by mass and inertia.

        Thrust gains and the thrust floor × m_vehicle/m_CF, rate-loop gains × I_vehicle/I_CF per
        axis; the kinematic position, velocity-tilt and attitude gains are unchanged.
        """
        return _scaled(pid_gains_cf2(), vehicle, PID_FORCE)


# which fields scale with mass (all axes, or z only) and which with inertia

# which PID fields scale with mass (all axes, or z only) and which with inertia
PID_FORCE = {
    "mass": ("thrust_min",),
    "mass_z": ("kp_vel", "ki_vel"),
    "inertia": ("kp_rate", "ki_rate", "kd_rate"),
}


def pid_gains_cf2() -> PidGains:
    """platform_defaults_cf2.h PID defaults converted to physical units for the CF 2.x itself."""
    per_deg_rate = MOMENT_UNIT / DEG  # N·m per (rad/s) for a gain given per (deg/s)
    return PidGains(
        kp_pos=[2.0, 2.0, 2.0],  # 1/s, PID_POS_{X,Y,Z}_KP
        ki_pos=[0.0, 0.0, 0.5],  # 1/s², PID_POS_{X,Y,Z}_KI
        i_range_pos=[PID_INTEGRATION_LIMIT] * 3,
        max_vel=[1.1, 1.1, 1.1],  # m/s, PID_POS_VEL_*_MAX × 1.1 overhead
        # xy: degrees of tilt per m/s → rad; z: 1000 PWM (thrustScale) per m/s → N
        kp_vel=[25.0 * DEG, 25.0 * DEG, 25.0 * 1000.0 * THRUST_UNIT],
        ki_vel=[1.0 * DEG, 1.0 * DEG, 15.0 * 1000.0 * THRUST_UNIT],
        i_range_vel=[PID_INTEGRATION_LIMIT] * 3,
        max_tilt=20.0 * DEG,  # PID_VEL_ROLL_MAX, PID_VEL_PITCH_MAX
        thrust_min=20000.0 / 36000.0 * CF2_MASS * 9.81,  # THRUST_MIN / THRUST_BASE of hover
        kp_att=[6.0, 6.0, 6.0],  # PID_{ROLL,PITCH,YAW}_KP, (deg/s)/deg
        ki_att=[3.0, 3.0, 1.0],
        kd_att=[0.0, 0.0, 0.35],
        i_range_att=[20.0 * DEG, 20.0 * DEG, 360.0 * DEG],
        max_rate=[2.0 * np.pi, 2.0 * np.pi, np.pi],  # rad/s, chosen (not in the firmware)
        kp_rate=np.array([250.0, 250.0, 120.0]) * per_deg_rate,  # PID_*_RATE_KP
        ki_rate=np.array([500.0, 500.0, 16.7]) * per_deg_rate,  # PID_*_RATE_KI
        kd_rate=np.array([2.5, 2.5, 0.0]) * per_deg_rate,  # PID_*_RATE_KD
        i_range_rate=np.array([33.3, 33.3, 166.7]) * DEG,  # PID_*_RATE_INTEGRATION_LIMIT
        d_filter_hz=DEFAULT_D_FILTER_HZ,
    )


class PidState(NamedTuple):
    """States advanced by :func:`pid_update`; each (..., 3) except ``started`` (...,)."""

    pos_integral: np.ndarray  # m·s (x, y yaw-aligned)
    vel_integral: np.ndarray  # m
    att_integral: np.ndarray  # rad·s
    rate_integral: np.ndarray  # rad
    prev_att_error: np.ndarray  # rad
    prev_rate_error: np.ndarray  # rad/s
    rate_error_derivative: np.ndarray  # rad/s², filtered
    started: np.ndarray


def initial_pid_state(batch_shape=()) -> PidState:
    z = np.zeros(tuple(batch_shape) + (3,))
    return PidState(*(z.copy() for _ in range(7)), np.zeros(batch_shape))


def pid_update(
    gains: PidGains,
    vehicle_terms: VehicleTerms,
    state,
    reference,
    ctrl_state: PidState,
    dt: float,
):
    """One period of the firmware's cascaded PID (controller_pid.c), physical units.

    Stages (x, y in the frame yawed by the current ψ, as position_controller_pid.c):
    v_sp = clamp(v_ref − kp_pos·e_p − ki_pos·∫e_p, ±max_vel);
    e_v = v − v_sp, o = kp_vel·e_v + ki_vel·∫e_v;  θ_d,rh = clamp(−o_x), φ_d = clamp(o_y)
    (±max_tilt), U1 = max(m g − o_z, thrust_min);
    e_Θ = Θ − Θ_d (right-handed ZYX, ψ wrapped), ω_sp = clamp(−kp_att·e_Θ − ki_att·∫e_Θ −
    kd_att·ė_Θ, ±max_rate);  e_ω = ω − ω_sp, τ = −kp_rate·e_ω − ki_rate·∫e_ω − kd_rate·ė_ω
    (ė_ω filtered). Integrators advance first and clamp at their limits, as pid.c.

    Parameters and returns as :func:`mellinger_update` (``gains`` a :class:`PidGains`,
    ``ctrl_state`` a :class:`PidState`); ``errors`` use φ_d, θ_d of the velocity stage.
    """
    g = gains
    state, reference, R, w, mass = _unpack(vehicle_terms, state, reference)
    del R
    r_pos, r_vel = reference[..., REF_POS], reference[..., REF_VEL]
    psi = state[..., 5]
    c, s = np.cos(psi), np.sin(psi)

    def yaw_aligned(vec):
        return np.stack(
            [c * vec[..., 0] + s * vec[..., 1], -s * vec[..., 0] + c * vec[..., 1], vec[..., 2]],
            axis=-1,
        )

    # position → velocity setpoint (with the reference velocity fed forward)
    e_p = yaw_aligned(state[..., 0:3] - r_pos[..., 0:3])
    pos_int = _clamp(ctrl_state.pos_integral + dt * e_p, g.i_range_pos)
    v_sp = _clamp(yaw_aligned(r_vel[..., 0:3]) - g.kp_pos * e_p - g.ki_pos * pos_int, g.max_vel)
    # velocity → tilt and thrust
    e_v = yaw_aligned(state[..., 6:9]) - v_sp
    vel_int = _clamp(ctrl_state.vel_integral + dt * e_v, g.i_range_vel)
    out = g.kp_vel * e_v + g.ki_vel * vel_int
    phi_d = _clamp(out[..., 1], g.max_tilt)  # +y needs negative roll
    theta_d_rh = _clamp(-out[..., 0], g.max_tilt)  # +x needs positive (right-handed) pitch
    thrust = np.maximum(mass[..., 0] * vehicle_terms.gravity - out[..., 2], g.thrust_min)

    # attitude → body-rate setpoint
    euler = rh_euler(state[..., 3:6])
    att_sp = np.stack(np.broadcast_arrays(phi_d, theta_d_rh, r_pos[..., 3]), axis=-1)
    e_att = euler - att_sp
    e_att[..., 2] = wrap_angle(e_att[..., 2])
    att_int = _clamp(ctrl_state.att_integral + dt * e_att, g.i_range_att)
    on = (np.asarray(ctrl_state.started) > 0)[..., None]
    d_att = np.where(on, wrap_angle(e_att - ctrl_state.prev_att_error) / dt, 0.0)
    w_sp = _clamp(-g.kp_att * e_att - g.ki_att * att_int - g.kd_att * d_att, g.max_rate)
    # rate → moments
    e_w = w - w_sp
    rate_int = _clamp(ctrl_state.rate_integral + dt * e_w, g.i_range_rate)
    d_e_w = filtered_difference(
        e_w,
        ctrl_state.prev_rate_error,
        ctrl_state.rate_error_derivative,
        ctrl_state.started,
        dt,
        g.d_filter_hz,
    )
    tau = -g.kp_rate * e_w - g.ki_rate * rate_int - g.kd_rate * d_e_w

    att_d = np.stack([phi_d, -theta_d_rh], axis=-1)  # thesis signs
    new = PidState(
        pos_int,
        vel_int,
        att_int,
        rate_int,
        e_att,
        e_w,
        d_e_w,
        np.ones(np.shape(ctrl_state.started)),
    )
    return _control(thrust, tau), pose_errors(state, reference, att_d), att_d, new


# -- Drake shells --------------------------------------------------------------------------------
_HELD = (("U", ("U1", "U2", "U3", "U4")), ("e", DOF_NAMES), ("att_d", ("roll", "pitch")))


class _BaselineController(HeldStateController):
    """Shared shell: one discrete state = held outputs | controller-state blocks | started."""

    _gains_type: ClassVar[type]
    _state_type: ClassVar[type]
    _initial_started: ClassVar[float]  # the initial state's ``started``

    def __init__(self, vehicle, gains, period):
        LeafSystem.__init__(self)
        self._label = type(self).__name__
        cls = type(self).__name__
        if gains is None:
            gains = self._gains_type.for_vehicle(vehicle)
        if type(gains) is not self._gains_type:
            raise ValueError(
                f"{cls} gains must be {self._gains_type.__name__}, got {type(gains).__name__}"
            )
        if any(getattr(gains, f.name).ndim > 1 for f in dataclasses.fields(gains)):
            raise ValueError(f"{cls} gains must be one gain set (shape (3,) per field)")
        if not (np.isfinite(period) and period > 0):
            raise ValueError(f"period must be positive and finite, got {period!r}")
        self._gains = gains
        self._terms = VehicleTerms.from_vehicle(vehicle)
        self._dt = float(period)

        blocks = list(_HELD) + [(f, _AXES) for f in self._state_type._fields[:-1]]
        blocks.append(("started", ("",)))
        self._lay_out_state(blocks)
        x0 = np.zeros(self._size)
        x0[self._slices["U"]] = [self._terms.mass * self._terms.gravity, 0.0, 0.0, 0.0]  # hover
        x0[self._slices["started"]] = self._initial_started
        self._xd_index = self.DeclareDiscreteState(x0)

        self._declare_ports(surface_block="e")

    def _update(self, context, discrete_state):
        xd = context.get_discrete_state(self._xd_index).value()
        sl = self._slices
        fields = self._state_type._fields
        ctrl = self._state_type(*(xd[sl[f]] for f in fields[:-1]), xd[sl["started"]][0])
        U, e, att_d, new = self._law(
            self._gains,
            self._terms,
            self._state_port.Eval(context),
            self._reference_port.Eval(context),
            ctrl,
            self._dt,
        )
        out = np.empty(self._size)
        out[sl["U"]] = U
        out[sl["e"]] = e
        out[sl["att_d"]] = att_d
        for f in fields:
            out[sl[f]] = getattr(new, f)
        discrete_state.get_mutable_vector(self._xd_index).SetFromVector(out)


class MellingerController(_BaselineController):
    """``MellingerController(vehicle, gains=None, *, period=1/500)``: :func:`mellinger_update`.

    Default gains :meth:`MellingerGains.for_vehicle`. Ports as the module docstring.
    """

    _gains_type = MellingerGains
    _state_type = MellingerState
    _initial_started = 1.0  # the firmware's D term sees (e_ω − 0)/dt on its first step

    def __init__(self, vehicle, gains=None, *, period=1.0 / 500.0):
        super().__init__(vehicle, gains, period)

    @staticmethod
    def _law(*args):
        return mellinger_update(*args)


class PidController(_BaselineController):
    """``PidController(vehicle, gains=None, *, period=1/500)``: :func:`pid_update`.

    Default gains :meth:`PidGains.for_vehicle`. Ports as the module docstring.
    """

    _gains_type = PidGains
    _state_type = PidState
    _initial_started = 0.0  # the first update's derivative terms are 0

    def __init__(self, vehicle, gains=None, *, period=1.0 / 500.0):
        super().__init__(vehicle, gains, period)

    @staticmethod
    def _law(*args):
        return pid_update(*args)


__all__ = [
    "CF2_INERTIA",
    "CF2_MASS",
    "CF2_MASS_2025",
    "CF2_MASS_THRUST",
    "DEFAULT_D_FILTER_HZ",
    "MOMENT_UNIT",
    "ROLL_PITCH_UNIT",
    "THRUST_UNIT",
    "YAW_UNIT",
    "mellinger_attitude_into",
    "mellinger_force_into",
    "pack_mellinger_gains",
    "MellingerController",
    "MellingerGains",
    "MellingerState",
    "PidController",
    "PidGains",
    "PidState",
    "attitude_error",
    "desired_rotation",
    "filtered_difference",
    "initial_mellinger_state",
    "initial_pid_state",
    "mellinger_attitude",
    "mellinger_force",
    "mellinger_gains_cf2",
    "mellinger_update",
    "pid_gains_cf2",
    "pid_update",
    "thesis_roll_pitch",
]
