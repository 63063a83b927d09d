"""Thrust factor, counter-torque factor and inertias from a flight log (Ch 2.6.3, eq 2.92).

Steps (log format in :mod:`aerialftc.sysid.common`):

1. Rotor speeds. Each logged ``motor.m*`` PWM is turned into a commanded speed by the inverse of
   the PWM map (2.86 / 2.87) and passed through the rotor lag (2.88,
   :func:`aerialftc.systems.rotors.rotor_lag_step`) with T_c_up / T_c_down, giving ω_ri^act at the
   sample times (the command logged at sample i is held until sample i+1).
2. Thrust factor k from the Z row of 2.92, Z̈ + g = k·Σω²·cosθ·cosφ/m. Z̈ is taken from the
   accelerometer: acc.z is the specific force along body z, so Z̈ + g = cosθ·cosφ·g·acc.z and the
   Z row reduces to m·g·acc.z = k·Σω² — linear least squares, no differentiation. (A second
   estimate ``k_position`` from Z̈ by double Savitzky-Golay differentiation of stateEstimate.z
   is reported as a cross-check; it is far noisier.)
3. Inertias and c_Q given k. The thesis writes the rotational rows of 2.92 in Euler-angle rates
   with the small-angle approximation and without the rotor gyroscopic torque. At the rates an
   informative log needs, both cost more than the 2 % asked for, so the rows are used in their
   exact body-rate form (Euler's equations 2.83-2.85, gyro = right-handed p, q, r):

       I_xx ṗ = k l_f (−ω1² − ω2² + ω3² + ω4²) + (I_yy − I_zz) q r + I_r q ω̄
       I_yy q̇ = −k l_s (ω1² − ω2² − ω3² + ω4²) + (I_zz − I_xx) p r − I_r p ω̄
       I_zz ṙ = c_Q (−ω1² + ω2² − ω3² + ω4²) + (I_xx − I_yy) p q

   (the −k l_s: the pitch moment U3 is about −y, see aerialftc.frames; ω̄ = −ω1 + ω2 − ω3 + ω4 in
   rad/s, 2.44-2.45). The unknowns (I_xx, I_yy, I_zz, c_Q, I_r) are fitted jointly by
   scipy.optimize.least_squares on the angular-acceleration residuals (the form of Figs 2.9-2.10),
   each axis weighted by its residual spread, started from the linear torque-form solution.
   Angular accelerations come from a Savitzky-Golay differentiator (cubic, ``smoothing_window``
   seconds) applied to the gyro; every regressor is smoothed by the same Savitzky-Golay filter,
   so the filter's attenuation cancels between the two sides of each equation.

Identifiability: in the yaw row alone c_Q and I_zz appear only as c_Q/I_zz (its own coupling
(I_xx − I_yy)/I_zz is ≈ 0.003 for the Crazyflie, far too weak to separate them). I_zz is fixed by
the roll and pitch rows instead, through the Coriolis terms (I_yy − I_zz)·q·r and
(I_zz − I_xx)·p·r — which needs a yaw rate at the same time as roll and pitch rates (the
excitation of :func:`aerialftc.sysid.generate.generate_flight_log`). The ratio c_Q/I_zz is
reported too. A log whose excitation leaves an estimate's 95 % interval wider than
``max_rel_ci`` raises ValueError rather than returning a number.

Confidence intervals are Student-t 95 % intervals from the least-squares Jacobian, inflated by
the residuals' autocorrelation over the smoothing window (the smoothed residuals are not white).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import savgol_filter

from aerialftc.outputs import write_json
from aerialftc.sysid.common import (
    check_timestamps,
    confidence_interval,
    correlation_inflation,
    covariance_from_jacobian,
    derivative,
    format_table,
    odd_window,
    read_csv_columns,
    smooth,
)
from aerialftc.sysid.rotor import RotorFit, load_rotor_fit
from aerialftc.systems.rotors import rotor_lag_step
from aerialftc.vehicles import CRAZYFLIE, GRAVITY, ROTOR_SPIN, RPM_TO_RAD_S, PwmMap

FLIGHT_COLUMNS = (
    "timestamp",
    "stateEstimate.x",
    "stateEstimate.y",
    "stateEstimate.z",
    "stabilizer.roll",
    "stabilizer.pitch",
    "stabilizer.yaw",
    "gyro.x",
    "gyro.y",
    "gyro.z",
    "acc.z",
    "motor.m1",
    "motor.m2",
    "motor.m3",
    "motor.m4",
)
ROLL_ROW = np.array([-1.0, -1.0, 1.0, 1.0])  # 2.47 row 2 / (k l_f)
PITCH_ROW = np.array([1.0, -1.0, -1.0, 1.0])  # 2.47 row 3 / (k l_s)
YAW_ROW = np.array([-1.0, 1.0, -1.0, 1.0])  # 2.47 row 4 / c_Q
MIN_RATE_STD_DPS = 2.0  # deg/s (4× a typical gyro noise): below this an axis is not excited
POLYORDER = 3
PARAMS = ("I_xx", "I_yy", "I_zz", "c_Q", "I_r")


@dataclass(frozen=True, eq=False)
class FlightLog:
    """A flight log in SI units and thesis angles (see :mod:`aerialftc.sysid.common`)."""

    t: np.ndarray  # s
    position: np.ndarray  # (n, 3) m
    euler: np.ndarray  # (n, 3) rad: φ, θ (thesis sign), ψ
    gyro: np.ndarray  # (n, 3) rad/s, right-handed body rates
    acc_z: np.ndarray  # g
    pwm: np.ndarray  # (n, 4)


def read_flight_log(path) -> FlightLog:
    """Read and validate a flight CSV with the Crazyflie log-variable columns."""
    c = read_csv_columns(path, FLIGHT_COLUMNS, kind="flight", min_rows=10)
    check_timestamps(c["timestamp"], kind="flight", uniform=True)
    pwm = np.stack([c[f"motor.m{j}"] for j in range(1, 5)], axis=1)
    if np.any(pwm < 0) or np.any(pwm > 65535):
        raise ValueError("flight log: motor.m1..m4 must lie in 0..65535 (16-bit PWM)")
    return FlightLog(
        t=c["timestamp"] / 1000.0,
        position=np.stack([c[f"stateEstimate.{a}"] for a in "xyz"], axis=1),
        euler=np.radians(
            np.stack([c[f"stabilizer.{a}"] for a in ("roll", "pitch", "yaw")], axis=1)
        ),
        gyro=np.radians(np.stack([c[f"gyro.{a}"] for a in "xyz"], axis=1)),
        acc_z=c["acc.z"],
        pwm=pwm,
    )


def rotor_speeds(pwm, dt, pwm_map: PwmMap, T_c_up: float, T_c_down: float):
    """ω_ri^act (RPM) at each sample from logged PWM: inverse map (2.86) then the lag (2.88).

    ``pwm`` (n, 4) is the command logged at each sample and held until the next; ``dt`` the
    sample period (s). The first sample is taken as steady (ω = the commanded speed).
    """
    cmd = np.maximum(pwm_map.omega(np.asarray(pwm, dtype=float)), 0.0)
    omega = np.empty_like(cmd)
    omega[0] = cmd[0]
    for i in range(len(cmd) - 1):
        omega[i + 1] = rotor_lag_step(omega[i], cmd[i], dt, T_c_up, T_c_down)
    return omega


@dataclass(frozen=True)
class FlightFit:
    """Identified k, c_Q, inertias (and I_r), with 95 % intervals and fit residuals."""

    k: float  # N/RPM²
    k_ci: tuple[float, float]
    c_Q: float  # N·m/RPM²
    c_Q_ci: tuple[float, float]
    I_xx: float  # kg·m²
    I_xx_ci: tuple[float, float]
    I_yy: float
    I_yy_ci: tuple[float, float]
    I_zz: float
    I_zz_ci: tuple[float, float]
    I_r: float  # kg·m², rotor inertia (nuisance parameter of the gyroscopic torque)
    I_r_ci: tuple[float, float]
    c_Q_over_I_zz: float  # 1/(s²·RPM²), identifiable from the yaw row alone
    c_Q_over_I_zz_ci: tuple[float, float]
    k_position: float  # N/RPM², cross-check from stateEstimate.z
    residual_z_rms: float  # m/s², Z row
    residual_roll_rms: float  # rad/s², roll row
    residual_pitch_rms: float  # rad/s²
    residual_yaw_rms: float  # rad/s²
    mass: float  # kg, as given
    arm_length: float  # m, l_f = l_s used
    pwm_coeffs: tuple[float, ...]  # rotor model used for ω
    T_c_up: float
    T_c_down: float
    smoothing_window: float  # s, Savitzky-Golay window
    trim: float  # s, left out at each end
    n_samples: int

    def to_json_dict(self) -> dict:
        d = {}
        for name in ("k", "c_Q", "I_xx", "I_yy", "I_zz", "I_r", "c_Q_over_I_zz"):
            d[name] = getattr(self, name)
            d[name + "_ci"] = list(getattr(self, name + "_ci"))
        d.update(
            k_position=self.k_position,
            residuals={
                "Z": self.residual_z_rms,
                "roll": self.residual_roll_rms,
                "pitch": self.residual_pitch_rms,
                "yaw": self.residual_yaw_rms,
            },
            mass=self.mass,
            arm_length=self.arm_length,
            rotor={
                "pwm_coeffs": list(self.pwm_coeffs),
                "T_c_up": self.T_c_up,
                "T_c_down": self.T_c_down,
            },
            smoothing={
                "method": "Savitzky-Golay",
                "polyorder": POLYORDER,
                "window_s": self.smoothing_window,
            },
            n_samples=self.n_samples,
        )
        return d

    def table(self) -> str:
        rows = [
            ("k", self.k, self.k_ci, "N/RPM^2"),
            ("c_Q", self.c_Q, self.c_Q_ci, "N m/RPM^2"),
            ("I_xx", self.I_xx, self.I_xx_ci, "kg m^2"),
            ("I_yy", self.I_yy, self.I_yy_ci, "kg m^2"),
            ("I_zz", self.I_zz, self.I_zz_ci, "kg m^2"),
            ("I_r", self.I_r, self.I_r_ci, "kg m^2"),
            ("c_Q/I_zz", self.c_Q_over_I_zz, self.c_Q_over_I_zz_ci, "1/(s^2 RPM^2)"),
        ]
        tail = (
            f"\nk from stateEstimate.z (cross-check): {self.k_position:.6g} N/RPM^2"
            f"\nresiduals (rms): Z {self.residual_z_rms:.4g} m/s^2, roll "
            f"{self.residual_roll_rms:.4g}, pitch {self.residual_pitch_rms:.4g}, yaw "
            f"{self.residual_yaw_rms:.4g} rad/s^2 over {self.n_samples} samples"
        )
        return format_table("flight fit (eq 2.92)", rows) + tail


# --------------------------------------------------------------------------------------------
def _rotor_model(rotor):
    if rotor is None:  # the thesis's Crazyflie rotor (2.86, Table 2.3)
        return CRAZYFLIE.pwm_map, CRAZYFLIE.T_c_up, CRAZYFLIE.T_c_down
    if isinstance(rotor, RotorFit):
        return rotor.pwm_map(), rotor.T_c_up, rotor.T_c_down
    raise ValueError(f"rotor must be a RotorFit or None, got {type(rotor).__name__}")


def _signals(log: FlightLog, arm_length, rotor, smoothing_window, trim):
    """Smoothed regressors and measured accelerations, trimmed at both ends."""
    dt = float(np.median(np.diff(log.t)))
    pwm_map, T_up, T_down = _rotor_model(rotor)
    omega = rotor_speeds(log.pwm, dt, pwm_map, T_up, T_down)
    win = odd_window(smoothing_window, dt, POLYORDER)
    n_trim = max(int(round(trim / dt)), win)
    if len(log.t) < 2 * n_trim + 10 * win:
        raise ValueError(
            f"flight log has {len(log.t)} samples; need at least {2 * n_trim + 10 * win} "
            f"({trim:g} s trimmed at each end plus 10 smoothing windows)"
        )
    keep = slice(n_trim, len(log.t) - n_trim)
    p, q, r = log.gyro.T
    w2 = omega**2
    wbar = (omega @ -ROTOR_SPIN) * RPM_TO_RAD_S  # 2.45, rad/s
    raw = {
        "roll_u": arm_length * (w2 @ ROLL_ROW),
        "pitch_u": -arm_length * (w2 @ PITCH_ROW),
        "yaw_u": w2 @ YAW_ROW,
        "qr": q * r,
        "pr": p * r,
        "pq": p * q,
        "q_wbar": q * wbar,
        "p_wbar": p * wbar,
    }
    s = {name: smooth(v, win, POLYORDER)[keep] for name, v in raw.items()}
    acc = derivative(log.gyro, win, POLYORDER, dt)[keep]
    s["pdot"], s["qdot"], s["rdot"] = acc.T
    s["w2_sum"] = w2.sum(axis=1)[keep]
    s["acc_z"] = log.acc_z[keep]
    c = np.cos(log.euler[:, 0]) * np.cos(log.euler[:, 1])
    z_dd = savgol_filter(log.position[:, 2], win, POLYORDER, deriv=2, delta=dt, mode="interp")
    s["z_dd"], s["tilt"] = z_dd[keep], c[keep]
    s["gyro"] = log.gyro[keep]
    s["t"] = log.t[keep]
    return s, win


def _predict(theta, s, k):
    """Angular accelerations of the three rotational rows for θ = (I_xx, I_yy, I_zz, c_Q, I_r)."""
    I_xx, I_yy, I_zz, c_Q, I_r = theta
    pdot = (k * s["roll_u"] + (I_yy - I_zz) * s["qr"] + I_r * s["q_wbar"]) / I_xx
    qdot = (k * s["pitch_u"] + (I_zz - I_xx) * s["pr"] - I_r * s["p_wbar"]) / I_yy
    rdot = (c_Q * s["yaw_u"] + (I_xx - I_yy) * s["pq"]) / I_zz
    return pdot, qdot, rdot


def _linear_start(s, k):
    """Torque-form linear least squares for θ (equation-error start for the nonlinear fit)."""
    z = np.zeros_like(s["pdot"])
    blocks = [
        (np.stack([s["pdot"], -s["qr"], s["qr"], z, -s["q_wbar"]], 1), k * s["roll_u"]),
        (np.stack([s["pr"], s["qdot"], -s["pr"], z, s["p_wbar"]], 1), k * s["pitch_u"]),
        (np.stack([-s["pq"], s["pq"], s["rdot"], -s["yaw_u"], z], 1), z),
    ]
    A, b = [], []
    for Ai, bi in blocks:
        scale = np.std(np.concatenate([Ai[:, :3].ravel(), bi])) or 1.0
        A.append(Ai / scale)
        b.append(bi / scale)
    A, b = np.concatenate(A), np.concatenate(b)
    col = np.linalg.norm(A, axis=0)
    col[col == 0] = 1.0
    theta, *_ = np.linalg.lstsq(A / col, b, rcond=None)
    return theta / col


def fit_flight(
    log: FlightLog,
    mass: float,
    arm_length: float | None = None,
    rotor: RotorFit | None = None,
    *,
    smoothing_window: float = 0.04,
    trim: float = 0.5,
    max_rel_ci: float = 0.1,
) -> FlightFit:
    """Identify k, I_xx, I_yy, I_zz, c_Q (and I_r) from a flight log (eq 2.92, module doc).

    Parameters
    ----------
    log : FlightLog
    mass : kg, total flying mass m (quadrotor plus a resting arm).
    arm_length : m, l_f = l_s; default the Crazyflie's 0.032 (Tables 2.2-2.3).
    rotor : RotorFit from :func:`aerialftc.sysid.rotor.fit_rotor`; default the thesis's Crazyflie
        rotor (2.86, T_c_up = 0.070 s, T_c_down = 0.095 s).
    smoothing_window : s, Savitzky-Golay (cubic) window of the differentiator and regressors.
    trim : s dropped at each end (the lag's unknown initial state, filter edges).
    max_rel_ci : largest accepted 95 % half-width relative to the estimate for k, I_xx, I_yy,
        I_zz, c_Q; a wider one raises ValueError (the log does not identify the parameter).

    Returns
    -------
    FlightFit
    """
    if not (math.isfinite(mass) and mass > 0):
        raise ValueError(f"mass must be positive, got {mass!r}")
    arm_length = CRAZYFLIE.l_f if arm_length is None else float(arm_length)
    if not (math.isfinite(arm_length) and arm_length > 0):
        raise ValueError(f"arm_length must be positive, got {arm_length!r}")
    if not smoothing_window > 0:
        raise ValueError(f"smoothing_window must be positive, got {smoothing_window!r}")
    s, win = _signals(log, arm_length, rotor, smoothing_window, trim)
    for axis, name in enumerate(("gyro.x", "gyro.y", "gyro.z")):
        std = math.degrees(float(np.std(s["gyro"][:, axis])))
        if std < MIN_RATE_STD_DPS:
            what = ("roll", "pitch", "yaw")[axis]
            raise ValueError(
                f"flight log: no {what} excitation ({name} std {std:.2g} deg/s < "
                f"{MIN_RATE_STD_DPS:g}); {what} parameters are not identifiable"
            )
    n = len(s["t"])

    # --- k from the Z row of 2.92 with Z̈ + g = cosθ cosφ g acc.z (accelerometer) ---
    thrust = mass * GRAVITY * s["acc_z"]
    A = s["w2_sum"][:, None]
    k = float(np.linalg.lstsq(A, thrust, rcond=None)[0][0])
    res_T = A[:, 0] * k - thrust
    cov_k, dof = covariance_from_jacobian(A, res_T, 1)
    k_ci = confidence_interval(k, math.sqrt(cov_k[0, 0]), dof)
    res_z = res_T * s["tilt"] / mass  # the same residual as Z̈ (m/s²)
    zpos = s["z_dd"] + GRAVITY
    reg = s["w2_sum"] * s["tilt"] / mass
    k_position = float(reg @ zpos / (reg @ reg))

    # --- I_xx, I_yy, I_zz, c_Q, I_r from the rotational rows given k ---
    theta0 = _linear_start(s, k)
    if not np.all(theta0[:4] > 0):
        raise ValueError(
            "flight log: the rotational rows give non-physical inertias (check pitch sign "
            "conventions and the excitation)"
        )
    scale = np.abs(theta0)
    scale[4] = max(scale[4], 1e-3 * scale[0])
    meas = np.concatenate([s["pdot"], s["qdot"], s["rdot"]])

    def raw_residual(x):
        return np.concatenate(_predict(x * scale, s, k)) - meas

    e0 = raw_residual(theta0 / scale).reshape(3, n)
    sigma = np.sqrt(np.mean(e0**2, axis=1))
    weights = np.repeat(1.0 / sigma, n)
    res = least_squares(lambda x: raw_residual(x) * weights, theta0 / scale, method="lm")
    theta = res.x * scale
    e = raw_residual(res.x).reshape(3, n)
    inflation = max(correlation_inflation(e[i] / sigma[i], 2 * win) for i in range(3))
    cov, dof = covariance_from_jacobian(res.jac, res.fun, len(theta), inflation)
    cov = cov * np.outer(scale, scale)
    std = np.sqrt(np.diag(cov))
    cis = {name: confidence_interval(theta[j], std[j], dof) for j, name in enumerate(PARAMS)}
    # ratio c_Q/I_zz with its delta-method interval
    ratio = theta[3] / theta[2]
    g = np.array([0.0, 0.0, -theta[3] / theta[2] ** 2, 1.0 / theta[2], 0.0])
    ratio_ci = confidence_interval(ratio, math.sqrt(float(g @ cov @ g)), dof)

    for name, value, ci in [("k", k, k_ci)] + [
        (p, theta[j], cis[p]) for j, p in enumerate(PARAMS[:4])
    ]:
        rel = 0.5 * (ci[1] - ci[0]) / abs(value)
        if not (value > 0 and rel <= max_rel_ci):
            hint = (
                " (excite the yaw rate together with roll and pitch rates)"
                if name in ("I_zz", "c_Q")
                else ""
            )
            raise ValueError(
                f"flight log does not identify {name}: estimate {value:.3g}, 95% CI ±{rel:.0%}"
                f" > {max_rel_ci:.0%}{hint}"
            )
    return FlightFit(
        k=k,
        k_ci=k_ci,
        c_Q=float(theta[3]),
        c_Q_ci=cis["c_Q"],
        I_xx=float(theta[0]),
        I_xx_ci=cis["I_xx"],
        I_yy=float(theta[1]),
        I_yy_ci=cis["I_yy"],
        I_zz=float(theta[2]),
        I_zz_ci=cis["I_zz"],
        I_r=float(theta[4]),
        I_r_ci=cis["I_r"],
        c_Q_over_I_zz=float(ratio),
        c_Q_over_I_zz_ci=ratio_ci,
        k_position=k_position,
        residual_z_rms=float(np.sqrt(np.mean(res_z**2))),
        residual_roll_rms=float(np.sqrt(np.mean(e[0] ** 2))),
        residual_pitch_rms=float(np.sqrt(np.mean(e[1] ** 2))),
        residual_yaw_rms=float(np.sqrt(np.mean(e[2] ** 2))),
        mass=float(mass),
        arm_length=arm_length,
        pwm_coeffs=tuple(_rotor_model(rotor)[0].coeffs),
        T_c_up=float(_rotor_model(rotor)[1]),
        T_c_down=float(_rotor_model(rotor)[2]),
        smoothing_window=float(smoothing_window),
        trim=float(trim),
        n_samples=n,
    )


# --------------------------------------------------------------------------------------------
def plot_flight_fit(fit: FlightFit, log: FlightLog, out_dir) -> list[Path]:
    """PNGs like Figs 2.9 / 2.10: measured vs fitted Z, roll, pitch and yaw accelerations."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rotor = RotorFit.from_json_dict(
        {"pwm_coeffs": fit.pwm_coeffs, "T_c_up": fit.T_c_up, "T_c_down": fit.T_c_down}
    )
    s, _ = _signals(log, fit.arm_length, rotor, fit.smoothing_window, fit.trim)
    theta = (fit.I_xx, fit.I_yy, fit.I_zz, fit.c_Q, fit.I_r)
    pred = _predict(theta, s, fit.k)
    z_meas = s["tilt"] * GRAVITY * s["acc_z"] - GRAVITY
    z_pred = fit.k * s["w2_sum"] * s["tilt"] / fit.mass - GRAVITY
    panels = [
        ("flight_thrust.png", "Z acceleration (m/s²), thrust factor k (a)", z_meas, z_pred),
        ("flight_roll.png", "roll acceleration ṗ (rad/s²), I_xx (b)", s["pdot"], pred[0]),
        (
            "flight_pitch.png",
            "pitch acceleration q̇ (rad/s², right-handed), I_yy (c)",
            s["qdot"],
            pred[1],
        ),
        ("flight_yaw.png", "yaw acceleration ṙ (rad/s²), I_zz and c_Q (d)", s["rdot"], pred[2]),
    ]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for fname, title, meas, model in panels:
        fig, ax = plt.subplots(figsize=(9, 3.5))
        ax.plot(s["t"], meas, "-", lw=0.6, label="measured")
        ax.plot(s["t"], model, "--", lw=0.8, label="identified model (2.92)")
        ax.set(xlabel="time (s)", title=title)
        ax.legend(loc="upper right")
        paths.append(out_dir / fname)
        fig.savefig(paths[-1], dpi=120, bbox_inches="tight")
        plt.close(fig)
    return paths


def run_flight(
    log_path, mass, arm_length=None, rotor_json=None, out_json=None, plot_dir=None
) -> FlightFit:
    """Read, fit, write ``out_json`` (:meth:`FlightFit.to_json_dict`) if given, optionally plot."""
    log = read_flight_log(log_path)
    rotor = None if rotor_json is None else load_rotor_fit(rotor_json)
    fit = fit_flight(log, mass, arm_length, rotor)
    if out_json is not None:
        out_json = Path(out_json)
        out_json.parent.mkdir(parents=True, exist_ok=True)
        write_json(out_json, fit.to_json_dict())  # strict JSON
    if plot_dir is not None:
        plot_flight_fit(fit, log, plot_dir)
    return fit
