"""Performance indices of Chapter 4: error, control-input, chattering and oscillation indices.

Every function here is pure: it takes an explicit time axis ``t`` (1-D, seconds, strictly
increasing) and one or more signals whose **last** axis is time, shape ``(..., N)``, and returns
one value per leading batch element (a 0-d ``numpy.float64`` for a 1-D signal). Every index takes
``span=(t0, t1)`` to evaluate it over part of the record, so the fault-free IAE_n and faulty IAE_f
of Chapter 6 are ``iae(t, e, span=(0, t_fault))`` and ``iae(t, e, span=(t_fault, t_end))``.

Indices
-------
Error (eq 4.1) and control input (Section 4.2.2), trapezoidal integration::

    ITAE = ∫ t|e| dt,  IAE = ∫ |e| dt,  ISE = ∫ e² dt,  ITSE = ∫ t e² dt
    ITACI, IACI, ISCI, ITSCI: the same on the control input u.

FFT chattering (eq 4.2–4.5), over the band ``a·f_N ≤ f ≤ b·f_N`` (f_N = F_s/2, thesis a = 10 %)::

    IFAFA = Σ f A[k],  IAFA = Σ A[k],  ISFA = Σ A[k]²,  IFSFA = Σ f A[k]²

STFT chattering (eq 4.6–4.11) with the mean spectrum P̄ over the frames where s changes sign::

    IFAP = Σ f P̄[k],  IAP = Σ P̄[k],  ISP = Σ P̄[k]²,  IFSP = Σ f P̄[k]²

STFT control-input oscillation (eq 4.12–4.13), full band::

    IFACO = Σ f O[k],  IACO = Σ O[k],  ISCO = Σ O[k]²,  IFSCO = Σ f O[k]²

Readings of the thesis (where it is silent or ambiguous)
--------------------------------------------------------
* Time weighting: ``t`` in ITAE/ITSE/ITACI/ITSCI is the time axis as given (absolute time, not
  time since ``t0``), so indices over adjacent spans add up to the index over their union.
* Span: the integral indices integrate the piecewise-linear interpolant of the integrand exactly
  over ``[t0, t1]`` (interpolated at ends that fall between samples); the spectral indices use the
  samples with ``t0 ≤ t ≤ t1``.
* Amplitude (eq 4.4): the one-sided amplitude spectrum of the Matlab recipe the thesis follows,
  A[0] = |Y[0]|/n, A[k] = 2|Y[k]|/n for 0 < k < n/2, A[n/2] = |Y[n/2]|/n (n even), on the bins
  f_k = k·F_s/n, k = 0..⌊n/2⌋. Eq 4.4 prints no 1/n; without it A would grow with the record
  length and a tone of amplitude A would not read A. The printed range "2 ≤ k ≤ n/2 − 1" (Matlab
  one-based) is read as all interior bins.
* Band: fractions ``(a, b)`` of the frequency span [0, F_s/2]; a bin enters when
  ``a·F_s/2 ≤ f_k ≤ b·F_s/2``. The same definition serves FFT and STFT bins.
* STFT (eq 4.6): raw, unscaled one-sided DFT of each windowed frame (what Matlab's ``stft``
  returns, and what eq 4.6 prints); symmetric windows (eq 4.7–4.9 with M = N + 1 points, Matlab's
  ``hann``/``hamming``/``bartlett``); frames lie wholly inside the record, frame m covering samples
  mR … mR + M − 1; overlap length L = round-half-up(overlap·M) (90 % of 45 → 41 as in the thesis),
  hop R = M − L.
* Frames of P̄ (eq 4.11): a sign change of s happens between samples j and j + 1 when
  sign(s_j) ≠ sign(s_{j+1}) (np.sign, so touching zero counts). The instants used are j + 1 (the
  change) and j (the instant prior), each counted once. Each instant takes the STFT frame whose
  centre (mR + (M − 1)/2) is nearest to it (ties to the later frame; instants before the first or
  after the last centre take the first/last frame), and P̄ is the mean of |Y[m, k]| over the
  instants, so r is the number of instants and a frame holding several instants weighs more.
  If s never changes sign the sliding surface is never reached, P̄ is undefined, and IFAP, IAP,
  ISP and IFSP are defined as 0.0 (no chattering measured). Frames holding no instant weigh
  zero in P̄, so only the frames holding one are transformed (a few % of them in a tuning
  flight), in blocks of bounded size: thousands of flights cost milliseconds each, not GBs.
* Frames of O (eq 4.13): m is unspecified; O[k] is read as the mean of |Y[m, k]| over all frames,
  the all-frames, full-band counterpart of P̄. Full band includes DC (f = 0), which IFACO and
  IFSCO weight by zero.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy.signal import get_window

__all__ = [
    "StftSettings",
    "THESIS_BAND",
    "FULL_BAND",
    "itae",
    "iae",
    "ise",
    "itse",
    "itaci",
    "iaci",
    "isci",
    "itsci",
    "amplitude_spectrum",
    "fft_indices",
    "ifafa",
    "iafa",
    "isfa",
    "ifsfa",
    "stft_magnitude",
    "surface_instants",
    "mean_surface_spectrum",
    "stft_chattering_indices",
    "ifap",
    "iap",
    "isp",
    "ifsp",
    "oscillation_spectrum",
    "oscillation_indices",
    "ifaco",
    "iaco",
    "isco",
    "ifsco",
    "all_indices",
    "INDEX_NAMES",
]

THESIS_BAND = (0.1, 1.0)  # chattering band: from 10 % of the highest frequency (Section 4.5)
FULL_BAND = (0.0, 1.0)  # control-input oscillation indices use the full range (Section 4.4)
_WINDOWS = ("hann", "hamming", "bartlett")  # eq 4.7, 4.8, 4.9
_UNIFORM_RTOL = 0.01  # spectral indices need sampling steps within 1 % of their mean
_FRAME_BLOCK = 8192  # STFT frames transformed at once: a few MB whatever the batch size
_ROW_BLOCK = 256  # rows per block of a batch in the STFT indices: temporaries of a few MB
_BLOCK_ELEMENTS = 1 << 18  # samples per block of the integral indices: 2 MB temporaries

INDEX_NAMES = (
    "IAE",
    "ITAE",
    "ISE",
    "ITSE",
    "IACI",
    "ITACI",
    "ISCI",
    "ITSCI",
    "IFAFA",
    "IAFA",
    "ISFA",
    "IFSFA",
    "IFAP",
    "IAP",
    "ISP",
    "IFSP",
    "IFACO",
    "IACO",
    "ISCO",
    "IFSCO",
)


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
    """

    window: str = "hann"
    size: int = 45  # samples, M
    overlap: float = 0.9  # fraction of M, L/M

    def __post_init__(self) -> None:
        if self.window not in _WINDOWS:
            raise ValueError(f"window must be one of {_WINDOWS}, got {self.window!r}")
        if isinstance(self.size, bool) or not isinstance(self.size, int | np.integer):
            raise ValueError(f"size must be an integer, got {self.size!r}")
        if self.size < 4:
            raise ValueError(f"size must be at least 4 samples, got {self.size}")
        if not (np.isfinite(self.overlap) and 0.0 <= self.overlap < 1.0):
            raise ValueError(f"overlap must lie in [0, 1), got {self.overlap!r}")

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


