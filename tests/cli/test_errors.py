"""The CLI boundary: documented exit codes, one-line errors naming file/stream/problem, no traceback
unless --debug, warnings on stderr with exit 0."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from qtrhlog.cli.app import main
from qtrhlog.errors import ExitCode

IMU_HEADER = "t_s,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s,accel_x_m_s2,accel_y_m_s2,accel_z_m_s2\n"


def run(capsys, *args: str) -> tuple[int, str, str]:
    rc = main([*args])
    out, err = capsys.readouterr()
    return rc, out, err


def assert_one_line_error(err: str, *needles: str) -> None:
    lines = [ln for ln in err.splitlines() if ln.startswith("qtrhlog: error:")]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for n in needles:
        assert n in lines[0], (n, lines[0])


def test_missing_file(capsys, tmp_path: Path) -> None:
    p = tmp_path / "nope.mcap"
    rc, _, err = run(capsys, "info", str(p))
    assert rc == ExitCode.INPUT == 3
    assert_one_line_error(err, str(p), "no such file")


def test_empty_file(capsys, tmp_path: Path) -> None:
    p = tmp_path / "empty.mcap"
    p.write_bytes(b"")
    rc, _, err = run(capsys, "info", str(p))
    assert rc == 3
    assert_one_line_error(err, str(p), "empty")


def test_folder(capsys, tmp_path: Path) -> None:
    rc, _, err = run(capsys, "info", str(tmp_path))
    assert rc == 3
    assert_one_line_error(err, str(tmp_path), "folder")


def test_random_bytes(capsys, tmp_path: Path, rng) -> None:
    p = tmp_path / "noise.dat"
    p.write_bytes(b"\x00\xff" + rng.integers(0, 256, 4096, dtype=np.uint8).tobytes())
    rc, _, err = run(capsys, "info", str(p))
    assert rc == 3
    assert_one_line_error(err, str(p), "unknown log format")


def test_garbage_dataflash_is_one_line_error(capsys, tmp_path: Path) -> None:
    # A DataFlash log starts with the message header 0xA3 0x95 then the FMT message id 0x80;
    # this one has the header and nothing readable after it.
    p = tmp_path / "flight.bin"
    p.write_bytes(b"\xa3\x95\x80\x80YFMT\x00BBnNZ" + bytes(64))
    rc, _, err = run(capsys, "info", str(p))
    assert rc == 3
    assert_one_line_error(err, str(p))


@pytest.mark.shared
def test_real_ardupilot_bin_reads_with_a_truncation_warning(capsys, shared_data: Path) -> None:
    p = shared_data / "ardupilot" / "test.BIN"
    rc, out, err = run(capsys, "info", str(p), "--json")
    assert rc == 0, err
    assert "Traceback" not in err
    assert "qtrhlog: warning:" in err and "the last 24 bytes" in err
    assert '"format": "dataflash"' in out


def test_csv_with_missing_columns(capsys, tmp_path: Path) -> None:
    p = tmp_path / "short.csv"
    p.write_text("t_s,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s,accel_x_m_s2,accel_y_m_s2\n0,0,0,0,0,0\n")
    rc, _, err = run(capsys, "info", str(p))
    assert rc == 3
    assert_one_line_error(err, str(p), "accel", "missing z")


def test_no_imu(capsys, tmp_path: Path) -> None:
    p = tmp_path / "mag_only.csv"
    p.write_text("t_s,mag_x_T,mag_y_T,mag_z_T\n0,1e-5,0,-4e-5\n0.1,1e-5,0,-4e-5\n")
    rc, _, err = run(capsys, "info", str(p))
    assert rc == 3
    assert_one_line_error(err, str(p), "imu", "no IMU")


def test_backwards_timestamps_are_repaired_with_a_warning(capsys, tmp_path: Path) -> None:
    p = tmp_path / "back.csv"
    p.write_text(IMU_HEADER + "0,0,0,0,0,0,9.8\n0.02,0,0,0,0,0,9.8\n0.01,0,0,0,0,0,9.8\n")
    rc, out, err = run(capsys, "info", str(p), "--json")
    assert rc == 0
    assert "qtrhlog: warning:" in err and "imu: 1 backwards timestamp(s)" in err
    assert '"count": 3' in out


def test_duplicate_timestamps_are_dropped_with_a_warning(capsys, tmp_path: Path) -> None:
    p = tmp_path / "dup.csv"
    p.write_text(IMU_HEADER + "0,0,0,0,0,0,9.8\n0.01,0,0,0,0,0,9.8\n0.01,1,0,0,0,0,9.8\n")
    rc, out, err = run(capsys, "info", str(p), "--json")
    assert rc == 0
    assert "imu: 1 duplicate timestamp(s)" in err
    assert '"count": 2' in out


def test_non_finite_timestamp(capsys, tmp_path: Path) -> None:
    p = tmp_path / "nan_t.csv"
    p.write_text(IMU_HEADER + "0,0,0,0,0,0,9.8\ninf,0,0,0,0,0,9.8\n")
    rc, _, err = run(capsys, "info", str(p))
    assert rc == 3
    assert_one_line_error(err, str(p), "t_s", "not finite")


def test_usage_error_exit_2(capsys) -> None:
    rc, _, _ = run(capsys, "info", "--no-such-option")
    assert rc == ExitCode.USAGE == 2


def test_debug_shows_the_traceback(capsys, tmp_path: Path) -> None:
    rc, _, err = run(capsys, "--debug", "info", str(tmp_path / "nope.csv"))
    assert rc == 3
    assert "Traceback" in err and "qtrhlog: error:" in err


def test_help_documents_exit_codes(capsys) -> None:
    rc, out, _ = run(capsys, "--help")
    assert rc == 0
    assert "Exit codes: 0 success" in " ".join(out.split())
