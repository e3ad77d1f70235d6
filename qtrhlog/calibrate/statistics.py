"""Sample statistics of a static window: means, noise floors, and honest standard errors.

White-noise assumption: for ``N`` independent samples of standard deviation ``sigma`` the mean has
standard error ``sigma / sqrt(N)``. Vibration (motors idling, a running vibrator) or sensor
filtering makes consecutive samples correlated, and then ``sigma / sqrt(N)`` is too small. The
*batch-means* estimate guards against that: split the window into ``B`` contiguous batches, and the
scatter of the batch means gives ``std(batch means) / sqrt(B)``, which stays consistent whenever the
batches are longer than the correlation time. With ``B = 10`` batches that estimate itself scatters
by about ``1/sqrt(2(B-1))`` ~ 24 % relative, so it is reported next to the white-noise figure and
verdicts use the larger of the two (conservative).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

#: number of batches for the batch-means standard error
N_BATCHES = 10
#: fewest samples per batch for the batch-means estimate to be attempted
MIN_BATCH_SAMPLES = 20


@dataclass(frozen=True)
class ChannelStats:
    """Per-axis statistics of an (N, 3) signal over a static window."""

    n: int
    mean: NDArray[np.float64]
    std: NDArray[np.float64]
    stderr_white: NDArray[np.float64]
    stderr_batch: NDArray[np.float64]

    @property
    def stderr(self) -> NDArray[np.float64]:
        """The larger of the white-noise and batch-means standard errors (NaN-aware)."""
        return np.fmax(self.stderr_white, self.stderr_batch)


def channel_stats(x: NDArray[np.float64]) -> ChannelStats:
    """Mean, std (ddof = 1), white-noise and batch-means standard errors per column of ``x``."""
    x = np.asarray(x, dtype=np.float64)
    n = int(x.shape[0])
    mean = x.mean(axis=0)
    std = x.std(axis=0, ddof=1) if n > 1 else np.full(x.shape[1], np.nan)
    stderr_white = std / np.sqrt(n)
    stderr_batch = np.full(x.shape[1], np.nan)
    if n >= N_BATCHES * MIN_BATCH_SAMPLES:
        m = n // N_BATCHES
        batch_means = x[: m * N_BATCHES].reshape(N_BATCHES, m, -1).mean(axis=1)
        stderr_batch = batch_means.std(axis=0, ddof=1) / np.sqrt(N_BATCHES)
    return ChannelStats(n, mean, std, stderr_white, stderr_batch)