# -- STFT (eq 4.6–4.9) ---------------------------------------------------------------------------
@lru_cache(maxsize=16)
def _window(settings: StftSettings) -> np.ndarray:
    h = settings.window_values()
    h.flags.writeable = False
    return h


def _frame_grid(n: int, fs: float, settings) -> tuple[np.ndarray, int]:
    """Bin frequencies f (Hz) and the number of frames wholly inside n samples."""
    if not isinstance(settings, StftSettings):
        raise ValueError(f"settings must be a StftSettings, got {type(settings).__name__}")
    if n < settings.size:
        raise ValueError(
            f"signal span holds {n} samples, fewer than the window size {settings.size}"
        )
    return np.fft.rfftfreq(settings.size, d=1.0 / fs), (n - settings.size) // settings.hop + 1


def _frame_magnitude(frames: np.ndarray, settings: StftSettings) -> np.ndarray:
    """|y_stft[m, k]| of eq 4.6: raw one-sided DFT of each windowed frame, (..., M) → (..., K)."""
    return np.abs(np.fft.rfft(frames * _window(settings), axis=-1))


def _frames(x: np.ndarray, count: int, settings: StftSettings) -> np.ndarray:
    """View (..., F, M) of the frames of x: frame m covers samples mR … mR + M − 1."""
    windows = sliding_window_view(x, settings.size, axis=-1)
    return windows[..., : (count - 1) * settings.hop + 1 : settings.hop, :]


