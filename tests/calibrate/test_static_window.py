"""Static-window detection on long logs: the noise floor must not depend on the log's length.

A 60-minute hover with a 5 s rest before take-off: rest is 0.14 % of the log, below the 1 %
``floor_quantile``, so a quantile over the whole log is a flight window (the detector used to
answer "no rest in the log"). The floor is now the quantile over the quietest ``floor_span_s``
span, which the rest fills to 8 %.

Tolerances (derivations):

* Floor. At rest the windowed spread of ``w`` = 50 samples (0.5 s at 100 Hz) of white noise with
  per-axis std sigma is ``sqrt(sum of 3 sample variances)``: mean ~ ``sqrt(3) sigma``, relative std
  ~ ``sqrt(2 / (3 (w - 1))) / 2 = 0.058``. The 1 % quantile of the 60 s span is at worst the 1 %
  quantile of the rest windows (2.3 std low: 0.87 sqrt(3) sigma) and at best their median; only
  ~10 independent windows fit in 5 s, so the bounds asserted are 0.75 and 1.1 x ``sqrt(3) sigma``.
* Window. Centred windows are static up to half a window (0.25 s) before the motion at 5 s; the
  run starts at the first sample.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from synth import rest_then_flight_log, synthetic_log

from qtrhlog.calibrate import StaticWindowParams, detect_static_window
from qtrhlog.calibrate.static_window import quietest_span_quantile, windowed_spread

SIG_G, SIG_A = 0.003, 0.02


@pytest.mark.parametrize("motors", [False, True])
def test_sixty_minute_hover_finds_the_rest_before_take_off(motors):
    log = rest_then_flight_log(
        np.random.default_rng(2), sigma_gyro_rad_s=SIG_G, sigma_accel_m_s2=SIG_A, motors=motors
    )
    assert log.duration_s > 3599
    det = detect_static_window(log)
    w = det.window
    assert w is not None, det.reason
    assert w.t_start_s == 0.0 and 4.5 <= w.t_end_s <= 5.0
    assert 0.75 <= w.gyro_noise_floor_rad_s / (math.sqrt(3) * SIG_G) <= 1.1
    assert 0.75 <= w.accel_noise_floor_m_s2 / (math.sqrt(3) * SIG_A) <= 1.1
    assert w.motors_used is motors
    # the whole-log 1 % quantile is a flight window: what the detector used before
    floor_whole_log = float(np.quantile(det.gyro_spread_rad_s, 0.01))
    assert floor_whole_log > StaticWindowParams().max_gyro_floor_rad_s


def test_short_logs_keep_the_whole_log_quantile():
    """Up to floor_span_s the floor is exactly the whole-log quantile (earlier results unchanged)."""
    log = synthetic_log(np.random.default_rng(8), duration_s=30.0)
    det = detect_static_window(log)
    floor = max(float(np.quantile(det.gyro_spread_rad_s, 0.01)), StaticWindowParams().min_gyro_floor_rad_s)
    assert det.window.gyro_noise_floor_rad_s == floor


def test_quietest_span_quantile_takes_the_quietest_span():
    s = np.concatenate([np.full(1000, 5.0), np.linspace(1.0, 2.0, 50), np.full(5000, 5.0)])
    ok = np.ones(s.size, dtype=bool)
    assert quietest_span_quantile(s, ok, s.size, 0.0) == 1.0
    assert quietest_span_quantile(s, ok, 200, 0.0) == 1.0  # the span holding the dip
    assert quietest_span_quantile(s, ok, 200, 0.2) < 2.0  # 50 of the 200 in the span [1000, 1200)
    assert quietest_span_quantile(s, ok, s.size, 0.2) == 5.0  # 50 of 6050 over the whole signal
    ok[1000:1050] = False  # excluded windows never count
    assert quietest_span_quantile(s, ok, 200, 0.0) == 5.0


def test_windowed_spread_matches_a_direct_computation():
    x = np.random.default_rng(4).normal(size=(300, 3)) * [1.0, 2.0, 0.5] + [0.0, 0.0, 9.81]
    w = 20
    s, m = windowed_spread(x, w)
    for i in (0, 5, 10, 150, 289, 299):
        a = int(np.clip(i - w // 2, 0, x.shape[0] - w))
        seg = x[a : a + w]
        assert s[i] == pytest.approx(math.sqrt(np.var(seg, axis=0).sum()), rel=1e-10)
        np.testing.assert_allclose(m[i], seg.mean(axis=0), rtol=1e-12)
