"""What the pipeline's products keep for the report: the drawn series, not the scoring's internals."""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter, lfilter_zi

from qtrhlog.conventions import G_M_S2
from qtrhlog.evaluate.associate import estimate_on_reference
from qtrhlog.evaluate.metrics import angle_errors_rad
from qtrhlog.pipeline import FIG79_LPF_ALPHA, KeptEstimate, analyse_log, for_report


def test_scored_estimates_keep_attitude_and_bias_but_not_covariance(synth_analysis):
    p = synth_analysis.products
    assert p.estimates and any(e.gyro_bias_rad_s is not None for e in p.estimates.values())
    for e in p.estimates.values():
        assert e.state_cov_diag is None and not e.extras
        assert len(e.attitude) == len(p.calibrated.imu)
    assert p.estimates["ekf7"].state_names  # the names stay: they describe the filter's states


def _full(p, name):
    """The estimator re-run on the calibrated log: the float64 estimate the products were kept from
    (the estimators are deterministic)."""
    from qtrhlog.estimate import run_estimator

    return run_estimator(name, p.calibrated)


def test_for_report_is_the_identity_without_covariance(synth_analysis):
    e = for_report(_full(synth_analysis.products, "ekf7"))
    assert e.state_cov_diag is None and not e.extras and e.state_names
    assert for_report(e) is e


def test_kept_estimates_are_the_float64_estimates_rounded_to_float32(synth_analysis):
    p = synth_analysis.products
    for name in ("cf", "ekf7"):
        kept, full = p.estimates[name], _full(p, name)
        assert isinstance(kept, KeptEstimate) and kept.t_ns is not None
        assert np.array_equal(kept.t_ns, full.t_ns)
        assert kept.euler_rad.dtype == np.float32
        assert np.array_equal(kept.euler_rad, full.euler_rad.astype(np.float32))
        assert (kept.gyro_bias_rad_s is None) == (full.gyro_bias_rad_s is None)
        if full.gyro_bias_rad_s is not None:
            assert np.array_equal(kept.gyro_bias_rad_s, full.gyro_bias_rad_s.astype(np.float32))
        assert kept.notes == full.notes and kept.state_names == full.state_names
        assert kept.attitude.source == full.attitude.source
        assert np.array_equal(kept.attitude.euler_rad, full.euler_rad.astype(np.float32))


def test_full_precision_estimates_keep_the_float64_estimate(synth_log):
    from qtrhlog.records import AnalysisConfig, AttitudeEstimate

    a = analyse_log(synth_log, AnalysisConfig(estimators=("cf",)), full_precision_estimates=True)
    e = a.products.estimates["cf"]
    assert isinstance(e, AttitudeEstimate) and e.euler_rad.dtype == np.float64
    assert np.array_equal(e.euler_rad, _full(a.products, "cf").euler_rad)


def test_error_series_is_the_association_error_on_the_reference_times(synth_analysis):
    p = synth_analysis.products
    ref = p.log.reference
    series = p.extras["error_series"]
    assert series
    for key, (t_ns, err) in series.items():
        name, target = key.split("/")
        assert target == "reference" and t_ns is ref.t_ns
        want = angle_errors_rad(estimate_on_reference(_full(p, name).attitude, ref), ref.euler_rad)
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


def test_kalman_filters_run_first_but_results_keep_the_estimator_order(synth_log, synth_analysis):
    from qtrhlog.pipeline import run_order
    from qtrhlog.records import AnalysisConfig

    assert run_order(["cf", "gyro", "kf1d", "ekf7"]) == ["ekf7", "kf1d", "cf", "gyro"]
    names = ("gyro", "ekf7", "cf")  # run as ekf7, gyro, cf
    a = analyse_log(synth_log, AnalysisConfig(estimators=names))
    m = a.result.metrics["estimators"]
    assert list(m) == list(names) and list(a.products.estimates) == list(names)
    assert [k.split("/")[0] for k in a.products.evaluations] == list(names)
    for name in names:  # independent of the order they ran in (the full analysis runs cf first)
        assert m[name] == synth_analysis.result.metrics["estimators"][name]
