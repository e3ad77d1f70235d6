"""Zero-phase low-pass of the accelerometer in the almost-inertial frame: the smoother's offline
counterpart of the ``cf``'s ``acc_tau_s`` (:mod:`.cf_filter`).

Why. An accelerometer measures gravity plus the linear acceleration ``a_ext``. In a frame that
does not rotate with the body, ``a_ext`` is the derivative of a bounded velocity: it averages
out, gravity does not. So a low-pass in that frame removes translations and shocks from the
gravity measurement, while a low-pass in the body frame would smear every rotation (VQF's
central idea: D. Laidig, T. Seel, "VQF: Highly Accurate IMU Orientation Estimation with Bias
Estimation and Magnetic Disturbance Rejection", Information Fusion 91, 2023, section 3.2.1).

How. No world frame is built: the filter's state is a vector in the body frame, carried from one
sample to the next by the gyro as every body-frame image of a world-fixed vector moves,
``v' = v x omega`` (the rows' kinematics, eq. 4.11, exact per step: Rodrigues,
:func:`qtrhlog.kernels.so3.rot_row`), and then blended with the new sample by a first-order
low-pass of time constant ``tau`` (``v += dt/(tau + dt) (acc - v)``, the cf's form). That runs
forward over the log, and the same filter then runs backward over the forward output (each step
undone with ``-omega dt``). Forward-backward cancels the phase: in a non-rotating frame the
result is ``|H(f)| = 1 / (1 + (2 pi f tau)^2)`` with no lag, ``-3 dB`` at
``f = 0.644 / (2 pi tau)`` (0.051 Hz at ``tau`` = 2 s). A sample whose gyro or accelerometer is
not finite is skipped and comes out NaN (the estimators skip it too); the next finite one is
carried over the whole gap with its own rate, as the kernels integrate (:mod:`.inputs`). The forward
pass starts from the backward average of the first ``3 tau`` seconds rather than from the first
sample, so that sample's translation does not decay through the first seconds; the last seconds
are one-sided (the forward pass's average) and so less attenuated.

What it costs. Only relative rotations within about ``tau`` matter, so a gyro bias ``b`` bends
the output by about ``|b| tau`` (0.02 rad/s over 2 s: 2.3 deg): the smoother feeds it the gyro
minus its own first-pass bias estimate (smoothed, so good from the first sample), and so runs
twice. A disturbance that does not average out within ``tau`` (a sustained acceleration) is
spread over about ``tau`` on both sides instead of being a brief outlier. Measured
(bench/RESULTS.md, 2 s): BROAD's translation, tapping and magnet trials fall 13-28 %; on the
bundled simulations sim-hover falls from 0.38 to 0.13 deg and sim-position-qtrh rises from 0.05
to 0.21 deg (its 100 Hz accelerometer carries 3-4 m/s^2 of aliased rotor vibration; not analysed
further). That mix is why it is off by default (``RtsParams.acc_lowpass_s``).

A causal form for the filters (ekf7, ekf9: forward pass only, the gyro minus a first run's
causal bias) was tried and left out: BROAD's median fell from 1.27 to 0.44 deg for ekf9, but
without a rest its bias is learnt late and the low-pass inherits the error (a synthetic shaking
log without a rest: ekf7's tilt RMS 1.02 -> 1.39 deg), and the position simulations worsened
0.27 -> 0.6-0.7 deg.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from qtrhlog.errors import UsageError
from qtrhlog.estimate._rows import NJIT
from qtrhlog.kernels.jit import jit
from qtrhlog.kernels.so3 import rot_coeffs, rot_row


@jit(**NJIT)
def _sweep(
    t_s: np.ndarray,
    gyro: np.ndarray,
    idx: np.ndarray,
    src: np.ndarray,
    dst: np.ndarray,
    tau_s: float,
    j0: int,
    j1: int,
    v: tuple[float, float, float],
) -> tuple[float, float, float]:
    """One pass of the filter over the finite samples ``idx[j0] .. idx[j1]`` (forward when
    ``j1 > j0``, else backward), from the state ``v`` at ``idx[j0]``: each step carries the state
    by the gyro (forward from k to k': ``+omega(k') dt``; backward from k' to k: ``-omega(k') dt``,
    the same increment undone) and blends in ``src``. Writes the states into ``dst`` when it has
    rows (it may be ``src``: each row is read before it is written); returns the last state."""
    step = 1 if j1 >= j0 else -1
    write = dst.shape[0] > 0
    v0, v1, v2 = v
    if write:
        dst[idx[j0], 0], dst[idx[j0], 1], dst[idx[j0], 2] = v0, v1, v2
    j = j0
    while j != j1:
        k, kn = idx[j], idx[j + step]
        late = kn if step > 0 else k  # the later sample of the two: its rate spans the interval
        dt = abs(t_s[kn] - t_s[k])
        sg = float(step) * dt
        w0, w1, w2 = gyro[late, 0] * sg, gyro[late, 1] * sg, gyro[late, 2] * sg
        c0, c1, c2 = rot_coeffs(w0, w1, w2)
        v0, v1, v2 = rot_row(v0, v1, v2, w0, w1, w2, c0, c1, c2)
        b = dt / (tau_s + dt)
        v0 += b * (src[kn, 0] - v0)
        v1 += b * (src[kn, 1] - v1)
        v2 += b * (src[kn, 2] - v2)
        if write:
            dst[kn, 0], dst[kn, 1], dst[kn, 2] = v0, v1, v2
        j += step
    return v0, v1, v2


@jit(**NJIT)
def _forward_backward(
    t_s: np.ndarray, gyro: np.ndarray, acc: np.ndarray, tau_s: float, out: np.ndarray
) -> None:
    n = t_s.size
    valid = np.ones(n, dtype=np.bool_)
    for k in range(n):
        for j in range(3):
            if not (math.isfinite(gyro[k, j]) and math.isfinite(acc[k, j])):
                valid[k] = False
        if not valid[k]:
            out[k, 0] = out[k, 1] = out[k, 2] = math.nan
    idx = np.nonzero(valid)[0]
    m = idx.size
    if m == 0:
        return
    none = np.empty((0, 3))
    # the forward pass starts from the backward average of the first 3 tau (not from the first
    # sample, whose translation would decay through the first seconds)
    jm = 0
    while jm < m - 1 and t_s[idx[jm]] - t_s[idx[0]] < 3.0 * tau_s:
        jm += 1
    k = idx[jm]
    v = _sweep(t_s, gyro, idx, acc, none, tau_s, jm, 0, (acc[k, 0], acc[k, 1], acc[k, 2]))
    _sweep(t_s, gyro, idx, acc, out, tau_s, 0, m - 1, v)
    k = idx[m - 1]
    _sweep(t_s, gyro, idx, out, out, tau_s, m - 1, 0, (out[k, 0], out[k, 1], out[k, 2]))


def inertial_lowpass(
    t_s: NDArray[np.float64], gyro_rad_s: NDArray[np.float64], accel_m_s2: NDArray[np.float64], tau_s: float
) -> NDArray[np.float64]:
    """The accelerometer (n, 3) [m/s^2, body frame] low-passed forward and backward with time
    constant ``tau_s`` [s] in the frame the gyro ``gyro_rad_s`` (n, 3) [rad/s, bias removed]
    carries (module docstring); NaN where a gyro or accelerometer sample is not finite."""
    if not (math.isfinite(tau_s) and tau_s > 0.0):
        raise UsageError(f"the accelerometer low-pass needs a time constant > 0 s, not {tau_s}")
    out = np.empty((int(np.asarray(t_s).size), 3))
    _forward_backward(
        np.ascontiguousarray(t_s, dtype=np.float64),
        np.ascontiguousarray(gyro_rad_s, dtype=np.float64),
        np.ascontiguousarray(accel_m_s2, dtype=np.float64),
        float(tau_s),
        out,
    )
    return out
