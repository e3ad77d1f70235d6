"""Benchmark MCAP I/O: fast-path read, generic per-message decode, and write (not a test).

Synthesises a log with ``/imu`` at 1 kHz plus ``/mag`` and ``/reference/attitude`` at 100 Hz and
``/motors`` at 200 Hz, writes it with :func:`qtrhlog.io.mcap_writer.write_mcap`, reads it back
with :func:`qtrhlog.io.mcap_reader.read_mcap` (every stream, numpy fast path), and decodes the
same file's ``/imu`` channel with mcap-ros2-support's generic decoder, one message at a time
(non-seeking, ``log_time_order=False``, the reader's fastest mode). Prints samples/s, the ratio,
file size and peak memory (tracemalloc, measured in a separate untimed pass so that tracing does
not slow the timed one; plus the process's maximum RSS).

    python bench/io.py                      # 10-minute log
    python bench/io.py --minutes 1 60 --no-generic   # how time and memory grow with log length
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

from qtrhlog.io.mcap_reader import read_mcap
from qtrhlog.io.mcap_writer import write_mcap
from qtrhlog.records import AttitudeStream, FlightLog, ImuStream, MagStream, MotorStream


def synth(minutes: float, rng: np.random.Generator) -> FlightLog:
    n = int(minutes * 60 * 1000)
    t = np.arange(n, dtype=np.int64) * 1_000_000  # 1 kHz
    imu = ImuStream(t, rng.normal(0, 0.1, (n, 3)), rng.normal(0, 0.5, (n, 3)) + [0, 0, 9.81])
    t100, t200 = t[::10], t[::5]
    mag = MagStream(t100, rng.normal(0, 1e-6, (t100.size, 3)) + [2e-5, 0, -4e-5])
    ref = AttitudeStream(t100, rng.normal(0, 0.05, (t100.size, 3)), source="potentiometer")
    motors = MotorStream(t200, rng.uniform(400, 900, (t200.size, 4)), rng.uniform(0, 8, (t200.size, 4)), "N")
    return FlightLog(imu, mag, ref, motors, metadata={"bench": {"minutes": str(minutes)}})


def generic_imu(path: Path) -> int:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    n = 0
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _s, _c, _m, msg in reader.iter_decoded_messages(topics=["/imu"], log_time_order=False):
            _ = msg.angular_velocity.x, msg.linear_acceleration.z
            n += 1
    return n


def peak_mb(fn) -> float:  # noqa: ANN001
    tracemalloc.start()
    fn()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 1e6


def run(minutes: float, generic: bool, folder: Path) -> None:
    rng = np.random.default_rng(20261214)
    log = synth(minutes, rng)
    n_imu = len(log.imu)
    n_all = sum(len(s) for s in log.streams().values())
    path = folder / f"bench_{minutes:g}min.mcap"

    t0 = time.perf_counter()
    write_mcap(log, path)
    t_write = time.perf_counter() - t0
    t0 = time.perf_counter()
    back = read_mcap(path)
    t_read = time.perf_counter() - t0
    assert np.array_equal(back.imu.gyro_rad_s, log.imu.gyro_rad_s)
    print(
        f"--- {minutes:g}-minute log: {n_imu} IMU samples, {n_all} messages, {path.stat().st_size / 1e6:.1f} MB"
    )
    print(
        f"write  {t_write:7.3f} s  {n_imu / t_write:12,.0f} IMU samples/s  ({n_all / t_write:,.0f} messages/s)"
    )
    print(
        f"read   {t_read:7.3f} s  {n_imu / t_read:12,.0f} IMU samples/s  (all streams decoded; {n_all / t_read:,.0f} msgs/s)"
    )
    if generic:
        t0 = time.perf_counter()
        n = generic_imu(path)
        t_gen = time.perf_counter() - t0
        assert n == n_imu
        print(f"generic{t_gen:7.3f} s  {n_imu / t_gen:12,.0f} IMU samples/s  (mcap-ros2-support, /imu only)")
        print(f"ratio  fast read / generic decode = {t_gen / t_read:.1f}x")
    print(
        f"peak traced memory: write {peak_mb(lambda: write_mcap(log, path)):.0f} MB, "
        f"read {peak_mb(lambda: read_mcap(path)):.0f} MB "
        f"(the log's own arrays: {sum(v.nbytes for s in log.streams().values() for _, v in s.values()) / 1e6:.0f} MB)"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--minutes", type=float, nargs="+", default=[10.0])
    ap.add_argument("--no-generic", action="store_true", help="skip the (slow) generic decoder")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        for minutes in args.minutes:
            run(minutes, not args.no_generic, Path(d))
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"max RSS of the process: {rss:.0f} MB")


if __name__ == "__main__":
    main()
