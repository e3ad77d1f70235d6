"""ArduPilot-style vibration level (VIBE) and clipping counts.

What ArduPilot computes (ArduPilot/ardupilot, ``libraries/AP_InertialSensor/AP_InertialSensor.cpp``,
``AP_InertialSensor::calc_vibration_and_clipping()``, called for every raw accelerometer sample)::

    accel_filt = _accel_vibe_floor_filter.apply(accel, dt)    // low-pass at 5 Hz
    accel_diff = (accel - accel_filt); accel_diff.x *= accel_diff.x; ...   // squared, per axis
    _accel_vibe_filter.apply(accel_diff, dt)                   // low-pass at 2 Hz
    // get_vibration_levels(): vibe.x = sqrt(_accel_vibe_filter.get().x), ...

with ``AP_INERTIAL_SENSOR_ACCEL_VIBE_FLOOR_FILT_HZ = 5.0f`` and ``AP_INERTIAL_SENSOR_ACCEL_VIBE_FILT_HZ
= 2.0f`` (``AP_InertialSensor.h``). Both are first-order ``LowPassFilter`` s:
``y += (x - y) * alpha``, ``alpha = dt / (dt + 1 / (2 pi fc))`` (``calc_lowpass_alpha_dt`` in
``libraries/AP_Math/AP_Math.cpp``). The logged ``VIBE.VibeX/Y/Z`` are these levels in m/s^2;
clipping (``VIBE.Clip``) counts samples with any axis beyond the backend's clip limit, by default
``(16 - 0.5) g`` for a +-16 g sensor, i.e. half a g below the range.

qtrhlog applies the same two filters, with ``dt`` the uniform sample interval of the log
(:mod:`qtrhlog.vibration.sampling`), to the logged accelerometer. Differences to keep in mind:
ArduPilot runs at the raw sensor rate (1-8 kHz) before any software low-pass, while a log holds
what was logged -- PX4's ``sensor_combined`` is already low-pass filtered (``IMU_ACCEL_CUTOFF``) and
vibration above the log's Nyquist frequency is gone or aliased, so the level can read low. The
floor filter here starts at the first sample (no start-up step); the vibe filter starts at 0 as in
ArduPilot. Statistics skip the first :data:`SETTLE_S` seconds (the 2 Hz filter's time constant is
80 ms: 2 s is 25 of them).

Guidance (ardupilot.org, Copter docs, "Measuring Vibration"): levels below 30 m/s^2 are normally
acceptable, above 30 may have problems, above 60 nearly always have problems with position or
altitude hold; qtrhlog calls below 15 "normal", 15-30 "acceptable", 30-60 "high", above 60
"problem". The verdict uses the largest axis's 95th percentile over the log (robust to a spike at
touchdown; the maximum is reported too).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from qtrhlog.conventions import G_M_S2
from qtrhlog.records.vibration import Clipping, VibeLevels, VibeVerdict

VIBE_FLOOR_FILT_HZ = 5.0
VIBE_FILT_HZ = 2.0
SETTLE_S = 2.0
#: ArduPilot's published thresholds [m/s^2] and qtrhlog's lower "normal" band.
VERDICT_EDGES_M_S2 = (15.0, 30.0, 60.0)
#: Rate at which ArduPilot logs VIBE; the figure series is sampled at it.
VIBE_LOG_HZ = 10.0


def lowpass_alpha(dt_s: float, cutoff_hz: float) -> float:
    """ArduPilot's ``calc_lowpass_alpha_dt``: ``dt / (dt + 1 / (2 pi fc))``."""
    rc = 1.0 / (2.0 * math.pi * cutoff_hz)
    return dt_s / (dt_s + rc)


def vibe_series(accel_m_s2: NDArray[np.float64], fs_hz: float) -> NDArray[np.float64]:
    """The VIBE level per sample and axis [m/s^2] for uniformly sampled ``(n, 3)`` accel."""
    dt = 1.0 / fs_hz
    a5 = lowpass_alpha(dt, VIBE_FLOOR_FILT_HZ)
    a2 = lowpass_alpha(dt, VIBE_FILT_HZ)
    x = np.asarray(accel_m_s2, dtype=np.float64)
    zi = ((1.0 - a5) * x[0])[None, :]  # floor filter output starts at the first sample
    floor, _ = signal.lfilter([a5], [1.0, a5 - 1.0], x, axis=0, zi=zi)
    d2 = (x - floor) ** 2
    filt = signal.lfilter([a2], [1.0, a2 - 1.0], d2, axis=0)  # starts at 0 like ArduPilot's
    return np.sqrt(filt)


