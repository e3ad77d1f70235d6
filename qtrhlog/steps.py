"""The analysis's steps: each runs one stage on the log and turns its record into metrics, a skip
reason and warnings, so that :mod:`qtrhlog.pipeline` reads as the flow alone.

A step whose input the log lacks (no reference, no motors) returns a skip reason; a stage that
raises a :class:`~qtrhlog.errors.QtrhlogError` is skipped with the error's message and a warning,
so one bad estimator does not lose the report. Anything else is a bug and propagates. The stages
are imported inside the functions (typed imports, kept lazy so ``qtrhlog --help`` stays fast).
"""

from __future__ import annotations

import warnings as _pywarnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from qtrhlog.errors import QtrhlogError, UsageError
from qtrhlog.records import (
    AbsorberDesign,
    AnalysisConfig,
    AttitudeEstimate,
    Calibration,
    FlightLog,
    ReferenceKind,
    VibrationReport,
    reference_kind,
)
from qtrhlog.records.kept import AlphaSweepProducts
from qtrhlog.records.serialise import record_scalars


def n_steps(config: AnalysisConfig) -> int:
    from qtrhlog.estimate import DEFAULT_ESTIMATORS

    n_est = len(config.estimators) if config.estimators else len(DEFAULT_ESTIMATORS)
    return 1 + 1 + 1 + n_est + 5 + 1


def calibrate_step(
    log: FlightLog, config: AnalysisConfig, warnings: list[str]
) -> tuple[Calibration | None, FlightLog, dict[str, Any], str]:
    """The calibration, the calibrated log, its metrics and the skip reason ('' when applied)."""
    from qtrhlog.calibrate import calibration_summary, not_applied_summary, resolve_calibration

    # The one --calibration policy (qtrhlog.calibrate.resolve_calibration), as in `qtrhlog estimate`,
    # and its one summary shape.
    spec = config.calibration_spec
    try:
        r = resolve_calibration(log, spec)
    except QtrhlogError as exc:
        if isinstance(exc, UsageError):
            raise
        warnings.append(f"calibration skipped: {exc.one_line()}")
        reason = f"calibration failed: {exc.problem}"
        return None, log, not_applied_summary(spec.mode.value, reason), reason
    warnings.extend(r.notes)
    summary = calibration_summary(r)
    if r.calibration is None:
        reason = r.note if r.error is None else f"calibration failed: {r.error.problem}"
        return None, r.log, summary, reason
    return r.calibration, r.log, summary, ""


#: the smoother whose estimate stands in for a missing reference (on unless ``--no-pseudo-reference``)
PSEUDO_REFERENCE_ESTIMATOR = "ekf7-rts"


def wants_pseudo_reference(log: FlightLog, config: AnalysisConfig) -> bool:
    """The pseudo-reference is on (the default) and the log has neither a reference nor truth."""
    return config.pseudo_reference and log.reference is None and log.truth is None


def pseudo_reference_step(
    log: FlightLog,
    calibrated: FlightLog,
    config: AnalysisConfig,
    metrics: dict[str, Any],
    warnings: list[str],
) -> tuple[FlightLog, FlightLog]:
    """With :func:`wants_pseudo_reference`: the log and the calibrated log with the offline
    smoother's estimate (run on the calibrated log) as their reference -- its source says
    ``pseudo-reference``, so every score and figure is labelled so -- and
    ``metrics["pseudo_reference"]``; otherwise both logs as they are."""
    if not wants_pseudo_reference(calibrated, config):
        return log, calibrated
    from qtrhlog.estimate.param_coercion import make_params
    from qtrhlog.estimate.smoother import RtsParams, pseudo_reference

    try:
        params = make_params(RtsParams, config.params_of(PSEUDO_REFERENCE_ESTIMATOR) or None)
        pr = pseudo_reference(calibrated, params)
    except QtrhlogError as exc:
        warnings.append(f"no pseudo-reference: {exc.one_line()}")
        metrics["pseudo_reference"] = {"used": False, "reason": exc.problem}
        return log, calibrated
    spread = pr.tilt_sigma_spread_deg()
    metrics["pseudo_reference"] = {
        "used": True,
        "estimator": pr.estimator,
        "label": pr.label,
        "tilt_sigma_deg": spread,
        "notes": list(pr.notes),
        "heading": pr.heading,
    }
    median = "" if spread is None else f", median 1-sigma tilt {spread['median']:.3g} deg"
    warnings.append(  # one line of at most ~250 characters (tests/corpus: a line a terminal shows)
        f"no reference in the log: scored against the {pr.label} ({pr.estimator}{median}); tilt "
        "errors below that are not resolved, and the EKFs share its model (their scores are flattered)"
    )
    if not pr.heading:
        warnings.append(
            "no magnetometer: the pseudo-reference has no heading (its yaw, like every estimator's, "
            "is the gyro's integral), so heading and yaw are not scored against it"
        )
    return log.replace(reference=pr.attitude), calibrated.replace(reference=pr.attitude)


