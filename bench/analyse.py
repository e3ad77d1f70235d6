"""Benchmark ``qtrhlog analyse`` and ``qtrhlog report`` (prints numbers; not a test).

1. ``analyse`` on a 10-minute 1 kHz simulated hover log (600 000 IMU samples), with figures and
   with ``--no-figures`` (target: <= 15 s with figures), wall time of the whole command including
   start-up, and peak RSS;
2. ``report`` over 8 logs (1-minute 1 kHz hovers, different seeds) serially and with
   ``--workers 2`` (target: pool <= 0.65 x serial).

Besides wall time it prints the children's CPU time (user + sys): on a machine shared with other
work the wall time of a parallel run says little, the CPU time says what the run itself costs.

Logs are simulated once into ``bench/_data/`` (git-ignored) and reused. Each command runs once after
one warm-up run (numba's on-disk cache filled), so the numbers are steady-state. Run:

    python bench/analyse.py [--runs N]
"""

from __future__ import annotations

import argparse
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
DATA = HERE / "_data"
OUT = HERE / "_out"


def simulate(path: Path, duration_s: float, seed: int) -> None:
    if path.exists():
        return
    from qtrhlog.io import write_log
    from qtrhlog.sim import simulate as sim

    log = sim("hover", seed=seed, duration_s=duration_s, imu_rate_hz=1000.0)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_log(log, path)


def timed(cmd: list[str]) -> tuple[float, float, float]:
    """Wall seconds, CPU seconds (user + sys of the children) and peak RSS [MB] of a command."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    dt = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return dt, cpu, max(r0.ru_maxrss, r1.ru_maxrss) / 1024


def best_of(cmd: list[str], runs: int) -> tuple[float, float, float]:
    res = [timed(cmd) for _ in range(runs)]
    return min(r[0] for r in res), min(r[1] for r in res), max(r[2] for r in res)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1, help="timed runs per command (best is printed)")
    args = ap.parse_args()
    exe = [sys.executable, "-m", "qtrhlog"]

    long_log = DATA / "hover-600s-1khz.mcap"
    simulate(long_log, 600.0, seed=1)
    logs = DATA / "fleet60"
    for i in range(8):
        simulate(logs / f"hover-{i}.mcap", 60.0, seed=100 + i)
    OUT.mkdir(exist_ok=True)

    analyse = [*exe, "analyse", str(long_log), "-o", str(OUT / "long")]
    subprocess.run(analyse, check=True, stdout=subprocess.DEVNULL)  # warm-up: numba cache, page cache
    t_fig, c_fig, rss_fig = best_of(analyse, args.runs)
    t_nofig, c_nofig, rss_nofig = best_of([*analyse, "--no-figures"], args.runs)
    head = "analyse 10 min @ 1 kHz (600k IMU samples)"
    print(
        f"{head}, figures:    {t_fig:6.2f} s wall, {c_fig:6.2f} s CPU, peak RSS {rss_fig:5.0f} MB"
        " (target <= 15 s)"
    )
    print(f"{head}, no figures: {t_nofig:6.2f} s wall, {c_nofig:6.2f} s CPU, peak RSS {rss_nofig:5.0f} MB")

    report = [*exe, "report", str(logs), "-o", str(OUT / "fleet")]
    subprocess.run([*report, "--workers", "2"], check=True, stdout=subprocess.DEVNULL)  # warm-up
    t_serial, c_serial, _ = best_of([*report, "--workers", "1"], args.runs)
    t_pool, c_pool, _ = best_of([*report, "--workers", "2"], args.runs)
    print(f"report 8 logs (1 min @ 1 kHz each), serial:      {t_serial:6.2f} s wall, {c_serial:6.2f} s CPU")
    ratio = t_pool / t_serial
    print(
        f"report 8 logs (1 min @ 1 kHz each), --workers 2: {t_pool:6.2f} s wall, {c_pool:6.2f} s CPU"
        f" = {ratio:.2f} x serial wall"
        "  (target <= 0.65)"
    )
    shutil.rmtree(OUT, ignore_errors=True)


if __name__ == "__main__":
    main()
