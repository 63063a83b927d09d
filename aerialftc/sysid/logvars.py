"""The Crazyflie's log variables: names, units and signs, and a flight log read from them.

A flight log is the SD-card binary (:mod:`aerialftc.sysid.usdlog`, found by its header, no flag)
or comma-separated text with a header row (cfclient's CSV export, whose first column is
``Timestamp``, or the project's own with ``timestamp``; in ms either way). Each quantity the fit
needs is taken from the first of its names below that the log holds; other columns are ignored.

=====================  =========================================  =====  ==========================
quantity               log variables (first found wins)           unit   conversion
=====================  =========================================  =====  ==========================
position X, Y, Z       ``stateEstimate.x/.y/.z``                  m      —
                       ``stateEstimateZ.x/.y/.z`` (int16)         mm     × 1e-3
roll φ, yaw ψ          ``stabilizer.roll/.yaw``                   deg    × π/180
                       ``ctrlLee.rpyx/.rpyz``                     rad    —
pitch θ (thesis sign,  ``stabilizer.pitch`` (nose up positive)    deg    × π/180
nose up positive)      ``ctrlLee.rpyy`` (right-handed)            rad    × −1
body rates p, q, r     ``gyro.x/.y/.z``                           deg/s  × π/180
(right-handed)         ``ctrlLee.omegax/.omegay/.omegaz``         rad/s  —
specific force         ``acc.z``                                  g      —
rotor PWM 1-4          ``motor.m1`` … ``motor.m4``                —      16-bit duty cycle
                       ``pwm.m1_pwm`` … ``pwm.m4_pwm``            —      (after battery compens.)
Lee outputs            ``ctrlLee.thrustSi`` (or ``thrustSI``),    N,     right-handed torques
                       ``ctrlLee.torquex/.torquey/.torquez``      N·m
Mellinger outputs      ``ctrlMel.cmd_thrust/.cmd_roll/.cmd_pitch  —      PWM units of eq 7.1
                       /.cmd_yaw``
battery                ``pm.vbat``                                V      listed, not fitted
=====================  =========================================  =====  ==========================

Rotor numbering and positions are the firmware's and the thesis's (aerialftc.vehicles): M1
front right, M2 back right, M3 back left, M4 front left.

Without PWMs the log's controller outputs are turned into the PWMs the firmware commanded, with
no flag needed (:func:`reconstruct_pwm`): the Mellinger's commands through the legacy power
distribution (eq 7.1, :func:`aerialftc.systems.crazyflie.power_distribution`); the Lee
controller's thrust and torques through the force-torque power distribution of the firmware of
2023-24 (``power_distribution_quadrotor.c``: per-rotor forces with the arm 0.707·0.046 m and the
thrust-to-torque ratio 0.005964552 m, each force to PWM by its thrust curve
f = A·u² + B·u, u = PWM/65535, A = 0.091492681 N, B = 0.067673604 N; the highest PWM capped at
65535 by lowering all four). These are the PWMs before the firmware's battery compensation, and
the constants are the firmware defaults for the standard motors and propellers: a vehicle whose
firmware was given other values (e.g. the thrust upgrade kit) gets PWMs through the wrong curve.

Logging gaps: the SD-card logger writes some samples and then pauses (60 ms to 1.5 s in the
crazyswarm2-tools logs). A sample period longer than 1.5 × the median is a gap: the log is cut
there into segments that are fitted as separate stretches (:attr:`CrazyflieLog.segments`, reported
with their times). Inside a segment the periods must lie within ±10 % of the median.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from aerialftc.sysid.common import read_csv_table
from aerialftc.sysid.usdlog import is_usd_log, read_usd_log
from aerialftc.vehicles import PWM_MAX_16BIT

DEG = math.pi / 180.0

# (log variable, quantity, unit as logged, factor to SI and thesis signs, meaning)
VARIABLES = (
    ("stateEstimate.x", "x", "m", 1.0, "position X, world frame"),
    ("stateEstimate.y", "y", "m", 1.0, "position Y, world frame"),
    ("stateEstimate.z", "z", "m", 1.0, "position Z, world frame, up"),
    ("stateEstimateZ.x", "x", "mm", 1e-3, "position X, compressed int16"),
    ("stateEstimateZ.y", "y", "mm", 1e-3, "position Y, compressed int16"),
    ("stateEstimateZ.z", "z", "mm", 1e-3, "position Z, compressed int16"),
    ("stabilizer.roll", "roll", "deg", DEG, "roll φ"),
    ("stabilizer.pitch", "pitch", "deg", DEG, "pitch θ, nose up positive (the thesis's sign)"),
    ("stabilizer.yaw", "yaw", "deg", DEG, "yaw ψ"),
    ("ctrlLee.rpyx", "roll", "rad", 1.0, "roll φ of the Lee controller's attitude"),
    ("ctrlLee.rpyy", "pitch", "rad", -1.0, "right-handed pitch, negated to the thesis's sign"),
    ("ctrlLee.rpyz", "yaw", "rad", 1.0, "yaw ψ of the Lee controller's attitude"),
    ("gyro.x", "p", "deg/s", DEG, "body rate p, right-handed about body x (forward)"),
    ("gyro.y", "q", "deg/s", DEG, "body rate q, right-handed about body y (left)"),
    ("gyro.z", "r", "deg/s", DEG, "body rate r, right-handed about body z (up)"),
    ("ctrlLee.omegax", "p", "rad/s", 1.0, "body rate p (the gyro, in rad/s)"),
    ("ctrlLee.omegay", "q", "rad/s", 1.0, "body rate q (the gyro, in rad/s)"),
    ("ctrlLee.omegaz", "r", "rad/s", 1.0, "body rate r (the gyro, in rad/s)"),
    ("acc.z", "acc_z", "g", 1.0, "accelerometer body z: thrust / (m g), about 1 in hover"),
    *((f"motor.m{j}", f"pwm{j}", "PWM", 1.0, f"rotor {j} duty cycle") for j in range(1, 5)),
    *((f"pwm.m{j}_pwm", f"pwm{j}", "PWM", 1.0, f"rotor {j} duty cycle") for j in range(1, 5)),
    ("ctrlLee.thrustSi", "thrust", "N", 1.0, "Lee controller's collective thrust"),
    ("ctrlLee.thrustSI", "thrust", "N", 1.0, "Lee controller's collective thrust"),
    ("ctrlLee.torquex", "tau_x", "N m", 1.0, "Lee controller's torque about body x"),
    ("ctrlLee.torquey", "tau_y", "N m", 1.0, "Lee controller's torque about body y"),
    ("ctrlLee.torquez", "tau_z", "N m", 1.0, "Lee controller's torque about body z"),
    ("ctrlMel.cmd_thrust", "cmd_thrust", "PWM", 1.0, "Mellinger thrust command (7.1)"),
    ("ctrlMel.cmd_roll", "cmd_roll", "PWM", 1.0, "Mellinger roll command (7.1)"),
    ("ctrlMel.cmd_pitch", "cmd_pitch", "PWM", 1.0, "Mellinger pitch command (7.1)"),
    ("ctrlMel.cmd_yaw", "cmd_yaw", "PWM", 1.0, "Mellinger yaw command (7.1)"),
    ("pm.vbat", "vbat", "V", 1.0, "battery voltage"),
)
NAMES = {v[0]: v for v in VARIABLES}
GROUPS = {  # quantity groups the fit reads, in the order of their arrays
    "position": ("x", "y", "z"),
    "attitude": ("roll", "pitch", "yaw"),
    "rates": ("p", "q", "r"),
    "accelerometer": ("acc_z",),
    "pwm": ("pwm1", "pwm2", "pwm3", "pwm4"),
    "lee": ("thrust", "tau_x", "tau_y", "tau_z"),
    "mellinger": ("cmd_thrust", "cmd_roll", "cmd_pitch", "cmd_yaw"),
}
# the project's own flight CSV (aerialftc.sysid.generate, diagrams.crazyflie.write_cfclient_log)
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
# firmware 2023-24, power_distribution_quadrotor.c (module docstring)
LEE_ARM = 0.707106781 * 0.046  # m
LEE_THRUST_TO_TORQUE = 0.005964552  # m
LEE_PWM_TO_THRUST = (0.091492681, 0.067673604)  # N: f = A u² + B u, u = PWM / 65535
GAP_FACTOR = 1.5  # a period longer than this × the median is a logging gap
JITTER = 0.1  # allowed relative deviation of a period from the median inside a segment


@dataclass(frozen=True, eq=False)
class CrazyflieLog:
    """A flight log in SI units and thesis angles (see the module docstring).

    ``acc_z`` is None when the log has no accelerometer; ``pwm`` holds the logged PWMs or the
    reconstruction (``pwm_source`` says which); ``segments`` are the ``(start, stop)`` sample
    ranges between logging gaps; ``sources`` maps each quantity to the log variable it came from.
    """

    t: np.ndarray  # s, from the first sample kept
    position: np.ndarray  # (n, 3) m
    euler: np.ndarray  # (n, 3) rad: φ, θ (thesis sign), ψ
    gyro: np.ndarray  # (n, 3) rad/s, right-handed body rates
    acc_z: np.ndarray | None  # g
    pwm: np.ndarray  # (n, 4)
    pwm_source: str = "logged"  # "logged", "lee" or "mellinger"
    sources: dict = field(default_factory=dict)
    segments: tuple = ()  # ((start, stop), ...) sample ranges between gaps
    gaps: tuple = ()  # ((t_from, t_to), ...) s, the logging gaps cut
    t0: float = 0.0  # s, log time of the log's first sample (t = log time − t0)

    def signal_name(self, quantity: str) -> str:
        """The log variable a quantity came from (for messages), e.g. 'ctrlLee.omegay'."""
        return self.sources.get(quantity, quantity)


def lee_power_distribution(thrust, torque):
    """PWMs (..., 4) of the firmware's force-torque power distribution (module docstring).

    ``thrust`` (...,) N, ``torque`` (..., 3) N·m right-handed; the M1..M4 forces, each ≥ 0, go
    through the inverse of the thrust curve; the highest PWM is capped at 65535 by lowering all.
    """
    thrust = np.asarray(thrust, dtype=float)
    tx, ty, tz = np.moveaxis(np.asarray(torque, dtype=float), -1, 0)
    roll, pitch = 0.25 * tx / LEE_ARM, 0.25 * ty / LEE_ARM
    yaw, base = 0.25 * tz / LEE_THRUST_TO_TORQUE, 0.25 * thrust
    forces = np.stack(
        [
            base - roll - pitch - yaw,
            base - roll + pitch + yaw,
            base + roll + pitch - yaw,
            base + roll - pitch + yaw,
        ],
        axis=-1,
    )
    a, b = LEE_PWM_TO_THRUST
    u = (-b + np.sqrt(b * b + 4.0 * a * np.maximum(forces, 0.0))) / (2.0 * a)
    pwm = u * PWM_MAX_16BIT
    excess = np.maximum(pwm.max(axis=-1, keepdims=True) - PWM_MAX_16BIT, 0.0)
    return np.maximum(pwm - excess, 0.0)


def reconstruct_pwm(q: dict) -> tuple[np.ndarray, str]:
    """PWMs (n, 4) from the logged PWMs, else from the controller outputs (module docstring)."""
    if all(c in q for c in GROUPS["pwm"]):
        return np.stack([q[c] for c in GROUPS["pwm"]], axis=1), "logged"
    if all(c in q for c in GROUPS["lee"]):
        torque = np.stack([q["tau_x"], q["tau_y"], q["tau_z"]], axis=1)
        return lee_power_distribution(q["thrust"], torque), "lee"
    if all(c in q for c in GROUPS["mellinger"]):
        from aerialftc.systems.crazyflie import power_distribution

        cmd = np.stack([q[c] for c in GROUPS["mellinger"]], axis=1)
        return power_distribution(cmd)[0], "mellinger"
    lacking = [_alternatives(c) for c in GROUPS["pwm"] if c not in q]
    raise ValueError(
        f"lacks the motor PWMs ({', '.join(lacking)}) and the controller outputs that give "
        "them (ctrlLee.thrustSi with ctrlLee.torquex/y/z, or ctrlMel.cmd_thrust/roll/pitch/yaw)"
    )


PWM_SOURCE_TEXT = {
    "logged": "logged PWMs",
    "lee": "PWMs reconstructed from ctrlLee.thrustSi and ctrlLee.torque* (firmware force-torque "
    "power distribution)",
    "mellinger": "PWMs reconstructed from ctrlMel.cmd_* (power distribution, eq 7.1)",
}


def read_log_columns(path, *, all_columns: bool = False) -> tuple[str, dict[str, np.ndarray]]:
    """The columns of a log (binary or CSV) as float arrays: (format, {name: values}).

    A CSV gives its ``timestamp`` and the columns of the name map (every column with
    ``all_columns``); a binary log every variable of the event type holding the most known
    variables (usually ``fixedFrequency``). ``timestamp`` is in ms.
    """
    if is_usd_log(path):
        events = read_usd_log(path)
        if not events:
            raise ValueError(f"SD-card log {str(path)!r} holds no records")
        best = max(events.values(), key=lambda cols: sum(c in NAMES for c in cols))
        return "SD-card binary (cfusdlog)", best
    cols = read_csv_table(path, lambda name: all_columns or name in NAMES, kind="flight")
    return "CSV", cols


def quantities(cols: dict) -> tuple[dict, dict]:
    """Quantities in SI and thesis signs, and the variable each came from (first found wins)."""
    q, src = {}, {}
    for name, quantity, _, factor, _ in VARIABLES:
        if quantity not in q and name in cols:
            q[quantity] = np.asarray(cols[name], dtype=float) * factor
            src[quantity] = name
    return q, src


def _alternatives(quantity: str) -> str:
    return " or ".join(v[0] for v in VARIABLES if v[1] == quantity)


def find_segments(t_ms, *, kind="flight"):
    """Cut a timestamp column (ms) at logging gaps: ((start, stop), ...), gaps ((t0, t1) ms)."""
    t = np.asarray(t_ms, dtype=float)
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.nonzero(dt <= 0)[0][0]) + 1
        raise ValueError(
            f"{kind} log: timestamp does not increase at sample {i} (t = {t[i]:.3f} ms)"
        )
    median = float(np.median(dt))
    cut = np.nonzero(dt > GAP_FACTOR * median)[0]
    starts = np.r_[0, cut + 1]
    stops = np.r_[cut + 1, len(t)]
    for a, b in zip(starts, stops, strict=True):
        inner = dt[a : b - 1]
        bad = np.nonzero(np.abs(inner - median) > JITTER * median)[0]
        if len(bad):
            i = int(a + bad[0]) + 1
            raise ValueError(
                f"{kind} log: sample period {inner[bad[0]]:.4g} ms at sample {i} (t = "
                f"{t[i]:.3f} ms) is more than {JITTER:.0%} off the median {median:.4g} ms"
            )
    segments = tuple((int(a), int(b)) for a, b in zip(starts, stops, strict=True))
    gaps = tuple((float(t[i]), float(t[i + 1])) for i in cut)
    return segments, gaps


def read_flight_log(path, *, start: float | None = None, end: float | None = None) -> CrazyflieLog:
    """Read a flight log (binary or CSV, module docstring), keep ``start`` … ``end`` (s from its
    first sample), cut it at logging gaps; SI units and thesis angles.

    Raises ValueError (one line) naming what is missing or wrong: a quantity with the variables
    that could give it, non-finite values, a PWM out of range, bad times.
    """
    fmt, cols = read_log_columns(path)
    if "timestamp" not in cols:
        raise ValueError(f"flight log {str(path)!r} lacks column(s): timestamp")
    q, src = quantities(cols)
    needed = [c for g in ("position", "attitude", "rates") for c in GROUPS[g]]
    missing = [c for c in needed if c not in q]
    if missing:
        raise ValueError(
            f"flight log {str(path)!r} lacks column(s): "
            + ", ".join(_alternatives(c) for c in missing)
        )
    t_ms = np.asarray(cols["timestamp"], dtype=float)
    t_all = (t_ms - t_ms[0]) / 1000.0
    keep = np.ones(len(t_ms), dtype=bool)
    for name, value in (("--start", start), ("--end", end)):
        if value is not None and not math.isfinite(value):
            raise ValueError(f"{name} must be a finite number of seconds, got {value!r}")
    if start is not None:
        keep &= t_all >= start
    if end is not None:
        keep &= t_all <= end
    if keep.sum() < 10:
        raise ValueError(
            f"flight log {str(path)!r}: {int(keep.sum())} samples between --start and --end "
            f"(the log spans 0 to {t_all[-1]:.3f} s)"
        )
    q = {c: v[keep] for c, v in q.items()}
    for c, v in q.items():
        if not np.all(np.isfinite(v)):
            i = int(np.nonzero(~np.isfinite(v))[0][0])
            raise ValueError(f"flight log: {src[c]} is not finite at sample {i}")
    try:
        pwm, pwm_source = reconstruct_pwm(q)
    except ValueError as err:
        raise ValueError(f"flight log {str(path)!r}: {err}") from None
    if np.any(pwm < 0) or np.any(pwm > PWM_MAX_16BIT):
        raise ValueError("flight log: motor.m1..m4 must lie in 0..65535 (16-bit PWM)")
    if pwm_source != "logged":
        src["pwm"] = PWM_SOURCE_TEXT[pwm_source]
    t_kept = t_ms[keep]
    segments, gaps = find_segments(t_kept)
    return CrazyflieLog(
        t=(t_kept - t_ms[0]) / 1000.0,
        position=np.stack([q[c] for c in GROUPS["position"]], axis=1),
        euler=np.stack([q[c] for c in GROUPS["attitude"]], axis=1),
        gyro=np.stack([q[c] for c in GROUPS["rates"]], axis=1),
        acc_z=q.get("acc_z"),
        pwm=pwm,
        pwm_source=pwm_source,
        sources=src,
        segments=segments,
        gaps=tuple(((a - t_ms[0]) / 1000.0, (b - t_ms[0]) / 1000.0) for a, b in gaps),
        t0=float(t_ms[0]) / 1000.0,
    )
