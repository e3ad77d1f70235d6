"""The thermopile levelling mechanism of thesis section 4.1 (figs. 4.2-4.4)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import lfilter

from qtrhlog.errors import UsageError
from qtrhlog.sim.sensors.noise import sample_interval_s
from qtrhlog.sim.sensors.params import ThermopileParams


def servo_lag(t_s: ArrayLike, x: ArrayLike, time_constant_s: float) -> NDArray[np.float64]:
    """First-order lag ``τ·ẏ + y = x`` along axis 0, discretised exactly for a zero-order-held input.

    ``y[k] = p·y[k−1] + (1 − p)·x[k−1]`` with ``p = e^{−Δt/τ}`` (the ZOH-equivalent of ``1/(τs+1)``,
    as :func:`scipy.signal.cont2discrete` gives it), run by :func:`scipy.signal.lfilter`. The lag
    starts settled, ``y[0] = x[0]``. A step at sample ``k0`` gives ``y[k0 + m] = 1 − e^{−mΔt/τ}``
    exactly, i.e. 63.2 % at ``t = τ``. ``τ = 0`` returns ``x`` unchanged.
    """
    u = np.asarray(x, dtype=np.float64)
    if time_constant_s <= 0:
        return u.copy()
    dt = sample_interval_s(t_s)
    p = math.exp(-dt / time_constant_s)
    zi = u[:1] * 1.0  # y[0] = b0·x[0] + z[0] = x[0]; then z stays at the settled value
    y, _ = lfilter([0.0, 1.0 - p], [1.0, -p], u, axis=0, zi=zi)
    return y


def measure_thermopile(
    t_s: ArrayLike, euler_rad: ArrayLike, params: ThermopileParams, rng: np.random.Generator
) -> NDArray[np.float64]:
    """Roll and pitch from the thermopile servos; ``(n, 3)`` with yaw NaN (not measured).

    Section 4.1: a servo keeps each thermopile pair horizontal, using the pair's differential
    output as its position feedback, so the servo arm angle relative to the body is the body's
    angle to the horizon. Modelled as a nested gimbal (outer roll about ``x_B``, inner pitch),
    which reads ZYX Euler roll and pitch exactly (two independent servos on the body would read
    ``atan2(−r31, r33)`` for pitch instead, equal to pitch at zero roll). The closed servo loop is a
    first-order lag (:func:`servo_lag`, ``time_constant_s``), the read-out adds white noise
    (``noise_std_rad``) and the arm stops at ``±travel_rad``. The output is independent of
    vibration and acceleration by construction (the levelling reference is the sky/ground
    temperature gradient, not gravity), which is the mechanism's point.
    """
    t = np.asarray(t_s, dtype=np.float64)
    e = np.asarray(euler_rad, dtype=np.float64)
    if e.shape != (t.size, 3):
        raise UsageError(f"measure_thermopile: euler_rad must have shape ({t.size}, 3), got {e.shape}")
    ang = servo_lag(t, e[:, :2], params.time_constant_s)
    if params.noise_std_rad > 0:
        ang = ang + params.noise_std_rad * rng.standard_normal(ang.shape)
    out = np.full((t.size, 3), np.nan)
    out[:, :2] = np.clip(ang, -params.travel_rad, params.travel_rad)
    return out
