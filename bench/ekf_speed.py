"""End-to-end speed of ``run_estimator("ekf7" / "ekf9", inputs)`` on one log (not a test; prints numbers).

    python bench/ekf_speed.py                                  # bench/_data/suite/hover-10min-1khz.mcap
    python bench/ekf_speed.py --log LOG --repeat 5 --estimators ekf7

The log is read once and turned into ``EstimatorInputs`` (``qtrhlog.io.read_log``,
``qtrhlog.estimate.inputs_from_log``), outside the timing. Each estimator first runs on the log's
first 2 s (numba compile / cache load excluded), then ``--repeat`` times on the whole log; the best
process CPU time (``time.process_time``: fairer than wall time on a shared machine) is reported as
ns/sample and M samples/s, with the monitor's alarms (``inconsistent_at_s``) and divergence.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from qtrhlog.estimate import inputs_from_log, run_estimator
from qtrhlog.io import read_log

DEFAULT_LOG = Path(__file__).resolve().parent / "_data" / "suite" / "hover-10min-1khz.mcap"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", type=Path, default=DEFAULT_LOG)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--estimators", nargs="+", default=["ekf7", "ekf9"])
    a = ap.parse_args()
    log = read_log(a.log)
    inp = inputs_from_log(log)
    head = inputs_from_log(log.between(log.t_start_ns, log.t_start_ns + 2 * 10**9))
    for name in a.estimators:
        run_estimator(name, head)
        best = float("inf")
        for _ in range(a.repeat):
            c0 = time.process_time()
            est = run_estimator(name, inp)
            best = min(best, time.process_time() - c0)
        print(
            f"{name}: {inp.n:,} samples, best CPU {best:.3f} s of {a.repeat} = "
            f"{best / inp.n * 1e9:.0f} ns/sample "
            f"= {inp.n / best / 1e6:.2f} M samples/s; alarms {len(est.inconsistent_at_s)}, "
            f"diverged {est.diverged_at_s}"
        )
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")


if __name__ == "__main__":
    main()
