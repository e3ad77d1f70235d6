"""Benchmark: simulate 10 minutes of flight with a 1 kHz IMU (plant + controller + sensors).

Usage: python bench/sim.py [--duration 600] [--scenario hover] [--imu-rate 1000] [--write OUT.mcap]

Prints the wall time (and the process CPU time, which is what an idle machine's wall time would
be for this single-threaded run) of a short warm-up run (numba compilation or cache load), then of the full
run split into the compiled closed loop and the rest (sensor models and FlightLog assembly), and
optionally the time to write the log. Target (issue 3): <= 10 s for 600 s at 1 kHz.
"""

from __future__ import annotations

import argparse
import time


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--scenario", default="hover")
    ap.add_argument("--imu-rate", type=float, default=1000.0)
    ap.add_argument("--write", default=None)
    args = ap.parse_args()

    t0 = time.perf_counter()
    from qtrhlog.sim import simulate

    t_import = time.perf_counter() - t0
    t0 = time.perf_counter()
    simulate(args.scenario, duration_s=60.0 if args.scenario == "hover" else 5.0, imu_rate_hz=args.imu_rate)
    t_warm = time.perf_counter() - t0

    marks: list[tuple[float, float]] = []
    c0 = time.process_time()
    t0 = time.perf_counter()
    log = simulate(
        args.scenario,
        duration_s=args.duration,
        imu_rate_hz=args.imu_rate,
        progress=lambda f: marks.append((f, time.perf_counter())),
    )
    t_total = time.perf_counter() - t0
    cpu_total = time.process_time() - c0
    # the loop reports 0..0.85 of the progress; the remainder is sensors + assembly
    t_loop = next(t for f, t in marks if f >= 0.85 - 1e-9) - t0
    n = len(log.imu)
    print(f"import qtrhlog.sim: {t_import:.2f} s; warm-up (compile or cache load): {t_warm:.2f} s")
    print(
        f"{args.scenario} {args.duration:.0f} s at {args.imu_rate:.0f} Hz ({n} IMU samples): "
        f"total {t_total:.2f} s = closed loop {t_loop:.2f} s + sensors/assembly {t_total - t_loop:.2f} s "
        f"({n / t_total / 1e3:.0f} k samples/s); CPU time {cpu_total:.2f} s "
        "(wall time exceeds CPU time when other processes share the cores)"
    )
    if args.write:
        from qtrhlog.io import write_log

        t0 = time.perf_counter()
        write_log(log, args.write)
        print(f"write {args.write}: {time.perf_counter() - t0:.2f} s")


if __name__ == "__main__":
    main()
