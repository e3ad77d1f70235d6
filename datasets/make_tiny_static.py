"""Make the bundled ``tiny-static`` log: 10 s of a level, motionless IMU, as CSV and MCAP.

A stand-in for a real pre-take-off segment, small enough to ship (< 1 MB) and fully known:

- IMU at 100 Hz, body frame FLU: gyro = bias ``[2, -1, 1.5] mrad/s`` + white noise (sigma 5 mrad/s);
  accelerometer = specific force ``(0, 0, +9.81) m/s^2`` (level at rest, :data:`G_M_S2`) + white
  noise (sigma 0.05 m/s^2).
- Magnetometer at 20 Hz: ``[20, 0, -40] uT`` (a northern-hemisphere field, x forward facing north,
  z up) + noise (sigma 0.3 uT).
- Reference attitude at 50 Hz (``source "potentiometers (synthetic)"``): roll = pitch = 0 + noise
  (sigma 1 mrad), yaw not measured (NaN).

Values are rounded to 1e-6 of their unit (like a sensor's finite resolution) to keep files small.
The seed and every parameter are written into the log's metadata. Run from the repository root:

    python datasets/make_tiny_static.py

It writes ``datasets/tiny-static.csv`` and, when the MCAP writer is available,
``datasets/tiny-static.mcap``. The output is deterministic for the seed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from qtrhlog.conventions import G_M_S2
from qtrhlog.io import write_log
from qtrhlog.records import AttitudeStream, FlightLog, ImuStream, MagStream

SEED = 20261214
DURATION_S = 10.0
IMU_RATE_HZ = 100.0
MAG_RATE_HZ = 20.0
REF_RATE_HZ = 50.0
GYRO_BIAS_RAD_S = np.array([0.002, -0.001, 0.0015])
GYRO_NOISE_RAD_S = 0.005
ACCEL_NOISE_M_S2 = 0.05
MAG_T = np.array([20e-6, 0.0, -40e-6])
MAG_NOISE_T = 0.3e-6
REF_NOISE_RAD = 0.001


def _times(rate_hz: float) -> np.ndarray:
    n = int(round(DURATION_S * rate_hz))
    return np.rint(np.arange(n) * (1e9 / rate_hz)).astype(np.int64)


def make(rng: np.random.Generator) -> FlightLog:
    t = _times(IMU_RATE_HZ)
    n = t.size
    gyro = np.round(GYRO_BIAS_RAD_S + rng.normal(0.0, GYRO_NOISE_RAD_S, (n, 3)), 6)
    accel = np.round(np.array([0.0, 0.0, G_M_S2]) + rng.normal(0.0, ACCEL_NOISE_M_S2, (n, 3)), 6)
    tm = _times(MAG_RATE_HZ)
    mag = np.round((MAG_T + rng.normal(0.0, MAG_NOISE_T, (tm.size, 3))) * 1e6, 6) * 1e-6
    tr = _times(REF_RATE_HZ)
    ref = np.column_stack(
        [np.round(rng.normal(0.0, REF_NOISE_RAD, (tr.size, 2)), 6), np.full(tr.size, np.nan)]
    )
    params = {
        "seed": str(SEED),
        "generator": "datasets/make_tiny_static.py",
        "duration_s": str(DURATION_S),
        "imu_rate_hz": str(IMU_RATE_HZ),
        "gyro_bias_rad_s": " ".join(map(str, GYRO_BIAS_RAD_S)),
        "gyro_noise_rad_s": str(GYRO_NOISE_RAD_S),
        "accel_noise_m_s2": str(ACCEL_NOISE_M_S2),
        "g_m_s2": str(G_M_S2),
        "mag_T": " ".join(map(str, MAG_T)),
        "mag_noise_T": str(MAG_NOISE_T),
        "reference_noise_rad": str(REF_NOISE_RAD),
    }
    return FlightLog(
        imu=ImuStream(t, gyro, accel),
        mag=MagStream(tm, mag),
        reference=AttitudeStream(tr, ref, source="potentiometers (synthetic)"),
        metadata={"dataset": {"name": "tiny-static", **params}},
    )


def main() -> None:
    here = Path(__file__).resolve().parent
    log = make(np.random.default_rng(SEED))
    for p in write_log(log, here / "tiny-static.csv"):
        print(p.relative_to(here.parent), p.stat().st_size, "bytes")
    try:
        import qtrhlog.io.mcap_writer  # noqa: F401
    except ImportError:
        print("MCAP writer not available: tiny-static.mcap not written")
        return
    for p in write_log(log, here / "tiny-static.mcap"):
        print(p.relative_to(here.parent), p.stat().st_size, "bytes")


if __name__ == "__main__":
    main()
