"""`qtrhlog simulate` in-process: writes a log that qtrhlog reads back with the same content."""

from __future__ import annotations

import json

import numpy as np

from qtrhlog.cli.app import main
from qtrhlog.io import read_log
from qtrhlog.sim import simulate


def test_simulate_writes_mcap_that_reads_back(tmp_path, capsys):
    out = tmp_path / "att.mcap"
    rc = main(
        [
            "simulate",
            "attitude",
            "-o",
            str(out),
            "--duration",
            "1",
            "--imu-rate",
            "100",
            "--seed",
            "4",
            "--controller",
            "fl",
            "--set",
            "vehicle.mass_kg=0.55",
        ]
    )
    assert rc == 0 and out.exists()
    assert "wrote" in capsys.readouterr().out
    log = read_log(out)
    ref = simulate(
        "attitude",
        seed=4,
        duration_s=1.0,
        imu_rate_hz=100.0,
        controller="fl",
        overrides={"vehicle.mass_kg": "0.55"},
    )
    assert np.allclose(log.imu.gyro_rad_s, ref.imu.gyro_rad_s, rtol=0, atol=1e-12)
    assert np.allclose(log.truth.position_W_m, ref.truth.position_W_m, rtol=0, atol=1e-12)
    cfg = json.loads(log.metadata["qtrhlog.sim"]["config_json"])
    assert cfg["vehicle"]["mass_kg"] == 0.55 and cfg["control"]["attitude"] == "fl"
    assert {"imu", "truth", "reference", "motors", "mag"} <= set(log.streams())


def test_simulate_usage_errors_exit_2(tmp_path):
    assert main(["simulate", "hover", "-o", str(tmp_path / "x.txt")]) == 2
    assert main(["simulate", "attitude", "-o", str(tmp_path / "x.mcap"), "--set", "nonsense"]) == 2
    assert main(["simulate", "attitude", "-o", str(tmp_path / "x.mcap"), "--set", "vehicle.nope=1"]) == 2
    assert not (tmp_path / "x.mcap").exists()
