"""Compiled kernels of scoring one estimate (:mod:`.evaluate`, :mod:`.latency`, :mod:`.consistency`).

Each is a single pass that writes its result once, with no full-length temporaries, and each
reproduces the numpy formulation it replaces float for float (same operations in the same order;
numba does not contract ``a * b + c`` into a fused multiply-add without ``fastmath``):

* :func:`errors_on_reference` -- :func:`qtrhlog.records.interpolate_onto` (``angular=True``: finite
  samples only, ``numpy.unwrap``, ``numpy.interp`` on nanosecond offsets from the first finite
  sample, NaN outside that span, wrapped) of every axis, then ``wrap_angle_rad(est - ref)``;
* :func:`interp_column` -- the same without the angle unwrap/wrap (truth gyro bias);
* :func:`rate_on_grid` -- ``numpy.gradient(numpy.interp(grid, t, unwrap(v)), dt)`` minus its mean;
* :func:`compact` and :func:`stats` -- the finite (and masked) entries of one column, and their
  sum, sum of squares (numpy's pairwise summation, so ``numpy.mean`` bit for bit) and max |e|.

``wrap`` is :func:`qtrhlog.conventions.wrap_angle_rad` exactly: ``b = a + pi``, the remainder modulo
``2 pi`` only when ``b`` is outside ``[0, 2 pi)`` (numba's float ``%`` is Python's, which is numpy's
``mod``), then ``b - pi``. Kept in its own module so that importing :mod:`qtrhlog.evaluate` does not
import numba. Arrays are passed C-contiguous, float64/int64, read-only (see :func:`ro`), so each
kernel compiles to one signature.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_PI = math.pi
_TWO_PI = 2.0 * math.pi
#: numpy's pairwise-summation block (``PW_BLOCKSIZE`` in numpy's ``loops_utils.h``)
_PW_BLOCK = 128


def ro(a: np.ndarray, dtype: type = np.float64) -> np.ndarray:
    """``a`` as a C-contiguous read-only array of ``dtype`` (a view when it already is one)."""
    a = np.ascontiguousarray(a, dtype=dtype)
    if a.flags.writeable:
        a = a.view()
        a.flags.writeable = False
    return a


@nb.njit(cache=True, nogil=True)
def _wrap(a: float) -> float:  # pragma: no cover - compiled
    b = a + _PI
    if not (b >= 0.0 and b < _TWO_PI):
        b = b % _TWO_PI
    return b - _PI


@nb.njit(cache=True, nogil=True)
def _unwrap_step(d: float) -> float:  # pragma: no cover - compiled
    """The correction ``numpy.unwrap`` adds at a step ``d`` with ``|d| >= pi``."""
    m = (d + _PI) % _TWO_PI - _PI
    if m == -_PI and d > 0:
        m = _PI
    return m - d


@nb.njit(cache=True, nogil=True, inline="always")
def _next_unwrapped(
    x: np.ndarray, i: int, a: int, pa: float, corr: float, last: int
) -> tuple[int, float, float, float]:  # pragma: no cover - compiled
    """The finite sample of column ``i`` after sample ``a`` (value ``pa``), as the unwrap walkers
    step to it: ``(b, x[b, i], x[b, i] + corr', corr')`` with ``corr'`` the running correction of
    ``numpy.unwrap`` after the step from ``pa``; ``b = last + 1`` (and zeros) when there is none."""
    b = a + 1
    while b <= last and not math.isfinite(x[b, i]):
        b += 1
    pb = 0.0
    ub = 0.0
    if b <= last:
        pb = x[b, i]
        d = pb - pa
        if not abs(d) < _PI:
            corr += _unwrap_step(d)
        ub = pb + corr
    return b, pb, ub, corr


@nb.njit(cache=True, nogil=True, inline="always")
def _lerp(xa: float, xb: float, x: float, ya: float, yb: float) -> float:  # pragma: no cover - compiled
    """``numpy.interp``'s value at ``x`` between ``(xa, ya)`` and ``(xb, yb)``, with its fallbacks
    when the forward form gives NaN (an infinite slope): the same floats."""
    slope = (yb - ya) / (xb - xa)
    v = slope * (x - xa) + ya
    if math.isnan(v):
        v = slope * (x - xb) + yb
        if math.isnan(v) and ya == yb:
            v = ya
    return v


@nb.njit(cache=True, nogil=True, inline="always")
def _term(x: float, square: bool) -> float:  # pragma: no cover - compiled
    return x * x if square else x


@nb.njit(cache=True, nogil=True)
def _pairwise_leaf(a: np.ndarray, lo: int, n: int, square: bool) -> float:  # pragma: no cover - compiled
    """numpy's pairwise sum of ``a[lo:lo + n]`` for ``n <= 128``: eight running sums, then the rest."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += _term(a[i], square)
        return res
    r0 = _term(a[lo], square)
    r1 = _term(a[lo + 1], square)
    r2 = _term(a[lo + 2], square)
    r3 = _term(a[lo + 3], square)
    r4 = _term(a[lo + 4], square)
    r5 = _term(a[lo + 5], square)
    r6 = _term(a[lo + 6], square)
    r7 = _term(a[lo + 7], square)
    i = 8
    end = n - (n % 8)
    while i < end:
        j = lo + i
        r0 += _term(a[j], square)
        r1 += _term(a[j + 1], square)
        r2 += _term(a[j + 2], square)
        r3 += _term(a[j + 3], square)
        r4 += _term(a[j + 4], square)
        r5 += _term(a[j + 5], square)
        r6 += _term(a[j + 6], square)
        r7 += _term(a[j + 7], square)
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += _term(a[lo + i], square)
        i += 1
    return res


