"""The simulated magnetometer: ``mag = R_WBᵀ·m_W + b_hi + n`` (eq. 4.4; field along Y per ERRATA)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtrhlog.errors import UsageError
from qtrhlog.sim.sensors.noise import quantise
from qtrhlog.sim.sensors.params import MagParams


def measure_mag(
    t_s: ArrayLike, R_WB: ArrayLike, params: MagParams, rng: np.random.Generator
) -> NDArray[np.float64]:
    """Body-frame magnetic field [T], ``(n, 3)``, for attitudes ``R_WB`` ``(n, 3, 3)`` at ``t_s``.

    ``mag = q(R_WBᵀ·m_W + hard_iron_T + n)`` with ``m_W = |m|·[0, cos(dip), −sin(dip)]`` in ENU
    (north = world +Y: eq. 4.5 corrected per ERRATA, which puts the field along Y, not X), ``n``
    white with per-sample σ ``noise_std_T`` and ``q`` rounding to ``lsb_T`` (if > 0). With
    ``dip = 0`` and no noise, ``mag/|m| = [r21, r22, r23]`` (eq. 4.6 corrected: no stray ``g``).
    ``t_s`` only fixes the sample count (the model is memoryless).
    """
    n = np.asarray(t_s).shape[0]
    R = np.asarray(R_WB, dtype=np.float64)
    if R.shape != (n, 3, 3):
        raise UsageError(f"measure_mag: R_WB must have shape ({n}, 3, 3), got {R.shape}")
    mag = np.einsum("nji,j->ni", R, params.field_W_T) + np.asarray(params.hard_iron_T)
    if params.noise_std_T > 0:
        mag += params.noise_std_T * rng.standard_normal((n, 3))
    return quantise(mag, params.lsb_T)
