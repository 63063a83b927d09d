"""Vehicle parameter sets: the Crazyflie (Table 2.3), the Crazyflie aerial manipulator (Table 2.2)
and the larger simulated aerial manipulator (Table 2.4).

Units follow the thesis: rotor speeds in RPM, so the thrust factor ``k`` is in N/RPM² and the
counter-torque factor ``c_Q`` in N·m/RPM². The only place where a rotor speed must be in rad/s is
the gyroscopic torque (eq 2.44), which converts with :data:`RPM_TO_RAD_S`.

Every parameter set is a frozen dataclass validated on construction: a non-positive mass or
inertia, an arm whose lists disagree in length, or a PWM map that is not monotone over the
operating range raises :class:`ValueError` naming the field.

Frames (Crazyflie convention, Fig 2.1): body x forward, y left, z up. Rotor i sits at
(x_i, y_i) = (+l_s, -l_f), (-l_s, -l_f), (-l_s, +l_f), (+l_s, +l_f) for i = 1..4, the positions
that make the rows of the mixer (2.47) the roll moment about +x and the pitch moment about -y
(see :mod:`aerialftc.frames` for the pitch sign).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from aerialftc.jit import vectorize

GRAVITY = 9.81  # m/s², as used throughout the thesis
RPM_TO_RAD_S = 2.0 * math.pi / 60.0
PWM_MAX_16BIT = 65535  # Crazyflie 16-bit PWM duty-cycle register (Ch 2.6.1)

# Spin direction of each rotor about body +z (+1 = counter-clockwise seen from above). Chosen so
# the reaction torques -s_i·c_Q·ω_i² reproduce the yaw row of 2.47 (-c_Q, +c_Q, -c_Q, +c_Q); the
# rotor angular momentum I_r·Σ s_i·ω_i = -I_r·ω̄_r (2.45) then gives the gyroscopic moment 2.44.
ROTOR_SPIN = np.array([1.0, -1.0, 1.0, -1.0])


def _positive(obj, *names):
    for name in names:
        value = getattr(obj, name)
        if not (np.isfinite(value) and value > 0):
            raise ValueError(
                f"{type(obj).__name__}.{name} must be positive and finite, got {value!r}"
            )


@vectorize
def speed_to_pwm(omega, a2, a1, a0):
    """PWM = a2·ω² + a1·ω + a0 for a rotor speed ω (RPM), eq 2.86 (a2 = 0: the linear 2.87)."""
    return (a2 * omega + a1) * omega + a0


@vectorize
def pwm_to_speed(pwm, a2, a1, a0):
    """Rotor speed (RPM) of a PWM duty cycle: the increasing branch of the inverse of 2.86
    (a2 = 0: of 2.87). Below the map's vertex the discriminant is floored at 0."""
    if a2 == 0.0:
        return (pwm - a0) / a1
    disc = max(a1 * a1 - 4.0 * a2 * (a0 - pwm), 0.0)
    return (-a1 + np.sqrt(disc)) / (2.0 * a2)


@dataclass(frozen=True)
class PwmMap:
    """Rotor-speed → PWM duty-cycle map, ``PWM = Σ coeffs[j]·ω^(deg-j)`` (highest power first).

    The quadratic form is eq 2.86 (Crazyflie coreless motors); the linear one is eq 2.87 (ESC and
    brushless motors). ``pwm_max`` is the register ceiling; ω_max is where the map reaches it.
    """

    coeffs: tuple[float, ...]  # PWM per RPM^j, highest power first
    pwm_max: float = PWM_MAX_16BIT  # 16-bit duty-cycle ceiling (Ch 2.6.1)

    def __post_init__(self):
        if len(self.coeffs) not in (2, 3):
            raise ValueError(f"PwmMap.coeffs must be linear or quadratic, got {self.coeffs!r}")
        if not all(np.isfinite(self.coeffs)):
            raise ValueError(f"PwmMap.coeffs must be finite, got {self.coeffs!r}")
        _positive(self, "pwm_max")
        w = self.omega_max
        if not (np.isfinite(w) and w > 0):
            raise ValueError(f"PwmMap.coeffs {self.coeffs!r} never reach pwm_max {self.pwm_max}")

    @property
    def quadratic(self) -> tuple[float, float, float]:
        """(a2, a1, a0) with a2 = 0 for the linear map: the arguments of the kernels."""
        c = tuple(float(x) for x in self.coeffs)
        return c if len(c) == 3 else (0.0, *c)

    def pwm(self, omega):
        """PWM duty cycle for rotor speeds ``omega`` (RPM), eq 2.86 / 2.87."""
        return speed_to_pwm(omega, *self.quadratic)

    def omega(self, pwm):
        """Rotor speed (RPM) for a PWM duty cycle: the increasing branch of the inverse map."""
        return pwm_to_speed(pwm, *self.quadratic)

    @property
    def omega_max(self) -> float:
        """Rotor speed (RPM) at which the map reaches the PWM ceiling."""
        return float(self.omega(self.pwm_max))


