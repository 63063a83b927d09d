"""The Crazyflie firmware control structure of Chapter 7 (Figs 7.2, 7.3) as Drake blocks.

On the Crazyflie the controllers do not output U1..U4: the firmware takes dimensionless
commands cmd_Z, cmd_φ, cmd_θ, cmd_ψ, its "power distribution" (7.1) turns them into 16-bit PWM
duty cycles, and the motors turn PWM into speed (2.86). So the sliding-mode controllers run on
X, Y, Z and ψ only, and roll and pitch are held by the firmware's Mellinger attitude PD with its
angular-velocity term, fed by U_TX = m·U_X, U_TY = m·U_Y, U_TZ and ψ_d (7.1, Fig 7.2).

Blocks
------
* :class:`CrazyflieController` — ``state`` (21), ``reference`` (12) → ``command`` (4: cmd_Z,
  cmd_φ, cmd_θ, cmd_ψ), ``control`` (4: the U1..U4 those commands give with healthy rotors at
  steady state, 7.1 → 2.86 → 2.47), ``sliding_surface`` (6: s of X, Y, Z, ψ; the roll and pitch
  entries are the Mellinger's errors φ − φ_d, θ − θ_d), ``attitude_reference`` (2: φ_d, θ_d of
  the Mellinger's R_d) and ``controller_state``. The law is an SMC of the family on X, Y, Z, ψ
  (:func:`crazyflie_smc_step`, built of :mod:`aerialftc.systems.smc`'s kernels) plus
  :func:`aerialftc.systems.mellinger.mellinger_attitude`, or with ``name = "Mellinger"`` the
  whole firmware Mellinger (position PID + attitude) in the same command units.
* :class:`PowerDistribution` — ``command`` (4) [+ ``effectiveness_estimate`` (4)] → ``pwm``
  (4, eq 7.1, each PWM divided by f̂_i when the estimate is connected: active FTC, Fig 7.3),
  ``saturated`` (4).
* :class:`PwmFault` — ``pwm`` (4) → ``pwm`` (4, f_i(t)·PWM_i: the firmware modification of 7.3,
  a rotor's desired PWM scaled; schedule :func:`aerialftc.systems.rotors.effectiveness_at`) and
  ``effectiveness`` (4, f(t)).
* :class:`PwmToSpeed` — ``pwm`` (4) → ``rotor_speed_command`` (4, RPM, the inverse of 2.86/2.87).

Units and limits (the firmware's)
---------------------------------
cmd_Z = massThrust·U_T with massThrust = 132000 PWM per newton of total thrust
(``controller_mellinger.c``; the 2.86 map and k of Tables 2.2/2.3 give 132,700 at hover for
both vehicles, so the firmware's value is kept). The Mellinger roll/pitch PD keeps the firmware's
own gains: they are :func:`aerialftc.systems.mellinger.mellinger_gains_cf2` (the firmware gains
in N·m of the firmware's CF 2.x) divided by the N·m per command unit they were converted with,
i.e. the firmware's numbers; they are not rescaled for the vehicle (the thesis flew them
untuned). cmd_ψ = yawThrust·U4, with yawThrust the commands per N·m at hover from 7.1, 2.86 and
2.47: yawThrust = PWM'(ω_h)/(8 c_Q ω_h) (:meth:`FirmwareUnits.for_vehicle`). cmd_φ, cmd_θ, cmd_ψ
are clamped to ±32000 as the firmware clamps the Mellinger's outputs; cmd_Z is not limited
(no firmware release limits it before the power distribution). The motors saturate by the rule
of the firmware release (scenario key ``controller.firmware``, :data:`FIRMWARE_RELEASES`):
2022.09 (the default, the thesis's firmware) clips each PWM to [0, 65535]; 2026.08 (every
release from 2022.12, firmware commit d92c7205) subtracts the largest overshoot above 65535
from all four motors, then floors each at 0, which keeps the roll/pitch/yaw differences: thrust
70000 with roll 20000 gives motors 60000 60000 65535 65535 under the first, 45535 45535 65535
65535 under the second. Neither release's battery compensation is modelled (the 2.86 map is the
thesis's identified one). The firmware Mellinger (:mod:`aerialftc.systems.mellinger`) zeroes
the moments and resets its six integrals while F·z_B ≤ 0, and its first D term differences
against a previous rate of 0, as the firmware; these behaviours were checked against the
firmware's own C sources of 2022.09 and 2026.08 compiled unchanged (float32): commands within
1.07 counts (its int16 truncation and float32 rounding), motors within 4 PWM, integrals within
5e-7, over 3,000 single steps, 12 tumbling sequences of 1,000 steps and 4,000 direct power
distributions per release and vehicle, with the raw D quotient (``d_filter_hz = inf``; the
default 30 Hz filter on that term is this project's, not the firmware's). The worked cases are
tests/systems/test_crazyflie.py.

U_TZ (a reading, the thesis does not write it out): the world-z component of the SMC's desired
force, m·v_Z with v_Z = U_eq + U_D of the Z DoF (the SMC's U1 of 3.31 times cos θ cos φ). With
U_TX, U_TY it is the desired force vector whose direction the Mellinger law aligns z_B with; the
thrust is then F·z_B, as in the firmware, and the vertical acceleration is v_Z − g at alignment.

Signs: with the rotor layout of :mod:`aerialftc.vehicles`, positive cmd_φ, cmd_θ, cmd_ψ of 7.1
give positive U2, U3, U4 of 2.47 (thesis signs: U3 is the moment about −y), so
cmd_θ = −τ_y/unit for the Mellinger's right-handed τ_y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import LeafSystem

from aerialftc.controllers import controller_spec, default_gains
from aerialftc.frames import (
    DOF_NAMES,
    PITCH_SIGN,
    rotation_into,
    wrap_angle,
)
from aerialftc.jit import batch_rows, loop_njit, njit
from aerialftc.systems.controller import HeldStateController
from aerialftc.systems.faults import STATE_KINDS, effectiveness_at
from aerialftc.systems.mellinger import (
    CF2_MASS_THRUST,
    ROLL_PITCH_UNIT,
    YAW_UNIT,
    MellingerGains,
    MellingerState,
    mellinger_attitude_into,
    mellinger_gains_cf2,
    mellinger_into,
    pack_mellinger_gains,
)
from aerialftc.systems.rotors import _inverse_mixer_matrix, mix_into, mixer_matrix
from aerialftc.systems.smc import (
    CTRL_STATE_SIZE,
    SMCState,
    VehicleTerms,
    _terms_rows,
    advance_dof_state,
    dof_law,
    initial_state,
    model_terms_into,
    pack_gains,
    pack_state,
    structure_codes,
    structure_of,
    tracking_errors_into,
    unpack_state,
)
from aerialftc.vehicles import GRAVITY, PWM_MAX_16BIT, pwm_to_speed, speed_to_pwm

COMMAND_LIMIT = 32000.0  # controller_mellinger.c: clamp(M, -32000, 32000) on roll, pitch, yaw

# eq 7.1: PWM_ri = row_i · (cmd_Z, cmd_φ, cmd_θ, cmd_ψ)
POWER_DISTRIBUTION = np.array(
    [
        [1.0, -0.5, 0.5, -1.0],
        [1.0, -0.5, -0.5, 1.0],
        [1.0, 0.5, -0.5, -1.0],
        [1.0, 0.5, 0.5, 1.0],
    ]
)
POWER_DISTRIBUTION.flags.writeable = False
# The columns of 7.1 are orthogonal (norms² 4, 1, 1, 4): its inverse is diag(¼, 1, 1, ¼)·Pᵀ.
POWER_DISTRIBUTION_INVERSE = np.diag([0.25, 1.0, 1.0, 0.25]) @ POWER_DISTRIBUTION.T
POWER_DISTRIBUTION_INVERSE.flags.writeable = False
_MIN_EFFECTIVENESS = 1e-3

# The firmware releases the structure flies (scenario key ``controller.firmware``) and the motor
# saturation rule of each one's power_distribution_quadrotor.c: "clip" each motor to
# [0, pwm_max] (every release up to 2022.09, the thesis's firmware); "reduce": subtract the
# largest overshoot above pwm_max from all four motors, then floor at 0 (from 2022.12, firmware
# commit d92c7205).
FIRMWARE_RELEASES = {"2022.09": "clip", "2026.08": "reduce"}
DEFAULT_FIRMWARE = "2022.09"
SATURATION_RULES = ("clip", "reduce")


def _reduce_flag(saturation: str) -> float:
    """The kernels' saturation argument: 0.0 clip, 1.0 reduce (ValueError for another name)."""
    if saturation not in SATURATION_RULES:
        raise ValueError(f"saturation {saturation!r}: choose {' or '.join(SATURATION_RULES)}")
    return float(saturation == "reduce")


