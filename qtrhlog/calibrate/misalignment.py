"""Accelerometer misalignment from one static pose: ``acc_corrected = R_correction @ acc`` (eq. 7.1).

Observability. At rest the accelerometer reads specific force ``g * [r31, r32, r33]`` (eq. 4.1,
corrected sign per ERRATA, and eq. 4.2). A misaligned sensor reads ``acc_meas = R_mis @ acc_true``.
One static pose gives one direction, the mean specific force, so only the rotation *between two
directions* is observable: two tilt angles. Rotation about the gravity axis leaves the reading
unchanged and is unobservable; it is reported as unresolved and left at zero (``R_correction`` is
the *minimal* rotation, with no component about the expected direction). The expected direction
needs an assumption:

* ``TiltReference.LEVEL`` (default, the thesis's situation: the vehicle stands level on the ground
  before take-off): expected ``+z_B``, i.e. ``[0, 0, 1]``. Any real tilt of the ground is then
  absorbed into the "misalignment".
* ``TiltReference.REFERENCE``: a reference attitude at rest is available (rig potentiometers,
  motion capture); expected ``[r31, r32, r33] = [-sin(pitch), cos(pitch) sin(roll),
  cos(pitch) cos(roll)]`` from the reference's mean roll/pitch over the window. This feeds the
  reference into the corrected data, so an evaluation against the same reference is no longer
  independent of it at rest; use it knowingly.

``R_correction`` comes from :meth:`scipy.spatial.transform.Rotation.align_vectors`, which for a
single pair of vectors returns the minimal rotation taking the measured unit mean ``u`` onto the
expected unit vector ``e`` (``e = R_correction @ u``).

Uncertainty. The mean specific force has standard error ``s_i`` per axis (white-noise or
batch-means, the larger; see :mod:`.statistics`); a perpendicular error ``d`` tilts the direction by
``d / |mean|``. The tilt standard error reported is ``sqrt(s_perp1^2 + s_perp2^2) / (sqrt(2) |mean|)``
-- the per-angle figure, taking the two axes perpendicular to ``u`` (for a near-level sensor, x and y).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation


class TiltReference(enum.StrEnum):
    """What the mean specific force at rest is expected to point along."""

    LEVEL = "level"
    REFERENCE = "reference"


@dataclass(frozen=True)
class Misalignment:
    R_correction: NDArray[np.float64]
    expected_direction: NDArray[np.float64]
    roll_rad: float
    pitch_rad: float
    stderr_rad: float
    rssd: float


def expected_direction_from_euler(roll_rad: float, pitch_rad: float) -> NDArray[np.float64]:
    """``[r31, r32, r33]`` of ``R_WB`` for the given roll and pitch (eq. 2.8; yaw drops out)."""
    return np.array(
        [
            -math.sin(pitch_rad),
            math.cos(pitch_rad) * math.sin(roll_rad),
            math.cos(pitch_rad) * math.cos(roll_rad),
        ]
    )


def tilt_of_direction(u: NDArray[np.float64]) -> tuple[float, float]:
    """Roll and pitch that eq. 4.3 reads from a unit specific-force direction: atan2(uy, uz), asin(-ux)."""
    return math.atan2(float(u[1]), float(u[2])), math.asin(max(-1.0, min(1.0, -float(u[0]))))


def estimate_misalignment(
    accel_mean_m_s2: NDArray[np.float64],
    accel_stderr_m_s2: NDArray[np.float64],
    expected_direction: NDArray[np.float64],
) -> Misalignment:
    """Minimal rotation (eq. 7.1) taking the measured mean direction onto ``expected_direction``."""
    m = np.asarray(accel_mean_m_s2, dtype=np.float64)
    e = np.asarray(expected_direction, dtype=np.float64)
    e = e / np.linalg.norm(e)
    norm = float(np.linalg.norm(m))
    u = m / norm
    rot, rssd = Rotation.align_vectors(e[None, :], u[None, :])
    R = rot.as_matrix()
    roll_u, pitch_u = tilt_of_direction(u)
    roll_e, pitch_e = tilt_of_direction(e)
    # per-axis stderr projected on the plane perpendicular to u
    S = np.diag(np.asarray(accel_stderr_m_s2, dtype=np.float64) ** 2)
    P = np.eye(3) - np.outer(u, u)
    perp_var = float(np.trace(P @ S @ P))
    stderr = math.sqrt(perp_var / 2.0) / norm if math.isfinite(perp_var) else math.nan
    return Misalignment(
        R_correction=R,
        expected_direction=e,
        roll_rad=roll_u - roll_e,
        pitch_rad=pitch_u - pitch_e,
        stderr_rad=stderr,
        rssd=float(rssd),
    )