@nb.njit(cache=True, nogil=True)
def _pairwise(a: np.ndarray, lo: int, n: int, square: bool) -> float:  # pragma: no cover - compiled
    """numpy's pairwise sum of ``a[lo:lo + n]`` (of its squares with ``square``).

    numpy recurses: ``n <= 128`` is a leaf, else the halves ``n2 = n // 2 - (n // 2) % 8`` and
    ``n - n2`` are summed and added. The same tree here with an explicit stack (numba's on-disk
    cache handles recursive functions poorly): tasks ``(lo, n)`` to sum, or ``n = -1``: add the
    two values on top of the value stack.
    """
    if n <= _PW_BLOCK:
        return _pairwise_leaf(a, lo, n, square)
    t_lo = np.empty(192, dtype=np.int64)
    t_n = np.empty(192, dtype=np.int64)
    vals = np.empty(96)
    nt = 1
    nv = 0
    t_lo[0] = lo
    t_n[0] = n
    while nt > 0:
        nt -= 1
        tl = t_lo[nt]
        tn = t_n[nt]
        if tn < 0:
            right = vals[nv - 1]
            left = vals[nv - 2]
            nv -= 2
            vals[nv] = left + right
            nv += 1
        elif tn <= _PW_BLOCK:
            vals[nv] = _pairwise_leaf(a, tl, tn, square)
            nv += 1
        else:
            n2 = tn // 2
            n2 -= n2 % 8
            t_n[nt] = -1  # combine, after both halves (left first, then right, pushed in reverse)
            t_lo[nt + 1] = tl + n2
            t_n[nt + 1] = tn - n2
            t_lo[nt + 2] = tl
            t_n[nt + 2] = n2
            nt += 3
    return vals[0]


@nb.njit(cache=True, nogil=True)
def pairwise_sum(a: np.ndarray, n: int, square: bool) -> float:  # pragma: no cover - compiled
    """``numpy.sum(a[:n])`` (``numpy.sum(a[:n] ** 2)`` with ``square``), bit for bit."""
    return _pairwise(a, 0, n, square)


