"""Real PX4 logs from ../shared/data (skipped when absent): calibration finds the documented static
stretch, and ``qtrhlog estimate`` scores against the onboard attitude (numbers reported, not
asserted: they are facts about these logs, not tuned targets)."""

from __future__ import annotations

import json
import math

import pytest

from qtrhlog.cli.app import main


def _json(capsys, *argv):
    rc = main([str(a) for a in argv] + ["--json"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    return json.loads(out.out), out.err


@pytest.mark.shared
@pytest.mark.parametrize(
    ("name", "static_end_s"),
    # data/README.md: sample.ulg static 0-2 s then a hand rotation; quadrotor_local armed and idle
    # 0-5.2 s, take-off at 5.2 s
    [("px4/sample.ulg", 2.0), ("px4/quadrotor_local.ulg", 5.2)],
)
def test_calibrate_finds_the_documented_static_stretch(capsys, shared_data, name, static_end_s):
    d, _ = _json(capsys, "calibrate", shared_data / name)
    w = d["static_window"]
    assert w["t_end_s"] <= static_end_s + 0.15  # centred windows end before the motion starts
    assert w["t_end_s"] - w["t_start_s"] > 0.5 * static_end_s
    assert d["gyro"]["bias_resolved"] is True


@pytest.mark.shared
@pytest.mark.parametrize("estimator", ["cf", "ekf7"])
def test_estimate_scores_sample_ulg_against_onboard_attitude(capsys, shared_data, estimator):
    d, err = _json(capsys, "estimate", shared_data / "px4/sample.ulg", "-e", estimator)
    assert "vehicle_attitude" in d["reference"]["source"]
    for axis in ("roll", "pitch", "yaw"):
        m = d["metrics"][axis]
        assert m is not None and all(
            math.isfinite(m[k]) for k in ("rms_rad", "max_abs_rad", "mean_rad", "p95_rad")
        )
    # the vehicle rests tilted by ~7 deg: auto calibration must not "level" it (gyro bias only)
    assert d["calibration"]["applied"] and d["calibration"]["accel_applied"] is False
    print(
        estimator,
        {a: round(math.degrees(d["metrics"][a]["rms_rad"]), 3) for a in ("roll", "pitch", "yaw")},
        "latency",
        d["latency_s"],
    )
