"""Synthetic IMU data from known attitude trajectories (until the simulator exists).

Attitude: ZYX Euler angles as sums of sinusoids with analytic derivatives. Body rates from the
Euler rates (ZYX kinematics): ``p = roll' - yaw' sin(pitch)``, ``q = pitch' cos(roll) + yaw'
sin(roll) cos(pitch)``, ``r = -pitch' sin(roll) + yaw' cos(roll) cos(pitch)``, evaluated at the middle
of each sample interval (the estimators integrate ``omega(k)`` over ``(t(k-1), t(k)]``, so the
midpoint makes the discretisation error second order). Accelerometer: specific force with no
translation, ``acc = R^T [0, 0, g]`` (eq. 4.1 corrected). Magnetometer: ``mag = R^T m_W``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qtrhlog.conventions import G_M_S2, R_WB_from_euler, ns_from_seconds
from qtrhlog.estimate import inputs_from_arrays
from qtrhlog.records import FlightLog, ImuStream, MagStream

#: a horizontal field along world Y (north) plus a downward dip, as in mid latitudes [T]
FIELD_W_T = np.array([0.0, 20e-6, -40e-6])


@dataclass(frozen=True)
class Motion:
    """Amplitudes [rad], frequencies [Hz], phases [rad] and offsets [rad] for roll, pitch, yaw."""

    amp: tuple[float, float, float] = (0.2, 0.15, 0.5)
    f_hz: tuple[float, float, float] = (0.3, 0.2, 0.05)
    phase: tuple[float, float, float] = (0.0, 1.0, 2.0)
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def euler(self, t):
        a, f, ph, o = (np.asarray(x)[:, None] for x in (self.amp, self.f_hz, self.phase, self.offset))
        return (o + a * np.sin(2 * np.pi * f * t[None, :] + ph)).T

    def euler_rate(self, t):
        a, f, ph = (np.asarray(x)[:, None] for x in (self.amp, self.f_hz, self.phase))
        return (a * 2 * np.pi * f * np.cos(2 * np.pi * f * t[None, :] + ph)).T


STILL = Motion(amp=(0.0, 0.0, 0.0))


def body_rates(euler, euler_rate):
    r, p, _ = euler.T
    dr, dp, dy = euler_rate.T
    return np.stack(
        [
            dr - dy * np.sin(p),
            dp * np.cos(r) + dy * np.sin(r) * np.cos(p),
            -dp * np.sin(r) + dy * np.cos(r) * np.cos(p),
        ],
        axis=1,
    )


@dataclass(frozen=True)
class Synth:
    t_ns: np.ndarray
    gyro: np.ndarray
    acc: np.ndarray
    mag: np.ndarray | None
    euler_true: np.ndarray

    def inputs(self):
        return inputs_from_arrays(self.t_ns, self.gyro, self.acc, self.mag)

    def log(self):
        mag = None if self.mag is None else MagStream(t_ns=self.t_ns, mag_T=self.mag)
        return FlightLog(imu=ImuStream(t_ns=self.t_ns, gyro_rad_s=self.gyro, accel_m_s2=self.acc), mag=mag)


def synth(
    n: int,
    dt: float = 1e-3,
    motion: Motion = Motion(),
    *,
    rng: np.random.Generator | None = None,
    gyro_noise: float = 0.0,
    acc_noise: float = 0.0,
    mag_noise: float = 0.0,
    bias=(0.0, 0.0, 0.0),
    with_mag: bool = True,
    g: float = G_M_S2,
) -> Synth:
    """``n`` samples at ``dt``; noise standard deviations per sample (gyro rad/s, acc m/s^2, mag T)."""
    t = np.arange(n) * dt
    e = motion.euler(t)
    tm = t - dt / 2
    w = body_rates(motion.euler(tm), motion.euler_rate(tm))
    R = R_WB_from_euler(e[:, 0], e[:, 1], e[:, 2])
    acc = np.einsum("nji,j->ni", R, np.array([0.0, 0.0, g]))
    mag = np.einsum("nji,j->ni", R, FIELD_W_T) if with_mag else None
    gyro = w + np.asarray(bias)
    if rng is not None:
        gyro = gyro + gyro_noise * rng.standard_normal(gyro.shape)
        acc = acc + acc_noise * rng.standard_normal(acc.shape)
        if mag is not None:
            mag = mag + mag_noise * rng.standard_normal(mag.shape)
    return Synth(ns_from_seconds(t) + 10**9, gyro, acc, mag, e)
