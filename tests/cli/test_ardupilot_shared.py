"""With ../shared/data: info, estimate and analyse work on the truncated ArduPilot log and say what
was lost (issue 9's done-when)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from qtrhlog.cli.app import main
from qtrhlog.io import sha256_file

pytestmark = pytest.mark.shared
LOST = "the last 24 bytes (an incomplete AHR2 message of 45 bytes) were lost"


@pytest.fixture()
def bin_path(shared_data: Path) -> Path:
    return shared_data / "ardupilot" / "test.BIN"


def test_estimate_on_the_truncated_arduplane_log(capsys, bin_path: Path, tmp_path: Path) -> None:
    before = sha256_file(bin_path)
    rc = main(["estimate", str(bin_path), "-e", "ekf7", "--json", "-o", str(tmp_path / "e.csv")])
    out, err = capsys.readouterr()
    assert rc == 0, err
    assert LOST in err and "Traceback" not in err
    res = json.loads(out)
    assert res["estimator"] == "ekf7" and res["diverged_at_s"] is None
    assert res["metrics"]["roll"]["n"] > 0  # scored against ATT
    assert (tmp_path / "e.csv").exists() and sha256_file(bin_path) == before


def test_analyse_on_the_truncated_arduplane_log(capsys, bin_path: Path, tmp_path: Path) -> None:
    rc = main(["analyse", str(bin_path), "-o", str(tmp_path / "r"), "--no-figures"])
    _, err = capsys.readouterr()
    assert rc == 0, err
    assert LOST in err and "Traceback" not in err
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert any(LOST in w for w in json.dumps(metrics).split('"'))  # the loss is in the report too


def test_second_imu_and_ahr2_reference(capsys, bin_path: Path) -> None:
    rc = main(["info", str(bin_path), "--json", "--imu-instance", "1", "--reference-topic", "AHR2"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    s = json.loads(out)
    assert s["streams"]["imu"]["count"] == 45 and s["streams"]["reference"]["count"] == 23
    rc = main(["info", str(bin_path), "--imu-instance", "2"])
    _, err = capsys.readouterr()
    assert rc == 3 and "no IMU instance 2; the log has instance(s) 0, 1" in err
