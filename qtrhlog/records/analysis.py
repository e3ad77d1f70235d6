"""The record ``qtrhlog analyse`` produces (stage composition, :mod:`qtrhlog.pipeline`), read by ``report``.

Two parts:

* :class:`AnalysisResult` -- everything a report *states*: a nested dict of metrics under stable
  keys (documented in ``docs/metrics.md``), the list of report sections with their status (done or
  skipped, and why), warnings and provenance. It is JSON-serialisable and its canonical JSON
  (:meth:`AnalysisResult.to_json_bytes`) is ``metrics.json``: sorted keys, floats rounded to
  :data:`SIGNIFICANT_DIGITS` significant digits, NaN/inf as ``null``, no timestamps and no paths
  other than the input path *as given*, so the same inputs give byte-identical files.
* :class:`AnalysisProducts` -- the in-memory records the figures are drawn from (the log, the
  calibrated log, the calibration, every estimate and evaluation, the vibration records), so that
  the report draws what the pipeline computed and never recomputes analysis itself; saved beside
  ``metrics.json`` on request (:mod:`qtrhlog.records.saved`, ``analyse --save-results``).
"""

from __future__ import annotations

import enum
import json
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field

from qtrhlog.records.calibration import Calibration
from qtrhlog.records.evaluation import AttitudeEvaluation
from qtrhlog.records.flightlog import FlightLog
from qtrhlog.records.kept import AlphaSweepProducts, DerivedSeries, DrawableEstimate, KeptErrorSeries
from qtrhlog.records.serialise import JsonObject, JsonValue, to_json
from qtrhlog.records.vibration import AbsorberDesign, VibrationReport

#: Version of the ``metrics.json`` layout; bumped when a key changes meaning or disappears.
METRICS_SCHEMA = "qtrhlog.metrics/1"

#: Floats in ``metrics.json`` keep this many significant digits: far below any tolerance we compare
#: with, and enough to hide last-bit differences between BLAS builds.
SIGNIFICANT_DIGITS = 9


class SectionState(enum.StrEnum):
    """Whether a report section was produced."""

    DONE = "done"
    SKIPPED = "skipped"


@dataclass(frozen=True)
class SectionStatus:
    """One report section: its stable key, title, thesis figures, status and (when skipped) why."""

    key: str
    title: str
    state: SectionState
    reason: str = ""
    thesis_figures: tuple[str, ...] = ()
    figures: tuple[str, ...] = ()

    def to_dict(self) -> JsonObject:
        return {
            "key": self.key,
            "title": self.title,
            "state": str(self.state),
            "reason": self.reason,
            "thesis_figures": list(self.thesis_figures),
            "figures": list(self.figures),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, JsonValue]) -> SectionStatus:
        return cls(
            key=str(d["key"]),
            title=str(d["title"]),
            state=SectionState(d["state"]),
            reason=str(d.get("reason", "")),
            thesis_figures=tuple(d.get("thesis_figures", ())),
            figures=tuple(d.get("figures", ())),
        )


class CalibrationMode(enum.StrEnum):
    """``--calibration``: estimate from the log (``auto``), skip (``none``), or read a file."""

    AUTO = "auto"
    NONE = "none"
    FILE = "file"


@dataclass(frozen=True)
class CalibrationSpec:
    """``--calibration auto|none|FILE`` parsed once: the mode, and the file for
    :attr:`CalibrationMode.FILE`."""

    mode: CalibrationMode = CalibrationMode.AUTO
    file: str | None = None

    @classmethod
    def parse(cls, text: str) -> CalibrationSpec:
        """``auto`` and ``none`` name their modes; any other text is a calibration file's path."""
        if text in (CalibrationMode.AUTO.value, CalibrationMode.NONE.value):
            return cls(CalibrationMode(text))
        return cls(CalibrationMode.FILE, text)


@dataclass(frozen=True)
class AnalysisConfig:
    """What ``analyse`` was asked to do. Recorded in the provenance of every report.

    ``estimators`` empty means "every available estimator". ``alpha`` overrides the complementary
    filter's alpha (``None``: the estimator's default). ``calibration_file`` is used with
    :attr:`CalibrationMode.FILE`. ``figures`` off skips figure rendering (metrics only);
    ``interactive`` off leaves the page's Bokeh time series out (PNG figures only).
    ``pseudo_reference`` (on by default; ``--no-pseudo-reference`` turns it off): a log with
    neither a reference nor simulation truth is scored against the offline smoother's estimate,
    labelled as such everywhere. A log with a reference or truth is never affected.
    ``estimator_params``: parameters given per estimator (``--params``/``--set``), as
    ``((estimator, ((param, value), ...)), ...)``; ``alpha`` is applied over them.
    """

    estimators: tuple[str, ...] = ()
    alpha: float | None = None
    calibration: CalibrationMode = CalibrationMode.AUTO
    calibration_file: str | None = None
    figures: bool = True
    interactive: bool = True
    estimator_params: tuple[tuple[str, tuple[tuple[str, JsonValue], ...]], ...] = ()
    pseudo_reference: bool = True

    @property
    def calibration_spec(self) -> CalibrationSpec:
        return CalibrationSpec(self.calibration, self.calibration_file)

    def params_of(self, name: str) -> dict[str, JsonValue]:
        """The parameters given for estimator ``name`` (empty when none)."""
        return next((dict(kv) for est, kv in self.estimator_params if est == name), {})

    def to_dict(self) -> JsonObject:
        return {
            "estimators": list(self.estimators),
            "alpha": self.alpha,
            "calibration": str(self.calibration),
            "calibration_file": self.calibration_file,
            "figures": self.figures,
            "interactive": self.interactive,
            "estimator_params": {est: dict(kv) for est, kv in self.estimator_params},
            "pseudo_reference": self.pseudo_reference,
        }


