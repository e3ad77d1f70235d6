"""A small synthetic flight log for the report tests (a stand-in that needs no other stage).

Level and still for ``t_static_s`` (motors off), then the rotors spin up, vibration appears on the
accelerometer and the attitude swings sinusoidally. The IMU is consistent with the attitude:
gyro = body rate (from consecutive rotations) + bias + noise, accelerometer = specific force
``R_WBᵀ·(0, 0, g)`` (hover, no linear acceleration) + vibration + noise, optionally misaligned by a
fixed rotation. The reference attitude is the true Euler angles.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from qtrhlog.conventions import G_M_S2, ns_from_seconds
from qtrhlog.records import AttitudeStream, FlightLog, ImuStream, LogSource, MotorStream, TruthStream


def synthetic_log(
    rng: np.random.Generator,
    *,
    duration_s: float = 30.0,
    rate_hz: float = 200.0,
    t_static_s: float = 5.0,
    vib_hz: float = 60.0,
    misalignment_deg: tuple[float, float, float] = (1.0, -1.5, 0.0),
    with_reference: bool = True,
    with_motors: bool = True,
    with_truth: bool = False,
    name: str = "synthetic.mcap",
) -> FlightLog:
    n = int(duration_s * rate_hz)
    t_s = np.arange(n) / rate_hz
    flying = t_s >= t_static_s
    tf = np.where(flying, t_s - t_static_s, 0.0)
    ramp = np.clip(tf / 2.0, 0.0, 1.0)
    roll = np.radians(10.0) * ramp * np.sin(2 * np.pi * 0.3 * tf)
    pitch = np.radians(8.0) * ramp * np.sin(2 * np.pi * 0.2 * tf + 0.5)
    yaw = np.radians(20.0) * ramp * np.sin(2 * np.pi * 0.05 * tf)
    euler = np.column_stack([roll, pitch, yaw])
    R = Rotation.from_euler("ZYX", euler[:, ::-1])
    rel = (R[:-1].inv() * R[1:]).as_rotvec() * rate_hz
    omega = np.vstack([rel, rel[-1:]])
    bias = np.array([0.01, -0.02, 0.005])
    gyro = omega + bias + 0.002 * rng.standard_normal((n, 3))
    f_B = R.inv().apply(np.array([0.0, 0.0, G_M_S2]))
    vib = np.outer(flying * np.sin(2 * np.pi * vib_hz * t_s), [1.5, 1.0, 3.0])
    acc = f_B + vib + 0.05 * rng.standard_normal((n, 3))
    mis = Rotation.from_euler("xyz", misalignment_deg, degrees=True)
    acc = mis.apply(acc)
    t_ns = ns_from_seconds(t_s) + 1_000_000_000
    streams: dict = {}
    if with_reference:
        streams["reference"] = AttitudeStream(t_ns=t_ns[::4], euler_rad=euler[::4], source="synthetic truth")
    if with_motors:
        speed = np.where(flying, 400.0 * ramp + 100.0 * flying, 0.0)
        streams["motors"] = MotorStream(
            t_ns=t_ns[::10], rotor_speed_rad_s=np.repeat(speed[::10, None], 4, axis=1)
        )
    if with_truth:
        pos = np.column_stack([0.5 * np.sin(0.2 * t_s), 0.3 * np.cos(0.1 * t_s), np.ones(n)])
        streams["truth"] = TruthStream(
            t_ns=t_ns,
            position_W_m=pos,
            velocity_W_m_s=np.gradient(pos, axis=0) * rate_hz,
            quat_WB_xyzw=R.as_quat(),
            angular_velocity_B_rad_s=omega,
            gyro_bias_rad_s=np.tile(bias, (n, 1)),
        )
    return FlightLog(
        imu=ImuStream(t_ns=t_ns, gyro_rad_s=gyro, accel_m_s2=acc),
        metadata={
            "test.synthetic": {
                "scenario": "position" if with_truth else "synthetic",
                "seed": "7",
                "frame": "classic",
            }
        },
        source=LogSource(path=name, format="synthetic", sha256="0" * 64),
        **streams,
    )
