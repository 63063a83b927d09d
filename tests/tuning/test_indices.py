"""Chapter 4 performance indices against closed forms and against scipy's own STFT."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import get_window, stft

from aerialftc.tuning import indices as ix
from aerialftc.tuning.indices import StftSettings

FS = 500.0  # Hz, the thesis's control-loop rate
N = 1000  # 2 s at 500 Hz; FFT bins every 0.5 Hz


def _time(n=N, fs=FS):
    return np.arange(n) / fs


# -- eq 4.2–4.5: a tone on an FFT bin -----------------------------------------------------------
@pytest.mark.parametrize("amplitude", [0.3, 2.0])
@pytest.mark.parametrize("f0", [25.0, 60.0, 173.5])  # bins 50, 120, 347; 25 Hz = 10 % of 250 Hz
def test_tone_in_band_reads_its_amplitude(amplitude, f0):
    t = _time()
    u = amplitude * np.sin(2 * np.pi * f0 * t)
    f, a = ix.amplitude_spectrum(t, u)
    k0 = int(round(f0 * N / FS))
    assert f[k0] == pytest.approx(f0, abs=1e-12)
    assert a[k0] == pytest.approx(amplitude, rel=1e-12)  # eq 4.4: 2|Y|/n
    assert np.max(np.delete(a, k0)) < 1e-12 * amplitude
    out = ix.fft_indices(t, u)  # default band (0.1, 1.0) of [0, 250 Hz]
    assert out["IAFA"] == pytest.approx(amplitude, rel=1e-9)
    assert out["IFAFA"] == pytest.approx(f0 * amplitude, rel=1e-9)
    assert out["ISFA"] == pytest.approx(amplitude**2, rel=1e-9)
    assert out["IFSFA"] == pytest.approx(f0 * amplitude**2, rel=1e-9)
    assert ix.iafa(t, u) == pytest.approx(amplitude, rel=1e-9)
    assert ix.ifafa(t, u) == pytest.approx(f0 * amplitude, rel=1e-9)


@pytest.mark.parametrize("f0", [2.0, 24.5])  # below 10 % of Nyquist (25 Hz)
def test_tone_out_of_band_gives_zero(f0):
    t = _time()
    u = 1.5 * np.sin(2 * np.pi * f0 * t) + 0.7  # the offset (DC) is out of band as well
    out = ix.fft_indices(t, u)
    for name in ("IFAFA", "IAFA", "ISFA", "IFSFA"):
        assert abs(out[name]) < 1e-10, name
    # the full band picks up the tone and the offset: IAFA = 1.5 + 0.7
    assert ix.iafa(t, u, band=(0.0, 1.0)) == pytest.approx(2.2, rel=1e-9)
    assert ix.ifafa(t, u, band=(0.0, 1.0)) == pytest.approx(f0 * 1.5, rel=1e-9)


def test_dc_and_nyquist_amplitudes_not_doubled():
    t = _time()
    u = 0.4 + 0.25 * np.cos(np.pi * FS * t)  # constant plus a tone at Nyquist, n even
    f, a = ix.amplitude_spectrum(t, u)
    assert f[-1] == pytest.approx(FS / 2)
    assert a[0] == pytest.approx(0.4, rel=1e-12)
    assert a[-1] == pytest.approx(0.25, rel=1e-12)


def test_amplitude_does_not_grow_with_record_length():
    short, long_ = _time(1000), _time(4000)
    a_short = ix.iafa(short, np.sin(2 * np.pi * 100 * short))
    a_long = ix.iafa(long_, np.sin(2 * np.pi * 100 * long_))
    assert a_short == pytest.approx(1.0, rel=1e-9)
    assert a_long == pytest.approx(1.0, rel=1e-9)


# -- eq 4.1 and Section 4.2.2: closed forms -----------------------------------------------------
T = 2.0
T_FINE = np.linspace(0.0, T, 2001)  # dt = 1 ms


@pytest.mark.parametrize("c", [0.5, -1.25])
def test_constant_signal_closed_forms(c):
    e = np.full_like(T_FINE, c)
    assert ix.iae(T_FINE, e) == pytest.approx(abs(c) * T, rel=1e-12)
    assert ix.itae(T_FINE, e) == pytest.approx(abs(c) * T**2 / 2, rel=1e-12)
    assert ix.ise(T_FINE, e) == pytest.approx(c**2 * T, rel=1e-12)
    assert ix.itse(T_FINE, e) == pytest.approx(c**2 * T**2 / 2, rel=1e-12)
    # the control-input indices are the same integrals on u
    assert ix.iaci(T_FINE, e) == pytest.approx(abs(c) * T, rel=1e-12)
    assert ix.itaci(T_FINE, e) == pytest.approx(abs(c) * T**2 / 2, rel=1e-12)
    assert ix.isci(T_FINE, e) == pytest.approx(c**2 * T, rel=1e-12)
    assert ix.itsci(T_FINE, e) == pytest.approx(c**2 * T**2 / 2, rel=1e-12)


@pytest.mark.parametrize("k", [3.0, -0.5])
def test_linear_signal_closed_forms(k):
    e = k * T_FINE
    # IAE integrand is linear: trapezoid exact; the others are polynomial, trapezoid error
    # ~ dt²/T² ≈ 2.5e-7 relative.
    assert ix.iae(T_FINE, e) == pytest.approx(abs(k) * T**2 / 2, rel=1e-12)
    assert ix.itae(T_FINE, e) == pytest.approx(abs(k) * T**3 / 3, rel=1e-6)
    assert ix.ise(T_FINE, e) == pytest.approx(k**2 * T**3 / 3, rel=1e-6)
    assert ix.itse(T_FINE, e) == pytest.approx(k**2 * T**4 / 4, rel=1e-6)
    assert ix.itsci(T_FINE, e) == pytest.approx(k**2 * T**4 / 4, rel=1e-6)


# -- spans ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("fn", [ix.iae, ix.itae, ix.ise, ix.itse, ix.iaci, ix.itsci])
@pytest.mark.parametrize("split", [T / 2, T / 2 + 1e-3 / 3])  # on a sample, and between samples
def test_span_indices_add_up(fn, split):
    e = np.random.default_rng(3).standard_normal(T_FINE.size)
    whole = fn(T_FINE, e)
    parts = fn(T_FINE, e, span=(0.0, split)) + fn(T_FINE, e, span=(split, T))
    assert parts == pytest.approx(whole, rel=1e-12)
    assert fn(T_FINE, e, span=(0.0, T)) == pytest.approx(whole, rel=1e-12)


def test_fault_free_and_faulty_parts():
    t_fault = 1.2
    e = np.where(T_FINE >= t_fault, 0.5, 0.0)  # error only after the fault
    assert ix.iae(T_FINE, e, span=(0.0, t_fault - 1e-3)) == 0.0  # IAE_n
    assert ix.iae(T_FINE, e, span=(t_fault, T)) == pytest.approx(0.5 * (T - t_fault), rel=1e-12)
    # ITAE over the faulty part uses absolute time: 0.5·(T² − t_f²)/2
    expected = 0.5 * (T**2 - t_fault**2) / 2
    assert ix.itae(T_FINE, e, span=(t_fault, T)) == pytest.approx(expected, rel=1e-12)


def test_span_selects_samples_for_spectral_indices():
    t = _time(2000)
    u = np.where(t < 2.0, np.sin(2 * np.pi * 50 * t), 3.0 * np.sin(2 * np.pi * 80 * t))
    first = ix.fft_indices(t, u, span=(0.0, 2.0 - 1 / FS))
    second = ix.fft_indices(t, u, span=(2.0, t[-1]))
    assert first["IFAFA"] == pytest.approx(50.0, rel=1e-9)
    assert second["IFAFA"] == pytest.approx(240.0, rel=1e-9)


# -- eq 4.6–4.9: the STFT against scipy.signal.stft ---------------------------------------------
@pytest.mark.parametrize("window", ["hann", "hamming", "bartlett"])
def test_windows_are_the_thesis_symmetric_ones(window):
    size = 45
    n_big = size - 1  # eq 4.7–4.9: M = N + 1
    n = np.arange(size)
    expected = {
        "hann": 0.5 * (1 - np.cos(2 * np.pi * n / n_big)),
        "hamming": 0.54 - 0.46 * np.cos(2 * np.pi * n / n_big),
        "bartlett": np.where(n <= n_big / 2, 2 * n / n_big, 2 - 2 * n / n_big),
    }[window]
    np.testing.assert_allclose(StftSettings(window, size).window_values(), expected, atol=1e-15)


def _reference_stft(u, settings):
    """|y_stft| via the legacy scipy.signal.stft, frames wholly inside the signal, unscaled."""
    win = get_window(settings.window, settings.size, fftbins=False)
    f, _, z = stft(
        u,
        FS,
        window=win,
        nperseg=settings.size,
        noverlap=settings.overlap_samples,
        boundary=None,
        padded=False,
        detrend=False,
        return_onesided=True,
        scaling="spectrum",  # scales by 1/Σh; undone below
    )
    return f, np.abs(z) * win.sum()


SETTINGS = [
    StftSettings(),
    StftSettings("hamming", 30, 0.75),
    StftSettings("bartlett", 44, 0.5),
    StftSettings("hann", 16, 0.0),
]


def _chatter_signals(n=1500, seed=7):
    t = _time(n)
    rng = np.random.default_rng(seed)
    u = 0.2 * np.sign(np.sin(2 * np.pi * 40 * t)) + 0.05 * rng.standard_normal(n) + 0.3
    s = np.sin(2 * np.pi * 1.7 * t) + 0.02 * rng.standard_normal(n)
    return t, u, s


def test_thesis_overlap_is_41_samples():
    assert StftSettings().overlap_samples == 41
    assert StftSettings().hop == 4


@pytest.mark.parametrize("settings", SETTINGS)
def test_stft_matches_scipy_stft(settings):
    t, u, _ = _chatter_signals()
    f, t_frames, mag = ix.stft_magnitude(t, u, settings=settings)
    f_ref, mag_ref = _reference_stft(u, settings)
    np.testing.assert_allclose(f, f_ref, rtol=1e-14)
    assert mag.shape == mag_ref.shape
    np.testing.assert_allclose(mag, mag_ref, rtol=1e-10, atol=1e-12 * mag_ref.max())
    assert t_frames.size == mag.shape[-1]


def _reference_p_bar(t, u, s, settings):
    """P̄ of eq 4.11 by explicit loops: sign-change instants, nearest frame centre, mean."""
    f, mag = _reference_stft(u, settings)
    instants = set()
    for j in range(len(s) - 1):
        if np.sign(s[j]) != np.sign(s[j + 1]):
            instants.update((j, j + 1))
    centres = np.arange(mag.shape[1]) * settings.hop + (settings.size - 1) / 2
    frames = []
    for j in sorted(instants):
        dist = np.abs(centres - j)
        frames.append(int(np.flatnonzero(dist == dist.min())[-1]))  # ties: later frame
    return f, mag[:, frames].mean(axis=1), len(instants)


@pytest.mark.parametrize("settings", SETTINGS)
def test_stft_chattering_indices_match_direct_computation(settings):
    t, u, s = _chatter_signals()
    f_ref, p_ref, r_ref = _reference_p_bar(t, u, s, settings)
    f, p_bar, r, fs = ix.mean_surface_spectrum(t, u, s, settings=settings)
    assert fs == pytest.approx(FS, rel=1e-12)
    assert int(r) == r_ref and r_ref > 10
    np.testing.assert_allclose(p_bar, p_ref, rtol=1e-10)
    band = f_ref >= 0.1 * FS / 2
    out = ix.stft_chattering_indices(t, u, s, settings=settings)
    assert out["IFAP"] == pytest.approx(np.sum(f_ref[band] * p_ref[band]), rel=1e-10)
    assert out["IAP"] == pytest.approx(np.sum(p_ref[band]), rel=1e-10)
    assert out["ISP"] == pytest.approx(np.sum(p_ref[band] ** 2), rel=1e-10)
    assert out["IFSP"] == pytest.approx(np.sum(f_ref[band] * p_ref[band] ** 2), rel=1e-10)
    assert ix.ifap(t, u, s, settings=settings) == pytest.approx(out["IFAP"], rel=1e-14)


@pytest.mark.parametrize("settings", SETTINGS)
def test_oscillation_indices_match_mean_over_all_frames(settings):
    t, u, _ = _chatter_signals()
    f_ref, mag_ref = _reference_stft(u, settings)
    o_ref = mag_ref.mean(axis=1)  # eq 4.13 read as the mean over every frame
    out = ix.oscillation_indices(t, u, settings=settings)
    assert out["IFACO"] == pytest.approx(np.sum(f_ref * o_ref), rel=1e-10)
    assert out["IACO"] == pytest.approx(np.sum(o_ref), rel=1e-10)
    assert out["ISCO"] == pytest.approx(np.sum(o_ref**2), rel=1e-10)
    assert out["IFSCO"] == pytest.approx(np.sum(f_ref * o_ref**2), rel=1e-10)


def test_single_sign_change_uses_the_two_nearest_frames():
    settings = StftSettings()
    t, u, _ = _chatter_signals()
    j = 700  # s changes sign between samples 700 and 701
    s = np.where(np.arange(t.size) <= j, 1.0, -1.0)
    _, mag = _reference_stft(u, settings)
    # frame centres 4m + 22: sample 700 → m = 169.5 → 170 (tie, later); 701 → 169.75 → 170
    expected = mag[:, 170]
    _, p_bar, r, _ = ix.mean_surface_spectrum(t, u, s, settings=settings)
    assert int(r) == 2
    np.testing.assert_allclose(p_bar, expected, rtol=1e-10)


def _direct_p_bar(u, s, settings):
    """P̄ (eq 4.11) of each row from the per-frame DFT of eq 4.6 written out, over every frame."""
    size, hop = settings.size, settings.hop
    h = get_window(settings.window, size, fftbins=False)
    k = np.arange(size // 2 + 1)
    basis = np.exp(-2j * np.pi * np.outer(np.arange(size), k) / size)  # e^{-j2πnk/M}
    frames = (u.shape[-1] - size) // hop + 1
    centres = np.arange(frames) * hop + (size - 1) / 2
    p_bar, r = np.zeros((u.shape[0], k.size)), np.zeros(u.shape[0], dtype=int)
    for i in range(u.shape[0]):
        segs = np.stack([u[i, m * hop : m * hop + size] for m in range(frames)])
        mag = np.abs((segs * h) @ basis)  # |Σ_n x[mR+n] h[n] e^{-j2πkn/M}|, every frame
        sign = np.sign(s[i])
        change = np.flatnonzero(sign[1:] != sign[:-1])
        instants = sorted(set(change) | set(change + 1))
        for j in instants:
            dist = np.abs(centres - j)
            p_bar[i] += mag[np.flatnonzero(dist == dist.min())[-1]]  # ties: later frame
        r[i] = len(instants)
        p_bar[i] /= max(r[i], 1)
    return p_bar, r


@pytest.mark.parametrize("blocks", [None, (5, 7)])  # default blocks; tiny row / frame blocks
def test_frame_subset_equals_full_stft_definition(blocks, monkeypatch):
    """Only frames holding sign changes are transformed; P̄ must equal the all-frames eq 4.6."""
    if blocks is not None:
        monkeypatch.setattr(ix.stft, "_ROW_BLOCK", blocks[0])
        monkeypatch.setattr(ix.stft, "_FRAME_BLOCK", blocks[1])
    n, rows = 900, 12
    t = _time(n)
    rng = np.random.default_rng(3)
    f_chat = rng.uniform(20.0, 120.0, (rows, 1))
    u = np.sign(np.sin(2 * np.pi * f_chat * t)) + 0.1 * rng.standard_normal((rows, n))
    s = np.sin(2 * np.pi * rng.uniform(0.5, 4.0, (rows, 1)) * t) + 0.2 * rng.standard_normal(
        (rows, n)
    )  # noisy crossings: bursts of sign changes, several instants per frame
    s[4] = np.abs(s[4]) + 0.1  # never reaches the surface
    s[7, 300:] = 0.0  # touching zero counts as a change
    for settings in (StftSettings(), StftSettings("hamming", 30, 0.75)):
        p_ref, r_ref = _direct_p_bar(u, s, settings)
        assert r_ref[4] == 0 and np.all(np.delete(r_ref, 4) > 10)
        for layout in (u, np.asfortranarray(u)):  # rows, and flights side by side as columns
            _, p_bar, r, _ = ix.mean_surface_spectrum(
                t, layout, np.asfortranarray(s), settings=settings
            )
            np.testing.assert_array_equal(r, r_ref)
            np.testing.assert_allclose(p_bar, p_ref, rtol=1e-12, atol=1e-12 * p_ref.max())


@pytest.mark.parametrize("block", [None, 1000])  # default; blocks of a few samples or rows
def test_integral_indices_do_not_depend_on_memory_layout(block, monkeypatch):
    if block is not None:
        monkeypatch.setattr(ix.error, "_BLOCK_ELEMENTS", block)
    t, u, s = _chatter_signals(n=700)
    batch = np.stack([u, s, -2 * u, s**2])
    for span in (None, (0.013, 1.2051)):  # ends between samples
        for fn in (ix.iae, ix.isci, ix.itse):
            by_row = fn(t, batch, span=span)
            by_column = fn(t, np.asfortranarray(batch), span=span)
            singles = [fn(t, row, span=span) for row in batch]
            np.testing.assert_allclose(by_column, by_row, rtol=1e-13)
            np.testing.assert_allclose(by_row, singles, rtol=1e-13)


@pytest.mark.parametrize("s_value", [1.0, -0.3, 0.0])
def test_surface_that_never_changes_sign_gives_zero(s_value):
    t, u, _ = _chatter_signals()
    s = np.full_like(t, s_value)
    out = ix.stft_chattering_indices(t, u, s)
    assert out == {"IFAP": 0.0, "IAP": 0.0, "ISP": 0.0, "IFSP": 0.0}
    assert ix.ifap(t, u, s) == 0.0


def test_rounding_noise_on_the_surface_is_not_a_sign_change():
    """A surface held at an exact equilibrium is rounding noise of random sign: read literally
    (tolerance 0) it "changes sign" at about half the samples, with the default tolerance
    (1e-9) it never does, and a real crossing inside the record is still found at its two
    samples, whatever noise lies on top of it."""
    t, u, _ = _chatter_signals()
    rng = np.random.default_rng(11)
    noise = 1e-14 * rng.standard_normal(t.size)
    literal = ix.surface_instants(noise, 0.0)
    assert literal.mean() > 0.5  # P(sign_j ≠ sign_j+1) = 1/2, each change marks 2 samples
    assert not ix.surface_instants(noise).any()
    assert ix.stft_chattering_indices(t, u, noise)["IFAP"] == 0.0  # never reached
    crossing = np.where(t < t[t.size // 2], -1e-3, 1e-3) + noise
    hit = np.flatnonzero(ix.surface_instants(crossing))
    np.testing.assert_array_equal(hit, [t.size // 2 - 1, t.size // 2])
    # the indices of a flight do not move when its rounding noise does (IFAP at 1e-12)
    s = np.sin(2 * np.pi * 3.0 * t) * (t < 0.5)  # reached, then held at equilibrium
    a = ix.ifap(t, u, s + 1e-14 * rng.standard_normal(t.size))
    b = ix.ifap(t, u, s + 1e-14 * rng.standard_normal(t.size))
    assert a > 0.0 and abs(a - b) <= 1e-12 * a
    literal_settings = StftSettings(surface_tolerance=0.0)
    a0 = ix.ifap(t, u, s + 1e-14 * rng.standard_normal(t.size), settings=literal_settings)
    assert abs(a0 - a) > 1e-3 * a  # what the tolerance removes: the noise's frames in P̄


# -- batches and all_indices ----------------------------------------------------------------------
def test_all_indices_names_and_finite():
    t, u, s = _chatter_signals()
    out = ix.all_indices(t, 0.1 * s, u, s)
    assert tuple(out) == ix.INDEX_NAMES
    assert set(out) == {
        "IAE", "ITAE", "ISE", "ITSE", "IACI", "ITACI", "ISCI", "ITSCI",
        "IFAFA", "IAFA", "ISFA", "IFSFA", "IFAP", "IAP", "ISP", "IFSP",
        "IFACO", "IACO", "ISCO", "IFSCO",
    }  # fmt: skip
    assert all(isinstance(v, float) and np.isfinite(v) and v >= 0 for v in out.values())
    assert out["IAE"] == pytest.approx(float(ix.iae(t, 0.1 * s)), rel=1e-14)


def test_batch_axis_equals_loop():
    rows = [_chatter_signals(seed=k) for k in range(6)]
    t = rows[0][0]
    u = np.stack([r[1] for r in rows]).reshape(2, 3, -1)
    s = np.stack([r[2] for r in rows]).reshape(2, 3, -1)
    s[1, 2] = 1.0  # one row never reaches the surface
    e = 0.1 * s
    span = (0.1, 2.5)
    batched = ix.all_indices(t, e, u, s, span=span)
    for i in range(2):
        for j in range(3):
            single = ix.all_indices(t, e[i, j], u[i, j], s[i, j], span=span)
            for name, value in single.items():
                assert batched[name].shape == (2, 3)
                assert batched[name][i, j] == pytest.approx(value, rel=1e-12, abs=1e-300), name
    assert batched["IFAP"][1, 2] == 0.0


def test_surface_broadcasts_against_a_batch_of_controls():
    t, u, s = _chatter_signals()
    u2 = np.stack([u, 2 * u])
    out = ix.ifap(t, u2, s)  # STFT is linear: doubling u doubles P̄
    assert out[1] == pytest.approx(2 * out[0], rel=1e-12)


# -- bad input ----------------------------------------------------------------------------------
def test_bad_input_raises():
    t = _time(200)
    u = np.sin(t)
    with pytest.raises(ValueError, match="e must have last axis"):
        ix.iae(t, u[:-1])
    with pytest.raises(ValueError, match="at least 2 samples"):
        ix.iae(t[:1], u[:1])
    with pytest.raises(ValueError, match="e contains non-finite"):
        ix.iae(t, np.where(t > 0.1, np.nan, u))
    with pytest.raises(ValueError, match="t contains non-finite"):
        ix.iae(np.where(t > 0.1, np.inf, t), u)
    with pytest.raises(ValueError, match="strictly increasing"):
        ix.iae(t[::-1], u)
    with pytest.raises(ValueError, match="t must be 1-D"):
        ix.iae(np.stack([t, t]), u)
    with pytest.raises(ValueError, match="outside the data"):
        ix.iae(t, u, span=(-1.0, 0.2))
    with pytest.raises(ValueError, match="outside the data"):
        ix.ifafa(t, u, span=(0.0, 10.0))
    with pytest.raises(ValueError, match="t0 < t1"):
        ix.iae(t, u, span=(0.3, 0.2))
    with pytest.raises(ValueError, match="span must be a pair"):
        ix.iae(t, u, span=0.3)
    with pytest.raises(ValueError, match="band"):
        ix.iafa(t, u, band=(0.5, 0.2))
    with pytest.raises(ValueError, match="uniformly sampled"):
        ix.iafa(t**2, u)
    with pytest.raises(ValueError, match="window size"):
        ix.iaco(t[:40], u[:40])
    with pytest.raises(ValueError, match="s must have last axis"):
        ix.ifap(t, u, u[:-1])
    with pytest.raises(ValueError, match="broadcast"):
        ix.ifap(t, np.stack([u, u]), np.stack([u, u, u]))
    with pytest.raises(ValueError, match="settings"):
        ix.iaco(t, u, settings="hann")


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"window": "kaiser"}, "window"),
        ({"size": 3}, "size"),
        ({"size": 45.0}, "size"),
        ({"overlap": 1.0}, "overlap"),
        ({"overlap": -0.1}, "overlap"),
        ({"overlap": float("nan")}, "overlap"),
        ({"surface_tolerance": -1e-9}, "surface_tolerance"),
        ({"surface_tolerance": float("inf")}, "surface_tolerance"),
        ({"surface_tolerance": "1e-9"}, "surface_tolerance"),
    ],
)
def test_stft_settings_validation(kwargs, field):
    with pytest.raises(ValueError, match=field):
        StftSettings(**kwargs)


def test_surface_never_reached_is_not_a_free_chattering_score():
    """A surface that never changes sign: IFAP etc. are 0.0 as reported (P̄ undefined), but as
    tuning objectives (``unreached="all-frames"``) they are the same sums over O[k] (eq 4.13,
    all frames) of the same control input, so such gains do not score as chattering-free."""
    from aerialftc.frames import DOF_NAMES
    from aerialftc.tuning.problem import objective_values

    t = _time(1500)
    u = 0.3 * np.sin(2 * np.pi * 120.0 * t) + 0.1 * np.sin(2 * np.pi * 40.0 * t)
    never = 1.0 + 0.5 * np.sin(2 * np.pi * 1.0 * t)  # ≥ 0.5: no sign change
    crossing = np.sin(2 * np.pi * 3.0 * t + 0.3)
    s = np.stack([never, crossing])
    zero = ix.stft_chattering_indices(t, u, s)
    scored = ix.stft_chattering_indices(t, u, s, unreached="all-frames")
    f, o, fs = ix.oscillation_spectrum(t, u)
    band = (f >= 0.1 * fs / 2 - 1e-9) & (f <= fs / 2 + 1e-9)  # the thesis band (0.1, 1)
    expected = {"IFAP": np.sum(f[band] * o[band]), "IAP": np.sum(o[band]),
                "ISP": np.sum(o[band] ** 2), "IFSP": np.sum(f[band] * o[band] ** 2)}  # fmt: skip
    for name, value in expected.items():
        assert zero[name][0] == 0.0  # the thesis's definition, as reported
        np.testing.assert_allclose(scored[name][0], value, rtol=1e-12)
        assert value > 0.0
        assert scored[name][1] == zero[name][1]  # a reached surface is unchanged
    # the tuning objective uses the all-frames score
    e = np.zeros((t.size, 6))
    U, S = np.tile(u[:, None], (1, 6)), np.tile(never[:, None], (1, 6))
    F = objective_values(t, e, U, S, ["IFAP"], range(len(DOF_NAMES)))
    np.testing.assert_allclose(F, expected["IFAP"], rtol=1e-12)
    with pytest.raises(ValueError, match="unreached"):
        ix.stft_chattering_indices(t, u, s, unreached="ignore")
