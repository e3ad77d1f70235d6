"""A small ArduPilot DataFlash writer for tests (binary ``.bin`` and text ``.log``), independent of
pymavlink, so that CI without ../shared tests the reader on known values.

Layout of a binary record: ``0xA3 0x95 <type id>`` then the fields packed little-endian per the
format string of the type's FMT record (ArduPilot's AP_Logger/LogStructure.h). FMT itself is type
128 with format ``BBnNZ`` (Type, Length, Name[4], Format[16], Columns[64]), 89 bytes in all.
Format characters carrying a scale: ``c``/``C`` int16/uint16 x0.01, ``L`` int32 x1e-7.

The scene (:func:`static_scene`): a vehicle at rest with a given NED/FRD attitude in a known Earth
field, so the physical facts after conversion are closed-form: ``R_WB @ accel_B = (0, 0, +g)``
and ``R_WB @ mag_B`` = the field in ENU.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

_STRUCT = {
    "B": "B",
    "b": "b",
    "h": "h",
    "H": "H",
    "i": "i",
    "I": "I",
    "Q": "Q",
    "q": "q",
    "f": "f",
    "d": "d",
    "n": "4s",
    "N": "16s",
    "Z": "64s",
    "c": "h",
    "C": "H",
    "e": "i",
    "E": "I",
    "L": "i",
}
_SCALE = {"c": 100.0, "C": 100.0, "e": 100.0, "E": 100.0, "L": 1e7}

G = 9.80665
#: Earth field in NED [T]: 20 µT north, 45 µT down (a mid-latitude value).
B_NED_T = np.array([20e-6, 0.0, 45e-6])


@dataclass
class _Fmt:
    type_id: int
    name: str
    fmt: str
    columns: list[str]

    @property
    def struct(self) -> str:
        return "<" + "".join(_STRUCT[c] for c in self.fmt)

    @property
    def length(self) -> int:
        return 3 + struct.calcsize(self.struct)


class DataFlashWriter:
    """Collect FMT definitions and records; ``binary()`` / ``text()`` render the log."""

    def __init__(self) -> None:
        self.formats: dict[str, _Fmt] = {}
        self.records: list[tuple[str, tuple]] = []
        self.define("FMT", "BBnNZ", "Type,Length,Name,Format,Columns", type_id=128)

    def define(self, name: str, fmt: str, columns: str, type_id: int | None = None) -> None:
        tid = (
            type_id if type_id is not None else 129 + len(self.formats) - (1 if "FMT" in self.formats else 0)
        )
        self.formats[name] = _Fmt(tid, name, fmt, columns.split(","))
        if name != "FMT":
            f = self.formats[name]
            self.write("FMT", f.type_id, f.length, name, fmt, columns)

    def write(self, name: str, *values: object) -> None:
        self.records.append((name, values))

    def _pack(self, name: str, values: tuple) -> bytes:
        f = self.formats[name]
        out = []
        for c, v in zip(f.fmt, values, strict=True):
            if c in "nNZ":
                out.append(str(v).encode())
            elif c in _SCALE:
                out.append(int(round(float(v) * _SCALE[c])))
            elif c in "fd":
                out.append(float(v))
            else:
                out.append(int(v))
        return bytes([0xA3, 0x95, f.type_id]) + struct.pack(f.struct, *out)

    def binary(self) -> bytes:
        # FMT's own definition first, as ArduPilot writes it
        fmt = self.formats["FMT"]
        head = self._pack("FMT", (fmt.type_id, fmt.length, "FMT", fmt.fmt, ",".join(fmt.columns)))
        return head + b"".join(self._pack(n, v) for n, v in self.records)

    def text(self) -> str:
        fmt = self.formats["FMT"]
        lines = [f"FMT, {fmt.type_id}, {fmt.length}, FMT, {fmt.fmt}, {','.join(fmt.columns)}"]
        for name, values in self.records:
            cells = [f"{v:.9g}" if isinstance(v, float) else str(v) for v in values]
            lines.append(", ".join([name, *cells]))
        return "\n".join(lines) + "\n"


def frd_static(roll_rad: float, pitch_rad: float, yaw_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """Specific force [m/s^2] and field [T] in FRD of a vehicle at rest with NED/FRD ZYX Euler angles."""
    cr, sr, cp, sp, cy, sy = (
        math.cos(roll_rad),
        math.sin(roll_rad),
        math.cos(pitch_rad),
        math.sin(pitch_rad),
        math.cos(yaw_rad),
        math.sin(yaw_rad),
    )
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    R_nb = Rz @ Ry @ Rx
    return R_nb.T @ np.array([0.0, 0.0, -G]), R_nb.T @ B_NED_T


def static_scene(
    *,
    n: int = 200,
    rate_hz: float = 100.0,
    roll_deg: float = 10.0,
    pitch_deg: float = -5.0,
    yaw_deg: float = 30.0,
    gyro_frd_rad_s: tuple[float, float, float] = (0.01, -0.02, 0.03),
    modern: bool = False,
    time_ms: bool = False,
    second_imu_accel_offset: float = 0.5,
    motors: bool = True,
) -> DataFlashWriter:
    """A still vehicle: IMU (and a second IMU), MAG, ATT, AHR2, RCOU and PARM.

    ``modern`` writes ArduPilot >= 4.1 layouts: UNIT/MULT/FMTU, an instance column ``I`` in IMU
    and MAG, float ATT angles, and the gyro declared in deg/s through FMTU (values in deg/s) to
    prove that units come from FMTU. Otherwise ArduPilot 3.x: IMU and IMU2, centidegree ATT, no
    FMTU. ``time_ms`` uses the old ``TimeMS`` [ms] field instead of ``TimeUS``.
    """
    w = DataFlashWriter()
    tcol, tch = ("TimeMS", "I") if time_ms else ("TimeUS", "Q")
    tscale = 1e3 if time_ms else 1e6
    acc, mag = frd_static(math.radians(roll_deg), math.radians(pitch_deg), math.radians(yaw_deg))
    mag_mG = mag / 1e-7
    gyro = np.asarray(gyro_frd_rad_s, dtype=float)
    if modern:
        w.define("UNIT", "QbZ", "TimeUS,Id,Label")
        w.define("MULT", "Qbd", "TimeUS,Id,Mult")
        w.define("FMTU", "QBNN", "TimeUS,FmtType,UnitIds,MultIds")
        for uid, label in (
            ("s", "s"),
            ("k", "deg/s"),
            ("E", "rad/s"),
            ("o", "m/s/s"),
            ("G", "Gauss"),
            ("d", "deg"),
            ("h", "degheading"),
            ("Y", "us"),
            ("#", "instance"),
            ("-", ""),
        ):
            w.write("UNIT", 0, ord(uid), label)
        for mid, mult in (("F", 1e-6), ("C", 1e-3), ("0", 1.0), ("-", 0.0)):
            w.write("MULT", 0, ord(mid), mult)
        w.define("IMU", f"{tch}Bffffff", f"{tcol},I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ")
        w.define("MAG", f"{tch}Bhhh", f"{tcol},I,MagX,MagY,MagZ")
        w.define("ATT", f"{tch}fff", f"{tcol},Roll,Pitch,Yaw")
        w.define("AHR2", f"{tch}fff", f"{tcol},Roll,Pitch,Yaw")
        w.write("FMTU", 0, w.formats["IMU"].type_id, "s#kkkooo", "F-000000")
        w.write("FMTU", 0, w.formats["MAG"].type_id, "s#GGG", "F-CCC")
        w.write("FMTU", 0, w.formats["ATT"].type_id, "sddh", "F000")
        w.write("FMTU", 0, w.formats["AHR2"].type_id, "sddh", "F000")
    else:
        w.define("IMU", f"{tch}ffffff", f"{tcol},GyrX,GyrY,GyrZ,AccX,AccY,AccZ")
        w.define("IMU2", f"{tch}ffffff", f"{tcol},GyrX,GyrY,GyrZ,AccX,AccY,AccZ")
        w.define("MAG", f"{tch}hhh", f"{tcol},MagX,MagY,MagZ")
        w.define("ATT", f"{tch}ccC", f"{tcol},Roll,Pitch,Yaw")
        w.define("AHR2", f"{tch}ccC", f"{tcol},Roll,Pitch,Yaw")
    w.define("RCOU", f"{tch}HHHHHH", f"{tcol},C1,C2,C3,C4,C5,C6")
    w.define("PARM", "QNf", "TimeUS,Name,Value")
    if motors:
        for k in range(1, 7):
            w.write("PARM", 0, f"SERVO{k}_FUNCTION", float(32 + k if k <= 4 else 0))
    gyro_out = np.degrees(gyro) if modern else gyro
    for i in range(n):
        t = int(round((1.0 + i / rate_hz) * tscale))
        if modern:
            w.write("IMU", t, 0, *gyro_out, *acc)
            w.write("IMU", t, 1, *gyro_out, *(acc + second_imu_accel_offset))
        else:
            w.write("IMU", t, *gyro_out, *acc)
            w.write("IMU2", t, *gyro_out, *(acc + second_imu_accel_offset))
        if i % 2 == 0:
            yaw_heading = yaw_deg % 360.0
            w.write("ATT", t + 1, roll_deg, pitch_deg, yaw_heading)
            w.write("AHR2", t + 2, roll_deg + 1.0, pitch_deg, yaw_heading)
            w.write("RCOU", t + 3, 1100 + i, 1200 + i, 1300 + i, 1400 + i, 1500, 0)
        if i % 10 == 0:
            if modern:
                w.write("MAG", t + 4, 0, *np.rint(mag_mG))
            else:
                w.write("MAG", t + 4, *np.rint(mag_mG))
    return w


def write_bin(path: Path, writer: DataFlashWriter) -> Path:
    path.write_bytes(writer.binary())
    return path
