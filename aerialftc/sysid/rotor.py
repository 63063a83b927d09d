"""Rotor identification from PWM step tests (Ch 2.6.1-2.6.2): the PWM map and the rotor lag.

The log (format in :mod:`aerialftc.sysid.common`) is a sequence of PWM steps held for a second
or more, with the measured speed in RPM.

* Steady state: each constant-PWM segment of at least ``min_hold`` seconds contributes one
  point (PWM, mean RPM over its last ``1 − settle_fraction``), as the thesis averages "excluding
  the transient periods". The map PWM = a2·ω² + a1·ω + a0 (2.86), or a1·ω + a0 (2.87), is the
  least-squares fit through those points; its 95 % intervals are Student-t on the point residuals.
* Transients: after each step the speed follows the first-order lag (2.88),
  ω(t) = ω_f + (ω_0 − ω_f)·exp(−(t − t_0)/T_c), with ω_0, ω_f the neighbouring steady means and
  t_0 the first sample at the new PWM. T_c_up is fitted over all rising steps, T_c_down over all
  falling ones (scipy.optimize.least_squares); intervals from the Jacobian.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from aerialftc.outputs import write_json
from aerialftc.sysid.common import (
    confidence_interval,
    covariance_from_jacobian,
    format_table,
    read_csv_columns,
)
from aerialftc.vehicles import PwmMap

ROTOR_COLUMNS = ("timestamp", "pwm", "rpm")


@dataclass(frozen=True, eq=False)
class RotorLog:
    """A rotor step-test log: time (s), PWM duty cycle and measured speed (RPM)."""

    t: np.ndarray
    pwm: np.ndarray
    rpm: np.ndarray


MAX_RPM = 200_000.0  # RPM, far above any rotor (the Crazyflie's run near 25,000)


def read_rotor_log(path) -> RotorLog:
    """Read and validate a rotor step-test CSV (columns ``timestamp`` ms, ``pwm``, ``rpm``)."""
    cols = read_csv_columns(path, ROTOR_COLUMNS, kind="rotor", min_rows=10)
    if np.any(cols["pwm"] < 0) or np.any(cols["pwm"] > 65535):
        raise ValueError("rotor log: pwm must lie in 0..65535 (16-bit duty cycle)")
    if np.any(cols["rpm"] < 0) or np.any(cols["rpm"] > MAX_RPM):
        raise ValueError(f"rotor log: rpm must lie in 0..{MAX_RPM:g} (a rotor speed)")
    return RotorLog(t=cols["timestamp"] / 1000.0, pwm=cols["pwm"], rpm=cols["rpm"])


@dataclass(frozen=True)
class RotorFit:
    """Identified PWM map (2.86 / 2.87) and rotor time constants (2.88)."""

    pwm_coeffs: tuple[float, ...]  # PWM per RPM^j, highest power first
    pwm_coeffs_ci: tuple[tuple[float, float], ...]  # 95 % intervals
    T_c_up: float  # s
    T_c_up_ci: tuple[float, float]
    T_c_down: float  # s
    T_c_down_ci: tuple[float, float]
    residual_pwm_rms: float  # PWM, steady-state points about the map
    residual_rpm_up_rms: float  # RPM, rising transients about the lag model
    residual_rpm_down_rms: float  # RPM, falling transients
    n_levels: int  # steady-state points
    n_up: int  # rising steps used
    n_down: int  # falling steps used

    def pwm_map(self) -> PwmMap:
        """The identified map as the vehicles' :class:`~aerialftc.vehicles.PwmMap`."""
        return PwmMap(coeffs=tuple(self.pwm_coeffs))

    def to_json_dict(self) -> dict:
        return {
            "pwm_coeffs": list(self.pwm_coeffs),
            "pwm_coeffs_ci": [list(c) for c in self.pwm_coeffs_ci],
            "T_c_up": self.T_c_up,
            "T_c_up_ci": list(self.T_c_up_ci),
            "T_c_down": self.T_c_down,
            "T_c_down_ci": list(self.T_c_down_ci),
            "residual_pwm_rms": self.residual_pwm_rms,
            "residual_rpm_up_rms": self.residual_rpm_up_rms,
            "residual_rpm_down_rms": self.residual_rpm_down_rms,
            "n_levels": self.n_levels,
            "n_up": self.n_up,
            "n_down": self.n_down,
        }

    @classmethod
    def from_json_dict(cls, d: dict) -> RotorFit:
        """Inverse of :meth:`to_json_dict`; only pwm_coeffs, T_c_up and T_c_down are required."""
        try:
            coeffs = tuple(float(c) for c in d["pwm_coeffs"])
            up, down = float(d["T_c_up"]), float(d["T_c_down"])
        except (KeyError, TypeError, ValueError) as err:
            raise ValueError(f"rotor fit JSON needs pwm_coeffs, T_c_up, T_c_down ({err})") from None
        PwmMap(coeffs=coeffs)  # validates
        for name, value in (("T_c_up", up), ("T_c_down", down)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"rotor fit JSON: {name} must be positive, got {value!r}")
        nan2 = (math.nan, math.nan)
        return cls(
            pwm_coeffs=coeffs,
            pwm_coeffs_ci=tuple(tuple(c) for c in d.get("pwm_coeffs_ci", [nan2] * len(coeffs))),
            T_c_up=up,
            T_c_up_ci=tuple(d.get("T_c_up_ci", nan2)),
            T_c_down=down,
            T_c_down_ci=tuple(d.get("T_c_down_ci", nan2)),
            residual_pwm_rms=float(d.get("residual_pwm_rms", math.nan)),
            residual_rpm_up_rms=float(d.get("residual_rpm_up_rms", math.nan)),
            residual_rpm_down_rms=float(d.get("residual_rpm_down_rms", math.nan)),
            n_levels=int(d.get("n_levels", 0)),
            n_up=int(d.get("n_up", 0)),
            n_down=int(d.get("n_down", 0)),
        )

    def table(self) -> str:
        names = [f"a{len(self.pwm_coeffs) - 1 - j}" for j in range(len(self.pwm_coeffs))]
        rows = [
            (n, c, ci, f"PWM/RPM^{len(names) - 1 - j}")
            for j, (n, c, ci) in enumerate(
                zip(names, self.pwm_coeffs, self.pwm_coeffs_ci, strict=True)
            )
        ]
        rows += [
            ("T_c_up", self.T_c_up, self.T_c_up_ci, "s"),
            ("T_c_down", self.T_c_down, self.T_c_down_ci, "s"),
        ]
        tail = (
            f"\nresiduals: map {self.residual_pwm_rms:.4g} PWM rms over {self.n_levels} levels; "
            f"lag {self.residual_rpm_up_rms:.4g} / {self.residual_rpm_down_rms:.4g} RPM rms over "
            f"{self.n_up} rising / {self.n_down} falling steps"
        )
        return format_table("rotor fit (eq 2.86-2.88)", rows) + tail


