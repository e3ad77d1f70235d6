"""Numerical health of the estimators on hostile input: the EKFs keep a symmetric positive-definite
covariance and orthonormal rotation rows over 1e5 adversarial steps (the 1e7-step run is
``bench/ekf_health.py``), divergence is detected and reported with its time, pitch at ±90° gives
no NaN, and yaw wraps at ±π."""

from __future__ import annotations

import numpy as np
import pytest
from ekf_health import (
    S_ASYM,
    S_DIVERGED,
    S_NOT_PD,
    S_R2,
    S_R2R3,
    S_R3,
    S_STEPS,
    S_TRACE,
    adversarial_chunk,
    health7,
    health9,
    new_stats,
    run_health,
)

from qtrhlog.conventions import G_M_S2, ns_from_seconds
from qtrhlog.estimate import EkfParams, available_estimators, inputs_from_arrays, run_estimator
from qtrhlog.estimate.ekf_fast import ekf7_kernel, ekf9_kernel
from qtrhlog.estimate.ekf_params import ekf7_initial, ekf9_initial
from qtrhlog.estimate.inputs import initial_rows
from qtrhlog.records import FlightLog, ImuStream

# Tolerances. The predict (F P F^T + Q, both triangles written from the same products) and the
# sequential Joseph update write P[i, j] and P[j, i] from identical expressions, so symmetry is
# exact in IEEE arithmetic (observed: 0); 1e-12 relative leaves room for FMA contraction by the
# compiler. The rows are renormalised after every step, so their norm is 1 to a few ulp (observed
# 3.3e-16); 1e-12 likewise.
SYM_TOL = 1e-12
ORTHO_TOL = 1e-12


@pytest.mark.parametrize("nx", [7, 9])
def test_harness_is_the_kernel(nx: int, rng) -> None:
    """The health harness runs exactly the fast kernel's step (outputs equal to the last bit)."""
    t, gyro, acc, mag = adversarial_chunk(rng, 5_000, 0.0)
    p = EkfParams()
    inp = inputs_from_arrays(ns_from_seconds(t), gyro, acc, mag)
    rho2, rho3, k0 = initial_rows(inp, p.init_samples)
    x0, P0 = (ekf7_initial if nx == 7 else ekf9_initial)(p, rho2, rho3)
    n = t.size
    ref = np.empty((n, 6)), np.empty((n, 3)), np.empty((n, nx))
    got = np.empty((n, 6)), np.empty((n, 3)), np.empty((n, nx))
    stats = new_stats()
    if nx == 7:
        d_ref = ekf7_kernel(inp.t_s, gyro, acc, mag, p.vector(), x0, P0, rho2, k0, *ref)
        d_got = health7(
            inp.t_s,
            gyro,
            acc,
            mag,
            p.vector(),
            x0.copy(),
            P0.copy(),
            rho2.copy(),
            np.zeros(1),
            k0,
            0,
            *got,
            stats,
        )
    else:
        d_ref = ekf9_kernel(inp.t_s, gyro, acc, mag, p.vector(), x0, P0, k0, *ref)
        d_got = health9(
            inp.t_s, gyro, acc, mag, p.vector(), x0.copy(), P0.copy(), np.zeros(1), k0, 0, *got, stats
        )
    assert d_ref == d_got == -1
    valid = np.isfinite(ref[0][:, 0])
    for a, b in zip(ref, got, strict=True):
        np.testing.assert_array_equal(a[valid], b[valid])


@pytest.mark.parametrize("nx", [7, 9])
def test_covariance_stays_spd_and_rows_orthonormal_over_1e5_adversarial_steps(nx: int) -> None:
    stats, _ = run_health(nx, 100_000, np.random.default_rng(7))
    assert stats[S_DIVERGED] == -1
    assert stats[S_STEPS] > 99_900
    assert stats[S_NOT_PD] == 0
    assert stats[S_ASYM] <= SYM_TOL
    assert stats[S_R3] <= ORTHO_TOL
    if nx == 9:
        assert stats[S_R2] <= ORTHO_TOL and stats[S_R2R3] <= ORTHO_TOL
    assert stats[S_TRACE] < EkfParams().max_cov_trace


def _still_log(n: int, accel: np.ndarray, gyro: np.ndarray | None = None, dt: float = 0.004) -> FlightLog:
    t = ns_from_seconds(np.arange(n) * dt)
    g = np.zeros((n, 3)) if gyro is None else gyro
    return FlightLog(imu=ImuStream(t, g, np.broadcast_to(accel, (n, 3)).copy()))


@pytest.mark.parametrize("name", ["ekf7", "ekf9"])
def test_divergence_is_detected_and_reported_with_its_time(name: str) -> None:
    n = 2000
    gyro = np.zeros((n, 3))
    k = 1234
    gyro[k, 0] = 1e300  # a rate no sensor reports: the state overflows at this sample
    log = _still_log(n, np.array([0.0, 0.0, G_M_S2]), gyro)
    est = run_estimator(name, log)
    t_k = (log.imu.t_ns[k] - log.imu.t_ns[0]) / 1e9
    assert est.diverged_at_s == pytest.approx(t_k, abs=1e-9)
    e = est.euler_rad
    assert np.all(np.isfinite(e[:k])) and np.all(np.isnan(e[k:]))  # stops cleanly, NaN after
    assert any("diverged at t" in note for note in est.notes)


@pytest.mark.parametrize("name", [n for n in available_estimators() if n not in ("gyro", "cf-thermopile")])
@pytest.mark.parametrize("pitch_sign", [1.0, -1.0])
def test_pitch_at_90_degrees_gives_no_nan(name: str, pitch_sign: float) -> None:
    # nose straight down (qtrhlog pitch +90 deg) or up: specific force g*[r31, r32, r33] = (-+g, 0, 0)
    log = _still_log(1500, np.array([-pitch_sign * G_M_S2, 0.0, 0.0]))
    est = run_estimator(name, log)
    e = est.euler_rad
    assert np.all(np.isfinite(e[:, :2])), name
    # converged there (the comparators start level and take a few hundred samples to get there)
    assert np.max(np.abs(e[-500:, 1] - pitch_sign * np.pi / 2)) < 0.05, name
    assert any(note.startswith("gimbal-lock region") for note in est.notes), name


@pytest.mark.parametrize("name", ["gyro", "cf", "ekf7", "ekf9"])
def test_yaw_wraps_at_pi(name: str) -> None:
    rate = 2.0  # rad/s about body z while level: yaw passes ±pi about 6 times in 20 s
    n = 5000
    gyro = np.zeros((n, 3))
    gyro[:, 2] = rate
    log = _still_log(n, np.array([0.0, 0.0, G_M_S2]), gyro)
    yaw = run_estimator(name, log).euler_rad[:, 2]
    ok = np.isfinite(yaw)
    assert ok.sum() > n - 100
    assert np.all(yaw[ok] >= -np.pi) and np.all(yaw[ok] <= np.pi)
    steps = np.diff(yaw[ok])
    assert np.count_nonzero(np.abs(steps) > np.pi) >= 5  # wrapped, not unbounded
    unwrapped_rate = np.median(np.diff(np.unwrap(yaw[ok]))) / 0.004
    assert unwrapped_rate == pytest.approx(rate, rel=0.02)
