"""Offline what-if: what the IMU would have measured on the absorber mount.

:func:`predict_mounted_log` passes the logged accelerometer of each body axis through that axis's
base-excitation transfer function (:func:`qtrhlog.models.absorber.filter_base`: the state space
:func:`~qtrhlog.models.absorber.lti_base` discretised by the bilinear map pre-warped at the
absorber frequency, run with :func:`scipy.signal.sosfilt` from steady state). The DC gain is exactly
1, so gravity and the rigid-body motion below the pad frequency pass unchanged; only vibration is
filtered. The gyro passes through the pad-only rocking stand-in
(:func:`~qtrhlog.models.absorber.rotational_params`: the translational absorbers do not act on
rotation; an assumption, flagged in the log's warnings).

Timing: a stream within 0.1 sample period of a uniform grid is filtered as it is; otherwise it is
resampled to the median rate, filtered, and interpolated back onto its own timestamps
(:mod:`qtrhlog.vibration.sampling`). Non-finite samples stay non-finite.

The returned :class:`~qtrhlog.records.FlightLog` differs from the input only in its IMU, a metadata
record ``absorber_whatif`` (the design) and a warning, so the composition module can re-run the
estimators on it and compare estimation errors.
"""

from __future__ import annotations

import numpy as np

from qtrhlog.conventions import NS_PER_S
from qtrhlog.models.absorber import ThreeAxisAbsorber, filter_three_axis
from qtrhlog.records import FlightLog, ImuStream
from qtrhlog.records.vibration import AbsorberDesign, VibrationReport, WhatIf
from qtrhlog.vibration import sampling


def predict_mounted_log(log: FlightLog, design: AbsorberDesign | ThreeAxisAbsorber) -> FlightLog:
    """``log`` with its IMU replaced by the prediction on the mount (module docstring)."""
    mount = design.mount if isinstance(design, AbsorberDesign) else design
    imu = log.imu
    both = np.concatenate([imu.accel_m_s2, imu.gyro_rad_s], axis=1)
    t_u, v_u, info = sampling.uniform(imu.t_ns, both)
    acc = filter_three_axis(mount, v_u[:, :3], info.fs_hz)
    gyr = filter_three_axis(mount, v_u[:, 3:], info.fs_hz, rotational=True)
    if info.resampled:
        t_rel = (imu.t_ns - imu.t_ns[0]).astype(np.float64) / NS_PER_S
        acc = np.stack([np.interp(t_rel, t_u, acc[:, j]) for j in range(3)], axis=1)
        gyr = np.stack([np.interp(t_rel, t_u, gyr[:, j]) for j in range(3)], axis=1)
        bad = ~np.all(np.isfinite(both), axis=1)
        acc[bad] = np.nan
        gyr[bad] = np.nan
    new_imu = ImuStream(imu.t_ns, gyr, acc)
    meta = {k: dict(v) for k, v in log.metadata.items()}
    rec = {"model": "qtrhlog.models.absorber (sections 2.5/4.5, base-excited, damped)"}
    for axis, params in mount.as_dict().items():
        for k, v in params.items():
            rec[f"{axis}.{k}"] = repr(v)
    if isinstance(design, AbsorberDesign):
        rec |= {"mass_ratio": repr(design.mass_ratio), "method": design.method, "damping": design.damping}
    meta["absorber_whatif"] = rec
    return log.replace(imu=new_imu, metadata=meta).with_warning(
        "imu: predicted on the absorber mount (offline what-if); gyro through the pad-only rocking "
        "stand-in (assumption)"
    )


def compare(before: VibrationReport, after: VibrationReport) -> WhatIf:
    """Vibration metrics of the log as recorded and as predicted on the mount."""
    return WhatIf(
        rms_accel_before_m_s2=before.rms_accel_m_s2,
        rms_accel_after_m_s2=after.rms_accel_m_s2,
        rms_gyro_before_rad_s=before.rms_gyro_rad_s,
        rms_gyro_after_rad_s=after.rms_gyro_rad_s,
        vibe_before_m_s2=float(np.max(before.vibe.p95_m_s2)),
        vibe_after_m_s2=float(np.max(after.vibe.p95_m_s2)),
        verdict_before=before.vibe.verdict,
        verdict_after=after.vibe.verdict,
    )