@dataclass(frozen=True, eq=False)
class AnalysisResult:
    """Everything a report states; its canonical JSON is ``metrics.json``.

    ``metrics`` is a nested dict of JSON values (str, int, float, bool, None, lists, dicts) under
    the keys documented in ``docs/metrics.md``. ``sections`` lists every report section in order,
    done or skipped with the reason. ``provenance`` holds the input's sha256, versions, command line,
    configuration and seeds.
    """

    metrics: Mapping[str, JsonValue]
    sections: tuple[SectionStatus, ...] = ()
    warnings: tuple[str, ...] = ()
    provenance: Mapping[str, JsonValue] = field(default_factory=dict)

    def to_dict(self) -> JsonObject:
        """The ``metrics.json`` object (canonical: rounded, NaN as null)."""
        d = {
            "schema": METRICS_SCHEMA,
            **dict(self.metrics),
            "sections": [s.to_dict() for s in self.sections],
            "warnings": list(self.warnings),
            "provenance": dict(self.provenance),
        }
        return to_json(d, SIGNIFICANT_DIGITS)

    def to_json_bytes(self) -> bytes:
        """Byte-stable JSON: sorted keys, 2-space indent, trailing newline."""
        text = json.dumps(self.to_dict(), indent=2, sort_keys=True, allow_nan=False, ensure_ascii=False)
        return (text + "\n").encode("utf-8")

    @classmethod
    def from_dict(cls, d: Mapping[str, JsonValue]) -> AnalysisResult:
        d = dict(d)
        d.pop("schema", None)
        sections = tuple(SectionStatus.from_dict(s) for s in d.pop("sections", ()))
        warnings = tuple(d.pop("warnings", ()))
        provenance = d.pop("provenance", {})
        return cls(metrics=d, sections=sections, warnings=warnings, provenance=provenance)

    def get(self, dotted_key: str) -> JsonValue:
        """The value at a dotted key of :meth:`to_dict` (``"estimators.cf.roll_rms_deg"``)."""
        return lookup(self.to_dict(), dotted_key)


@dataclass(frozen=True, eq=False)
class AnalysisProducts:
    """The in-memory records the figures are drawn from.

    ``log`` is the log as read, holding what the report draws: unless the analysis was asked to
    keep it whole (``--write-estimates``), the stream fields no step reads are released and its raw
    IMU is cut to the take-off window of fig. 7.6 (:class:`qtrhlog.retention.RetentionPolicy`).
    ``calibrated`` is the log after the calibration was applied (with the same streams besides the
    IMU, whose timestamps are every IMU timestamp as read). ``calibration``, ``evaluations``,
    ``vibration`` and ``absorber`` are the stages' own records (the vibration record's spectrogram
    kept at the resolution its figure draws). ``estimates`` holds each scored estimate as the
    figures draw it (:class:`~qtrhlog.records.kept.DrawableEstimate`: its envelopes, or the float64
    estimate for ``--write-estimates``). ``alpha_sweep``, ``derived`` (the chapter-7 series no stage
    returns) and ``error_series`` (by ``"<estimator>/<target>"``, against the primary target) are
    kept as their figures draw them (:mod:`qtrhlog.records.kept`).
    """

    log: FlightLog
    calibrated: FlightLog
    calibration: Calibration | None = None
    estimates: Mapping[str, DrawableEstimate] = field(default_factory=dict)
    evaluations: Mapping[str, AttitudeEvaluation] = field(default_factory=dict)
    vibration: VibrationReport | None = None
    absorber: AbsorberDesign | None = None
    alpha_sweep: AlphaSweepProducts | None = None
    derived: DerivedSeries | None = None
    error_series: Mapping[str, KeptErrorSeries] = field(default_factory=dict)


# -- canonical JSON helpers ------------------------------------------------------------------------


def lookup(d: Mapping[str, JsonValue], dotted_key: str) -> JsonValue:
    """``d["a"]["b"]`` for ``"a.b"``; list items by index (``"sections.0.key"``). KeyError if absent."""
    cur: JsonValue | Mapping[str, JsonValue] = d
    for part in dotted_key.split("."):
        if isinstance(cur, list):
            cur = cur[int(part)]
        else:
            cur = cur[part]
    return cur


def flatten(d: Mapping[str, JsonValue], prefix: str = "") -> Iterator[tuple[str, JsonValue]]:
    """Every leaf of a nested dict as ``(dotted_key, value)``; lists of scalars are leaves."""
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            yield from flatten(v, key + ".")
        elif isinstance(v, list) and v and all(isinstance(x, Mapping) for x in v):
            for i, x in enumerate(v):
                yield from flatten(x, f"{key}.{i}.")
        else:
            yield key, v
