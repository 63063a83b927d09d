"""STFT chattering (eq 4.6–4.11) and control-input oscillation (eq 4.12–4.13) indices."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from aerialftc.tuning.indices.common import (
    _DEFAULT_STFT,
    FULL_BAND,
    THESIS_BAND,
    StftSettings,
    _band_sums,
    _check_signal,
    _check_time,
    _span_samples,
)

_FRAME_BLOCK = 8192  # STFT frames transformed at once: a few MB whatever the batch size
_ROW_BLOCK = 256  # rows per block of a batch in the STFT indices: temporaries of a few MB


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


def surface_instants(s, tolerance: float = _DEFAULT_STFT.surface_tolerance) -> np.ndarray:
    """Samples where the sliding surface is reached (Section 4.3.2, text after eq 4.11).

    Parameters
    ----------
    s : array_like, shape (..., N)
        Sliding-surface samples.
    tolerance : float
        |s| ≤ tolerance counts as zero (:attr:`StftSettings.surface_tolerance`, default 1e-9).
        Without it (0.0, np.sign literally) a surface held at an exact equilibrium, whose value
        is rounding noise of random sign, "changes sign" at most samples, and those frames
        swamp P̄: measured on ``am-tuning``, the Y IFAP of the same gains flown by the two
        engines (every signal equal to 1e-13) differed by up to 2× with 0.0 and by 4e-12 with
        1e-12 or 1e-9.

    Returns
    -------
    numpy.ndarray of bool, shape (..., N)
        True at j and j + 1 wherever sign_tol(s_j) ≠ sign_tol(s_{j+1}), sign_tol(x) = sign(x) for
        |x| > tolerance else 0: the instant of the sign change and the instant prior to it.
    """
    s = np.asarray(s, dtype=float)
    sign = np.where(np.abs(s) > tolerance, np.sign(s), 0.0)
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
    hit = surface_instants(s, settings.surface_tolerance)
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


UNREACHED = ("zero", "all-frames")
"""What P̄ is where s never changes sign, see :func:`stft_chattering_indices`."""


def stft_chattering_indices(
    t, u, s, *, band=THESIS_BAND, settings: StftSettings = _DEFAULT_STFT, span=None,
    unreached: str = "zero",
) -> dict[str, np.ndarray]:  # fmt: skip
    """IFAP, IAP, ISP, IFSP of eq 4.10 from P̄ (eq 4.11).

    Parameters
    ----------
    t, u, s, settings, span
        As :func:`mean_surface_spectrum`.
    band : (float, float)
        Fractions (a, b) of [0, F_s/2]; thesis (0.1, 1.0).
    unreached : {"zero", "all-frames"}
        Where s never changes sign (the surface is never reached) P̄ of eq 4.11 is undefined.
        "zero" (default, the indices as reported): all four are 0.0, no chattering measured.
        "all-frames" (what tuning uses): P̄ is replaced by the mean spectrum over all frames,
        O[k] of eq 4.13, so the control input is scored as it is — as a tuning objective "zero"
        would give gains that never reach the surface the best chattering score there is.

    Returns
    -------
    dict
        ``{"IFAP", "IAP", "ISP", "IFSP"}`` → arrays of shape (...).
    """
    if unreached not in UNREACHED:
        raise ValueError(f"unreached must be one of {UNREACHED}, got {unreached!r}")
    f, p_bar, r, fs = mean_surface_spectrum(t, u, s, settings=settings, span=span)
    never = np.flatnonzero(np.reshape(r, -1) == 0)
    if unreached == "all-frames" and never.size:
        t = _check_time(t)
        rows = np.broadcast_arrays(_check_signal(u, t, "u"), _check_signal(s, t, "s"))[0]
        rows = rows.reshape(-1, rows.shape[-1])[never]
        p_bar = p_bar.reshape(-1, f.size).copy()
        p_bar[never] = oscillation_spectrum(t, rows, settings=settings, span=span)[1]
        p_bar = p_bar.reshape(np.shape(r) + f.shape)
    sums = _band_sums(f, p_bar, fs, band)
    return {"IFAP": sums["fa"], "IAP": sums["a"], "ISP": sums["s"], "IFSP": sums["fs"]}


def ifap(t, u, s, *, band=THESIS_BAND, settings=_DEFAULT_STFT, span=None) -> np.ndarray:
    """Integral frequency-weighted absolute chattering power spectrum, Σ f P̄[k] (eq 4.10).

    The thesis's chosen chattering index (Hann, 45 samples, 90 % overlap, from 10 %); 0.0 where s
    never changes sign (see ``unreached`` of :func:`stft_chattering_indices`, which tuning sets).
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
