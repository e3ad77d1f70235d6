"""Words that fit the log: the name of its own reference and section titles built on it.

The pipeline's section titles (:data:`qtrhlog.report.sections.SECTIONS`) are generic; a person reading a
PX4 report wants "against the onboard EKF2 attitude", not "against the potentiometer". The reference
is named from the reader's ``source`` string of the stream (``log.streams.reference.source`` in
``metrics.json``); simulation truth is "simulation truth", and a simulated log's reference stream
(truth as a reference sensor would deliver it: its own rate, held samples) is "simulation truth
(reference stream)", so the two scores of one estimator are told apart.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

#: (words in the reader's source string, lower case) -> what the reference is, for people.
_KNOWN_SOURCES = (
    ("pseudo-reference", "the pseudo-reference (offline smoother estimate, not a measurement)"),
    ("vehicle_attitude", "onboard EKF2 (PX4 vehicle_attitude)"),
    ("ardupilot", "onboard EKF (ArduPilot {detail})"),
    ("motion capture", "motion capture (BROAD)"),
    ("potentiometer", "potentiometers (rig)"),
    ("simulation truth", "simulation truth"),
)


def reference_name(m: Mapping[str, Any], target: str | None) -> str:
    """What ``target`` ('reference' or 'truth') of the log in ``m`` is, in words ('' for None)."""
    if not target:
        return ""
    if target == "truth":
        return "simulation truth"
    source = str(((m.get("log") or {}).get("streams") or {}).get(target, {}).get("source") or "")
    if not source and target == "reference" and _pseudo_reference_used(m):
        source = "pseudo-reference"
    return source_name(source, target)


def _pseudo_reference_used(m: Mapping[str, Any]) -> bool:
    """The log had no reference and was scored against the smoother's (the default; not with
    ``--no-pseudo-reference``)."""
    return bool((m.get("pseudo_reference") or {}).get("used"))


def source_name(source: str, target: str = "reference") -> str:
    """A reader's ``source`` string of the ``target`` stream, in words (:func:`reference_name`)."""
    if target == "truth":
        return "simulation truth"
    low = source.lower()
    if target == "reference" and "simulation truth" in low:  # a simulated reference stream: tell it apart
        return "simulation truth (reference stream)"
    for words, name in _KNOWN_SOURCES:
        if words in low:
            detail = source.split(" ", 1)[1] if " " in source else source
            return name.format(detail=detail)
    return f"the log's reference ({source})" if source else "the log's reference"


def primary_target(m: Mapping[str, Any]) -> str | None:
    """The target the report scores against first: 'reference', else 'truth', else None."""
    streams = (m.get("log") or {}).get("streams") or {}
    for target in ("reference", "truth"):
        if target in streams or (target == "reference" and _pseudo_reference_used(m)):
            return target
    return None


def section_title(m: Mapping[str, Any], section: Mapping[str, Any]) -> str:
    """The section's title with the log's own reference in place of the generic word."""
    key = section["key"]
    ref = reference_name(m, primary_target(m))
    if key == "estimator_error":
        return f"Estimator error against {ref}" if ref else "Estimator error"
    if key == "alpha_sweep":
        return f"Complementary-filter alpha against {ref}" if ref else "Complementary-filter alpha sweep"
    return str(section["title"])


#: How the misalignment figures are to be read (shown next to them).
MISALIGNMENT_CONVENTION = (
    "sensor frame relative to the body, ZYX roll/pitch: f_sensor = R_mis f_body; "
    "yaw about gravity is unobservable at rest; the correction (eq. 7.1) applies the inverse"
)


def sensor_misalignment_deg(m: Mapping[str, Any]) -> tuple[float, float] | None:
    """The accelerometer's measured mounting misalignment, ZYX roll and pitch [deg] of ``R_mis``
    with ``f_sensor = R_mis f_body`` (:data:`MISALIGNMENT_CONVENTION`); None without a calibration.

    Eq. 7.1 corrects by ``R_correction``, the minimal rotation taking the measured gravity direction
    onto the body's; the sensor's own rotation is its inverse ``R_mis = R_correctionᵀ``, read with
    eq. 2.9 (roll = atan2(r32, r33), pitch = asin(-r31)). This is the sign a simulation injects
    (``imu.accel_misalignment_rpy_rad``) and a mechanic shims: the opposite of the apparent tilt
    the calibration reports (``calibration.accel.misalignment_*_rad``)."""
    cal = m.get("calibration") or {}
    R = (cal.get("accel") or {}).get("R_correction")
    if not cal.get("applied"):
        return None
    return sensor_misalignment_from_correction_deg(R)


def sensor_misalignment_from_correction_deg(R_correction: Any) -> tuple[float, float] | None:
    """ZYX roll and pitch [deg] of ``R_mis = R_correctionᵀ`` (see :func:`sensor_misalignment_deg`);
    None unless ``R_correction`` is a finite 3x3 matrix."""
    try:
        r = [[float(x) for x in row] for row in R_correction]
    except (TypeError, ValueError):
        return None
    if len(r) != 3 or any(len(row) != 3 for row in r):
        return None
    # R_mis = R^T: element (i, j) of R_mis is r[j][i]; eq. 2.9 reads roll from row 3, pitch from r31
    pitch = math.asin(max(-1.0, min(1.0, -r[0][2])))
    roll = math.atan2(r[1][2], r[2][2])
    if not (math.isfinite(roll) and math.isfinite(pitch)):
        return None
    return math.degrees(roll), math.degrees(pitch)


def misalignment_text(m: Mapping[str, Any], *, brief: bool = False) -> str:
    """'sensor misalignment roll +2.03°, pitch -1.47° (convention)' for people, or '' without one;
    ``brief``: only the convention's first clause (a summary tile; the full one is its tooltip)."""
    mis = sensor_misalignment_deg(m)
    if mis is None:
        return ""
    convention = MISALIGNMENT_CONVENTION.split(":")[0] if brief else MISALIGNMENT_CONVENTION
    return f"sensor misalignment roll {mis[0]:+.2f}°, pitch {mis[1]:+.2f}° ({convention})"


#: Parameter-name suffix -> (unit shown, factor from the SI value): angles in degrees for people.
_PARAM_UNITS = (
    ("_rad_s", "°/s", math.degrees(1.0)),
    ("_rad", "°", math.degrees(1.0)),
    ("_m_s2_rthz", "m/s²/√Hz", 1.0),
    ("_rad_s_rthz", "°/s/√Hz", math.degrees(1.0)),
    ("_m_s2", "m/s²", 1.0),
    ("_hz", "Hz", 1.0),
    ("_s", "s", 1.0),
    ("_m", "m", 1.0),
)


def parameter_rows(params: Mapping[str, Any], prefix: str = "") -> list[tuple[str, str, str]]:
    """``(name, value, unit)`` rows of a parameter mapping for a table people read: the name as
    ``--set`` takes it (nested mappings dotted: ``cf.tau_s``), the value in the report's number
    format with angles in degrees, and the unit it is shown in."""
    from qtrhlog.report.numbers import fmt

    rows: list[tuple[str, str, str]] = []
    for key, value in params.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            rows += parameter_rows(value, name + ".") if value else [(name, "—", "")]
            continue
        for suffix, unit, factor in sorted(_PARAM_UNITS, key=lambda u: -len(u[0])):
            if name.endswith(suffix) and isinstance(value, int | float) and not isinstance(value, bool):
                rows.append((name, fmt(float(value) * factor), unit))
                break
        else:
            rows.append((name, fmt(value), ""))
    return rows
