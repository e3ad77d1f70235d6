"""Convert a log (MCAP, PX4 ULog, CSV) to MCAP or CSV, chosen by OUT's suffix.

The input is never modified; the output is written atomically.

CSV output is one file with every stream on the IMU time base: each other stream is interpolated
linearly onto the IMU timestamps inside its own first..last sample and left empty outside it
(exact values where it has a sample at an IMU timestamp). The truth stream is left out.

--per-stream writes one file per stream instead (OUT.imu.csv, OUT.mag.csv, ...), each with its own t_s.
qtrhlog reads such a set back when given any of its files, or OUT.csv.

Example: qtrhlog convert flight.ulg flight.mcap
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from qtrhlog.cli.common import (
    LogArg,
    ReadOptions,
    load_log,
    print_warnings,
    with_read_options,
)


@with_read_options
def convert(
    log: LogArg,
    out: Annotated[Path, typer.Argument(help="Output file: .mcap or .csv.", show_default=False)],
    per_stream: Annotated[
        bool, typer.Option("--per-stream", help="CSV only: one file per stream (OUT.imu.csv, ...).")
    ] = False,
    *,
    read: ReadOptions,
) -> None:
    from qtrhlog.errors import UsageError
    from qtrhlog.io import WRITE_SUFFIXES, write_log
    from qtrhlog.io.csv_writer import streams_not_written

    suffix = out.suffix.lower()
    if suffix not in WRITE_SUFFIXES:
        raise UsageError(f"output must end in {' or '.join(WRITE_SUFFIXES)}, not {out.suffix or '(none)'}")
    if per_stream and suffix != ".csv":
        raise UsageError("--per-stream applies to CSV output only")
    _refuse_overwriting_input(log, out, per_stream)
    flight = load_log(log, read)
    if suffix == ".csv":
        dropped = streams_not_written(flight, per_stream=per_stream)
        print_warnings([f"{name}: not written to a one-file CSV (use --per-stream)" for name in dropped])
    written = write_log(flight, out, per_stream=per_stream)
    for p in written:
        typer.echo(str(p))


def _refuse_overwriting_input(log: Path, out: Path, per_stream: bool) -> None:
    """Inputs are never modified: refuse an output (or per-stream member) that is an input file."""
    from qtrhlog.errors import UsageError
    from qtrhlog.io.csv_common import per_stream_base, per_stream_files, per_stream_path
    from qtrhlog.records import STREAM_NAMES

    inputs = {p.resolve() for p in [log, *per_stream_files(log).values()] if p.exists()}
    targets = [per_stream_path(per_stream_base(out), s) for s in STREAM_NAMES] if per_stream else [out]
    for t in targets:
        if t.resolve() in inputs:
            raise UsageError("output and input are the same file; inputs are never overwritten", path=t)
