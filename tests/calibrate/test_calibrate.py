"""Inverse tests: inject a misalignment, a gyro bias and a static window; calibration recovers them.

Tolerances (derivations):

* Gyro bias. Over the N static samples the mean of ``b + n``, n white with std sigma_g, is
  ``N(b, sigma_g^2 / N)``. We assert ``|b_hat - b| < 4 sigma_g / sqrt(N)`` per axis: a false failure
  has probability 6e-5 per axis for a random seed (the seed is fixed, so the test is
  deterministic; 4 sigma leaves room to change it).
* Tilt. The mean specific force ``g z + e``, with e of per-axis std ``s = sigma_a / sqrt(N)``, tilts
  by ``|e_perp| / g``: e_perp is a 2-D Gaussian, |e_perp| Rayleigh with scale s, and
  ``P(|e_perp| > 4 s) = exp(-8) = 3e-4``. So the residual tilt after correction must be below
  ``4 sigma_a / (g sqrt(N))``.
* The rotation about gravity is unobservable: ``R_correction`` is minimal, so its rotation vector
  has no component along the expected direction (to rounding, 1e-12).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from synth import random_tilt, synthetic_log

from qtrhlog.calibrate import (
    CalibrationParams,
    NoStaticWindowError,
    TiltReference,
    apply_calibration,
    calibrate,
    detect_static_window,
)
from qtrhlog.conventions import G_M_S2, R_WB_from_euler, ns_from_seconds
from qtrhlog.errors import InputError, UsageError
from qtrhlog.records import AttitudeStream, Calibration

SIG_G, SIG_A = 0.003, 0.02


def test_recovers_injected_gyro_bias_and_tilt(rng):
    R_mis = random_tilt(rng)
    bias = np.array([0.012, -0.021, 0.0047])
    log = synthetic_log(
        rng, R_mis=R_mis, gyro_bias_rad_s=bias, sigma_gyro_rad_s=SIG_G, sigma_accel_m_s2=SIG_A
    )
    cal = calibrate(log)
    n = cal.static_window.n_samples
    assert np.all(np.abs(cal.gyro_bias - bias) < 4 * SIG_G / math.sqrt(n))
    # corrected gravity direction: R_corr @ R_mis @ z must be z within the tilt tolerance
    z = np.array([0.0, 0.0, 1.0])
    residual = math.acos(min(1.0, float(cal.R_correction_matrix @ R_mis @ z @ z)))
    assert residual < 4 * SIG_A / (G_M_S2 * math.sqrt(n))
    # the injected tilt is much larger than the tolerance, so this is not trivially satisfied
    assert math.acos(float(R_mis @ z @ z)) > 20 * 4 * SIG_A / (G_M_S2 * math.sqrt(n))
    # unresolved yaw: no rotation about the expected direction
    rv = Rotation.from_matrix(cal.R_correction_matrix).as_rotvec()
    assert abs(rv @ z) < 1e-12
    # the reported standard errors agree with sigma/sqrt(N) (sample std of N >= 500: within 10 %)
    np.testing.assert_allclose(cal.gyro_bias_stderr_rad_s, SIG_G / math.sqrt(n), rtol=0.1)
    np.testing.assert_allclose(cal.misalignment_stderr_rad, SIG_A / (G_M_S2 * math.sqrt(n)), rtol=0.1)
    np.testing.assert_allclose(cal.gyro_noise_rad_s, SIG_G, rtol=0.1)
    assert cal.accel_norm_ok and cal.bias_resolved
    assert any("unobservable" in a for a in cal.assumptions)


def test_misalignment_angles_match_eq_4_3_reading(rng):
    # a pure pitch misalignment of 2 deg: the level sensor reads acc_x = -g sin(2 deg) -> pitch +2 deg
    R_mis = Rotation.from_euler("y", math.radians(2.0)).as_matrix().T
    log = synthetic_log(rng, R_mis=R_mis, sigma_gyro_rad_s=SIG_G, sigma_accel_m_s2=SIG_A)
    cal = calibrate(log)
    tol = 4 * cal.misalignment_stderr_rad
    assert cal.misalignment_pitch_rad == pytest.approx(math.radians(2.0), abs=tol)
    assert cal.misalignment_roll_rad == pytest.approx(0.0, abs=tol)


def test_static_window_found_before_injected_motion(rng):
    log = synthetic_log(rng, static_until_s=4.0)
    det = detect_static_window(log)
    w = det.window
    assert w is not None
    # centred 0.5 s windows: the motion at 4.0 s is seen from 4.0 - 0.25 s on
    assert 0.0 <= w.t_start_s < 0.01
    assert 4.0 - 0.25 - 0.05 <= w.t_end_s <= 4.0
    assert w.n_samples == pytest.approx(w.t_end_s * 200, abs=2)
    assert w.first_motion_s == pytest.approx(3.75, abs=0.05)


def test_static_window_stops_at_motors_and_ignores_a_short_bump(rng):
    log = synthetic_log(rng, static_until_s=6.0, motors_on_s=3.0, blip_at_s=1.0)
    w = detect_static_window(log).window
    assert w is not None and w.motors_used
    # the longest stretch before take-off (motors on at 3 s): the bump at 1.0 s splits off a shorter one
    assert 1.1 < w.t_start_s < 1.5
    assert 2.9 < w.t_end_s <= 3.0


def test_no_static_window_raises_and_says_why(rng):
    log = synthetic_log(rng, static_until_s=0.0)
    det = detect_static_window(log)
    assert det.window is None and det.reason
    with pytest.raises(NoStaticWindowError):
        calibrate(log)


def test_short_window_verdict(rng):
    # 1.2 s at 200 Hz, sigma 0.02 rad/s: stderr ~ 0.02/sqrt(240) = 1.3e-3 < 0.1 deg/s = 1.75e-3 ...
    # ... but a target of 1e-3 rad/s is not met: the verdict must say so and quantify it
    log = synthetic_log(rng, static_until_s=1.5, sigma_gyro_rad_s=0.02)
    cal = calibrate(log, CalibrationParams(target_bias_stderr_rad_s=1e-3))
    assert not cal.bias_resolved
    assert any("too short to resolve the bias below" in v for v in cal.verdicts)


def test_correlated_noise_is_flagged(rng):
    # AR(1) noise with rho = 0.98: variance of the mean is (1+rho)/(1-rho) = 99 x the white figure,
    # so the batch-means stderr must come out well above sigma/sqrt(N)
    log = synthetic_log(rng, static_until_s=8.0, sigma_gyro_rad_s=0.0)
    n = len(log.imu)
    e = np.zeros((n, 3))
    w = rng.normal(0.0, 0.003, (n, 3))
    for k in range(1, n):
        e[k] = 0.98 * e[k - 1] + w[k]
    imu = type(log.imu)(t_ns=log.imu.t_ns, gyro_rad_s=log.imu.gyro_rad_s + e, accel_m_s2=log.imu.accel_m_s2)
    cal = calibrate(log.replace(imu=imu), static_window=None)
    ratio = np.array(cal.gyro_bias_stderr_batch_rad_s) / np.array(cal.gyro_bias_stderr_rad_s)
    assert np.all(ratio > 2.0)
    assert any("correlated" in v for v in cal.verdicts)


def test_tilt_reference_uses_reference_attitude_at_rest(rng):
    # the rig stands at roll 3 deg, pitch -2 deg, with a perfectly aligned sensor: with the reference
    # as expected direction the misalignment must vanish; with "level" it absorbs the stand's tilt
    roll, pitch = math.radians(3.0), math.radians(-2.0)
    R_stand = R_WB_from_euler(roll, pitch, 0.0)
    log = synthetic_log(rng, R_mis=R_stand.T)  # acc = R^T g z at rest
    ref = AttitudeStream(
        t_ns=ns_from_seconds(np.arange(0, 10, 0.01)),
        euler_rad=np.tile([roll, pitch, np.nan], (1000, 1)),
        source="potentiometers",
    )
    log = log.replace(reference=ref)
    cal_ref = calibrate(log, CalibrationParams(tilt_reference=TiltReference.REFERENCE))
    tol = 4 * cal_ref.misalignment_stderr_rad
    assert abs(cal_ref.misalignment_roll_rad) < tol and abs(cal_ref.misalignment_pitch_rad) < tol
    cal_lvl = calibrate(log)
    assert cal_lvl.misalignment_roll_rad == pytest.approx(roll, abs=tol)
    assert cal_lvl.misalignment_pitch_rad == pytest.approx(pitch, abs=tol)


def test_apply_calibration_corrects_and_marks_the_log(rng):
    R_mis = random_tilt(rng)
    bias = np.array([0.01, 0.02, -0.03])
    log = synthetic_log(rng, R_mis=R_mis, gyro_bias_rad_s=bias)
    cal = calibrate(log)
    out = apply_calibration(log, cal)
    w = cal.static_window
    static = out.imu.between(w.t_start_ns, w.t_end_ns + 1)
    n = len(static)
    np.testing.assert_allclose(static.gyro_rad_s.mean(axis=0), 0.0, atol=1e-12)  # exactly the mean removed
    a = static.accel_m_s2.mean(axis=0)
    assert abs(a[0]) < 1e-9 and abs(a[1]) < 1e-9  # the mean direction maps exactly onto z
    assert "qtrhlog.calibration" in out.metadata
    np.testing.assert_allclose(
        json.loads(out.metadata["qtrhlog.calibration"]["gyro_bias_rad_s"]), cal.gyro_bias
    )
    np.testing.assert_allclose(
        log.imu.gyro_rad_s[:n].mean(axis=0), cal.gyro_bias, atol=1e-12
    )  # input untouched
    with pytest.raises(UsageError):
        apply_calibration(out, cal)


def test_json_round_trip(rng):
    cal = calibrate(synthetic_log(rng, R_mis=random_tilt(rng), gyro_bias_rad_s=(0.01, 0, 0)))
    text = cal.to_json()
    d = json.loads(text)
    assert d["format"] == "qtrhlog-calibration" and d["accel"]["misalignment_yaw_rad"] is None
    back = Calibration.from_json(text)
    np.testing.assert_allclose(back.R_correction_matrix, cal.R_correction_matrix, rtol=0, atol=1e-15)
    assert back.gyro_bias_rad_s == cal.gyro_bias_rad_s
    assert back.static_window == cal.static_window
    assert back.verdicts == cal.verdicts


def test_bad_calibration_files_are_input_errors():
    with pytest.raises(InputError):
        Calibration.from_json("not json")
    with pytest.raises(InputError):
        Calibration.from_json('{"format": "something else"}')
    bad = {
        "format": "qtrhlog-calibration",
        "version": 1,
        "accel": {"R_correction": [[2, 0, 0], [0, 1, 0], [0, 0, 1]]},
        "gyro": {"bias_rad_s": [0, 0, 0]},
    }
    with pytest.raises(InputError):
        Calibration.from_json(json.dumps(bad))