# --------------------------------------------------------------------------------------------
def _segments(pwm):
    """(start, stop) index pairs of constant-PWM runs."""
    change = np.nonzero(np.diff(pwm) != 0)[0] + 1
    starts = np.concatenate([[0], change])
    stops = np.concatenate([change, [len(pwm)]])
    return list(zip(starts.tolist(), stops.tolist(), strict=True))


def steady_levels(log: RotorLog, *, min_hold: float = 1.0, settle_fraction: float = 0.5):
    """Per segment: (start, stop, pwm, mean rpm or nan if too short to count as steady)."""
    out = []
    for a, b in _segments(log.pwm):
        duration = log.t[b - 1] - log.t[a]
        mean = math.nan
        if duration >= min_hold:
            t_settle = log.t[a] + settle_fraction * duration
            mean = float(np.mean(log.rpm[a:b][log.t[a:b] >= t_settle]))
        out.append((a, b, float(log.pwm[a]), mean))
    return out


def _fit_time_constant(log: RotorLog, steps, direction: str):
    """Least-squares T_c over the given transients [(a, b, w0, wf)]."""
    if not steps:
        raise ValueError(
            f"rotor log: no {direction} PWM step between steady levels; cannot fit T_c_{direction}"
        )
    t = np.concatenate([log.t[a:b] - log.t[a] for a, b, _, _ in steps])
    w0 = np.concatenate([np.full(b - a, w0) for a, b, w0, _ in steps])
    wf = np.concatenate([np.full(b - a, wf) for a, b, _, wf in steps])
    y = np.concatenate([log.rpm[a:b] for a, b, _, _ in steps])

    def residual(p):
        return wf + (w0 - wf) * np.exp(-t / p[0]) - y  # eq 2.88, exact for a held command

    res = least_squares(residual, x0=[0.05], bounds=([1e-5], [10.0]), x_scale=[0.05])
    cov, dof = covariance_from_jacobian(res.jac, res.fun, 1)
    T = float(res.x[0])
    ci = confidence_interval(T, math.sqrt(cov[0, 0]), dof)
    return T, ci, float(np.sqrt(np.mean(res.fun**2)))


