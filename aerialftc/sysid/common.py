"""Shared pieces of the system identification (Ch 2.6): CSV reading and validation, the smoothing
differentiator, and confidence intervals.

Log formats
-----------
CSV logs are comma-separated text with a header row; column order is free, extra columns are
ignored, a missing required column is a ``ValueError`` naming it. Every value must be a finite
number; ``timestamp`` (ms; cfclient's ``Timestamp`` too) must increase strictly.

Rotor step test (:func:`aerialftc.sysid.rotor.read_rotor_log`), one rotor on a test mount:

=============  =====  ==========================================================================
column         unit   meaning
=============  =====  ==========================================================================
``timestamp``  ms     time of the sample
``pwm``        —      16-bit PWM duty cycle commanded to the rotor (0 … 65535), held until the
                      next change; a change logged at sample i acts from that sample on
``rpm``        RPM    measured rotor speed
=============  =====  ==========================================================================

Flight logs (the Crazyflie's SD-card binary or CSV, its log-variable names, units and signs):
:mod:`aerialftc.sysid.logvars`. The project's own flight CSV
(:func:`aerialftc.sysid.generate.generate_flight_log`,
:func:`aerialftc.diagrams.crazyflie.write_cfclient_log`) has the columns
``logvars.FLIGHT_COLUMNS``: ``timestamp`` (ms), ``stateEstimate.x/.y/.z`` (m),
``stabilizer.roll/.pitch/.yaw`` (deg, pitch nose up positive: the thesis's sign, the negative
of the right-handed ZYX pitch, aerialftc.frames), ``gyro.x/.y/.z`` (deg/s, right-handed body
rates, so ``gyro.y`` ≈ −θ̇ at small angles), ``acc.z`` (g, body-z specific force, ≈ 1 in hover),
``motor.m1`` … ``motor.m4`` (16-bit PWM of rotors 1 … 4, the numbering of aerialftc.vehicles,
commanded at this sample and held until the next one).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
from scipy import stats
from scipy.signal import savgol_filter

MAX_LOG_VALUE = 1e9  # largest magnitude of any logged value
MAX_LOG_BYTES = 500_000_000  # a log file larger than this is refused


def read_csv_columns(path, required, *, kind: str, min_rows: int = 2) -> dict[str, np.ndarray]:
    """Read the ``required`` columns of a CSV log as float arrays (validated; see module doc).

    Raises ValueError (one line) for a missing file, missing columns (all named), non-numeric
    or non-finite values, too few rows, or a timestamp that does not increase strictly.
    """
    out = read_csv_table(
        path, set(required).__contains__, kind=kind, min_rows=min_rows, required=required
    )
    check_timestamps(out["timestamp"], kind=kind)
    return {c: out[c] for c in required}


def read_csv_table(
    path, wanted, *, kind: str, min_rows: int = 2, required=()
) -> dict[str, np.ndarray]:
    """The columns of a CSV log whose header name satisfies ``wanted(name)``, as float arrays.

    A ``timestamp`` column (any case: cfclient writes ``Timestamp``) is always read, under
    ``timestamp``. ``required`` columns missing from the header are named before any row is
    read. Values are validated as the module docstring says; ValueError in one line.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{kind} log {str(path)!r} does not exist")
    if path.stat().st_size > MAX_LOG_BYTES:
        raise ValueError(f"{kind} log {str(path)!r} is larger than {MAX_LOG_BYTES} bytes")
    try:
        return _read_csv_table(path, wanted, kind=kind, min_rows=min_rows, required=required)
    except UnicodeDecodeError as err:
        raise ValueError(f"{kind} log {str(path)!r} is not UTF-8 text ({err.reason})") from None
    except csv.Error as err:
        raise ValueError(f"{kind} log {str(path)!r} is not CSV ({err})") from None


def _read_csv_table(path: Path, wanted, *, kind: str, min_rows: int, required):
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise ValueError(f"{kind} log {str(path)!r} is empty") from None
        header = ["timestamp" if h.lower() == "timestamp" else h for h in header]
        missing = [c for c in required if c not in header]
        if missing:
            raise ValueError(f"{kind} log {str(path)!r} lacks column(s): {', '.join(missing)}")
        names, idx = [], []
        for j, h in enumerate(header):
            if (h == "timestamp" or wanted(h)) and h not in names:
                names.append(h)
                idx.append(j)
        rows = []
        for line_no, row in enumerate(reader, start=2):
            if not row or all(not cell.strip() for cell in row):
                continue
            try:
                rows.append([float(row[i]) for i in idx])
            except (ValueError, IndexError):
                raise ValueError(
                    f"{kind} log {str(path)!r} line {line_no}: a required value is missing "
                    "or not a number"
                ) from None
    data = np.array(rows, dtype=float).reshape(-1, len(names))
    if len(data) < min_rows:
        raise ValueError(
            f"{kind} log {str(path)!r} has {len(data)} samples; need at least {min_rows}"
        )
    bad = ~np.isfinite(data)
    if bad.any():
        col = names[int(np.nonzero(bad.any(axis=0))[0][0])]
        raise ValueError(f"{kind} log {str(path)!r}: column {col} has non-finite values")
    # a bound far above any logged quantity (ms, PWM, RPM, deg/s, g) that keeps every square
    # and product of the fits finite and well scaled (rpm near 1e304 stalled LAPACK)
    huge = np.abs(data) > MAX_LOG_VALUE
    if huge.any():
        col = names[int(np.nonzero(huge.any(axis=0))[0][0])]
        raise ValueError(
            f"{kind} log {str(path)!r}: column {col} has values beyond ±{MAX_LOG_VALUE:g}"
        )
    return {c: data[:, j] for j, c in enumerate(names)}


