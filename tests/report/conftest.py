"""Shared fixtures: one synthetic log analysed once per session, written as CSV for CLI tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from report_synthetic import synthetic_log


@pytest.fixture(scope="session")
def synth_log():
    return synthetic_log(np.random.default_rng(20261214))


@pytest.fixture(scope="session")
def synth_analysis(synth_log):
    from qtrhlog.pipeline import analyse_log

    return analyse_log(synth_log, command_line=["qtrhlog", "analyse", "synthetic.mcap"])


@pytest.fixture(scope="session")
def synth_report(synth_analysis, tmp_path_factory) -> Path:
    from qtrhlog.pipeline import write_report

    return write_report(synth_analysis, tmp_path_factory.mktemp("rep") / "synthetic")


@pytest.fixture(scope="session")
def synth_csv(tmp_path_factory) -> Path:
    """Two short synthetic logs as CSV files in one folder (for the CLI and batch tests)."""
    from qtrhlog.io import write_log

    d = tmp_path_factory.mktemp("logs")
    for i, name in enumerate(("alpha", "bravo")):
        log = synthetic_log(np.random.default_rng(i), duration_s=20.0, rate_hz=100.0, name=f"{name}.csv")
        write_log(log, d / f"{name}.csv")
    return d