@dataclass(frozen=True)
class FirmwareUnits:
    """The firmware's conversion factors and limits for one vehicle (module docstring)."""

    yaw_thrust: float  # yaw commands per N·m (yawThrust), SMC ψ → cmd_ψ
    mass_thrust: float = CF2_MASS_THRUST  # PWM per N of total thrust (massThrust)
    roll_pitch_unit: float = ROLL_PITCH_UNIT  # N·m (firmware CF 2.x) per roll/pitch command
    yaw_unit: float = YAW_UNIT  # N·m (firmware CF 2.x) per yaw command: the Mellinger's own ψ
    command_limit: float = COMMAND_LIMIT  # |cmd_φ|, |cmd_θ|, |cmd_ψ| limit
    pwm_max: float = PWM_MAX_16BIT  # 16-bit PWM register
    saturation: str = "clip"  # motor saturation rule (SATURATION_RULES, FIRMWARE_RELEASES)

    def __post_init__(self):
        for name in ("yaw_thrust", "mass_thrust", "roll_pitch_unit", "yaw_unit",
                     "command_limit", "pwm_max"):  # fmt: skip
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"FirmwareUnits.{name} must be positive and finite, got {value!r}")
        _reduce_flag(self.saturation)

    @classmethod
    def for_vehicle(cls, vehicle, release: str = DEFAULT_FIRMWARE) -> FirmwareUnits:
        """yawThrust from the vehicle's PWM map and c_Q at hover: PWM'(ω_h)/(8 c_Q ω_h); the
        saturation rule of the firmware ``release`` (:data:`FIRMWARE_RELEASES`).

        A yaw command c adds ±c to each PWM (7.1), so each speed moves by ±c/PWM'(ω_h) (2.86)
        and U4 = c_Q Σ ±ω_i² (2.47) by 8 c_Q ω_h c / PWM'(ω_h).
        """
        if release not in FIRMWARE_RELEASES:
            raise ValueError(f"firmware release {release!r}: choose "
                             f"{' or '.join(FIRMWARE_RELEASES)}")  # fmt: skip
        a2, a1, _ = vehicle.pwm_map.quadratic
        w = vehicle.hover_omega
        return cls(yaw_thrust=(2.0 * a2 * w + a1) / (8.0 * vehicle.c_Q * w),
                   saturation=FIRMWARE_RELEASES[release])  # fmt: skip

    def as_array(self) -> np.ndarray:
        """(mass_thrust, roll_pitch_unit, command_limit, pwm_max, reduce): what the kernels
        read; ``reduce`` 1.0 for the saturation rule "reduce", 0.0 for "clip"."""
        return np.array([self.mass_thrust, self.roll_pitch_unit, self.command_limit, self.pwm_max,
                         _reduce_flag(self.saturation)])  # fmt: skip


