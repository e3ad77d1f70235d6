"""Stage ``evaluate``: score estimates against a reference (or simulation truth).

Time association, latency by cross-correlation, wrapped per-axis errors (RMS, max |e|, mean,
95th percentile) overall and per flight phase, gyro-bias error and NEES against truth, and the
many-alpha complementary-filter sweep. Imports only :mod:`qtrhlog.records`,
:mod:`qtrhlog.conventions` and :mod:`qtrhlog.errors`.
"""

from qtrhlog.evaluate.evaluate import (
    ScoringReference,
    evaluate,
    evaluate_prepared,
    prepare_reference,
    reference_of,
)
from qtrhlog.evaluate.latency import estimate_latency
from qtrhlog.evaluate.metrics import angle_errors_rad, axis_metrics
from qtrhlog.evaluate.phases import VibrationParams, phase_masks, vibration_mask, vibration_on
from qtrhlog.evaluate.sweep import AlphaSweepScorer, evaluate_alpha_sweep

__all__ = [
    "AlphaSweepScorer",
    "ScoringReference",
    "VibrationParams",
    "angle_errors_rad",
    "axis_metrics",
    "estimate_latency",
    "evaluate",
    "evaluate_alpha_sweep",
    "evaluate_prepared",
    "phase_masks",
    "prepare_reference",
    "reference_of",
    "vibration_mask",
    "vibration_on",
]
