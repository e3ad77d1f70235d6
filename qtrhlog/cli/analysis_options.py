"""The options that ``analyse`` and ``report`` share, and the analysis configuration they make."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from qtrhlog.cli.common import estimator_tables

Estimators = Annotated[
    str | None,
    typer.Option("--estimators", help="Comma-separated estimator names (default: every available one)."),
]
NoFigures = Annotated[
    bool, typer.Option("--no-figures", help="Skip figure rendering (metrics and HTML only).")
]
NoInteractive = Annotated[
    bool,
    typer.Option(
        "--no-interactive",
        help="No interactive (Bokeh) time series in index.html: PNG figures only (smaller page).",
    ),
]

PseudoReference = Annotated[
    bool,
    typer.Option(
        "--pseudo-reference/--no-pseudo-reference",
        help=(
            "A log with neither a reference attitude nor simulation truth is scored against the "
            "offline smoother's estimate (ekf7-rts), with its tilt uncertainty: labelled "
            "'pseudo-reference' everywhere, never a measurement of the truth. On by default; "
            "--no-pseudo-reference leaves such a log unscored."
        ),
    ),
]


def parse_config(  # noqa: ANN201
    estimators: str | None,
    alpha: float | None,
    calibration: str,
    figures: bool,
    set_items: list[str] | None = None,
    params_file: Path | None = None,
    *,
    interactive: bool = True,
    pseudo_reference: bool = True,
):
    """The :class:`~qtrhlog.records.AnalysisConfig` of the shared analyse/report options
    (``--set``/``--params`` checked here, before any log is read)."""
    from qtrhlog.errors import UsageError
    from qtrhlog.records import AnalysisConfig, CalibrationSpec

    names = tuple(n.strip() for n in estimators.split(",") if n.strip()) if estimators else ()
    if alpha is not None and not 0.0 < alpha < 1.0:
        raise UsageError(f"--alpha must be in (0, 1), got {alpha}")
    spec = CalibrationSpec.parse(calibration)
    tables = estimator_tables(set_items, params_file)
    if alpha is not None:  # --alpha over the cf-type tables: the check the pipeline's run will make
        from qtrhlog.estimate.params_spec import estimator_params, merged

        for est in [e for e in tables if e.startswith("cf")]:
            estimator_params(est, merged(tables, {est: {"alpha": alpha}}))
    return AnalysisConfig(
        estimators=names,
        alpha=alpha,
        calibration=spec.mode,
        calibration_file=spec.file,
        figures=figures,
        interactive=interactive,
        pseudo_reference=pseudo_reference,
        estimator_params=tuple((est, tuple(kv.items())) for est, kv in tables.items()),
    )