# --------------------------------------------------------------------------------------------
# Functional core
# --------------------------------------------------------------------------------------------
@loop_njit
def power_distribution_into(cmd, f_hat, pwm_max, reduce, pwm_out, saturated_out):
    """PWM_i of eq 7.1 from the commands, divided by the estimated effectiveness f̂_i (clipped
    to [1e-3, 1]; ones for passive FTC), then saturated (kernel): with ``reduce`` 0 each PWM is
    clipped to [0, pwm_max] (the firmware up to 2022.09); with ``reduce`` 1 the largest
    overshoot above pwm_max is subtracted from all four, then each is floored at 0 (2022.12 on,
    ``powerDistributionCap``). ``saturated_out`` is 1.0 where a PWM differs from its 7.1 value.
    """
    top = 0.0
    for r in range(4):
        p = 0.0
        for c in range(4):
            p += POWER_DISTRIBUTION[r, c] * cmd[c]
        pwm_out[r] = p / min(max(f_hat[r], _MIN_EFFECTIVENESS), 1.0)
        top = max(top, pwm_out[r])
    cut = top - pwm_max if (reduce > 0.0 and top > pwm_max) else 0.0
    for r in range(4):
        p = pwm_out[r] - cut
        q = min(max(p, 0.0), pwm_max)
        saturated_out[r] = 1.0 if (cut > 0.0 or q != p) else 0.0
        pwm_out[r] = q


@njit
def _power_distribution_batch(cmd, f_hat, pwm_max, reduce, pwm, sat):
    for i in range(cmd.shape[0]):
        power_distribution_into(cmd[i], f_hat[i], pwm_max, reduce, pwm[i], sat[i])


def power_distribution(command, effectiveness=None, pwm_max=PWM_MAX_16BIT, saturation="clip"):
    """PWM duty cycles of the commands, eq 7.1 (with the active-FTC division by f̂).

    Parameters
    ----------
    command : (..., 4) cmd_Z, cmd_φ, cmd_θ, cmd_ψ
    effectiveness : (..., 4), optional, estimated remaining effectiveness f̂_i
    pwm_max : float, the PWM ceiling (16-bit)
    saturation : "clip" (each motor, firmware ≤ 2022.09) or "reduce" (all four by the largest
        overshoot, then ≥ 0: firmware ≥ 2022.12); :data:`FIRMWARE_RELEASES`

    Returns
    -------
    pwm : (..., 4) in [0, pwm_max];  saturated : (..., 4) bool

    Example
    -------
    >>> power_distribution([70000.0, 20000.0, 0.0, 0.0])[0]  # 60000 60000 65535 65535
    >>> power_distribution([70000.0, 20000.0, 0.0, 0.0], saturation="reduce")[0]
    ... # 45535 45535 65535 65535 (2026.08)
    """
    reduce = _reduce_flag(saturation)
    eff = np.ones(4) if effectiveness is None else effectiveness
    (c, e), lead = batch_rows(command, eff, widths=(4, 4))
    pwm, sat = np.empty_like(c), np.empty_like(c)
    _power_distribution_batch(c, e, float(pwm_max), reduce, pwm, sat)
    return pwm.reshape(lead + (4,)), sat.reshape(lead + (4,)) > 0.5


@loop_njit
def command_to_control_into(cmd, f_hat, a2, a1, a0, M, pwm_max, reduce, out, work):
    """U1..U4 that the commands give with healthy rotors at steady state: PWM by 7.1 (divided
    by the estimate ``f_hat``, ones for passive FTC, and saturated by the rule ``reduce``,
    :func:`power_distribution_into`), rotor speeds by the inverse
    of 2.86, U by 2.47 (``M`` from :func:`mixer_matrix`) (kernel). This is the conversion the
    active structure of Fig 7.3 feeds the FDD with: the U the rotors are commanded. ``work``:
    12 floats of scratch."""
    pwm, sat, w = work[0:4], work[4:8], work[8:12]
    power_distribution_into(cmd, f_hat, pwm_max, reduce, pwm, sat)
    for r in range(4):
        w[r] = pwm_to_speed(pwm[r], a2, a1, a0)
    mix_into(M, w, out)


