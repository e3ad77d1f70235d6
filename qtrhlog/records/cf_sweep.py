"""The complementary filter's many-alpha sweep (``compare-alpha``), produced by
:func:`qtrhlog.estimate.run_cf_sweep` and scored by ``evaluate``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from qtrhlog.errors import InvalidStreamError


@dataclass(frozen=True, eq=False)
class CfSweep:
    """Roll and pitch of the corrected complementary filter for every alpha.

    ``alphas`` (m,); ``t_ns`` (k,) the output times (the IMU timestamps, or the times asked for);
    ``roll_rad``, ``pitch_rad`` (m, k); ``crossover_hz`` and ``time_constant_s`` (m,) for the nominal
    IMU interval ``dt_s``. Yaw is not part of the sweep (alpha acts on tilt against gravity).
    """

    alphas: NDArray[np.float64]
    t_ns: NDArray[np.int64]
    roll_rad: NDArray[np.float64]
    pitch_rad: NDArray[np.float64]
    crossover_hz: NDArray[np.float64]
    time_constant_s: NDArray[np.float64]
    dt_s: float
    params: dict[str, float | int | str | bool]

    def __post_init__(self) -> None:
        m, k = self.alphas.size, self.t_ns.size
        for name in ("roll_rad", "pitch_rad"):
            v = getattr(self, name)
            if v.shape != (m, k):
                raise InvalidStreamError(
                    f"{name} must have shape ({m}, {k}), got {v.shape}", stream="cf-sweep"
                )
        for name in ("alphas", "t_ns", "roll_rad", "pitch_rad", "crossover_hz", "time_constant_s"):
            getattr(self, name).flags.writeable = False
