"""The Dask executor of ``qtrhlog report`` against a LocalCluster on loopback (skips without dask)."""

from __future__ import annotations

import json

import pytest

from qtrhlog.batch import run_batch
from qtrhlog.records import AnalysisConfig

distributed = pytest.importorskip("distributed")


@pytest.mark.filterwarnings("ignore::DeprecationWarning", "ignore::ResourceWarning", "ignore::UserWarning")
def test_dask_localcluster_matches_serial(synth_csv, tmp_path):
    cfg = AnalysisConfig(estimators=("cf",), figures=False)
    serial = run_batch(
        [str(synth_csv)], tmp_path / "serial", cfg, command_line=["qtrhlog", "report"], figures=False
    )
    with distributed.LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        protocol="tcp",
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        result = run_batch(
            [str(synth_csv)],
            tmp_path / "dask",
            cfg,
            dask_address=cluster.scheduler_address,
            command_line=["qtrhlog", "report"],
            figures=False,
        )
    assert [i.name for i in result.items] == ["alpha", "bravo"]
    for name in ("alpha", "bravo"):
        a = (tmp_path / "serial" / name / "metrics.json").read_bytes()
        b = (tmp_path / "dask" / name / "metrics.json").read_bytes()
        assert a == b  # same command line recorded: byte-identical whatever the executor
        assert json.loads(b)["estimators"]["cf"]["ran"] is True
    assert serial.metrics == result.metrics
