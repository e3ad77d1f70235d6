"""Pieces every log-reading command shares: the LOG argument, topic choices, warnings, JSON out."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

LogArg = Annotated[
    Path,
    typer.Argument(
        help="Flight log: .mcap (ROS 2 messages), .csv (canonical or vendor columns) or .ulg (PX4).",
        show_default=False,
    ),
]
ImuTopic = Annotated[
    str | None, typer.Option("--imu-topic", help="MCAP topic of the IMU when several sensor_msgs/Imu match.")
]
MagTopic = Annotated[
    str | None, typer.Option("--mag-topic", help="MCAP topic of the magnetometer when several match.")
]
ReferenceTopic = Annotated[
    str | None,
    typer.Option("--reference-topic", help="MCAP topic of the reference attitude when several match."),
]
GyroUnits = Annotated[
    str | None,
    typer.Option("--gyro-units", help="CSV only: override the gyro unit (rad/s or deg/s)."),
]
AccelUnits = Annotated[
    str | None,
    typer.Option("--accel-units", help="CSV only: override the accelerometer unit (m/s2 or g)."),
]
JsonFlag = Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout instead of a table.")]


def load_log(
    path: Path,
    *,
    imu_topic: str | None = None,
    mag_topic: str | None = None,
    reference_topic: str | None = None,
    gyro_units: str | None = None,
    accel_units: str | None = None,
) -> Any:
    """Read a log through :func:`qtrhlog.io.read_log` and print its warnings on stderr."""
    from qtrhlog.io import read_log

    log = read_log(
        path,
        imu_topic=imu_topic,
        mag_topic=mag_topic,
        reference_topic=reference_topic,
        gyro_units=gyro_units,
        accel_units=accel_units,
    )
    print_warnings(log.warnings)
    return log


def print_warnings(warnings: Any) -> None:
    for w in warnings:
        typer.echo(f"qtrhlog: warning: {w}", err=True)


def print_json(obj: Any) -> None:
    """One JSON object on stdout; NaN and infinities become null so any parser reads it."""
    sys.stdout.write(json.dumps(_jsonable(obj), indent=2, sort_keys=False, allow_nan=False) + "\n")


def _jsonable(obj: Any) -> Any:
    import math

    import numpy as np

    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return _jsonable(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj
