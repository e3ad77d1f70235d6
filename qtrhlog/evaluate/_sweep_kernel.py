"""Compiled single-pass kernel of the alpha-sweep scoring (:mod:`.sweep`): the sweep interpolated
onto the reference times, the wrapped error squared and summed per alpha and per phase, all in one
pass over the samples (numba, ``cache=True``, one signature, no temporaries of the sweep's size).

Kept in its own module so that importing :mod:`qtrhlog.evaluate` does not import numba.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np


@nb.njit(cache=True, nogil=True)
def _wrap(e: float) -> float:  # pragma: no cover - compiled
    if e >= math.pi or e < -math.pi:
        return (e + math.pi) % (2.0 * math.pi) - math.pi
    return e


@nb.njit(cache=True, nogil=True)
def sq_err_sums(
    v: np.ndarray,
    idx: np.ndarray,
    w: np.ndarray,
    ref: np.ndarray,
    masks: np.ndarray,
    ss: np.ndarray,
    cnt: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """For every alpha ``a`` and reference sample ``j``:

    ``x = v[a, i] + w[j] * wrap(v[a, i + 1] - v[a, i])`` with ``i = idx[j]`` (linear interpolation of
    an angle along the shorter arc, so no unwrapping is needed), ``e = wrap(x - ref[j])``; then
    ``ss[a, 0] += e^2``, ``cnt[a, 0] += 1``, and the same into column ``p + 1`` where ``masks[p, j]``.
    NaN errors are skipped. ``wrap`` maps to [-pi, pi) exactly like
    :func:`qtrhlog.conventions.wrap_angle_rad` (Python's float modulo).

    Shapes: ``v`` (m, n_src) float64, ``idx`` (n,) int64, ``w`` (n,) float64, ``ref`` (n,) float64,
    ``masks`` (k, n) uint8, ``ss`` (m, k + 1) float64, ``cnt`` (m, k + 1) int64.
    """
    m, n_src = v.shape
    n = ref.shape[0]
    k = masks.shape[0]
    for a in range(m):
        for j in range(n):
            i0 = idx[j]
            x = v[a, i0]
            if w[j] != 0.0:
                i1 = min(i0 + 1, n_src - 1)
                x = x + w[j] * _wrap(v[a, i1] - x)
            e = x - ref[j]
            if e != e:
                continue
            e = _wrap(e)
            e2 = e * e
            ss[a, 0] += e2
            cnt[a, 0] += 1
            for p in range(k):
                if masks[p, j]:
                    ss[a, p + 1] += e2
                    cnt[a, p + 1] += 1
