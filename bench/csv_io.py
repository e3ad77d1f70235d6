"""Benchmark CSV I/O (not a test): write and read a synthetic log, one file and per stream.

The log has ``imu`` at 1 kHz plus ``mag`` at 100 Hz (so the one-file CSV has 10 value columns per
row: 6 IMU + 3 interpolated mag, plus ``t_s``). Values are full-precision float64 noise, which is
the worst case for the shortest round-trip formatter (17 significant digits nearly everywhere).
Prints rows/s for writing and reading, the file size, and a check that the read-back IMU values
are bit-identical. The formatter's one-off load (or compile, on a fresh checkout) is timed apart.

    python bench/csv_io.py                 # 10-minute log (600 k IMU rows)
    python bench/csv_io.py --minutes 1
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from qtrhlog.io import read_log, write_log
from qtrhlog.records import FlightLog, ImuStream, MagStream


def synth(minutes: float, rng: np.random.Generator) -> FlightLog:
    n = int(minutes * 60 * 1000)
    t = np.arange(n, dtype=np.int64) * 1_000_000
    imu = ImuStream(t, rng.normal(0, 0.1, (n, 3)), rng.normal(0, 0.5, (n, 3)) + [0, 0, 9.81])
    mag = MagStream(t[::10], rng.normal(0, 1e-6, (t[::10].size, 3)) + [2e-5, 0, -4e-5])
    return FlightLog(imu, mag)


def timed(fn):  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    args = ap.parse_args()
    log = synth(args.minutes, np.random.default_rng(1))
    n = len(log.imu)
    with tempfile.TemporaryDirectory() as d:
        # first call: loads (or, on a fresh checkout, compiles) the numba formatter
        _, tc = timed(lambda: write_log(synth(0.001, np.random.default_rng(2)), Path(d) / "warm.csv"))
        print(f"formatter load/compile (first write): {tc:.2f} s")
        one = Path(d) / "log.csv"
        _, tw = timed(lambda: write_log(log, one))
        back, tr = timed(lambda: read_log(one))
        exact = np.array_equal(back.imu.gyro_rad_s, log.imu.gyro_rad_s) and np.array_equal(
            back.imu.t_ns, log.imu.t_ns
        )
        print(f"one file  : {n} rows x 10 values, {one.stat().st_size / 1e6:.1f} MB")
        print(
            f"  write {tw:6.2f} s  {n / tw:10.0f} rows/s   read {tr:6.2f} s  {n / tr:10.0f} rows/s"
            f"   exact={exact}"
        )
        files, tw = timed(lambda: write_log(log, Path(d) / "ps.csv", per_stream=True))
        back, tr = timed(lambda: read_log(files[0]))
        rows = n + len(log.mag)
        print(f"per stream: {rows} rows in {len(files)} files")
        print(f"  write {tw:6.2f} s  {rows / tw:10.0f} rows/s   read {tr:6.2f} s  {rows / tr:10.0f} rows/s")


if __name__ == "__main__":
    main()