@njit
def control_to_command_into(U, a2, a1, a0, Minv, out):
    """The commands that give U1..U4 (the inverse path of Fig 7.3): rotor speeds by the inverse
    of 2.47 (ω² floored at 0), PWM by 2.86, commands by the inverse of 7.1 (kernel)."""
    pwm = np.empty(4)
    for r in range(4):
        w2 = 0.0
        for c in range(4):
            w2 += Minv[r, c] * U[c]
        pwm[r] = speed_to_pwm(np.sqrt(max(w2, 0.0)), a2, a1, a0)
    for r in range(4):
        acc = 0.0
        for c in range(4):
            acc += POWER_DISTRIBUTION_INVERSE[r, c] * pwm[c]
        out[r] = acc


@njit
def _command_to_control_batch(cmd, f_hat, a2, a1, a0, M, pwm_max, reduce, out):
    work = np.empty(12)
    for i in range(cmd.shape[0]):
        command_to_control_into(cmd[i], f_hat[i], a2, a1, a0, M, pwm_max, reduce, out[i], work)


@njit
def _control_to_command_batch(U, a2, a1, a0, Minv, out):
    for i in range(U.shape[0]):
        control_to_command_into(U[i], a2, a1, a0, Minv, out[i])


def command_to_control(command, vehicle, effectiveness=None, pwm_max=PWM_MAX_16BIT,
                       saturation="clip"):  # fmt: skip
    """U1..U4 (N, N·m, thesis signs) the commands (..., 4) give: 7.1 → 2.86 → 2.47, each PWM
    divided by the estimated effectiveness (..., 4) when given (active FTC, Fig 7.3) and
    saturated by the rule ``saturation`` (:func:`power_distribution`)."""
    reduce = _reduce_flag(saturation)
    eff = np.ones(4) if effectiveness is None else effectiveness
    (c, e), lead = batch_rows(command, eff, widths=(4, 4))
    out = np.empty_like(c)
    a2, a1, a0 = vehicle.pwm_map.quadratic
    _command_to_control_batch(c, e, a2, a1, a0, mixer_matrix(vehicle), float(pwm_max), reduce,
                              out)  # fmt: skip
    return out.reshape(lead + (4,))


def control_to_command(control, vehicle):
    """The commands (..., 4) giving U1..U4: 2.47⁻¹ → 2.86 → 7.1⁻¹ (unclipped)."""
    (u,), lead = batch_rows(control, widths=(4,))
    out = np.empty_like(u)
    a2, a1, a0 = vehicle.pwm_map.quadratic
    _control_to_command_batch(u, a2, a1, a0, _inverse_mixer_matrix(vehicle), out)
    return out.reshape(lead + (4,))


@loop_njit
def firmware_commands_into(thrust, tau_x, tau_y, yaw_moment, yaw_per_nm, units, out):
    """cmd_Z = massThrust·thrust, not limited (as the firmware: the power distribution
    saturates the motors; negative with the thrust); cmd_φ = τ_x/unit, cmd_θ = −τ_y/unit
    (U3 = −τ_y); cmd_ψ = yaw_per_nm·U4; the last three clamped to ±limit (kernel). ``units``
    from :meth:`FirmwareUnits.as_array`."""
    limit = units[2]
    out[0] = units[0] * thrust
    out[1] = min(max(tau_x / units[1], -limit), limit)
    out[2] = min(max(-tau_y / units[1], -limit), limit)
    out[3] = min(max(yaw_per_nm * yaw_moment, -limit), limit)


@loop_njit
def crazyflie_smc_step(codes, vt, G, state, ref, cs, dt, force_out, s_out, cs_out, work):
    """One control period of the SMC of Fig 7.2 on X, Y, Z and ψ for one vehicle (kernel).

    The surfaces, reaching laws, adaptation and equivalent controls are those of
    :func:`aerialftc.systems.smc.smc_step` (``dof_law``, ``advance_dof_state``), for the four
    DoFs only. Writes the desired force ``force_out`` (3: U_TX = m·U_X, U_TY = m·U_Y,
    U_TZ = m·v_Z, N, world frame), the surfaces ``s_out`` (6; roll and pitch 0) and the next
    packed controller state ``cs_out`` (35; the roll and pitch entries are carried unchanged);
    returns U4 (N·m, thesis sign). Arguments as :func:`smc_step`; ``work`` ≥ 30 floats.
    """
    f, b_inv = work[0:6], work[6:12]
    model_terms_into(vt[0], vt[1], vt[2], vt[3], vt[4], state[3], state[4], state[9], state[10],
                     state[11], f, b_inv)  # fmt: skip
    e, e_dot, acc_d = work[12:18], work[18:24], work[24:30]
    tracking_errors_into(state, ref, e, e_dot, acc_d)  # 3.17
    for i in range(cs.shape[0]):  # (no slice copy: it needs numba's runtime)
        cs_out[i] = cs[i]
    u4 = 0.0
    for i in range(6):
        if i == 3 or i == 4:
            s_out[i] = 0.0
            continue
        s, v = dof_law(codes, i, e, e_dot, acc_d, f, G, cs)
        s_out[i] = s
        if i < 3:
            force_out[i] = vt[0] * v  # U_X, U_Y are accelerations (b = 1); v_Z includes g
        else:
            u4 = b_inv[5] * v  # U4 = I_zz·v_ψ (3.31)
        advance_dof_state(codes, i, s, e[i], G, cs, cs_out, dt)
    cs_out[CTRL_STATE_SIZE - 1] = 1.0
    return u4


