"""Benchmark: spectra of a 10-minute 1 kHz log (PSD + spectrogram + rotor-indexed spectrum).

Usage: python bench/vibration.py [--duration 600] [--rate 1000] [--repeat 3]

Builds a synthetic hover-like log with numpy (gravity, a tone following a slowly varying rotor
speed, its 2nd harmonic, white noise; a 4-rotor motor stream at 100 Hz), then times, best of
--repeat runs: the spectra alone (uniform-grid check, Welch PSD of accel and gyro, spectrogram of
both, dominant-frequency spread, rotor-indexed spectrum, 1x/2x/3x bands); the whole
analyse_vibration (spectra + VIBE + clipping); the absorber design; and the offline what-if
(filtering the IMU through the mount and re-analysing). Also a 1-minute log, to show the O(n)
growth, and the peak Python heap (tracemalloc) of one full analysis. Target (issue 5): spectra of
10 minutes at 1 kHz <= 2 s.
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np


def make_log(duration_s: float, rate_hz: float):
    from qtrhlog.records import FlightLog, ImuStream, MotorStream

    rng = np.random.default_rng(5)
    n = int(duration_s * rate_hz)
    t = np.arange(n) / rate_hz
    rotor_hz = 65.0 + 15.0 * np.sin(2 * np.pi * t / 120.0)
    ph = 2 * np.pi * np.cumsum(rotor_hz) / rate_hz
    acc = np.zeros((n, 3))
    acc[:, 2] = 9.81
    acc += np.outer(np.sin(ph), [2.5, 2.5, 4.0]) + np.outer(np.sin(2 * ph), [1.0, 1.0, 1.5])
    acc += rng.normal(0, 0.3, (n, 3))
    gyr = np.outer(np.sin(ph), [0.03, 0.03, 0.015]) + rng.normal(0, 0.003, (n, 3))
    t_ns = np.rint(t * 1e9).astype(np.int64)
    k = max(1, int(rate_hz // 100))
    mot = MotorStream(t_ns[::k], np.tile((2 * np.pi * rotor_hz[::k])[:, None], (1, 4)))
    return FlightLog(imu=ImuStream(t_ns, gyr, acc), motors=mot)


def spectra_only(log):
    from qtrhlog.records import interpolate_onto
    from qtrhlog.vibration import sampling, spectra
    from qtrhlog.vibration.spectra import SpectrumConfig

    cfg = SpectrumConfig()
    both = np.concatenate([log.imu.accel_m_s2, log.imu.gyro_rad_s], axis=1)
    t_u, v, info = sampling.uniform(log.imu.t_ns, both)
    psd = spectra.welch_psd(v[:, :3], v[:, 3:], info.fs_hz, cfg)
    spec = spectra.spectrogram(v[:, :3], v[:, 3:], info.fs_hz, cfg)
    spectra.dominant_frequencies(psd, spec, cfg)
    grid = log.imu.t_ns[0] + np.rint(t_u * 1e9).astype(np.int64)
    rotor = interpolate_onto(grid, log.motors.t_ns, log.motors.rotor_speed_rad_s.mean(axis=1) / (2 * np.pi))
    per_frame = spectra.frame_means(t_u, rotor, spec)
    spectra.rotor_indexed(per_frame, spec, "rotor_speed", "Hz", cfg)
    spectra.harmonic_band_rms(per_frame, spec, cfg)


def best(fn, repeat: int) -> float:
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    from qtrhlog.vibration import analyse_vibration, design_absorber, predict_mounted_log

    log = make_log(args.duration, args.rate)
    short = make_log(60.0, args.rate)
    spectra_only(short)  # warm imports and FFT plans
    t_spec = best(lambda: spectra_only(log), args.repeat)
    t_spec_short = best(lambda: spectra_only(short), args.repeat)
    t_full = best(lambda: analyse_vibration(log), args.repeat)
    rep = analyse_vibration(log)
    t_design = best(lambda: design_absorber(rep), args.repeat)
    design = design_absorber(rep)
    t_whatif = best(lambda: analyse_vibration(predict_mounted_log(log, design)), 1)
    tracemalloc.start()
    analyse_vibration(log)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    n = len(log.imu)
    print(
        f"log: {args.duration:.0f} s at {args.rate:.0f} Hz = {n} IMU samples x 6 channels, motors at 100 Hz"
    )
    print(f"spectra (PSD + spectrogram + rotor-indexed + bands): {t_spec:.3f} s  (target <= 2 s)")
    print(f"  same for 60 s: {t_spec_short:.3f} s  (ratio {t_spec / t_spec_short:.1f} for 10x the samples)")
    print(f"analyse_vibration (spectra + VIBE + clipping): {t_full:.3f} s")
    print(f"design_absorber (three axes, auto damping): {t_design:.3f} s")
    print(f"what-if (filter IMU through the mount + re-analyse): {t_whatif:.3f} s")
    print(
        f"peak Python heap of one analyse_vibration: {peak / 2**20:.0f} MiB "
        f"(input IMU {n * 6 * 8 / 2**20:.0f} MiB)"
    )


if __name__ == "__main__":
    main()
