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


def test_simulated_hover_log_opens_in_info_and_in_mcap_ros2_decoder(tmp_path, capsys):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = tmp_path / "hover.mcap"
    assert main(["simulate", "hover", "-o", str(out), "--duration", "40", "--imu-rate", "50"]) == 0
    capsys.readouterr()
    assert main(["info", str(out)]) == 0
    text = capsys.readouterr().out
    for stream in ("imu", "mag", "motors", "truth"):
        assert stream in text
    topics: dict[str, int] = {}
    with open(out, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, decoded in reader.iter_decoded_messages():
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
            if channel.topic == "/imu" and topics["/imu"] == 1:
                # level on the ground at t = 0: +g on z through the injected 2 deg / -1.5 deg tilt
                assert 9.6 < decoded.linear_acceleration.z < 10.0
    for topic in (
        "/imu",
        "/truth/odometry",
        "/truth/gyro_bias",
        "/reference/attitude",
        "/motors",
        "/mag",
        "/thermopile",
    ):
        assert topics.get(topic, 0) > 0, topic
