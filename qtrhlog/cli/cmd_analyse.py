"""Analyse one flight log end to end and write a report folder.

Runs read -> info -> calibrate -> every chosen estimator -> evaluate against the reference (and
simulation truth) -> vibration -> absorber suggestion, then writes DIR (default reports/<log
stem>/) atomically: index.html (self-contained: open it offline, on a laptop or a phone),
one PNG per figure, metrics.json (every number, stable keys: docs/metrics.md) and summary.md (for
a CI job summary). Sections the log cannot support are listed as skipped, with the reason.

--calibration auto estimates the IMU calibration from the static samples before take-off; none
skips it; a path reads a calibration JSON (qtrhlog calibrate's output).
--start/--end analyse part of the log: seconds from its first IMU sample (12.5), or absolute with @
(@1700000000.25 on the log's clock, @2023-11-14T22:13:20Z); the range is in the report's
provenance (log_metadata.time_range).
--set NAME.param=value (repeatable) and --params FILE.toml set estimators' parameters (qtrhlog
tune -o writes such a file); they are in the provenance (configuration.estimator_params) and each
estimator's metrics (estimators.<name>.params).
--write-estimates OUT.mcap writes the input's streams plus /estimate/<name> channels, to view the
estimates beside the raw data in Foxglove or PlotJuggler. --json prints metrics.json on stdout.

Example: qtrhlog analyse datasets/sim-hover.mcap -o reports/sim-hover
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from qtrhlog.cli.analysis_options import Estimators, NoFigures, NoInteractive, PseudoReference, parse_config
from qtrhlog.cli.common import (
    AccelUnits,
    EndOpt,
    Force,
    GyroUnits,
    ImuInstance,
    ImuTopic,
    LogArg,
    MagTopic,
    ParamsFileOpt,
    PhaseOpt,
    ReferenceTopic,
    SetOpt,
    StartOpt,
    check_time_range,
    print_warnings,
    progress_bar,
)

OutDir = Annotated[
    Path | None,
    typer.Option("-o", "--out", help="Report folder (default: reports/<log stem>/).", show_default=False),
]
Alpha = Annotated[
    float | None,
    typer.Option("--alpha", help="Complementary-filter alpha in (0, 1) (default: the filter's)."),
]
CalibrationOpt = Annotated[
    str, typer.Option("--calibration", help="auto (estimate from the log), none, or a calibration JSON file.")
]
WriteEstimates = Annotated[
    Path | None,
    typer.Option("--write-estimates", help="Also write the log plus /estimate/<name> channels to this MCAP."),
]
JsonOut = Annotated[bool, typer.Option("--json", help="Print metrics.json on stdout.")]
SaveResults = Annotated[
    bool,
    typer.Option(
        "--save-results", help="Also save the kept products, for `qtrhlog report --from-results` (no re-run)."
    ),
]


def analyse(
    log: LogArg,
    out: OutDir = None,
    estimators: Estimators = None,
    alpha: Alpha = None,
    calibration: CalibrationOpt = "auto",
    write_estimates: WriteEstimates = None,
    no_figures: NoFigures = False,
    no_interactive: NoInteractive = False,
    pseudo_reference: PseudoReference = True,
    json: JsonOut = False,
    set_: SetOpt = None,
    params_file: ParamsFileOpt = None,
    imu_topic: ImuTopic = None,
    mag_topic: MagTopic = None,
    reference_topic: ReferenceTopic = None,
    gyro_units: GyroUnits = None,
    accel_units: AccelUnits = None,
    imu_instance: ImuInstance = None,
    start: StartOpt = None,
    end: EndOpt = None,
    phase: PhaseOpt = None,
    force: Force = False,
    save_results: SaveResults = False,
) -> None:
    from rich.console import Console

    from qtrhlog.pipeline import analyse_path, write_report

    config = parse_config(
        estimators,
        alpha,
        calibration,
        not no_figures,
        set_,
        params_file,
        interactive=not no_interactive,
        pseudo_reference=pseudo_reference,
    )
    check_time_range(start, end)
    out_dir = out if out is not None else default_report_dir(log)
    from qtrhlog.atomic import check_output

    check_output(out_dir, inputs=(log,), force=force)  # refuse before the analysis, not after
    if write_estimates is not None:
        check_output(write_estimates, inputs=(log,), folder=False)
    read_options = dict(
        imu_topic=imu_topic,
        mag_topic=mag_topic,
        reference_topic=reference_topic,
        gyro_units=gyro_units,
        accel_units=accel_units,
        imu_instance=imu_instance,
        start=start,
        end=end,
        phase=phase,
    )
    console = Console(stderr=True)
    with progress_bar(console, "[bold]{task.description:<24}") as bar:
        task = bar.add_task("analyse", total=None)

        def progress(step: str, done: int, total: int) -> None:
            bar.update(task, description=step, completed=done, total=total)

        analysis = analyse_path(
            log,
            config,
            progress=progress,
            command_line=["qtrhlog", *sys.argv[1:]],
            read_options=read_options,
            full_precision_estimates=write_estimates is not None,  # the MCAP gets float64 angles
            keep_log=write_estimates is not None,  # ... and every stream field as read
        )
        bar.update(task, description="write report")
        write_report(
            analysis,
            out_dir,
            figures=config.figures,
            interactive=config.interactive,
            force=force,
            save_results=save_results,
        )
        if write_estimates is not None:
            bar.update(task, description="write estimates")
            from qtrhlog.io.mcap_writer import write_mcap

            estimates = {name: e.attitude for name, e in analysis.products.estimates.items()}
            write_mcap(analysis.products.log, write_estimates, estimates=estimates)
    print_warnings(analysis.result.warnings)
    if json:
        sys.stdout.buffer.write(analysis.result.to_json_bytes())
        sys.stdout.flush()
        return
    _print_summary(console, analysis, out_dir, write_estimates)


def _print_summary(console, analysis, out_dir: Path, write_estimates: Path | None) -> None:  # noqa: ANN001
    from qtrhlog.report.labels import primary_target, reference_name
    from qtrhlog.report.numbers import fmt

    m = analysis.result.to_dict()
    best = m["best_estimator"]
    done = sum(1 for s in m["sections"] if s["state"] == "done")
    line = f"report: {out_dir.as_posix()}/index.html ({done}/{len(m['sections'])} sections)"
    if best["name"]:
        line += (
            f"; best estimator {best['name']}: tilt RMS {fmt(best['tilt_rms_deg'])} deg vs "
            f"{reference_name(m, best['against'])}"
        )
    elif primary_target(m) is None:
        line += "; not scored (no reference attitude or truth in the log)"
    vibe = (m.get("vibration") or {}).get("vibe") or {}
    if vibe.get("verdict"):
        line += f"; vibration {vibe['verdict']}"
    typer.echo(line)
    if write_estimates is not None:
        typer.echo(f"estimates: {write_estimates.as_posix()}")


def default_report_dir(log_path: str | Path) -> Path:
    """``reports/<log stem>/`` (the default of ``qtrhlog analyse -o``), the stem made one safe folder
    name (:func:`qtrhlog.report.escape.safe_name`: ``...mcap`` has the stem ``..``)."""
    from qtrhlog.report.escape import safe_name

    return Path("reports") / safe_name(Path(log_path).stem)
