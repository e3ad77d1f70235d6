"""Benchmark MCAP I/O: fast-path read, generic per-message decode, and write (not a test).

Synthesises a log with ``/imu`` at 1 kHz plus ``/mag`` and ``/reference/attitude`` at 100 Hz and
``/motors`` at 200 Hz, writes it with :func:`qtrhlog.io.mcap_writer.write_mcap`, reads it back
with :func:`qtrhlog.io.mcap_reader.read_mcap` (every stream, numpy fast path), and decodes the
same file's ``/imu`` channel with mcap-ros2-support's generic decoder, one message at a time
(non-seeking, ``log_time_order=False``, the reader's fastest mode). Prints samples/s (best of
``--repeat`` runs, wall clock and CPU time, because the machine may be shared), the ratio, file
size and peak memory (tracemalloc, measured in a separate untimed pass so that tracing does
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


def timed(fn, repeat: int) -> tuple[float, float]:  # noqa: ANN001
    """Best wall-clock and CPU seconds of ``repeat`` runs (the machine may be shared)."""
    walls, cpus = [], []
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
    return min(walls), min(cpus)


def rate(label: str, n: int, wall: float, cpu: float, note: str) -> None:
    """Samples/s by wall clock and by CPU time (all threads of the process: the reader's prefetch
    thread counts; on a shared machine the CPU figure is the steadier one)."""
    print(
        f"{label:8s} {wall:7.3f} s wall ({cpu:6.3f} s CPU)  {n / wall:12,.0f} samples/s "
        f"({n / cpu:,.0f}/s CPU)  {note}"
    )


def run(minutes: float, generic: bool, folder: Path, repeat: int) -> None:
    rng = np.random.default_rng(20261214)
    log = synth(minutes, rng)
    n_imu = len(log.imu)
    n_all = sum(len(s) for s in log.streams().values())
    path = folder / f"bench_{minutes:g}min.mcap"
    arrays_mb = sum(v.nbytes for s in log.streams().values() for _, v in s.values()) / 1e6

    w_write, c_write = timed(lambda: write_mcap(log, path), repeat)
    w_read, c_read = timed(lambda: read_mcap(path), repeat)
    back = read_mcap(path)
    assert np.array_equal(back.imu.gyro_rad_s, log.imu.gyro_rad_s)
    size_mb = path.stat().st_size / 1e6
    print(
        f"--- {minutes:g}-minute log: {n_imu:,} IMU samples, {n_all:,} messages in all, {size_mb:.1f} MB file"
    )
    rate("write", n_imu, w_write, c_write, f"IMU ({n_all / w_write:,.0f} messages/s, all streams)")
    rate("read", n_imu, w_read, c_read, f"IMU ({n_all / w_read:,.0f} messages/s, all streams decoded)")
    if generic:
        w_gen, c_gen = timed(lambda: generic_imu(path), 1)
        rate("generic", n_imu, w_gen, c_gen, "IMU (mcap-ros2-support, /imu only, one message at a time)")
        print(f"ratio    fast read / generic decode: {w_gen / w_read:.1f}x wall, {c_gen / c_read:.1f}x CPU")
    p_write = peak_mb(lambda: write_mcap(log, path))
    p_read = peak_mb(lambda: read_mcap(path))
    print(
        f"peak traced memory: write {p_write:.0f} MB, read {p_read:.0f} MB "
        f"(the log's arrays: {arrays_mb:.0f} MB)"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--minutes", type=float, nargs="+", default=[10.0])
    ap.add_argument("--no-generic", action="store_true", help="skip the (slow) generic decoder")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs of read and write; the best is shown")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        for minutes in args.minutes:
            run(minutes, not args.no_generic, Path(d), args.repeat)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"max RSS of the process: {rss:.0f} MB")


if __name__ == "__main__":
    main()
