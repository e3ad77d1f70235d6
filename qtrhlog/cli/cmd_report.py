"""Analyse many logs (files, folders, globs) for CI: one report per log plus an index page.

Writes DIR/<log name>/ (the same folder as qtrhlog analyse) for every log, DIR/index.html comparing
them (key metrics per log and estimator) and DIR/summary.md (for a CI job summary).

--check THRESHOLDS.toml: [[threshold]] rules with metric (fnmatch over dotted metrics.json keys),
max / min / equals, optional logs (fnmatch over report names) and required (default true: a rule
that matches nothing fails); a bound met by a score that is not ranked (a diverged estimator, too
few samples: metrics.json's score_vs_*.ranked) fails too. Exit 1 with the list of failures.
--golden DIR: compare each metrics.json with DIR/<log name>/metrics.json within the tolerances of
DIR/tolerances.toml (default: rel 1e-6, provenance ignored); exit 1 on any difference.
--start/--end cut every log to the same range (see qtrhlog analyse --help); a log the range
misses fails the run (exit 2) naming its span.
--set NAME.param=value and --params FILE.toml set estimators' parameters for every log (see
qtrhlog analyse --help).
--update-golden writes the new metrics.json files into the --golden folder instead.
--from-results DIR draws the report of a folder written by qtrhlog analyse --save-results again,
without analysing (no logs are given; -o names the new folder).
--baseline DIR: compare the new reports with a previous report folder as qtrhlog compare does
(within the --golden folder's tolerances, else the golden defaults), write DIR/compare.html and
compare.md into the output folder, and exit 1 on a change beyond tolerance.
Work runs in a local process pool (--workers N, default: one per core; --workers 1 is serial, one
process, figures included) or on a Dask cluster (--dask ADDRESS, needs
pip install 'qtrhlog[dist]'; workers must see the same paths). Same inputs give byte-identical
metrics.json whatever the executor. Each log's warnings go to stderr once, after the run, prefixed with
its report name (a diverged estimator, implausible sensor values, skipped stages).

A log that cannot be analysed (unreadable, no IMU ...) is listed with its error in the index and
on stderr, the others are still reported, and the exit code is 3. A folder is searched for every
format qtrhlog reads (.mcap .ulg .csv .bin .log .hdf5 .h5 .db3 .bag, and rosbag2
folders).

Example: qtrhlog report datasets/ -o out/ --check reports/thresholds.toml --golden reports/golden
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from qtrhlog.cli.analysis_options import Estimators, NoFigures, NoInteractive, PseudoReference, parse_config
from qtrhlog.cli.common import (
    AlphaOpt,
    CalibrationOpt,
    EndOpt,
    Force,
    ParamsFileOpt,
    SetOpt,
    StartOpt,
    check_time_range,
    print_warnings,
    progress_bar,
)

Inputs = Annotated[
    list[str] | None,
    typer.Argument(help="Log files, folders (searched recursively) or globs.", show_default=False),
]
FromResults = Annotated[
    Path | None,
    typer.Option(
        "--from-results",
        help="Draw the report again from a folder saved by `analyse --save-results` (no analysis).",
    ),
]
OutDir = Annotated[
    Path,
    typer.Option(
        "-o", "--out", help="Output folder (replaced atomically, and only if qtrhlog wrote it; see --force)."
    ),
]
Check = Annotated[Path | None, typer.Option("--check", help="Thresholds TOML; exit 1 when a rule fails.")]
Golden = Annotated[
    Path | None,
    typer.Option("--golden", help="Folder of golden metrics (<name>/metrics.json); exit 1 on differences."),
]
UpdateGolden = Annotated[
    bool,
    typer.Option(
        "--update-golden", help="Write the new metrics into the --golden folder instead of comparing."
    ),
]
Workers = Annotated[
    int | None,
    typer.Option(
        "--workers",
        help=(
            "Local processes in all, figures included (default: one per core, fewer if memory is"
            " short for the largest log; 1 = serial, in-process)."
        ),
        show_default=False,
    ),
]
Baseline = Annotated[
    Path | None,
    typer.Option(
        "--baseline", help="Previous report folder to compare with (see qtrhlog compare); exit 1 on a change."
    ),
]
Dask = Annotated[
    str | None,
    typer.Option("--dask", help="Dask scheduler address (tcp://host:port) to run the analyses on."),
]


def report(
    out: OutDir,
    inputs: Inputs = None,
    check: Check = None,
    golden: Golden = None,
    update_golden: UpdateGolden = False,
    baseline: Baseline = None,
    workers: Workers = None,
    dask: Dask = None,
    estimators: Estimators = None,
    alpha: AlphaOpt = None,
    calibration: CalibrationOpt = "auto",
    no_figures: NoFigures = False,
    no_interactive: NoInteractive = False,
    pseudo_reference: PseudoReference = True,
    set_: SetOpt = None,
    params_file: ParamsFileOpt = None,
    start: StartOpt = None,
    end: EndOpt = None,
    force: Force = False,
    from_results: FromResults = None,
) -> None:
    from rich.console import Console

    from qtrhlog.batch import default_workers, expand_inputs, log_bytes, run_batch
    from qtrhlog.errors import CheckFailedError, InputError, UsageError
    from qtrhlog.report import check as checks

    if from_results is not None:
        _report_from_results(
            from_results, inputs, out, figures=not no_figures, interactive=not no_interactive, force=force
        )
        return
    if not inputs:
        raise UsageError("give the logs to report on (or --from-results DIR)")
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
    rules = checks.load_thresholds(check) if check is not None else None
    if update_golden and golden is None:
        raise UsageError("--update-golden needs --golden DIR")
    previous = None
    if baseline is not None:
        from qtrhlog.report.compare import load_run

        previous = load_run(baseline)  # a missing baseline fails before the analyses, not after
    items = expand_inputs(inputs)
    n = len(items)
    console = Console(stderr=True)
    with progress_bar(console, "[bold]analyse") as bar:
        task = bar.add_task("logs", total=n)
        result = run_batch(
            inputs,
            out,
            config,
            workers=workers if workers is not None else default_workers([log_bytes(i.path) for i in items]),
            dask_address=dask,
            command_line=["qtrhlog", *sys.argv[1:]],
            figures=config.figures,
            on_done=lambda _item: bar.advance(task),
            force=force,
            read_options={"start": start, "end": end},
            verdict=(
                None
                if rules is None and (golden is None or update_golden)
                else lambda metrics: checks.ci_verdict(metrics, rules, None if update_golden else golden)
            ),
        )
    for name, m in result.metrics.items():  # each log's warnings, once, named by its report
        print_warnings(f"{name}: {w}" for w in m.get("warnings") or ())
    for name, err in result.failed.items():
        typer.echo(f"qtrhlog: error: {name}: not analysed: {err}", err=True)
    n_ok = len(result.metrics)
    failed_note = f", {len(result.failed)} not analysed" if result.failed else ""
    typer.echo(f"reports: {out.as_posix()}/index.html ({n_ok} logs{failed_note})")
    # the verdict was computed inside run_batch, so index.html and summary.md show it too
    verdict = result.verdict if result.verdict is not None else checks.CIVerdict()
    failures: list[str] = verdict.failures
    if rules is not None:
        n_bad = sum(len(r.failures) for r in verdict.rules)
        typer.echo(f"check: {len(rules)} rule(s), {n_bad} failure(s)")
    if golden is not None and update_golden:
        written = checks.write_golden(result.out_dir, result.metrics, golden)
        typer.echo(f"golden: wrote {written} metrics.json file(s) to {golden.as_posix()}")
    elif golden is not None:
        typer.echo(f"golden: {len(verdict.golden_differences)} difference(s) against {golden.as_posix()}")
    if previous is not None:
        from qtrhlog.cli.compare_output import against_baseline

        failures = failures + [f"baseline: {d}" for d in against_baseline(result.out_dir, previous, golden)]
    for f in failures:
        typer.echo(f"  FAIL {f}", err=True)
    if result.failed:  # exit 3 wins: a log that could not be analysed was not checked either
        checked = f"; {len(failures)} check(s) failed too" if failures else ""
        raise InputError(
            f"{len(result.failed)} of {len(result.items)} logs could not be analysed (listed above and in "
            f"the index; the others are reported){checked}"
        )
    if failures:
        raise CheckFailedError(f"{len(failures)} check(s) failed (listed above)")


def _report_from_results(
    folder: Path, inputs: list[str] | None, out: Path, *, figures: bool, interactive: bool, force: bool
) -> None:
    """``report --from-results DIR -o OUT``: the saved analysis of DIR drawn into OUT."""
    from qtrhlog.errors import UsageError
    from qtrhlog.pipeline import write_report
    from qtrhlog.records.saved import load_analysis

    if inputs:
        raise UsageError("--from-results draws a saved analysis: give no logs with it")
    if out.resolve() == folder.resolve():
        raise UsageError("--from-results: -o must be another folder than the saved one")
    write_report(load_analysis(folder), out, figures=figures, interactive=interactive, force=force)
    typer.echo(f"report: {out.as_posix()}/index.html (from {folder.as_posix()})")
