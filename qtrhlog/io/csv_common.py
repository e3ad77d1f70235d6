"""What the CSV reader and writer share: file naming of per-stream sets and the provenance line.

A CSV written by qtrhlog starts with one comment line ``# qtrhlog-csv 1 {json}`` that carries what
columns cannot: the reference/thermopile ``source``, the motors' ``names`` and ``effort_unit``, and
the log's metadata records. Readers of plain CSV tools skip it as a comment (pandas ``comment``,
spreadsheet "ignore lines starting with #"); qtrhlog's reader also reads files without it.

Per-stream sets: ``OUT.csv`` with ``--per-stream`` becomes ``OUT.imu.csv``, ``OUT.mag.csv``,
``OUT.reference.csv``, ``OUT.motors.csv``, ``OUT.thermopile.csv``, ``OUT.truth.csv`` (present
streams only), each with its own ``t_s`` column and the stream's exact samples.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from qtrhlog.records import STREAM_NAMES

PROVENANCE_PREFIX = "# qtrhlog-csv 1 "


def per_stream_base(path: Path) -> Path:
    """``OUT`` for ``OUT.csv`` and for ``OUT.<stream>.csv``."""
    stem = path.name[: -len(path.suffix)] if path.suffix else path.name
    for name in STREAM_NAMES:
        if stem.endswith(f".{name}"):
            stem = stem[: -len(name) - 1]
            break
    return path.with_name(stem)


def per_stream_path(base: Path, stream: str) -> Path:
    return base.with_name(f"{base.name}.{stream}.csv")


def per_stream_files(path: Path) -> dict[str, Path]:
    """The per-stream set ``path`` belongs to, by stream name; empty when it is a single CSV.

    ``path`` is a set member when it is named ``OUT.<stream>.csv``, or when it is ``OUT.csv``, does
    not exist, and ``OUT.imu.csv`` does.
    """
    path = Path(path)
    base = per_stream_base(path)
    is_member = base.name != (path.name[: -len(path.suffix)] if path.suffix else path.name)
    if not is_member and (path.exists() or not per_stream_path(base, "imu").exists()):
        return {}
    return {name: p for name in STREAM_NAMES if (p := per_stream_path(base, name)).exists()}


def provenance_line(info: dict[str, Any]) -> str:
    return PROVENANCE_PREFIX + json.dumps(info, sort_keys=True, separators=(",", ":")) + "\n"


def parse_provenance(line: str) -> dict[str, Any] | None:
    if not line.startswith(PROVENANCE_PREFIX):
        return None
    try:
        info = json.loads(line[len(PROVENANCE_PREFIX) :])
    except json.JSONDecodeError:
        return None
    return info if isinstance(info, dict) else None
