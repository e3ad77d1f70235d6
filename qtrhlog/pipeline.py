"""The composition: the one library place that wires the stages together for ``analyse``.

::

    read -> log statistics -> calibrate [-> pseudo-reference] -> vibration -> each estimator, scored
         at once -> absorber -> alpha sweep -> chapter-7 derived series -> sections, provenance -> report

:func:`analyse_log` runs the stages on a :class:`~qtrhlog.records.FlightLog` and returns an
:class:`Analysis`: the serialisable :class:`~qtrhlog.records.AnalysisResult` (``metrics.json``)
and the :class:`~qtrhlog.records.AnalysisProducts` the figures are drawn from (deterministic: no
clocks, no global RNG, no absolute paths). :func:`analyse_path` reads the file first;
:func:`write_report` renders the report folder.

* **Memory.** After each step the retention policy (:mod:`qtrhlog.retention`) drops what no later
  step reads and keeps what the report draws; estimators run one at a time, each scored as soon as
  it exists (one full estimate alive at most); warnings keep the stages' order whatever the run order.
* **Honest sections and scores.** Each step (:mod:`qtrhlog.steps`) skips with a reason rather than
  losing the report; unranked scores (divergence, too few samples) are marked and never ranked
  best (:mod:`qtrhlog.evaluate.best`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from qtrhlog.records import AnalysisConfig, AnalysisProducts, AnalysisResult, FlightLog
from qtrhlog.records.kept import DrawableEstimate, KeptErrorSeries

if TYPE_CHECKING:
    from qtrhlog.records.saved import SavedAnalysis
    from qtrhlog.retention import RetentionPolicy
    from qtrhlog.steps import FloatingPointNotes

#: ``progress(step_description, steps_done, steps_total)``; called before each step and at the end.
ProgressCallback = Callable[[str, int, int], None]


@dataclass(frozen=True, eq=False)
class Analysis:
    """What :func:`analyse_log` returns: the serialisable result and the products figures use."""

    result: AnalysisResult
    products: AnalysisProducts


def _noop(_step: str, _done: int, _total: int) -> None:
    return None


def analyse_path(
    path: str | Path,
    config: AnalysisConfig | None = None,
    *,
    progress: ProgressCallback | None = None,
    command_line: Sequence[str] | None = None,
    read_options: Mapping[str, Any] | None = None,
    full_precision_estimates: bool = False,
    keep_log: bool = False,
) -> Analysis:
    """Read ``path`` with :func:`qtrhlog.io.read_log` and run :func:`analyse_log` on it.

    The log read is not held here, so what :func:`analyse_log` releases of it is freed."""
    from qtrhlog.io import read_log
    from qtrhlog.steps import n_steps

    config = config or AnalysisConfig()
    progress = progress or _noop
    progress("read log", 0, n_steps(config))
    return analyse_log(
        read_log(path, **dict(read_options or {})),
        config,
        progress=progress,
        command_line=command_line,
        full_precision_estimates=full_precision_estimates,
        keep_log=keep_log,
        _step0=1,
    )


def analyse_log(
    log: FlightLog,
    config: AnalysisConfig | None = None,
    *,
    progress: ProgressCallback | None = None,
    command_line: Sequence[str] | None = None,
    full_precision_estimates: bool = False,
    keep_log: bool = False,
    _step0: int = 0,
) -> Analysis:
    """Run every stage on ``log`` and return the :class:`Analysis` (deterministic).

    ``full_precision_estimates`` keeps each scored estimate as the float64 estimate (without
    covariance and extras) instead of its envelopes, and ``keep_log`` keeps ``products.log`` as
    read, both for ``--write-estimates`` (:class:`~qtrhlog.retention.RetentionPolicy`). The metrics
    are the same either way.
    """
    from qtrhlog.io.mcap_reader import release_free_heap
    from qtrhlog.report.drawn import REPORT_DRAWS
    from qtrhlog.retention import RetentionPolicy
    from qtrhlog.steps import FloatingPointNotes, n_steps

    config = config or AnalysisConfig()
    progress = progress or _noop
    keep = RetentionPolicy(REPORT_DRAWS, keep_log=keep_log, full_precision_estimates=full_precision_estimates)
    numerics = FloatingPointNotes()
    total, step = n_steps(config), _step0

    def tick(what: str) -> None:
        nonlocal step
        numerics.step(what)
        release_free_heap()  # the heap's free pages back to the OS between steps
        progress(what, step, total)
        step += 1

    held = [log]  # this frame must not hold the log while the stages run, or what they release stays
    del log
    with numerics:
        analysis = _analyse(held, config, keep, tick, command_line, numerics)
    progress("done", total, total)
    return analysis


def _analyse(
    held: list[FlightLog],
    config: AnalysisConfig,
    keep: RetentionPolicy,
    tick: Callable[[str], None],
    command_line: Sequence[str] | None,
    numerics: FloatingPointNotes,
) -> Analysis:
    """The flow of :func:`analyse_log`, inside its floating-point guard; ``held`` passes the log
    (taken out of it here, so that no caller's frame keeps it alive)."""
    from qtrhlog import steps
    from qtrhlog.estimate.derived import derived_series
    from qtrhlog.evaluate.best import accel_tilt_information, best_estimator, mark_unranked
    from qtrhlog.evaluate.session import ScoringSession
    from qtrhlog.io.log_stats import log_metrics, motors_on_s, position_metrics
    from qtrhlog.records.provenance import build_provenance
    from qtrhlog.report.sections import plan_sections

    log = held.pop()
    warnings: list[str] = list(log.warnings)
    metrics: dict[str, Any] = {}

    tick("log statistics")  # of every field as read, before anything is released
    metrics["log"] = log_metrics(log)
    motors_on, position = motors_on_s(log), position_metrics(log)
    log = keep.after_log_statistics(log)

    tick("calibrate")
    calibration, calibrated, metrics["calibration"], calib_skip = steps.calibrate_step(log, config, warnings)
    log, calibrated = steps.pseudo_reference_step(log, calibrated, config, metrics, warnings)  # no reference

    names = steps.estimator_names(log, config, warnings)  # an unknown name fails before the long stages
    tick("vibration")  # before the estimators, so the raw IMU is cut while they run
    vib_warnings: list[str] = []
    vibration, metrics["vibration"], vib_skip = steps.vibration_step(log, vib_warnings)
    vibration = None if vibration is None else keep.vibration(vibration)
    log = keep.after_vibration(log, motors_on)

    tick("prepare evaluation")  # then each estimate is scored as soon as it exists, and shrunk
    scoring = ScoringSession.prepare(calibrated, calibration, names)
    estimates: dict[str, DrawableEstimate] = {}
    est_metrics: dict[str, dict[str, Any]] = {}
    est_warnings: dict[str, list[str]] = {name: [] for name in names}
    for name in steps.run_order(names):  # the Kalman filters first (memory); the order changes no number
        tick(f"estimate {name}")
        est, est_metrics[name] = steps.estimate_step(name, calibrated, config, est_warnings[name])
        if est is not None:
            est = keep.for_scoring(est)
            scoring.score(name, est, est_metrics[name])
            estimates[name] = keep.after_scoring(est)
            del est
    for name in names:  # records, metrics and warnings in the order of ``names``
        warnings.extend(est_warnings[name])
        warnings.extend(mark_unranked(name, est_metrics[name]))
    evaluations, errors, eval_skip = scoring.finish(bool(estimates), warnings)
    error_series: dict[str, KeptErrorSeries] = {k: keep.error_series(t, e) for k, (t, e) in errors.items()}
    metrics["estimators"] = {name: est_metrics[name] for name in names}
    metrics["best_estimator"] = best_estimator(metrics["estimators"], scoring.blocks)
    del scoring, errors

    warnings.extend(vib_warnings)
    tick("absorber suggestion")
    absorber, metrics["absorber"], abs_skip = steps.absorber_step(vibration, warnings)

    tick("alpha sweep")
    alpha_sweep, metrics["alpha_sweep"], alpha_skip = steps.alpha_sweep_step(
        calibrated, calibration, warnings
    )

    tick("derived series")
    derived, metrics["flight"] = derived_series(motors_on, calibrated)
    metrics["best_estimator"]["accel_tilt_information"] = accel_tilt_information(metrics["flight"])
    metrics["position"] = position

    products = AnalysisProducts(
        log=log,
        calibrated=calibrated,
        calibration=calibration,
        estimates={name: estimates[name] for name in names if name in estimates},
        evaluations=evaluations,
        vibration=vibration,
        absorber=absorber,
        alpha_sweep=alpha_sweep,
        derived=derived,
        error_series=error_series,
    )
    skips = {"calibration": calib_skip, "evaluation": eval_skip, "vibration": vib_skip, "absorber": abs_skip}
    sections = plan_sections(products, metrics, skips | {"alpha_sweep": alpha_skip})
    provenance = build_provenance(log, config, command_line)
    warnings.extend(numerics.notes())
    result = AnalysisResult(
        metrics=metrics, sections=tuple(sections), warnings=tuple(warnings), provenance=provenance
    )
    return Analysis(result=result, products=products)


def write_report(
    analysis: Analysis | SavedAnalysis,
    out_dir: str | Path,
    *,
    figures: bool = True,
    interactive: bool = True,
    figure_processes: int | None = None,
    force: bool = False,
    save_results: bool = False,
) -> Path:
    """Render the report folder atomically (:func:`~qtrhlog.report.folder.write_report_folder`:
    the options, and which folders it replaces); ``save_results`` also saves the products there
    (``report --from-results``). Returns the folder."""
    from qtrhlog.records.saved import save_analysis
    from qtrhlog.report.folder import write_report_folder

    a, out, procs = analysis, Path(out_dir), figure_processes
    write_report_folder(
        a.result,
        a.products,
        out,
        figures=figures,
        interactive=interactive,
        figure_processes=procs,
        force=force,
    )
    if save_results:
        save_analysis(a.result, a.products, out)
    return out
