"""Benchmark of the calibrate and evaluate stages on a synthetic 10-minute 1 kHz log.

Prints CPU and wall time of: static-window calibration, applying it, scoring one estimate
(interpolation, latency by cross-correlation, per-axis and per-phase errors), scoring six estimates
against one prepared reference (what ``analyse`` does: phase masks and the reference side of the
latency correlation computed once), and scoring a
100-alpha complementary-filter sweep recorded on a 1 kHz reference (the evaluate part of
``qtrhlog compare-alpha``; the sweep itself is the estimate stage's, see bench/estimators.py).

Run: python bench/evaluate.py [--minutes 10] [--alphas 100]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from qtrhlog.calibrate import apply_calibration, calibrate
from qtrhlog.conventions import G_M_S2, ns_from_seconds
from qtrhlog.evaluate import evaluate, evaluate_alpha_sweep, evaluate_prepared, phase_masks, prepare_reference
from qtrhlog.records import AttitudeEstimate, AttitudeStream, FlightLog, ImuStream


def _timed(label: str, fn):  # noqa: ANN001, ANN202
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    print(f"{label:<52s} wall {time.perf_counter() - w0:7.3f} s   cpu {time.process_time() - c0:7.3f} s")
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--alphas", type=int, default=100)
    args = ap.parse_args()
    rng = np.random.default_rng(1)
    n = int(args.minutes * 60 * 1000)
    t = np.arange(n) / 1000.0
    moving = t > 20.0
    angle = np.where(moving, 0.3 * np.sin(2 * np.pi * 0.3 * t), 0.0)
    gyro = rng.normal(0, 0.003, (n, 3)) + [0.01, -0.02, 0.005]
    gyro[:, 0] += np.gradient(angle, t)
    acc = np.column_stack([np.zeros(n), G_M_S2 * np.sin(angle), G_M_S2 * np.cos(angle)]) + rng.normal(
        0, 0.05, (n, 3)
    )
    t_ns = ns_from_seconds(t)
    ref = AttitudeStream(
        t_ns=t_ns, euler_rad=np.column_stack([angle, 0 * t, np.full(n, np.nan)]), source="synthetic"
    )
    log = FlightLog(imu=ImuStream(t_ns=t_ns, gyro_rad_s=gyro, accel_m_s2=acc), reference=ref)
    print(f"log: {n} IMU samples at 1 kHz ({args.minutes:g} min), reference at 1 kHz")

    cal = _timed("calibrate (static window, misalignment, bias)", lambda: calibrate(log))
    cl = _timed("apply_calibration", lambda: apply_calibration(log, cal))
    est_euler = np.column_stack([angle + 0.01 * rng.normal(size=n), 0 * t, 0 * t])
    est = AttitudeEstimate(
        estimator="synthetic", params={}, attitude=AttitudeStream(t_ns=t_ns + 5_000_000, euler_rad=est_euler)
    )
    _timed(
        "evaluate one estimate (latency, errors, phases)",
        lambda: evaluate(est, cl, static_window=cal.static_window),
    )
    ests = [
        AttitudeEstimate(
            estimator=f"synthetic{k}",
            params={},
            attitude=AttitudeStream(t_ns=t_ns + 1_000_000 * k, euler_rad=est_euler + 0.001 * k),
        )
        for k in range(6)
    ]

    def six() -> None:
        prepared = prepare_reference(cl, static_window=cal.static_window)
        for e in ests:
            evaluate_prepared(e, cl, prepared)

    _timed("evaluate six estimates, one prepared reference", six)
    m = args.alphas
    roll = angle[None, :] + 0.01 * rng.normal(size=(m, n))
    pitch = 0.01 * rng.normal(size=(m, n))
    alphas = np.linspace(0.9, 0.999, m)
    ph = _timed(
        "phase masks (static, vibration detector)",
        lambda: phase_masks(cl, ref.t_ns, static_window=cal.static_window),
    )
    evaluate_alpha_sweep(alphas[:2], t_ns, roll[:2], pitch[:2], ref, phases=ph)  # load the compiled kernel
    _timed(
        f"evaluate_alpha_sweep, {m} alphas on the reference times",
        lambda: evaluate_alpha_sweep(alphas, t_ns, roll, pitch, ref, phases=ph),
    )
    _timed(
        f"evaluate_alpha_sweep, {m} alphas, interpolated",
        lambda: evaluate_alpha_sweep(alphas, t_ns + 500_000, roll, pitch, ref, phases=ph),
    )


if __name__ == "__main__":
    main()
