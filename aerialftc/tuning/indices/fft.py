"""FFT chattering indices (eq 4.2–4.5): IFAFA, IAFA, ISFA, IFSFA."""

from __future__ import annotations

import numpy as np

from aerialftc.tuning.indices.common import (
    THESIS_BAND,
    _band_sums,
    _check_signal,
    _check_time,
    _span_samples,
)


# -- FFT chattering indices (eq 4.2–4.5) --------------------------------------------------------
def amplitude_spectrum(t, u, *, span=None) -> tuple[np.ndarray, np.ndarray]:
    """One-sided amplitude spectrum of u (eq 4.2–4.4).

    Parameters
    ----------
    t : array_like, shape (N,)
        Uniform sample times in seconds.
    u : array_like, shape (..., N)
        Control input; the last axis is time.
    span : (float, float), optional
        Use the samples with t0 ≤ t ≤ t1.

    Returns
    -------
    f : numpy.ndarray, shape (K,)
        Bin frequencies k·F_s/n in Hz, k = 0..⌊n/2⌋.
    A : numpy.ndarray, shape (..., K)
        Amplitudes: |Y|/n at DC and Nyquist, 2|Y|/n elsewhere, so A·sin(2πf₀t) reads A at f₀.
    """
    t = _check_time(t)
    u = _check_signal(u, t, "u")
    sl, fs = _span_samples(t, span, 2)
    x = u[..., sl]
    n = x.shape[-1]
    y = np.fft.rfft(x, axis=-1)  # eq 4.2–4.3
    amp = np.abs(y) / n
    amp[..., 1 : (n + 1) // 2] *= 2.0  # eq 4.4: interior bins doubled; DC (and Nyquist) not
    return np.fft.rfftfreq(n, d=1.0 / fs), amp


def fft_indices(t, u, *, band=THESIS_BAND, span=None) -> dict[str, np.ndarray]:
    """IFAFA, IAFA, ISFA, IFSFA of eq 4.5 from one FFT.

    Parameters
    ----------
    t, u, span
        As :func:`amplitude_spectrum`.
    band : (float, float)
        Fractions (a, b) of the frequency span [0, F_s/2]; thesis (0.1, 1.0). (0, 1) gives the
        FFT control-input oscillation indices of Section 4.4.

    Returns
    -------
    dict
        ``{"IFAFA", "IAFA", "ISFA", "IFSFA"}`` → arrays of shape (...); f in Hz.
    """
    t = _check_time(t)
    f, amp = amplitude_spectrum(t, u, span=span)
    _, fs = _span_samples(t, span, 2)
    s = _band_sums(f, amp, fs, band)
    return {"IFAFA": s["fa"], "IAFA": s["a"], "ISFA": s["s"], "IFSFA": s["fs"]}


def ifafa(t, u, *, band=THESIS_BAND, span=None) -> np.ndarray:
    """Integral frequency-weighted absolute frequency amplitude, Σ f A[k] (eq 4.5)."""
    return fft_indices(t, u, band=band, span=span)["IFAFA"]


def iafa(t, u, *, band=THESIS_BAND, span=None) -> np.ndarray:
    """Integral absolute frequency amplitude, Σ A[k] (eq 4.5)."""
    return fft_indices(t, u, band=band, span=span)["IAFA"]


def isfa(t, u, *, band=THESIS_BAND, span=None) -> np.ndarray:
    """Integral squared frequency amplitude, Σ A[k]² (eq 4.5)."""
    return fft_indices(t, u, band=band, span=span)["ISFA"]


def ifsfa(t, u, *, band=THESIS_BAND, span=None) -> np.ndarray:
    """Integral frequency-weighted squared frequency amplitude, Σ f A[k]² (eq 4.5)."""
    return fft_indices(t, u, band=band, span=span)["IFSFA"]
