"""The bundled simulated datasets are reproducible from the commands in datasets/README.md."""

from __future__ import annotations

import shlex
from pathlib import Path

import pytest

from qtrhlog.cli.app import main

REPO = Path(__file__).resolve().parents[2]
DATASETS = REPO / "datasets"


def _command(name: str) -> list[str]:
    for line in (DATASETS / "make_sim.sh").read_text().splitlines():
        if line.startswith("qtrhlog simulate") and line.endswith(f"-o {name}"):
            return shlex.split(line)[1:]
    raise AssertionError(f"{name} is not made by datasets/make_sim.sh")


def test_make_script_lists_every_bundled_simulated_log():
    script = (DATASETS / "make_sim.sh").read_text()
    readme = (DATASETS / "README.md").read_text()
    for p in DATASETS.glob("sim-*.mcap"):
        assert f"-o {p.name}" in script and p.name in readme
        assert p.stat().st_size <= 5 * 1024 * 1024


@pytest.mark.parametrize("name", ["sim-position-classic.mcap"])
def test_regenerated_dataset_is_byte_identical(name, tmp_path):
    bundled = DATASETS / name
    if not bundled.exists():
        pytest.skip(f"{name} not bundled in this checkout")
    args = _command(name)
    args[-1] = str(tmp_path / name)
    assert main(args) == 0
    assert (tmp_path / name).read_bytes() == bundled.read_bytes()
