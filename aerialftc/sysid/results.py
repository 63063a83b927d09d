"""The flight fit's results: each parameter's estimate, interval and status (:class:`Estimate`),
the whole fit (:class:`FlightFit`, its JSON and its table), and the reference vehicle the table
sets beside the estimates (and whose values a fit holds for parameters it does not fit).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from aerialftc.vehicles import CRAZYFLIE_F2015

PARAMS = ("k", "I_xx", "I_yy", "I_zz", "c_Q", "I_r")
UNITS = {"k": "N/RPM^2", "c_Q": "N m/RPM^2", "I_r": "kg m^2", "c_Q/I_zz": "1/(s^2 RPM^2)"}
UNITS.update({p: "kg m^2" for p in ("I_xx", "I_yy", "I_zz")})
REFERENCE = CRAZYFLIE_F2015  # held values; Förster's inertia beside the estimates
POLYORDER = 3  # Savitzky-Golay polynomial order of the differentiator and smoother


@dataclass(frozen=True)
class Estimate:
    """One parameter: value and 95 % interval, how it was obtained, and why if not identified."""

    value: float | None  # None: not identified (held at ``held`` in the fit)
    ci: tuple[float, float] | None = None  # hull of the Jacobian and bootstrap intervals
    status: str = "fitted"  # fitted | fixed | held | not identified
    note: str = ""
    held: float | None = None  # the value the fit used when not fitted
    ci_jacobian: tuple[float, float] | None = None
    ci_bootstrap: tuple[float, float] | None = None

    def used(self) -> float:
        return self.value if self.value is not None else self.held

    def to_json_dict(self) -> dict:
        return {
            "value": self.value,
            "ci": None if self.ci is None else list(self.ci),
            "status": self.status,
            "note": self.note,
            "held": self.held,
            "ci_jacobian": None if self.ci_jacobian is None else list(self.ci_jacobian),
            "ci_bootstrap": None if self.ci_bootstrap is None else list(self.ci_bootstrap),
        }


@dataclass(frozen=True)
class FlightFit:
    """Identified k, c_Q, inertias (and I_r) with 95 % intervals, statuses and residuals.

    ``fit.k``, ``fit.k_ci``, ``fit.I_xx`` … read :attr:`estimates` (None when not identified).
    """

    estimates: dict  # name -> Estimate, PARAMS and "c_Q/I_zz"
    k_source: str  # "accelerometer", "position", "fixed", "held"
    k_position: float | None  # N/RPM², from stateEstimate.z
    residuals: dict  # row -> rms: Z (m/s²), roll, pitch, yaw (rad/s²); None for a row not used
    r2: dict  # row -> coefficient of determination of the fitted row
    mass: float  # kg, as given
    arm_length: float  # m, l_f = l_s used
    pwm_coeffs: tuple[float, ...]  # rotor model used for ω
    T_c_up: float
    T_c_down: float
    pwm_source: str  # "logged", "lee", "mellinger"
    smoothing_window: float  # s, Savitzky-Golay window
    trim: float  # s, left out at each end of each segment
    n_samples: int
    segments: tuple = ()  # (t_from, t_to) s of each segment fitted
    dropped: tuple = ()  # (t_from, t_to) s of segments too short to fit
    mass_sensitivity: dict = field(default_factory=dict)  # name -> d ln p / d ln m
    torque_offsets: dict = field(default_factory=dict)  # b_x, b_y, b_z (N·m), 0 if not fitted
    bootstrap: int = 0  # replicates
    block: float = 0.0  # s, bootstrap block
    notes: tuple = ()

    def __getattr__(self, name):
        est = self.__dict__.get("estimates", {})
        if name in est:
            return est[name].value
        if name.endswith("_ci") and name[:-3] in est:
            return est[name[:-3]].ci
        if name == "c_Q_over_I_zz" or name == "c_Q_over_I_zz_ci":
            return getattr(self, name.replace("c_Q_over_I_zz", "c_Q/I_zz"))
        if name.startswith("residual_") and name.endswith("_rms"):
            row = name[len("residual_") : -len("_rms")]
            return self.residuals["Z" if row == "z" else row]
        raise AttributeError(name)

    def to_json_dict(self) -> dict:
        d = {}
        for name, est in self.estimates.items():
            key = name.replace("/", "_over_")
            d[key] = est.value
            d[key + "_ci"] = None if est.ci is None else list(est.ci)
        d.update(
            parameters={n: e.to_json_dict() for n, e in self.estimates.items()},
            k_source=self.k_source,
            k_position=self.k_position,
            residuals=dict(self.residuals),
            r2=dict(self.r2),
            mass=self.mass,
            arm_length=self.arm_length,
            mass_sensitivity=dict(self.mass_sensitivity),
            torque_offsets=dict(self.torque_offsets),
            rotor={
                "pwm_coeffs": list(self.pwm_coeffs),
                "T_c_up": self.T_c_up,
                "T_c_down": self.T_c_down,
                "pwm_source": self.pwm_source,
            },
            smoothing={
                "method": "Savitzky-Golay",
                "polyorder": POLYORDER,
                "window_s": self.smoothing_window,
            },
            bootstrap={"replicates": self.bootstrap, "block_s": self.block},
            segments=[list(s) for s in self.segments],
            segments_dropped=[list(s) for s in self.dropped],
            n_samples=self.n_samples,
            notes=list(self.notes),
        )
        return d

    def table(self) -> str:
        return format_fit(self)


def _reference(name):
    if name == "c_Q/I_zz":
        return REFERENCE.c_Q / REFERENCE.I_zz
    return float(getattr(REFERENCE, name))


def format_fit(fit) -> str:
    """The fit as a table beside the reference vehicle's values, then what the fit used."""
    head = (
        f"{'parameter':<10}{'estimate':>12}{'95% CI low':>12}{'95% CI high':>12}"
        f"{REFERENCE.name:>17}  {'unit':<14}status"
    )
    lines = ["flight fit (eq 2.92)", head]
    for name, e in fit.estimates.items():
        value = "" if e.value is None else f"{e.value:.5g}"
        lo, hi = ("", "") if e.ci is None else (f"{e.ci[0]:.5g}", f"{e.ci[1]:.5g}")
        status = e.status
        if e.status == "held":
            status = f"held at {e.held:.4g} (not fitted)"
        elif e.status == "not identified":
            status = f"not identified (held at {e.held:.4g}): {e.note}"
        lines.append(
            f"{name:<10}{value:>12}{lo:>12}{hi:>12}{_reference(name):>17.5g}  "
            f"{UNITS[name]:<14}{status}"
        )
    res = ", ".join(
        f"{row} {v:.4g}" + ("" if fit.r2.get(row) is None else f" (R² {fit.r2[row]:.2f})")
        for row, v in fit.residuals.items()
        if v is not None
    )
    lines.append(f"residuals (rms; Z in m/s², the others rad/s²): {res}")
    lines.append(
        f"k from stateEstimate.z (cross-check): {fit.k_position:.5g} N/RPM^2; k from: "
        f"{fit.k_source}"
    )
    sens = ", ".join(f"{p} {v:.2f}" for p, v in fit.mass_sensitivity.items())
    lines.append(f"mass sensitivity d ln(p)/d ln(m) at m = {fit.mass:g} kg: {sens}")
    seg = ", ".join(f"{a:.2f}-{b:.2f}" for a, b in fit.segments)
    lines.append(
        f"fitted {fit.n_samples} samples in {len(fit.segments)} segment(s) (s from the log's "
        f"start: {seg})" + (f"; {len(fit.dropped)} too short dropped" if fit.dropped else "")
    )
    if fit.bootstrap:
        lines.append(
            "intervals: hull of the least-squares (Jacobian) interval and a block bootstrap of "
            f"{fit.bootstrap} replicates ({fit.block:g} s blocks)"
        )
    else:
        lines.append("intervals: least-squares (Jacobian) only, no bootstrap")
    lines += [f"note: {n}" for n in fit.notes]
    return "\n".join(lines)