@nb.njit(cache=True, nogil=True)
def errors_on_reference(
    t_ref: np.ndarray, shift_ns: int, ref: np.ndarray, t_est: np.ndarray, est: np.ndarray, out: np.ndarray
) -> None:  # pragma: no cover - compiled
    """``out[:, i] = wrap(interpolate_onto(t_ref + shift_ns, t_est, est[:, i], angular=True) - ref[:, i])``.

    ``t_ref`` (n,) and ``t_est`` (m,) strictly increasing int64; ``ref`` (n, k), ``est`` (m, k),
    ``out`` (n, k) float64. One merge walk per axis over the estimate's finite samples, unwrapping
    them as it goes (the running correction is ``numpy.unwrap``'s cumulative sum, in its order).
    """
    n = t_ref.shape[0]
    m = t_est.shape[0]
    for i in range(ref.shape[1]):
        first = 0
        while first < m and not math.isfinite(est[first, i]):
            first += 1
        if first == m:
            for q in range(n):
                out[q, i] = math.nan
            continue
        last = m - 1
        while not math.isfinite(est[last, i]):
            last -= 1
        base = t_est[first]
        t_hi = t_est[last]
        a = first
        pa = est[a, i]
        ua = pa  # the first sample is not corrected (numpy.unwrap adds to out[1:] only)
        b, pb, ub, corr = _next_unwrapped(est, i, a, pa, 0.0, last)
        for q in range(n):
            tq = t_ref[q] + shift_ns
            if tq < base or tq > t_hi:
                v = math.nan
            else:
                while b <= last and t_est[b] <= tq:
                    a, pa, ua = b, pb, ub
                    b, pb, ub, corr = _next_unwrapped(est, i, a, pa, corr, last)
                if b > last or t_est[a] == tq:
                    v = ua
                else:
                    v = _lerp(float(t_est[a] - base), float(t_est[b] - base), float(tq - base), ua, ub)
                v = _wrap(v)
            out[q, i] = _wrap(v - ref[q, i])


@nb.njit(cache=True, nogil=True)
def interp_column(
    t_tgt: np.ndarray, t_src: np.ndarray, src: np.ndarray, i: int, out: np.ndarray
) -> None:  # pragma: no cover - compiled
    """``out[:] = interpolate_onto(t_tgt, t_src, src[:, i])`` (linear, finite samples, NaN outside).

    ``t_tgt`` must be non-decreasing (a merge walk, started by binary search, so blocks of targets
    cost their own length).
    """
    n = t_tgt.shape[0]
    m = t_src.shape[0]
    first = 0
    while first < m and not math.isfinite(src[first, i]):
        first += 1
    if first == m:
        for q in range(n):
            out[q] = math.nan
        return
    last = m - 1
    while not math.isfinite(src[last, i]):
        last -= 1
    base = t_src[first]
    t_hi = t_src[last]
    a = first
    if n > 0 and t_tgt[0] > base:  # start the walk at the last finite sample <= the first target
        a = max(first, int(np.searchsorted(t_src, t_tgt[0], side="right")) - 1)
        while not math.isfinite(src[a, i]):
            a -= 1
    b = a + 1
    while b <= last and not math.isfinite(src[b, i]):
        b += 1
    for q in range(n):
        tq = t_tgt[q]
        if tq < base or tq > t_hi:
            out[q] = math.nan
            continue
        while b <= last and t_src[b] <= tq:
            a = b
            b = a + 1
            while b <= last and not math.isfinite(src[b, i]):
                b += 1
        ya = src[a, i]
        if b > last or t_src[a] == tq:
            out[q] = ya
            continue
        out[q] = _lerp(float(t_src[a] - base), float(t_src[b] - base), float(tq - base), ya, src[b, i])