def _stft(x: np.ndarray, fs: float, settings: StftSettings) -> tuple[np.ndarray, np.ndarray]:
    """|Y[..., k, m]| for frames wholly inside x (frame m: samples mR … mR+M−1), and f (Hz)."""
    f, count = _frame_grid(x.shape[-1], fs, settings)
    return f, np.swapaxes(_frame_magnitude(_frames(x, count, settings), settings), -1, -2)


def _weighted_frame_sum(framed, rows, frames, weights, settings: StftSettings) -> np.ndarray:
    """Σ_j weights_j · |y_stft[rows_j, frames_j, :]| per row of ``framed`` (R, F, M), (R, K).

    Only the listed frames are transformed, :data:`_FRAME_BLOCK` at a time; ``rows`` ascending.
    """
    total = np.zeros((framed.shape[0], settings.size // 2 + 1))
    for b in range(0, rows.size, _FRAME_BLOCK):
        r = rows[b : b + _FRAME_BLOCK]
        segments = framed[r, frames[b : b + _FRAME_BLOCK]]  # (P, M) copies
        mag = _frame_magnitude(segments, settings) * weights[b : b + _FRAME_BLOCK, None]
        first = np.flatnonzero(np.concatenate(([True], r[1:] != r[:-1])))  # runs of one row
        total[r[first]] += np.add.reduceat(mag, first, axis=0)
    return total


def stft_magnitude(
    t, u, *, settings: StftSettings = _DEFAULT_STFT, span=None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Magnitude of the STFT of u, |y_stft[m, k]| (eq 4.6).

    Parameters
    ----------
    t : array_like, shape (N,)
        Uniform sample times in seconds.
    u : array_like, shape (..., N)
        Control input; the last axis is time.
    settings : StftSettings
        Window type, size and overlap.
    span : (float, float), optional
        Use the samples with t0 ≤ t ≤ t1.

    Returns
    -------
    f : numpy.ndarray, shape (K,)
        Bin frequencies in Hz, K = ⌊M/2⌋ + 1.
    t_frames : numpy.ndarray, shape (F,)
        Frame-centre times in seconds.
    magnitude : numpy.ndarray, shape (..., K, F)
        Unscaled |DFT| of each windowed frame.
    """
    t = _check_time(t)
    u = _check_signal(u, t, "u")
    sl, fs = _span_samples(t, span, 2)
    f, mag = _stft(u[..., sl], fs, settings)
    centres = np.arange(mag.shape[-1]) * settings.hop + 0.5 * (settings.size - 1)
    ts = t[sl]
    return f, ts[0] + centres / fs, mag


def surface_instants(s) -> np.ndarray:
    """Samples where the sliding surface is reached (Section 4.3.2, text after eq 4.11).

    Parameters
    ----------
    s : array_like, shape (..., N)
        Sliding-surface samples.

    Returns
    -------
    numpy.ndarray of bool, shape (..., N)
        True at j and j + 1 wherever sign(s_j) ≠ sign(s_{j+1}): the instant of the sign change and
        the instant prior to it.
    """
    sign = np.sign(np.asarray(s, dtype=float))
    change = sign[..., 1:] != sign[..., :-1]
    hit = np.zeros_like(sign, dtype=bool)  # same memory layout as s: the ORs run in order
    hit[..., :-1] |= change
    hit[..., 1:] |= change
    return hit


def mean_surface_spectrum(
    t, u, s, *, settings: StftSettings = _DEFAULT_STFT, span=None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Mean STFT magnitude P̄[k] at the instants where s changes sign (eq 4.11).

    Each instant from :func:`surface_instants` takes the frame whose centre is nearest (ties to
    the later frame), and P̄ is the mean over instants of |y_stft[m, k]|.

    Parameters
    ----------
    t, u, settings, span
        As :func:`stft_magnitude`.
    s : array_like, shape broadcastable with u
        Sliding surface on the same time axis.

    Returns
    -------
    f : numpy.ndarray, shape (K,)
        Bin frequencies in Hz.
    p_bar : numpy.ndarray, shape (..., K)
        P̄[k]; zero where s never changes sign (r = 0).
    r : numpy.ndarray of int, shape (...)
        Number of instants.
    fs : float
        Sampling frequency in Hz.
    """
    t = _check_time(t)
    u = _check_signal(u, t, "u")
    s = _check_signal(s, t, "s")
    try:
        u, s = np.broadcast_arrays(u, s)
    except ValueError:
        raise ValueError(f"s of shape {s.shape} does not broadcast with u {u.shape}") from None
    sl, fs = _span_samples(t, span, 2)
    x, s = u[..., sl], s[..., sl]
    batch, n = x.shape[:-1], x.shape[-1]
    f, frames = _frame_grid(n, fs, settings)
    x, s = x.reshape(-1, n), s.reshape(-1, n)
    # nearest frame of each sample: centre of frame m is mR + (M−1)/2 (ties to the later frame)
    offset = (np.arange(n) - 0.5 * (settings.size - 1)) / settings.hop
    nearest = np.clip(np.floor(offset + 0.5).astype(int), 0, frames - 1)
    total, r = np.empty((x.shape[0], f.size)), np.empty(x.shape[0], dtype=int)
    for b in range(0, x.shape[0], _ROW_BLOCK):
        rows = slice(b, b + _ROW_BLOCK)
        total[rows], r[rows] = _surface_frame_sum(x[rows], s[rows], nearest, settings)
    p_bar = total / np.maximum(r, 1)[:, None]  # total is 0 where r = 0
    return f, p_bar.reshape(batch + f.shape), r.reshape(batch)[()], fs


def _surface_frame_sum(x, s, nearest, settings: StftSettings) -> tuple[np.ndarray, np.ndarray]:
    """Σ over the instants of |y_stft| of their nearest frame, and the instant count, per row."""
    hit = surface_instants(s)
    if hit.flags.f_contiguous and not hit.flags.c_contiguous:  # columns side by side: read so
        sample, row = np.nonzero(hit.T)
    else:
        row, sample = np.nonzero(hit)
    # instants per (row, frame); the frames holding none weigh nothing in eq 4.11, so only the
    # frames holding instants are transformed
    frames = int(nearest[-1]) + 1
    counts = np.bincount(row * frames + nearest[sample], minlength=x.shape[0] * frames)
    used = np.flatnonzero(counts)  # ascending: row-major
    framed = _frames(x, frames, settings)
    total = _weighted_frame_sum(framed, used // frames, used % frames, counts[used], settings)
    return total, np.bincount(row, minlength=x.shape[0])


def stft_chattering_indices(
    t, u, s, *, band=THESIS_BAND, settings: StftSettings = _DEFAULT_STFT, span=None
) -> dict[str, np.ndarray]:
    """IFAP, IAP, ISP, IFSP of eq 4.10 from P̄ (eq 4.11).

    Parameters
    ----------
    t, u, s, settings, span
        As :func:`mean_surface_spectrum`.
    band : (float, float)
        Fractions (a, b) of [0, F_s/2]; thesis (0.1, 1.0).

    Returns
    -------
    dict
        ``{"IFAP", "IAP", "ISP", "IFSP"}`` → arrays of shape (...). All four are 0.0 where s never
        changes sign: the sliding surface is never reached, so no chattering is measured.
    """
    f, p_bar, _, fs = mean_surface_spectrum(t, u, s, settings=settings, span=span)
    sums = _band_sums(f, p_bar, fs, band)
    return {"IFAP": sums["fa"], "IAP": sums["a"], "ISP": sums["s"], "IFSP": sums["fs"]}


def ifap(t, u, s, *, band=THESIS_BAND, settings=_DEFAULT_STFT, span=None) -> np.ndarray:
    """Integral frequency-weighted absolute chattering power spectrum, Σ f P̄[k] (eq 4.10).

    The thesis's chosen chattering index (Hann, 45 samples, 90 % overlap, from 10 %); 0.0 where s
    never changes sign. Arguments as :func:`stft_chattering_indices`.
    """
    return stft_chattering_indices(t, u, s, band=band, settings=settings, span=span)["IFAP"]


def iap(t, u, s, *, band=THESIS_BAND, settings=_DEFAULT_STFT, span=None) -> np.ndarray:
    """Integral absolute chattering power spectrum, Σ P̄[k] (eq 4.10); 0.0 if s keeps its sign."""
    return stft_chattering_indices(t, u, s, band=band, settings=settings, span=span)["IAP"]


def isp(t, u, s, *, band=THESIS_BAND, settings=_DEFAULT_STFT, span=None) -> np.ndarray:
    """Integral squared chattering power spectrum, Σ P̄[k]² (eq 4.10); 0.0 if s keeps its sign."""
    return stft_chattering_indices(t, u, s, band=band, settings=settings, span=span)["ISP"]


def ifsp(t, u, s, *, band=THESIS_BAND, settings=_DEFAULT_STFT, span=None) -> np.ndarray:
    """Σ f P̄[k]² (eq 4.10), frequency-weighted squared; 0.0 if s keeps its sign."""
    return stft_chattering_indices(t, u, s, band=band, settings=settings, span=span)["IFSP"]


# -- STFT control-input oscillation indices (eq 4.12–4.13) --------------------------------------
def oscillation_spectrum(
    t, u, *, settings: StftSettings = _DEFAULT_STFT, span=None
) -> tuple[np.ndarray, np.ndarray, float]:
    """O[k] of eq 4.13, read as the mean of |y_stft[m, k]| over all frames m.

    Returns
    -------
    f : numpy.ndarray, shape (K,)
        Bin frequencies in Hz.
    o : numpy.ndarray, shape (..., K)
        O[k].
    fs : float
        Sampling frequency in Hz.
    """
    t = _check_time(t)
    u = _check_signal(u, t, "u")
    sl, fs = _span_samples(t, span, 2)
    x = u[..., sl]
    batch, n = x.shape[:-1], x.shape[-1]
    f, frames = _frame_grid(n, fs, settings)
    x = _frames(x.reshape(-1, n), frames, settings)  # (R, F, M) view
    total = np.empty((x.shape[0], f.size))
    step = max(1, _FRAME_BLOCK // frames)  # rows per block: bounded memory for any batch
    for b in range(0, x.shape[0], step):
        total[b : b + step] = _frame_magnitude(x[b : b + step], settings).sum(axis=-2)
    return f, (total / frames).reshape(batch + f.shape), fs


def oscillation_indices(
    t, u, *, band=FULL_BAND, settings: StftSettings = _DEFAULT_STFT, span=None
) -> dict[str, np.ndarray]:
    """IFACO, IACO, ISCO, IFSCO of eq 4.12 (full band by default, DC included).

    Parameters
    ----------
    t, u, settings, span
        As :func:`stft_magnitude`.
    band : (float, float)
        Fractions of [0, F_s/2]; the thesis uses the full range (0, 1).

    Returns
    -------
    dict
        ``{"IFACO", "IACO", "ISCO", "IFSCO"}`` → arrays of shape (...).
    """
    f, o, fs = oscillation_spectrum(t, u, settings=settings, span=span)
    sums = _band_sums(f, o, fs, band)
    return {"IFACO": sums["fa"], "IACO": sums["a"], "ISCO": sums["s"], "IFSCO": sums["fs"]}


def ifaco(t, u, *, band=FULL_BAND, settings=_DEFAULT_STFT, span=None) -> np.ndarray:
    """Integral frequency-weighted absolute control input oscillation, Σ f O[k] (eq 4.12)."""
    return oscillation_indices(t, u, band=band, settings=settings, span=span)["IFACO"]


def iaco(t, u, *, band=FULL_BAND, settings=_DEFAULT_STFT, span=None) -> np.ndarray:
    """Integral absolute control input oscillation, Σ O[k] (eq 4.12)."""
    return oscillation_indices(t, u, band=band, settings=settings, span=span)["IACO"]


def isco(t, u, *, band=FULL_BAND, settings=_DEFAULT_STFT, span=None) -> np.ndarray:
    """Integral squared control input oscillation, Σ O[k]² (eq 4.12)."""
    return oscillation_indices(t, u, band=band, settings=settings, span=span)["ISCO"]


def ifsco(t, u, *, band=FULL_BAND, settings=_DEFAULT_STFT, span=None) -> np.ndarray:
    """Integral frequency-weighted squared control input oscillation, Σ f O[k]² (eq 4.12)."""
    return oscillation_indices(t, u, band=band, settings=settings, span=span)["IFSCO"]


# -- everything at once --------------------------------------------------------------------------
def all_indices(
    t,
    error,
    control,
    surface,
    *,
    span=None,
    settings: StftSettings = _DEFAULT_STFT,
    band=THESIS_BAND,
    oscillation_band=FULL_BAND,
) -> dict[str, float | np.ndarray]:
    """Every Chapter 4 index of one degree of freedom, by its thesis name.

    Parameters
    ----------
    t : array_like, shape (N,)
        Uniform sample times in seconds.
    error, control, surface : array_like, shape (..., N)
        Tracking error e, control input u and sliding surface s; the last axis is time.
    span : (float, float), optional
        Time span for every index; default the whole record.
    settings : StftSettings
        STFT window for the STFT indices; default the thesis's Hann, 45, 90 %.
    band : (float, float)
        Chattering band for the FFT and STFT chattering indices; default (0.1, 1.0).
    oscillation_band : (float, float)
        Band of the oscillation indices; default the full range.

    Returns
    -------
    dict
        Keys :data:`INDEX_NAMES` (IAE, ITAE, …, IFSCO). Values are floats for 1-D signals and
        arrays of the batch shape otherwise.

    Examples
    --------
    >>> t = np.arange(1000) / 500.0
    >>> u = np.sin(2 * np.pi * 50.0 * t)
    >>> out = all_indices(t, 0.1 * u, u, u)
    >>> round(out["IAFA"], 6)  # a unit 50 Hz tone, in the band [25, 250] Hz
    1.0
    """
    values = {
        "IAE": iae(t, error, span=span),
        "ITAE": itae(t, error, span=span),
        "ISE": ise(t, error, span=span),
        "ITSE": itse(t, error, span=span),
        "IACI": iaci(t, control, span=span),
        "ITACI": itaci(t, control, span=span),
        "ISCI": isci(t, control, span=span),
        "ITSCI": itsci(t, control, span=span),
    }
    values.update(fft_indices(t, control, band=band, span=span))
    values.update(
        stft_chattering_indices(t, control, surface, band=band, settings=settings, span=span)
    )
    values.update(
        oscillation_indices(t, control, band=oscillation_band, settings=settings, span=span)
    )
    return {
        name: float(values[name]) if np.ndim(values[name]) == 0 else values[name]
        for name in INDEX_NAMES
    }
