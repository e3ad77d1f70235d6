"""The EKFs' rest test (:mod:`qtrhlog.estimate.rest_check`): at rest the tilt must agree with the
accelerometer, or the estimate is reported as diverged there."""

from __future__ import annotations

import math

import numpy as np

from qtrhlog.conventions import G_M_S2, R_WB_from_euler, ns_from_seconds
from qtrhlog.estimate import inputs_from_arrays, run_estimator
from qtrhlog.estimate.rest_check import REST_TILT_MAX_DEG, rest_periods, rest_tilt_error_deg


def test_rest_periods_are_the_runs() -> None:
    at = np.array([False, True, True, False, True, False, False, True])
    assert rest_periods(at) == [(1, 3), (4, 5), (7, 8)]
    assert rest_periods(np.zeros(4, dtype=bool)) == []


def test_the_rest_error_is_the_angle_between_the_two_gravity_directions() -> None:
    """Closed form: an estimate at roll 0.1 rad against an accelerometer at roll 0.1 rad + 3 deg
    (both at pitch -0.2 rad, yaw irrelevant). A roll step is a rotation by delta about body x, which
    turns gravity's body direction v by ``acos(v_x^2 + (1 - v_x^2) cos delta)``, ``v_x = -sin
    pitch`` (rounding only)."""
    n = 200
    euler = np.tile([0.1, -0.2, 0.4], (n, 1))
    true = np.tile([0.1 + math.radians(3.0), -0.2, 1.3], (n, 1))
    acc = np.einsum("nji,j->ni", R_WB_from_euler(*true.T), np.array([0.0, 0.0, G_M_S2]))
    vx2, d = math.sin(0.2) ** 2, math.radians(3.0)
    expected = math.degrees(math.acos(vx2 + (1 - vx2) * math.cos(d)))
    assert abs(rest_tilt_error_deg(euler, acc, 0, n) - expected) < 1e-9
    assert 2.9 < expected < 3.0


def _rest_motion_rest(rng: np.random.Generator, bias_z_rad_s: float = 0.0, bias_x_rad_s: float = 0.0):
    """8 s at rest, 20 s rolling 0.3 rad at 0.25 Hz (back to level at the end), 10 s at rest; 200 Hz;
    a gyro bias that appears when the motion starts (the first rest cannot see it)."""
    dt = 0.005
    t = np.arange(0, 38.0, dt)
    moving = (t >= 8.0) & (t < 28.0)
    w = 2 * np.pi * 0.25
    roll = np.where(moving, 0.3 * np.sin(w * (t - 8.0)), 0.0)
    tm = t - dt / 2  # the rate over each sample's interval at its middle
    rate = np.where((tm >= 8.0) & (tm < 28.0), 0.3 * w * np.cos(w * (tm - 8.0)), 0.0)
    euler = np.stack([roll, 0 * t, 0 * t], axis=1)
    acc = np.einsum("nji,j->ni", R_WB_from_euler(*euler.T), np.array([0.0, 0.0, G_M_S2]))
    gyro = np.stack([rate, 0 * t, 0 * t], axis=1)
    gyro[moving] += [bias_x_rad_s, 0.0, bias_z_rad_s]
    gyro += 0.002 * rng.standard_normal(gyro.shape)
    acc += 0.02 * rng.standard_normal(acc.shape)
    return inputs_from_arrays(ns_from_seconds(t) + 10**9, gyro, acc, None)


def test_a_filter_that_ignores_the_accelerometer_is_caught_at_the_next_rest(rng: np.random.Generator) -> None:
    """Inverse problem: a 0.02 rad/s roll bias during the motion bends the tilt by ~0.4 rad (23
    deg) over its 20 s. An ekf7 told the accelerometer is 50 m/s^2/sqrt(Hz) noisy cannot correct it
    in time; its NIS stays small (the innovations are well inside so wide an R) and the bias stays
    far below any bound, so nothing but the rest test sees it: it is diverged at the second
    rest's start (~28 s + the 1.5 s rest detection needs). The default filter learns the bias and
    passes."""
    inp = _rest_motion_rest(rng, bias_x_rad_s=0.02)
    deaf = run_estimator("ekf7", inp, {"accel_noise_m_s2_rthz": 50.0, "nis_window_s": 0.0})
    assert deaf.diverged_at_s is not None and 28.0 < deaf.diverged_at_s < 32.0, deaf.diverged_at_s
    note = [n for n in deaf.notes if "at the rest from there" in n]
    assert len(note) == 1 and f"more than {REST_TILT_MAX_DEG:g} deg" in note[0]
    ok = run_estimator("ekf7", inp)
    assert ok.diverged_at_s is None, ok.notes
    smooth = run_estimator("ekf7-rts", inp, {"accel_noise_m_s2_rthz": 50.0, "nis_window_s": 0.0})
    assert smooth.diverged_at_s is not None
