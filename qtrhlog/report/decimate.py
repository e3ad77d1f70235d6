"""Display decimation of long series by a min/max envelope (never every-Nth sampling).

A 10-minute 1 kHz log has 600 000 samples per axis; a figure has ~1000 pixels across. Keeping
every N-th sample would alias vibration into fake slow waves and drop spikes. Instead the series
is cut into buckets and each bucket keeps its minimum and its maximum, in time order, so the drawn
line covers exactly the envelope the full series would paint (the M4 / min-max scheme used by
plotting tools for time series). NaN samples are ignored; an all-NaN bucket stays NaN (a gap).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: Points kept by default: one bucket (its min and max) per pixel column of the report's ~800 px wide
#: axes -- what the full series would paint; more only costs rasterisation time.
DEFAULT_MAX_POINTS = 1600


def minmax_indices(y: NDArray[np.float64], max_points: int = DEFAULT_MAX_POINTS) -> NDArray[np.intp]:
    """Indices (increasing) of the samples :func:`minmax_envelope` keeps from the 1-D ``y``.

    ``y`` is cut into ``max_points // 2`` buckets of ``ceil(n / buckets)`` samples (the last one
    shorter); each contributes the index of its minimum and of its maximum (NaN ignored; an
    all-NaN bucket gives its first sample, a NaN, so the drawn line has a gap). Depending only on
    the order of the values, the indices also hold for ``a * y + b`` with ``a > 0`` -- e.g. after
    ``np.degrees`` -- so callers can convert only the kept samples. Strided views are read in
    place (no copy of the full series unless it holds NaN).
    """
    y = np.asarray(y)
    if y.ndim != 1:
        raise ValueError(f"y must be 1-D, got shape {y.shape}")
    n = y.size
    if n <= max_points or max_points < 2:
        return np.arange(n)
    n_buckets = max_points // 2
    k = -(-n // n_buckets)  # ceil
    n_full = n // k
    has_nan = bool(np.isnan(y).any())

    def extremes(blocks: NDArray[np.float64]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        if has_nan:
            nan = np.isnan(blocks)
            return (
                np.argmin(np.where(nan, np.inf, blocks), axis=1),
                np.argmax(np.where(nan, -np.inf, blocks), axis=1),
            )
        return np.argmin(blocks, axis=1), np.argmax(blocks, axis=1)

    i_min, i_max = extremes(y[: n_full * k].reshape(n_full, k))
    base = np.arange(n_full) * k
    lo = [np.minimum(i_min, i_max) + base]
    hi = [np.maximum(i_min, i_max) + base]
    rest = n - n_full * k
    if rest:  # the short last bucket
        j_min, j_max = extremes(y[n_full * k :].reshape(1, rest))
        lo.append(np.minimum(j_min, j_max) + n_full * k)
        hi.append(np.maximum(j_min, j_max) + n_full * k)
    idx = np.column_stack([np.concatenate(lo), np.concatenate(hi)]).ravel()
    if n_buckets * k - n >= k:  # buckets wholly past the end stand for the last sample
        idx = np.append(idx, n - 1)
    return idx[np.concatenate([[True], np.diff(idx) != 0])]  # a flat bucket gives the same index twice


def minmax_envelope(
    t: NDArray[np.float64], y: NDArray[np.float64], max_points: int = DEFAULT_MAX_POINTS
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Decimate ``(t, y)`` to at most ``max_points`` samples keeping each bucket's min and max.

    Returns new arrays (views are never returned). Series already short enough come back
    unchanged (copied). The output is in time order; each bucket contributes its min and its max
    at their own timestamps, so peaks are preserved exactly. See :func:`minmax_indices`.
    """
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if t.shape != y.shape or t.ndim != 1:
        raise ValueError(f"t and y must be 1-D of equal length, got {t.shape} and {y.shape}")
    idx = minmax_indices(y, max_points)
    return t[idx], y[idx]
