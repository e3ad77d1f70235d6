"""The latency's standard error (delete-one-segment jackknife) and the end-of-overlap bias, against
signals with a known delay: Monte Carlo calibration, a non-stationary log, a null case."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt

from qtrhlog.conventions import ns_from_seconds
from qtrhlog.evaluate import estimate_latency
from qtrhlog.records.flightlog import AttitudeStream

DT_S = 0.01  # reference and estimate at 100 Hz: the latency grid step
T_S = 60.0
DELAY_S = 0.0337  # a third of a grid step off the grid


def _motion(rng: np.random.Generator, n: int) -> np.ndarray:
    """Roll/pitch [rad]: white noise low-passed at 2 Hz (zero phase), std ~0.35 rad."""
    sos = butter(4, 2.0, fs=1 / DT_S, output="sos")
    return 2.0 * sosfiltfilt(sos, rng.standard_normal((n, 2)), axis=0)


def _streams(
    motion: np.ndarray, est_angles: np.ndarray, delay_s: float
) -> tuple[AttitudeStream, AttitudeStream]:
    t = np.arange(motion.shape[0]) * DT_S
    zeros = np.zeros(t.size)
    ref = AttitudeStream(t_ns=ns_from_seconds(t), euler_rad=np.column_stack([motion, zeros]))
    est = AttitudeStream(t_ns=ns_from_seconds(t + delay_s), euler_rad=np.column_stack([est_angles, zeros]))
    return est, ref


def _delayed(seed: int, noise_rad: float) -> tuple[AttitudeStream, AttitudeStream]:
    rng = np.random.default_rng(seed)
    m = _motion(rng, int(T_S / DT_S))
    return _streams(m, m + noise_rad * rng.standard_normal(m.shape), DELAY_S)


@pytest.mark.parametrize("noise_rad", [0.03, 0.1])
def test_standard_error_matches_the_spread_over_noise_realisations(noise_rad):
    # 40 realisations of a 60 s delayed motion with white angle noise (peak correlation ~0.8 and
    # ~0.35). Over them, the lag's spread is the true standard error; the jackknife's mean should
    # match it. The spread of 40 errors has a sampling error of 1/sqrt(2 * 39) = 11 %, so the ratio
    # must lie in 1 +- 3 * 0.11 (found 0.88). Coverage of the 95 % t interval: at least 0.95 less
    # 3 binomial sigmas (0.034 at n = 40); found 0.90.
    lats = [estimate_latency(*_delayed(seed, noise_rad)) for seed in range(40)]
    err = np.array([lat.latency_s - DELAY_S for lat in lats])
    se = np.array([lat.stderr_s for lat in lats])
    assert all(lat.segments == 8 for lat in lats)
    assert 0.67 <= se.mean() / err.std() <= 1.33
    assert np.mean(np.abs(err) <= 2.365 * se) >= 0.85
    assert all(lat.significant for lat in lats)  # 34 ms against a standard error of < 1 ms


def test_motion_in_one_segment_still_gives_a_small_error():
    # A hover-like log: the reference moves only from 20 s to 30 s, and is still (tiny noise) the
    # rest of the time. The segments without motion give random lags; the jackknife leaves each out
    # and sees the estimate barely move, so the error stays that of ~10 s of motion (< 1 ms here,
    # against ~5 ms if the segments' own lags were averaged).
    rng = np.random.default_rng(7)
    n = int(T_S / DT_S)
    t = np.arange(n) * DT_S
    window = ((t > 20) & (t < 30)) * np.sin(np.pi * (t - 20) / 10) ** 2
    m = _motion(rng, n) * window[:, None] + 1e-4 * rng.standard_normal((n, 2))
    lat = estimate_latency(*_streams(m, m, DELAY_S))
    assert lat.latency_s == pytest.approx(DELAY_S, abs=0.25 * DT_S)
    assert lat.stderr_s < 1e-3 and lat.significant


def test_a_manoeuvre_at_the_start_does_not_bias_the_lag():
    # The estimate's overlap starts DELAY_S after the reference's. A strong manoeuvre in the first
    # seconds used to meet zeros beyond the reference's start at the larger lags, which pulled the
    # peak towards zero (17 ms of a 30 ms lag). Without the ends, the lag is as exact as elsewhere:
    # within the parabola's quarter grid step.
    rng = np.random.default_rng(3)
    n = int(T_S / DT_S)
    t = np.arange(n) * DT_S
    m = _motion(rng, n)
    m[:, 0] += 3.0 * np.exp(-t / 0.5) * np.sin(2 * np.pi * 1.5 * t)
    lat = estimate_latency(*_streams(m, m, DELAY_S))
    assert lat.latency_s == pytest.approx(DELAY_S, abs=0.25 * DT_S)


def test_unrelated_signals_are_rarely_called_significant():
    # Two independent motions: there is no lag. A jackknife of an argmax over noise is not smooth
    # (alone it called 32 % of these significant), so significance also asks the peak to exceed
    # what unrelated signals reach with 0.1 % probability (Bartlett's variance, Bonferroni over the
    # lags; 0 % found). Bound: 1 % (ten times the nominal rate, for tails heavier than normal) plus 3
    # binomial sigmas (0.03 at n = 100).
    calls = []
    for seed in range(100):
        rng = np.random.default_rng(1000 + seed)
        n = int(T_S / DT_S)
        lat = estimate_latency(*_streams(_motion(rng, n), _motion(rng, n), 0.0))
        calls.append(lat.significant)
        assert lat.null_correlation > 0
    assert np.mean(calls) <= 0.04


def test_no_standard_error_on_a_short_overlap():
    # 4 s with +-0.5 s lags: two segments of 4 x the largest lag fit, fewer than 3
    rng = np.random.default_rng(0)
    m = _motion(rng, 400)
    lat = estimate_latency(*_streams(m, m, DELAY_S))
    assert lat.latency_s is not None
    assert lat.stderr_s is None and lat.segments == 0 and lat.significant is None


def test_a_motionless_log_gives_no_significant_lag():
    # The bundled tiny-static log's recipe (datasets/make_tiny_static.py: 10 s of a motionless IMU
    # at 100 Hz, a 50 Hz reference of white noise) with 60 seeds: every estimate and the reference
    # are independent noise, so any "significant" lag is a false alarm. These short correlations
    # have heavier tails than normal (module docstring), which the 0.1 % null level allows for;
    # 1 of the 60 was still called significant (its peak at 4.3 standard deviations). Bound: the
    # 5 % a 95 % test promises, 3 of 60.
    import importlib.util
    from pathlib import Path

    from qtrhlog.estimate import run_estimator

    path = Path(__file__).resolve().parents[2] / "datasets" / "make_tiny_static.py"
    spec = importlib.util.spec_from_file_location("make_tiny_static", path)
    recipe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(recipe)
    calls = 0
    for seed in range(60):
        log = recipe.make(np.random.default_rng(seed))
        lat = estimate_latency(run_estimator("gyro", log).attitude, log.reference)
        calls += bool(lat.significant)
    assert calls <= 3
