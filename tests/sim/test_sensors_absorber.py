"""The IMU on the absorber mount (issue 5 ``simulate --absorber``, thesis sections 2.5 and 4.5)."""

from __future__ import annotations

import numpy as np
import pytest

from qtrhlog.models.absorber import (
    AbsorberParams,
    filter_base,
    rotational_params,
    transmissibility_base,
    tune,
)
from qtrhlog.sim.sensors import ImuParams, tuned_mount
from qtrhlog.sim.sensors.mount import FastResponse
from qtrhlog.sim.sensors.vibration import rotor_vibration

FS_HZ = 1000.0
TWO_PI = 2 * np.pi
F_TUNED_HZ = 66.7  # ~4000 RPM


@pytest.mark.parametrize(
    "params",
    [
        tune(F_TUNED_HZ, 0.1, 0.03, absorber_zeta=0.05),
        tune(F_TUNED_HZ, 0.1, 0.03),  # undamped absorber: exact notch
        AbsorberParams(0.05, 800.0, 0.3),  # pad only
        AbsorberParams(0.02, 3.0e3, 0.0, 0.004, 600.0, 0.05),
    ],
)
def test_fast_response_equals_model_transmissibility(params):
    # Same rational function, different arithmetic: agreement to rounding (|T| <~ 10 here).
    f = np.concatenate([np.linspace(0.0, 400.0, 4001), [F_TUNED_HZ, params.pad_f_hz]])
    np.testing.assert_allclose(
        FastResponse.of(params)(TWO_PI * f), transmissibility_base(params, f), rtol=1e-9, atol=1e-12
    )


def _fit_phasor(t: np.ndarray, x: np.ndarray, f_hz: float) -> np.ndarray:
    """Least-squares complex amplitude c with x = Im(c e^{i w t}) per column (exact for a pure tone)."""
    w = TWO_PI * f_hz
    design = np.column_stack([np.sin(w * t), np.cos(w * t)])  # Im(c e^{iwt}) = Re c sin + Im c cos
    coef, *_ = np.linalg.lstsq(design, x, rcond=None)
    return coef[0] + 1j * coef[1]


def test_absorber_attenuates_by_the_predicted_transmissibility():
    # One rotor at exactly the tuned frequency, fundamental only.  Same generator seed with and
    # without the mount, so the phases agree: the fitted complex ratio mounted/hard must be
    # T(f_tuned) of each axis (accelerometer: the axis's absorber; gyro: the pad-only rocking mode).
    # Both signals are pure tones, so the fit is exact to rounding: tolerance 1e-9.
    mount = tuned_mount(F_TUNED_HZ)
    n = 3000
    t = np.arange(n) / FS_HZ
    speed = np.full((n, 1), TWO_PI * F_TUNED_HZ)
    kw = dict(vibration_harmonic_weights=(1.0,))
    hard_a, hard_g = rotor_vibration(t, speed, ImuParams(**kw), np.random.default_rng(4))
    mnt_a, mnt_g = rotor_vibration(t, speed, ImuParams(absorber=mount, **kw), np.random.default_rng(4))
    ratio_a = _fit_phasor(t, mnt_a, F_TUNED_HZ) / _fit_phasor(t, hard_a, F_TUNED_HZ)
    ratio_g = _fit_phasor(t, mnt_g, F_TUNED_HZ) / _fit_phasor(t, hard_g, F_TUNED_HZ)
    T_a = np.array([transmissibility_base(p, F_TUNED_HZ) for p in mount.axes()])
    T_g = np.array([transmissibility_base(rotational_params(p), F_TUNED_HZ) for p in mount.axes()])
    np.testing.assert_allclose(ratio_a, T_a, rtol=1e-9)
    np.testing.assert_allclose(ratio_g, T_g, rtol=1e-9)
    # and it is an attenuation worth having: RMS ratio equals |T| (< 0.1 for the default device)
    np.testing.assert_allclose(mnt_a.std(axis=0) / hard_a.std(axis=0), np.abs(T_a), rtol=1e-3)
    assert np.all(np.abs(T_a) < 0.1)


def test_per_sinusoid_filtering_matches_time_domain_mount():
    # Quasi-steady per-sinusoid filtering (mount.py) against the mount's own discretised filter
    # (models.absorber.filter_base: bilinear, pre-warped at the absorber frequency = the tuned
    # frequency, so exact there).  After the start-up transient has decayed (slowest mode ~ 14 1/s
    # for a 22 Hz pad with zeta 0.1: e^{-14 * 3} ~ 1e-18) the two agree to rounding.
    mount = tuned_mount(F_TUNED_HZ)
    n = 5000
    t = np.arange(n) / FS_HZ
    speed = np.full((n, 1), TWO_PI * F_TUNED_HZ)
    kw = dict(vibration_harmonic_weights=(1.0,))
    hard, _ = rotor_vibration(t, speed, ImuParams(**kw), np.random.default_rng(8))
    mnt, _ = rotor_vibration(t, speed, ImuParams(absorber=mount, **kw), np.random.default_rng(8))
    settled = t > 3.0
    for j, p in enumerate(mount.axes()):
        y = filter_base(p, hard[:, j], FS_HZ)
        np.testing.assert_allclose(y[settled], mnt[settled, j], atol=1e-9 * np.abs(hard[:, j]).max())


def test_absorber_does_not_touch_the_rigid_body_signal():
    # With the motors off the mount changes nothing (vibration-only filtering, DC gain 1).
    from qtrhlog.sim.sensors import measure_imu

    n = 500
    t = np.arange(n) / FS_HZ
    R = np.broadcast_to(np.eye(3), (n, 3, 3))
    z = np.zeros((n, 3))
    off = np.zeros((n, 4))
    a = measure_imu(t, R, z, z, off, ImuParams(), np.random.default_rng(1))
    b = measure_imu(t, R, z, z, off, ImuParams(absorber=tuned_mount(F_TUNED_HZ)), np.random.default_rng(1))
    np.testing.assert_array_equal(a.accel_m_s2, b.accel_m_s2)


def test_sensor_lowpass_is_a_second_order_butterworth_on_the_vibration():
    # |H(f)| = 1 / sqrt(1 + (f/fc)^4) (closed form of the 2nd-order Butterworth), alone and in
    # series with the mount (responses multiply).  Pure tones: the fitted phasor ratio is exact.
    fc, f = 50.0, 70.0
    n = 3000
    t = np.arange(n) / FS_HZ
    speed = np.full((n, 1), TWO_PI * f)
    kw = dict(vibration_harmonic_weights=(1.0,))
    hard, _ = rotor_vibration(t, speed, ImuParams(**kw), np.random.default_rng(6))
    lp, _ = rotor_vibration(t, speed, ImuParams(accel_lowpass_hz=fc, **kw), np.random.default_rng(6))
    ratio = _fit_phasor(t, lp, f) / _fit_phasor(t, hard, f)
    np.testing.assert_allclose(np.abs(ratio), 1 / np.sqrt(1 + (f / fc) ** 4), rtol=1e-9)
    mount = tuned_mount(F_TUNED_HZ)
    both, _ = rotor_vibration(
        t, speed, ImuParams(accel_lowpass_hz=fc, absorber=mount, **kw), np.random.default_rng(6)
    )
    ratio_both = _fit_phasor(t, both, f) / _fit_phasor(t, hard, f)
    T = np.array([transmissibility_base(p, f) for p in mount.axes()])
    np.testing.assert_allclose(ratio_both, ratio * T, rtol=1e-9)
