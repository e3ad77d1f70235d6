"""Per-axis error statistics with angle wrapping.

Errors are ``wrap(estimate - reference)`` into [-pi, pi) (:func:`qtrhlog.conventions.wrap_angle_rad`)
so that 179 deg against -179 deg is a 2 deg error, not 358 deg. Statistics over the finite errors:
RMS, max |e|, the signed mean (the estimate's bias; a plain mean of wrapped errors, meaningful while
errors stay well inside +-pi), and the 95th percentile of |e| (linear interpolation, numpy's default).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from qtrhlog.conventions import wrap_angle_rad
from qtrhlog.records.evaluation import AxisMetrics


def angle_errors_rad(
    estimate_rad: NDArray[np.float64], reference_rad: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``wrap(estimate - reference)``; NaN where either is NaN."""
    return wrap_angle_rad(
        np.asarray(estimate_rad, dtype=np.float64) - np.asarray(reference_rad, dtype=np.float64)
    )


def axis_metrics(error: NDArray[np.float64], unit: str = "rad") -> AxisMetrics | None:
    """Statistics of the finite entries of ``error``; None when there are none (axis absent)."""
    e = np.asarray(error, dtype=np.float64)
    e = e[np.isfinite(e)]
    if e.size == 0:
        return None
    a = np.abs(e)
    return AxisMetrics(
        rms=float(np.sqrt(np.mean(e * e))),
        max_abs=float(a.max()),
        mean=float(e.mean()),
        p95=float(np.percentile(a, 95.0)),
        n=int(e.size),
        unit=unit,
    )
