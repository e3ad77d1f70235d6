"""Time association of an estimate with a reference.

The estimate (on IMU timestamps, usually the faster stream) is interpolated linearly onto the
reference's timestamps with :func:`qtrhlog.records.interpolate_onto` (angles unwrapped before and
wrapped after, so yaw does not sweep through zero at a +-pi crossing). Reference samples outside
the estimate's time span, or NaN in either, drop out of the statistics. Interpolating the faster
stream onto the slower one keeps every reference sample as measured and adds no reference error.

An optional ``shift_ns`` evaluates the estimate at ``t_ref + shift_ns``: with the estimated latency
``L`` (estimate lags the reference), ``shift_ns = L`` compensates it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from qtrhlog.records.flightlog import AttitudeStream, interpolate_onto


def estimate_on_reference(
    estimate: AttitudeStream, reference: AttitudeStream, shift_ns: int = 0
) -> NDArray[np.float64]:
    """The estimate's Euler angles (n_ref, 3) at the reference timestamps (+ ``shift_ns``)."""
    t = reference.t_ns + np.int64(shift_ns)
    return np.column_stack(
        [interpolate_onto(t, estimate.t_ns, estimate.euler_rad[:, i], angular=True) for i in range(3)]
    )
