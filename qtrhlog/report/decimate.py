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


def minmax_envelope(
    t: NDArray[np.float64], y: NDArray[np.float64], max_points: int = DEFAULT_MAX_POINTS
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Decimate ``(t, y)`` to at most ``max_points`` samples keeping each bucket's min and max.

    Returns new arrays (views are never returned). Series already short enough come back
    unchanged (copied). The output is in time order; each bucket contributes its min and its max
    at their own timestamps, so peaks are preserved exactly.
    """
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if t.shape != y.shape or t.ndim != 1:
        raise ValueError(f"t and y must be 1-D of equal length, got {t.shape} and {y.shape}")
    n = y.size
    if n <= max_points or max_points < 2:
        return t.copy(), y.copy()
    n_buckets = max_points // 2
    k = -(-n // n_buckets)  # ceil
    pad = n_buckets * k - n
    yp = np.concatenate([y, np.full(pad, y[-1])]) if pad else y
    blocks = yp.reshape(n_buckets, k)
    nan = np.isnan(blocks)
    i_min = np.argmin(np.where(nan, np.inf, blocks), axis=1)
    i_max = np.argmax(np.where(nan, -np.inf, blocks), axis=1)
    base = np.arange(n_buckets) * k
    lo = np.minimum(i_min, i_max) + base
    hi = np.maximum(i_min, i_max) + base
    idx = np.minimum(np.column_stack([lo, hi]).ravel(), n - 1)
    idx = idx[np.concatenate([[True], np.diff(idx) != 0])]  # a flat bucket gives the same index twice
    return t[idx], y[idx]
