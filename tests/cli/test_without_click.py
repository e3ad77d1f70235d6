"""The CLI must not need click: typer >= 0.2x vendors its own copy and no longer depends on it.

(click can still be present in a test environment because other packages, e.g. dask, bring it; the
subprocess below hides it to behave like a plain ``pip install .``.)
"""

from __future__ import annotations

import subprocess
import sys

SCRIPT = """
import sys
sys.modules["click"] = None  # import click -> ImportError, as on a machine without it
from qtrhlog.cli.app import main
codes = [main(["--help"]), main(["info", "--bogus-option"]), main(["info", "/no/such/log.mcap"])]
print(codes)
"""


def test_cli_runs_and_maps_exit_codes_without_click() -> None:
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[0, 2, 3]"
    assert "Traceback" not in out.stderr
