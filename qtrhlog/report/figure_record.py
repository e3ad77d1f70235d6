"""The rendered-figure record and the builders' skip signal, without importing matplotlib.

Kept apart from :mod:`qtrhlog.report.figures` so the HTML writer (and ``--no-figures`` runs) never
pay matplotlib's import; :mod:`qtrhlog.report.figures` re-exports both names.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Figure:
    """One rendered figure: stable file key, its section, title, caption and PNG bytes."""

    key: str
    section: str
    title: str
    caption: str
    png: bytes


class FigureSkipped(Exception):  # noqa: N818 - a control-flow signal, not an error
    """Raised by a builder when the records lack what the figure needs (the message says what)."""
