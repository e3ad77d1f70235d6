"""ArduPilot DataFlash reader: conversions pinned by physical facts, units from FMTU, instances,
damage, pymavlink's own decoder as the oracle, and the real (truncated) pymavlink test log."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from dataflash_synth import B_NED_T, G, static_scene, write_bin

from qtrhlog.conventions import R_WB_from_euler, vec_enu_from_ned
from qtrhlog.errors import CorruptLogError, MissingStreamError, UsageError
from qtrhlog.io import detect_format, read_log, sha256_file
from qtrhlog.io.dataflash_reader import read_dataflash

# Tolerances. ATT in old logs is centidegrees: rounding <= 0.005 deg = 8.7e-5 rad per angle, so
# R_WB is off by <= 3 * 8.7e-5 = 2.6e-4 rad and R_WB @ accel by <= g * 2.6e-4 = 2.6e-3 m/s^2
# (float32 accel adds ~1e-6). MAG is integer milligauss: rounding <= 0.5 mG = 5e-8 T per axis,
# plus 49 µT * 2.6e-4 rad = 1.3e-8 T from the attitude: < 1e-7 T.
ACCEL_TOL = 3e-3
MAG_TOL = 1e-7

LAYOUTS = {
    "ardupilot3": {},
    "ardupilot4_fmtu": {"modern": True},
    "timems": {"time_ms": True},
}


def _write(tmp_path: Path, text: bool, **kw) -> Path:
    w = static_scene(**kw)
    if text:
        p = tmp_path / "flight.log"
        p.write_text(w.text())
        return p
    return write_bin(tmp_path / "flight.bin", w)


@pytest.mark.parametrize("text", [False, True], ids=["bin", "text"])
@pytest.mark.parametrize("layout", LAYOUTS)
def test_static_vehicle_reads_gravity_up_and_the_earth_field(tmp_path: Path, layout: str, text: bool) -> None:
    p = _write(tmp_path, text, **LAYOUTS[layout])
    assert detect_format(p) == "dataflash"
    log = read_log(p)
    assert log.warnings == ()
    assert log.source.format == "dataflash" and log.reference.source == "ardupilot ATT"
    assert len(log.imu) == 200 and len(log.mag) == 20 and len(log.reference) == 100
    # the reference's R_WB (ENU <- FLU) maps the converted specific force to +g up ...
    R = R_WB_from_euler(*log.reference.euler_rad[0])
    np.testing.assert_allclose(R @ log.imu.accel_m_s2[0], [0.0, 0.0, G], atol=ACCEL_TOL)
    # ... and the converted field to the Earth field in ENU: IMU, MAG and ATT agree after conversion
    mag_t = np.searchsorted(log.imu.t_ns, log.mag.t_ns[0])
    assert mag_t < len(log.imu)
    np.testing.assert_allclose(R @ log.mag.mag_T[0], vec_enu_from_ned(B_NED_T), atol=MAG_TOL)
    # FRD -> FLU for body rates: (x, -y, -z); modern layout logs deg/s declared through FMTU
    np.testing.assert_allclose(log.imu.gyro_rad_s[0], [0.01, 0.02, -0.03], rtol=1e-6)
    # NED heading 30 deg (clockwise from north) is ENU yaw 60 deg (counter-clockwise from east)
    np.testing.assert_allclose(np.degrees(log.reference.euler_rad[0]), [10.0, 5.0, 60.0], atol=0.01)
    # time: seconds since boot, whichever field the log has
    np.testing.assert_array_equal(log.imu.t_ns[:2], [1_000_000_000, 1_010_000_000])


def test_imu_instance_and_ahr2(tmp_path: Path) -> None:
    for modern in (False, True):
        p = write_bin(tmp_path / f"f{modern}.bin", static_scene(modern=modern, second_imu_accel_offset=0.5))
        a0 = read_log(p).imu.accel_m_s2[0]
        a1 = read_log(p, imu_instance=1).imu.accel_m_s2[0]
        # the second IMU's FRD offset of +0.5 on every axis is (+0.5, -0.5, -0.5) in FLU
        np.testing.assert_allclose(a1 - a0, [0.5, -0.5, -0.5], atol=1e-5)
        with pytest.raises(MissingStreamError, match=r"no IMU instance 3; the log has instance\(s\) 0, 1"):
            read_log(p, imu_instance=3)
        ref = read_log(p, reference_topic="AHR2").reference
        assert ref.source == "ardupilot AHR2"
        np.testing.assert_allclose(np.degrees(ref.euler_rad[0, 0]), 11.0, atol=0.01)
    with pytest.raises(UsageError, match="ATT, AHR2"):
        read_log(p, reference_topic="/imu")


def test_motors_from_servo_functions(tmp_path: Path) -> None:
    log = read_log(write_bin(tmp_path / "m.bin", static_scene()))
    m = log.motors
    assert m.names == ("motor1", "motor2", "motor3", "motor4") and m.effort_unit == "us"
    np.testing.assert_array_equal(m.effort[0], [1100, 1200, 1300, 1400])
    assert np.all(np.isnan(m.rotor_speed_rad_s))
    assert log.metadata["ardupilot_parameters"]["SERVO1_FUNCTION"] == "33.0"


def test_motors_without_parameters_keep_used_channels_and_say_so(tmp_path: Path) -> None:
    log = read_log(write_bin(tmp_path / "m.bin", static_scene(motors=False)))
    assert log.motors.names == ("C1", "C2", "C3", "C4", "C5")  # C6 is never non-zero
    assert any("no SERVOn_FUNCTION parameters" in w for w in log.warnings)


def _pymavlink_values(path: Path, name: str, cols: tuple[str, ...]) -> np.ndarray:
    from pymavlink import DFReader

    rows = []
    with DFReader.DFReader_binary(str(path)) as r:
        while (m := r.recv_match(type=name)) is not None:
            rows.append([getattr(m, c) for c in cols])
    return np.array(rows, dtype=float)


def test_bulk_decoder_equals_pymavlink_per_message_decoder(tmp_path: Path) -> None:
    p = write_bin(tmp_path / "o.bin", static_scene(n=50))
    log = read_log(p)
    ref = _pymavlink_values(p, "IMU", ("TimeUS", "GyrX", "GyrY", "GyrZ", "AccX", "AccY", "AccZ"))
    np.testing.assert_array_equal(log.imu.t_ns, ref[:, 0].astype(np.int64) * 1000)
    np.testing.assert_array_equal(log.imu.gyro_rad_s * [1, -1, -1], ref[:, 1:4])
    np.testing.assert_array_equal(log.imu.accel_m_s2 * [1, -1, -1], ref[:, 4:7])
    att = _pymavlink_values(p, "ATT", ("Roll",))
    np.testing.assert_allclose(np.degrees(log.reference.euler_rad[:, 0]), att[:, 0], rtol=1e-12)


@pytest.mark.parametrize("cut", [5, 17, 30])
def test_cut_off_mid_record_keeps_complete_messages_and_says_how_much_was_lost(
    tmp_path: Path, cut: int
) -> None:
    w = static_scene(n=100)
    data = w.binary()
    # the last record is a MAG or RCOU/ATT; cut `cut` bytes into the final IMU record instead
    imu_len = 3 + 8 + 6 * 4
    last_imu = data.rfind(bytes([0xA3, 0x95, w.formats["IMU"].type_id]))
    p = tmp_path / "cut.bin"
    p.write_bytes(data[: last_imu + cut])
    before = sha256_file(p)
    log = read_log(p)
    assert len(log.imu) == 99
    (w,) = [w for w in log.warnings if "truncated" in w]
    assert f"the last {cut} bytes (an incomplete IMU message of {imu_len} bytes) were lost" in w
    assert str(p) in w and "99 IMU samples" in w
    assert sha256_file(p) == before


def test_corrupt_bytes_inside_are_skipped_and_counted(tmp_path: Path) -> None:
    w = static_scene(n=100)
    data = w.binary()
    mid = data.find(bytes([0xA3, 0x95, w.formats["IMU"].type_id]), len(data) // 2)
    p = tmp_path / "corrupt.bin"
    p.write_bytes(data[:mid] + b"\x00\x11\x22\x33\x44\x55\x66" + data[mid:])
    log = read_log(p)
    assert len(log.imu) == 100
    assert any("7 corrupt or unframed bytes inside the log were skipped" in w for w in log.warnings)


def test_garbage_after_the_header_is_a_corrupt_log(tmp_path: Path, rng) -> None:
    p = tmp_path / "garbage.bin"
    p.write_bytes(b"\xa3\x95" + rng.integers(0, 256, 3000, dtype=np.uint8).tobytes())
    with pytest.raises((CorruptLogError, MissingStreamError)) as exc:
        read_dataflash(p)
    assert str(p) in str(exc.value)


def test_log_without_imu(tmp_path: Path) -> None:
    w = static_scene(n=10)
    w.records = [r for r in w.records if r[0] not in ("IMU", "IMU2")]
    p = write_bin(tmp_path / "noimu.bin", w)
    with pytest.raises(MissingStreamError, match="no IMU messages"):
        read_log(p)


@pytest.mark.shared
def test_real_truncated_arduplane_log(shared_data: Path) -> None:
    p = shared_data / "ardupilot" / "test.BIN"
    before = sha256_file(p)
    log = read_log(p)
    assert sha256_file(p) == before == log.source.sha256
    # counts by pymavlink's own message loop over the same file (45 IMU, 45 IMU2, 24 ATT, 23 AHR2
    # complete + 1 cut off, 8 MAG); the file ends 24 bytes into a 45-byte AHR2 record
    assert (len(log.imu), len(log.reference), len(log.mag)) == (45, 24, 8)
    assert len(read_log(p, imu_instance=1).imu) == 45
    assert len(read_log(p, reference_topic="AHR2").reference) == 23
    (w,) = [w for w in log.warnings if "truncated" in w]
    assert "the last 24 bytes (an incomplete AHR2 message of 45 bytes) were lost" in w
    # on the ground: specific force ~ +g on body z (FLU), |a| ~ g
    a = log.imu.accel_m_s2.mean(axis=0)
    assert 9.5 < a[2] < 10.1 and abs(np.linalg.norm(a) - 9.81) < 0.3
    # the plane's throttle (SERVO3_FUNCTION = 70) is its one motor output
    assert log.motors.names == ("throttle",) and log.motors.effort_unit == "us"
    assert log.metadata["ardupilot"]["firmware"].startswith("ArduPlane V3.8.2")
    # ATT's nose-up pitch (NED/FRD, +2.58 deg) is negative pitch in qtrhlog (nose down positive),
    # and the accelerometer agrees: +x specific force when the nose is up
    assert log.reference.euler_rad[0, 1] == pytest.approx(-math.radians(2.58), abs=1e-4)
    assert a[0] > 0
    ref = _pymavlink_values(p, "IMU", ("GyrX", "AccZ"))
    np.testing.assert_array_equal(log.imu.gyro_rad_s[:, 0], ref[:, 0])
    np.testing.assert_array_equal(log.imu.accel_m_s2[:, 2], -ref[:, 1])


def test_record_with_a_corrupt_time_is_skipped_and_counted(tmp_path: Path) -> None:
    # DataFlash has no checksum; a TimeUS beyond 2**53 µs (285 years) can only be damage
    w = static_scene(n=50)
    data = bytearray(w.binary())
    at = data.find(bytes([0xA3, 0x95, w.formats["IMU"].type_id]), len(data) // 2)
    data[at + 3 + 7] = 0x7F  # most significant byte of the uint64 TimeUS
    p = tmp_path / "t.bin"
    p.write_bytes(bytes(data))
    log = read_log(p)
    assert len(log.imu) == 49
    assert any("1 IMU message(s) with a corrupt time or field were skipped" in x for x in log.warnings)


def test_format_with_a_repeated_column_is_skipped_not_a_crash(tmp_path: Path) -> None:
    """Found by bench/fuzz.py --engine atheris (was ValueError from numpy: field 'C1' occurs twice)."""
    w = static_scene(n=20)
    w.records = [r for r in w.records if r[0] != "RCOU" and not (r[0] == "FMT" and r[1][2] == "RCOU")]
    del w.formats["RCOU"]
    w.define("RCOU", "QHH", "TimeUS,C1,C1", type_id=200)
    w.write("RCOU", 1_000_000, 1500, 1500)
    log = read_log(write_bin(tmp_path / "dup.bin", w))
    assert len(log.imu) == 20 and log.motors is None
    assert any("1 RCOU (unusable format definition) message(s)" in x for x in log.warnings)


def test_format_with_fewer_columns_than_fields_is_skipped_not_a_crash(tmp_path: Path) -> None:
    """Found by atheris (was ValueError: no field of name '')."""
    w = static_scene(n=20)
    w.records = [r for r in w.records if r[0] != "RCOU" and not (r[0] == "FMT" and r[1][2] == "RCOU")]
    del w.formats["RCOU"]
    w.define("RCOU", "QHH", "TimeUS,C1", type_id=200)
    w.formats["RCOU"].columns.append("")  # the writer packs three fields; the FMT names two
    w.write("RCOU", 1_000_000, 1500, 1500)
    log = read_log(write_bin(tmp_path / "short.bin", w))
    assert len(log.imu) == 20 and log.motors is None
    assert any("RCOU (unusable format definition)" in x for x in log.warnings)


def test_fmt_with_an_impossible_length_does_not_hang(tmp_path: Path) -> None:
    """Found by atheris: pymavlink advances by a FMT's declared length, and a length below 3 moved it
    backwards forever. Such records are unframed in a private copy; the input is untouched."""
    w = static_scene(n=20)
    w.define("XKF1", "Qf", "TimeUS,A")
    for i in range(5):
        w.write("XKF1", 1_000_000 + i, 1.0)
    data = bytearray(w.binary())
    fmt_at = data.find(b"XKF1") - 5  # the FMT record of XKF1: header (3), Type, Length, Name
    assert data[fmt_at : fmt_at + 3] == b"\xa3\x95\x80"
    data[fmt_at + 4] = 0  # Length 0
    p = tmp_path / "len0.bin"
    p.write_bytes(bytes(data))
    before = sha256_file(p)
    log = read_log(p)
    assert len(log.imu) == 20 and sha256_file(p) == before
    assert any("1 FMT (impossible length) message(s)" in x for x in log.warnings)
