"""Uncertainty of the flight fit: the moving-block bootstrap, and the spread across several logs
with its table.

Why not the least-squares intervals alone: on real logs the residuals are far from white noise
(model error, rotor lag, a reconstructed thrust), so the Jacobian's interval (even inflated for
autocorrelation) was ±0.03–0.1 % for k while six logs of one vehicle scatter by ±0.7 %. The
bootstrap resamples blocks of ``block`` seconds (at least five smoothing windows, so that the
smoothed signals' correlation stays inside a block), each from inside one segment between logging
gaps, and refits every replicate; the interval reported is the hull of the Jacobian's and the
bootstrap's percentile interval. What neither sees is the scatter between flights (battery,
payload, temperature): :func:`across_logs` gives it when several logs are fitted together,
as the mean with a Student-t prediction interval for one more log,
mean ± t₀.₉₇₅,ₙ₋₁ · s · √(1 + 1/n), and the interval of the mean, ± t · s / √n.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from aerialftc.sysid.common import format_table


def block_bootstrap(segment_lengths, block_len: int, replicates: int, refit, seed: int):
    """(replicates, m) array of ``refit(idx)`` over moving-block resamples of the samples.

    The samples are the concatenation of segments of ``segment_lengths``; each block of
    ``block_len`` samples starts at a uniformly drawn position that keeps it inside one segment
    (a segment shorter than a block is one block); ``ceil(n / block_len)`` blocks per replicate.
    Replicates whose refit is not finite are dropped; fewer than half left raises ValueError.
    """
    lengths = np.asarray(segment_lengths, dtype=int)
    offsets = np.r_[0, np.cumsum(lengths)[:-1]]
    n = int(lengths.sum())
    starts = np.concatenate(
        [o + np.arange(max(L - block_len, 0) + 1) for o, L in zip(offsets, lengths, strict=True)]
    )
    ends = np.concatenate(
        [np.full(max(L - block_len, 0) + 1, o + L) for o, L in zip(offsets, lengths, strict=True)]
    )
    n_blocks = max(math.ceil(n / block_len), 2)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(replicates):
        pick = rng.integers(0, len(starts), n_blocks)
        idx = np.concatenate(
            [
                np.arange(a, min(a + block_len, e))
                for a, e in zip(starts[pick], ends[pick], strict=True)
            ]
        )
        try:
            values = refit(idx)
        except (ValueError, np.linalg.LinAlgError):
            continue
        if np.all(np.isfinite(values)):
            out.append(values)
    if len(out) < replicates / 2:
        raise ValueError(f"the bootstrap failed in {replicates - len(out)} of {replicates} refits")
    return np.array(out)


def across_logs(fits) -> dict:
    """The spread of each parameter fitted in every one of several logs (module docstring)."""
    out = {}
    names = [n for n in fits[0].estimates if all(f.estimates[n].status == "fitted" for f in fits)]
    for name in names:
        v = np.array([f.estimates[name].value for f in fits])
        n = len(v)
        mean, sd = float(v.mean()), float(v.std(ddof=1)) if n > 1 else 0.0
        t = float(stats.t.ppf(0.975, n - 1)) if n > 1 else math.nan
        out[name] = {
            "values": v.tolist(),
            "mean": mean,
            "std": sd,
            "n": n,
            "mean_ci": [mean - t * sd / math.sqrt(n), mean + t * sd / math.sqrt(n)],
            "prediction_interval": [
                mean - t * sd * math.sqrt(1 + 1 / n),
                mean + t * sd * math.sqrt(1 + 1 / n),
            ],
        }
    return out


def format_across(summary: dict) -> str:
    """The spread across logs as a table (mean and the prediction interval for one more log)."""
    rows = [
        (name, d["mean"], tuple(d["prediction_interval"]), f"n={d['n']}, sd {d['std']:.3g}")
        for name, d in summary.items()
    ]
    return format_table("across logs: mean and 95% interval for one more log", rows)


__all__ = ["across_logs", "block_bootstrap", "format_across"]
