"""The potentiometer rig of thesis section 7.1: the joystick's roll and pitch read by an ADC."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtrhlog.errors import UsageError
from qtrhlog.sim.sensors.params import PotentiometerParams


def measure_potentiometers(
    t_s: ArrayLike, euler_rad: ArrayLike, params: PotentiometerParams, rng: np.random.Generator
) -> NDArray[np.float64]:
    """Roll and pitch as the rig's potentiometers read them; ``(n, 3)`` with yaw NaN (not measured).

    The joystick is a two-axis gimbal (outer roll, inner pitch), so its potentiometers read the
    ZYX Euler roll and pitch of the sensor board directly (section 7.1: "a direct and accurate
    measurement"). Each reading is ``lsb·clip(round((θ + n)/lsb), −2^(b−1), 2^(b−1) − 1)`` with
    ``lsb = span_rad/2^adc_bits`` (mid-tread: 0 rad is a code) and ``n`` white with σ
    ``noise_std_rad``. ``t_s`` only fixes the sample count.
    """
    n = np.asarray(t_s).shape[0]
    e = np.asarray(euler_rad, dtype=np.float64)
    if e.shape != (n, 3):
        raise UsageError(f"measure_potentiometers: euler_rad must have shape ({n}, 3), got {e.shape}")
    ang = e[:, :2].copy()
    if params.noise_std_rad > 0:
        ang += params.noise_std_rad * rng.standard_normal((n, 2))
    half = 2 ** (params.adc_bits - 1)
    code = np.clip(np.rint(ang / params.lsb_rad), -half, half - 1)
    out = np.full((n, 3), np.nan)
    out[:, :2] = code * params.lsb_rad
    return out
