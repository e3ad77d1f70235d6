"""``qtrhlog reproduce`` end to end (one run, shared): the --json schema, the report folder, the page's
claims table against claims.json, and the page in headless Chromium (skipped without it)."""

from __future__ import annotations

import base64
import io
import json
import re
import shutil
import subprocess

import pytest
from typer.testing import CliRunner

from qtrhlog.cli.app import app


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce") / "rep"
    r = CliRunner().invoke(app, ["reproduce", "-o", str(out), "--json"])
    assert r.exit_code == 0, r.output
    return out, r.stdout


def test_json_schema(reproduced):
    _, stdout = reproduced
    doc = json.loads(stdout)
    assert list(doc) == ["claims"]
    ids = [c["id"] for c in doc["claims"]]
    assert len(ids) == len(set(ids)) >= 30
    for c in doc["claims"]:
        assert list(c) == ["id", "section", "statement", "thesis", "computed", "holds", "note"]
        assert c["holds"] in (True, False, "partly")


def test_report_folder(reproduced):
    out, stdout = reproduced
    names = {p.name for p in out.iterdir()}
    assert {"index.html", "claims.json", "metrics.json", "summary.md"} <= names
    pngs = sorted(out.glob("*.png"))
    # figs 3.3, 5.1, 5.3, 5.4, 5.5-5.6, 5.7, 5.8-5.9, eqs 5.14, 5.38, figs 6.1-6.9 (one PNG each)
    assert len(pngs) == 18
    assert json.loads((out / "claims.json").read_text()) == json.loads(stdout)
    m = json.loads((out / "metrics.json").read_text())
    assert sum(m["counts"].values()) == len(m["claims"])
    html = (out / "index.html").read_text()
    for c in m["claims"]:
        assert f'data-claim="{c["id"]}"' in html
    assert len(re.findall(r'<img [^>]*src="data:image/png;base64,', html)) == len(pngs)
    assert "<script" not in html and "http" not in html.split("<style>")[0]


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed")
def test_report_opens_in_chromium(reproduced, tmp_path):
    from PIL import Image

    out, _ = reproduced
    cmd = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--no-first-run",
        "--disable-background-networking",
        f"--user-data-dir={tmp_path / 'profile'}",
        "--enable-logging=stderr",
        "--v=0",
        "--dump-dom",
        (out / "index.html").resolve().as_uri(),
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    assert r.returncode == 0, r.stderr[-2000:]
    assert 'id="claims"' in r.stdout
    assert not [ln for ln in r.stderr.splitlines() if "CONSOLE" in ln or "Uncaught" in ln]
    srcs = re.findall(r'<img [^>]*src="data:image/png;base64,([^"]+)"', r.stdout)
    assert len(srcs) == 18
    for s in srcs:
        Image.open(io.BytesIO(base64.b64decode(s))).load()
