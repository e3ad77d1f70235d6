"""FlightLog -> CSV -> FlightLog is exact: nanosecond times and bit-identical float64 values."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from io_strategies import assert_same_log, flight_logs

from qtrhlog.io import read_log, write_log
from qtrhlog.io.csv_writer import format_t_s
from qtrhlog.records import FlightLog, ImuStream, MagStream

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(flight_logs(shared_time_base=True))
def test_one_file_round_trip_is_exact(log: FlightLog) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "log.csv"
        assert write_log(log, path) == [path]
        back = read_log(path, check_plausibility=False)  # random values are not physical
    assert back.warnings == ()
    assert_same_log(log, back)


@SETTINGS
@given(flight_logs(shared_time_base=False))
def test_per_stream_round_trip_is_exact(log: FlightLog) -> None:
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "log.csv"
        written = write_log(log, out, per_stream=True)
        assert sorted(p.name for p in written) == sorted(f"log.{name}.csv" for name in log.streams())
        assert not out.exists()
        # the set is read by naming OUT.csv (absent) or any member
        back = read_log(out, check_plausibility=False)
        back_member = read_log(written[-1], check_plausibility=False)
    assert_same_log(log, back)
    assert_same_log(log, back_member)


def test_time_text_is_exact_decimal() -> None:
    t = np.array([-1_500_000_000, 0, 1, 1_700_000_000_123_456_789], dtype=np.int64)
    assert format_t_s(t) == ["-1.500000000", "0.000000000", "0.000000001", "1700000000.123456789"]


def test_one_file_interpolates_other_streams_onto_imu_and_leaves_outside_empty(tmp_path: Path) -> None:
    # IMU at 100 Hz over 0..1 s, mag at 10 Hz over 0.2..0.6 s with values linear in time:
    # linear interpolation reproduces a linear function exactly (up to rounding), and outside
    # 0.2..0.6 s the mag columns are empty.
    t = np.arange(101, dtype=np.int64) * 10_000_000
    imu = ImuStream(t, np.zeros((101, 3)), np.tile([0.0, 0.0, 9.81], (101, 1)))
    tm = np.arange(2, 7, dtype=np.int64) * 100_000_000
    mag = MagStream(tm, np.outer(tm / 1e9, [1.0, 2.0, 3.0]) * 1e-5)
    path = tmp_path / "x.csv"
    write_log(FlightLog(imu=imu, mag=mag), path)
    import pandas as pd

    table = pd.read_csv(path, comment="#")
    inside = (table.t_s >= 0.2) & (table.t_s <= 0.6)
    np.testing.assert_allclose(table.mag_y_T[inside], 2e-5 * table.t_s[inside], rtol=1e-12)
    assert table.mag_x_T[~inside].isna().all()
    back = read_log(path, check_plausibility=False)  # random values are not physical
    assert len(back.mag) == int(inside.sum())  # the mag stream now lives on the IMU time base
