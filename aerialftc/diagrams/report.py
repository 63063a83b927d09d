"""What a flight writes: ``summary.json`` (DESIGN.md's fields), the log and the PNG plots.

Per-DoF signals for the indices (Ch 4, computed on the *actual* control inputs as the thesis
does): the error e = x − x_d (roll and pitch against the cascade's desired attitude), the
control input (X, Y: the virtual inputs U_x, U_y of 3.4–3.5 realised by the actual thrust and
attitude; Z, roll, pitch, yaw: the actual U1..U4 from the rotor speeds after lag and fault) and
the controller's sliding surface.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from aerialftc.diagrams.flight import FlightLog
from aerialftc.frames import DOF_NAMES, POSE
from aerialftc.outputs import write_json
from aerialftc.scenario import Scenario
from aerialftc.systems.smc import attitude_to_virtual
from aerialftc.tuning import indices as ix


def dof_inputs(phi, theta, psi, U, mass: float) -> np.ndarray:
    """(..., 6) control input per DoF: U_x, U_y (3.4–3.5) of thrust U1 at attitude (φ, θ, ψ),
    then U1, U2, U3, U4 (``U`` (..., 4)); leading axes broadcast."""
    ux, uy = attitude_to_virtual(phi, theta, psi, U[..., 0], mass)
    out = np.empty(np.broadcast_shapes(ux.shape, U.shape[:-1]) + (6,))
    out[..., 0], out[..., 1], out[..., 2:] = ux, uy, U
    return out


def actual_dof_inputs(log: FlightLog, mass: float) -> np.ndarray:
    """(N, 6) actual control input per DoF: U_x, U_y (3.4–3.5), U1, U2, U3, U4."""
    pose = log.signals["state"][:, POSE]
    return dof_inputs(pose[:, 3], pose[:, 4], pose[:, 5], log.signals["control_actual"], mass)


def desired_dof_inputs(log: FlightLog, mass: float) -> np.ndarray:
    """(N, 6) desired control input per DoF (the controller's U with the desired attitude)."""
    pose, att = log.signals["state"][:, POSE], log.signals["attitude_reference"]
    return dof_inputs(att[:, 0], att[:, 1], pose[:, 5], log.signals["control"], mass)


def flight_indices(log: FlightLog, scenario: Scenario) -> tuple[dict, dict, dict]:
    """(indices, all_indices, max_abs_error) per DoF for summary.json."""
    t = log.t
    e = log.tracking_error()
    u = actual_dof_inputs(log, scenario.vehicle.mass)
    s = log.signals["sliding_surface"]
    # a diverged flight's last row can hold the non-finite command that diverged it: the
    # indices are of the rows before the first non-finite one
    finite = np.isfinite(e).all(axis=1) & np.isfinite(u).all(axis=1) & np.isfinite(s).all(axis=1)
    if not finite.all():
        k = int(np.argmin(finite))
        t, e, u, s = t[:k], e[:k], u[:k], s[:k]
    t_end = float(t[-1]) if len(t) else 0.0
    fault_times = [f.t for f in scenario.faults if f.t < t_end]
    t_fault = min(fault_times) if fault_times else None
    out, extra, max_err = {}, {}, {}
    enough = len(t) >= 64
    for i, dof in enumerate(DOF_NAMES):
        d = {"IAE_n": None, "IAE_f": None, "ITAE": None, "IACI": None, "IFAP": None}
        if enough:
            t0 = float(t[0])
            if t_fault is not None and t_fault > t0:
                d["IAE_n"] = float(ix.iae(t, e[:, i], span=(t0, t_fault)))
                d["IAE_f"] = float(ix.iae(t, e[:, i], span=(t_fault, t_end)))
            else:
                d["IAE_n"] = float(ix.iae(t, e[:, i]))
            d["ITAE"] = float(ix.itae(t, e[:, i]))
            d["IACI"] = float(ix.iaci(t, u[:, i]))
            d["IFAP"] = float(ix.ifap(t, u[:, i], s[:, i]))
            extra[dof] = {
                k: float(v) for k, v in ix.all_indices(t, e[:, i], u[:, i], s[:, i]).items()
            }
        out[dof] = d
        max_err[dof] = float(np.abs(e[:, i]).max()) if len(t) else None
    return out, extra, max_err


def _fault_summary(fault) -> dict:
    """rotor, loss, t (DESIGN's summary), and kind, ramp, until, on, off where not default."""
    d = fault.as_dict()
    if not d["ramp"]:
        del d["ramp"]
    return d


def write_summary(path: Path, log: FlightLog, scenario: Scenario, **extra) -> dict:
    """Write ``summary.json``; returns the dict."""
    indices, all_ix, max_err = flight_indices(log, scenario)
    summary = {
        "scenario": scenario.name,
        "vehicle": scenario.vehicle.name,
        "controller": scenario.controller,
        "fdd": scenario.fdd,
        "seed": scenario.seed,
        "status": log.status,
        "message": log.message,
        "sim_time_s": log.sim_time_s,
        "wall_time_s": log.wall_time_s,
        "real_time_factor": log.sim_time_s / log.wall_time_s if log.wall_time_s > 0 else None,
        "faults": [_fault_summary(f) for f in scenario.faults],
        "indices": indices,
        "all_indices": all_ix,
        "max_abs_error": max_err,
        "saturation_fraction": float(np.mean(log.signals["saturated"])) if len(log.t) else None,
        "samples_collected": extra.pop("samples_collected", 0),
        "samples_planned": extra.pop("samples_planned", 0),
        "coverage_fraction": extra.pop("coverage_fraction", None),
    }
    summary.update(extra)
    write_json(path, summary)  # strict JSON: a non-finite index is null, listed in "nonfinite"
    return summary


def pyplot():
    """matplotlib's pyplot on the file-only Agg backend (imported on first use: about 0.5 s)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_plots(out_dir: Path, log: FlightLog, scenario: Scenario) -> list[Path]:
    """PNG plots: tracking errors, desired and actual control inputs, rotors, path."""
    plt = pyplot()

    out_dir = Path(out_dir)
    t = log.t
    paths = []
    fault_t = [f.t for f in scenario.faults if len(t) and f.t <= t[-1]]

    def mark(ax):
        for ft in fault_t:
            ax.axvline(ft, color="r", lw=0.8, ls="--")

    e = log.tracking_error()
    units = ("m", "m", "m", "rad", "rad", "rad")
    fig, axes = plt.subplots(6, 1, figsize=(9, 11), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(*_envelope(t, e[:, i]), lw=0.8)
        ax.set_ylabel(f"e_{DOF_NAMES[i]} [{units[i]}]")
        mark(ax)
    axes[0].set_title(
        f"{scenario.name}: tracking error, {scenario.controller} (fdd {scenario.fdd})"
    )
    axes[-1].set_xlabel("t [s]")
    paths.append(_save(fig, out_dir / "tracking_error.png"))

    m = scenario.vehicle.mass
    ud, ua = desired_dof_inputs(log, m), actual_dof_inputs(log, m)
    labels = ("U_x [m/s²]", "U_y [m/s²]", "U1 [N]", "U2 [N·m]", "U3 [N·m]", "U4 [N·m]")
    fig, axes = plt.subplots(6, 1, figsize=(9, 11), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(*_envelope(t, ud[:, i]), lw=0.8, label="desired")
        ax.plot(*_envelope(t, ua[:, i]), lw=0.8, label="actual")
        ax.set_ylabel(labels[i])
        mark(ax)
    axes[0].legend(loc="upper right")
    axes[0].set_title("control inputs")
    axes[-1].set_xlabel("t [s]")
    paths.append(_save(fig, out_dir / "control_inputs.png"))

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for i in range(4):
        a1.plot(*_envelope(t, log.signals["rotor_speed"][:, i]), lw=0.8, label=f"rotor {i + 1}")
    a1.axhline(scenario.vehicle.omega_max, color="k", lw=0.6, ls=":")
    a1.set_ylabel("rotor speed [RPM]")
    a1.legend(loc="lower right", ncol=4)
    for i in range(4):
        a2.plot(*_envelope(t, log.signals["effectiveness"][:, i]), lw=1.0, label=f"f_e{i + 1}")
    if "effectiveness_estimate" in log.signals:
        for i in range(4):
            a2.plot(*_envelope(t, log.signals["effectiveness_estimate"][:, i]), lw=0.8, ls="--")
    a2.set_ylabel("effectiveness")
    a2.set_xlabel("t [s]")
    a2.legend(loc="lower left", ncol=4)
    paths.append(_save(fig, out_dir / "rotors.png"))

    pose = log.signals["state"]
    ref = log.signals["reference"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.5))
    thin = slice(None, None, max(1, len(t) // (2 * _PLOT_POINTS)))  # smooth paths: a stride
    a1.plot(ref[thin, 0], ref[thin, 1], "k--", lw=1, label="reference")
    a1.plot(pose[thin, 0], pose[thin, 1], lw=1, label="flown")
    a1.set_xlabel("X [m]")
    a1.set_ylabel("Y [m]")
    a1.axis("equal")
    # explicit legend places: loc="best" scans every drawn point (seconds on a long flight)
    a1.legend(loc="upper right")
    a2.plot(*_envelope(t, ref[:, 2]), "k--", lw=1, label="Z ref")
    a2.plot(*_envelope(t, pose[:, 2]), lw=1, label="Z")
    a2.set_xlabel("t [s]")
    a2.set_ylabel("Z [m]")
    a2.legend(loc="upper right")
    paths.append(_save(fig, out_dir / "path.png"))

    if "arm_state" in log.signals:
        n = log.signals["arm_state"].shape[1] // 2
        fig, ax = plt.subplots(figsize=(9, 3.5))
        for i in range(n):
            ax.plot(*_envelope(t, log.signals["joint_reference"][:, i]), "--", lw=1,
                    label=f"q{i + 1} ref")  # fmt: skip
            ax.plot(*_envelope(t, log.signals["arm_state"][:, i]), lw=1, label=f"q{i + 1}")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("joint angle [rad]")
        ax.legend(loc="upper right", ncol=2)
        paths.append(_save(fig, out_dir / "arm.png"))
    if "ee_position" in log.signals:
        err = np.linalg.norm(
            log.signals["ee_position"] - log.signals["ee_reference"][:, :3], axis=1
        )
        fig, ax = plt.subplots(figsize=(9, 3.5))
        ax.semilogy(*_envelope(t, np.maximum(err, 1e-9)), lw=0.8)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("|EE error| in O_0 [m]")
        ax.set_title("end-effector tracking error (CLIK)")
        paths.append(_save(fig, out_dir / "end_effector.png"))
    spec = scenario.mission.coverage
    if spec is not None:
        from aerialftc.diagrams.coverage import plot_plan

        fig, ax = plt.subplots(figsize=(7, 7))
        plot_plan(ax, spec.field, spec.plan, samples=spec.samples, flown=pose[thin, :2])
        ax.set_title(f"{scenario.name}: top view")
        paths.append(_save(fig, out_dir / "top_view.png"))
    plt.close("all")
    return paths


_PLOT_POINTS = 4000  # buckets per plotted line: a few per pixel column of a 9-inch figure


def _envelope(t, y, n: int = _PLOT_POINTS):
    """``(t, y)`` thinned for a line plot: of each of ``n`` equal buckets the minimum and the
    maximum, in time order, so that a chattering signal keeps its visible band (a 190,000-sample
    flight drawn whole took seconds per figure for ~1,000 pixel columns)."""
    t, y = np.asarray(t), np.asarray(y)
    if t.size <= 2 * n:
        return t, y
    k = t.size // n
    m = k * n
    tb, yb = t[:m].reshape(n, k), y[:m].reshape(n, k)
    i_min, i_max = np.argmin(yb, axis=1), np.argmax(yb, axis=1)
    first, last = np.minimum(i_min, i_max), np.maximum(i_min, i_max)
    rows = np.arange(n)
    tt = np.stack([tb[rows, first], tb[rows, last]], axis=1).ravel()
    yy = np.stack([yb[rows, first], yb[rows, last]], axis=1).ravel()
    return np.r_[tt, t[m:]], np.r_[yy, y[m:]]


def _save(fig, path: Path) -> Path:
    """Save at fixed margins in inches (room for a tick column, a label and a title): the
    figures' layouts are known, and ``tight_layout`` drew each figure once more just to measure
    it (half the CPU of ``write_plots`` on a long flight)."""
    w, h = fig.get_size_inches()
    fig.subplots_adjust(left=0.95 / w, right=1 - 0.25 / w, bottom=0.55 / h, top=1 - 0.4 / h,
                        hspace=0.35 * 11 / h if h < 11 else 0.2, wspace=0.3)  # fmt: skip
    fig.savefig(path, dpi=110)
    return path
