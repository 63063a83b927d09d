"""Synthetic identification logs from the simulator model (for round-trip tests and demos).

Nothing here writes an equation of motion again: the rotor lag is
:func:`aerialftc.systems.rotors.rotor_lag_step` (2.88), the mixer
:func:`~aerialftc.systems.rotors.inverse_mix` (2.47), the PWM map ``Vehicle.pwm_map`` (2.86/2.87),
the accelerometer :func:`~aerialftc.systems.rotors.rotor_wrench`, and the rigid body
:func:`aerialftc.systems.reference_model.newton_euler_derivatives` (2.81-2.85) with the vehicle's
lumped mass properties (an arm is held at its stowed pose, as in the thesis's sysid flights).

Rotor step test (:func:`generate_rotor_log`)
    From a base PWM the command steps to each test level and back, each held ``hold`` seconds
    (as Fig 2.6 steps 20000 → 40000 → 20000); the speed follows 2.88 with the vehicle's T_c_up /
    T_c_down at the logging rate (exact for a held command); Gaussian RPM noise.

Flight (:func:`generate_flight_log`)
    The 12-state model is integrated by fixed-step RK4 at ``sim_rate`` (≥ 1 kHz); within each
    substep the rotor speed is the exact 2.88 value at the substep's midpoint. A controller at the
    logging rate (the Crazyflie's 500 Hz attitude loop) computes U1..U4, the inverse mixer gives
    speeds, the speeds become 16-bit integer PWM, and that PWM (what ``motor.m*`` logs) is what
    drives the rotors. The controller is an excitation generator, not a project controller:
    altitude PD, a weak X/Y PD, attitude PD on multisine roll/pitch references, and a yaw-rate
    loop on a multisine yaw-rate reference around a steady spin, all with computed-torque
    cancellation of ω × Iω.

    Excitation design: I_zz enters the roll and pitch equations through the Coriolis terms
    (I_yy − I_zz)·q·r and (I_zz − I_xx)·p·r, so the log carries strong roll and pitch rates *at the
    same time as* a yaw rate (a steady spin of ``yaw_rate`` plus a multisine); c_Q then follows
    from the yaw equation, where c_Q and I_zz otherwise appear only as their ratio (the yaw
    equation's own coupling (I_xx − I_yy)/I_zz ≈ 0.003 is far too weak to separate them). The
    multisine frequencies of the three axes are distinct, so their regressors are uncorrelated.

Sensor model (written at the logging rate): angles + N(0, 0.1°), gyro + N(0, 0.5°/s),
acc.z + N(0, 0.01 g), position + N(0, 1 mm); Crazyflie sign conventions as documented in
:mod:`aerialftc.sysid.logvars` (stabilizer.pitch thesis sign, gyro right-handed).
"""

from __future__ import annotations

import math

import numpy as np

from aerialftc.frames import euler_rates, rotation_body_to_world, wrap_angle
from aerialftc.sysid.common import write_csv
from aerialftc.sysid.flight import FLIGHT_COLUMNS
from aerialftc.systems.reference_model import lumped_mass_properties, newton_euler_derivatives
from aerialftc.systems.rotors import inverse_mix, rotor_lag_step, rotor_wrench
from aerialftc.vehicles import GRAVITY, PWM_MAX_16BIT, Vehicle


def _positive(name, value):
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")


def _log_period_ms(rate: float) -> int:
    _positive("rate", rate)
    period = 1000.0 / rate
    if abs(period - round(period)) > 1e-9:
        raise ValueError(f"rate must give a whole number of ms per sample, got {rate!r} Hz")
    return int(round(period))


