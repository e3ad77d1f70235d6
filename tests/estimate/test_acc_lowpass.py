"""The zero-phase accelerometer low-pass in the almost-inertial frame (:mod:`qtrhlog.estimate.
acc_lowpass`) and the smoother's ``acc_lowpass_s`` option that uses it."""

from __future__ import annotations

import numpy as np
import pytest
from _synth import Motion, synth
from scipy.spatial.transform import Rotation

from qtrhlog.conventions import R_WB_from_euler
from qtrhlog.errors import UsageError
from qtrhlog.estimate import inputs_from_arrays, run_estimator
from qtrhlog.estimate.acc_lowpass import inertial_lowpass
from qtrhlog.estimate.smoother import RtsParams


def test_a_world_fixed_vector_passes_unchanged_under_rotation() -> None:
    """A body turning at a constant rate sees a world-fixed vector as ``R(t)^T v_W`` (scipy as the
    oracle of the rotation); carried by the same rate, the low-pass of that is the vector itself:
    the filter holds a world-fixed input exactly. Tolerance: rounding of 3000 exact steps,
    ~ n eps |v| = 7e-12 m/s^2, bounded at 1e-9."""
    dt, n = 0.005, 3000
    w_B = np.array([0.8, -0.5, 1.7])
    t = np.arange(n) * dt
    R = Rotation.from_euler("xyz", [0.3, -0.2, 1.0]) * Rotation.from_rotvec(t[:, None] * w_B)
    v_W = np.array([1.0, -2.0, 9.81])
    acc = R.inv().apply(v_W)
    out = inertial_lowpass(t, np.tile(w_B, (n, 1)), acc, 0.7)
    np.testing.assert_allclose(out, acc, rtol=0, atol=1e-9)


def test_zero_phase_gain_of_a_sinusoid() -> None:
    """Without rotation the filter is a first-order low-pass forward, the same backward: in
    steady state a sinusoid comes out scaled by ``|H|^2`` and not shifted, ``H(z) = b / (1 - (1 -
    b) z^-1)``, ``b = dt/(tau + dt)`` (the discrete form, exact; the continuous 1/(1 + (w tau)^2)
    differs by O(w dt)). Compared over the middle of a 40 s record, where the edge transients
    (1 - b)^k are below 1e-16."""
    dt, tau, f = 0.01, 0.5, 0.4
    t = np.arange(4000) * dt
    x = np.sin(2 * np.pi * f * t)
    acc = np.stack([x, 0.5 * x, np.full_like(x, 9.81)], axis=1)
    out = inertial_lowpass(t, np.zeros_like(acc), acc, tau)
    b = dt / (tau + dt)
    H = b / (1 - (1 - b) * np.exp(-2j * np.pi * f * dt))
    mid = slice(1500, 2500)
    np.testing.assert_allclose(out[mid, 0], abs(H) ** 2 * x[mid], rtol=0, atol=1e-9)
    np.testing.assert_allclose(out[mid, 1], 0.5 * abs(H) ** 2 * x[mid], rtol=0, atol=1e-9)
    np.testing.assert_allclose(out[:, 2], 9.81, rtol=1e-12)


def test_a_non_finite_sample_comes_out_nan_and_the_rest_carries_over_it() -> None:
    """A NaN gyro sample is skipped (its row NaN); a constant input stays constant across it."""
    t = np.arange(200) * 0.01
    acc = np.tile([0.1, -0.2, 9.8], (200, 1))
    gyro = np.zeros((200, 3))
    gyro[50] = np.nan
    out = inertial_lowpass(t, gyro, acc, 1.0)
    assert np.isnan(out[50]).all()
    ok = np.arange(200) != 50
    np.testing.assert_allclose(out[ok], acc[ok], rtol=1e-12)
    with pytest.raises(UsageError, match="time constant"):
        inertial_lowpass(t, gyro, acc, 0.0)


def test_smoother_option_removes_translations_from_the_tilt(rng: np.random.Generator) -> None:
    """Inverse problem: a rotating IMU that also shakes back and forth (world-frame acceleration
    3 m/s^2 at 1.3 and 1.1 Hz, zero mean, as in BROAD's translation trials), with a gyro bias.
    The smoother's own tilt response already attenuates the shaking; with ``acc_lowpass_s`` =
    2 s the accelerometer is attenuated by a further |H|^2 = 1/(1 + (2 pi 1.1 2)^2) = 5e-3 before
    the filter sees it. Measured over the middle (5 s from each end): tilt RMS 0.065 -> 0.034
    deg; asserted below 0.7 of it (a margin for the draw)."""
    dt, n = 0.004, 10_000
    s = synth(n, dt, Motion(), rng=rng, gyro_noise=0.003, acc_noise=0.05, bias=(0.01, -0.02, 0.005))
    t = np.arange(n) * dt
    a_W = 3.0 * np.stack([np.sin(2 * np.pi * 1.3 * t), np.cos(2 * np.pi * 1.1 * t), 0 * t], axis=1)
    R = R_WB_from_euler(*s.euler_true.T)
    acc = s.acc + np.einsum("nji,nj->ni", R, a_W)
    inp = inputs_from_arrays(s.t_ns, s.gyro, acc, s.mag)
    plain = run_estimator("ekf7-rts", inp)
    lp = run_estimator("ekf7-rts", inp, {"acc_lowpass_s": 2.0})

    def tilt_rms(e: np.ndarray) -> float:
        mid = slice(1250, n - 1250)  # 5 s from each end: the low-pass's one-sided edges
        return float(np.sqrt(np.mean((e[mid, :2] - s.euler_true[mid, :2]) ** 2)))

    assert lp.diverged_at_s is None
    e_lp, e_plain = tilt_rms(lp.euler_rad), tilt_rms(plain.euler_rad)
    assert e_lp < 0.7 * e_plain, (e_lp, e_plain)
    assert any("almost-inertial frame (tau = 2 s" in note for note in lp.notes)
    assert not any("almost-inertial" in note for note in plain.notes)
    assert lp.params["acc_lowpass_s"] == 2.0
    with pytest.raises(UsageError, match="acc_lowpass_s"):
        RtsParams(acc_lowpass_s=-1.0)
