"""VIBE-style level against its analytical value; verdict bands; clipping counts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qtrhlog.records.vibration import VibeVerdict
from qtrhlog.vibration import analyse_vibration
from qtrhlog.vibration.vibe import lowpass_alpha, verdict, vibe_levels, vibe_series


@pytest.mark.parametrize(("f0", "fs"), [(80.0, 1000.0), (12.0, 400.0)])
def test_vibe_of_sinusoid_equals_analytical_value(f0, fs):
    """x = g + A sin(w t). The 5 Hz floor filter H5(z) = a/(1 - (1 - a) z^-1) leaves the residual
    x - floor = (1 - H5) x, a sinusoid of amplitude A |1 - H5(e^{jwT})| (the constant g is removed
    exactly once the filter settles). Its square has mean A^2 |1 - H5|^2 / 2 and a ripple at 2 w of
    the same amplitude, which the 2 Hz filter (DC gain 1) passes attenuated by |H2(e^{j 2wT})|. So
    after settling VIBE^2 averages A^2 |1 - H5|^2 / 2 over whole ripple periods and stays within
    that value times (1 +- |H2(2w)|). The start-up transients decay as (1 - a)^n: after 2 s below
    1e-10 of the level for both filters, so the averaged value is asserted to 1e-6."""
    amp = 3.0
    n = int(12 * fs)
    t = np.arange(n) / fs
    x = 9.81 + amp * np.sin(2 * np.pi * f0 * t)
    acc = np.stack([x, 0.5 * (x - 9.81), np.zeros(n)], axis=1)
    lev = vibe_series(acc, fs)
    a5 = lowpass_alpha(1 / fs, 5.0)
    a2 = lowpass_alpha(1 / fs, 2.0)
    z = np.exp(1j * 2 * np.pi * f0 / fs)
    h5 = a5 / (1 - (1 - a5) / z)
    mean_sq = amp**2 * abs(1 - h5) ** 2 / 2
    h2_ripple = abs(a2 / (1 - (1 - a2) / z**2))
    i0 = int(2 * fs)
    period = fs / (2 * f0)  # ripple period in samples
    k = int(round(int((n - i0) / period) * period))  # whole ripple periods
    got = np.mean(lev[i0 : i0 + k, 0] ** 2)
    rel_tol = 1e-6 if float(period).is_integer() else 2 * h2_ripple / int((n - i0) / period)
    assert got == pytest.approx(mean_sq, rel=max(rel_tol, 1e-6))
    assert np.all(lev[i0:, 0] ** 2 <= mean_sq * (1 + h2_ripple) * (1 + 1e-9))
    assert np.all(lev[i0:, 0] ** 2 >= mean_sq * (1 - h2_ripple) * (1 - 1e-9))
    assert np.mean(lev[i0 : i0 + k, 1] ** 2) == pytest.approx(mean_sq / 4, rel=max(rel_tol, 1e-6))
    assert np.max(lev[i0:, 2]) == 0.0
    # well above 5 Hz VIBE -> A / sqrt(2): the floor filter still passes ~5/80 = 6 % at 80 Hz, in
    # quadrature mostly, which lowers |1 - H5| by ~2 %
    if f0 == 80.0:
        assert math.sqrt(mean_sq) == pytest.approx(amp / math.sqrt(2), rel=0.03)


def test_verdict_bands():
    assert verdict(3.0) is VibeVerdict.NORMAL
    assert verdict(15.0) is VibeVerdict.ACCEPTABLE
    assert verdict(29.9) is VibeVerdict.ACCEPTABLE
    assert verdict(30.0) is VibeVerdict.HIGH
    assert verdict(59.0) is VibeVerdict.HIGH
    assert verdict(60.0) is VibeVerdict.PROBLEM


def test_vibe_levels_verdict_on_strong_tone():
    fs = 1000.0
    t = np.arange(int(10 * fs)) / fs
    x = 9.81 + 50.0 * np.sin(2 * np.pi * 100.0 * t)  # level ~ 50/sqrt(2) = 35 m/s^2
    lv = vibe_levels(np.stack([0 * x, 0 * x, x], axis=1), fs)
    assert lv.verdict is VibeVerdict.HIGH
    assert lv.p95_m_s2[2] == pytest.approx(50 / math.sqrt(2), rel=0.02)


def test_clipping_counted_with_range_from_metadata(rng, synthetic_log):
    log = synthetic_log(rng, duration_s=5.0, metadata={"imu": {"accel_range_m_s2": "12.0"}})
    acc = np.array(log.imu.accel_m_s2)
    acc[100:110, 0] = 12.0  # saturated samples: beyond 12 - 0.5 g
    from qtrhlog.records import ImuStream

    log = log.replace(imu=ImuStream(log.imu.t_ns, log.imu.gyro_rad_s, acc))
    rep = analyse_vibration(log)
    c = rep.clipping
    assert c.accel_range_m_s2 == 12.0
    assert c.accel_limit_m_s2 == pytest.approx(12.0 - 0.5 * 9.81)
    # z carries 9.81 + 4 sin: samples above 7.095 m/s^2 also count (the sensor really is that small)
    expected = int(np.count_nonzero(np.any(np.abs(acc) > 12.0 - 0.5 * 9.81, axis=1)))
    assert c.accel_count == expected and expected >= 10
    assert "metadata imu.accel_range_m_s2" in c.source


def test_clipping_unknown_range(rng, synthetic_log):
    rep = analyse_vibration(synthetic_log(rng, duration_s=3.0))
    assert rep.clipping.accel_count is None
    assert "unknown" in rep.clipping.source
