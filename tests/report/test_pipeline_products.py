"""What the pipeline's products keep for the report: the drawn series, not the scoring's internals."""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter, lfilter_zi

from qtrhlog.conventions import G_M_S2
from qtrhlog.evaluate.associate import estimate_on_reference
from qtrhlog.evaluate.metrics import angle_errors_rad
from qtrhlog.pipeline import FIG79_LPF_ALPHA, for_report


def test_scored_estimates_keep_attitude_and_bias_but_not_covariance(synth_analysis):
    p = synth_analysis.products
    assert p.estimates and any(e.gyro_bias_rad_s is not None for e in p.estimates.values())
    for e in p.estimates.values():
        assert e.state_cov_diag is None and not e.extras
        assert len(e.attitude) == len(p.calibrated.imu)
    assert p.estimates["ekf7"].state_names  # the names stay: they describe the filter's states


def test_for_report_is_the_identity_without_covariance(synth_analysis):
    e = synth_analysis.products.estimates["cf"]
    assert for_report(e) is e


def test_error_series_is_the_association_error_on_the_reference_times(synth_analysis):
    p = synth_analysis.products
    ref = p.log.reference
    series = p.extras["error_series"]
    assert series
    for key, (t_ns, err) in series.items():
        name, target = key.split("/")
        assert target == "reference" and t_ns is ref.t_ns
        want = angle_errors_rad(estimate_on_reference(p.estimates[name].attitude, ref), ref.euler_rad)
        assert err.dtype == np.float32  # kept for the figure only (decimated; the metrics use float64)
        assert err.tobytes() == want.astype(np.float32).tobytes()


def test_derived_series_are_the_float64_filter_rounded_to_float32(synth_analysis):
    p = synth_analysis.products
    acc = p.calibrated.imu.accel_m_s2
    a = FIG79_LPF_ALPHA
    b_coef, a_coef = np.array([1.0 - a]), np.array([1.0, -a])
    zi = lfilter_zi(b_coef, a_coef)
    lpf = np.column_stack([lfilter(b_coef, a_coef, acc[:, k], zi=zi * acc[0, k])[0] for k in range(3)])
    tilt = np.column_stack(
        [np.arctan2(lpf[:, 1], lpf[:, 2]), np.arcsin(np.clip(-lpf[:, 0] / G_M_S2, -1.0, 1.0))]
    )
    d = p.derived
    assert d["accel_lpf_m_s2"].dtype == np.float32 and d["accel_tilt_rad"].dtype == np.float32
    assert np.array_equal(d["accel_lpf_m_s2"], lpf.astype(np.float32))
    assert np.array_equal(d["accel_tilt_rad"], tilt.astype(np.float32))
    assert p.derived_t_ns is p.calibrated.imu.t_ns
