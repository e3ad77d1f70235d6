"""Matplotlib setup shared by every report figure: the Agg backend, one palette, PNG export.

Figures are drawn with an explicit ``Figure`` object (no pyplot state machine), so rendering is
thread- and process-safe and leaves no global state behind. PNGs are written without the
``Software`` metadata so the same data give the same bytes across runs.
"""

from __future__ import annotations

import io
from typing import Any

import matplotlib

matplotlib.use("Agg", force=False)

from matplotlib.figure import Figure  # noqa: E402

#: Axis colours: x / roll, y / pitch, z / yaw (colour-blind-safe, Okabe-Ito).
AXIS_COLOURS = ("#0072B2", "#D55E00", "#009E73")
#: Estimator line colours in order of appearance.
SERIES_COLOURS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000")
REFERENCE_COLOUR = "#222222"
SHADE_COLOUR = "#e8edf3"

RC = {
    "font.size": 9.5,
    "axes.titlesize": 10.5,
    "axes.labelsize": 9.5,
    "axes.grid": True,
    "grid.color": "#dde3ea",
    "grid.linewidth": 0.6,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.edgecolor": "#8a96a3",
    "legend.fontsize": 8.5,
    "legend.frameon": False,
    "lines.linewidth": 0.9,
    "figure.dpi": 110,
    "savefig.dpi": 110,
}


def styled() -> Any:
    """Context manager applying the report's rc settings; draw whole figures inside it."""
    return matplotlib.rc_context(RC)


def new_figure(n_rows: int = 1, height_per_row_in: float = 2.1, width_in: float = 8.0, **kw: Any) -> Figure:
    """A constrained-layout figure with ``n_rows`` stacked axes sharing x (call inside :func:`styled`)."""
    fig = Figure(figsize=(width_in, max(2.4, n_rows * height_per_row_in + 0.6)), layout="constrained")
    fig.subplots(n_rows, 1, sharex=True, squeeze=False, **kw)
    return fig


def png_bytes(fig: Figure) -> bytes:
    """The figure as PNG bytes (deterministic: no Software/date metadata)."""
    buf = io.BytesIO()
    with matplotlib.rc_context(RC):
        fig.savefig(buf, format="png", metadata={"Software": None})
    return buf.getvalue()
