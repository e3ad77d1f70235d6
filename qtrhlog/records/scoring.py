"""What a log says about how it should be scored and calibrated: its own scored window and rest pose.

Both travel as MCAP-style metadata records on :attr:`FlightLog.metadata` (so they survive
``qtrhlog convert`` to MCAP and back) and are read through the typed helpers here, never by
string lookups elsewhere.

* :class:`ScoredWindow` (record ``qtrhlog.scored_window``): the samples a benchmark scores, e.g.
  BROAD's ``movement`` mask, as closed intervals of integer nanoseconds ``t0 <= t <= t1``.
  :mod:`qtrhlog.evaluate` scores inside it by default and reports the whole-log figure beside it.
* :class:`FlightPhases` (record ``qtrhlog.flight_phases``): the phases the autopilot itself
  logged -- armed / disarmed and each flight mode (PX4 ``vehicle_status``, ArduPilot ``MODE``,
  ``ARM``/``EV``) -- as named half-open intervals ``t0 <= t < t1``. ``--phase NAME`` makes one of
  them the scored window; :mod:`qtrhlog.evaluate` reports the error in each beside the others.
* :class:`RestPose` (record ``qtrhlog.rest_pose``): whether the sensor stands level while at rest
  before the motion. A BROAD IMU rests on a table at an arbitrary tilt, so the accelerometer's
  mean direction at rest is a pose, not a mounting misalignment; the ``--calibration auto`` policy
  (:mod:`qtrhlog.calibrate.policy`) then applies the gyro bias only.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from qtrhlog.errors import InputError
from qtrhlog.records.flightlog import AttitudeStream

SCORED_WINDOW_KEY = "qtrhlog.scored_window"
FLIGHT_PHASES_KEY = "qtrhlog.flight_phases"
REST_POSE_KEY = "qtrhlog.rest_pose"


@dataclass(frozen=True)
class ScoredWindow:
    """A log's own scored phase: closed intervals ``[t0_ns, t1_ns]``, sorted and disjoint.

    ``name`` is the phase's name in results (``"movement"``), ``how`` says where it comes from.
    """

    name: str
    intervals_ns: tuple[tuple[int, int], ...]
    how: str = ""

    def __post_init__(self) -> None:
        iv = tuple((int(a), int(b)) for a, b in self.intervals_ns)
        for k, (a, b) in enumerate(iv):
            if b < a or (k and a <= iv[k - 1][1]):
                raise InputError(f"scored window {self.name!r}: intervals must be sorted, disjoint, t0 <= t1")
        object.__setattr__(self, "intervals_ns", iv)

    @classmethod
    def from_mask(
        cls, name: str, t_ns: NDArray[np.int64], mask: NDArray[np.bool_], how: str = ""
    ) -> ScoredWindow:
        """The runs of ``mask`` on ``t_ns`` as intervals from each run's first to its last sample."""
        m = np.asarray(mask, dtype=bool)
        d = np.diff(np.concatenate([[0], m.astype(np.int8), [0]]))
        starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1
        return cls(name, tuple((int(t_ns[a]), int(t_ns[b])) for a, b in zip(starts, ends, strict=True)), how)

    def mask(self, t_ns: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Which of ``t_ns`` (sorted) lie inside the window."""
        t = np.asarray(t_ns, dtype=np.int64)
        out = np.zeros(t.shape, dtype=bool)
        for a, b in self.intervals_ns:
            out[np.searchsorted(t, a, side="left") : np.searchsorted(t, b, side="right")] = True
        return out

    def to_metadata(self) -> dict[str, str]:
        return {
            "name": self.name,
            "how": self.how,
            "intervals_ns": ",".join(f"{a}:{b}" for a, b in self.intervals_ns),
        }

    @classmethod
    def from_metadata(cls, rec: Mapping[str, str]) -> ScoredWindow:
        try:
            text = rec.get("intervals_ns", "")
            iv = tuple(tuple(int(x) for x in part.split(":")) for part in text.split(",") if part)
            return cls(str(rec.get("name", "scored")), iv, str(rec.get("how", "")))  # type: ignore[arg-type]
        except ValueError as exc:
            raise InputError(f"metadata record {SCORED_WINDOW_KEY} is malformed: {exc}") from exc


@dataclass(frozen=True)
class FlightPhases:
    """A log's own flight phases: ``name -> half-open intervals [t0_ns, t1_ns)``, sorted, disjoint
    per name. ``source`` says which messages they come from (``"px4 vehicle_status"``)."""

    phases: tuple[tuple[str, tuple[tuple[int, int], ...]], ...]
    source: str = ""

    @classmethod
    def from_steps(
        cls, t_ns: NDArray[np.int64], labels: list[str] | tuple[str, ...], t_end_ns: int, source: str = ""
    ) -> FlightPhases:
        """Phases from a state that holds from each message's time ``t_ns[i]`` (sorted) to the next
        message's (the last to ``t_end_ns``): consecutive equal labels merge into one interval."""
        out: dict[str, list[tuple[int, int]]] = {}
        t = [int(x) for x in t_ns]
        k = 0
        while k < len(t):
            j = k
            while j + 1 < len(t) and labels[j + 1] == labels[k]:
                j += 1
            t1 = t[j + 1] if j + 1 < len(t) else max(int(t_end_ns), t[j] + 1)
            if t1 > t[k]:
                out.setdefault(labels[k], []).append((t[k], t1))
            k = j + 1
        return cls(tuple((n, tuple(iv)) for n, iv in out.items()), source)

    def merged(self, other: FlightPhases) -> FlightPhases:
        """Both sets of phases (names of ``other`` that are already here are left out)."""
        have = {n for n, _ in self.phases}
        src = " and ".join(x for x in (self.source, other.source) if x)
        return FlightPhases(self.phases + tuple(p for p in other.phases if p[0] not in have), src)

    def names(self) -> tuple[str, ...]:
        return tuple(n for n, _ in self.phases)

    def intervals(self, name: str) -> tuple[tuple[int, int], ...]:
        """The intervals of phase ``name``; KeyError when the log has no such phase."""
        return dict(self.phases)[name]

    def duration_s(self, name: str) -> float:
        return sum(b - a for a, b in self.intervals(name)) / 1e9

    def mask(self, name: str, t_ns: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Which of ``t_ns`` (sorted) lie inside phase ``name``."""
        t = np.asarray(t_ns, dtype=np.int64)
        out = np.zeros(t.shape, dtype=bool)
        for a, b in self.intervals(name):
            out[np.searchsorted(t, a, side="left") : np.searchsorted(t, b, side="left")] = True
        return out

    def scored_window(self, name: str) -> ScoredWindow:
        """Phase ``name`` as a :class:`ScoredWindow` (closed intervals: ``t1 - 1`` ns)."""
        return ScoredWindow(name, tuple((a, b - 1) for a, b in self.intervals(name)), f"{self.source} phase")

    def to_metadata(self) -> dict[str, str]:
        rec = {"source": self.source}
        rec |= {f"phase.{n}": ",".join(f"{a}:{b}" for a, b in iv) for n, iv in self.phases}
        return rec

    @classmethod
    def from_metadata(cls, rec: Mapping[str, str]) -> FlightPhases:
        try:
            phases = tuple(
                (
                    k[len("phase.") :],
                    tuple(tuple(int(x) for x in part.split(":")) for part in v.split(",") if part),
                )
                for k, v in rec.items()
                if k.startswith("phase.")
            )
        except ValueError as exc:
            raise InputError(f"metadata record {FLIGHT_PHASES_KEY} is malformed: {exc}") from exc
        return cls(phases, str(rec.get("source", "")))  # type: ignore[arg-type]


def flight_phases_of(metadata: Mapping[str, Mapping[str, str]]) -> FlightPhases | None:
    """The log's flight phases (record :data:`FLIGHT_PHASES_KEY`), or None when it has none."""
    rec = metadata.get(FLIGHT_PHASES_KEY)
    return None if rec is None else FlightPhases.from_metadata(rec)


@dataclass(frozen=True)
class RestPose:
    """Whether the sensor stands level at rest (``level``), and why the log says so (``note``)."""

    level: bool
    note: str = ""

    def to_metadata(self) -> dict[str, str]:
        return {"level": "true" if self.level else "false", "note": self.note}

    @classmethod
    def from_metadata(cls, rec: Mapping[str, str]) -> RestPose:
        return cls(
            level=str(rec.get("level", "true")).strip().lower() != "false", note=str(rec.get("note", ""))
        )


def scored_window_of(metadata: Mapping[str, Mapping[str, str]]) -> ScoredWindow | None:
    """The log's scored window (record :data:`SCORED_WINDOW_KEY`), or None when it names none."""
    rec = metadata.get(SCORED_WINDOW_KEY)
    return None if rec is None else ScoredWindow.from_metadata(rec)


def rest_pose_of(metadata: Mapping[str, Mapping[str, str]]) -> RestPose:
    """The log's rest pose (record :data:`REST_POSE_KEY`); level when the log says nothing."""
    rec = metadata.get(REST_POSE_KEY)
    return RestPose(level=True) if rec is None else RestPose.from_metadata(rec)


#: what a pseudo-reference is called wherever it is shown: never a measurement of the truth
PSEUDO_REFERENCE_LABEL = "pseudo-reference: offline smoother estimate, not a measurement"


@dataclass(frozen=True, eq=False)
class PseudoReference:
    """The best offline estimate of a log that has no reference (the RTS smoother's attitude),
    clearly not a measurement: ``label`` says so, and ``tilt_sigma_rad`` (n,) is each sample's
    1-sigma tilt uncertainty from the smoothed covariance (both tilt axes together), below which
    an error against it means nothing. ``heading`` False: the log had no magnetometer, the yaw is
    NaN (the smoother's would be the gyro's integral, like every estimator's, so no heading error
    against it would mean anything)."""

    attitude: AttitudeStream
    tilt_sigma_rad: NDArray[np.float64]
    estimator: str
    notes: tuple[str, ...] = ()
    label: str = PSEUDO_REFERENCE_LABEL
    heading: bool = True

    def __post_init__(self) -> None:
        s = np.ascontiguousarray(self.tilt_sigma_rad, dtype=np.float64)
        if s.shape != (len(self.attitude),):
            raise InputError(f"tilt_sigma_rad must have {len(self.attitude)} entries, got {s.shape}")
        s.flags.writeable = False
        object.__setattr__(self, "tilt_sigma_rad", s)
        object.__setattr__(self, "notes", tuple(self.notes))

    def tilt_sigma_spread_deg(self) -> dict[str, float] | None:
        """``median`` and ``p95`` of the tilt uncertainty over the finite samples [deg] (None when
        none is finite)."""
        s = np.degrees(self.tilt_sigma_rad[np.isfinite(self.tilt_sigma_rad)])
        if not s.size:
            return None
        return {"median": float(np.median(s)), "p95": float(np.percentile(s, 95))}

    def median_tilt_sigma_deg(self) -> float:
        """The median tilt uncertainty over the finite samples [deg] (NaN when none)."""
        spread = self.tilt_sigma_spread_deg()
        return float("nan") if spread is None else spread["median"]
