"""``gyro``: gyro integration of ``R' = R omega^`` (eq. 4.11) in the discrete form of ERRATA,
``R(k) = R(k-1) (I3 + omega^(k) dt)`` (eq. 4.15 corrected: ``dt`` inside the bracket), followed by
re-orthonormalisation.

Re-orthonormalisation: after each step ``R^T R = I + O((|omega| dt)^2)``; one Newton-Schulz step
of the polar decomposition, ``R <- R (3 I - R^T R) / 2``, maps an error ``e`` to ``O(e^2)``, so the
matrix stays orthonormal to rounding (it converges to the nearest rotation matrix, the same target
as :func:`qtrhlog.conventions.orthonormalise`, without an SVD per sample).

Initial attitude (documented choice): roll and pitch from the mean of the first ``init_samples``
valid accelerometer samples (eq. 4.3; the vehicle is assumed still there), yaw from the
magnetometer over the same samples when present, else 0. No bias is removed: the estimate drifts
with the gyro bias (eq. 4.12), which is the point of keeping it as a baseline.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from qtrhlog.estimate._rows import NJIT, finite3


@dataclass(frozen=True)
class GyroParams:
    """Parameters of ``gyro``.

    init_samples: number of valid samples averaged for the initial roll/pitch (and yaw) [-].
    """

    init_samples: int = 50


@nb.njit(**NJIT)
def gyro_kernel(
    t_s: np.ndarray, gyro: np.ndarray, acc: np.ndarray, R0: np.ndarray, k0: int, out_euler: np.ndarray
) -> None:
    """Integrate from ``R0`` (the attitude at sample ``k0``); NaN before ``k0``."""
    n = t_s.shape[0]
    R = R0.copy()
    Rn = np.empty((3, 3))
    M = np.empty((3, 3))
    t_last = t_s[k0]
    for k in range(n):
        if k < k0:
            out_euler[k, 0] = np.nan
            out_euler[k, 1] = np.nan
            out_euler[k, 2] = np.nan
            continue
        if k > k0 and finite3(gyro[k]) and finite3(acc[k]):
            dt = t_s[k] - t_last
            t_last = t_s[k]
            wx = gyro[k, 0] * dt
            wy = gyro[k, 1] * dt
            wz = gyro[k, 2] * dt
            # R (I + w^ dt), w^ = [[0,-wz,wy],[wz,0,-wx],[-wy,wx,0]]  (eq. 4.15 corrected)
            for i in range(3):
                a, b, c = R[i, 0], R[i, 1], R[i, 2]
                Rn[i, 0] = a + b * wz - c * wy
                Rn[i, 1] = b - a * wz + c * wx
                Rn[i, 2] = c + a * wy - b * wx
            # one Newton-Schulz step towards the polar factor: R <- R (3I - R^T R)/2
            for i in range(3):
                for j in range(3):
                    s = 0.0
                    for m in range(3):
                        s += Rn[m, i] * Rn[m, j]
                    M[i, j] = (3.0 if i == j else 0.0) - s
            for i in range(3):
                for j in range(3):
                    s = 0.0
                    for m in range(3):
                        s += Rn[i, m] * M[m, j]
                    R[i, j] = 0.5 * s
        r31 = min(1.0, max(-1.0, -R[2, 0]))
        out_euler[k, 0] = math.atan2(R[2, 1], R[2, 2])
        out_euler[k, 1] = math.asin(r31)
        out_euler[k, 2] = math.atan2(R[1, 0], R[0, 0])