def estimator_names(log: FlightLog, config: AnalysisConfig, warnings: list[str]) -> list[str]:
    """The estimators to run: ``--estimators``, checked (an unknown name fails before the long
    stages), or the defaults that can run here; warns about parameters given for one not run."""
    from qtrhlog.estimate import DEFAULT_ESTIMATORS, available_estimators, check_estimator_names

    if config.estimators:
        check_estimator_names(config.estimators)
        names = list(config.estimators)
    else:
        available = list(available_estimators())
        names = [n for n in DEFAULT_ESTIMATORS if n in available]
        if log.thermopile is not None and "cf-thermopile" in available:
            names.append("cf-thermopile")
    pseudo = (
        log.reference is not None and reference_kind(log.reference.source) is ReferenceKind.PSEUDO_REFERENCE
    )
    if pseudo and PSEUDO_REFERENCE_ESTIMATOR in names:
        names.remove(PSEUDO_REFERENCE_ESTIMATOR)
        warnings.append(
            f"{PSEUDO_REFERENCE_ESTIMATOR} is the pseudo-reference here: not scored against itself"
        )
    unused = sorted(
        {e for e, kv in config.estimator_params if kv}
        - set(names)
        - ({PSEUDO_REFERENCE_ESTIMATOR} if pseudo else set())
    )
    if unused:
        warnings.append(f"estimator parameters given for {', '.join(unused)} were not used: not run")
    return names


def run_order(names: Sequence[str]) -> list[str]:
    """``names`` with the Kalman filters of :data:`~qtrhlog.estimate.HEAVY_ESTIMATORS` first (in that
    order), the rest in their order: the order :func:`analyse_log` runs them in (memory; results do
    not depend on it)."""
    from qtrhlog.estimate import HEAVY_ESTIMATORS

    heavy = [n for n in HEAVY_ESTIMATORS if n in names]
    return heavy + [n for n in names if n not in heavy]


def estimate_step(
    name: str, log: FlightLog, config: AnalysisConfig, warnings: list[str]
) -> tuple[AttitudeEstimate | None, dict[str, Any]]:
    """Run estimator ``name`` on the calibrated log: the estimate (None when it failed) and its metrics."""
    from qtrhlog.estimate import run_estimator

    params: dict[str, Any] = config.params_of(name)
    if config.alpha is not None and name.startswith("cf"):
        for k in ("tau_s", "crossover_hz"):  # --alpha replaces a time constant given for the filter
            params.pop(k, None)
        params["alpha"] = config.alpha
    try:
        # The covariance diagonal serves only the NEES against simulation truth: without truth the
        # Kalman filters need not hold their 7-9 covariance columns (covariance=False; same angles).
        e = run_estimator(name, log, params or None, covariance=log.truth is not None)
    except QtrhlogError as exc:
        warnings.append(f"estimator {name} did not run: {exc.one_line()}")
        return None, {"ran": False, "failure": exc.problem}
    return e, {
        "ran": True,
        "params": canonical_params(e.params),
        "notes": list(e.notes),
        "diverged_at_s": e.diverged_at_s,
        "final_gyro_bias_rad_s": None if e.gyro_bias_rad_s is None else e.gyro_bias_rad_s[-1].tolist(),
    }


def canonical_params(params: Mapping[str, Any]) -> dict[str, Any]:
    return {
        str(k): (v if isinstance(v, str | bool | int | float) else str(v)) for k, v in sorted(params.items())
    }


def vibration_step(log: FlightLog, warnings: list[str]) -> tuple[VibrationReport | None, dict[str, Any], str]:
    """Spectra and levels of the IMU as logged (before calibration: what the sensor felt).

    Every number (dominant frequencies, rotor indexing, harmonic bands) is taken from the full
    spectrogram here; the retention policy reduces it afterwards.
    """
    from qtrhlog.vibration import analyse_vibration

    try:
        v = analyse_vibration(log)
    except QtrhlogError as exc:
        warnings.append(f"vibration analysis failed: {exc.one_line()}")
        return None, {}, f"vibration analysis failed: {exc.problem}"
    return v, record_scalars(v), ""


def absorber_step(
    vibration: VibrationReport | None, warnings: list[str]
) -> tuple[AbsorberDesign | None, dict[str, Any], str]:
    """The three-axis absorber mount tuned on the log's dominant vibration (section 4.5)."""
    if vibration is None:
        return None, {}, "no vibration analysis to tune an absorber on"
    from qtrhlog.vibration import design_absorber

    try:
        a = design_absorber(vibration)
    except QtrhlogError as exc:
        warnings.append(f"absorber design failed: {exc.one_line()}")
        return None, {}, f"absorber design failed: {exc.problem}"
    return a, record_scalars(a), ""