@dataclass(frozen=True)
class ArmParams:
    """A planar revolute arm described by DH Table 2.1 (a_i = L_i, d_i = 0, α_i = 0).

    Links are solid cylinders (inertias 2.66–2.67) whose centre of mass is at mid-length. The
    arm base frame O_0 sits at ``base_offset`` (eq 2.68 / 2.69) in the body frame with rotation
    ``R_B0`` (eq 2.72 / 2.73); joint axes are z_0, parallel to every later z_i.
    """

    link_lengths: tuple[float, ...]  # m, L_li
    link_masses: tuple[float, ...]  # kg, m_i
    link_radii: tuple[float, ...]  # m, r_li (the thesis gives none: chosen, see the vehicles)
    base_offset: tuple[float, float, float]  # m, ^B p_0
    R_B0: tuple[tuple[float, ...], ...]  # ^B R_0, columns are the arm base axes in the body frame
    joint_lower: tuple[float, ...]  # rad
    joint_upper: tuple[float, ...]  # rad
    stowed: tuple[float, ...]  # rad, joint angles when the arm is retracted
    servo_kp: tuple[float, ...]  # N·m/rad, joint servo stiffness
    servo_kd: tuple[float, ...]  # N·m·s/rad, joint servo damping

    def __post_init__(self):
        n = len(self.link_lengths)
        for name in (
            "link_masses",
            "link_radii",
            "joint_lower",
            "joint_upper",
            "stowed",
            "servo_kp",
            "servo_kd",
        ):
            if len(getattr(self, name)) != n:
                raise ValueError(f"ArmParams.{name} must have {n} entries (one per link)")
        for name in ("link_lengths", "link_masses", "link_radii", "servo_kp", "servo_kd"):
            values = np.asarray(getattr(self, name), dtype=float)
            if not np.all(np.isfinite(values) & (values > 0)):
                raise ValueError(f"ArmParams.{name} must be positive and finite, got {values!r}")
        R = np.asarray(self.R_B0, dtype=float)
        if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3)) or np.linalg.det(R) < 0:
            raise ValueError("ArmParams.R_B0 must be a 3x3 proper rotation matrix")
        lo, hi, st = (np.asarray(v) for v in (self.joint_lower, self.joint_upper, self.stowed))
        if np.any(lo >= hi):
            raise ValueError("ArmParams.joint_lower must be below joint_upper")
        if np.any(st < lo) or np.any(st > hi):
            raise ValueError("ArmParams.stowed must lie within the joint limits")

    @property
    def n_dof(self) -> int:
        return len(self.link_lengths)

    @property
    def mass(self) -> float:
        return float(sum(self.link_masses))

    def link_inertia(self, i: int) -> np.ndarray:
        """Principal inertia (kg·m²) of link i about its centre of mass in link frame i.

        The cylinder axis is the link's x_i (DH: a_i lies along x_i), so I_x is the axial moment
        m r²/2 and I_y = I_z = m (3r² + L²)/12. The thesis writes the same two expressions (2.66,
        2.67) with its axes named differently; the physics is the same.
        """
        m, r, L = self.link_masses[i], self.link_radii[i], self.link_lengths[i]
        axial = 0.5 * m * r * r
        transverse = m * (3.0 * r * r + L * L) / 12.0
        return np.diag([axial, transverse, transverse])


