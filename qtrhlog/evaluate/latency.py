"""Latency of an estimate behind its reference, by cross-correlation of angular rates.

Method. Both attitude series are unwrapped and interpolated onto one uniform grid over their
common span (step: the reference's median sample interval, at least ``min_grid_dt_s``);
each axis is differentiated (``numpy.gradient``) into a rate and its mean removed. Rates rather
than angles: a constant angle offset (a misaligned reference) and slow drift carry no timing
information but dominate an angle correlation; differencing whitens the slow part and weights the
manoeuvres that do carry timing. The cross-correlations of all axes that have a reference are summed
(by FFT, over the searched lags only), normalised by the signals' energies, and searched for the
maximum within ``+-max_lag_s``; a parabola through the peak and its neighbours refines the lag
below one grid step. The estimate's rate enters without the first and last ``max_lag_s`` of the
overlap: every searched lag then sums the same products, each with a reference sample (a
correlation padded with zeros beyond the ends sums fewer products at larger lags, which pulls
the peak towards zero lag when the motion is strong near an end: a manoeuvre at the start of a
log shifted a 30 ms lag by up to 17 ms before).

Computation. The rates come from one compiled pass per axis (:mod:`.score_kernel`, to rounding
``numpy.gradient(numpy.interp(grid, t, unwrap(v)), dt) - mean``). The correlation over the
``2 K + 1`` searched lags is computed blockwise (overlap-save): the estimate's rate is cut into
blocks of ``M`` samples, each correlated by FFT of length ``N = M + 2 K`` with the reference's
rate over the block widened by ``K`` on both sides (zeros beyond the ends); the products of the
spectra of all blocks and axes are summed and transformed back once. That is the linear correlation
at those lags exactly (no circular wrap-around), the same sums as one FFT over the whole series up
to rounding (~1e-16 of the peak), while the transient memory is the two rates of one axis and a
batch of blocks rather than complex spectra of the whole series.

Sign. ``latency_s > 0`` means the estimate lags: ``est(t) ~ ref(t - latency_s)``.

Uncertainty: a delete-one-segment jackknife (Quenouille-Tukey; Efron & Stein 1981). The overlap
is cut into ``K`` equal consecutive segments (up to :data:`MAX_SEGMENTS`, each at least
``4 * max_lag_s`` long, the rule for the whole overlap); ``l_k`` is the lag found, the same way, in
the correlation of the whole overlap without segment ``k`` (the whole correlation is the sum of the
segments', so that is ``K`` more inverse FFTs of one block), and the standard error is
``sqrt((K - 1) / K * sum_k (l_k - mean l)^2)``. Each correlation is normalised, lag by lag, by the
reference energy that lag pairs with the estimate's samples (a prefix sum of the reference's
squared rate): a pure delay then peaks exactly at its lag over any window (Cauchy-Schwarz), which
a segment cut through a manoeuvre needs. Why a jackknife rather than the spread of the segments'
own lags: a log's motion is not stationary (a hover log moves in a few manoeuvres), and a segment
without motion gives a lag at random over the search range that the whole-overlap estimate does
not follow; leaving a segment out moves the estimate by as much as that segment informs it.

The lag is *significant* when (a) ``|latency_s| > t * stderr``, ``t`` Student's two-sided 95 %
quantile with ``K - 1`` degrees of freedom, and (b) the peak correlation exceeds
``null_correlation``, what two unrelated signals with these spectra reach at some searched lag
with at most 0.1 % probability: Bartlett's variance of a cross-correlation of independent series,
``sum_j A_est(j) A_ref(j) / (N E_est E_ref)`` (``A`` the rates' autocorrelations within the
correlation's blocks, all their lags, by Parseval from the blocks' periodograms; summed over the
axes as if independent), times the normal quantile of
``1 - 0.001 / (2 K_lags + 1)`` (Bonferroni over the lags). 0.1 % rather than 5 %: a report scores
several estimators against one reference, and on short logs the correlations' tails are heavier
than normal (10 s static logs like ``tiny-static``, 60 noise realisations: the per-lag standard
deviation is Bartlett's within 2 %, but the largest peak reached 4.6 of it, where a normal maximum
over the 51 lags passes 3.5 with 1 % probability). (b) is needed because a jackknife of an
argmax over noise is not smooth: on unrelated signals (a) alone called 32 % of lags significant.

Calibration (``tests/evaluate/test_latency_uncertainty.py``, a delayed band-limited motion with
noise, 40 realisations): the standard error is 0.88 x the spread of the lag over realisations and
the 95 % interval covers the true delay in 90 % of them; unrelated band-limited motions: none of
100 called significant; the ``tiny-static`` recipe (independent noise, 10 s): 1 of 60. Not
included: the parabola's bias (below a quarter grid step, the delay test). With
fewer than :data:`MIN_SEGMENTS` segments there is no standard error (``None``).

Decision: the latency is *reported only* by default. A filter's phase lag is part of its error
(a controller sees the lagged estimate), so hiding it would flatter slow filters;
``compensate_latency=True`` in :func:`qtrhlog.evaluate.evaluate` shifts the estimate before scoring
(e.g. to separate a logging-clock offset of the reference from the estimator's own error), unless
the lag is not significant (shifting by noise only adds error: on BROAD trial 31 a 14 +- 11 ms lag
made every estimator's score worse); the notes say which.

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
#: Most segments the overlap is cut into for the lag's standard error (module docstring): 8 gives
#: the t-test 7 degrees of freedom (t = 2.36 at 95 %) while each segment keeps 1/8 of the data.
MAX_SEGMENTS = 8
#: Fewest segments for a standard error (2 degrees of freedom).
MIN_SEGMENTS = 3
#: The uniform grid may hold at most this many times the streams' samples (else gaps dominate).
MAX_GRID_GROWTH = 4


@dataclass(frozen=True)
class Grid:
    """The uniform grid of one overlap span: start [ns], step [s], samples, searched lags."""

    t0_ns: int
    dt_s: float
    n: int
    max_k: int


def rate_on_grid(s: AttitudeStream, i: int, g: Grid) -> np.ndarray | None:
    """Axis ``i`` of ``s`` unwrapped, interpolated onto the grid, differentiated, mean removed.

    None when the axis has fewer than two finite samples.
    """
    from qtrhlog.evaluate import score_kernel as kern

    out = np.empty(g.n)
    ok = kern.rate_on_grid(kern.ro(s.t_ns, np.int64), kern.ro(s.euler_rad), i, g.t0_ns, g.dt_s, out)
    return out if ok else None


def block_lengths(n: int, max_k: int, n_segments: int = 1) -> tuple[int, int]:
    """``(M, N)``: samples per block and FFT length ``N >= M + 2 max_k`` of the blockwise correlation,
    with blocks no longer than ``ceil(n / n_segments)`` (so that every segment has its own blocks)."""
    n_fft = 1 << max(10, int(np.ceil(np.log2(_BLOCK_OVER_LAGS * (2 * max_k + 1)))))
    seg = -(-n // n_segments)
    if seg + 2 * max_k <= n_fft:  # one block holds a whole segment
        return seg, sp_fft.next_fast_len(seg + 2 * max_k, real=True)
    return n_fft - 2 * max_k, n_fft


def _n_segments(n: int, max_k: int) -> int:
    """Segments of the overlap for the standard error: at most :data:`MAX_SEGMENTS`, each at least
    ``4 max_k`` samples (4 x the largest lag searched); 1 when fewer than :data:`MIN_SEGMENTS` fit."""
    k = min(MAX_SEGMENTS, n // max(1, 4 * max_k))
    return k if k >= MIN_SEGMENTS else 1


def _segment_of_blocks(n: int, m: int, n_segments: int) -> np.ndarray:
    """The segment of each block of ``m`` samples of a series of ``n``: block ``b`` of ``B`` in
    segment ``b * n_segments // B`` (consecutive, non-decreasing)."""
    n_blocks = -(-n // m)
    return np.arange(n_blocks) * n_segments // n_blocks


def _blocks(r: np.ndarray, s0: int, g: int, m: int, n_fft: int) -> np.ndarray:
    """``(g, n_fft)``: row ``j`` holds ``r[s0 + j m : s0 + (j + 1) m]`` then zeros (past the series'
    end too)."""
    s1 = min(r.size, s0 + g * m)
    out = np.zeros((g, n_fft))
    flat = np.zeros(g * m)
    flat[: s1 - s0] = r[s0:s1]
    out[:, :m] = flat.reshape(g, m)
    return out


def _correlation_spectrum(
    r_est: np.ndarray, r_ref: np.ndarray, max_k: int, m: int, n_fft: int, n_segments: int = 1
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``sum_b conj(F(est block b)) F(ref block b widened by max_k))`` (length ``n_fft // 2 + 1``),
    the same sum over the blocks of each of ``n_segments`` consecutive segments (block ``b`` of
    ``B`` belongs to segment ``b * n_segments // B``), shape ``(n_segments, n_fft // 2 + 1)``, and
    ``sum_b |F(est block b)|^2`` (:func:`_periodogram` of the estimate, for the null level).

    Its inverse FFT at ``j = 0 .. 2 max_k`` is ``sum_i r_est[i] r_ref[i - (max_k - j)]``: the linear
    correlation at lag ``max_k - j`` (blocks tile the estimate; each sees the reference ``max_k``
    samples beyond its ends, zeros outside the series, and ``i + j < n_fft`` so nothing wraps).
    """
    n = r_est.size
    segment_of = _segment_of_blocks(n, m, n_segments)
    n_blocks = segment_of.size
    per_batch = max(1, _BATCH_SAMPLES // n_fft)
    total = np.zeros(n_fft // 2 + 1, dtype=np.complex128)
    auto = np.zeros(n_fft // 2 + 1)
    per_segment = np.zeros((n_segments, n_fft // 2 + 1), dtype=np.complex128)
    for b0 in range(0, n_blocks, per_batch):
        g = min(per_batch, n_blocks - b0)
        s0 = b0 * m
        est = _blocks(r_est, s0, g, m, n_fft)
        ref = np.zeros((g - 1) * m + n_fft)  # the reference from s0 - max_k, zeros outside [0, n)
        lo, hi = max(0, s0 - max_k), min(n, s0 + g * m + max_k)
        ref[lo - (s0 - max_k) : hi - (s0 - max_k)] = r_ref[lo:hi]
        windows = sliding_window_view(ref, n_fft)[::m][:g]
        prod = np.conj(sp_fft.rfft(est, axis=1))
        auto += np.square(prod.real).sum(axis=0) + np.square(prod.imag).sum(axis=0)
        prod *= sp_fft.rfft(windows, axis=1)
        total += prod.sum(axis=0)
        if n_segments > 1:  # the batch's blocks are in segment order: sum each run of one segment
            seg = segment_of[b0 : b0 + g]
            starts = np.flatnonzero(np.r_[True, seg[1:] != seg[:-1]])
            per_segment[seg[starts]] += np.add.reduceat(prod, starts, axis=0)
    return total, per_segment, auto


def _peak(c: np.ndarray) -> tuple[int, float]:
    """Index of the maximum of ``c`` and the parabola's sub-sample offset through it and its
    neighbours (0 at an edge or where the parabola does not open downwards)."""
    k = int(np.argmax(c))
    frac = 0.0
    if 0 < k < c.size - 1:
        y0, y1, y2 = c[k - 1], c[k], c[k + 1]
        den = y0 - 2 * y1 + y2
        if den < 0:
            frac = float(0.5 * (y0 - y2) / den)
    return k, frac


def _lag_s(corr: np.ndarray, e_ref: np.ndarray, max_k: int, dt: float) -> float:
    """The refined lag [s] of the correlation ``corr`` (lags -max_k..max_k) normalised by the
    reference energy each lag pairs, ``e_ref`` (lags where it is 0 are never the peak)."""
    c = np.full(corr.size, -np.inf)
    np.divide(corr, np.sqrt(e_ref), out=c, where=e_ref > 0)
    k, frac = _peak(c)
    return (k - max_k + frac) * dt


@dataclass(frozen=True, eq=False)
class LatencyReference:
    """The reference side of :func:`estimate_latency` for several estimates: settings, the
    reference's median sample interval, the periodograms of its rates for the null level (always
    kept: ``n_fft // 2 + 1`` floats per axis), and -- while they fit in ``cache_bytes`` -- the
    reference's rates on the grid of the last overlap span (see the module docstring).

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

    def _on_grid(self, g: Grid) -> dict[str, dict]:
        """The cache of the grid ``g`` (emptied when the grid changes): ``rates``, ``periodogram``."""
        key = (g.t0_ns, g.dt_s, g.n)
        if self._cache.get("grid") != key:
            self._cache["grid"] = key
            self._cache["on_grid"] = {"rates": {}, "periodogram": {}}
        return self._cache["on_grid"]  # type: ignore[return-value]

    def periodogram(self, i: int, g: Grid, r_ref: np.ndarray, m: int, n_fft: int) -> np.ndarray:
        """:func:`_periodogram` of the reference's rate on ``g`` (axis ``i``; ``r_ref`` is that
        rate), cached per grid and blocking: ``n_fft // 2 + 1`` floats."""
        kept: dict[tuple[int, int, int], np.ndarray] = self._on_grid(g)["periodogram"]
        if (i, m, n_fft) not in kept:
            kept[(i, m, n_fft)] = _periodogram(r_ref, m, n_fft)
        return kept[(i, m, n_fft)]

    def rate(self, i: int, g: Grid) -> np.ndarray | None:
        """The reference's rate of axis ``i`` on ``g`` (:func:`rate_on_grid`), cached per grid."""
        rates: dict[int, np.ndarray | None] = self._on_grid(g)["rates"]
        if i in rates:
            return rates[i]
        r = rate_on_grid(self.reference, i, g)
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
    from qtrhlog.evaluate import score_kernel as kern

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
    n_samples = max(len(estimate.t_ns), len(reference.t_ns))
    if n > MAX_GRID_GROWTH * n_samples + 1024:  # a clock jump or a paused log: a grid of gaps
        return none(
            f"the overlap's {dt * 1e3:.3g} ms grid would hold {n} points for {n_samples} samples "
            "(gaps span more than the data)"
        )
    max_k = min(int(round(max_lag_s / dt)), n - 1)
    g = Grid(t0, dt, n, max_k)
    n_seg = _n_segments(n, max_k)
    m, n_fft = block_lengths(n, max_k, n_seg)
    n_seg = min(n_seg, -(-n // m))
    total = segments = None
    e_est = lag_products = 0.0
    e_ref = np.zeros((n_seg, 2 * max_k + 1))  # per segment and lag: the reference's energy it meets
    support = _segment_support(n, max_k, m, n_seg)
    axes: list[str] = []
    for i, name in enumerate(EULER_NAMES):
        r_ref = prepared.rate(i, g)
        # no reference on this axis, or it does not move (rate RMS < min_rms)
        if r_ref is None or np.sqrt(kern.plain_sum(r_ref, n, True) / n) < min_rms:
            continue
        r_est = rate_on_grid(estimate, i, g)
        if r_est is None:
            continue
        r_est[:max_k] = 0.0  # every lag sums the same samples, all of them with a reference
        r_est[n - max_k :] = 0.0
        c, c_seg, a_spec = _correlation_spectrum(r_est, r_ref, max_k, m, n_fft, n_seg)
        total = c if total is None else total + c
        segments = c_seg if segments is None else segments + c_seg
        e_est += float(np.dot(r_est, r_est))
        e_ref += _energy_by_lag(r_ref, support, max_k)
        lag_products += _lag_product_sum(a_spec, prepared.periodogram(i, g, r_ref, m, n_fft), n_fft)
        axes.append(name)
        del r_est, r_ref
    e_ref_all = e_ref.sum(axis=0)
    if total is None or e_est <= 0 or not np.all(e_ref_all > 0):
        return none(
            "the reference does not move enough to correlate (rate RMS below "
            f"{min_rms:g} rad/s on every axis)"
        )
    # corr[j] = sum_i r_est[i] r_ref[i - (max_k - j)] for j <= 2 max_k, so [2 max_k::-1] is lags
    # -max_k .. max_k; normalised by the energies each lag actually pairs (the correlation
    # coefficient: a pure delay gives exactly 1 at its lag, whatever the window; Cauchy-Schwarz)
    corr = sp_fft.irfft(total, n_fft)[2 * max_k :: -1]
    c = corr / np.sqrt(e_est * e_ref_all)
    k, frac = _peak(c)
    latency = float((k - max_k + frac) * dt)
    notes = []
    if k in (0, c.size - 1):
        notes.append(f"peak at the edge of the search range (+-{max_lag_s:g} s): the lag may be larger")
    # what two unrelated signals with these spectra exceed at some searched lag with 0.1 % probability
    null_level = _z_max(c.size) * float(np.sqrt(lag_products / (n * e_est * e_ref_all[k])))
    correlated = bool(c[k] > null_level)
    if not correlated:
        notes.append(
            f"peak correlation {c[k]:.3g} is below what unrelated signals reach ({null_level:.3g} at 99.9 %):"
            " the lag is not determined"
        )
    stderr = significant = None
    if n_seg >= MIN_SEGMENTS and segments is not None:
        # delete-one-segment jackknife of the whole-overlap lag
        corr_seg = sp_fft.irfft(segments, n_fft, axis=1)[:, 2 * max_k :: -1]
        lags = np.array([_lag_s(corr - corr_seg[s], e_ref_all - e_ref[s], max_k, dt) for s in range(n_seg)])
        stderr = float(np.sqrt((n_seg - 1) / n_seg * np.sum((lags - lags.mean()) ** 2)))
        significant = correlated and bool(abs(latency) > _t_975(n_seg - 1) * stderr)
        if correlated and not significant:
            notes.append(
                f"not significantly different from 0 at 95 % (standard error {stderr:.3g} s from "
                f"{n_seg} segments)"
            )
    return LatencyEstimate(
        latency_s=latency,
        peak_correlation=float(c[k]),
        compensated=False,
        method=METHOD,
        max_lag_s=max_lag_s,
        grid_dt_s=dt,
        axes=tuple(axes),
        note="; ".join(notes),
        stderr_s=stderr,
        segments=n_seg if stderr is not None else 0,
        significant=significant,
        null_correlation=null_level,
    )


def _periodogram(r: np.ndarray, m: int, n_fft: int) -> np.ndarray:
    """``sum_b |F(block b)|^2`` over blocks of ``m`` samples zero-padded to ``n_fft`` (the same
    blocks as the estimate's in :func:`_correlation_spectrum`): the spectrum of the sum of the
    blocks' autocorrelations."""
    n_blocks = -(-r.size // m)
    out = np.zeros(n_fft // 2 + 1)
    per_batch = max(1, _BATCH_SAMPLES // n_fft)
    for b0 in range(0, n_blocks, per_batch):
        spec = sp_fft.rfft(_blocks(r, b0 * m, min(per_batch, n_blocks - b0), m, n_fft), axis=1)
        out += np.square(spec.real).sum(axis=0) + np.square(spec.imag).sum(axis=0)
    return out


def _lag_product_sum(p_x: np.ndarray, p_y: np.ndarray, n_fft: int) -> float:
    """``sum_j A_x(j) A_y(j)`` over all lags of two autocorrelations given by their spectra
    ``p_x``, ``p_y`` (one-sided, length ``n_fft // 2 + 1``): Parseval, never negative."""
    w = np.full(p_x.size, 2.0)
    w[0] = 1.0
    if n_fft % 2 == 0:
        w[-1] = 1.0
    return float(np.dot(w * p_x, p_y)) / n_fft


def _z_max(n_lags: int) -> float:
    """The one-sided normal quantile a maximum over ``n_lags`` Gaussian correlations exceeds with
    probability at most 0.1 % (Bonferroni: ``1 - 0.001 / n_lags``; conservative for correlated lags)."""
    from scipy.stats import norm

    return float(norm.isf(0.001 / n_lags))


def _segment_support(n: int, max_k: int, m: int, n_seg: int) -> np.ndarray:
    """``(n_seg, 2)`` sample ranges ``[a, b)`` where each segment's estimate is non-zero: its blocks
    (:func:`_segment_of_blocks`) within ``[max_k, n - max_k)``."""
    first = np.searchsorted(_segment_of_blocks(n, m, n_seg), np.arange(n_seg + 1))
    edges = np.minimum(first * m, n)
    edges = np.clip(edges, max_k, n - max_k)
    return np.column_stack([edges[:-1], edges[1:]])


def _energy_by_lag(r_ref: np.ndarray, support: np.ndarray, max_k: int) -> np.ndarray:
    """``E[s, q] = sum_{i in support[s]} r_ref[i - (q - max_k)]^2``: the reference energy the
    estimate's segment ``s`` pairs at lag ``q - max_k`` (by a prefix sum of ``r_ref^2``)."""
    prefix = np.zeros(r_ref.size + 1)
    np.cumsum(np.square(r_ref), out=prefix[1:])
    lags = np.arange(-max_k, max_k + 1)
    return prefix[support[:, 1:2] - lags] - prefix[support[:, 0:1] - lags]


def _t_975(dof: int) -> float:
    """Student's t two-sided 95 % quantile with ``dof`` degrees of freedom."""
    from scipy.stats import t

    return float(t.ppf(0.975, dof))