def alpha_sweep_step(
    log: FlightLog, calibration: Calibration | None, warnings: list[str]
) -> tuple[AlphaSweepProducts | None, dict[str, Any], str]:
    """The complementary filter for many alphas, scored against the reference (figs. 7.4-7.5).

    Scored overall and, when the log has both, separately with and without vibration (the
    evaluate stage's phase masks). The sweep is scored block by block as it runs
    (``estimate.iter_cf_sweep`` into ``evaluate.AlphaSweepScorer``), so memory does not grow with
    alphas x samples; the products keep the series of only the alphas the figures draw (lowest,
    highest, best and the nearest to ``records.FIGURE_ALPHAS``, as a ``KeptSeries``), the scored
    result and the vibration mask on the reference timestamps.
    """
    if log.reference is None:
        return None, {}, "the log has no reference attitude (potentiometer) to sweep alpha against"
    from qtrhlog.estimate import DEFAULT_ALPHAS, inputs_from_log, iter_cf_sweep, run_cf_sweep
    from qtrhlog.evaluate import AlphaSweepScorer, phase_masks
    from qtrhlog.records import FIGURE_ALPHAS

    ref = log.reference
    alphas = np.asarray(DEFAULT_ALPHAS, dtype=np.float64)
    try:
        static_window = None if calibration is None else calibration.static_window
        masks = phase_masks(log, ref.t_ns, static_window=static_window)
        phases = {k: v for k, v in masks.items() if k in ("vibration", "no_vibration")}
        inputs = inputs_from_log(log)
        scorer = AlphaSweepScorer(alphas, ref, phases=phases)
        for j0, roll, pitch in iter_cf_sweep(inputs, alphas, t_out_ns=ref.t_ns):
            scorer.add(j0, roll, pitch)
        scored = scorer.result()
        drawn = {0, alphas.size - 1, int(scored.best_index)}
        drawn |= {int(np.argmin(np.abs(alphas - a))) for a in FIGURE_ALPHAS}
        sweep = run_cf_sweep(inputs, alphas, t_out_ns=ref.t_ns, keep=sorted(drawn))
    except QtrhlogError as exc:
        warnings.append(f"alpha sweep failed: {exc.one_line()}")
        return None, {}, f"alpha sweep failed: {exc.problem}"
    vib = phases["vibration"][0] if "vibration" in phases else None
    m = record_scalars(scored)
    m["best_crossover_hz"] = float(sweep.crossover_hz[scored.best_index])
    return AlphaSweepProducts(sweep=sweep, result=scored, vibration_mask=vib), m, ""


class FloatingPointNotes:
    """Turns numpy's floating-point ``RuntimeWarning``s (overflow, invalid value, division by zero)
    raised while the analysis runs into one qtrhlog warning naming the steps and the messages.

    A log with values no sensor produces (1e308, inf) overflows in the stages' arithmetic; each
    stage then reports what it could (a skip, a divergence) and the raw numpy warnings, which name
    a source line but neither the log nor the step, do not reach the terminal (nor become errors
    under ``python -W error``). The reader's plausibility check has already said what is wrong with
    the values. Other warning categories pass through unchanged. :meth:`step` names the step that
    runs next; :meth:`notes` is the warning (none when nothing overflowed).
    """

    def __init__(self) -> None:
        self._current = "read"
        self._by_step: dict[str, set[str]] = {}
        self._guard: Any = None
        self._caught: list[Any] = []
        self._seen = 0

    def __enter__(self) -> FloatingPointNotes:
        self._guard = _pywarnings.catch_warnings(record=True)
        self._caught = self._guard.__enter__()
        _pywarnings.simplefilter("always", RuntimeWarning)
        return self

    def __exit__(self, *exc: Any) -> None:
        self._collect()
        others = [w for w in self._caught if not issubclass(w.category, RuntimeWarning)]
        self._guard.__exit__(*exc)
        for w in others:  # not ours to translate: shown as they would have been
            _pywarnings.warn_explicit(w.message, w.category, w.filename, w.lineno)

    def step(self, what: str) -> None:
        self._collect()
        self._current = what

    def _collect(self) -> None:
        """Attribute the warnings caught since the last call to the current step."""
        for w in self._caught[self._seen :]:
            if issubclass(w.category, RuntimeWarning):
                self._by_step.setdefault(self._current, set()).add(str(w.message))
        self._seen = len(self._caught)

    def notes(self) -> list[str]:
        self._collect()
        if not self._by_step:
            return []
        messages = sorted(set().union(*self._by_step.values()))
        return [
            f"floating-point overflow or invalid values in {', '.join(self._by_step)} "
            f"(numpy: {'; '.join(messages)}): the IMU holds values too large or not finite for "
            "the arithmetic; numbers from these steps may be meaningless"
        ]