@nb.njit(cache=True, nogil=True)
def rate_on_grid(
    t_src: np.ndarray, src: np.ndarray, i: int, t0_ns: int, dt_s: float, out: np.ndarray
) -> bool:  # pragma: no cover - compiled
    """The latency correlation's rate of axis ``i`` on the grid ``t0 + k dt`` (k < out.size).

    ``r = numpy.gradient(numpy.interp(k dt, (t - t0) / 1e9, unwrap(v)), dt)`` over the finite
    samples ``v`` of ``src[:, i]`` (clamped outside their span, as ``numpy.interp``), then
    ``r - mean(r)``; written into ``out``. False (``out`` untouched) with fewer than two finite
    samples.
    """
    m = t_src.shape[0]
    n = out.shape[0]
    count = 0
    for k in range(m):
        if math.isfinite(src[k, i]):
            count += 1
    if count < 2:
        return False
    first = 0
    while not math.isfinite(src[first, i]):
        first += 1
    last = m - 1
    while not math.isfinite(src[last, i]):
        last -= 1
    a = first
    pa = src[a, i]
    ua = pa
    b, pb, ub, corr = _next_unwrapped(src, i, a, pa, 0.0, last)  # b <= last: two finite samples
    x_lo = float(t_src[first] - t0_ns) / 1e9
    xa = x_lo
    xb = float(t_src[b] - t0_ns) / 1e9
    for q in range(n):
        x = float(q) * dt_s
        if x < x_lo:
            out[q] = ua  # numpy.interp's left value (no step taken yet: a is the first sample)
            continue
        while b <= last and xb <= x:
            a, pa, ua, xa = b, pb, ub, xb
            b, pb, ub, corr = _next_unwrapped(src, i, a, pa, corr, last)
            if b <= last:
                xb = float(t_src[b] - t0_ns) / 1e9
        if b > last or xa == x:  # past the last sample (a == last: its value), or on a sample
            out[q] = ua
            continue
        out[q] = _lerp(xa, xb, x, ua, ub)
    # numpy.gradient, uniform spacing, edge_order 1, in place with the previous value kept
    if n >= 2:
        prev = out[0]
        out[0] = (out[1] - out[0]) / dt_s
        two_dt = 2.0 * dt_s
        for q in range(1, n - 1):
            cur = out[q]
            out[q] = (out[q + 1] - prev) / two_dt
            prev = cur
        out[n - 1] = (out[n - 1] - prev) / dt_s
    mean = _pairwise(out, 0, n, False) / n
    for q in range(n):
        out[q] = out[q] - mean
    return True


@nb.njit(cache=True, nogil=True)
def compact(
    err: np.ndarray,
    i: int,
    mask: np.ndarray,
    use_mask: bool,
    offset: float,
    use_offset: bool,
    buf: np.ndarray,
) -> int:  # pragma: no cover - compiled
    """Copy the finite entries of ``err[:, i]`` (where ``mask``, with ``use_mask``) into ``buf``.

    With ``use_offset`` each is ``wrap(e - offset)`` (the yaw offset removed). Returns the count;
    ``buf[:count]`` is then ``e[np.isfinite(e)]`` of the selected (shifted) column.
    """
    k = 0
    for q in range(err.shape[0]):
        if use_mask and not mask[q]:
            continue
        e = err[q, i]
        if use_offset:
            e = _wrap(e - offset)
        if math.isfinite(e):
            buf[k] = e
            k += 1
    return k


@nb.njit(cache=True, nogil=True)
def stats(buf: np.ndarray, n: int) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """``(sum, sum of squares, max |e|)`` of ``buf[:n]`` (numpy's pairwise sums); ``buf[:n]`` is
    then replaced by ``|buf[:n]|``."""
    s = _pairwise(buf, 0, n, False)
    s2 = _pairwise(buf, 0, n, True)
    mx = 0.0
    for q in range(n):
        a = abs(buf[q])
        buf[q] = a
        if a > mx:
            mx = a
    return s, s2, mx


@nb.njit(cache=True, nogil=True)
def nees_rows(
    x_hat: np.ndarray, x_true: np.ndarray, p: np.ndarray, wrap_cols: np.ndarray, out: np.ndarray, k: int
) -> int:  # pragma: no cover - compiled
    """Per row of the (m, d) blocks: ``sum_c e_c^2 / p_c`` with ``e = x_hat - x_true`` (wrapped where
    ``wrap_cols``), written to ``out[k], out[k + 1], ...`` for the rows where every entry is finite
    with ``p > 0`` (the others are skipped). The sum is numpy's pairwise sum of the row (as
    ``numpy.sum(q, axis=1)``). Returns the next ``k``.
    """
    m, d = x_hat.shape
    q = np.empty(d)
    for r in range(m):
        ok = True
        for c in range(d):
            xh = x_hat[r, c]
            xt = x_true[r, c]
            pc = p[r, c]
            if not (math.isfinite(xh) and math.isfinite(xt) and pc > 0):
                ok = False
                break
            e = xh - xt
            if wrap_cols[c]:
                e = _wrap(e)
            q[c] = e * e / pc
        if ok:
            out[k] = _pairwise(q, 0, d, False)
            k += 1
    return k
