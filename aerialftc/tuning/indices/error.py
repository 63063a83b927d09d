"""Error and control-input indices (eq 4.1, Section 4.2.2): ITAE, IAE, ISE, ITSE, ITACI, …"""

from __future__ import annotations

import numpy as np

from aerialftc.tuning.indices.common import (
    _check_signal,
    _check_span,
    _check_time,
)

_BLOCK_ELEMENTS = 1 << 18  # samples per block of the integral indices: 2 MB temporaries


# -- error and control-input indices (eq 4.1, Section 4.2.2) ------------------------------------
def _integration_weights(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """w (N,) with Σ w_i g_i = ∫_{t0}^{t1} of the piecewise-linear interpolant of g.

    The trapezoid rule on the nodes t0, the samples strictly inside (t0, t1), t1; the end nodes
    are linear interpolations between their neighbouring samples, so their weights are shared
    between those two samples.
    """
    inside = np.flatnonzero((t > t0) & (t < t1))
    nodes = np.concatenate(([t0], t[inside], [t1]))
    half = 0.5 * np.diff(nodes)
    node_w = np.zeros(nodes.size)
    node_w[:-1] += half
    node_w[1:] += half
    w = np.zeros(t.size)
    w[inside] = node_w[1:-1]
    for tq, wq in ((t0, node_w[0]), (t1, node_w[-1])):
        i = int(np.clip(np.searchsorted(t, tq, side="right") - 1, 0, t.size - 2))
        a = (tq - t[i]) / (t[i + 1] - t[i])
        w[i] += wq * (1.0 - a)
        w[i + 1] += wq * a
    return w


def _time_integral(t, x, span, time_power: int, value_power: int, name: str) -> np.ndarray:
    """∫ t^p |x|^q dt over the span, exact for the piecewise-linear interpolant of the integrand."""
    t = _check_time(t)
    x = _check_signal(x, t, name)
    t0, t1 = _check_span(span, t)
    w = _integration_weights(t, t0, t1) * t**time_power  # the integral is linear in |x|^q
    rows = x.reshape(-1, t.size)
    # blocks that are contiguous in memory: of samples when the rows are columns side by side
    by_sample = rows.flags.f_contiguous and not rows.flags.c_contiguous
    axis = 1 if by_sample else 0
    step = max(1, _BLOCK_ELEMENTS // rows.shape[1 - axis])
    out = np.zeros(rows.shape[0])
    for b in range(0, rows.shape[axis], step):
        cut = (slice(None), slice(b, b + step)) if by_sample else slice(b, b + step)
        g = np.abs(rows[cut])
        if value_power != 1:
            g **= value_power
        if by_sample:
            out += g @ w[b : b + step]
        else:
            out[cut] = g @ w
    return out.reshape(x.shape[:-1])[()]


def itae(t, e, *, span=None) -> np.ndarray:
    """Integral time-weighted absolute error, ∫ t|e(t)| dt (eq 4.1).

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times in seconds, strictly increasing.
    e : array_like, shape (..., N)
        Error samples; the last axis is time.
    span : (float, float), optional
        Time span [t0, t1] to integrate over; default the whole record.

    Returns
    -------
    numpy.ndarray, shape (...)
        The index, one per batch element.

    Examples
    --------
    >>> t = np.linspace(0.0, 2.0, 201)
    >>> round(float(itae(t, np.ones_like(t))), 12)  # ∫₀² t dt
    2.0
    """
    return _time_integral(t, e, span, 1, 1, "e")


def iae(t, e, *, span=None) -> np.ndarray:
    """Integral absolute error, ∫ |e(t)| dt (eq 4.1); arguments as :func:`itae`."""
    return _time_integral(t, e, span, 0, 1, "e")


def ise(t, e, *, span=None) -> np.ndarray:
    """Integral squared error, ∫ e²(t) dt (eq 4.1); arguments as :func:`itae`."""
    return _time_integral(t, e, span, 0, 2, "e")


def itse(t, e, *, span=None) -> np.ndarray:
    """Integral time-weighted squared error, ∫ t e²(t) dt (eq 4.1); arguments as :func:`itae`."""
    return _time_integral(t, e, span, 1, 2, "e")


def itaci(t, u, *, span=None) -> np.ndarray:
    """Integral time-weighted absolute control input, ∫ t|u| dt (Section 4.2.2)."""
    return _time_integral(t, u, span, 1, 1, "u")


def iaci(t, u, *, span=None) -> np.ndarray:
    """Integral absolute control input, ∫ |u| dt (Section 4.2.2)."""
    return _time_integral(t, u, span, 0, 1, "u")


def isci(t, u, *, span=None) -> np.ndarray:
    """Integral squared control input, ∫ u² dt (Section 4.2.2)."""
    return _time_integral(t, u, span, 0, 2, "u")


def itsci(t, u, *, span=None) -> np.ndarray:
    """Integral time-weighted squared control input, ∫ t u² dt (Section 4.2.2)."""
    return _time_integral(t, u, span, 1, 2, "u")
