"""The pseudo-reference (on by default): a log with neither a reference nor truth is scored
against the offline smoother's estimate, labelled as such, with its uncertainty; with
``--no-pseudo-reference``, or with a reference, nothing changes."""

from __future__ import annotations

import numpy as np
import pytest
from report_synthetic import synthetic_log

from qtrhlog.pipeline import analyse_log
from qtrhlog.records import AnalysisConfig
from qtrhlog.report.summary_md import render_summary_md

ESTIMATORS = ("cf", "ekf7-rts", "gyro")


@pytest.fixture(scope="module")
def bare_log():
    """30 s of motion at 100 Hz, no reference, no truth."""
    return synthetic_log(np.random.default_rng(11), duration_s=30.0, rate_hz=100.0, with_reference=False)


def test_the_filters_are_scored_against_the_labelled_pseudo_reference(bare_log):
    r = analyse_log(bare_log, AnalysisConfig(estimators=ESTIMATORS)).result  # the default
    m = r.to_dict()
    pr = m["pseudo_reference"]
    assert pr["used"] and pr["estimator"] == "ekf7-rts" and "not a measurement" in pr["label"]
    assert 0.0 < pr["tilt_sigma_deg"]["median"] <= pr["tilt_sigma_deg"]["p95"] < 10.0
    # the smoother is the reference, so it is not scored against itself
    assert "ekf7-rts" not in m["estimators"]
    assert any("pseudo-reference here" in w for w in r.warnings)
    assert any("scored against the pseudo-reference" in w for w in r.warnings)
    cf = m["estimators"]["cf"]["score_vs_reference"]
    assert cf["reference_kind"] == "pseudo-reference"
    # cf follows a 10/8 deg motion; against the smoother it must agree to within a few degrees
    assert 0.0 < cf["tilt_rms_deg"] < 5.0
    assert m["best_estimator"]["name"] == "cf"  # gyro drifts: never crowned
    # the report names it for what it is, never as the log's reference
    md = render_summary_md(m)
    assert "| scored against | the pseudo-reference (offline smoother estimate, not a measurement) |" in md
    assert "the log's reference" not in md and "nothing (no reference" not in md


def test_turned_off_or_with_a_reference_nothing_changes(bare_log):
    m = analyse_log(bare_log, AnalysisConfig(estimators=("cf",), pseudo_reference=False)).result.to_dict()
    assert "pseudo_reference" not in m and "score_vs_reference" not in m["estimators"]["cf"]
    with_ref = synthetic_log(np.random.default_rng(11), duration_s=12.0, rate_hz=100.0)
    m = analyse_log(with_ref, AnalysisConfig(estimators=("cf",), pseudo_reference=True)).result.to_dict()
    assert "pseudo_reference" not in m
    assert m["estimators"]["cf"]["score_vs_reference"]["reference_kind"] != "pseudo-reference"


def test_the_command_line_names_what_it_scored_against(bare_log, tmp_path, capsys):
    """``qtrhlog analyse``'s last line: by default the pseudo-reference by its label, never "vs
    reference"; with ``--no-pseudo-reference`` it says the log was not scored."""
    import qtrhlog.io as io
    from qtrhlog.cli.app import main

    path = tmp_path / "bare.mcap"
    io.write_log(bare_log, path)
    base = ["analyse", str(path), "--no-figures", "--estimators", "cf,gyro"]
    assert main([*base, "-o", str(tmp_path / "a")]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert "deg vs the pseudo-reference (offline smoother estimate, not a measurement)" in line, line
    assert main([*base, "-o", str(tmp_path / "b"), "--no-pseudo-reference"]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert (
        "not scored (no reference attitude or truth in the log)" in line and "best estimator" not in line
    ), line


def test_without_a_magnetometer_the_heading_is_not_scored(bare_log, tmp_path):
    """No magnetometer: the smoother's yaw is the gyro's integral like every estimator's, so a
    heading error against it would only compare two integrations; it is left out and said."""
    r = analyse_log(bare_log.replace(mag=None), AnalysisConfig(estimators=("cf", "gyro"))).result
    m = r.to_dict()
    assert m["pseudo_reference"]["used"] and m["pseudo_reference"]["heading"] is False
    sc = m["estimators"]["cf"]["score_vs_reference"]
    assert sc["tilt_rms_deg"] is not None and sc["heading_rms_deg"] is None and sc["yaw_rms_deg"] is None
    assert any("the pseudo-reference has no heading" in w for w in r.warnings)
    import qtrhlog.sim as sim

    flown = sim.simulate("position", seed=2, duration_s=15.0, imu_rate_hz=100.0)
    assert flown.mag is not None
    flown = flown.replace(reference=None, truth=None)
    with_mag = analyse_log(flown, AnalysisConfig(estimators=("cf",), figures=False)).result.to_dict()
    assert with_mag["pseudo_reference"]["heading"] is True
    assert with_mag["estimators"]["cf"]["score_vs_reference"]["heading_rms_deg"] is not None
