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

Sign. ``latency_s > 0`` means the estimate lags: ``est(t) ~ ref(t - latency_s)``.

Decision: the latency is *reported only* by default. A filter's phase lag is part of its error
(a controller sees the lagged estimate), so hiding it would flatter slow filters;
``compensate_latency=True`` in :func:`qtrhlog.evaluate.evaluate` shifts the estimate before scoring
(e.g. to separate a logging-clock offset of the reference from the estimator's own error).

Not estimable (``latency_s = None``) when the reference barely moves (rate RMS below
``min_rate_rms_rad_s``) or the overlap is shorter than ``4 * max_lag_s``.

Scoring many estimates against one reference: :class:`LatencyReference` keeps the reference's side
(its rates on the grid, their spectra and energies) per overlap span, so it is computed once rather
than once per estimate; the results are the same floats as without it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy import fft as sp_fft

from qtrhlog.conventions import EULER_NAMES, NS_PER_S
from qtrhlog.records.evaluation import LatencyEstimate
from qtrhlog.records.flightlog import AttitudeStream, unwrap_angle_rad

METHOD = "cross-correlation of angular rates on a uniform grid, parabolic peak refinement"


@dataclass(frozen=True)
class _Grid:
    """The uniform grid of one overlap span: start [ns], step [s], samples, searched lags, FFT size."""

    t0_ns: int
    dt_s: float
    n: int
    max_k: int
    nfft: int

    @cached_property
    def t_s(self) -> np.ndarray:
        return np.arange(self.n, dtype=np.float64) * self.dt_s  # seconds from t0


def _rate_on_grid(
    s: AttitudeStream, i: int, g: _Grid, times: dict[str, np.ndarray] | None = None
) -> np.ndarray | None:
    """Axis ``i`` of ``s`` unwrapped, interpolated onto the grid, differentiated, mean removed.

    ``times`` keeps the stream's sample times on the grid's clock between the axes of one call
    (used when an axis is finite throughout).
    """
    v = s.euler_rad[:, i]
    ok = np.isfinite(v)
    if v.size >= 2 and ok.all():
        ts = None if times is None else times.get("all")
        if ts is None:
            ts = (s.t_ns - g.t0_ns).astype(np.float64) / NS_PER_S
            if times is not None:
                times["all"] = ts
    elif np.count_nonzero(ok) < 2:
        return None
    else:
        ts, v = (s.t_ns[ok] - g.t0_ns).astype(np.float64) / NS_PER_S, v[ok]
    r = np.gradient(np.interp(g.t_s, ts, unwrap_angle_rad(v)), g.dt_s)
    return r - r.mean()


@dataclass(frozen=True, eq=False)
class LatencyReference:
    """The reference side of :func:`estimate_latency`, computed once per overlap span and reused.

    Per axis: the spectrum ``rfft(r_ref, nfft)`` and energy ``sum r_ref^2`` of the reference rate,
    or None when the axis has no reference or it barely moves. Memory: one complex spectrum per
    axis per span (~16 bytes per grid sample per axis).
    """

    reference: AttitudeStream
    min_grid_dt_s: float = 1e-3
    min_rate_rms_rad_s: float = 1e-3
    _cache: dict[tuple[int, int, int], list[tuple[np.ndarray, float] | None]] = field(
        default_factory=dict, repr=False
    )

    def axes(self, g: _Grid) -> list[tuple[np.ndarray, float] | None]:
        key = (g.t0_ns, g.n, g.nfft)
        if key not in self._cache:
            out: list[tuple[np.ndarray, float] | None] = []
            times: dict[str, np.ndarray] = {}
            for i in range(len(EULER_NAMES)):
                r_ref = _rate_on_grid(self.reference, i, g, times)
                if r_ref is None or np.sqrt(np.mean(r_ref * r_ref)) < self.min_rate_rms_rad_s:
                    out.append(None)
                    continue
                out.append((np.conj(sp_fft.rfft(r_ref, g.nfft)), float(np.dot(r_ref, r_ref))))
            self._cache[key] = out
        return self._cache[key]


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
    if prepared is None:
        prepared = LatencyReference(reference, min_grid_dt_s, min_rate_rms_rad_s)
    elif prepared.reference is not reference:
        raise ValueError("prepared is a LatencyReference of another reference stream")
    t0 = max(int(estimate.t_ns[0]), int(reference.t_ns[0]))
    t1 = min(int(estimate.t_ns[-1]), int(reference.t_ns[-1]))
    dt_ref = float(np.median(np.diff(reference.t_ns))) / NS_PER_S if len(reference) > 1 else np.nan
    dt = max(dt_ref, prepared.min_grid_dt_s) if np.isfinite(dt_ref) else prepared.min_grid_dt_s
    min_rms = prepared.min_rate_rms_rad_s

    def none(note: str, axes: tuple[str, ...] = ()) -> LatencyEstimate:
        return LatencyEstimate(None, None, False, METHOD, max_lag_s, dt, axes, note)

    span_s = (t1 - t0) / NS_PER_S
    if span_s < 4 * max_lag_s:
        return none(f"overlap {span_s:.3g} s is shorter than 4 x max lag ({4 * max_lag_s:g} s)")
    n = int(span_s / dt) + 1
    max_k = min(int(round(max_lag_s / dt)), n - 1)
    # Only lags |k| <= max_k are searched: a circular correlation over nfft >= n + max_k zero-padded
    # samples equals the linear one there, and the axes are summed before the one inverse FFT.
    g = _Grid(t0, dt, n, max_k, sp_fft.next_fast_len(n + max_k, real=True))
    total = None
    e_est = e_ref = 0.0
    axes: list[str] = []
    times: dict[str, np.ndarray] = {}
    for i, (name, ref_side) in enumerate(zip(EULER_NAMES, prepared.axes(g), strict=True)):
        if ref_side is None:  # no reference on this axis, or it does not move (rate RMS < min_rms)
            continue
        r_est = _rate_on_grid(estimate, i, g, times)
        if r_est is None:
            continue
        c = sp_fft.rfft(r_est, g.nfft) * ref_side[0]
        total = c if total is None else total + c
        e_est += float(np.dot(r_est, r_est))
        e_ref += ref_side[1]
        axes.append(name)
    if total is None or e_est <= 0 or e_ref <= 0:
        return none(
            "the reference does not move enough to correlate (rate RMS below "
            f"{min_rms:g} rad/s on every axis)"
        )
    nfft = g.nfft
    circ = sp_fft.irfft(total, nfft)  # circ[k] = sum_j r_est[j] r_ref[j - k] (k mod nfft)
    c = np.concatenate([circ[nfft - max_k :], circ[: max_k + 1]]) / np.sqrt(e_est * e_ref)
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
