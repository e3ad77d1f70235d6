"""End to end: a synthetic log through every stage; sections, metrics, determinism, provenance."""

from __future__ import annotations

import json
import math

import numpy as np
from report_synthetic import synthetic_log

from qtrhlog.pipeline import analyse_log
from qtrhlog.records import AnalysisConfig, SectionState


def test_every_section_done_on_a_full_log(synth_analysis):
    r = synth_analysis.result
    states = {s.key: s.state for s in r.sections}
    # the synthetic log has IMU, motors and a reference but no truth: only the position section skips
    assert states.pop("position") == SectionState.SKIPPED
    assert all(s == SectionState.DONE for s in states.values()), states


def test_metrics_recover_the_injected_log(synth_analysis):
    m = synth_analysis.result.to_dict()
    assert m["log"]["streams"]["imu"]["count"] == 6000
    assert math.isclose(m["log"]["imu_rate_hz"], 200.0, rel_tol=1e-9)
    # motors start at t_static_s = 5 s (first sample above idle after the ramp begins)
    assert 5.0 <= m["flight"]["motors_on_s"] <= 5.2
    # the synthetic sensor reads acc_meas = R_mis @ acc with R_mis = Rx(+1.0 deg) Ry(-1.5 deg); at
    # level that is specific force g * R_mis @ e_z, whose eq. 4.3 tilt -- what the calibration
    # reports as the misalignment (records.Calibration) -- is the inverse rotation's: roll -1.0 deg,
    # pitch +1.5 deg (to first order; the small-angle cross term is 1e-4 deg). Noise: 0.05 m/s^2 over
    # ~950 samples gives a 2e-4 rad (0.01 deg) standard error: 0.05 deg is 5 sigma.
    cal = m["calibration"]["summary"]
    assert abs(cal["misalignment_roll_deg"] - (-1.0)) < 0.05
    assert abs(cal["misalignment_pitch_deg"] - 1.5) < 0.05
    # what the report shows people is the sensor's own rotation R_mis, with the injected signs
    from qtrhlog.report.labels import sensor_misalignment_deg

    roll, pitch = sensor_misalignment_deg(m)
    assert roll > 0 and pitch < 0
    assert abs(roll - 1.0) < 0.05 and abs(pitch - (-1.5)) < 0.05
    # the gyro bias injected is (0.01, -0.02, 0.005) rad/s; the static window is 5 s at 200 Hz with
    # noise 0.002 rad/s: standard error 0.002/sqrt(~950) = 6.5e-5 rad/s -> 1e-3 rad/s is > 10 sigma
    np.testing.assert_allclose(m["calibration"]["gyro"]["bias_rad_s"], [0.01, -0.02, 0.005], atol=1e-3)
    best = m["best_estimator"]
    assert best["name"] in m["estimators"] and best["against"] == "reference"
    # the reference is the exact attitude; a working filter on 0.05 m/s^2 noise + corrected
    # misalignment tracks it within 1 deg of tilt
    assert best["tilt_rms_deg"] < 1.0
    # the gyro-only baseline drifts with the residual bias; it must not be the best
    assert best["name"] != "gyro"


def test_skipped_sections_say_why(rng):
    log = synthetic_log(rng, duration_s=12.0, with_reference=False, with_motors=False)
    r = analyse_log(log, AnalysisConfig(pseudo_reference=False)).result  # (on: scored against it)
    reasons = {s.key: s.reason for s in r.sections if s.state == SectionState.SKIPPED}
    assert "no motor stream" in reasons["takeoff_raw"]
    assert "neither a reference attitude nor simulation truth" in reasons["estimator_error"]
    assert "no reference attitude" in reasons["alpha_sweep"]
    assert "no simulation truth" in reasons["position"]
    for s in r.sections:
        assert (s.state == SectionState.SKIPPED) == bool(s.reason)
    assert r.to_dict()["best_estimator"]["name"] is None


def test_metrics_json_is_byte_identical_and_path_free(synth_log, synth_analysis):
    again = analyse_log(synth_log, command_line=["qtrhlog", "analyse", "synthetic.mcap"])
    a = synth_analysis.result.to_json_bytes()
    assert a == again.result.to_json_bytes()
    text = a.decode()
    assert "/tmp" not in text and "/home" not in text
    d = json.loads(a)
    assert d["provenance"]["input"]["path"] == "synthetic.mcap"
    assert d["provenance"]["seeds"] == {"test.synthetic.seed": "7"}
    assert d["provenance"]["library_versions"]["numpy"] == np.__version__


def test_position_scenario_from_truth(rng):
    log = synthetic_log(rng, duration_s=12.0, with_truth=True)
    a = analyse_log(log, config=None)
    pos = a.result.to_dict()["position"]
    p = log.truth.position_W_m
    r = np.hypot(p[:, 0], p[:, 1])
    assert math.isclose(pos["horizontal_max_m"], float(r.max()), rel_tol=1e-8)
    assert {s.key: s.state for s in a.result.sections}["position"] == SectionState.DONE


def test_position_section_only_for_position_scenarios(rng):
    log = synthetic_log(rng, duration_s=12.0, with_truth=True)
    hover = log.replace(metadata={"test.synthetic": {"scenario": "hover"}})
    r = analyse_log(hover, config=None).result
    pos = {s.key: s for s in r.sections}["position"]
    assert pos.state == SectionState.SKIPPED and "scenario: hover" in pos.reason
    assert r.to_dict()["position"] == {}