def check_timestamps(timestamp_ms, *, kind: str) -> float:
    """Validate a timestamp column (ms); return the median sample period in seconds.

    (A flight log's gaps and jitter are checked by :func:`aerialftc.sysid.logvars.find_segments`.)
    """
    t = np.asarray(timestamp_ms, dtype=float)
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise ValueError(f"{kind} log: timestamp must increase strictly")
    return float(np.median(dt)) / 1000.0


def write_csv(path, columns: dict[str, np.ndarray], formats: dict[str, str]) -> Path:
    """Write equal-length columns with a header row; ``formats`` maps a column to a % format."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(columns)
    n = len(columns[names[0]])
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(names)
        cols = [(formats.get(c, "%.9g"), np.asarray(columns[c])) for c in names]
        for i in range(n):
            writer.writerow([fmt % col[i] for fmt, col in cols])
    return path


def odd_window(seconds: float, dt: float, polyorder: int) -> int:
    """An odd Savitzky-Golay window length (samples) spanning about ``seconds``."""
    n = max(int(round(seconds / dt)), polyorder + 2)
    return n + 1 if n % 2 == 0 else n


def smooth(x, window: int, polyorder: int):
    """Savitzky-Golay smoothing along axis 0."""
    return savgol_filter(np.asarray(x, dtype=float), window, polyorder, axis=0, mode="interp")


def derivative(x, window: int, polyorder: int, dt: float):
    """Savitzky-Golay first derivative along axis 0 (the smoothing differentiator)."""
    return savgol_filter(
        np.asarray(x, dtype=float), window, polyorder, deriv=1, delta=dt, axis=0, mode="interp"
    )


def correlation_inflation(residual, max_lag: int) -> float:
    """sqrt(1 + 2 Σ ρ_k) over lags 1..max_lag (Bartlett weights), at least 1.

    Residuals of smoothed signals are correlated over the smoothing window, so the i.i.d.
    covariance (JᵀJ)⁻¹ s² is too optimistic by this factor in standard deviation.
    """
    e = np.asarray(residual, dtype=float)
    e = e - e.mean()
    var = float(e @ e)
    if var == 0.0 or len(e) < 3:
        return 1.0
    total = 1.0
    for k in range(1, min(max_lag, len(e) - 1) + 1):
        rho = float(e[:-k] @ e[k:]) / var
        total += 2.0 * (1.0 - k / (max_lag + 1)) * rho
    return math.sqrt(max(total, 1.0))


def covariance_from_jacobian(J, residual, n_params: int, inflation: float = 1.0):
    """Parameter covariance s²(JᵀJ)⁻¹ (times ``inflation``²) and the degrees of freedom.

    A parameter in a direction the data do not constrain (a zero Jacobian column, or JᵀJ
    singular to rounding: eigenvalue below 1e-12 of the largest after column scaling) gets an
    infinite variance, not the pseudo-inverse's zero.
    """
    J = np.asarray(J, dtype=float)
    dof = max(len(residual) - n_params, 1)
    s2 = float(np.asarray(residual) @ np.asarray(residual)) / dof
    scale = np.linalg.norm(J, axis=0)
    scale[scale == 0] = 1.0
    Js = J / scale  # column scaling keeps the inverse well conditioned
    w, V = np.linalg.eigh(Js.T @ Js)
    small = w <= 1e-12 * max(float(w.max()), 0.0)
    inv = (V[:, ~small] / w[~small]) @ V[:, ~small].T
    cov = inv / np.outer(scale, scale) * s2 * inflation**2
    loose = np.any(np.abs(V[:, small]) > 1e-6, axis=1)
    cov[loose, :] = 0.0
    cov[:, loose] = 0.0
    cov[loose, loose] = np.inf
    return cov, dof


def confidence_interval(value: float, std: float, dof: int, level: float = 0.95):
    """Two-sided Student-t interval (lo, hi)."""
    half = float(stats.t.ppf(0.5 + level / 2.0, dof)) * std
    return (float(value - half), float(value + half))


def format_table(title: str, rows) -> str:
    """Plain-text table: rows of (name, value, (lo, hi) or None, unit)."""
    lines = [title, f"{'parameter':<14}{'estimate':>14}{'95% CI low':>14}{'95% CI high':>14}  unit"]
    for name, value, ci, unit in rows:
        lo, hi = ("", "") if ci is None else (f"{ci[0]:.6g}", f"{ci[1]:.6g}")
        lines.append(f"{name:<14}{value:>14.6g}{lo:>14}{hi:>14}  {unit}")
    return "\n".join(lines)
