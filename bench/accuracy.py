"""Accuracy benchmark: every estimator and comparator on BROAD's real trials and on the bundled
simulated logs, scored by inclination and heading RMSE.

    python bench/accuracy.py                 # BROAD from ../shared/data/broad beside the repository
    python bench/accuracy.py --broad DIR     # elsewhere
    python bench/accuracy.py --no-write      # print only
    python bench/accuracy.py --render-only   # re-render RESULTS.md's section from bench/accuracy.json

BROAD: D. Laidig, M. Caruso, A. Cereatti, T. Seel, "BROAD -- A Benchmark for Robust Inertial
Orientation Estimation", Data 6(7):72, 2021, doi:10.3390/data6070072 (CC BY 4.0).

What runs is qtrhlog itself, as a user runs it: ``read_log`` -> ``resolve_calibration(log,
"auto")`` -> ``run_estimator(name, log)`` with default parameters -> ``evaluate``. On a BROAD trial
the score is over the trial's ``movement`` samples (the log's scored window, the evaluate stage's
default) against the optical reference; the simulated logs (``datasets/sim-*.mcap``) are scored
against simulation truth over the whole log. Inclination = the angle between the estimated and the
reference gravity direction, heading = the remaining rotation about the vertical
(:mod:`qtrhlog.evaluate.attitude_error`). Heading needs a magnetometer: an estimator that runs
without one (yaw gyro-only) has a meaningless heading error on BROAD, where the log has a
magnetometer and no initial heading is removed. An estimator that fails on a log is listed with the
reason, never left out silently.

Writes a markdown section of ``bench/RESULTS.md`` between :data:`BEGIN` and :data:`END` (a rerun
replaces it; ``bench/run.py`` keeps it) and ``bench/accuracy.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
BROAD_DEFAULT = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "broad"
BEGIN = "<!-- accuracy:begin (bench/accuracy.py writes this section) -->"
END = "<!-- accuracy:end -->"
CITATION = (
    "BROAD: D. Laidig, M. Caruso, A. Cereatti, T. Seel, Data 6(7):72, 2021, "
    "doi:10.3390/data6070072 (CC BY 4.0)"
)
COMPARATORS = ("imufusion", "madgwick", "mahony", "vqf", "vqf-offline")
BASELINE = "vqf"
#: rows of an estimator with a non-default option: ``{row name: (estimator, parameters)}``
OPTION_ROWS: dict[str, tuple[str, dict[str, Any]]] = {
    f"{n} (acc_lowpass_s=2)": (n, {"acc_lowpass_s": 2.0}) for n in ("ekf7-rts", "ekf9-rts")
}


def splice_section(text: str, section: str) -> str:
    """``text`` with its BEGIN..END section replaced by ``section`` (appended when it has none)."""
    if BEGIN in text and END in text:
        a, b = text.index(BEGIN), text.index(END) + len(END)
        return text[:a] + section + text[b:]
    return text.rstrip("\n") + "\n\n" + section + "\n"


def kept_section(text: str) -> str:
    """The BEGIN..END section of ``text`` ('' when it has none): what ``bench/run.py`` carries over."""
    if BEGIN in text and END in text:
        return text[text.index(BEGIN) : text.index(END) + len(END)]
    return ""


def tuned_rows(tune_doc: dict[str, Any] | None, log_name: str) -> dict[str, tuple[str, dict[str, Any]]]:
    """The cross-validated rows for one log from ``bench/tune.json``: ``{row name: (estimator,
    parameters)}``, the parameters tuned on the *other* trials (``cv_params``) for a trial that
    took part in the tuning, else (a simulated log) the parameters tuned on all of them."""
    out: dict[str, tuple[str, dict[str, Any]]] = {}
    for name, r in ((tune_doc or {}).get("results") or {}).items():
        held = {x["name"]: x["cv_params"] for x in r["logs"]}
        params = held.get(log_name, r["params"])
        out[f"{name} (tuned)"] = (name, {**(r.get("base") or {}), **params})
    return out


def score_log(
    path: Path, names: list[str], against: str, tuned: dict[str, tuple[str, dict[str, Any]]] | None = None
) -> dict[str, Any]:
    """Every estimator in ``names`` on one log through qtrhlog's API, and the ``tuned`` rows
    (:func:`tuned_rows`); degrees."""
    from qtrhlog.calibrate import resolve_calibration
    from qtrhlog.errors import QtrhlogError
    from qtrhlog.estimate import run_estimator
    from qtrhlog.evaluate import evaluate
    from qtrhlog.io import read_log

    t0 = time.perf_counter()
    log = read_log(path)
    cal = resolve_calibration(log, "auto")
    row: dict[str, Any] = {
        "file": path.name,
        "calibration": cal.note,
        "warnings": [w.replace(str(path), path.name) for w in log.warnings],  # no machine paths
        "estimators": {},
    }
    jobs = [(name, name, None) for name in names] + [(r, n, p) for r, (n, p) in (tuned or {}).items()]
    for name, estimator, params in jobs:
        t1 = time.perf_counter()
        try:
            est = run_estimator(estimator, cal.log, params, covariance=False)
            r = evaluate(est, cal.log, against=against, phases=False)  # type: ignore[arg-type]
        except QtrhlogError as exc:
            row["estimators"][name] = {"failed": ": ".join(x for x in (exc.stream, exc.problem) if x)}
            continue
        if r is None:
            row["estimators"][name] = {"failed": "nothing to score against"}
            continue
        whole = {p.name: p for p in r.phases}.get("whole_log")
        lat = None if r.latency is None else r.latency.latency_s
        # evaluate compensates only a latency that differs from 0 at 95 % (else it is noise)
        rc = evaluate(est, cal.log, against=against, phases=False, compensate_latency=True)  # type: ignore[arg-type]

        def deg(m: Any) -> float | None:
            return None if m is None else math.degrees(m.rms)

        row["estimators"][name] = {
            "inclination_rmse_deg": deg(r.inclination),
            "heading_rmse_deg": deg(r.heading),
            "latency_ms": None if lat is None else 1e3 * lat,
            "inclination_rmse_deg_latency_compensated": None if rc is None else deg(rc.inclination),
            "n_scored": r.n_samples,
            "scored_window": None if r.scored_window is None else r.scored_window[0],
            "whole_log_inclination_rmse_deg": None if whole is None else deg(whole.angles.get("inclination")),
            "diverged_at_s": est.diverged_at_s,
            "seconds": time.perf_counter() - t1,
        }
    row["seconds"] = time.perf_counter() - t0
    return row


def summarise(rows: list[dict[str, Any]], names: list[str], key: str) -> dict[str, dict[str, Any]]:
    """Per estimator: median and worst over the logs, and the median of the per-log ratio to VQF online."""
    out: dict[str, dict[str, Any]] = {}
    for name in names:
        vals, ratios = [], []
        for row in rows:
            v = row["estimators"].get(name, {}).get(key)
            b = row["estimators"].get(BASELINE, {}).get(key)
            if v is None:
                continue
            vals.append(v)
            if b:
                ratios.append(v / b)
        out[name] = {
            "median": statistics.median(vals) if vals else None,
            "worst": max(vals) if vals else None,
            "n_logs": len(vals),
            "median_ratio_to_vqf": statistics.median(ratios) if ratios else None,
            "worst_ratio_to_vqf": max(ratios) if ratios else None,
        }
    return out


def _f(x: float | None, nd: int = 2) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x:.{nd}f}"


def table(
    rows: list[dict[str, Any]], names: list[str], key: str, summary: dict[str, Any], ratios: bool = True
) -> list[str]:
    """A markdown table of ``key`` per estimator and log, with the median and worst (and, with
    ``ratios``, the ratios to VQF online)."""
    short = [r["file"].split("_")[0] if r["file"].endswith(".hdf5") else Path(r["file"]).stem for r in rows]
    extra = ["median", "worst"] + (["median ratio to VQF", "worst ratio"] if ratios else [])
    lines = ["| estimator | " + " | ".join(short + extra) + " |"]
    lines.append("|---|" + "---:|" * (len(rows) + len(extra)))
    for name in names:
        cells = []
        for r in rows:
            e = r["estimators"].get(name, {})
            cells.append("failed" if "failed" in e else _f(e.get(key)))
        s = summary[name]
        cells += [_f(s["median"]), _f(s["worst"])]
        if ratios:
            cells += [_f(s["median_ratio_to_vqf"], 1), _f(s["worst_ratio_to_vqf"], 1)]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


#: qtrhlog's own online filters and offline smoothers (the goals of issue 17 are stated on them)
ONLINE = ("cf", "ekf7", "ekf9")
SMOOTHERS = ("ekf7-rts", "ekf9-rts")
#: the inclination scored after shifting each estimate by its own measured latency
COMPENSATED = "inclination_rmse_deg_latency_compensated"


def goals(rows: list[dict[str, Any]]) -> list[str]:
    """Issue 17's accuracy goals on BROAD (inclination), each trial's figures and whether met: the
    best online filter within 1.2x of VQF online on every trial; a smoother at or below VQF offline
    on at least four trials; ``cf (tuned)`` within 2x of VQF online on the undisturbed trials."""

    def inc(r: dict[str, Any], n: str, key: str = "inclination_rmse_deg") -> float | None:
        v: float | None = r["estimators"].get(n, {}).get(key)
        return v

    def best(r: dict[str, Any], group: tuple[str, ...]) -> tuple[str, float] | None:
        c = [(n, v) for n in r["estimators"] if n.split(" ")[0] in group and (v := inc(r, n)) is not None]
        return min(c, key=lambda x: x[1]) if c else None

    out = ["Goals (inclination, BROAD):", ""]
    cells, ok1 = [], True
    for r in rows:
        b, v = best(r, ONLINE), inc(r, BASELINE)
        if b is None or not v:
            continue
        ok1 &= b[1] <= 1.2 * v
        cells.append(f"{r['file'][:2]} {b[0]} {b[1] / v:.2f}x")
    out.append(
        "- best online filter within 1.2x of VQF online on every trial: "
        f"{'met' if ok1 else 'NOT met'} ({', '.join(cells)})"
    )
    smoothers = sorted({n for r in rows for n in r["estimators"] if n.split(" ")[0] in SMOOTHERS})
    for key in ("inclination_rmse_deg", COMPENSATED):
        for n in smoothers:
            k = [
                r["file"][:2]
                for r in rows
                if (v := inc(r, n, key)) is not None and (o := inc(r, "vqf-offline", key)) and v <= o
            ]
            which = f"{len(k)}: {', '.join(k) or 'none'}"
            if key == COMPENSATED:
                out.append(f"- (no goal; both latency-compensated) {n} at or below VQF offline: {which}")
            else:
                out.append(
                    f"- {n} at or below VQF offline on >= 4 of {len(rows)} trials: "
                    f"{'met' if len(k) >= 4 else 'NOT met'} ({which})"
                )
    und = [r for r in rows if "undisturbed" in r["file"]]
    cells, ok3 = [], bool(und)
    for r in und:
        v, b = inc(r, "cf (tuned)"), inc(r, BASELINE)
        if v is None or not b:
            ok3 = False
            continue
        ok3 &= v <= 2 * b
        cells.append(f"{r['file'][:2]} {v / b:.2f}x")
    out.append(
        "- cf (tuned) within 2x of VQF online on the undisturbed trials: "
        f"{'met' if ok3 else 'NOT met'} ({', '.join(cells)})"
    )
    diverged = sorted(
        {
            f"{n} on {r['file'][:2]}"
            for r in rows
            for n, e in r["estimators"].items()
            if e.get("diverged_at_s") is not None
        }
    )
    out.append(f"- divergence (reported, never silent): {', '.join(diverged) or 'none'}")
    return out + [""]


def render(doc: dict[str, Any]) -> str:
    names = doc["estimators"]
    out = [
        BEGIN,
        "## Accuracy: inclination and heading RMSE [deg]",
        "",
        f"Generated by `python bench/accuracy.py` on {doc['generated_utc']} in {doc['seconds']:.0f} s "
        f"(qtrhlog {doc['versions']['qtrhlog']}, vqf {doc['versions'].get('vqf', '-')}; "
        f"{doc['machine']}). Every estimator with its default parameters, `--calibration auto`, "
        "through qtrhlog's own API (read_log -> calibrate -> estimate -> evaluate). Inclination = angle "
        "between estimated and reference gravity direction; heading = the rotation about the vertical "
        "that remains (BROAD's definitions). Ratios are per log against `vqf` (VQF online, 9D), then "
        "the median / worst over logs. Regenerate with the same command; do not edit by hand.",
        "",
    ]
    if any(n in OPTION_ROWS for n in names):
        out += [
            "Rows `NAME (option=value)`: NAME with that one option changed from its default (here the "
            "smoothers' zero-phase accelerometer low-pass in the almost-inertial frame, "
            "`qtrhlog.estimate.acc_lowpass`; off by default).",
            "",
        ]
    if (doc.get("tuned") or {}).get("from"):
        out += [
            "Rows `NAME (tuned)`: NAME with the parameters `bench/tune.py` found by leave-one-trial-out "
            f"cross-validation (`{doc['tuned']['from']}`, criterion {doc['tuned']['criterion']}): each "
            "BROAD trial is scored with the parameters tuned on the *other five*, so the figure is a "
            "held-out one; the simulated logs with the parameters tuned on all six BROAD trials.",
            "",
        ]
    broad = doc["broad"]
    if broad["rows"]:
        out += [
            f"### BROAD, {len(broad['rows'])} trials, over the `movement` samples, "
            "against optical motion capture",
            "",
            f"Data: {CITATION}. A development set (of the benchmark's 39 trials): no per-trial constants.",
            "",
            "Inclination RMSE [deg]:",
            "",
            *table(broad["rows"], names, "inclination_rmse_deg", broad["inclination"]),
            "",
            "Heading RMSE [deg] (no initial heading is removed, as the trials have a magnetometer: an "
            "estimator whose yaw is gyro-only is judged on its arbitrary start; `–` = no yaw):",
            "",
            *table(broad["rows"], names, "heading_rmse_deg", broad["heading"]),
            "",
            "Latency [ms]: how far each estimate lags the optical reference (qtrhlog's estimate, "
            "cross-correlation of angular rates; not compensated in the tables above). A zero-lag "
            "smoother and offline VQF both show it, so most of it is the IMU-to-reference timing "
            "of the recording, common to every estimator:",
            "",
            *table(broad["rows"], names, "latency_ms", broad["latency"], ratios=False),
            "",
            "Inclination RMSE [deg] after shifting each estimate by its own measured latency, where "
            "that differs from 0 at 95 % (elsewhere, e.g. most of trial 31, the figure is the "
            "uncompensated one). This also removes a causal filter's own lag, so it flatters the "
            "online filters; for the smoothers and offline VQF it removes the recording's timing "
            "offset:",
            "",
            *table(broad["rows"], names, COMPENSATED, broad["compensated"]),
            "",
            *goals(broad["rows"]),
        ]
    else:
        out += [f"BROAD skipped: {broad['skipped']}", ""]
    sim = doc["sim"]
    if sim["rows"]:
        out += [
            "### Simulated logs (`datasets/sim-*.mcap`), whole log, against simulation truth",
            "",
            "Inclination RMSE [deg]:",
            "",
            *table(sim["rows"], names, "inclination_rmse_deg", sim["inclination"]),
            "",
        ]
    failed: dict[tuple[str, str], list[str]] = {}
    for g in (broad, sim):
        for r in g["rows"]:
            for n, e in r["estimators"].items():
                if "failed" in e:
                    failed.setdefault((n, e["failed"]), []).append(r["file"])
    if failed:
        out += ["Failures:", ""]
        out += [f"- {n} on {', '.join(files)}: {why}" for (n, why), files in sorted(failed.items())]
        out.append("")
    out.append(END)
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--broad", type=Path, default=BROAD_DEFAULT, help="folder with BROAD *.hdf5 trials")
    ap.add_argument("--datasets", type=Path, default=REPO / "datasets", help="folder with sim-*.mcap")
    ap.add_argument("--out-md", type=Path, default=HERE / "RESULTS.md")
    ap.add_argument("--out-json", type=Path, default=HERE / "accuracy.json")
    ap.add_argument(
        "--tune-json", type=Path, default=HERE / "tune.json", help="bench/tune.py's results (tuned rows)"
    )
    ap.add_argument("--no-write", action="store_true", help="print only")
    ap.add_argument("--render-only", action="store_true", help="re-render the section from --out-json")
    a = ap.parse_args(argv)
    sys.path.insert(0, str(REPO))
    if a.render_only:
        return write(json.loads(a.out_json.read_text(encoding="utf-8")), a)
    from importlib.metadata import PackageNotFoundError, version

    from qtrhlog.estimate import available_estimators

    t0 = time.perf_counter()
    names = [n for n in available_estimators() if n not in COMPARATORS] + [
        n for n in COMPARATORS if n in available_estimators()
    ]
    versions: dict[str, str] = {}
    for pkg in ("qtrhlog", "vqf", "imufusion", "AHRS", "numpy"):
        try:
            versions[pkg] = version(pkg)
        except PackageNotFoundError:
            pass
    versions.setdefault("qtrhlog", __import__("qtrhlog").__version__)
    doc: dict[str, Any] = {
        "generated_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "versions": versions,
        "estimators": names,
        "citation": CITATION,
    }
    tune_doc = json.loads(a.tune_json.read_text(encoding="utf-8")) if a.tune_json.exists() else None
    tuned_names = list(OPTION_ROWS) + list(tuned_rows(tune_doc, ""))
    doc["tuned"] = {
        "from": a.tune_json.name if tune_doc else None,
        "criterion": None if not tune_doc else next(iter(tune_doc["results"].values()))["criterion"],
    }
    trials = sorted(a.broad.glob("*.hdf5")) if a.broad.is_dir() else []
    rows = []
    for p in trials:
        rows.append(score_log(p, names, "reference", OPTION_ROWS | tuned_rows(tune_doc, p.stem)))
        print(f"{p.name}: {rows[-1]['seconds']:.1f} s", file=sys.stderr)
    base_names, names = names, names + tuned_names
    doc["estimators"] = names
    doc["broad"] = {
        "dir": a.broad.name,
        "rows": rows,
        "skipped": "" if trials else f"no *.hdf5 in {a.broad}",
        "inclination": summarise(rows, names, "inclination_rmse_deg"),
        "heading": summarise(rows, names, "heading_rmse_deg"),
        "latency": summarise(rows, names, "latency_ms"),
        "compensated": summarise(rows, names, COMPENSATED),
    }
    sims = sorted(a.datasets.glob("sim-*.mcap"))
    srows = []
    for p in sims:
        srows.append(score_log(p, base_names, "truth", OPTION_ROWS | tuned_rows(tune_doc, p.stem)))
        print(f"{p.name}: {srows[-1]['seconds']:.1f} s", file=sys.stderr)
    doc["sim"] = {
        "rows": srows,
        "inclination": summarise(srows, names, "inclination_rmse_deg"),
        "heading": summarise(srows, names, "heading_rmse_deg"),
    }
    doc["seconds"] = time.perf_counter() - t0
    return write(doc, a)


def write(doc: dict[str, Any], a: argparse.Namespace) -> int:
    """Print the section and (unless --no-write) write the JSON and splice the section into RESULTS.md."""
    md = render(doc)
    print(md)
    if a.no_write:
        return 0
    from qtrhlog.atomic import atomic_file

    old = a.out_md.read_text(encoding="utf-8") if a.out_md.exists() else "# qtrhlog benchmark results\n"
    for target, text in ((a.out_json, json.dumps(doc, indent=1) + "\n"), (a.out_md, splice_section(old, md))):
        with atomic_file(target) as tmp:
            tmp.write_text(text, encoding="utf-8")
    print(f"wrote {a.out_md} and {a.out_json}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
