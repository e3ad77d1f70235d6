"""The complementary filter for many alphas in one compiled pass (``compare-alpha``).

:func:`run_cf_sweep` runs the corrected filter of :mod:`.cf` (roll and pitch; yaw does not depend
on the tilt alpha) for every alpha with one loop over the samples and all alphas in the inner loop,
and returns a :class:`~qtrhlog.records.CfSweep`. The angles equal those of ``run_estimator("cf")``
for each alpha (tested).

Memory: the full-rate output is ``2 * 8 * m * n`` bytes (100 alphas on a 10-minute 1 kHz log:
0.96 GB). Pass ``t_out_ns`` (sorted; e.g. the reference's timestamps) to record only there: the
filter's rows at the IMU samples either side of each requested time are interpolated linearly
inside the kernel and the angles taken with scale-free forms of eq. 2.9
(``roll = atan2(r32, r33)``, ``pitch = atan2(-r31, hypot(r32, r33))``); NaN outside the IMU span.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from qtrhlog.errors import UsageError
from qtrhlog.estimate.cf import CfParams, cf_crossover_hz, cf_sweep_kernel, cf_time_constant_s
from qtrhlog.estimate.inputs import EstimatorInputs, initial_rows, inputs_from_log
from qtrhlog.estimate.registry import _params_record, make_params
from qtrhlog.records import CfSweep, FlightLog

#: alphas swept by default: 50 values from 0.9 to 0.999 (compare-alpha's default range)
DEFAULT_ALPHAS: tuple[float, ...] = tuple(float(a) for a in np.linspace(0.9, 0.999, 50))


def run_cf_sweep(
    log: FlightLog | EstimatorInputs,
    alphas: Sequence[float] | ArrayLike = DEFAULT_ALPHAS,
    params: Mapping[str, Any] | CfParams | None = None,
    *,
    t_out_ns: ArrayLike | None = None,
) -> CfSweep:
    """Roll/pitch of ``cf`` for every alpha; ``params`` as for ``cf`` (its ``alpha`` is ignored)."""
    a = np.ascontiguousarray(np.atleast_1d(np.asarray(alphas, dtype=np.float64)))
    if a.size == 0 or not np.all((a > 0) & (a < 1)):
        raise UsageError("alphas must be a non-empty list of values in (0, 1)")
    p = make_params(CfParams, params)
    inp = log if isinstance(log, EstimatorInputs) else inputs_from_log(log)
    _, rho3, k0 = initial_rows(inp, p.init_samples)
    t = inp.t_ns
    t_out = t if t_out_ns is None else np.asarray(t_out_ns, dtype=np.int64)
    i0 = np.clip(np.searchsorted(t, t_out, side="right") - 1, 0, inp.n - 2).astype(np.int64)
    w = (t_out - t[i0]).astype(np.float64) / (t[i0 + 1] - t[i0]).astype(np.float64)
    w[(t_out < t[0]) | (t_out > t[-1])] = np.nan
    if np.any(np.diff(i0) < 0):
        raise UsageError("t_out_ns must be sorted ascending")
    rows = np.empty((3, a.size, t_out.size))
    cf_sweep_kernel(
        inp.t_s, inp.gyro_rad_s, inp.accel_m_s2, a, p.g_m_s2, p.accel_gate_m_s2, rho3, k0, i0, w, rows
    )
    # scale-free forms of eq. 2.9 (the interpolated rows are not exactly unit)
    roll = np.arctan2(rows[1], rows[2])
    pitch = np.arctan2(-rows[0], np.hypot(rows[1], rows[2]))
    del rows
    dt = inp.nominal_dt_s()
    return CfSweep(
        alphas=a,
        t_ns=np.array(t_out),
        roll_rad=np.ascontiguousarray(roll),
        pitch_rad=np.ascontiguousarray(pitch),
        crossover_hz=np.asarray(cf_crossover_hz(a, dt)),
        time_constant_s=np.asarray(cf_time_constant_s(a, dt)),
        dt_s=dt,
        params={k: v for k, v in _params_record(p).items() if k not in ("alpha", "alpha_mag")},
    )


def alpha_sweep(log: FlightLog, alphas: Sequence[float] | ArrayLike = DEFAULT_ALPHAS) -> CfSweep:
    """:func:`run_cf_sweep` recorded on the log's reference timestamps when it has a reference."""
    t_out = None if log.reference is None else log.reference.t_ns
    return run_cf_sweep(log, alphas, t_out_ns=t_out)