def fit_rotor(
    log: RotorLog,
    *,
    degree: int = 2,
    min_hold: float = 1.0,
    settle_fraction: float = 0.5,
    transient_window: float = 1.0,
) -> RotorFit:
    """Fit the PWM map (2.86 for ``degree=2``, 2.87 for ``degree=1``) and both time constants.

    Parameters
    ----------
    log : RotorLog
        From :func:`read_rotor_log` or :func:`aerialftc.sysid.generate.generate_rotor_log`.
    degree : 1 or 2
    min_hold : shortest constant-PWM segment (s) that counts as a steady level.
    settle_fraction : leading fraction of each segment left out of its steady mean.
    transient_window : seconds after each step used for the time-constant fit.

    Returns
    -------
    RotorFit

    Example
    -------
    >>> fit = fit_rotor(read_rotor_log("steps.csv"))      # doctest: +SKIP
    >>> fit.pwm_coeffs, fit.T_c_up, fit.T_c_down          # doctest: +SKIP
    """
    if degree not in (1, 2):
        raise ValueError(f"degree must be 1 (eq 2.87) or 2 (eq 2.86), got {degree!r}")
    if not 0.0 <= settle_fraction < 1.0:
        raise ValueError(f"settle_fraction must be in [0, 1), got {settle_fraction!r}")
    levels = steady_levels(log, min_hold=min_hold, settle_fraction=settle_fraction)
    steady = [(p, w) for _, _, p, w in levels if np.isfinite(w)]
    distinct = len({p for p, _ in steady})
    if distinct < degree + 2:
        raise ValueError(
            f"rotor log: {distinct} distinct steady PWM levels (held >= {min_hold:g} s); need at "
            f"least {degree + 2} for a degree-{degree} map with a residual"
        )
    pwm = np.array([p for p, _ in steady])
    rpm = np.array([w for _, w in steady])
    if np.ptp(rpm) <= 0:
        raise ValueError("rotor log: rpm does not change with pwm (no excitation)")
    A = np.vander(rpm, degree + 1)  # columns ω², ω, 1 (highest power first, as PwmMap)
    coeffs, *_ = np.linalg.lstsq(A, pwm, rcond=None)
    resid = A @ coeffs - pwm
    cov, dof = covariance_from_jacobian(A, resid, degree + 1)
    cis = tuple(confidence_interval(c, math.sqrt(cov[j, j]), dof) for j, c in enumerate(coeffs))
    try:
        PwmMap(coeffs=tuple(float(c) for c in coeffs))
    except ValueError as err:
        raise ValueError(f"rotor log: the fitted map is not usable ({err})") from None

    up, down = [], []
    for (_, _, p0, w0), (a, b, p1, w1) in zip(levels[:-1], levels[1:], strict=True):
        if not (np.isfinite(w0) and np.isfinite(w1)):
            continue
        stop = a + int(np.searchsorted(log.t[a:b], log.t[a] + transient_window))
        (up if p1 > p0 else down).append((a, max(stop, a + 2), w0, w1))
    T_up, ci_up, rms_up = _fit_time_constant(log, up, "up")
    T_down, ci_down, rms_down = _fit_time_constant(log, down, "down")
    return RotorFit(
        pwm_coeffs=tuple(float(c) for c in coeffs),
        pwm_coeffs_ci=cis,
        T_c_up=T_up,
        T_c_up_ci=ci_up,
        T_c_down=T_down,
        T_c_down_ci=ci_down,
        residual_pwm_rms=float(np.sqrt(np.mean(resid**2))),
        residual_rpm_up_rms=rms_up,
        residual_rpm_down_rms=rms_down,
        n_levels=len(steady),
        n_up=len(up),
        n_down=len(down),
    )


