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
  sign(s_j) ≠ sign(s_{j+1}), where |s| ≤ ``StftSettings.surface_tolerance`` (1e-9) counts as
  zero, so touching zero counts and rounding noise does not: a surface held at an exact
  equilibrium (the Y DoF of a flight along X, a continuous law in a still hover) is 1e-16 to
  1e-13 with a random sign, and read literally it "changes sign" at most samples, which made
  IFAP depend on the last bit of the arithmetic (2× between two engines whose signals agree
  to 1e-13). The instants used are j + 1 (the
  change) and j (the instant prior), each counted once. Each instant takes the STFT frame whose
  centre (mR + (M − 1)/2) is nearest to it (ties to the later frame; instants before the first or
  after the last centre take the first/last frame), and P̄ is the mean of |Y[m, k]| over the
  instants, so r is the number of instants and a frame holding several instants weighs more.
  If s never changes sign the sliding surface is never reached, P̄ is undefined, and IFAP, IAP,
  ISP and IFSP are defined as 0.0 (no chattering measured); as tuning objectives they are
  taken over all frames instead (``unreached="all-frames"``), so that gains which never reach
  the surface do not get the best chattering score. Frames holding no instant weigh
  zero in P̄, so only the frames holding one are transformed (a few % of them in a tuning
  flight), in blocks of bounded size: thousands of flights cost milliseconds each, not GBs.
* Frames of O (eq 4.13): m is unspecified; O[k] is read as the mean of |Y[m, k]| over all frames,
  the all-frames, full-band counterpart of P̄. Full band includes DC (f = 0), which IFACO and
  IFSCO weight by zero.

The package is split along these groups (everything public is re-exported here):
:mod:`~aerialftc.tuning.indices.error` (eq 4.1), :mod:`~aerialftc.tuning.indices.fft`
(eq 4.2–4.5), :mod:`~aerialftc.tuning.indices.stft` (eq 4.6–4.13) and
:mod:`~aerialftc.tuning.indices.common` (bands, :class:`StftSettings`, input checks).
"""

from __future__ import annotations

import numpy as np

from aerialftc.tuning.indices.common import _DEFAULT_STFT, FULL_BAND, THESIS_BAND, StftSettings
from aerialftc.tuning.indices.error import iaci, iae, isci, ise, itaci, itae, itsci, itse
from aerialftc.tuning.indices.fft import amplitude_spectrum, fft_indices, iafa, ifafa, ifsfa, isfa
from aerialftc.tuning.indices.stft import (
    iaco,
    iap,
    ifaco,
    ifap,
    ifsco,
    ifsp,
    isco,
    isp,
    mean_surface_spectrum,
    oscillation_indices,
    oscillation_spectrum,
    stft_chattering_indices,
    stft_magnitude,
    surface_instants,
)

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
