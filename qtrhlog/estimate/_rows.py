"""Compiled helpers on rows of ``R_WB`` shared by the estimator kernels.

Rows, not columns: the thesis's filters (sections 4.2-4.3) track rows of ``R = R_WB``. Row 3,
``rho3 = [r31, r32, r33]``, is gravity's direction in the body frame (at rest
``acc = g * rho3``, eq. 4.2 with the sign corrected per ERRATA "Frames and sensors"); row 2,
``rho2 = [r21, r22, r23]``, is world Y (magnetic north, ERRATA: the field is along world **Y**) in
the body frame. Every row obeys ``d rho / dt = rho x omega`` (eq. 4.11, ``R' = R omega^``), with
the discrete form ``rho(k) = rho(k-1) + rho(k-1) x omega(k) dt`` (eq. 4.15, corrected: ERRATA puts
``dt`` inside the bracket).

Angles (eq. 2.9): ``pitch = asin(-r31)``, ``roll = atan2(r32, r33)``, ``yaw = atan2(r21, r11)`` with
``r11 = r22 r33 - r23 r32`` (row 1 = row 2 x row 3; the corrected eq. 4.7 of ERRATA).

All functions here are ``numba.njit(cache=True)`` and operate on length-3 float64 arrays.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

NJIT = {"cache": True, "fastmath": False, "error_model": "numpy"}


@nb.njit(**NJIT)
def finite3(v: np.ndarray) -> bool:
    return math.isfinite(v[0]) and math.isfinite(v[1]) and math.isfinite(v[2])


@nb.njit(**NJIT)
def mag_row(mag: np.ndarray, rho3: np.ndarray, out: np.ndarray) -> bool:
    """The measured second row of ``R``: the magnetometer's horizontal direction in the body frame.

    ERRATA (eqs. 4.5-4.6, corrected): with the field along world Y, ``mag/|m| = [r21, r22, r23]``.
    A real field also dips toward the ground; its component along gravity's row ``rho3`` carries no
    heading, so it is removed first (tilt compensation): ``h = m - (m . rho3) rho3``, ``out = h/|h|``.
    For a horizontal field this equals ``mag/|m|`` exactly. World Y is then *magnetic* north (no
    declination is applied). Returns False (``out`` untouched) when ``mag`` is not finite or has
    no horizontal component.
    """
    if not finite3(mag):
        return False
    d = mag[0] * rho3[0] + mag[1] * rho3[1] + mag[2] * rho3[2]
    h0 = mag[0] - d * rho3[0]
    h1 = mag[1] - d * rho3[1]
    h2 = mag[2] - d * rho3[2]
    n = math.sqrt(h0 * h0 + h1 * h1 + h2 * h2)
    if not n > 0.0:
        return False
    out[0] = h0 / n
    out[1] = h1 / n
    out[2] = h2 / n
    return True


@nb.njit(**NJIT)
def roll_pitch(rho3: np.ndarray) -> tuple[float, float]:
    """``roll = atan2(r32, r33)``, ``pitch = asin(-r31)`` (eq. 2.9), with ``r31`` clipped to [-1, 1]."""
    s = -rho3[0]
    if s > 1.0:
        s = 1.0
    elif s < -1.0:
        s = -1.0
    return math.atan2(rho3[1], rho3[2]), math.asin(s)


@nb.njit(**NJIT)
def yaw_from_rows(r21: float, r22: float, r23: float, rho3: np.ndarray) -> float:
    """``yaw = atan2(r21, r11)`` with ``r11 = r22 r33 - r23 r32`` (eq. 4.7 corrected per ERRATA)."""
    r11 = r22 * rho3[2] - r23 * rho3[1]
    return math.atan2(r21, r11)


@nb.njit(**NJIT)
def accel_ok(acc: np.ndarray, g: float, gate_m_s2: float) -> bool:
    """Acceleration rejection: False when ``| |acc| - g | > gate_m_s2`` (``gate_m_s2 <= 0``: off).

    ``acc`` is in m/s^2. A non-finite ``acc`` is never used.
    """
    if not finite3(acc):
        return False
    if gate_m_s2 <= 0.0:
        return True
    n = math.sqrt(acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2])
    return abs(n - g) <= gate_m_s2
