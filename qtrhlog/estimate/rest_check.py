"""The EKFs' model-free divergence test: at rest, the tilt must agree with the accelerometer.

At rest the accelerometer measures gravity's direction in the body frame directly (eq. 4.2), so an
estimate whose gravity row ``rho3`` points elsewhere there has lost its tilt, whatever its own
covariance says. The innovation monitor cannot see that when the filter has stopped listening to
the accelerometer (a very large accelerometer noise density, e.g. one tuned on other logs: its NIS
is then small, not large), nor can the bias bound when the bias that bent the tilt stays below
any physical bias. Measured on BROAD trial 09 with the parameters ``qtrhlog tune`` found on the
other five trials (accelerometer density 12.8 m/s^2/sqrt(Hz)): ekf7 ends 33.9 deg off in
inclination with no alarm; at its second rest the tilt is tens of degrees from the
accelerometer's.

The test: for every rest period (:mod:`.robust`'s rest detection), over its second half (the
filter has had at least ``rest_min_s`` at rest to converge; ~1.5 s against its ~2 s time constant
at the default densities: a 10 deg error decays to ~2 deg), the angle between the estimate's mean
gravity direction and the accelerometer's mean direction. Above :data:`REST_TILT_MAX_DEG` the
estimate has diverged there. The bound: a calibrated accelerometer at rest gives gravity's
direction to its misalignment and bias, ~1 deg for MEMS parts (a bias of 0.1 m/s^2 is 0.6 deg),
and a healthy EKF is within a fraction of its tilt time constant's decay of it; 5 deg is far from
both, and far below what a lost tilt shows (tens of degrees). Measured with the default parameters
on the 15 logs at hand (BROAD's six trials, the four bundled simulations and tiny-static, the PX4,
ArduPilot and vendor-CSV logs of the shared data): the largest rest error of ekf7, ekf9 and their
smoothers is 1.7 deg (ekf7-rts next to BROAD 31's magnet), most are below 0.3 deg.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

#: at rest, an estimate's gravity direction this far from the accelerometer's has diverged [deg]
REST_TILT_MAX_DEG = 5.0


def rest_periods(at_rest: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """The runs of ``True`` in ``at_rest`` as ``(first, end)`` sample indices (end exclusive)."""
    flag = np.concatenate([[0], np.asarray(at_rest, dtype=np.int8), [0]])
    edges = np.flatnonzero(np.diff(flag))
    return [(int(a), int(b)) for a, b in zip(edges[0::2], edges[1::2], strict=True)]


def rest_tilt_error_deg(
    euler_rad: NDArray[np.float64], accel_m_s2: NDArray[np.float64], first: int, end: int
) -> float:
    """The angle [deg] between the estimate's mean gravity row (the third row of ``R_WB``, eq. 2.8)
    and the accelerometer's mean direction over the second half of the rest ``[first, end)``; NaN
    when either is not finite there."""
    h = first + (end - first) // 2
    e = euler_rad[h:end]
    ok = np.all(np.isfinite(e), axis=1) & np.all(np.isfinite(accel_m_s2[h:end]), axis=1)
    if not ok.any():
        return math.nan
    r, pitch = e[ok, 0], e[ok, 1]  # gravity's row: R_WB's third row (eq. 2.8), yaw-free
    cp = np.cos(pitch)
    up = np.array([-np.sin(pitch).mean(), (np.sin(r) * cp).mean(), (np.cos(r) * cp).mean()])
    acc = accel_m_s2[h:end][ok].mean(axis=0)
    cross = float(np.linalg.norm(np.cross(up, acc)))
    return math.degrees(math.atan2(cross, float(np.dot(up, acc))))


def rest_tilt_divergence(
    t_s: NDArray[np.float64],
    euler_rad: NDArray[np.float64],
    accel_m_s2: NDArray[np.float64],
    at_rest: NDArray[np.bool_],
    max_deg: float = REST_TILT_MAX_DEG,
) -> tuple[float, float, int] | None:
    """The first rest whose tilt error (:func:`rest_tilt_error_deg`) exceeds ``max_deg``: ``(its
    start [s], the error [deg], how many rests exceed it)``; None when every rest agrees."""
    first_bad: tuple[float, float] | None = None
    n_bad = 0
    for a, b in rest_periods(at_rest):
        err = rest_tilt_error_deg(euler_rad, accel_m_s2, a, b)
        if err > max_deg:
            n_bad += 1
            if first_bad is None:
                first_bad = (float(t_s[a]), err)
    return None if first_bad is None else (first_bad[0], first_bad[1], n_bad)


def rest_tilt_note(found: tuple[float, float, int], max_deg: float = REST_TILT_MAX_DEG) -> str:
    """The estimate's note for :func:`rest_tilt_divergence`'s finding."""
    t, err, n = found
    more = f" ({n - 1} later rest(s) too)" if n > 1 else ""
    return (
        f"diverged at t = {t:.3f} s: at the rest from there the tilt is {err:.1f} deg from the "
        f"accelerometer's gravity direction (more than {max_deg:g} deg){more}; the estimate no longer "
        "follows the accelerometer (estimate continued)"
    )


def note_rest_divergence(
    t_s: NDArray[np.float64],
    euler_rad: NDArray[np.float64],
    accel_m_s2: NDArray[np.float64],
    at_rest: NDArray[np.bool_],
    notes: list[str],
    diverged_at_s: float | None,
) -> float | None:
    """:func:`rest_tilt_divergence` on an estimate: a rest whose tilt is off the accelerometer's
    adds its note to ``notes``; returns the estimate's ``diverged_at_s``, the earlier of the one
    given and that rest's start."""
    found = rest_tilt_divergence(t_s, euler_rad, accel_m_s2, at_rest)
    if found is None:
        return diverged_at_s
    notes.append(rest_tilt_note(found))
    return found[0] if diverged_at_s is None else min(diverged_at_s, found[0])
