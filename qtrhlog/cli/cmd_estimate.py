"""Run one attitude estimator over a log and score it against the log's reference.

The IMU is calibrated first (--calibration, default auto: from the static
samples before take-off). The estimate is scored against the reference
attitude stream, or simulation truth when the log has no reference
(--against): per axis RMS, max |error|, mean (bias) and 95th percentile of
|error|, with angles wrapped to ±π; the latency of the estimate behind the
reference is estimated by cross-correlating angular rates and reported, not
compensated (--compensate-latency shifts the estimate first). Axes the
reference does not measure (NaN) are reported absent.

-o OUT.csv writes t_s, roll_rad, pitch_rad, yaw_rad (plus bias_x_rad_s,
bias_y_rad_s, bias_z_rad_s for filters that estimate the gyro bias); t_s is
seconds since the log's epoch.
-o OUT.mcap writes the input's streams plus /estimate/<name> (view it in
Foxglove, PlotJuggler).

--json prints {"estimator", "params", "metrics": {"roll": {"rms_rad",
"max_abs_rad", "mean_rad", "p95_rad", "n"}, "pitch": ..., "yaw": ...,
"inclination": ..., "heading": ...}, "latency_s", "calibration", ...};
"metrics" is {} without a reference, and an axis the reference does not
measure is null. Inclination is the tilt error (angle between estimated and
reference gravity). A log with its own scored window (BROAD's movement) is
scored inside it ("scored_window"); "phases"."whole_log" holds the rest.

--set NAME.param=value (repeatable) and --params FILE.toml set the
estimator's parameters (a wrong name or type lists the valid ones; qtrhlog
tune -o writes such a file; its tables for other estimators are ignored);
--alpha and --tau are applied over them. --json adds "params_given", the
values set.

Example: qtrhlog estimate flight.ulg --estimator ekf7 --json
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer

from qtrhlog.cli.common import (
    AgainstOpt,
    AlphaOpt,
    CalibrationOpt,
    JsonFlag,
    LogArg,
    ParamsFileOpt,
    ReadOptions,
    SetOpt,
    TauOpt,
    estimator_tables,
    load_log,
    print_json,
    print_warnings,
    resolve_calibration,
    with_read_options,
)

EstimatorOpt = Annotated[
    str, typer.Option("--estimator", "-e", help="Estimator name (accel, gyro, cf, kf1d, ekf7, ekf9, …).")
]
OutOpt = Annotated[
    Path | None,
    typer.Option("-o", "--out", help="Write the estimate: OUT.csv or OUT.mcap.", show_default=False),
]
EngineOpt = Annotated[
    str, typer.Option("--engine", help="fast (numba, default) or reference (filterpy EKF).")
]
CompensateOpt = Annotated[
    bool,
    typer.Option(
        "--compensate-latency",
        help="Shift the estimate by the measured latency before scoring (not when it is not significant).",
    ),
]


@with_read_options
def estimate(
    log: LogArg,
    estimator: EstimatorOpt,
    alpha: AlphaOpt = None,
    tau: TauOpt = None,
    calibration: CalibrationOpt = "auto",
    out: OutOpt = None,
    json: JsonFlag = False,
    against: AgainstOpt = "auto",
    engine: EngineOpt = "fast",
    compensate_latency: CompensateOpt = False,
    set_: SetOpt = None,
    params_file: ParamsFileOpt = None,
    *,
    read: ReadOptions,
) -> None:
    from qtrhlog.errors import UsageError
    from qtrhlog.estimate import check_estimator_names, run_estimator
    from qtrhlog.evaluate import evaluate

    if alpha is not None and not 0.0 < alpha < 1.0:
        raise UsageError(f"--alpha must be in (0, 1), got {alpha}")
    if tau is not None and alpha is not None:
        raise UsageError("give --alpha or --tau, not both")
    if tau is not None and not tau > 0:
        raise UsageError(f"--tau must be > 0 s, got {tau}")
    if against not in ("auto", "reference", "truth"):
        raise UsageError(f"--against must be auto, reference or truth, not {against!r}")
    check_estimator_names([estimator])
    if out is not None and out.suffix.lower() not in (".csv", ".mcap"):
        raise UsageError(f"-o must end in .csv or .mcap, got {out.name!r}")
    from qtrhlog.estimate.params_spec import estimator_params, merged, unused_note

    shortcut: dict[str, Any] = {} if alpha is None else {"alpha": alpha}
    if tau is not None:
        if not estimator.startswith("cf") or estimator == "cf-literal":
            raise UsageError(f"--tau applies to cf and cf-thermopile, not {estimator}")
        shortcut["tau_s"] = tau
    tables = merged(estimator_tables(set_, params_file), {estimator: shortcut})
    params = estimator_params(estimator, tables)  # checked before the log is read
    # a file's tables for other estimators are for other runs; a --set for one is a slip: say so
    set_names = {item.partition("=")[0].rpartition(".")[0].strip() for item in set_ or ()}
    unused = unused_note(dict.fromkeys(set_names), [estimator])
    flight = load_log(log, read)
    calibrated, calib, calib_summary = resolve_calibration(flight, calibration)
    if unused is not None:
        print_warnings([unused])
    est = run_estimator(estimator, calibrated, params, engine=engine)
    ev = evaluate(
        est,
        calibrated,
        against=against,  # type: ignore[arg-type]
        static_window=None if calib is None else calib.static_window,
        compensate_latency=compensate_latency,
    )
    if out is not None:
        if out.suffix.lower() == ".csv":
            write_estimate_csv(est, out, inputs=(log,))
        else:
            from qtrhlog.io.mcap_writer import write_mcap

            write_mcap(calibrated, out, estimates={est.estimator: est.attitude})
    doc = estimate_json(est, ev, calib_summary)
    doc["params_given"] = dict(tables.get(estimator, {}))
    if out is not None:
        doc["output"] = str(out)
    if json:
        print_json(doc)
        return
    _print(est, ev, calib_summary, out)


def estimate_json(est: Any, ev: Any, calib_summary: dict[str, Any]) -> dict[str, Any]:
    """The ``--json`` object (see the module docstring); extra keys follow the required ones."""
    d = None if ev is None else ev.to_dict()
    return {
        "estimator": est.estimator,
        "params": dict(est.params),
        "metrics": {} if d is None else d["metrics"],
        "latency_s": None if d is None else d["latency_s"],
        "calibration": calib_summary,
        "reference": None if d is None else d["reference"],
        "absent_axes": [] if d is None else d["absent_axes"],
        "phases": {} if d is None else d["phases"],
        "latency": None if d is None else d["latency"],
        "bias_error": None if d is None else d["bias_error"],
        "nees": None if d is None else d["nees"],
        "yaw_offset_removed_rad": None if d is None else d["yaw_offset_removed_rad"],
        "scored_window": None if d is None else d["scored_window"],
        "notes": list(est.notes) if d is None else d["notes"],
        "diverged_at_s": est.diverged_at_s,
    }


def write_estimate_csv(est: Any, path: Path, *, inputs: tuple[Path, ...] = ()) -> None:
    """``t_s, roll_rad, pitch_rad, yaw_rad`` (+ ``bias_{x,y,z}_rad_s``), written atomically."""
    import numpy as np

    from qtrhlog.atomic import atomic_file

    cols = ["t_s", "roll_rad", "pitch_rad", "yaw_rad"]
    data = [est.attitude.t_s, *est.euler_rad.T]
    if est.gyro_bias_rad_s is not None:
        cols += ["bias_x_rad_s", "bias_y_rad_s", "bias_z_rad_s"]
        data += list(est.gyro_bias_rad_s.T)
    arr = np.column_stack(data)
    fmt = ["%.9f"] + ["%.9g"] * (len(cols) - 1)
    with atomic_file(path, inputs=inputs) as tmp:
        np.savetxt(tmp, arr, delimiter=",", header=",".join(cols), comments="", fmt=fmt)


def _print(est: Any, ev: Any, calib_summary: dict[str, Any], out: Path | None) -> None:

    from rich.console import Console
    from rich.table import Table

    console = Console(markup=False)
    console.print(f"estimator {est.estimator}")
    if est.params:
        from qtrhlog.report.labels import parameter_rows

        params = Table(title="parameters", title_justify="left")
        for col, just in (("name", "left"), ("value", "right"), ("unit", "left")):
            params.add_column(col, justify=just)  # type: ignore[arg-type]
        for row in parameter_rows(dict(est.params)):
            params.add_row(*row)
        console.print(params)
    console.print(f"calibration: {calib_summary['note'] or calib_summary['mode']}")
    if ev is None:
        console.print("no reference attitude or truth in the log: nothing to score against")
    else:
        where = (
            "" if ev.scored_window is None else f", inside the log's scored window {ev.scored_window[0]!r}"
        )
        t = Table(title=f"error against {ev.reference_source} ({ev.n_samples} samples{where})")
        for c in ("axis", "RMS (deg)", "max |e| (deg)", "mean (deg)", "p95 (deg)"):
            t.add_column(c, justify="right")
        for name, m in {**ev.axes, **ev.angles}.items():
            if m is None:
                t.add_row(name, "absent", "", "", "")
            else:
                t.add_row(name, *(f"{math.degrees(v):.3f}" for v in (m.rms, m.max_abs, m.mean, m.p95)))
        console.print(t)
        for p in ev.phases:
            parts = [
                f"{k} {math.degrees(m.rms):.3f}°" for k, m in {**p.axes, **p.angles}.items() if m is not None
            ]
            console.print(f"  {p.name} ({p.how}): RMS " + ", ".join(parts))
        lat = ev.latency
        if lat is not None and lat.latency_s is not None:
            se = "" if lat.stderr_s is None else f" ± {lat.stderr_s * 1e3:.1f}"
            ns = " not significant at 95 %;" if lat.significant is False else ""
            console.print(
                f"latency {lat.latency_s * 1e3:+.1f}{se} ms (estimate behind reference;{ns} peak correlation "
                f"{lat.peak_correlation:.3f}; {'compensated' if lat.compensated else 'not compensated'})"
            )
        elif lat is not None:
            console.print(f"latency: not estimated ({lat.note})")
        if ev.bias_error is not None:
            final = ev.bias_error.final.items()
            parts = [f"{k} {math.degrees(m.rms):.2e}" for k, m in final if m is not None]
            console.print("gyro-bias error vs truth (final 20 %, RMS deg/s): " + ", ".join(parts))
        if ev.nees is not None:
            n = ev.nees
            console.print(
                f"NEES {n.mean_nees:.2f} (dof {n.dof}; {100 * n.fraction_inside:.0f} % of steps inside the "
                f"95 % chi² bounds {n.per_step_bounds[0]:.2f}-{n.per_step_bounds[1]:.2f})"
            )
    for note in est.notes:
        console.print(f"note: {note}")
    if out is not None:
        console.print(f"written: {out}")
