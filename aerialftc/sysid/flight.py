"""Thrust factor, counter-torque factor and inertias from a flight log (Ch 2.6.3, eq 2.92).

Steps (log formats and names in :mod:`aerialftc.sysid.logvars`):

1. Rotor speeds. Each PWM (logged, or reconstructed from the controller's outputs) is turned
   into a commanded speed by the inverse of the PWM map (2.86 / 2.87) and passed through the
   rotor lag (2.88, :func:`aerialftc.systems.rotors.rotor_lag_step`) with T_c_up / T_c_down,
   giving ω_ri^act at the sample times (the command logged at sample i is held until sample
   i+1). Each segment between logging gaps starts steady and is smoothed on its own.
2. Thrust factor k from the Z row of 2.92, Z̈ + g = k·Σω²·cosθ·cosφ/m. Z̈ is taken from the
   accelerometer: acc.z is the specific force along body z, so Z̈ + g = cosθ·cosφ·g·acc.z and the
   Z row reduces to m·g·acc.z = k·Σω², linear least squares with no differentiation. A log
   without ``acc.z`` gives k from Z̈ by double Savitzky-Golay differentiation of the position
   (``k_position``, reported as a cross-check otherwise; far noisier).
3. Inertias and c_Q given k, from the rotational rows of 2.92 in their exact body-rate form
   (Euler's equations 2.83-2.85, gyro = right-handed p, q, r):

       I_xx ṗ = k l_f (−ω1² − ω2² + ω3² + ω4²) + (I_yy − I_zz) q r + I_r q ω̄
       I_yy q̇ = −k l_s (ω1² − ω2² − ω3² + ω4²) + (I_zz − I_xx) p r − I_r p ω̄
       I_zz ṙ = c_Q (−ω1² + ω2² − ω3² + ω4²) + (I_xx − I_yy) p q

   (the −k l_s: the pitch moment U3 is about −y, see aerialftc.frames; ω̄ = −ω1 + ω2 − ω3 + ω4 in
   rad/s, 2.44-2.45). Each row used also carries a constant torque offset b_x, b_y, b_z (N·m):
   a centre-of-mass offset or a payload gives a steady torque that the Lee controller's
   integral term holds, with no angular acceleration; without b the real log 206 gave
   I_yy ≈ 4e-5 kg·m² at R² 0.1 instead of 1.3e-5 at R² 0.5. The free unknowns are fitted by
   scipy.optimize.least_squares on the angular-acceleration residuals of the rows they are fitted
   on (I_xx, I_yy, I_r: roll and pitch rows; I_zz: all three; c_Q: yaw; Figs 2.9-2.10), each row
   weighted by its residual spread, started from the linear torque-form solution. I_xx and I_yy
   are not fitted on the yaw row: their coupling there is weak, and a held c_Q would bias them
   through it. Angular accelerations come
   from a Savitzky-Golay differentiator (cubic, ``smoothing_window`` seconds) of the gyro; every
   regressor is smoothed by the same filter, so its attenuation cancels between the two sides.

Partial fits. ``fit`` names the parameters to fit (default all of k, I_xx, I_yy, I_zz, c_Q,
I_r), ``fix`` gives values to hold (also T_c_up, T_c_down of the rotor lag); any other parameter
is held at the reference vehicle's value (:data:`REFERENCE`, Förster's identified Crazyflie
inertia with the thesis's k, c_Q and I_r). A parameter the log cannot identify (its axis not
excited, a non-physical value, or a 95 % interval wider than ``max_rel_ci`` of the value) is
reported as not identified with the reason, held at the reference value, and the others are
fitted again without it; the fit fails only when nothing is identified.

Identifiability: in the yaw row c_Q and I_zz appear only as c_Q/I_zz (its own coupling
(I_xx − I_yy)/I_zz is ≈ 0.003 for the Crazyflie); I_zz is fixed by the roll and pitch rows
through (I_yy − I_zz)·q·r and (I_zz − I_xx)·p·r, which needs a yaw rate at the same time as roll
and pitch rates. The ratio c_Q/I_zz is reported too.

Uncertainty (:mod:`aerialftc.sysid.uncertainty`): each interval is the hull of the Student-t
95 % interval from the least-squares Jacobian (inflated for the residuals' autocorrelation) and
a moving-block bootstrap over the log's samples (k and the inertias refitted together on each
replicate, so k's uncertainty reaches the inertias). Every estimate is proportional to the mass
entered when k is fitted (k from m·g·acc.z, the inertias through k): the fit reports
d ln(p) / d ln(m) for each parameter. Without logged PWMs k only checks the firmware's thrust
curve against the PWM map used (it is a consistency check, not an identification).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import savgol_filter

from aerialftc.sysid.common import (
    confidence_interval,
    correlation_inflation,
    covariance_from_jacobian,
    derivative,
    odd_window,
    smooth,
)
from aerialftc.sysid.logvars import FLIGHT_COLUMNS, PWM_SOURCE_TEXT, CrazyflieLog, read_flight_log
from aerialftc.sysid.results import PARAMS, POLYORDER, REFERENCE, Estimate, FlightFit
from aerialftc.sysid.rotor import RotorFit, load_rotor_fit
from aerialftc.sysid.uncertainty import block_bootstrap
from aerialftc.systems.rotors import rotor_lag_step
from aerialftc.vehicles import CRAZYFLIE, GRAVITY, PWM_MAX_16BIT, ROTOR_SPIN, RPM_TO_RAD_S

ROLL_ROW = np.array([-1.0, -1.0, 1.0, 1.0])  # 2.47 row 2 / (k l_f)
PITCH_ROW = np.array([1.0, -1.0, -1.0, 1.0])  # 2.47 row 3 / (k l_s)
YAW_ROW = np.array([-1.0, 1.0, -1.0, 1.0])  # 2.47 row 4 / c_Q
MIN_RATE_STD_DPS = 2.0  # deg/s (4× a typical gyro noise): below this an axis is not excited
ROT = PARAMS[1:]  # the rotational unknowns θ
OFFSETS = ("b_x", "b_y", "b_z")  # N·m, constant torque offset of the roll, pitch, yaw rows
THETA = ROT + OFFSETS
LAG = ("T_c_up", "T_c_down")
# rows each rotational parameter is fitted on, and the rate axis that excites it
ROW_OF = {"roll": 0, "pitch": 1, "yaw": 2}
PARAM_ROWS = {  # I_xx, I_yy also enter the yaw row, too weakly to fit them there (module doc)
    "I_xx": ("roll", "pitch"),
    "I_yy": ("roll", "pitch"),
    "I_zz": ("roll", "pitch", "yaw"),
    "c_Q": ("yaw",),
    "I_r": ("roll", "pitch"),
}
EXCITED_BY = {"I_xx": "roll", "I_yy": "pitch", "I_zz": "yaw", "c_Q": "yaw"}
RATE_OF = {"roll": "p", "pitch": "q", "yaw": "r"}


def rotor_speeds(pwm, dt, pwm_map, T_c_up: float, T_c_down: float):
    """ω_ri^act (RPM) at each sample from PWM: inverse map (2.86) then the lag (2.88).

    ``pwm`` (n, 4) is the command logged at each sample and held until the next; ``dt`` the
    sample period (s). The first sample is taken as steady (ω = the commanded speed).
    """
    cmd = np.maximum(pwm_map.omega(np.asarray(pwm, dtype=float)), 0.0)
    omega = np.empty_like(cmd)
    omega[0] = cmd[0]
    for i in range(len(cmd) - 1):
        omega[i + 1] = rotor_lag_step(omega[i], cmd[i], dt, T_c_up, T_c_down)
    return omega


# --------------------------------------------------------------------------------------------
def _rotor_model(rotor, fix=None):
    fix = fix or {}
    if rotor is None:  # the thesis's Crazyflie rotor (2.86, Table 2.3)
        base = (CRAZYFLIE.pwm_map, CRAZYFLIE.T_c_up, CRAZYFLIE.T_c_down)
    elif isinstance(rotor, RotorFit):
        base = (rotor.pwm_map(), rotor.T_c_up, rotor.T_c_down)
    else:
        raise ValueError(f"rotor must be a RotorFit or None, got {type(rotor).__name__}")
    return base[0], fix.get("T_c_up", base[1]), fix.get("T_c_down", base[2])


def _signals(log: CrazyflieLog, arm_length, rotor, smoothing_window, trim, fix=None):
    """Smoothed regressors and measured accelerations of each long enough segment, trimmed at
    both of its ends and concatenated; the segments used and dropped (times, s)."""
    dt = float(np.median(np.diff(log.t)))
    pwm_map, T_up, T_down = _rotor_model(rotor, fix)
    win = odd_window(smoothing_window, dt, POLYORDER)
    n_trim = max(int(round(trim / dt)), win)
    need = 2 * n_trim + 5 * win
    parts, used, dropped = [], [], []
    for a, b in log.segments or ((0, len(log.t)),):
        if b - a < need:
            dropped.append((float(log.t[a]), float(log.t[b - 1])))
            continue
        parts.append(
            _segment_signals(log, a, b, dt, win, n_trim, arm_length, (pwm_map, T_up, T_down))
        )
        used.append((float(log.t[a + n_trim]), float(log.t[b - n_trim - 1])))
    n_kept = sum(len(p["t"]) for p in parts)
    if n_kept < 10 * win:
        longest = max(b - a for a, b in log.segments or ((0, len(log.t)),))
        raise ValueError(
            f"flight log has {longest} samples in its longest stretch without a logging gap; "
            f"need at least {need} ({trim:g} s trimmed at each end plus 5 smoothing windows) "
            f"and {10 * win} in all"
        )
    s = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    s["segment_lengths"] = np.array([len(p["t"]) for p in parts])
    return s, win, tuple(used), tuple(dropped)


def _segment_signals(log, a, b, dt, win, n_trim, arm_length, rotor_model):
    pwm_map, T_up, T_down = rotor_model
    omega = rotor_speeds(log.pwm[a:b], dt, pwm_map, T_up, T_down)
    keep = slice(n_trim, b - a - n_trim)
    gyro = log.gyro[a:b]
    p, q, r = gyro.T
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
    acc = derivative(gyro, win, POLYORDER, dt)[keep]
    s["pdot"], s["qdot"], s["rdot"] = acc.T
    s["w2_sum"] = w2.sum(axis=1)[keep]
    s["acc_z"] = (log.acc_z[a:b] if log.acc_z is not None else np.full(b - a, np.nan))[keep]
    euler = log.euler[a:b]
    c = np.cos(euler[:, 0]) * np.cos(euler[:, 1])
    z = log.position[a:b, 2]
    z_dd = savgol_filter(z, win, POLYORDER, deriv=2, delta=dt, mode="interp")
    s["z_dd"], s["tilt"] = z_dd[keep], c[keep]
    s["gyro"] = gyro[keep]
    s["t"] = log.t[a:b][keep]
    return s


def predict(theta, s, k):
    """Angular accelerations of the three rotational rows for θ = :data:`THETA` (the inertias,
    c_Q, I_r and the rows' constant torque offsets b_x, b_y, b_z)."""
    I_xx, I_yy, I_zz, c_Q, I_r, b_x, b_y, b_z = theta
    pdot = (k * s["roll_u"] + (I_yy - I_zz) * s["qr"] + I_r * s["q_wbar"] + b_x) / I_xx
    qdot = (k * s["pitch_u"] + (I_zz - I_xx) * s["pr"] - I_r * s["p_wbar"] + b_y) / I_yy
    rdot = (c_Q * s["yaw_u"] + (I_xx - I_yy) * s["pq"] + b_z) / I_zz
    return pdot, qdot, rdot


def _torque_blocks(s, k):
    """Torque-form rows A θ = b of the three rotational equations (θ = :data:`THETA`)."""
    z = np.zeros_like(s["pdot"])
    one = np.ones_like(z)
    return [
        (np.stack([s["pdot"], -s["qr"], s["qr"], z, -s["q_wbar"], -one, z, z], 1), k * s["roll_u"]),
        (np.stack([s["pr"], s["qdot"], -s["pr"], z, s["p_wbar"], z, -one, z], 1), k * s["pitch_u"]),
        (np.stack([-s["pq"], s["pq"], s["rdot"], -s["yaw_u"], z, z, z, -one], 1), z),
    ]


def _linear_start(s, k, free, theta_held, rows):
    """Torque-form linear least squares for the free θ (equation-error start)."""
    cols = [THETA.index(p) for p in free]
    A, b = [], []
    for j, (Ai, bi) in enumerate(_torque_blocks(s, k)):
        if j not in rows:
            continue
        held = np.delete(np.arange(len(THETA)), cols)
        rhs = bi - Ai[:, held] @ theta_held[held]
        Af = Ai[:, cols]
        scale = np.std(np.concatenate([Ai[:, :3].ravel(), bi])) or 1.0
        A.append(Af / scale)
        b.append(rhs / scale)
    A, b = np.concatenate(A), np.concatenate(b)
    norm = np.linalg.norm(A, axis=0)
    norm[norm == 0] = 1.0
    x, *_ = np.linalg.lstsq(A / norm, b, rcond=None)
    return x / norm


def fit_k(s, mass, source):
    """k by least squares from the accelerometer or the position row; (k, residual, regressor)."""
    if source == "accelerometer":
        A, y = s["w2_sum"], mass * GRAVITY * s["acc_z"]
    else:  # (Z̈ + g) m = k Σω² cosθ cosφ
        A, y = s["w2_sum"] * s["tilt"], mass * (s["z_dd"] + GRAVITY)
    if not A @ A > 0:
        raise ValueError("flight log: every rotor speed is 0 (PWMs 0): no thrust to fit k on")
    k = float(A @ y / (A @ A))
    return k, A * k - y, A


def fit_rotational(s, k, free, theta_held, rows, start=None):
    """The free entries of θ (names of :data:`THETA`) by nonlinear least squares, the others at
    ``theta_held``; (θ, least-squares result, σ per row, scale, residual function)."""
    cols = [THETA.index(p) for p in free]
    x0 = _linear_start(s, k, free, theta_held, rows) if start is None else np.asarray(start)
    x0 = np.array(x0, dtype=float)
    for j, p in enumerate(free):  # a start of 0 or NaN (degenerate data): the held value
        if p in OFFSETS:
            x0[j] = x0[j] if np.isfinite(x0[j]) else 0.0
        elif not (np.isfinite(x0[j]) and x0[j] != 0):
            x0[j] = theta_held[THETA.index(p)]
    torque = max(float(np.std(k * s["roll_u"])), float(np.std(k * s["pitch_u"])), 1e-12)
    floor = np.array([torque if p in OFFSETS else 1e-12 for p in free])
    scale = np.maximum(np.abs(x0), floor)
    meas = [s["pdot"], s["qdot"], s["rdot"]]
    n = len(s["pdot"])

    def residual(x):
        theta = theta_held.copy()
        theta[cols] = x * scale
        pred = predict(theta, s, k)
        return np.concatenate([pred[j] - meas[j] for j in rows])

    e0 = residual(x0 / scale).reshape(len(rows), n)
    sigma = np.sqrt(np.mean(e0**2, axis=1))
    sigma[sigma == 0] = 1.0
    w = np.repeat(1.0 / sigma, n)
    with np.errstate(divide="ignore", invalid="ignore"):  # a step through I = 0 is checked after
        try:
            res = least_squares(lambda x: residual(x) * w, x0 / scale, method="lm")
        except ValueError as err:  # scipy: residuals not finite at the start
            names = ", ".join(list(ROW_OF)[j] for j in rows)
            raise ValueError(
                f"flight log: the {names} row(s) cannot be fitted for {', '.join(free)} ({err})"
            ) from None
    theta = theta_held.copy()
    theta[cols] = res.x * scale
    return theta, res, sigma, scale, residual


def fit_flight(
    log: CrazyflieLog,
    mass: float,
    arm_length: float | None = None,
    rotor: RotorFit | None = None,
    *,
    fit=None,
    fix=None,
    smoothing_window: float = 0.04,
    trim: float = 0.5,
    max_rel_ci: float = 0.5,
    bootstrap: int = 200,
    block: float = 0.5,
    seed: int = 0,
) -> FlightFit:
    """Identify k, I_xx, I_yy, I_zz, c_Q (and I_r) from a flight log (eq 2.92, module doc).

    Parameters
    ----------
    log : CrazyflieLog from :func:`aerialftc.sysid.logvars.read_flight_log`.
    mass : kg, total flying mass m (quadrotor, payload, a resting arm).
    arm_length : m, l_f = l_s; default the Crazyflie's 0.032 (Tables 2.2-2.3).
    rotor : RotorFit from :func:`aerialftc.sysid.rotor.fit_rotor`; default the thesis's Crazyflie
        rotor (2.86, T_c_up = 0.070 s, T_c_down = 0.095 s).
    fit : names of the parameters to fit (default all of :data:`PARAMS`).
    fix : {name: value} held values (PARAMS, T_c_up, T_c_down); a name in both is an error.
    smoothing_window : s, Savitzky-Golay (cubic) window of the differentiator and regressors.
    trim : s dropped at each end of each segment (the lag's unknown initial state, edges).
    max_rel_ci : a fitted parameter whose 95 % half-width exceeds this fraction of its value is
        reported as not identified.
    bootstrap : moving-block bootstrap replicates (0: the Jacobian intervals alone).
    block : s, bootstrap block length (at least 5 smoothing windows).
    seed : seed of the bootstrap.

    Returns
    -------
    FlightFit. Raises ValueError (one line) for bad arguments, a log too short, or when the log
    identifies none of the parameters asked for (each reason named).
    """
    if not (math.isfinite(mass) and mass > 0):
        raise ValueError(f"mass must be positive, got {mass!r}")
    arm_length = CRAZYFLIE.l_f if arm_length is None else float(arm_length)
    if not (math.isfinite(arm_length) and arm_length > 0):
        raise ValueError(f"arm_length must be positive, got {arm_length!r}")
    if not smoothing_window > 0:
        raise ValueError(f"smoothing_window must be positive, got {smoothing_window!r}")
    want, fix = check_fit_fix(fit, fix)
    s, win, used, dropped = _signals(log, arm_length, rotor, smoothing_window, trim, fix)
    return _finish_fit(
        log, s, win, mass, arm_length, rotor, want, fix,
        dict(smoothing_window=smoothing_window, trim=trim, max_rel_ci=max_rel_ci,
             bootstrap=bootstrap, block=block, seed=seed, used=used, dropped=dropped),
    )  # fmt: skip


def check_fit_fix(fit, fix):
    """Validated ``fit`` names (tuple) and ``fix`` values (dict) (see :func:`fit_flight`)."""
    fix = dict(fix or {})
    known = PARAMS + LAG
    for name, value in fix.items():
        if name not in known:
            raise ValueError(f"cannot fix {name!r}: known parameters are {', '.join(known)}")
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise ValueError(f"fixed {name} must be a positive number, got {value!r}")
    want = tuple(PARAMS if fit is None else fit)
    for name in want:
        if name not in PARAMS:
            raise ValueError(f"cannot fit {name!r}: fittable parameters are {', '.join(PARAMS)}")
        if name in fix:
            raise ValueError(f"{name} is both fitted and fixed")
    if fit is None:
        want = tuple(p for p in PARAMS if p not in fix)
    if not want:
        raise ValueError("nothing to fit: every parameter is fixed")
    return want, fix


def _rows_for(free, std):
    """Rotational rows (0 roll, 1 pitch, 2 yaw) fitted: excited and holding a free parameter."""
    return [
        ROW_OF[axis]
        for axis in ("roll", "pitch", "yaw")
        if std[axis] >= MIN_RATE_STD_DPS and any(axis in PARAM_ROWS[p] for p in free)
    ]


def _point_fit(s, mass, k_mode, free, held, rows, win, start=None):
    """One fit: k (fitted or held) then the free rotational parameters given k."""
    out = {"free": list(free), "rows": rows}
    if k_mode in ("accelerometer", "position"):
        k, res_k, A = fit_k(s, mass, k_mode)
        infl = correlation_inflation(res_k / (np.std(res_k) or 1.0), 2 * win)
        cov_k, dof_k = covariance_from_jacobian(A[:, None], res_k, 1, infl)
        out["k_ci"] = confidence_interval(k, _std(cov_k[0, 0]), dof_k)
    else:
        k = held["k"]
    out["k"] = k
    theta = np.array([held[p] for p in ROT] + [0.0] * len(OFFSETS))
    out["cis"], out["ratio_ci"] = {}, None
    free_all = list(free) + [OFFSETS[r] for r in rows]
    out["free_all"] = free_all
    if free and rows:
        theta, res, sigma, scale, residual = fit_rotational(s, k, free_all, theta, rows, start)
        e = residual(res.x).reshape(len(rows), -1)
        infl = max(correlation_inflation(e[i] / sigma[i], 2 * win) for i in range(len(rows)))
        cov, dof = covariance_from_jacobian(res.jac, res.fun, len(free_all), infl)
        cov = cov * np.outer(scale, scale)
        for j, p in enumerate(free_all):
            out["cis"][p] = confidence_interval(theta[THETA.index(p)], _std(cov[j, j]), dof)
        if "c_Q" in free:  # c_Q/I_zz by the delta method (I_zz fitted or held)
            g = np.zeros(len(free_all))
            g[free_all.index("c_Q")] = 1.0 / theta[2]
            if "I_zz" in free:
                g[free_all.index("I_zz")] = -theta[3] / theta[2] ** 2
            used = np.nonzero(g)[0]
            var = g[used] @ cov[np.ix_(used, used)] @ g[used]  # inf where c_Q or I_zz is
            out["ratio_ci"] = confidence_interval(theta[3] / theta[2], _std(var), dof)
    out["theta"] = theta
    return out


def _std(variance) -> float:
    """A standard deviation from a covariance entry; inf where rounding made it < 0 or NaN (an
    unidentifiable direction, which the interval check then reports)."""
    v = float(variance)
    return math.sqrt(v) if v >= 0 else math.inf


def _problem(name, value, ci, max_rel_ci, log):
    """Why a fitted value is not an identification, or None."""
    if not (math.isfinite(value) and value > 0):
        where = {"k": "Z row", "I_xx": "roll row", "I_yy": "pitch row", "I_zz": "yaw row"}
        where = where.get(name, "yaw row" if name == "c_Q" else "roll and pitch rows")
        rate = {"I_xx": "p", "I_yy": "q", "I_zz": "r", "c_Q": "r"}.get(name)
        hint = (
            f": {log.signal_name(rate)} (right-handed body rate {rate}) disagrees with the "
            "torque; check its sign (a torque the model lacks, e.g. a swinging payload or "
            "rotor saturation, also gives this)"
        )
        if rate is None:
            hint = ": check acc.z (g, about 1 in hover) and the PWMs" if name == "k" else ""
        return f"non-physical {name} = {value:.3g} from the {where}{hint}"
    rel = 0.5 * (ci[1] - ci[0]) / abs(value)
    if not rel <= max_rel_ci:
        hint = " (excite the yaw rate together with roll and pitch rates)"
        hint = hint if name in ("I_zz", "c_Q") else ""
        if not math.isfinite(rel):
            return f"the log does not constrain {name} (95% CI unbounded){hint}"
        return f"estimate {value:.3g}, 95% CI ±{rel:.0%} > {max_rel_ci:.0%}{hint}"
    return None


def _finish_fit(log, s, win, mass, arm_length, rotor, want, fix, o):
    """Fit what the log identifies (module docstring), bootstrap, and build the FlightFit."""
    reference = {p: float(getattr(REFERENCE, p)) for p in PARAMS}
    held = {p: float(fix.get(p, reference[p])) for p in PARAMS}
    reasons = {}
    std = {a: math.degrees(float(np.std(s["gyro"][:, j]))) for j, a in enumerate(ROW_OF)}
    free = [p for p in ROT if p in want]
    for p in list(free):
        axes = [EXCITED_BY[p]] if p in EXCITED_BY else ["roll", "pitch"]
        if all(std[a] < MIN_RATE_STD_DPS for a in axes):
            a = axes[0]
            sig = log.signal_name(RATE_OF[a])
            reasons[p] = f"no {a} excitation ({sig} std {std[a]:.2g} deg/s < {MIN_RATE_STD_DPS:g})"
            free.remove(p)
    k_mode = "accelerometer" if log.acc_z is not None else "position"
    if "k" not in want:
        k_mode = "fixed" if "k" in fix else "held"
    dt = float(np.median(np.diff(log.t)))
    block_len = max(int(round(o["block"] / dt)), 5 * win)
    boot = None
    while True:
        rows = _rows_for(free, std)
        est = _point_fit(s, mass, k_mode, free, held, rows, win)
        fitted = {p: (est["theta"][ROT.index(p)], est["cis"][p]) for p in free if rows}
        if k_mode in ("accelerometer", "position"):
            fitted["k"] = (est["k"], est["k_ci"])
        if not fitted:
            break
        bad = {p: _problem(p, v, ci, o["max_rel_ci"], log) for p, (v, ci) in fitted.items()}
        bad = {p: why for p, why in bad.items() if why}
        if not bad and o["bootstrap"] > 0:
            boot = _bootstrap(s, mass, k_mode, est, held, win, block_len, o)
            for j, p in enumerate(boot["names"]):
                v, ci = fitted[p]
                why = _problem(p, v, _hull(ci, boot["ci"][j]), o["max_rel_ci"], log)
                if why:
                    bad[p] = why.replace("95% CI", "95% CI (bootstrap)")
        if not bad:
            break
        # drop the worst (a non-physical value first, then the widest interval) and refit
        worst = max(bad, key=lambda p: (bad[p].startswith("non-physical"), _rel(fitted[p])))
        reasons[worst] = bad[worst]
        boot = None
        if worst == "k":
            k_mode = "held"
        else:
            free.remove(worst)
    if not fitted:
        why = "; ".join(f"{p}: {r}" for p, r in reasons.items()) or "nothing to fit"
        raise ValueError(f"flight log identifies none of {', '.join(want)} ({why})")
    return _build_fit(
        log, s, win, mass, arm_length, rotor, want, fix, o, held, reasons, k_mode, est, boot
    )


def _rel(value_ci):
    v, ci = value_ci
    return 0.5 * (ci[1] - ci[0]) / abs(v) if v else math.inf


def _hull(a, b):
    return (min(a[0], b[0]), max(a[1], b[1])) if b is not None else a


def _subset(s, idx):
    return {k: v[idx] for k, v in s.items() if k != "segment_lengths"}


def _bootstrap(s, mass, k_mode, est, held, win, block_len, o):
    """Moving-block bootstrap intervals of the fitted parameters (k refitted on each replicate)."""
    free, rows = est["free"], est["rows"]
    names = (["k"] if k_mode in ("accelerometer", "position") else []) + list(free)
    start = np.array([est["theta"][THETA.index(p)] for p in est["free_all"]])

    def refit(idx):
        sub = _subset(s, idx)
        out = _point_fit(sub, mass, k_mode, free, held, rows, win, start if free else None)
        values = [out["k"]] if names and names[0] == "k" else []
        values += [out["theta"][ROT.index(p)] for p in free]
        ratio = out["theta"][3] / out["theta"][2]
        return np.array(values + [ratio])

    reps = block_bootstrap(s["segment_lengths"], block_len, o["bootstrap"], refit, o["seed"])
    lo, hi = np.percentile(reps, [2.5, 97.5], axis=0)
    return {
        "names": names,
        "ci": list(zip(lo[:-1], hi[:-1], strict=True)),
        "ratio_ci": (lo[-1], hi[-1]),
    }


def _build_fit(
    log, s, win, mass, arm_length, rotor, want, fix, o, held, reasons, k_mode, est, boot
):
    estimates = {}
    boot_ci = dict(zip(boot["names"], boot["ci"], strict=True)) if boot else {}
    for p in PARAMS:
        if p == "k" and k_mode in ("accelerometer", "position"):
            value, ci = est["k"], est["k_ci"]
        elif p in est["free"] and est["rows"]:
            value, ci = float(est["theta"][ROT.index(p)]), est["cis"][p]
        else:
            status = "fixed" if p in fix else ("not identified" if p in reasons else "held")
            value = held[p] if p in fix else None
            estimates[p] = Estimate(value, None, status, reasons.get(p, ""), held[p])
            continue
        b = boot_ci.get(p)
        b = None if b is None else (float(b[0]), float(b[1]))
        estimates[p] = Estimate(float(value), _hull(ci, b), "fitted", "", None, ci, b)
    if est["ratio_ci"] is not None:
        ratio = float(est["theta"][3] / est["theta"][2])
        b = boot["ratio_ci"] if boot else None
        b = None if b is None else (float(b[0]), float(b[1]))
        estimates["c_Q/I_zz"] = Estimate(ratio, _hull(est["ratio_ci"], b), "fitted", "", None,
                                         est["ratio_ci"], b)  # fmt: skip
    else:
        lost = "c_Q" in reasons
        estimates["c_Q/I_zz"] = Estimate(
            None,
            None,
            "not identified" if lost else "held",
            "c_Q is not identified" if lost else "",
            held["c_Q"] / held["I_zz"],
        )
    k = est["k"]
    # residuals and R² of each row with the values used
    residuals, r2 = {}, {}
    mode = "accelerometer" if log.acc_z is not None else "position"
    k_fit, res_fit, A = fit_k(s, mass, mode)
    y = A * k_fit - res_fit
    e_z = A * k - y  # thrust (N) or m·(Z̈ + g) residual with the k used
    z_scale = s["tilt"] / mass if mode == "accelerometer" else 1.0 / mass
    residuals["Z"] = float(np.sqrt(np.mean((e_z * z_scale) ** 2)))  # m/s²
    r2["Z"] = float(1.0 - (e_z @ e_z) / max(float(((y - y.mean()) ** 2).sum()), 1e-300))
    pred = predict(est["theta"], s, k)
    for j, (row, meas) in enumerate(zip(ROW_OF, (s["pdot"], s["qdot"], s["rdot"]), strict=True)):
        if j in est["rows"]:
            e = pred[j] - meas
            residuals[row] = float(np.sqrt(np.mean(e**2)))
            r2[row] = float(1.0 - (e @ e) / max(float(((meas - meas.mean()) ** 2).sum()), 1e-300))
        else:
            residuals[row], r2[row] = None, None
    # d ln p / d ln m by a refit at a 0.1 % larger mass
    h = 1e-3
    est2 = _point_fit(s, mass * (1 + h), k_mode, est["free"], held, est["rows"], win)
    sens = {}
    for p in PARAMS:
        if estimates[p].status != "fitted":
            continue
        v2 = est2["k"] if p == "k" else est2["theta"][ROT.index(p)]
        sens[p] = float(math.log(v2 / estimates[p].value) / math.log1p(h))
    notes = []
    if log.pwm_source != "logged":
        notes.append(
            f"no motor PWMs in the log: {PWM_SOURCE_TEXT[log.pwm_source]}; k is then a "
            "consistency check of the firmware's thrust curve against the PWM map used, not "
            "an identification"
        )
    capped = float(np.mean(log.pwm.max(axis=1) >= PWM_MAX_16BIT))
    if capped > 0.01:
        notes.append(
            f"a PWM is at the 65535 ceiling in {capped:.0%} of the samples: the rotors cannot "
            "give the torque asked there"
        )
    if k_mode == "position":
        notes.append("no acc.z in the log: k from the position's second derivative (noisy)")
    pwm_map, T_up, T_down = _rotor_model(rotor, fix)
    k_pos = fit_k(s, mass, "position")[0]
    return FlightFit(
        estimates=estimates,
        k_source=k_mode,
        k_position=float(k_pos),
        residuals=residuals,
        r2=r2,
        mass=float(mass),
        arm_length=float(arm_length),
        pwm_coeffs=tuple(float(c) for c in pwm_map.coeffs),
        T_c_up=float(T_up),
        T_c_down=float(T_down),
        pwm_source=log.pwm_source,
        smoothing_window=float(o["smoothing_window"]),
        trim=float(o["trim"]),
        n_samples=int(len(s["t"])),
        segments=o["used"],
        dropped=o["dropped"],
        mass_sensitivity=sens,
        torque_offsets={b: float(est["theta"][THETA.index(b)]) for b in OFFSETS},
        bootstrap=int(o["bootstrap"]) if boot else 0,
        block=float(o["block"]),
        notes=tuple(notes),
    )


def run_flight(
    log_path, mass, arm_length=None, rotor_json=None, out_json=None, plot_dir=None, **options
) -> FlightFit:
    """Read (``start``/``end`` in ``options``), fit (the other ``options`` of
    :func:`fit_flight`), write ``out_json`` (:meth:`FlightFit.to_json_dict`) if given, plot."""
    from aerialftc.outputs import write_json

    log = read_flight_log(log_path, start=options.pop("start", None), end=options.pop("end", None))
    rotor = None if rotor_json is None else load_rotor_fit(rotor_json)
    fit = fit_flight(log, mass, arm_length, rotor, **options)
    if out_json is not None:
        out_json = Path(out_json)
        out_json.parent.mkdir(parents=True, exist_ok=True)
        write_json(out_json, fit.to_json_dict())  # strict JSON
    if plot_dir is not None:
        plot_flight_fit(fit, log, plot_dir)
    return fit


# --------------------------------------------------------------------------------------------
def plot_flight_fit(fit: FlightFit, log: CrazyflieLog, out_dir) -> list[Path]:
    """PNGs like Figs 2.9 / 2.10: measured vs fitted Z, roll, pitch and yaw accelerations."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rotor = RotorFit.from_json_dict(
        {"pwm_coeffs": fit.pwm_coeffs, "T_c_up": fit.T_c_up, "T_c_down": fit.T_c_down}
    )
    s, _, _, _ = _signals(log, fit.arm_length, rotor, fit.smoothing_window, fit.trim)
    theta = np.array([fit.estimates[p].used() for p in ROT] + list(fit.torque_offsets.values()))
    k = fit.estimates["k"].used()
    pred = predict(theta, s, k)
    if log.acc_z is not None:
        z_meas = s["tilt"] * GRAVITY * s["acc_z"] - GRAVITY
    else:
        z_meas = s["z_dd"]
    z_pred = k * s["w2_sum"] * s["tilt"] / fit.mass - GRAVITY
    x = np.arange(len(s["t"])) * float(np.median(np.diff(log.t)))  # segments joined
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
        ax.plot(x, meas, "-", lw=0.6, label="measured")
        ax.plot(x, model, "--", lw=0.8, label="identified model (2.92)")
        ax.set(xlabel="time fitted (s, segments joined)", title=title)
        ax.legend(loc="upper right")
        paths.append(out_dir / fname)
        fig.savefig(paths[-1], dpi=120, bbox_inches="tight")
        plt.close(fig)
    return paths


__all__ = [
    "FLIGHT_COLUMNS",
    "PWM_SOURCE_TEXT",
    "Estimate",
    "FlightFit",
    "CrazyflieLog",
    "fit_flight",
    "plot_flight_fit",
    "read_flight_log",
    "rotor_speeds",
]
