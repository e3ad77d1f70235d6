"""``qtrhlog vibration`` on the real PX4 flight in ../shared/data (skipped when absent)."""

from __future__ import annotations

import json

import pytest

from qtrhlog.cli.app import main

pytestmark = pytest.mark.shared


def test_px4_quadrotor_local_vibration(shared_data, capsys):
    """PX4 v1.16 quad, sensor_combined at ~220 Hz, flying 5.2-90.8 s (README of the data). PX4 logs
    motor commands, not speeds: the spectrum is indexed by command and the harmonic bands are
    skipped. sensor_combined is already low-pass filtered on board, so the VIBE-style level of a
    calm 6-degree flight must read 'normal' (< 15 m/s^2) but clearly above a resting IMU's noise."""
    path = shared_data / "px4" / "quadrotor_local.ulg"
    assert main(["vibration", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert 200.0 < doc["sampling"]["fs_hz"] < 240.0
    assert doc["rotor_indexed"]["index_kind"] == "effort"
    assert doc["harmonic_rms_m_s2"] is None
    level = doc["vibe"]["level_m_s2"]
    assert 0.1 < level < 15.0 and doc["vibe"]["verdict"] == "normal"
    for a in "xyz":
        assert 5.0 <= doc["dominant"]["peak_hz"][a] <= doc["sampling"]["fs_hz"] / 2
