"""``analyse_vibration(log) -> VibrationReport``: spectra, metrics and verdict for one log.

Steps: put the IMU on a uniform grid (:mod:`.sampling`); Welch PSD and spectrogram of accel and gyro
(:mod:`.spectra`); RMS above ``f_min_hz`` from the PSD (Parseval); ArduPilot-style VIBE levels and
clipping (:mod:`.vibe`, clipping on the samples as logged); dominant frequency per axis and its
spread over time; with a motor stream, the spectrum indexed by rotor speed (or by motor command
when speeds are not logged) and the band RMS at 1x/2x/3x the rotor frequency, over the frames in
which the rotors turn (mean rotor frequency at least ``f_min_hz``; frames on the ground with the
motors stopped are left out and counted in the notes).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from qtrhlog.records import FlightLog, interpolate_onto
from qtrhlog.records.vibration import VibrationReport
from qtrhlog.vibration import sampling, spectra, vibe
from qtrhlog.vibration.spectra import SpectrumConfig


def _row_nanmean(v: NDArray[np.float64]) -> NDArray[np.float64]:
    ok = np.isfinite(v)
    n = ok.sum(axis=1)
    s = np.where(ok, v, 0.0).sum(axis=1)
    out = np.full(v.shape[0], np.nan)
    out[n > 0] = s[n > 0] / n[n > 0]
    return out


def _all_finite(v: NDArray[np.float64]) -> bool:
    return all(bool(np.isfinite(v[:, k]).all()) for k in range(v.shape[1]))


def analyse_vibration(
    log: FlightLog,
    cfg: SpectrumConfig | None = None,
    *,
    accel_range_m_s2: float | None = None,
    gyro_range_rad_s: float | None = None,
) -> VibrationReport:
    """Spectra and vibration metrics of ``log``'s IMU (see the module docstring)."""
    cfg = cfg or SpectrumConfig()
    imu = log.imu
    if _all_finite(imu.accel_m_s2) and _all_finite(imu.gyro_rad_s):
        # The usual case: each sensor on the grid on its own (no (n, 6) copy of the IMU; on a uniform
        # clock the arrays are used as they are). Same grid and values as the joint call below: the
        # grid depends on the timestamps alone and the resampling is column by column.
        t_u, accel, samp = sampling.uniform(imu.t_ns, imu.accel_m_s2)
        gyro = sampling.uniform(imu.t_ns, imu.gyro_rad_s)[1]
    else:  # a sample with any non-finite channel is dropped from all six
        both = np.concatenate([imu.accel_m_s2, imu.gyro_rad_s], axis=1)
        t_u, v_u, samp = sampling.uniform(imu.t_ns, both)
        del both
        accel, gyro = v_u[:, :3], v_u[:, 3:]
    fs = samp.fs_hz
    notes: list[str] = []
    if samp.resampled or samp.n_gaps:
        notes.append(samp.note)
    psd = spectra.welch_psd(accel, gyro, fs, cfg)
    spec = spectra.spectrogram(accel, gyro, fs, cfg)
    rms_a = spectra.band_rms(psd.f_hz, psd.accel, cfg.f_min_hz)
    rms_g = spectra.band_rms(psd.f_hz, psd.gyro, cfg.f_min_hz)
    levels = vibe.vibe_levels(accel, fs)
    clip = vibe.clipping(imu.accel_m_s2, imu.gyro_rad_s, log.metadata, accel_range_m_s2, gyro_range_rad_s)
    dom = spectra.dominant_frequencies(psd, spec, cfg)

    rotor_idx = None
    rotor_pct = None
    harmonics = None
    m = log.motors
    if m is None:
        notes.append("no motor stream: rotor-speed-indexed spectrum and harmonic bands skipped")
    else:
        t_grid_ns = imu.t_ns[0] + np.rint(t_u * 1e9).astype(np.int64)
        rotor_hz = _row_nanmean(m.rotor_speed_rad_s) / (2.0 * math.pi)
        if np.any(np.isfinite(rotor_hz)):
            on_grid = interpolate_onto(t_grid_ns, m.t_ns, rotor_hz)
            per_frame = spectra.frame_means(t_u, on_grid, spec)
            stopped = per_frame < cfg.f_min_hz
            if np.any(stopped):
                notes.append(
                    f"{int(np.count_nonzero(stopped))} of {per_frame.size} spectrogram frames with rotors "
                    f"below {cfg.f_min_hz:g} Hz (stopped) left out of the rotor indexing"
                )
                per_frame = np.where(stopped, np.nan, per_frame)
            rotor_idx = spectra.rotor_indexed(per_frame, spec, "rotor_speed", "Hz", cfg)
            harmonics = spectra.harmonic_band_rms(per_frame, spec, cfg)
            fin = per_frame[np.isfinite(per_frame)]
            if fin.size:
                p = np.percentile(fin, [5.0, 50.0, 95.0])
                rotor_pct = (float(p[0]), float(p[1]), float(p[2]))
        elif m.effort is not None and np.any(np.isfinite(m.effort)):
            eff = _row_nanmean(m.effort)
            on_grid = interpolate_onto(t_grid_ns, m.t_ns, eff)
            per_frame = spectra.frame_means(t_u, on_grid, spec)
            rotor_idx = spectra.rotor_indexed(per_frame, spec, "effort", m.effort_unit, cfg)
            notes.append(
                "motor stream has commands but no rotor speeds: spectrum indexed by mean motor command "
                f"[{m.effort_unit}]; 1x/2x/3x rotor bands skipped (a command gives no frequency without a "
                "motor model); frequency spread taken from dominant-peak tracking"
            )
        else:
            notes.append("motor stream has neither rotor speeds nor commands: rotor indexing skipped")
    return VibrationReport(
        source_path=log.source.path,
        duration_s=log.duration_s,
        sampling=samp,
        psd=psd,
        spectrogram=spec,
        rms_accel_m_s2=rms_a,
        rms_gyro_rad_s=rms_g,
        vibe=levels,
        clipping=clip,
        dominant=dom,
        rotor_indexed=rotor_idx,
        rotor_hz_p5_p50_p95=rotor_pct,
        harmonic_rms_m_s2=harmonics,
        notes=tuple(notes),
    )
