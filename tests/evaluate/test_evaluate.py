"""Evaluation against closed forms: constant errors, wrapping, absent axes, injected latency, NEES."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from qtrhlog.conventions import ns_from_seconds, quat_xyzw_from_euler
from qtrhlog.evaluate import (
    angle_errors_rad,
    axis_metrics,
    estimate_latency,
    evaluate,
    evaluate_alpha_sweep,
    vibration_mask,
)
from qtrhlog.records import (
    AttitudeEstimate,
    AttitudeStream,
    FlightLog,
    ImuStream,
    MagStream,
    MotorStream,
    StaticWindow,
    TruthStream,
)


def _smooth_motion(rng, t_s, amp_rad=0.3, f_max_hz=2.0, n_tones=20):
    """Band-limited random roll/pitch motion: 20 tones between 0.1 Hz and f_max_hz, random phases."""
    f = rng.uniform(0.1, f_max_hz, (n_tones, 2))
    ph = rng.uniform(0, 2 * np.pi, (n_tones, 2))
    x = np.sin(2 * np.pi * f[None] * t_s[:, None, None] + ph[None]).sum(axis=1)
    return amp_rad * x / x.std(axis=0)


def _imu_log(t_s, **streams):
    n = t_s.size
    imu = ImuStream(
        t_ns=ns_from_seconds(t_s), gyro_rad_s=np.zeros((n, 3)), accel_m_s2=np.tile([0, 0, 9.81], (n, 1))
    )
    return FlightLog(imu=imu, **streams)


def _estimate(t_s, euler, **kw):
    return AttitudeEstimate(
        estimator=kw.pop("name", "test"),
        params={},
        attitude=AttitudeStream(t_ns=ns_from_seconds(t_s), euler_rad=euler, source="test"),
        **kw,
    )


def test_constant_error_gives_rms_equal_mean_equal_max():
    t = np.arange(0, 5, 0.01)
    ref = np.column_stack([np.sin(t), 0.2 * np.cos(t), np.full(t.size, np.nan)])
    est = ref + np.array([0.03, -0.01, 0.0])
    log = _imu_log(t, reference=AttitudeStream(t_ns=ns_from_seconds(t), euler_rad=ref, source="pots"))
    ev = evaluate(_estimate(t, np.nan_to_num(est)), log)
    r, p = ev.axes["roll"], ev.axes["pitch"]
    for m, c in ((r, 0.03), (p, -0.01)):
        assert m.rms == pytest.approx(abs(c), rel=1e-9)
        assert m.mean == pytest.approx(c, rel=1e-9)
        assert m.max_abs == pytest.approx(abs(c), rel=1e-9)
        assert m.p95 == pytest.approx(abs(c), rel=1e-9)
    # potentiometer rig: yaw is not measured and must be reported absent, not as zero error
    assert ev.axes["yaw"] is None and ev.absent_axes == ("yaw",)
    d = ev.to_dict()
    assert d["metrics"]["yaw"] is None and set(d["metrics"]["roll"]) >= {
        "rms_rad",
        "max_abs_rad",
        "mean_rad",
        "p95_rad",
    }
    json.dumps(d, allow_nan=False)


def test_wrapping_at_pi():
    e = angle_errors_rad(
        np.array([math.pi - 0.01, -math.pi + 0.01]), np.array([-math.pi + 0.01, math.pi - 0.01])
    )
    np.testing.assert_allclose(e, [-0.02, 0.02], atol=1e-12)
    m = axis_metrics(e)
    assert m.rms == pytest.approx(0.02) and m.mean == pytest.approx(0.0, abs=1e-12)


def test_yaw_crossing_pi_interpolates_through_pi():
    # reference at 10 Hz, estimate at 100 Hz, yaw sweeping through +-pi: the interpolated estimate
    # must not pass through 0 between samples, so the error stays the injected constant
    t = np.arange(0, 4, 0.01)
    yaw = np.angle(np.exp(1j * (math.pi - 1.0 + 0.5 * t)))
    est = np.column_stack([np.zeros_like(t), np.zeros_like(t), np.angle(np.exp(1j * (yaw + 0.01)))])
    tr = t[::10]
    ref = AttitudeStream(t_ns=ns_from_seconds(tr), euler_rad=np.column_stack([0 * tr, 0 * tr, yaw[::10]]))
    ev = evaluate(_estimate(t, est), _imu_log(t, reference=ref), phases=False, align_yaw=False)
    assert ev.axes["yaw"].max_abs == pytest.approx(0.01, abs=1e-9)


@pytest.mark.parametrize("delay_s", [0.037, -0.021])
def test_latency_recovers_injected_delay(rng, delay_s):
    # Reference at 100 Hz, estimate = reference delayed by delay_s at 1 kHz. The correlation peak of a
    # 2 Hz band-limited motion is ~100 ms wide, much wider than the 10 ms grid, so the parabola through
    # the three top samples locates it to a small fraction of a step; we allow a quarter step (2.5 ms),
    # half of what the bare argmax guarantees.
    t = np.arange(0, 30, 0.001)
    motion = _smooth_motion(rng, t)
    tr = t[::10]
    ref = AttitudeStream(
        t_ns=ns_from_seconds(tr), euler_rad=np.column_stack([motion[::10], np.zeros(tr.size)])
    )
    te = t + delay_s
    est = AttitudeStream(t_ns=ns_from_seconds(te), euler_rad=np.column_stack([motion, np.zeros(t.size)]))
    lat = estimate_latency(est, ref)
    assert lat.grid_dt_s == pytest.approx(0.01)
    assert lat.latency_s == pytest.approx(delay_s, abs=0.25 * lat.grid_dt_s)
    assert lat.peak_correlation > 0.95 and set(lat.axes) == {"roll", "pitch"}
    # compensation removes the error a pure delay causes; by default it is only reported
    log = _imu_log(t, reference=ref)
    e = AttitudeEstimate(estimator="delayed", params={}, attitude=est)
    plain = evaluate(e, log, phases=False)
    comp = evaluate(e, log, compensate_latency=True, phases=False)
    assert not plain.latency.compensated and comp.latency.compensated
    assert comp.axes["roll"].rms < 0.05 * plain.axes["roll"].rms


def test_a_latency_indistinguishable_from_zero_is_not_compensated(rng):
    """--compensate-latency shifts only by a significant lag: an estimate with none (the reference
    itself, plus white noise) measures a lag within its standard error, and shifting by that
    would add error; it is left as it is and the note says why."""
    t = np.arange(0, 30, 0.001)
    motion = _smooth_motion(rng, t)
    tr = t[::10]
    ref = AttitudeStream(
        t_ns=ns_from_seconds(tr), euler_rad=np.column_stack([motion[::10], np.zeros(tr.size)])
    )
    noisy = np.column_stack([motion + 1e-3 * rng.standard_normal(motion.shape), np.zeros(t.size)])
    e = AttitudeEstimate(
        estimator="on time", params={}, attitude=AttitudeStream(t_ns=ns_from_seconds(t), euler_rad=noisy)
    )
    comp = evaluate(e, _imu_log(t, reference=ref), compensate_latency=True, phases=False)
    assert comp.latency.significant is False, comp.latency
    assert not comp.latency.compensated
    assert any("not compensated: not significantly different from 0" in n for n in comp.notes)


def test_latency_not_estimable_without_motion():
    t = np.arange(0, 10, 0.01)
    s = AttitudeStream(t_ns=ns_from_seconds(t), euler_rad=np.zeros((t.size, 3)))
    lat = estimate_latency(s, s)
    assert lat.latency_s is None and "move" in lat.note


def test_phases_static_and_flight():
    t = np.arange(0, 10, 0.01)
    ref = np.zeros((t.size, 3))
    err = np.where(t < 3, 0.001, 0.05)  # small error at rest, larger in flight
    est = ref + err[:, None] * np.array([1.0, 1.0, 1.0])
    tm = np.arange(0, 10, 0.1)
    motors = MotorStream(
        t_ns=ns_from_seconds(tm), rotor_speed_rad_s=np.where(tm >= 3.5, 500.0, 0.0)[:, None] * [1, 1, 1, 1]
    )
    log = _imu_log(t, reference=AttitudeStream(t_ns=ns_from_seconds(t), euler_rad=ref), motors=motors)
    win = StaticWindow(t_start_ns=0, t_end_ns=int(2.5e9), n_samples=250, how_found="test")
    ev = evaluate(_estimate(t, est), log, static_window=win)
    ph = {p.name: p for p in ev.phases}
    assert ph["static"].axes["roll"].rms == pytest.approx(0.001)
    assert ph["flight"].axes["roll"].rms == pytest.approx(0.05)
    assert ph["static"].n_samples == 251 and ph["flight"].n_samples == 650


def test_bias_error_and_nees_closed_form():
    # truth: constant attitude, bias b; the filter reports b + delta with variance P on the bias
    # states and the exact attitude: NEES_k = sum(delta^2 / P) exactly, and the calibration's
    # subtracted bias must be taken off the truth first
    t = np.arange(0, 5, 0.01)
    n = t.size
    b_true = np.array([0.01, -0.02, 0.005])
    b_sub = np.array([0.008, -0.018, 0.0])  # removed by apply_calibration before the filter ran
    q = quat_xyzw_from_euler(0.1, -0.05, 0.3)
    truth = TruthStream(
        t_ns=ns_from_seconds(t),
        position_W_m=np.zeros((n, 3)),
        velocity_W_m_s=np.zeros((n, 3)),
        quat_WB_xyzw=np.tile(q, (n, 1)),
        angular_velocity_B_rad_s=np.zeros((n, 3)),
        gyro_bias_rad_s=np.tile(b_true, (n, 1)),
    )
    log = _imu_log(
        t, truth=truth, metadata={"qtrhlog.calibration": {"gyro_bias_rad_s": json.dumps(b_sub.tolist())}}
    )
    delta = np.array([1e-3, -2e-3, 5e-4])
    P = np.array([1e-6, 4e-6, 1e-6])
    names = ("r31", "r32", "r33", "bx", "by", "bz")
    cov = np.tile(np.concatenate([[1e-4, 1e-4, 1e-4], P]), (n, 1))
    est = _estimate(
        t,
        np.tile([0.1, -0.05, 0.3], (n, 1)),
        gyro_bias_rad_s=np.tile(b_true - b_sub + delta, (n, 1)),
        state_cov_diag=cov,
        state_names=names,
    )
    ev = evaluate(est, log)
    assert ev.reference_source == "simulation truth"
    assert ev.axes["roll"].rms == pytest.approx(0.0, abs=1e-9)
    for i, a in enumerate("xyz"):
        assert ev.bias_error.overall[a].mean == pytest.approx(delta[i], abs=1e-12)
    expected = float(np.sum(delta**2 / P))  # 1 + 1 + 0.25
    assert ev.nees.mean_nees == pytest.approx(expected, rel=1e-6)
    assert ev.nees.dof == 6
    lo, hi = ev.nees.per_step_bounds
    assert lo == pytest.approx(1.2373, abs=1e-3) and hi == pytest.approx(
        14.449, abs=1e-3
    )  # chi2(6) 2.5/97.5 %
    json.dumps(ev.to_dict(), allow_nan=False)


def test_alpha_sweep_picks_the_smallest_error():
    t = np.arange(0, 10, 0.01)
    ref = np.column_stack([0.2 * np.sin(t), 0.1 * np.cos(t), np.full(t.size, np.nan)])
    alphas = np.array([0.9, 0.95, 0.98, 0.99])
    offs = np.array([0.04, 0.01, 0.02, 0.03])
    roll = ref[:, 0][None, :] + offs[:, None]
    pitch = ref[:, 1][None, :] - offs[:, None]
    stream = AttitudeStream(t_ns=ns_from_seconds(t[::5]), euler_rad=ref[::5], source="pots")
    mask = t[::5] > 5
    res = evaluate_alpha_sweep(
        alphas, ns_from_seconds(t), roll, pitch, stream, phases={"late": (mask, "t>5")}
    )
    np.testing.assert_allclose(res.roll_rms_rad, offs, rtol=1e-9)
    np.testing.assert_allclose(res.pitch_rms_rad, offs, rtol=1e-9)
    assert res.best_alpha == 0.95 and res.best_index == 1
    assert res.phases["late"]["best_alpha"] == 0.95
    d = res.to_dict()
    assert set(d) >= {"alphas", "roll_rms_rad", "pitch_rms_rad", "best_alpha", "best_crossover_hz"}


def test_vibration_detector_finds_injected_vibration(rng):
    fs = 500.0
    t = np.arange(0, 10, 1 / fs)
    acc = np.tile([0.0, 0.0, 9.81], (t.size, 1)) + rng.normal(0, 0.02, (t.size, 3))
    on = (t >= 3) & (t < 6)
    acc[on, 0] += 2.0 * np.sin(2 * np.pi * 60 * t[on])
    acc[:, 1] += 1.0 * np.sin(2 * np.pi * 0.5 * t)  # slow manoeuvre-like content: not vibration
    imu = ImuStream(t_ns=ns_from_seconds(t), gyro_rad_s=np.zeros((t.size, 3)), accel_m_s2=acc)
    m = vibration_mask(imu)
    # centred 0.5 s windows blur the edges by up to a quarter second each side
    assert np.all(m[(t >= 3.3) & (t < 5.7)])
    assert not np.any(m[(t < 2.7) | (t >= 6.3)])


def test_alpha_sweep_wraps_errors_and_skips_nan():
    # estimate at pi - 0.01 against a reference at -pi + 0.01: a 0.02 rad error, not 2 pi - 0.02;
    # a NaN reference sample is left out (on the reference's own time base: no interpolation)
    t = ns_from_seconds(np.arange(0, 1, 0.01))
    n = t.size
    ref = np.column_stack([np.full(n, -math.pi + 0.01), np.zeros(n), np.zeros(n)])
    ref[3, 1] = np.nan
    stream = AttitudeStream(t_ns=t, euler_rad=ref)
    roll = np.full((1, n), math.pi - 0.01)
    pitch = np.full((1, n), 0.03)
    res = evaluate_alpha_sweep([0.98], t, roll, pitch, stream)
    assert res.roll_rms_rad[0] == pytest.approx(0.02, abs=1e-12)
    assert res.pitch_rms_rad[0] == pytest.approx(0.03, abs=1e-12)


def test_nees_on_euler_states_wraps_the_angle_error():
    # a per-axis filter with state "roll" near +pi while truth is near -pi: error 0.02, not 2 pi - 0.02
    t = np.arange(0, 2, 0.01)
    n = t.size
    q = quat_xyzw_from_euler(-math.pi + 0.01, 0.0, 0.0)
    truth = TruthStream(
        t_ns=ns_from_seconds(t),
        position_W_m=np.zeros((n, 3)),
        velocity_W_m_s=np.zeros((n, 3)),
        quat_WB_xyzw=np.tile(q, (n, 1)),
        angular_velocity_B_rad_s=np.zeros((n, 3)),
    )
    est = _estimate(
        t,
        np.tile([math.pi - 0.01, 0.0, 0.0], (n, 1)),
        state_cov_diag=np.full((n, 1), 1e-4),
        state_names=("roll",),
    )
    ev = evaluate(est, _imu_log(t, truth=truth), phases=False)
    assert ev.nees.mean_nees == pytest.approx(0.02**2 / 1e-4, rel=1e-6)  # = 4
    assert ev.nees.states == ("roll",) and ev.nees.dof == 1


def test_initial_heading_offset_removed_without_magnetometer():
    # gyro-only heading starts at 0 while the reference says 1.0 rad, then drifts 0.01 rad/s: without
    # a magnetometer only the drift is scored (offset = mean error over the first second = 1.005)
    t = np.arange(0, 10, 0.01)
    ref = np.column_stack([0 * t, 0 * t, np.full(t.size, 1.0)])
    est = np.column_stack([0 * t, 0 * t, 0.01 * t])
    log = _imu_log(t, reference=AttitudeStream(t_ns=ns_from_seconds(t), euler_rad=ref))
    ev = evaluate(_estimate(t, est), log, phases=False)
    assert ev.yaw_offset_removed_rad == pytest.approx(-1.0 + 0.01 * 0.5, abs=1e-3)
    drift = 0.01 * t - 0.005
    assert ev.axes["yaw"].rms == pytest.approx(float(np.sqrt(np.mean(drift**2))), rel=1e-3)
    with_mag = log.replace(mag=MagStream(t_ns=log.imu.t_ns, mag_T=np.tile([0.0, 2e-5, -4e-5], (t.size, 1))))
    ev = evaluate(_estimate(t, est), with_mag, phases=False)
    assert ev.yaw_offset_removed_rad is None and ev.axes["yaw"].max_abs > 0.9