@njit
def _crazyflie_smc_batch(codes, vt, G, state, ref, cs, dt, force, s, cs_new, u4):
    work = np.empty(30)
    for i in range(state.shape[0]):
        u4[i] = crazyflie_smc_step(codes, vt[i], G[i], state[i], ref[i], cs[i], dt, force[i],
                                   s[i], cs_new[i], work)  # fmt: skip


def crazyflie_smc_update(name_or_structure, vehicle_terms, gains, state, reference, ctrl_state,
                         dt):  # fmt: skip
    """One period of the four-DoF SMC of Fig 7.2 (:func:`crazyflie_smc_step`), batched.

    Parameters as :func:`aerialftc.systems.smc.smc_update` (the gains' roll and pitch columns
    are not read; the structure may be given as its :func:`structure_codes`). Returns the
    desired force (..., 3) N, U4 (...,) N·m, the surfaces (..., 6) and the new
    :class:`SMCState`.
    """
    codes = (name_or_structure if isinstance(name_or_structure, np.ndarray)
             else structure_codes(name_or_structure))  # fmt: skip
    G = gains if isinstance(gains, np.ndarray) else pack_gains(gains)
    (state, reference, cs), lead = batch_rows(
        state, reference, pack_state(ctrl_state), widths=(21, 12, CTRL_STATE_SIZE),
        lead=G.shape[:-2],
    )  # fmt: skip
    G = np.ascontiguousarray(np.broadcast_to(G, lead + G.shape[-2:]).reshape((-1, 15, 6)))
    n = state.shape[0]
    force, s, cs_new, u4 = np.empty((n, 3)), np.empty((n, 6)), np.empty_like(cs), np.empty(n)
    _crazyflie_smc_batch(codes, _terms_rows(vehicle_terms, lead), G, state, reference, cs,
                         float(dt), force, s, cs_new, u4)  # fmt: skip
    return (force.reshape(lead + (3,)), u4.reshape(lead), s.reshape(lead + (6,)),
            unpack_state(cs_new.reshape(lead + (CTRL_STATE_SIZE,))))  # fmt: skip


CONTROLLER_WORK = 82  # floats of work for :func:`crazyflie_controller_step`
HELD_SIZE = 16  # U (4) | command (4) | s (6) | att_d (2): the held block of the state
MELLINGER_STATE_SIZE = 13  # ∫e_p | ∫e_R | e_ω | filtered ė_ω (3 each) | started


@loop_njit
def crazyflie_controller_step(smc, codes, vt, G, F, A, units, yaw_per_nm, pwm_quad, M, xd, state,
                              ref, dt, xd_out, work):  # fmt: skip
    """One control period of the firmware-structure controller of Fig 7.2 (kernel): the
    :class:`CrazyflieController`'s discrete update, which calls it, and the fast engine's.

    ``xd`` / ``xd_out`` the controller's state vector (layout ``controller_state_names()``:
    U, command, s, att_d (:data:`HELD_SIZE`), with ``smc`` the packed SMC state
    (:data:`aerialftc.systems.smc.CTRL_STATE_SIZE`), then the Mellinger state
    (:data:`MELLINGER_STATE_SIZE`)). With ``smc`` the four-DoF SMC
    (:func:`crazyflie_smc_step`; ``codes``, ``vt``, ``G`` as :func:`aerialftc.systems.smc.
    smc_step`) gives the desired force and U4 and the firmware's attitude law
    (:func:`~aerialftc.systems.mellinger.mellinger_attitude_into`, gains ``A``) the thrust and
    roll/pitch moments, else the whole firmware Mellinger does
    (:func:`aerialftc.systems.mellinger.mellinger_into`, position gains ``F``; its position
    and attitude integrals reset while the thrust is ≤ 0); :func:`firmware_commands_into` the
    commands (``units`` :meth:`FirmwareUnits.as_array`, ψ per N·m ``yaw_per_nm``); U the
    commands give with healthy rotors (:func:`command_to_control_into` with the units'
    saturation rule, ``pwm_quad`` the 2.86 coefficients, ``M`` the mixer). ``work`` ≥
    :data:`CONTROLLER_WORK` floats.
    """
    for i in range(xd.shape[0]):
        xd_out[i] = xd[i]
    mel = HELD_SIZE + (CTRL_STATE_SIZE if smc else 0)
    force, s = work[0:3], work[3:9]
    R, w, tau = work[39:48].reshape((3, 3)), work[48:51], work[51:54]
    rotation_into(state[3], state[4], state[5], R)
    for i in range(3):
        w[i] = state[18 + i] * PITCH_SIGN[i]  # right-handed body rates
    yaw_ref = ref[3]
    att_d = xd_out[14:16]
    u4 = 0.0
    if smc:
        u4 = crazyflie_smc_step(codes, vt, G, state, ref, xd[HELD_SIZE:mel], dt, force, s,
                                xd_out[HELD_SIZE:mel], work[9:39])  # fmt: skip
        thrust = mellinger_attitude_into(A, R, w, force, yaw_ref, ref[7], xd[mel + 3:mel + 13],
                                         dt, xd_out[mel + 3:mel + 13], tau, att_d,
                                         work[54:66])  # fmt: skip
    else:
        thrust = mellinger_into(F, A, vt[0], GRAVITY, state, ref, R, w, xd[mel:mel + 13], dt,
                                xd_out[mel:mel + 13], tau, att_d, work[54:69])  # fmt: skip
    cmd = xd_out[4:8]
    if smc:
        firmware_commands_into(thrust, tau[0], tau[1], u4, yaw_per_nm, units, cmd)
    else:
        firmware_commands_into(thrust, tau[0], tau[1], tau[2], yaw_per_nm, units, cmd)
        for i in range(3):
            s[i] = state[i] - ref[i]
        s[5] = wrap_angle(state[5] - yaw_ref)
    s[3], s[4] = state[3] - att_d[0], state[4] - att_d[1]  # the Mellinger's roll, pitch errors
    for i in range(6):
        xd_out[8 + i] = s[i]
    ones = work[66:70]
    for i in range(4):
        ones[i] = 1.0
    command_to_control_into(cmd, ones, pwm_quad[0], pwm_quad[1], pwm_quad[2], M, units[3],
                            units[4], xd_out[0:4], work[70:82])  # fmt: skip