def generate_rotor_log(
    vehicle: Vehicle,
    path,
    seed: int,
    *,
    levels=None,
    base_pwm: int = 20000,
    hold: float = 1.5,
    rate: float = 500.0,
    rpm_noise: float = 30.0,
):
    """Write a rotor step-test CSV (``timestamp`` ms, ``pwm``, ``rpm``); return the path.

    Parameters
    ----------
    vehicle : its ``pwm_map``, ``T_c_up`` and ``T_c_down`` are the truth.
    path : output CSV.
    seed : seed of the RPM noise.
    levels : test PWM levels; default 14 levels spread over the map's range.
    base_pwm : the level every step starts from and returns to.
    hold : seconds each level is held.
    rate : logging rate, Hz (a whole number of ms per sample).
    rpm_noise : standard deviation of the measured speed, RPM.
    """
    period_ms = _log_period_ms(rate)
    _positive("hold", hold)
    if rpm_noise < 0:
        raise ValueError(f"rpm_noise must be >= 0, got {rpm_noise!r}")
    pmap = vehicle.pwm_map
    if levels is None:
        lo = max(float(pmap.pwm(max(vehicle.omega_min, 0.2 * vehicle.omega_max))), 3000.0)
        levels = np.round(np.linspace(lo, 0.98 * PWM_MAX_16BIT, 14))
    levels = np.asarray(levels, dtype=float)
    if np.any((levels < 0) | (levels > PWM_MAX_16BIT)) or not 0 <= base_pwm <= PWM_MAX_16BIT:
        raise ValueError("levels and base_pwm must lie in 0..65535")
    n_hold = int(round(hold * 1000.0 / period_ms))
    schedule = [float(base_pwm)]
    for level in levels:
        schedule += [float(level), float(base_pwm)]
    pwm = np.repeat(np.round(schedule), n_hold)
    cmd = np.maximum(pmap.omega(pwm), 0.0)
    dt = period_ms / 1000.0
    omega = np.empty_like(cmd)
    omega[0] = cmd[0]
    for i in range(len(cmd) - 1):
        omega[i + 1] = rotor_lag_step(omega[i], cmd[i], dt, vehicle.T_c_up, vehicle.T_c_down)
    rng = np.random.default_rng(seed)
    rpm = omega + rng.normal(0.0, rpm_noise, omega.shape)
    t_ms = np.arange(len(pwm)) * period_ms
    return write_csv(
        path,
        {"timestamp": t_ms, "pwm": pwm, "rpm": rpm},
        {"timestamp": "%d", "pwm": "%d", "rpm": "%.2f"},
    )


def _multisine(t, amplitude, freqs, phases):
    """Sum of sines with equal amplitude share, and its derivative."""
    w = 2.0 * np.pi * np.asarray(freqs)
    a = amplitude / len(freqs)
    return (a * np.sin(w * t + phases)).sum(), (a * w * np.cos(w * t + phases)).sum()


