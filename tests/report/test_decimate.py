"""The min/max envelope keeps every bucket's extremes (so no spike or vibration peak is lost)."""

from __future__ import annotations

import numpy as np

from qtrhlog.report.decimate import minmax_envelope


def test_envelope_keeps_extremes_and_order(rng):
    n = 100_003  # not a multiple of the bucket count: the padded tail must not invent values
    t = np.arange(n) * 1e-3
    y = rng.standard_normal(n)
    y[54_321] = 40.0  # a single spike
    y[777] = -35.0
    td, yd = minmax_envelope(t, y, max_points=1000)
    assert td.size <= 1000
    assert np.all(np.diff(td) > 0)
    assert yd.max() == 40.0 and yd.min() == -35.0
    # every output sample is an input sample at its own time
    idx = np.rint(td / 1e-3).astype(int)
    np.testing.assert_array_equal(y[idx], yd)
    # per bucket the envelope equals the true min and max
    k = -(-n // 500)
    for b in (0, 137, 400):
        seg = y[b * k : (b + 1) * k]
        sel = (idx >= b * k) & (idx < (b + 1) * k)
        assert yd[sel].max() == seg.max() and yd[sel].min() == seg.min()


def test_every_nth_would_alias_but_envelope_does_not():
    # A 250 Hz tone sampled at 1 kHz: every-Nth sampling with N = 4 sees a constant; the envelope
    # keeps the full +-1 amplitude.
    t = np.arange(40_000) * 1e-3
    y = np.sin(2 * np.pi * 250 * t + 0.3)
    assert np.ptp(y[::4]) < 1e-9
    _, yd = minmax_envelope(t, y, max_points=2000)
    assert np.ptp(yd) > 1.9


def test_short_and_nan_series():
    t = np.arange(10.0)
    y = np.arange(10.0)
    td, yd = minmax_envelope(t, y, max_points=100)
    np.testing.assert_array_equal(yd, y)
    y2 = np.full(10_000, np.nan)
    y2[5000] = 1.0
    _, yd2 = minmax_envelope(np.arange(10_000.0), y2, max_points=100)
    assert np.nanmax(yd2) == 1.0


def _reference_indices(y, max_points):
    """Brute force: per bucket of ceil(n / (max_points // 2)) samples, the NaN-ignoring argmin and
    argmax (first occurrence), in order, consecutive duplicates removed."""
    n = y.size
    nb = max_points // 2
    k = -(-n // nb)
    out = []
    for b0 in range(0, n, k):
        seg = y[b0 : b0 + k]
        if np.all(np.isnan(seg)):
            i_lo = i_hi = 0
        else:
            i_lo, i_hi = int(np.nanargmin(seg)), int(np.nanargmax(seg))
        out += sorted((b0 + i_lo, b0 + i_hi))
    if nb * k - n >= k:
        out.append(n - 1)
    return [i for j, i in enumerate(out) if j == 0 or i != out[j - 1]]


def test_indices_match_brute_force_buckets(rng):
    from qtrhlog.report.decimate import minmax_indices

    for _ in range(200):
        n = int(rng.integers(1, 5000))
        max_points = int(rng.integers(2, 600))
        y = rng.standard_normal(n)
        if rng.random() < 0.4:
            y[rng.random(n) < rng.random()] = np.nan
        if rng.random() < 0.3:
            y = np.round(y)  # ties: the first occurrence wins, as argmin/argmax
        got = minmax_indices(y, max_points)
        want = list(range(n)) if n <= max_points else _reference_indices(y, max_points)
        assert got.tolist() == want


def test_indices_on_strided_columns_and_positive_scaling(rng):
    # the figures decimate a column view of an (n, 3) array, then convert only the kept samples
    from qtrhlog.report.decimate import minmax_indices

    a = rng.standard_normal((50_001, 3))
    idx = minmax_indices(a[:, 1], 800)
    np.testing.assert_array_equal(idx, minmax_indices(a[:, 1].copy(), 800))
    np.testing.assert_array_equal(idx, minmax_indices(np.degrees(a[:, 1]), 800))
    assert a[idx, 1].max() == a[:, 1].max() and a[idx, 1].min() == a[:, 1].min()
