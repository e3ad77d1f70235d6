"""The process entry point (``main()`` without arguments) freezes the heap before the interpreter
exits, so shutdown skips its full collections; ``main(argv)`` called in-process leaves the
collector alone."""

from __future__ import annotations

import gc
import subprocess
import sys

from qtrhlog.cli.app import main


def test_entry_point_freezes_the_heap_before_exit():
    code = (
        "import gc, sys; from qtrhlog.cli.app import main; sys.argv = ['qtrhlog', '--version']; "
        "rc = main(); print(rc, gc.get_freeze_count() > 0)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["qtrhlog", out.stdout.split()[1], "0", "True"]


def test_python_dash_m_runs_and_exits_cleanly():
    out = subprocess.run([sys.executable, "-m", "qtrhlog", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.startswith("qtrhlog ")
    assert out.stderr == ""


def test_in_process_calls_leave_the_collector_alone():
    before = gc.get_freeze_count()
    assert main(["--version"]) == 0
    assert gc.get_freeze_count() == before
