"""Benchmark: ``qtrhlog reproduce`` end to end (target: <= 3 minutes on the development machine).

Usage: python bench/reproduce.py [--out DIR] [--no-figures]

Runs the command in a fresh process (so numba cache loading and imports count) and prints its wall
time and CPU time, then, in-process, the time of every claim, the chapter 5 figure data and the
report writing (figures rendered) -- the slowest items first.
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=None)
    ap.add_argument("--no-figures", action="store_true")
    args = ap.parse_args()
    out = Path(args.out or tempfile.mkdtemp(prefix="qtrhlog-reproduce-")) / "reproduce"
    cmd = [sys.executable, "-m", "qtrhlog", "reproduce", "-o", str(out), "--json"]
    if args.no_figures:
        cmd.append("--no-figures")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    print(
        f"qtrhlog reproduce (fresh process): wall {wall:.1f} s, CPU {cpu:.1f} s, "
        f"peak RSS {after.ru_maxrss / 1024:.0f} MiB"
    )

    from qtrhlog.reproduce.run import compute_all, write_reproduction

    t0 = time.perf_counter()
    rep = compute_all()
    t_compute = time.perf_counter() - t0
    t0 = time.perf_counter()
    write_reproduction(rep, out.with_name("reproduce-inproc"), figures=not args.no_figures)
    t_write = time.perf_counter() - t0
    print(f"in-process: compute {t_compute:.1f} s, write report {t_write:.1f} s")
    for name, t in sorted(rep.timings_s.items(), key=lambda kv: -kv[1])[:12]:
        print(f"  {name:40s} {t:7.2f} s")


if __name__ == "__main__":
    main()
