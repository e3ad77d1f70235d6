"""Tune an estimator's parameters on logs with a reference, with leave-one-log-out cross-validation.

Finds the parameters that minimise the mean over the logs of the chosen
error's RMS (--criterion tilt: the inclination, the angle between estimated
and reference gravity, the default; heading: the heading error, needs a
magnetometer) inside each log's scored window (BROAD's movement), with
scipy's bounded optimisers in log10 of each parameter over the bounds the
estimator declares. Then, for each log, tunes on the other logs and scores
that log: the cross-validated error is printed next to the in-sample one
(tuned on every log), so you see whether the tuning generalises. An optimum
on the edge of the search range is a warning.

--params-to-tune a,b chooses which parameters (default: the estimator's
choice; cf: tau_s; ekf7, ekf9: accel_noise_m_s2_rthz and
gyro_bias_rw_rad_s_rts). --set and --params fix the others (and start the
search). -o FILE.toml writes the parameter file estimate, analyse and
report read with --params FILE.toml. --json prints the result (per log:
default_deg, in_sample_deg, cv_deg).

--workers N runs the logs of each parameter vector in N processes (default:
the CPUs available, at most one per log; 1: no pool). The result is the same
for any N; the number used is in the --json output.

Example: qtrhlog tune datasets/sim-hover.mcap datasets/sim-rig.mcap -e cf -o cf.toml
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from qtrhlog.cli.common import (
    CalibrationOpt,
    JsonFlag,
    ParamsFileOpt,
    ReadOptions,
    SetOpt,
    estimator_tables,
    load_log,
    print_json,
    print_warnings,
    progress_bar,
    with_read_options,
)

LogsArg = Annotated[
    list[Path],
    typer.Argument(help="Logs with a reference attitude (or simulation truth).", show_default=False),
]
EstimatorOpt = Annotated[
    str, typer.Option("--estimator", "-e", help="Estimator to tune (cf, ekf7, ekf9, ...).")
]
ToTuneOpt = Annotated[
    str | None,
    typer.Option(
        "--params-to-tune",
        metavar="A,B",
        help="Comma-separated parameters to tune (default: the estimator's choice).",
        show_default=False,
    ),
]
CriterionOpt = Annotated[str, typer.Option("--criterion", help="tilt (inclination RMS) or heading.")]
OutOpt = Annotated[
    Path | None,
    typer.Option(
        "-o", "--out", metavar="FILE.toml", help="Write the tuned parameter file.", show_default=False
    ),
]
NoCvOpt = Annotated[bool, typer.Option("--no-cv", help="Skip the leave-one-log-out cross-validation.")]
WorkersOpt = Annotated[
    int | None,
    typer.Option(
        "--workers",
        metavar="N",
        min=1,
        help="Processes the logs run in (default: the CPUs available, at most one per log; 1: no pool). "
        "Same result for any N.",
        show_default=False,
    ),
]


@with_read_options
def tune(
    logs: LogsArg,
    estimator: EstimatorOpt,
    params_to_tune: ToTuneOpt = None,
    criterion: CriterionOpt = "tilt",
    out: OutOpt = None,
    calibration: CalibrationOpt = "auto",
    set_: SetOpt = None,
    params_file: ParamsFileOpt = None,
    no_cv: NoCvOpt = False,
    workers: WorkersOpt = None,
    json: JsonFlag = False,
    *,
    read: ReadOptions,
) -> None:
    from rich.console import Console

    from qtrhlog.errors import UsageError
    from qtrhlog.estimate.params_spec import tunables
    from qtrhlog.tune import CRITERIA, params_file_text, prepare_log
    from qtrhlog.tune import tune as run_tune

    if criterion not in CRITERIA:
        raise UsageError(f"--criterion must be one of {', '.join(CRITERIA)}, not {criterion!r}")
    if out is not None and out.suffix.lower() != ".toml":
        raise UsageError(f"-o must end in .toml, got {out.name!r}")
    names = [n.strip() for n in params_to_tune.split(",") if n.strip()] if params_to_tune else None
    tunables(estimator, names)  # an unknown estimator or parameter fails before any log is read
    tables = estimator_tables(set_, params_file)
    base = tables.get(estimator, {})
    if out is not None:
        from qtrhlog.atomic import check_output

        check_output(out, inputs=tuple(logs), folder=False)
    console = Console(stderr=True)
    with progress_bar(console, "[bold]{task.description:<48}") as bar:
        task = bar.add_task("read", total=len(logs))
        prepared = []
        for k, path in enumerate(logs):
            bar.update(task, description=f"read {path.name}", completed=k)
            prepared.append(prepare_log(load_log(path, read), path.name, calibration=calibration))

        def progress(step: str, done: int, total: int) -> None:
            bar.update(task, description=step, completed=done, total=total)

        result = run_tune(
            prepared,
            estimator,
            params_to_tune=names,
            criterion=criterion,  # type: ignore[arg-type]
            base=base,
            cross_validate=not no_cv,
            progress=progress,
            workers=workers,
        )
    print_warnings(result.warnings)
    if out is not None:
        from qtrhlog.atomic import atomic_file

        with atomic_file(out, inputs=tuple(logs)) as tmp:
            tmp.write_text(params_file_text(result, "qtrhlog " + " ".join(sys.argv[1:])))
    if json:
        doc = result.to_dict()
        doc["output"] = None if out is None else str(out)
        print_json(doc)
        return
    _print(result, out)


def _print(result, out: Path | None) -> None:  # noqa: ANN001
    from rich.console import Console
    from rich.table import Table

    from qtrhlog.cli.common import dash

    console = Console(markup=False)
    what = "inclination" if result.criterion == "tilt" else "heading"
    t = Table(title=f"{result.estimator}: {what} RMS (deg), in-sample vs leave-one-log-out")
    for c in ("log", "given/default", "in-sample", "cross-validated", "tuned without this log"):
        t.add_column(c, justify="left" if c in ("log", "tuned without this log") else "right")
    for r in result.logs:
        held = ", ".join(f"{k} {v:.4g}" for k, v in r.cv_params.items())
        inside = f"{r.in_sample_deg:.3f}" + (" diverged" if r.in_sample_diverged_at_s is not None else "")
        cv = dash(r.cv_deg, ".3f") + (" diverged" if r.cv_diverged_at_s is not None else "")
        t.add_row(r.name, f"{r.default_deg:.3f}", inside, cv, held)
    t.add_row("mean", *(dash(result.mean(k), ".3f") for k in ("default_deg", "in_sample_deg", "cv_deg")), "")
    console.print(t)
    console.print("tuned on every log: " + ", ".join(f"{k} = {v:.4g}" for k, v in result.params.items()))
    console.print(
        f"{result.method}; {result.n_runs} runs in {result.wall_s:.1f} s ({result.cpu_s:.1f} s CPU, "
        f"{result.workers} process{'es' if result.workers > 1 else ''})"
    )
    if out is not None:
        console.print(f"written: {out} (use it with --params {out})")