@dataclass(frozen=True)
class Vehicle:
    """Quadrotor (and optional arm) parameters; see the module docstring for units and frames."""

    name: str
    m_Q: float  # kg, quadrotor mass
    I_xx: float  # kg·m²
    I_yy: float  # kg·m²
    I_zz: float  # kg·m²
    I_r: float  # kg·m², rotor (propeller) inertia
    l_f: float  # m, rotor-centre distance along y
    l_s: float  # m, rotor-centre distance along x
    k: float  # N/RPM², thrust factor (2.32)
    c_Q: float  # N·m/RPM², counter-torque factor (2.42)
    T_c_up: float  # s, rotor time constant, speed increasing (2.88)
    T_c_down: float  # s, rotor time constant, speed decreasing (2.88)
    pwm_map: PwmMap
    arm: ArmParams | None = None
    omega_min: float = 0.0  # RPM, lowest commanded rotor speed
    source: str = ""
    family: str = ""  # the thesis vehicle whose gain tables apply to a variant ("" = itself)
    # N·m·s/rad, the body's yaw damping τ_z = −γ r (Mueller & D'Andrea's linear rotational
    # drag): not in the thesis's model (2.81-2.85), so a plant applies it only where a scenario
    # turns it on ([plant] body_drag, on with [ftc] reduced_attitude); needed for a relaxed
    # hover (aerialftc.systems.reduced_attitude), whose spin it sets: r̄ = κ Σ s_i T_i / γ
    yaw_drag: float = 0.0

    def __post_init__(self):
        if not self.name:
            raise ValueError("Vehicle.name must be a non-empty string")
        _positive(
            self,
            "m_Q",
            "I_xx",
            "I_yy",
            "I_zz",
            "I_r",
            "l_f",
            "l_s",
            "k",
            "c_Q",
            "T_c_up",
            "T_c_down",
        )
        if not (math.isfinite(self.yaw_drag) and self.yaw_drag >= 0):
            raise ValueError(f"Vehicle.yaw_drag must be >= 0 and finite, got {self.yaw_drag!r}")
        if not (0.0 <= self.omega_min < self.omega_max):
            raise ValueError(f"Vehicle.omega_min must be in [0, omega_max), got {self.omega_min}")

    @property
    def gains_vehicle(self) -> str:
        """The name the gain registry knows this vehicle by (its ``family``, else its name)."""
        return self.family or self.name

    @property
    def mass(self) -> float:
        """Total mass (kg): quadrotor plus arm links."""
        return self.m_Q + (self.arm.mass if self.arm else 0.0)

    @property
    def inertia(self) -> np.ndarray:
        """Quadrotor body inertia I_Q (2.26), kg·m²."""
        return np.diag([self.I_xx, self.I_yy, self.I_zz])

    @property
    def omega_max(self) -> float:
        """Highest rotor speed (RPM): where the PWM map hits its ceiling (2.86 / 2.87)."""
        return self.pwm_map.omega_max

    @property
    def hover_omega(self) -> float:
        """Rotor speed (RPM) at which four rotors carry the total weight: sqrt(m g / 4k)."""
        return math.sqrt(self.mass * GRAVITY / (4.0 * self.k))

    @property
    def rotor_positions(self) -> np.ndarray:
        """(4, 3) rotor-centre positions in the body frame, m (cross configuration, 2.39–2.40)."""
        ls, lf = self.l_s, self.l_f
        return np.array([[ls, -lf, 0.0], [-ls, -lf, 0.0], [-ls, lf, 0.0], [ls, lf, 0.0]])

    def replace(self, **changes) -> Vehicle:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


_CF_PWM = PwmMap(coeffs=(0.0001164, -0.3556, 2188.0))  # eq 2.86, PWM vs RPM, Crazyflie
_LARGE_PWM = PwmMap(coeffs=(1.35, 215.9))  # eq 2.87, PWM vs RPM, larger quadrotor (ESC)

