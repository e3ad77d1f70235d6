"""Parameters and initial state of ``ekf7`` / ``ekf9`` (models in :mod:`.ekf_model`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from qtrhlog.conventions import G_M_S2
from qtrhlog.errors import UsageError


@dataclass(frozen=True)
class EkfParams:
    """Noise model and initial uncertainty of the EKFs (defaults in brackets).

    gyro_noise_rad_s_rthz: gyro white-noise density sigma_w [rad/s/sqrt(Hz)] [0.015; MEMS gyros are
        ~0.002, the default also covers vibration].
    gyro_bias_rw_rad_s_rts: bias random-walk density sigma_b [rad/s/sqrt(s)] [1e-4].
    accel_noise_g: standard deviation of each component of acc/g per sample [-] [0.1].
    mag_noise: standard deviation of each component of the unit magnetometer row per sample [-] [0.1].
    init_row_std: initial standard deviation of each row element [-] [0.05].
    init_bias_std_rad_s: initial standard deviation of each bias [rad/s] [0.02].
    g_m_s2 [9.81]; accel_gate_m_s2: acceleration rejection on ``| |acc| - g |``, 0 = off [0].
    max_cov_trace: divergence threshold on trace(P) [1e3]; init_samples (see :mod:`.inputs`) [50].
    """

    gyro_noise_rad_s_rthz: float = 0.015
    gyro_bias_rw_rad_s_rts: float = 1e-4
    accel_noise_g: float = 0.1
    mag_noise: float = 0.1
    init_row_std: float = 0.05
    init_bias_std_rad_s: float = 0.02
    g_m_s2: float = G_M_S2
    accel_gate_m_s2: float = 0.0
    max_cov_trace: float = 1e3
    init_samples: int = 50

    def __post_init__(self) -> None:
        if not (self.accel_noise_g > 0 and self.mag_noise > 0 and self.g_m_s2 > 0):
            raise UsageError("EKF noise standard deviations and g must be > 0")
        if self.gyro_noise_rad_s_rthz < 0 or self.gyro_bias_rw_rad_s_rts < 0:
            raise UsageError("EKF process-noise densities must be >= 0")

    def vector(self) -> NDArray[np.float64]:
        """The kernels' parameter vector (layout ``P_*`` in :mod:`.ekf_model`)."""
        return np.array(
            [
                self.g_m_s2,
                self.gyro_noise_rad_s_rthz,
                self.gyro_bias_rw_rad_s_rts,
                self.accel_noise_g,
                self.mag_noise,
                self.accel_gate_m_s2,
                self.max_cov_trace,
            ]
        )


def ekf7_initial(
    params: EkfParams, rho2: NDArray[np.float64], rho3: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``x0 = [r21, rho3, 0, 0, 0]`` and diagonal ``P0``."""
    x0 = np.concatenate([[rho2[0]], rho3, np.zeros(3)])
    P0 = np.diag([params.init_row_std**2] * 4 + [params.init_bias_std_rad_s**2] * 3)
    return x0, P0


def ekf9_initial(
    params: EkfParams, rho2: NDArray[np.float64], rho3: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``x0 = [rho2, rho3, 0, 0, 0]`` and diagonal ``P0``."""
    x0 = np.concatenate([rho2, rho3, np.zeros(3)])
    P0 = np.diag([params.init_row_std**2] * 6 + [params.init_bias_std_rad_s**2] * 3)
    return x0, P0


EKF7_STATE_NAMES = ("r21", "r31", "r32", "r33", "bias_x_rad_s", "bias_y_rad_s", "bias_z_rad_s")
EKF9_STATE_NAMES = ("r21", "r22", "r23", "r31", "r32", "r33", "bias_x_rad_s", "bias_y_rad_s", "bias_z_rad_s")
