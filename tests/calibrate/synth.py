"""Synthetic IMU logs with known injected errors (static window, misalignment, gyro bias, noise)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from qtrhlog.conventions import G_M_S2, ns_from_seconds
from qtrhlog.records import FlightLog, ImuStream, MotorStream


def synthetic_log(
    rng: np.random.Generator,
    *,
    fs_hz: float = 200.0,
    duration_s: float = 10.0,
    static_until_s: float = 4.0,
    R_mis: np.ndarray | None = None,
    gyro_bias_rad_s=(0.0, 0.0, 0.0),
    sigma_gyro_rad_s: float = 0.003,
    sigma_accel_m_s2: float = 0.02,
    motors_on_s: float | None = None,
    blip_at_s: float | None = None,
) -> FlightLog:
    """Level at rest until ``static_until_s``, then a roll/pitch manoeuvre (rates up to 1 rad/s).

    The accelerometer reads ``R_mis @ acc_true`` (acc_true = specific force of the level vehicle at
    rest; during the manoeuvre a rotated gravity plus 0.5 m/s^2 sway); the gyro reads
    ``omega + b + n``. ``motors_on_s`` adds a motor stream that leaves idle at that time;
    ``blip_at_s`` adds a 50 ms rate pulse (a bump on the bench).
    """
    n = int(round(duration_s * fs_hz))
    t = np.arange(n) / fs_hz
    omega = np.zeros((n, 3))
    moving = t >= static_until_s
    tm = t[moving] - static_until_s
    omega[moving, 0] = 1.0 * np.sin(2 * np.pi * 0.7 * tm)
    omega[moving, 1] = 0.6 * np.sin(2 * np.pi * 0.45 * tm + 0.3)
    if blip_at_s is not None:
        omega[(t >= blip_at_s) & (t < blip_at_s + 0.05), 1] += 0.5
    acc_true = np.tile([0.0, 0.0, G_M_S2], (n, 1))
    acc_true[moving, 0] += 0.5 * np.sin(2 * np.pi * 1.3 * tm)
    acc_true[moving, 1] += G_M_S2 * 0.2 * np.sin(2 * np.pi * 0.7 * tm)
    R = np.eye(3) if R_mis is None else np.asarray(R_mis)
    acc = acc_true @ R.T + rng.normal(0.0, sigma_accel_m_s2, (n, 3))
    gyro = omega + np.asarray(gyro_bias_rad_s) + rng.normal(0.0, sigma_gyro_rad_s, (n, 3))
    t_ns = ns_from_seconds(t)
    motors = None
    if motors_on_s is not None:
        tmot = np.arange(0.0, duration_s, 0.02)
        speed = np.where(tmot >= motors_on_s, 600.0, 0.0)[:, None] * np.ones((1, 4))
        motors = MotorStream(t_ns=ns_from_seconds(tmot), rotor_speed_rad_s=speed)
    return FlightLog(imu=ImuStream(t_ns=t_ns, gyro_rad_s=gyro, accel_m_s2=acc), motors=motors)


def random_tilt(rng: np.random.Generator, max_rad: float = 0.05) -> np.ndarray:
    """A misalignment with tilt and a rotation about z (the latter must come out unresolved)."""
    return Rotation.from_euler(
        "ZYX", [rng.uniform(-0.2, 0.2), *rng.uniform(-max_rad, max_rad, 2)]
    ).as_matrix()


def rest_then_flight_log(
    rng: np.random.Generator,
    *,
    fs_hz: float = 100.0,
    rest_s: float = 5.0,
    flight_s: float = 3595.0,
    sigma_gyro_rad_s: float = 0.003,
    sigma_accel_m_s2: float = 0.02,
    vib_gyro_rad_s: float = 0.08,
    vib_accel_m_s2: float = 1.5,
    motors: bool = False,
) -> FlightLog:
    """A long hover after a short rest: level and still for ``rest_s``, then ``flight_s`` of flight.

    Rest: white sensor noise only. Flight: the rotors add broadband vibration (white, std
    ``vib_*`` per axis, well above the rest noise and above ``StaticWindowParams.max_*_floor``)
    and a slow attitude wobble (0.2 rad/s at 0.3 Hz); the mean specific force stays ~g. With
    ``motors`` a rotor-speed stream at 50 Hz goes from 0 to 600 rad/s at ``rest_s``.
    """
    n_rest, n_fl = int(round(rest_s * fs_hz)), int(round(flight_s * fs_hz))
    n = n_rest + n_fl
    t = np.arange(n) / fs_hz
    gyro = rng.normal(0.0, sigma_gyro_rad_s, (n, 3))
    acc = rng.normal(0.0, sigma_accel_m_s2, (n, 3))
    acc[:, 2] += G_M_S2
    fl = slice(n_rest, n)
    gyro[fl] += rng.normal(0.0, vib_gyro_rad_s, (n_fl, 3))
    gyro[fl, 0] += 0.2 * np.sin(2 * np.pi * 0.3 * t[fl])
    acc[fl] += rng.normal(0.0, vib_accel_m_s2, (n_fl, 3))
    mot = None
    if motors:
        tm = np.arange(0.0, t[-1], 0.02)
        speed = np.where(tm >= rest_s, 600.0, 0.0)[:, None] * np.ones((1, 4))
        mot = MotorStream(t_ns=ns_from_seconds(tm), rotor_speed_rad_s=speed)
    return FlightLog(imu=ImuStream(t_ns=ns_from_seconds(t), gyro_rad_s=gyro, accel_m_s2=acc), motors=mot)
