"""Latency of an estimate behind its reference, by cross-correlation of angular rates.

Method. Both attitude series are unwrapped and interpolated onto one uniform grid over their
common span (step: the reference's median sample interval, at least ``min_grid_dt_s``);
each axis is differentiated (``numpy.gradient``) into a rate and its mean removed. Rates rather
than angles: a constant angle offset (a misaligned reference) and slow drift carry no timing
information but dominate an angle correlation; differencing whitens the slow part and weights the
manoeuvres that do carry timing. The cross-correlations of all axes that have a reference are summed
(by FFT, over the searched lags only), normalised by the signals' energies, and searched for the
maximum within ``+-max_lag_s``; a parabola through the peak and its neighbours refines the lag
below one grid step.

Computation. The rates come from one compiled pass per axis (:mod:`._score_kernel`, the same floats
as ``numpy.gradient(numpy.interp(grid, t, unwrap(v)), dt) - mean``). The correlation over the
``2 K + 1`` searched lags is computed blockwise (overlap-save): the estimate's rate is cut into
blocks of ``M`` samples, each correlated by FFT of length ``N = M + 2 K`` with the reference's
rate over the block widened by ``K`` on both sides (zeros beyond the ends); the products of the
spectra of all blocks and axes are summed and transformed back once. That is the linear correlation
at those lags exactly (no circular wrap-around), the same sums as one FFT over the whole series up
to rounding (~1e-16 of the peak), while the transient memory is the two rates of one axis and a
batch of blocks rather than complex spectra of the whole series.

Sign. ``latency_s > 0`` means the estimate lags: ``est(t) ~ ref(t - latency_s)``.

Decision: the latency is *reported only* by default. A filter's phase lag is part of its error
(a controller sees the lagged estimate), so hiding it would flatter slow filters;
``compensate_latency=True`` in :func:`qtrhlog.evaluate.evaluate` shifts the estimate before scoring
(e.g. to separate a logging-clock offset of the reference from the estimator's own error).

Not estimable (``latency_s = None``) when the reference barely moves (rate RMS below
``min_rate_rms_rad_s``) or the overlap is shorter than ``4 * max_lag_s``.

Scoring many estimates against one reference: :class:`LatencyReference` carries the settings, the
reference's median sample interval and, on logs short enough, the reference's rates on the grid
(on long ones they are recomputed per estimate, one compiled pass per axis: kept, 8 bytes per grid
sample per axis, they would cost more memory than recomputing costs time). The results are the same
floats with or without it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy import fft as sp_fft

from qtrhlog.conventions import EULER_NAMES, NS_PER_S
from qtrhlog.records.evaluation import LatencyEstimate
from qtrhlog.records.flightlog import AttitudeStream

METHOD = "cross-correlation of angular rates on a uniform grid, parabolic peak refinement"


#: FFT length of the blockwise correlation: about 16 x the searched lags (rounded up to a power of
#: two), so the 2 K samples each block overlaps its neighbours cost ~6 % extra work.
_BLOCK_OVER_LAGS = 16
#: Blocks transformed per batch (bounds the batch's memory: ~2^19 samples, 4 MB real, 4 MB complex).
_BATCH_SAMPLES = 1 << 19


@dataclass(frozen=True)
class _Grid:
    """The uniform grid of one overlap span: start [ns], step [s], samples, searched lags."""

    t0_ns: int
    dt_s: float
    n: int
    max_k: int


def _rate_on_grid(s: AttitudeStream, i: int, g: _Grid) -> np.ndarray | None:
    """Axis ``i`` of ``s`` unwrapped, interpolated onto the grid, differentiated, mean removed.

    None when the axis has fewer than two finite samples.
    """
    from qtrhlog.evaluate import _score_kernel as kern

    out = np.empty(g.n)
    ok = kern.rate_on_grid(kern.ro(s.t_ns, np.int64), kern.ro(s.euler_rad), i, g.t0_ns, g.dt_s, out)
    return out if ok else None


def _block_lengths(n: int, max_k: int) -> tuple[int, int]:
    """``(M, N)``: samples per block and FFT length ``N = M + 2 max_k`` of the blockwise correlation."""
    n_fft = 1 << max(10, int(np.ceil(np.log2(_BLOCK_OVER_LAGS * (2 * max_k + 1)))))
    if n + 2 * max_k <= n_fft:  # one block holds the whole series
        n_fft = sp_fft.next_fast_len(n + 2 * max_k, real=True)
        return n, n_fft
    return n_fft - 2 * max_k, n_fft


def _correlation_spectrum(r_est: np.ndarray, r_ref: np.ndarray, max_k: int, m: int, n_fft: int) -> np.ndarray:
    """``sum_b conj(F(est block b)) F(ref block b widened by max_k))`` (length ``n_fft // 2 + 1``).

    Its inverse FFT at ``j = 0 .. 2 max_k`` is ``sum_i r_est[i] r_ref[i - (max_k - j)]``: the linear
    correlation at lag ``max_k - j`` (blocks tile the estimate; each sees the reference ``max_k``
    samples beyond its ends, zeros outside the series, and ``i + j < n_fft`` so nothing wraps).
    """
    n = r_est.size
    n_blocks = -(-n // m)
    per_batch = max(1, _BATCH_SAMPLES // n_fft)
    total = np.zeros(n_fft // 2 + 1, dtype=np.complex128)
    for b0 in range(0, n_blocks, per_batch):
        g = min(per_batch, n_blocks - b0)
        s0, s1 = b0 * m, min(n, (b0 + g) * m)
        est = np.zeros((g, n_fft))  # block r of the estimate in est[r, :m], zeros after
        flat = np.zeros(g * m)
        flat[: s1 - s0] = r_est[s0:s1]
        est[:, :m] = flat.reshape(g, m)
        del flat
        ref = np.zeros((g - 1) * m + n_fft)  # the reference from s0 - max_k, zeros outside [0, n)
        lo, hi = max(0, s0 - max_k), min(n, s0 + g * m + max_k)
        ref[lo - (s0 - max_k) : hi - (s0 - max_k)] = r_ref[lo:hi]
        windows = sliding_window_view(ref, n_fft)[::m][:g]
        prod = np.conj(sp_fft.rfft(est, axis=1))
        prod *= sp_fft.rfft(windows, axis=1)
        total += prod.sum(axis=0)
    return total


@dataclass(frozen=True, eq=False)
class LatencyReference:
    """The reference side of :func:`estimate_latency` for several estimates: settings, the
    reference's median sample interval, and -- while they fit in ``cache_bytes`` -- the reference's
    rates on the grid of the last overlap span (see the module docstring).

    Decision: the rates cost 8 bytes per grid sample per axis. Kept over an estimator loop they save
    one compiled pass per axis per estimate; on long logs that memory matters more (60 minutes at
    1 kHz: 86 MB per reference), so above ``cache_bytes`` (default 32 MB: ~22 minutes at 1 kHz)
    they are recomputed for each estimate. The numbers are the same floats either way.
    """

    reference: AttitudeStream
    min_grid_dt_s: float = 1e-3
    min_rate_rms_rad_s: float = 1e-3
    cache_bytes: int = 32 * 2**20
    _cache: dict[str, object] = field(default_factory=dict, repr=False)

    def median_dt_s(self) -> float:
        """The reference's median sample interval [s] (NaN with fewer than two samples)."""
        if "dt" not in self._cache:
            t = self.reference.t_ns
            self._cache["dt"] = (
                float(np.median(np.diff(t), overwrite_input=True)) / NS_PER_S if len(t) > 1 else np.nan
            )
        return self._cache["dt"]  # type: ignore[return-value]

    def rate(self, i: int, g: _Grid) -> np.ndarray | None:
        """The reference's rate of axis ``i`` on ``g`` (:func:`_rate_on_grid`), cached per grid."""
        key = (g.t0_ns, g.dt_s, g.n)
        if self._cache.get("grid") != key:
            self._cache["grid"] = key
            self._cache["rates"] = {}
        rates: dict[int, np.ndarray | None] = self._cache["rates"]  # type: ignore[assignment]
        if i in rates:
            return rates[i]
        r = _rate_on_grid(self.reference, i, g)
        if 3 * 8 * g.n <= self.cache_bytes:
            rates[i] = r
        return r


def estimate_latency(
    estimate: AttitudeStream,
    reference: AttitudeStream,
    *,
    max_lag_s: float = 0.5,
    min_grid_dt_s: float = 1e-3,
    min_rate_rms_rad_s: float = 1e-3,
    prepared: LatencyReference | None = None,
) -> LatencyEstimate:
    """Estimate how far ``estimate`` lags ``reference`` (see the module docstring).

    ``prepared``: the reference side computed once for several estimates (a
    :class:`LatencyReference` of the same ``reference``; its grid settings then apply).
    """
    from qtrhlog.evaluate import _score_kernel as kern

    if prepared is None:
        prepared = LatencyReference(reference, min_grid_dt_s, min_rate_rms_rad_s)
    elif prepared.reference is not reference:
        raise ValueError("prepared is a LatencyReference of another reference stream")
    t0 = max(int(estimate.t_ns[0]), int(reference.t_ns[0]))
    t1 = min(int(estimate.t_ns[-1]), int(reference.t_ns[-1]))
    dt_ref = prepared.median_dt_s()
    dt = max(dt_ref, prepared.min_grid_dt_s) if np.isfinite(dt_ref) else prepared.min_grid_dt_s
    min_rms = prepared.min_rate_rms_rad_s

    def none(note: str, axes: tuple[str, ...] = ()) -> LatencyEstimate:
        return LatencyEstimate(None, None, False, METHOD, max_lag_s, dt, axes, note)

    span_s = (t1 - t0) / NS_PER_S
    if span_s < 4 * max_lag_s:
        return none(f"overlap {span_s:.3g} s is shorter than 4 x max lag ({4 * max_lag_s:g} s)")
    n = int(span_s / dt) + 1
    max_k = min(int(round(max_lag_s / dt)), n - 1)
    g = _Grid(t0, dt, n, max_k)
    m, n_fft = _block_lengths(n, max_k)
    total = None
    e_est = e_ref = 0.0
    axes: list[str] = []
    for i, name in enumerate(EULER_NAMES):
        r_ref = prepared.rate(i, g)
        # no reference on this axis, or it does not move (rate RMS < min_rms)
        if r_ref is None or np.sqrt(kern.pairwise_sum(r_ref, n, True) / n) < min_rms:
            continue
        r_est = _rate_on_grid(estimate, i, g)
        if r_est is None:
            continue
        c = _correlation_spectrum(r_est, r_ref, max_k, m, n_fft)
        total = c if total is None else total + c
        e_est += float(np.dot(r_est, r_est))
        e_ref += float(np.dot(r_ref, r_ref))
        axes.append(name)
        del r_est, r_ref
    if total is None or e_est <= 0 or e_ref <= 0:
        return none(
            "the reference does not move enough to correlate (rate RMS below "
            f"{min_rms:g} rad/s on every axis)"
        )
    corr = sp_fft.irfft(total, n_fft)  # corr[j] = sum_i r_est[i] r_ref[i - (max_k - j)], j <= 2 max_k
    c = corr[2 * max_k :: -1] / np.sqrt(e_est * e_ref)  # lags -max_k .. max_k
    lg = np.arange(-max_k, max_k + 1)
    k = int(np.argmax(c))
    frac = 0.0
    if 0 < k < c.size - 1:
        y0, y1, y2 = c[k - 1], c[k], c[k + 1]
        den = y0 - 2 * y1 + y2
        if den < 0:
            frac = float(0.5 * (y0 - y2) / den)
    note = ""
    if k in (0, c.size - 1):
        note = f"peak at the edge of the search range (+-{max_lag_s:g} s): the lag may be larger"
    return LatencyEstimate(
        latency_s=float((lg[k] + frac) * dt),
        peak_correlation=float(c[k]),
        compensated=False,
        method=METHOD,
        max_lag_s=max_lag_s,
        grid_dt_s=dt,
        axes=tuple(axes),
        note=note,
    )