# --------------------------------------------------------------------------------------------
# LeafSystems
# --------------------------------------------------------------------------------------------
_MELLINGER_FIELDS = MellingerState._fields[:-1]  # pos_integral … rate_error_derivative
_SMC_BLOCKS = (
    ("integral", DOF_NAMES),
    ("alpha", DOF_NAMES),
    ("r0", DOF_NAMES),
    ("r1", DOF_NAMES),
    ("u_b", DOF_NAMES),
    ("att_filter", ("roll", "pitch")),
    ("att_filter_rate", ("roll", "pitch")),
    ("smc_started", ("",)),
)  # fmt: skip  (the packed SMCState order of aerialftc.systems.smc)


class CrazyflieController(HeldStateController):
    """``CrazyflieController(vehicle, name, gains=None, *, period=1/500, units=None,
    release="2022.09", attitude_gains=None)``.

    The firmware-structure controller of Fig 7.2 (module docstring). ``name`` is a thesis SMC
    (``ISMC``, ``ISMC_h``, ``AISMC_p`` … : SMC on X, Y, Z, ψ + the Mellinger roll/pitch PD) or
    ``"Mellinger"`` (the whole firmware Mellinger: position gains the firmware's,
    :func:`~aerialftc.systems.mellinger.mellinger_gains_cf2`, with the vehicle's mass as its
    ``mass`` parameter; ``gains=MellingerGains.for_vehicle(vehicle)`` flies them scaled by the
    mass instead, an option the firmware does not have; attitude gains the firmware's).
    ``gains`` are otherwise the SMC's (its roll and pitch columns are not used); ``units`` a
    :class:`FirmwareUnits` (default :meth:`FirmwareUnits.for_vehicle` of the firmware
    ``release``, :data:`FIRMWARE_RELEASES`, which sets the motor saturation rule of the
    commanded U). ``attitude_gains`` a :class:`MellingerGains` whose attitude fields the
    Mellinger attitude law reads (default :func:`~aerialftc.systems.mellinger.
    mellinger_gains_cf2`, the firmware's with a 30 Hz filter on the D term;
    ``.replace(d_filter_hz=np.inf)`` gives the firmware's raw difference quotient).

    Outputs as :class:`aerialftc.systems.controller.SlidingModeController` plus ``command``
    (4); one held discrete state, a periodic update at ``period``, no direct feedthrough.
    """

    def __init__(self, vehicle, name, gains=None, *, period=1.0 / 500.0, units=None,
                 release=DEFAULT_FIRMWARE, attitude_gains=None):  # fmt: skip
        LeafSystem.__init__(self)
        if not (np.isfinite(period) and period > 0):
            raise ValueError(f"period must be positive and finite, got {period!r}")
        self._name = name
        self._label = f"CrazyflieController({name})"
        self._vehicle = vehicle
        self._units = FirmwareUnits.for_vehicle(vehicle, release) if units is None else units
        self._units_array = self._units.as_array()
        self._terms = VehicleTerms.from_vehicle(vehicle)
        self._dt = float(period)
        # the firmware's, in its CF 2.x N·m (the commands are these moments over the unit)
        self._attitude_gains = mellinger_gains_cf2() if attitude_gains is None else attitude_gains
        if type(self._attitude_gains) is not MellingerGains:
            raise ValueError("attitude_gains must be MellingerGains, got "
                             f"{type(self._attitude_gains).__name__}")  # fmt: skip
        self._smc = name != "Mellinger"
        blocks = [
            ("U", ("U1", "U2", "U3", "U4")),
            ("command", ("cmd_Z", "cmd_roll", "cmd_pitch", "cmd_yaw")),
            ("s", DOF_NAMES),
            ("att_d", ("roll", "pitch")),
        ]
        if self._smc:
            spec = controller_spec(name)
            if gains is None:
                gains = default_gains(name, vehicle.name)
            if type(gains) is not spec.gains_type:
                raise ValueError(f"gains for {name} must be {spec.gains_type.__name__}, "
                                 f"got {type(gains).__name__}")  # fmt: skip
            self._structure = structure_of(name)
            self._codes = structure_codes(name)
            self._packed_gains = pack_gains(gains)
            blocks += list(_SMC_BLOCKS)
        else:
            gains = mellinger_gains_cf2() if gains is None else gains
            if type(gains) is not MellingerGains:
                raise ValueError(f"Mellinger gains must be MellingerGains, got {type(gains)}")
        self._gains = gains
        blocks += [(f, ("x", "y", "z")) for f in _MELLINGER_FIELDS] + [("started", ("",))]
        self._lay_out_state(blocks)
        x0 = np.zeros(self._size)
        hover = self._terms.mass * GRAVITY
        x0[self._slices["U"]] = [hover, 0.0, 0.0, 0.0]
        x0[self._slices["command"]] = [self._units.mass_thrust * hover, 0.0, 0.0, 0.0]
        x0[self._slices["started"]] = 1.0  # the firmware's first D term: (e_ω − 0)/dt
        if self._smc:
            init = pack_state(initial_state(self._structure, gains))
            x0[self._slices["integral"].start : self._slices["smc_started"].stop] = init
        self._xd_index = self.DeclareDiscreteState(x0)
        self._declare_ports(surface_block="s")
        sl = self._slices["command"]
        self.DeclareVectorOutputPort("command", 4, self._copier(sl),
                                     prerequisites_of_calc={self.xd_ticket()})  # fmt: skip
        mel = HELD_SIZE + (CTRL_STATE_SIZE if self._smc else 0)
        if (self._slices["pos_integral"].start, self._size) != (mel, mel + MELLINGER_STATE_SIZE):
            raise RuntimeError("CrazyflieController: state layout differs from the kernel's")
        F, _ = pack_mellinger_gains(mellinger_gains_cf2() if self._smc else gains)  # (SMC: unread)
        _, A = pack_mellinger_gains(self._attitude_gains)
        yaw_per_nm = self._units.yaw_thrust if self._smc else 1.0 / self._units.yaw_unit
        self._kernel_args = (
            self._codes if self._smc else np.zeros(4, dtype=np.int64),
            np.array(self._terms, dtype=float),
            self._packed_gains if self._smc else np.zeros((15, 6)),
            F,
            A,
            self._units_array,
            float(yaw_per_nm),
            np.array(vehicle.pwm_map.quadratic, dtype=float),
            mixer_matrix(vehicle),
        )
        self._x0 = x0
        self._work = np.empty(CONTROLLER_WORK)

    @property
    def controller_name(self) -> str:
        return self._name

    @property
    def units(self) -> FirmwareUnits:
        return self._units

    def _update(self, context, discrete_state):
        xd = context.get_discrete_state(self._xd_index).value()
        out = np.empty(self._size)
        crazyflie_controller_step(self._smc, *self.kernel_arrays(), xd,
                                  self._state_port.Eval(context),
                                  self._reference_port.Eval(context), self._dt, out,
                                  self._work)  # fmt: skip
        discrete_state.get_mutable_vector(self._xd_index).SetFromVector(out)

    def kernel_arrays(self) -> tuple:
        """(codes, vt, G, F, A, units, yaw_per_nm, pwm_quad, M): the constant arguments of
        :func:`crazyflie_controller_step` after ``smc`` (the fast engine passes the same)."""
        return self._kernel_args

    def initial_state(self) -> np.ndarray:
        """The controller's initial state vector (hover U and thrust command, SMC start)."""
        return self._x0.copy()


