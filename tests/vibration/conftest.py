"""Synthetic FlightLogs for the vibration tests (numpy only, seeded)."""

from __future__ import annotations

import numpy as np
import pytest

from qtrhlog.records import FlightLog, ImuStream, MotorStream


def _synthetic_log(
    rng: np.random.Generator,
    *,
    fs_hz: float = 1000.0,
    duration_s: float = 20.0,
    rotor_hz=lambda t: 60.0 + 0.0 * t,
    accel_amp=(2.0, 2.0, 4.0),
    noise_m_s2: float = 0.2,
    motors: bool = True,
    rotor_speed_logged: bool = True,
    metadata=None,
) -> FlightLog:
    """Hover-like IMU: gravity on +z plus a tone at the rotor frequency (phase-continuous) and noise."""
    n = int(round(duration_s * fs_hz))
    t = np.arange(n) / fs_hz
    f_rot = rotor_hz(t)
    phase = 2 * np.pi * np.cumsum(f_rot) / fs_hz
    acc = np.zeros((n, 3))
    acc[:, 2] = 9.81
    acc += np.outer(np.sin(phase), accel_amp) + rng.normal(0.0, noise_m_s2, (n, 3))
    gyr = np.outer(np.sin(phase), [0.02, 0.02, 0.01]) + rng.normal(0.0, 0.002, (n, 3))
    t_ns = np.rint(t * 1e9).astype(np.int64)
    mot = None
    if motors:
        k = 10
        speed = np.tile((2 * np.pi * f_rot[::k])[:, None], (1, 4))
        effort = np.tile((0.3 + 0.004 * f_rot[::k])[:, None], (1, 4))
        if not rotor_speed_logged:
            speed = np.full_like(speed, np.nan)
        mot = MotorStream(t_ns[::k], speed, effort, "1" if not rotor_speed_logged else "N")
    return FlightLog(imu=ImuStream(t_ns, gyr, acc), motors=mot, metadata=metadata or {})


@pytest.fixture()
def synthetic_log():
    """The factory :func:`_synthetic_log` (call it with a Generator and options)."""
    return _synthetic_log