def verdict(level_m_s2: float) -> VibeVerdict:
    """ArduPilot-guidance verdict for a VIBE level."""
    if not math.isfinite(level_m_s2) or level_m_s2 < VERDICT_EDGES_M_S2[0]:
        return VibeVerdict.NORMAL
    if level_m_s2 < VERDICT_EDGES_M_S2[1]:
        return VibeVerdict.ACCEPTABLE
    if level_m_s2 < VERDICT_EDGES_M_S2[2]:
        return VibeVerdict.HIGH
    return VibeVerdict.PROBLEM


def vibe_levels(accel_m_s2: NDArray[np.float64], fs_hz: float) -> VibeLevels:
    """VIBE statistics after the filters settle, the 10 Hz series, and the verdict."""
    lev = vibe_series(accel_m_s2, fs_hz)
    n = lev.shape[0]
    i0 = int(round(SETTLE_S * fs_hz))
    settle = SETTLE_S
    if i0 > n // 2:
        i0 = n // 2
        settle = i0 / fs_hz
    tail = lev[i0:]
    step = max(1, int(round(fs_hz / VIBE_LOG_HZ)))
    t = np.arange(0, n, step) / fs_hz
    p95 = np.percentile(tail, 95.0, axis=0)
    return VibeLevels(
        max_m_s2=tail.max(axis=0),
        p95_m_s2=p95,
        median_m_s2=np.median(tail, axis=0),
        verdict=verdict(float(np.max(p95))),
        t_s=t,
        level_m_s2=lev[::step].copy(),
        settle_s=settle,
    )


def _positive(v: object) -> float | None:
    try:
        x = float(v)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) and x > 0 else None


def _find_range(metadata: Mapping[str, Mapping[str, str]], key: str) -> tuple[float | None, str]:
    """``key`` in a metadata record (the ``imu`` record first), else inside a record's
    ``config_json`` as ``{"imu": {key: value}}`` (the simulator's provenance record)."""
    records = sorted(metadata, key=lambda r: (r != "imu", r))
    for rec in records:
        x = _positive(metadata[rec].get(key))
        if x is not None:
            return x, f"metadata {rec}.{key}"
    for rec in records:
        raw = metadata[rec].get("config_json")
        if not raw:
            continue
        try:
            cfg = json.loads(raw)
        except ValueError:
            continue
        imu = cfg.get("imu") if isinstance(cfg, dict) else None
        x = _positive(imu.get(key)) if isinstance(imu, dict) else None
        if x is not None:
            return x, f"metadata {rec}.config_json imu.{key}"
    return None, ""


def clipping(
    accel_m_s2: NDArray[np.float64],
    gyro_rad_s: NDArray[np.float64],
    metadata: Mapping[str, Mapping[str, str]],
    accel_range_m_s2: float | None = None,
    gyro_range_rad_s: float | None = None,
) -> Clipping:
    """Clipped samples where the range is known (argument, else metadata ``imu.accel_range_m_s2``).

    Accelerometer: samples with any axis ``|a| > range - 0.5 g`` (ArduPilot's default clip limit).
    Gyro (ArduPilot does not count these): any axis ``|w| >= 0.99 range``.
    """
    src = []
    ar, s = (accel_range_m_s2, "argument") if accel_range_m_s2 else _find_range(metadata, "accel_range_m_s2")
    if s:
        src.append(f"accel range from {s}")
    gr, s = (gyro_range_rad_s, "argument") if gyro_range_rad_s else _find_range(metadata, "gyro_range_rad_s")
    if s:
        src.append(f"gyro range from {s}")
    a_lim = a_cnt = g_cnt = None
    if ar is not None and math.isfinite(ar):
        a_lim = ar - 0.5 * G_M_S2
        a_cnt = int(np.count_nonzero(np.any(np.abs(accel_m_s2) > a_lim, axis=1)))
    if gr is not None and math.isfinite(gr):
        g_cnt = int(np.count_nonzero(np.any(np.abs(gyro_rad_s) >= 0.99 * gr, axis=1)))
    if not src:
        src.append("sensor range unknown (no metadata imu.accel_range_m_s2): clipping not counted")
    return Clipping(ar, a_lim, a_cnt, gr, g_cnt, "; ".join(src))
