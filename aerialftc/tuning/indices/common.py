"""Shared parts of the Chapter 4 indices: bands, STFT settings, input checks, band sums."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import get_window

THESIS_BAND = (0.1, 1.0)  # chattering band: from 10 % of the highest frequency (Section 4.5)
FULL_BAND = (0.0, 1.0)  # control-input oscillation indices use the full range (Section 4.4)
_WINDOWS = ("hann", "hamming", "bartlett")  # eq 4.7, 4.8, 4.9
_UNIFORM_RTOL = 0.01  # spectral indices need sampling steps within 1 % of their mean


@dataclass(frozen=True)
class StftSettings:
    """STFT window used by the STFT indices (Section 4.5.4; thesis choice Hann, 45, 90 %).

    Parameters
    ----------
    window : str
        ``"hann"`` (eq 4.7), ``"hamming"`` (eq 4.8) or ``"bartlett"`` (eq 4.9); symmetric.
    size : int
        Window length M in samples, at least 4.
    overlap : float
        Overlap as a fraction of M in [0, 1); L = round-half-up(overlap·M), capped at M − 1.
    surface_tolerance : float
        |s| at or below this counts as zero when the surface instants of eq 4.11 are found
        (:func:`aerialftc.tuning.indices.surface_instants`), in the surface's own units; ≥ 0.
        The default 1e-9 is far above rounding (a surface held at an exact equilibrium — the
        Y DoF of a flight along X, a continuous reaching law in a still hover — sits at 1e-16
        to 1e-13 with a random sign) and far below any motion (1 nm/s, 1 nrad/s); 0.0 is the
        literal np.sign reading.
    """

    window: str = "hann"
    size: int = 45  # samples, M
    overlap: float = 0.9  # fraction of M, L/M
    surface_tolerance: float = 1e-9  # |s| counted as zero for the sign changes of eq 4.11

    def __post_init__(self) -> None:
        if self.window not in _WINDOWS:
            raise ValueError(f"window must be one of {_WINDOWS}, got {self.window!r}")
        if isinstance(self.size, bool) or not isinstance(self.size, int | np.integer):
            raise ValueError(f"size must be an integer, got {self.size!r}")
        if self.size < 4:
            raise ValueError(f"size must be at least 4 samples, got {self.size}")
        if not (np.isfinite(self.overlap) and 0.0 <= self.overlap < 1.0):
            raise ValueError(f"overlap must lie in [0, 1), got {self.overlap!r}")
        tol = self.surface_tolerance
        if isinstance(tol, bool) or not (isinstance(tol, int | float) and np.isfinite(tol)):
            raise ValueError(f"surface_tolerance must be a finite number, got {tol!r}")
        if tol < 0.0:
            raise ValueError(f"surface_tolerance must be >= 0, got {tol!r}")

    @property
    def overlap_samples(self) -> int:
        """Overlap length L in samples (90 % of 45 → 41, as in the thesis)."""
        return min(int(np.floor(self.overlap * self.size + 0.5)), self.size - 1)

    @property
    def hop(self) -> int:
        """Hop size R = M − L in samples (eq 4.6)."""
        return self.size - self.overlap_samples

    def window_values(self) -> np.ndarray:
        """The symmetric window h[0..M−1] (eq 4.7–4.9, Matlab ``hann``/``hamming``/``bartlett``)."""
        return get_window(self.window, self.size, fftbins=False)


_DEFAULT_STFT = StftSettings()


# -- input handling ------------------------------------------------------------------------------
def _check_time(t) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"t must be 1-D, got shape {t.shape}")
    if t.size < 2:
        raise ValueError(f"t must have at least 2 samples, got {t.size}")
    if not np.all(np.isfinite(t)):
        raise ValueError("t contains non-finite values")
    if not np.all(np.diff(t) > 0):
        raise ValueError("t must be strictly increasing")
    return t


def _check_signal(x, t: np.ndarray, name: str) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim == 0 or x.shape[-1] != t.size:
        raise ValueError(f"{name} must have last axis of length len(t)={t.size}, got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} contains non-finite values")
    return x


def _check_span(span, t: np.ndarray) -> tuple[float, float]:
    if span is None:
        return float(t[0]), float(t[-1])
    try:
        t0, t1 = (float(v) for v in span)
    except (TypeError, ValueError):
        raise ValueError(f"span must be a pair (t0, t1), got {span!r}") from None
    tol = 1e-6 * float(np.median(np.diff(t)))
    if not (np.isfinite(t0) and np.isfinite(t1) and t0 < t1):
        raise ValueError(f"span must be finite with t0 < t1, got {span!r}")
    if t0 < t[0] - tol or t1 > t[-1] + tol:
        raise ValueError(f"span {span!r} lies outside the data [{t[0]}, {t[-1]}]")
    return max(t0, float(t[0])), min(t1, float(t[-1]))


def _check_band(band) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in band)
    except (TypeError, ValueError):
        raise ValueError(f"band must be a pair (a, b), got {band!r}") from None
    if not (0.0 <= a < b <= 1.0):
        raise ValueError(f"band must satisfy 0 <= a < b <= 1, got {band!r}")
    return a, b


def _span_samples(t: np.ndarray, span, min_samples: int) -> tuple[slice, float]:
    """The samples in the span (a slice: t is increasing) and their sampling frequency (Hz)."""
    t0, t1 = _check_span(span, t)
    tol = 1e-6 * float(np.median(np.diff(t)))
    first = int(np.searchsorted(t, t0 - tol, side="left"))  # first t ≥ t0 − tol
    stop = int(np.searchsorted(t, t1 + tol, side="right"))  # past the last t ≤ t1 + tol
    n = stop - first
    if n < min_samples:
        raise ValueError(f"span holds {n} samples, needs at least {min_samples}")
    dt = np.diff(t[first:stop])
    if np.max(np.abs(dt - dt.mean())) > _UNIFORM_RTOL * dt.mean():
        raise ValueError("t must be uniformly sampled (within 1 %) for spectral indices")
    return slice(first, stop), 1.0 / float(dt.mean())


# -- spectral sums shared by eq 4.5, 4.10 and 4.12 ----------------------------------------------
def _band_sums(f: np.ndarray, amp: np.ndarray, fs: float, band) -> dict[str, np.ndarray]:
    """Σ f·A, Σ A, Σ A², Σ f·A² over the bins with a·F_s/2 ≤ f ≤ b·F_s/2."""
    a, b = _check_band(band)
    nyquist = 0.5 * fs
    eps = 1e-9 * nyquist
    sel = (f >= a * nyquist - eps) & (f <= b * nyquist + eps)
    fa, aa = f[sel], amp[..., sel]
    return {
        "fa": np.sum(fa * aa, axis=-1),
        "a": np.sum(aa, axis=-1),
        "s": np.sum(aa**2, axis=-1),
        "fs": np.sum(fa * aa**2, axis=-1),
    }