CRAZYFLIE = Vehicle(
    name="CRAZYFLIE",
    m_Q=0.03144,  # kg, Table 2.3
    I_xx=1.9e-5,  # kg·m², Table 2.3
    I_yy=2.0e-5,  # kg·m², Table 2.3
    I_zz=3.5e-4,  # kg·m², Table 2.3
    I_r=5.1e-8,  # kg·m², Table 2.3
    l_f=0.032,  # m, Table 2.3
    l_s=0.032,  # m, Table 2.3
    k=1.96e-10,  # N/RPM², Table 2.3
    c_Q=1.55e-12,  # N·m/RPM², Table 2.3
    T_c_up=0.070,  # s, rotor rise time constant, Table 2.3
    T_c_down=0.095,  # s, rotor fall time constant, Table 2.3
    pwm_map=_CF_PWM,
    source="Table 2.3",
    yaw_drag=1.2e-4,  # N·m·s/rad, chosen (no identified value): a two-rotor spin of ~20 rad/s
)

CRAZYFLIE_AM = Vehicle(
    name="CRAZYFLIE_AM",
    m_Q=0.04173,  # kg, Table 2.2
    I_xx=3.6e-5,  # kg·m², Table 2.2
    I_yy=3.7e-5,  # kg·m², Table 2.2
    I_zz=4.8e-4,  # kg·m², Table 2.2
    I_r=5.1e-8,  # kg·m², Table 2.2
    l_f=0.032,  # m, Table 2.2
    l_s=0.032,  # m, Table 2.2
    k=1.98e-10,  # N/RPM², Table 2.2
    c_Q=1.55e-12,  # N·m/RPM², Table 2.2
    T_c_up=0.070,  # s, Table 2.2
    T_c_down=0.095,  # s, Table 2.2
    pwm_map=_CF_PWM,
    arm=ArmParams(
        link_lengths=(0.022,),  # m, L_l1, Table 2.2
        link_masses=(1.43e-3,),  # kg, m_1, Table 2.2
        link_radii=(0.0015,),  # m, chosen: a 3 mm printed rod (the thesis gives no radius)
        base_offset=(0.0, 0.0, 0.012),  # m, L0 chosen: servo horn 12 mm above the body (2.69)
        # eq 2.73; its columns are x_0 = +z_B (up), y_0 = +x_B, z_0 = +y_B: q = 0 points the arm
        # straight up, q = π/2 lays it forward along the body.
        R_B0=((0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (1.0, 0.0, 0.0)),
        joint_lower=(-0.1,),  # rad, chosen: servo range around the two poses
        joint_upper=(math.pi / 2 + 0.1,),  # rad, chosen
        stowed=(math.pi / 2,),  # rad, rest pose: lying forward along the body
        # Servo (CYS S0307) modelled as PD. Link inertia about the joint is m L²/3 = 2.3e-7 kg·m²:
        # kp gives ω_n ≈ 200 rad/s, kd a damping ratio ≈ 0.6 and kd·dt/I ≈ 0.26 at 1 kHz.
        servo_kp=(1.0e-2,),  # N·m/rad, chosen
        servo_kd=(6.0e-5,),  # N·m·s/rad, chosen
    ),
    source="Table 2.2",
    yaw_drag=1.7e-4,  # N·m·s/rad, chosen (no identified value): a two-rotor spin of ~20 rad/s
)

LARGE_AM = Vehicle(
    name="LARGE_AM",
    m_Q=0.727,  # kg, Table 2.4
    I_xx=1.0101e-2,  # kg·m², Table 2.4
    I_yy=1.0107e-2,  # kg·m², Table 2.4
    I_zz=8.2800e-3,  # kg·m², Table 2.4
    I_r=6.010e-7,  # kg·m², Table 2.4
    l_f=0.085,  # m, Table 2.4
    l_s=0.068,  # m, Table 2.4
    k=1.797e-9,  # N/RPM², Table 2.4
    c_Q=9.1004e-11,  # N·m/RPM², Table 2.4
    T_c_up=0.010,  # s, Table 2.4
    T_c_down=0.012,  # s, Table 2.4
    pwm_map=_LARGE_PWM,
    arm=ArmParams(
        link_lengths=(0.06, 0.12),  # m, L_l1, L_l2, Table 2.4
        link_masses=(0.03, 0.06),  # kg, m_1, m_2, Table 2.4
        link_radii=(0.006, 0.006),  # m, chosen: 12 mm diameter tubes (the thesis gives none)
        base_offset=(0.0, 0.0, -0.04),  # m, L0 = 0.04 chosen: shoulder 4 cm below the body (2.68)
        R_B0=((0.0, -1.0, 0.0), (0.0, 0.0, 1.0), (-1.0, 0.0, 0.0)),  # eq 2.72
        # eq 2.72: x_0 = -z_B (down), y_0 = -x_B (back), z_0 = +y_B. q = (0, 0) hangs the arm
        # straight down (the singular, fully extended pose).
        joint_lower=(-0.3, -3.0),  # rad, chosen
        joint_upper=(math.pi / 2 + 0.3, 0.3),  # rad, chosen
        # rad: link 1 pointing back, link 2 folded forward beneath it (tip 7.6 cm below the body)
        stowed=(math.pi / 2, -math.pi + 0.3),
        # PD servo. Link 2 about its joint: m L²/3 = 2.9e-4 kg·m²; kp gives ω_n ≈ 60 rad/s and a
        # gravity sag ≤ 0.04 rad, kd a damping ratio ≈ 0.45 while kd·dt/λ_min(M) < 1 at 1 kHz.
        servo_kp=(2.0, 1.0),  # N·m/rad, chosen
        servo_kd=(0.04, 0.015),  # N·m·s/rad, chosen
    ),
    source="Table 2.4",
    # N·m·s/rad, chosen (the thesis and Table 2.4 have no yaw damping): with rotor 1 lost, the
    # relaxed hover's yaw moment κ·Σ s_i T_i = 0.398 N·m spins the body at r̄ = 19.9 rad/s, the
    # order of the spin rates of Mueller & D'Andrea's hardware flights (ICRA 2014)
    yaw_drag=0.02,
)

# The inertia question (issue 17). Tables 2.2–2.3 give I_zz > I_xx + I_yy, which no rigid body
# has (and I_zz 12–16× the published Crazyflie 2.x values). These variants keep everything else
# of the tables and take a physically consistent inertia; the gain tables of their family apply.
CRAZYFLIE_F2015 = dataclasses.replace(
    CRAZYFLIE,
    name="CRAZYFLIE_F2015",
    I_xx=1.66e-5,  # kg·m², Förster 2015 (ETH, Crazyflie 2.0 system identification)
    I_yy=1.67e-5,  # kg·m², Förster 2015
    I_zz=2.93e-5,  # kg·m², Förster 2015
    family="CRAZYFLIE",
    source="Table 2.3 with the inertia of Förster (2015)",
)
CRAZYFLIE_AM_F2015 = dataclasses.replace(
    CRAZYFLIE_AM,
    name="CRAZYFLIE_AM_F2015",
    # I_xx, I_yy of Table 2.2 (identified from the roll and pitch fits, Ch 2.6.3); I_zz from
    # Förster's flat-body ratio I_zz / (I_xx + I_yy) = 2.93 / 3.33 = 0.880: 0.880 × 7.3e-5
    I_zz=6.42e-5,  # kg·m²
    family="CRAZYFLIE_AM",
    source="Table 2.2 with I_zz from the flat-body ratio of Förster (2015)",
)

VEHICLES = {
    v.name: v
    for v in (CRAZYFLIE, CRAZYFLIE_AM, LARGE_AM, CRAZYFLIE_F2015, CRAZYFLIE_AM_F2015)
}


def vehicle_by_name(name: str) -> Vehicle:
    """The shipped vehicle called ``name`` (case-insensitive); ValueError listing the choices."""
    try:
        return VEHICLES[name.upper()]
    except KeyError:
        raise ValueError(f"unknown vehicle {name!r}; choose one of {', '.join(VEHICLES)}") from None


__all__ = [
    "ArmParams",
    "CRAZYFLIE",
    "CRAZYFLIE_AM",
    "CRAZYFLIE_AM_F2015",
    "CRAZYFLIE_F2015",
    "GRAVITY",
    "LARGE_AM",
    "PwmMap",
    "RPM_TO_RAD_S",
    "VEHICLES",
    "Vehicle",
    "vehicle_by_name",
]
