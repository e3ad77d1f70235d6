"""Figure rendering: the fitted layout never clips text, falls back to constrained layout when it
cannot fit, and drawing the sections in several processes gives the serial run's exact bytes."""

from __future__ import annotations

import io
import subprocess
import sys

import numpy as np
from PIL import Image

from qtrhlog.report import style


def _stacked(ylabel, y):
    with style.styled():
        fig = style.new_figure(2, fitted=True)
        for ax in fig.axes:
            ax.plot(np.arange(y.size), y)
            ax.set_ylabel(ylabel)
        fig.axes[-1].set_xlabel("time since log start [s]")
        fig.suptitle("title")
    return fig


def _inside(fig):
    """Every text of every axes and the suptitle lie inside the figure (3 px pad)."""
    canvas = style._draw_fitted(fig)
    assert canvas is not None
    return style._fit_deficits(fig, canvas.get_renderer()) == (0.0, 0.0, 0.0, 0.0)


def test_fitted_layout_widens_margins_for_long_tick_labels():
    # 7-character tick labels ("−100000") and a two-line y label need more than the default 0.8 in
    y = np.linspace(-99999.5, 99999.5, 500)
    fig = _stacked("a long axis label\nover two lines [unit]", y)
    left_before = fig.subplotpars.left
    assert _inside(fig)
    assert fig.subplotpars.left > left_before
    png = style.png_bytes(_stacked("a long axis label\nover two lines [unit]", y))
    im = Image.open(io.BytesIO(png))
    im.verify()


def test_fitted_layout_keeps_default_margins_when_labels_fit():
    fig = _stacked("roll [deg]", np.sin(np.linspace(0, 20, 500)))
    before = (fig.subplotpars.left, fig.subplotpars.bottom, fig.subplotpars.top)
    assert _inside(fig)
    assert (fig.subplotpars.left, fig.subplotpars.bottom, fig.subplotpars.top) == before


def test_offset_text_into_the_axes_above_falls_back():
    # the lower axes' "1e6" offset text sits in the gap, against the upper axes' lowest tick label
    fig = _stacked("value", np.linspace(-123456.5, 987654.25, 500))
    assert style._draw_fitted(fig) is None


def test_overlapping_axes_fall_back_to_constrained_layout():
    # an x label under the upper of two stacked axes runs into the lower axes: margins cannot fix it
    fig = _stacked("roll [deg]", np.sin(np.linspace(0, 20, 500)))
    fig.axes[0].set_xlabel("a label\nthat needs\nthree lines")
    fig.axes[0].tick_params(labelbottom=True)
    assert style._draw_fitted(fig) is None
    png = style.png_bytes(fig)
    assert fig.get_layout_engine() is not None  # drawn with constrained layout instead
    Image.open(io.BytesIO(png)).verify()


def test_parallel_sections_give_the_serial_bytes(synth_analysis, monkeypatch):
    from qtrhlog.report import figures

    monkeypatch.setenv("QTRHLOG_FIGURE_WORKERS", "1")
    assert figures._n_processes(5) == 1
    serial, missing_serial = figures.build_figures(synth_analysis.result, synth_analysis.products)
    monkeypatch.setenv("QTRHLOG_FIGURE_WORKERS", "2")
    assert figures._n_processes(5) == 2
    assert figures._n_processes(1) == 1  # never more processes than sections
    parallel, missing_parallel = figures.build_figures(synth_analysis.result, synth_analysis.products)
    assert [f.key for f in parallel] == [f.key for f in serial]
    assert [f.png for f in parallel] == [f.png for f in serial]
    assert missing_parallel == missing_serial


def test_a_failing_section_raises_in_the_parent(synth_analysis, monkeypatch):
    # whichever process draws the failing section, the error surfaces like in a serial run
    import pytest

    from qtrhlog.report import figures

    def boom(result, products):
        raise RuntimeError("builder bug")

    for failing in ("attitude", "bias"):
        builders = {"attitude": figures.fig_attitude, "bias": figures.fig_bias, failing: boom}
        monkeypatch.setattr(figures, "BUILDERS", builders)
        monkeypatch.setenv("QTRHLOG_FIGURE_WORKERS", "2")
        with pytest.raises(RuntimeError, match="builder bug"):
            figures.build_figures(synth_analysis.result, synth_analysis.products)


def test_html_writer_does_not_import_matplotlib():
    code = "import sys, qtrhlog.report.folder; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