class PowerDistribution(LeafSystem):
    """``command`` (4) [+ ``effectiveness_estimate`` (4)] → ``pwm`` (4) and ``saturated`` (4):
    eq 7.1, each PWM divided by f̂_i when the estimate is connected (active FTC, Fig 7.3),
    saturated by the rule ``saturation`` (:func:`power_distribution`; "clip" as the firmware up
    to 2022.09, "reduce" from 2022.12)."""

    def __init__(self, pwm_max=PWM_MAX_16BIT, *, saturation="clip"):
        super().__init__()
        _reduce_flag(saturation)
        self._pwm_max = float(pwm_max)
        self._saturation = saturation
        self._command = self.DeclareVectorInputPort("command", 4)
        self._estimate = self.DeclareVectorInputPort("effectiveness_estimate", 4)
        self.DeclareVectorOutputPort("pwm", 4, self._calc_pwm)
        self.DeclareVectorOutputPort("saturated", 4, self._calc_saturated)

    def _distribute(self, context):
        f_hat = self._estimate.Eval(context) if self._estimate.HasValue(context) else None
        return power_distribution(self._command.Eval(context), f_hat, self._pwm_max,
                                  self._saturation)  # fmt: skip

    def _calc_pwm(self, context, output):
        output.SetFromVector(self._distribute(context)[0])

    def _calc_saturated(self, context, output):
        output.SetFromVector(self._distribute(context)[1].astype(float))