# --------------------------------------------------------------------------------------------
def plot_rotor_fit(fit: RotorFit, log: RotorLog, out_dir) -> list[Path]:
    """PNG figures like Figs 2.6-2.8: step response, PWM map, rising and falling transients."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    levels = steady_levels(log)
    pmap = fit.pwm_map()
    paths = []

    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(log.t, log.rpm, ".", ms=1, label="measured")
    ax.set(xlabel="time (s)", ylabel="rotor speed (RPM)", title="Rotor step response (Fig 2.6)")
    ax2 = ax.twinx()
    ax2.step(log.t, log.pwm, "r-", where="post", lw=0.8)
    ax2.set_ylabel("PWM", color="r")
    paths.append(out_dir / "rotor_step_response.png")
    fig.savefig(paths[-1], dpi=120, bbox_inches="tight")
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    pts = [(p, w) for _, _, p, w in levels if np.isfinite(w)]
    ax.plot([w for _, w in pts], [p for p, _ in pts], "o", label="steady-state means")
    w = np.linspace(min(w for _, w in pts), max(w for _, w in pts), 200)
    ax.plot(w, pmap.pwm(w), "-", label="fit " + ", ".join(f"{c:.4g}" for c in fit.pwm_coeffs))
    ax.set(xlabel="rotor speed (RPM)", ylabel="PWM (16-bit)", title="PWM map (Fig 2.7)")
    ax.legend()
    paths.append(out_dir / "rotor_pwm_map.png")
    fig.savefig(paths[-1], dpi=120, bbox_inches="tight")
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    done = {"up": False, "down": False}
    for (_, _, p0, w0), (a, b, p1, w1) in zip(levels[:-1], levels[1:], strict=True):
        key = "up" if p1 > p0 else "down"
        if done[key] or not (np.isfinite(w0) and np.isfinite(w1)):
            continue
        done[key] = True
        T = fit.T_c_up if key == "up" else fit.T_c_down
        ax = axes[0 if key == "up" else 1]
        tt = log.t[a:b] - log.t[a]
        ax.plot(tt, log.rpm[a:b], ".", ms=2, label="measured")
        ax.plot(tt, w1 + (w0 - w1) * np.exp(-tt / T), "-", label=f"2.88, T_c = {T * 1e3:.1f} ms")
        ax.set(xlabel="time since step (s)", ylabel="RPM", title=f"speed {key} (Fig 2.8)")
        ax.legend()
    paths.append(out_dir / "rotor_transients.png")
    fig.savefig(paths[-1], dpi=120, bbox_inches="tight")
    plt.close(fig)
    return paths


def run_rotor(log_path, out_json, plot_dir=None, *, degree: int = 2) -> RotorFit:
    """Read, fit, write ``out_json`` (the :meth:`RotorFit.to_json_dict`), optionally plot."""
    log = read_rotor_log(log_path)
    fit = fit_rotor(log, degree=degree)
    out_json = Path(out_json)
    out_json.parent.mkdir(parents=True, exist_ok=True)
    write_json(out_json, fit.to_json_dict())  # strict JSON
    if plot_dir is not None:
        plot_rotor_fit(fit, log, plot_dir)
    return fit


def load_rotor_fit(path) -> RotorFit:
    """A :class:`RotorFit` from a JSON file written by :func:`run_rotor`."""
    path = Path(path)
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"rotor fit {str(path)!r} cannot be read as JSON ({err})") from None
    if not isinstance(d, dict):
        raise ValueError(f"rotor fit {str(path)!r}: expected a JSON object, got {type(d).__name__}")
    try:
        return RotorFit.from_json_dict(d)
    except (TypeError, KeyError, IndexError) as err:
        raise ValueError(f"rotor fit {str(path)!r} is malformed ({type(err).__name__})") from None