def generate_flight_log(
    vehicle: Vehicle,
    path,
    seed: int,
    duration: float = 8.0,
    *,
    rate: float = 500.0,
    sim_rate: float = 1000.0,
    tilt_amplitude: float | None = None,
    yaw_rate: float | None = None,
    yaw_rate_amplitude: float | None = None,
    z_amplitude: float = 0.05,
    angle_noise_deg: float = 0.1,
    lag_gain: float = 3.0,
    gyro_noise_dps: float = 0.5,
    acc_noise_g: float = 0.01,
    position_noise_m: float = 1e-3,
):
    """Write a Crazyflie-style flight CSV (``logvars.FLIGHT_COLUMNS``); return the path.

    Parameters
    ----------
    vehicle : the truth (a perturbed copy via ``vehicle.replace(...)`` is fine).
    path : output CSV.
    seed : seeds the multisine phases and the sensor noise.
    duration : seconds of flight logged (the yaw spin-up is included).
    rate : logging and control rate, Hz; sim_rate : RK4 rate, a multiple of ``rate``, ≥ 1 kHz.
    tilt_amplitude : rad, summed amplitude of the roll and pitch multisine references;
        default 0.35·s, where s = min(1, sqrt(margin / 0.5)) scales the excitation to the thrust
        margin (ω_max/ω_hover)² − 1 (0.58 for CRAZYFLIE → s = 1; 0.16 for CRAZYFLIE_AM → 0.57).
    yaw_rate : rad/s, steady spin, default 0.6·s; yaw_rate_amplitude : rad/s, multisine around
        it, default 0.4·s. (Much faster spins excite the gyroscopic nutation ≈ (I_zz/I_xx)·r.)
    z_amplitude : m, altitude multisine.
    lag_gain : rotor-lag lead of the excitation controller (1 = none).
    *_noise_* : sensor noise standard deviations (see the module docstring).
    """
    period_ms = _log_period_ms(rate)
    _positive("duration", duration)
    if sim_rate < 1000.0:
        raise ValueError(f"sim_rate must be at least 1000 Hz, got {sim_rate!r}")
    n_sub = sim_rate * period_ms / 1000.0
    if abs(n_sub - round(n_sub)) > 1e-9:
        raise ValueError(f"sim_rate {sim_rate!r} must be a whole multiple of rate {rate!r}")
    n_sub = int(round(n_sub))
    if vehicle.hover_omega > 0.95 * vehicle.omega_max:
        raise ValueError(
            f"vehicle {vehicle.name}: hover speed {vehicle.hover_omega:.0f} RPM leaves no margin "
            f"below omega_max {vehicle.omega_max:.0f} RPM; it cannot be excited in flight"
        )
    margin = (vehicle.omega_max / vehicle.hover_omega) ** 2 - 1.0
    scale = min(1.0, math.sqrt(margin / 0.5))
    tilt_amplitude = 0.35 * scale if tilt_amplitude is None else tilt_amplitude
    yaw_rate = 0.6 * scale if yaw_rate is None else yaw_rate
    yaw_rate_amplitude = 0.4 * scale if yaw_rate_amplitude is None else yaw_rate_amplitude
    for name, value in (
        ("tilt_amplitude", tilt_amplitude),
        ("yaw_rate_amplitude", yaw_rate_amplitude),
        ("z_amplitude", z_amplitude),
    ):
        if not (np.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
    rng = np.random.default_rng(seed)
    m, _, I_S = lumped_mass_properties(vehicle)
    mass_properties = (m, I_S)
    pmap = vehicle.pwm_map
    dt = period_ms / 1000.0
    h = dt / n_sub
    n = int(round(duration / dt))

    # multisines: distinct frequency sets per axis, random phases
    f_roll, f_pitch = [0.55, 1.3, 2.3, 3.1], [0.75, 1.7, 2.7, 3.5]
    f_yaw, f_z = [0.35, 0.9, 1.5], [0.25, 0.65]
    ph = {
        k: rng.uniform(0, 2 * np.pi, len(f))
        for k, f in (("r", f_roll), ("p", f_pitch), ("y", f_yaw), ("z", f_z))
    }
    spin_up = 1.0  # s, ramp of the steady yaw rate

    x = np.zeros(12)
    x[2] = 1.0
    omega = np.full(4, vehicle.hover_omega)
    kp_att, kd_att, kr = 120.0, 20.0, 10.0  # 1/s², 1/s, 1/s; with the lead, kd > (T_c/lag_gain)·kp
    kp_z, kd_z, kp_xy, kd_xy = 6.0, 4.0, 0.6, 1.2

    def deriv(state, w):
        return newton_euler_derivatives(state, w, vehicle, mass_properties)

    rows = {c: np.empty(n) for c in FLIGHT_COLUMNS}
    for i in range(n):
        t = i * dt
        euler, V, w_b = x[3:6], x[6:9], x[9:12]
        phi, theta, psi = euler
        # --- sensors (true values at t_i, before this sample's command acts) ---
        f_B, _ = rotor_wrench(omega, w_b, vehicle)
        rows["timestamp"][i] = i * period_ms
        for j, c in enumerate(("stateEstimate.x", "stateEstimate.y", "stateEstimate.z")):
            rows[c][i] = x[j] + rng.normal(0.0, position_noise_m)
        for j, c in enumerate(("stabilizer.roll", "stabilizer.pitch", "stabilizer.yaw")):
            rows[c][i] = math.degrees(euler[j]) + rng.normal(0.0, angle_noise_deg)
        rows["stabilizer.yaw"][i] = math.degrees(
            wrap_angle(math.radians(rows["stabilizer.yaw"][i]))
        )
        for j, c in enumerate(("gyro.x", "gyro.y", "gyro.z")):
            rows[c][i] = math.degrees(w_b[j]) + rng.normal(0.0, gyro_noise_dps)
        rows["acc.z"][i] = f_B[2] / (m * GRAVITY) + rng.normal(0.0, acc_noise_g)

        # --- excitation controller ---
        ramp = min(t / spin_up, 1.0)
        phi_ref, _ = _multisine(t, tilt_amplitude * ramp, f_roll, ph["r"])
        theta_ref, _ = _multisine(t, tilt_amplitude * ramp, f_pitch, ph["p"])
        r_ms, _ = _multisine(t, yaw_rate_amplitude * ramp, f_yaw, ph["y"])
        r_ref = yaw_rate * ramp + r_ms
        z_ref, _ = _multisine(t, z_amplitude, f_z, ph["z"])
        R = rotation_body_to_world(euler)
        v_world = R @ V
        ax_d = -kp_xy * x[0] - kd_xy * v_world[0]
        ay_d = -kp_xy * x[1] - kd_xy * v_world[1]
        cpsi, spsi = math.cos(psi), math.sin(psi)
        # small-angle inverse of 2.90 for the position loop (thesis pitch sign)
        theta_ref += float(np.clip(-(cpsi * ax_d + spsi * ay_d) / GRAVITY, -0.1, 0.1))
        phi_ref += float(np.clip((spsi * ax_d - cpsi * ay_d) / GRAVITY, -0.1, 0.1))
        az_d = kp_z * (1.0 + z_ref - x[2]) - kd_z * v_world[2]
        U1 = m * (GRAVITY + az_d) / max(math.cos(phi) * math.cos(theta), 0.5)
        # Euler-rate demands mapped to right-handed body rates through 2.17 (euler_rates is
        # linear in the body rates, so its matrix comes from the unit vectors)
        euler_rate_d = np.array(
            [
                kp_att / kd_att * (phi_ref - phi),
                kp_att / kd_att * (theta_ref - theta),
                r_ref,
            ]
        )
        W = euler_rates(np.broadcast_to(euler, (3, 3)), np.eye(3)).T
        rate_d = np.linalg.solve(W, euler_rate_d)
        gains = np.array([kd_att, kd_att, kr])
        alpha = gains * (rate_d - w_b)
        tau = I_S @ alpha + np.cross(w_b, I_S @ w_b)  # computed torque, right-handed
        U = np.array([U1, tau[0], -tau[1], tau[2]])  # U3 is the moment about −y (frames.py)
        w_des, _ = inverse_mix(U, vehicle)
        # lead on the known rotor lag: the rotors' effective time constant becomes T_c/lag_gain,
        # which keeps the attitude loop ahead of the gyroscopic nutation ≈ (I_zz/I_xx)·r
        w_cmd = np.clip(omega + lag_gain * (w_des - omega), vehicle.omega_min, vehicle.omega_max)
        pwm = np.clip(np.round(pmap.pwm(w_cmd)), 0, PWM_MAX_16BIT)
        for j in range(4):
            rows[f"motor.m{j + 1}"][i] = pwm[j]
        w_cmd = np.maximum(pmap.omega(pwm), 0.0)  # the rotors see the integer PWM

        # --- plant: RK4 substeps, rotor speed at each substep midpoint (exact 2.88) ---
        for _ in range(n_sub):
            w_mid = rotor_lag_step(omega, w_cmd, 0.5 * h, vehicle.T_c_up, vehicle.T_c_down)
            k1 = deriv(x, w_mid)
            k2 = deriv(x + 0.5 * h * k1, w_mid)
            k3 = deriv(x + 0.5 * h * k2, w_mid)
            k4 = deriv(x + h * k3, w_mid)
            x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            omega = rotor_lag_step(omega, w_cmd, h, vehicle.T_c_up, vehicle.T_c_down)
        if not np.all(np.isfinite(x)) or abs(x[3]) > 1.2 or abs(x[4]) > 1.2:
            raise ValueError(
                f"generate_flight_log: vehicle {vehicle.name} left the flight envelope at "
                f"t = {t:.2f} s; reduce tilt_amplitude or yaw_rate"
            )
    fmt = {c: "%.5f" for c in FLIGHT_COLUMNS}
    fmt.update({"timestamp": "%d", "acc.z": "%.6f"})
    fmt.update({f"motor.m{j}": "%d" for j in range(1, 5)})
    return write_csv(path, rows, fmt)