class PwmFault(LeafSystem):
    """``pwm`` (4) → ``pwm`` (4, f_i(t)·PWM_i) and ``effectiveness`` (4, f(t)).

    The fault of the thesis's experiments (7.3): the firmware sets a rotor's desired PWM to a
    fraction of its value. ``faults`` are :class:`aerialftc.systems.rotors.RotorFault` (their
    ``loss`` is the PWM fraction removed; kinds ``loe`` and ``total``, abrupt, ramped or
    intermittent); the schedule is :func:`aerialftc.systems.faults.effectiveness_at`, the one
    the speed faults use. The kinds that hold a state (lock, float, hard-over) act on a rotor's
    speed, not its PWM, and are refused.
    """

    def __init__(self, faults=()):
        super().__init__()
        self._faults = tuple(faults)
        for f in self._faults:
            if f.kind in STATE_KINDS:
                raise ValueError(
                    f"PWM fault kind {f.kind!r} (rotor {f.rotor}) is not available: a PWM fault "
                    f"scales the desired PWM (loe, total; abrupt, ramped, intermittent)"
                )
        self._pwm = self.DeclareVectorInputPort("pwm", 4)
        self.DeclareVectorOutputPort("pwm", 4, self._calc_pwm)
        self.DeclareVectorOutputPort("effectiveness", 4, self._calc_effectiveness,
                                     prerequisites_of_calc={self.time_ticket()})  # fmt: skip

    @property
    def faults(self):
        return self._faults

    def _calc_pwm(self, context, output):
        f = effectiveness_at(context.get_time(), self._faults)
        output.SetFromVector(f * self._pwm.Eval(context))

    def _calc_effectiveness(self, context, output):
        output.SetFromVector(effectiveness_at(context.get_time(), self._faults))


class PwmToSpeed(LeafSystem):
    """``pwm`` (4) → ``rotor_speed_command`` (4, RPM): the inverse of 2.86 / 2.87, at least
    ``vehicle.omega_min``."""

    def __init__(self, vehicle):
        super().__init__()
        self._map = vehicle.pwm_map.quadratic
        self._floor = float(vehicle.omega_min)
        self._pwm = self.DeclareVectorInputPort("pwm", 4)
        self.DeclareVectorOutputPort("rotor_speed_command", 4, self._calc)

    def _calc(self, context, output):
        w = pwm_to_speed(self._pwm.Eval(context), *self._map)
        output.SetFromVector(np.maximum(w, self._floor))


def firmware_derived_signals(vehicle, faults, release=DEFAULT_FIRMWARE) -> dict:
    """The logged signals computed from the record after the flight, with the arithmetic of the
    ports they stand for: ``pwm`` and ``saturated`` (:class:`PowerDistribution`: 7.1 of
    ``command``, divided by ``effectiveness_estimate`` when there is one, the motors saturated
    by the rule of the firmware ``release``), ``effectiveness``
    (:class:`PwmFault`: the schedule f(t) at the sample times) and ``rotor_command``
    (:class:`PwmToSpeed` of the faulty PWM f·PWM). They cost nothing per step. Each is
    ``f(t, signals)`` of the sample times and the logged signals (``command``, and
    ``effectiveness_estimate`` when there is one; leading batch axes broadcast)."""
    floor = float(vehicle.omega_min)
    saturation = FirmwareUnits.for_vehicle(vehicle, release).saturation

    def distributed(t, sig):
        return power_distribution(sig["command"], sig.get("effectiveness_estimate"),
                                  saturation=saturation)  # fmt: skip

    def effectiveness(t, sig):
        return effectiveness_at(t, faults)

    def rotor_command(t, sig):
        pwm = effectiveness(t, sig) * distributed(t, sig)[0]
        return np.maximum(vehicle.pwm_map.omega(pwm), floor)

    return {
        "pwm": lambda t, sig: distributed(t, sig)[0],
        "saturated": lambda t, sig: distributed(t, sig)[1].astype(float),
        "effectiveness": effectiveness,
        "rotor_command": rotor_command,
    }


__all__ = [
    "COMMAND_LIMIT",
    "DEFAULT_FIRMWARE",
    "FIRMWARE_RELEASES",
    "SATURATION_RULES",
    "POWER_DISTRIBUTION",
    "POWER_DISTRIBUTION_INVERSE",
    "CrazyflieController",
    "FirmwareUnits",
    "PowerDistribution",
    "PwmFault",
    "PwmToSpeed",
    "SMCState",
    "command_to_control",
    "command_to_control_into",
    "control_to_command",
    "control_to_command_into",
    "crazyflie_smc_step",
    "crazyflie_smc_update",
    "firmware_commands_into",
    "firmware_derived_signals",
    "power_distribution",
    "power_distribution_into",
]
