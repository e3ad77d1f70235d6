"""kf1d (eqs. 4.20-4.21): steady-state gain = discrete Riccati solution; bias recovery."""

from __future__ import annotations

import numpy as np
import pytest
from _synth import STILL, Motion, synth
from scipy.linalg import solve_discrete_are

from qtrhlog.estimate import run_estimator


def riccati_gain(dt, q_angle, q_bias, r):
    """Steady-state Kalman gain of x = [theta, b]: F = [[1, -dt], [0, 1]], H = [1, 0],
    Q = diag(q_angle dt, q_bias dt). solve_discrete_are(F^T, H^T, Q, R) is the prior covariance."""
    F = np.array([[1.0, -dt], [0.0, 1.0]])
    H = np.array([[1.0, 0.0]])
    Q = np.diag([q_angle * dt, q_bias * dt])
    P = solve_discrete_are(F.T, H.T, Q, np.array([[r]]))
    return (P @ H.T / (H @ P @ H.T + r)).ravel(), P


@pytest.mark.parametrize("q_angle, q_bias, r", [(1e-3, 1e-4, 1e-3), (1e-2, 1e-2, 1e-2)])
def test_steady_state_gain_is_riccati(q_angle, q_bias, r):
    """The Riccati recursion converges like lambda^(2k), lambda the spectral radius of the
    closed loop (I - K H) F; n is checked to bring that below 1e-12 before comparing at 1e-9."""
    n = 60000
    K, _ = riccati_gain(1e-3, q_angle, q_bias, r)
    F = np.array([[1.0, -1e-3], [0.0, 1.0]])
    lam = max(abs(np.linalg.eigvals((np.eye(2) - np.outer(K, [1.0, 0.0])) @ F)))
    assert lam ** (2 * n) < 1e-12
    s = synth(n, motion=STILL, with_mag=False)
    e = run_estimator("kf1d", s.log(), {"q_angle": q_angle, "q_bias": q_bias, "r_meas": r})
    gain = e.extras["kalman_gain"][-1]
    np.testing.assert_allclose(gain[[0, 1]], K, rtol=1e-9)
    np.testing.assert_allclose(gain[[2, 3]], K, rtol=1e-9)


def test_recovers_constant_bias(rng):
    """Inject bias b on x and y. Tolerance from the Riccati posterior covariance of the bias with the
    filter's noise model equal to the simulation's (angle noise of the accelerometer measurement
    ~ sigma_acc/g rad per sample, gyro noise sigma_w per sample -> q_angle = sigma_w^2 dt): the
    error is N(0, P_bb); 4 sigma fails with probability 6e-5 (and the seed is fixed)."""
    dt, sig_w, sig_acc = 1e-3, 0.01, 0.1
    b = (0.02, -0.015, 0.0)
    s = synth(
        60000,
        motion=Motion(amp=(0.05, 0.05, 0.0)),
        rng=rng,
        gyro_noise=sig_w,
        acc_noise=sig_acc,
        bias=b,
        with_mag=False,
    )
    r = (sig_acc / 9.81) ** 2
    q_angle = sig_w**2 * dt
    e = run_estimator("kf1d", s.log(), {"q_angle": q_angle, "q_bias": 1e-10, "r_meas": r})
    _, P = riccati_gain(dt, q_angle, 1e-10, r)
    sd_b = np.sqrt(P[1, 1])
    assert sd_b < 2e-3  # the bound is informative: well below the injected 0.015-0.02 rad/s
    err = e.gyro_bias_rad_s[-1, :2] - np.array(b[:2])
    assert np.all(np.abs(err) < 4 * sd_b), (err, sd_b)
