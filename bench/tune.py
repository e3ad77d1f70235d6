"""Tuning benchmark: ``qtrhlog tune`` (leave-one-log-out cross-validation) on BROAD's trials.

    python bench/tune.py                       # cf, ekf7 and ekf7-rts on ../shared/data/broad
    python bench/tune.py --broad DIR --estimators cf,ekf7,ekf9
    python bench/tune.py --no-write            # print only
    python bench/tune.py --workers 1 --no-write  # all runs in this process (the speed-up's base)

BROAD: D. Laidig, M. Caruso, A. Cereatti, T. Seel, "BROAD -- A Benchmark for Robust Inertial
Orientation Estimation", Data 6(7):72, 2021, doi:10.3390/data6070072 (CC BY 4.0).

What runs is qtrhlog's own API, as ``qtrhlog tune`` runs it: ``read_log`` -> ``prepare_log``
(``--calibration auto``) once per trial, then :func:`qtrhlog.tune.tune` per estimator with its
default tunable parameters and the default criterion (inclination RMS over each trial's
``movement`` samples), its runs spread over ``--workers`` processes (default: ``tune``'s, the
CPUs available). Times are wall clock and CPU time, this process's and its workers' (the machine
may be shared: CPU time is the figure to compare between runs). Goal: the six development trials
x cf, ekf7 and the smoother ekf7-rts, cross-validation included, in <= 2 minutes on a 2-core
machine.

Writes ``bench/TUNE.md`` (the tables) and ``bench/tune.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
BROAD_DEFAULT = REPO.parent / "shared" / "data" / "broad"
CITATION = (
    "BROAD: D. Laidig, M. Caruso, A. Cereatti, T. Seel, Data 6(7):72, 2021, "
    "doi:10.3390/data6070072 (CC BY 4.0)"
)


def run(broad: Path, estimators: list[str], workers: int | None = None) -> dict[str, Any]:
    from qtrhlog.io import read_log
    from qtrhlog.tune import default_workers, prepare_log, tune

    paths = sorted(broad.glob("*.hdf5"))
    if not paths:
        raise SystemExit(f"no BROAD trials (*.hdf5) in {broad}")
    t0, c0 = time.perf_counter(), time.process_time()
    logs = [prepare_log(read_log(p), p.stem) for p in paths]
    prep = {"wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0}
    print(f"read and calibrated {len(logs)} trials in {prep['wall_s']:.1f} s", file=sys.stderr)
    warm: dict[str, float] = {}
    results = {}
    for name in estimators:
        # compile (or load from numba's cache) the kernels outside the timing: one short run
        from qtrhlog.estimate import run_estimator

        t = time.perf_counter()
        run_estimator(name, logs[0].inputs, covariance=False)
        warm[name] = time.perf_counter() - t
        r = tune(logs, name, workers=workers)
        results[name] = r.to_dict()
        print(
            f"{name}: {r.wall_s:.1f} s wall, {r.cpu_s:.1f} s CPU, {r.n_runs} runs, {r.workers} worker(s)",
            file=sys.stderr,
        )
    return {
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "load_average": list(os.getloadavg()),
        "trials": [p.name for p in paths],
        "workers": default_workers(len(logs)) if workers is None else min(workers, len(logs)),
        "prepare": prep,
        "first_run_s": warm,
        "results": results,
        "total_wall_s": prep["wall_s"] + sum(r["wall_s"] for r in results.values()),
        "total_cpu_s": prep["cpu_s"] + sum(r["cpu_s"] for r in results.values()),
    }


def _f(x: float | None) -> str:
    return "-" if x is None else f"{x:.2f}"


def render(doc: dict[str, Any]) -> str:
    lines = [
        "# Tuning benchmark (`bench/tune.py`)",
        "",
        f"`qtrhlog tune` on the {len(doc['trials'])} BROAD development trials ({CITATION}), "
        "`--calibration auto`, criterion: inclination RMS over each trial's `movement` samples, "
        "leave-one-log-out cross-validation. Degrees. "
        f"Machine: {doc['machine']}, load average {', '.join(f'{x:.1f}' for x in doc['load_average'])} "
        f"at the start (shared: compare CPU times). Runs in {doc['workers']} process(es) "
        "(`--workers`; CPU times include the workers').",
        "",
        f"Total: {doc['total_wall_s']:.1f} s wall, {doc['total_cpu_s']:.1f} s CPU (reading and "
        f"calibrating the trials {doc['prepare']['wall_s']:.1f} s; first kernel runs, compile or "
        f"cache load, outside the timing: "
        + ", ".join(f"{k} {v:.1f} s" for k, v in doc["first_run_s"].items())
        + ").",
        "",
    ]
    for name, r in doc["results"].items():
        tuned = ", ".join(f"`{k}` = {v:.4g}" for k, v in r["params"].items())
        lines += [
            f"## {name}",
            "",
            f"Tuned on all six: {tuned}. {r['n_runs']} runs in {r['wall_s']:.1f} s "
            f"({r['cpu_s']:.1f} s CPU); {r['method']}.",
            "",
            "| trial | default | in-sample | cross-validated | tuned without this trial |",
            "|---|---:|---:|---:|---|",
        ]
        for x in r["logs"]:
            held = ", ".join(f"{k} {v:.3g}" for k, v in x["cv_params"].items())
            errs = " | ".join(
                _f(x[k]) + (" (diverged)" if x.get(d) is not None else "")
                for k, d in (
                    ("default_deg", ""),
                    ("in_sample_deg", "in_sample_diverged_at_s"),
                    ("cv_deg", "cv_diverged_at_s"),
                )
            )
            lines.append(f"| {x['name']} | {errs} | {held} |")
        lines.append(
            f"| **mean** | {_f(r['mean_default_deg'])} | {_f(r['mean_in_sample_deg'])} | "
            f"{_f(r['mean_cv_deg'])} | |"
        )
        for w in r["warnings"]:
            lines += ["", f"Warning: {w}"]
        lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--broad", type=Path, default=BROAD_DEFAULT, help="folder of BROAD trials (*.hdf5)")
    ap.add_argument(
        "--estimators", default="cf,ekf7,ekf7-rts", help="comma-separated (default cf,ekf7,ekf7-rts)"
    )
    ap.add_argument(
        "--workers", type=int, default=None, help="processes per tune (default: the CPUs available)"
    )
    ap.add_argument("--no-write", action="store_true", help="print only")
    a = ap.parse_args(argv)
    sys.path.insert(0, str(REPO))  # this checkout's qtrhlog, whichever one is installed
    doc = run(a.broad, [n.strip() for n in a.estimators.split(",") if n.strip()], a.workers)
    text = render(doc)
    print(text)
    if not a.no_write:
        (HERE / "TUNE.md").write_text(text, encoding="utf-8")
        (HERE / "tune.json").write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
