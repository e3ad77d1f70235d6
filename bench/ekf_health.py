"""Numerical health of ekf7 and ekf9 over 10^7 steps of adversarial input (not a test; prints numbers).

    python bench/ekf_health.py                 # 1e7 steps each, seed 1
    python bench/ekf_health.py --steps 1e6 --seed 3

Input (``tests/estimate/ekf_health.py::adversarial_chunk``, 10^6-sample chunks): a tumbling
vehicle with ±50 % dt jitter, gyro spikes at ±34.9 rad/s (one per 1000 samples), accelerometer
clipped at ±16 g (300-sample bursts), vertical-nose stretches (pitch ±90°), NaN samples, 10 s
pauses and a 120 s gap per chunk, magnetometer drop-outs. After every step: is ``P`` symmetric
(max relative asymmetry), positive definite (Cholesky), are the rotation rows orthonormal, how
large is ``trace(P)``; divergence (the kernels' own test) is reported with its step and time.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "estimate"))

from ekf_health import (  # noqa: E402
    S_ASYM,
    S_DIVERGED,
    S_FIRST_NOT_PD,
    S_NOT_PD,
    S_R2,
    S_R2R3,
    S_R3,
    S_STEPS,
    S_TRACE,
    run_health,
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=float, default=1e7)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--chunk", type=int, default=1_000_000)
    a = ap.parse_args()
    n = int(a.steps)
    run_health(7, 2000, np.random.default_rng(0))  # compile (or load the numba cache) first
    run_health(9, 2000, np.random.default_rng(0))
    for nx in (7, 9):
        t0 = time.perf_counter()
        s, t_end = run_health(nx, n, np.random.default_rng(a.seed), chunk=a.chunk)
        dt = time.perf_counter() - t0
        div = "none" if s[S_DIVERGED] < 0 else f"at step {int(s[S_DIVERGED])}"
        pd = (
            "every step"
            if s[S_NOT_PD] == 0
            else f"FAILED {int(s[S_NOT_PD])} steps (first {int(s[S_FIRST_NOT_PD])})"
        )
        print(
            f"ekf{nx}: {int(s[S_STEPS])} checked steps of {n} ({t_end:.0f} s of log) in {dt:.1f} s "
            f"(incl. input generation); P positive definite: {pd}; max |P - P^T| / max|P| = {s[S_ASYM]:.2e}; "
            f"max trace(P) = {s[S_TRACE]:.3g}; max ||r3| - 1| = {s[S_R3]:.2e}"
            + (f", max ||r2| - 1| = {s[S_R2]:.2e}, max |r2.r3| = {s[S_R2R3]:.2e}" if nx == 9 else "")
            + f"; divergence: {div}"
        )


if __name__ == "__main__":
    main()
