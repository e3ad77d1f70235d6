"""Score one attitude estimate against a reference: :func:`evaluate`.

Reference choice (``against``): ``"reference"`` uses the log's reference stream (potentiometers,
motion capture, an onboard estimate); ``"truth"`` the simulation truth's attitude; ``"auto"``
(default) the reference stream when present, else truth. Gyro-bias error and NEES are computed
whenever the log has truth, whichever reference scores the angles.

Steps: time association (:mod:`.associate`), latency by cross-correlation (:mod:`.latency`;
reported, not compensated unless asked), wrapped per-axis errors (:mod:`.metrics`), per-phase
errors (:mod:`.phases`), and against truth the bias error and NEES (:mod:`.consistency`). An axis
whose reference is NaN throughout (e.g. a potentiometer rig has no yaw) is reported absent (None).
Without a magnetometer the initial heading offset is removed before yaw is scored (see
:func:`evaluate`).

Beside the Euler axes, the inclination (tilt: the angle between the estimated and the reference
gravity direction) and heading errors of :mod:`.attitude_error` are scored (``angles``); the
inclination is what "tilt error" means everywhere in qtrhlog. Scored window: when the log names
its own scored phase (:class:`~qtrhlog.records.ScoredWindow`, e.g. BROAD's ``movement`` mask),
every headline number is over that window (``scored=True``, the default) and the whole-overlap
figures are the phase ``whole_log`` beside it.

Several estimates against one reference: :func:`prepare_reference` computes what depends on the
reference alone once -- the stream (truth's Euler angles are derived from its quaternions), the
phase masks on its timestamps and the reference side of the latency correlation -- and
:func:`evaluate_prepared` scores each estimate with it. :func:`evaluate` is the one-estimate form
(it prepares and scores); both give the same numbers.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from qtrhlog.conventions import EULER_NAMES, NS_PER_S
from qtrhlog.errors import MissingStreamError, UsageError
from qtrhlog.evaluate.attitude_error import heading_error_rad, inclination_error_rad
from qtrhlog.evaluate.consistency import bias_error, nees
from qtrhlog.evaluate.latency import LatencyReference, estimate_latency
from qtrhlog.evaluate.metrics import axis_metrics, column_metrics
from qtrhlog.evaluate.phases import phase_masks
from qtrhlog.records.calibration import StaticWindow
from qtrhlog.records.estimate import AttitudeEstimate
from qtrhlog.records.evaluation import AttitudeEvaluation, AxisMetrics, PhaseMetrics
from qtrhlog.records.flightlog import AttitudeStream, FlightLog
from qtrhlog.records.scoring import scored_window_of

Against = Literal["auto", "reference", "truth"]


def reference_of(log: FlightLog, against: Against = "auto") -> AttitudeStream | None:
    """The attitude stream to score against (see the module docstring); None when there is none."""
    if against not in ("auto", "reference", "truth"):
        raise UsageError(f"against must be auto, reference or truth, not {against!r}")
    if against in ("auto", "reference") and log.reference is not None:
        return log.reference
    if against in ("auto", "truth") and log.truth is not None:
        return AttitudeStream(t_ns=log.truth.t_ns, euler_rad=log.truth.euler_rad(), source="simulation truth")
    if against == "reference":
        raise MissingStreamError("the log has no reference attitude", stream="reference")
    if against == "truth":
        raise MissingStreamError("the log has no simulation truth", stream="truth")
    return None


@dataclass(frozen=True, eq=False)
class ScoringReference:
    """A reference prepared once for scoring several estimates (:func:`prepare_reference`).

    ``stream`` is the attitude scored against; ``phases`` the phase masks on its timestamps with
    how each was found (None when per-phase errors were not asked for); ``latency`` the reference
    side of the latency cross-correlation; ``scored`` the log's own scored window on the reference
    timestamps as ``(mask, name, how)`` (None: the whole overlap is scored).
    """

    stream: AttitudeStream
    phases: Mapping[str, tuple[NDArray[np.bool_], str]] | None
    latency: LatencyReference
    scored: tuple[NDArray[np.bool_], str, str] | None = None


def prepare_reference(
    log: FlightLog,
    against: Against = "auto",
    *,
    static_window: StaticWindow | None = None,
    phases: bool = True,
    scored: bool = True,
) -> ScoringReference | None:
    """What scoring against ``log``'s reference (or truth) needs once; None when it has neither.

    ``scored``: score inside the log's own scored window where it names one (module docstring).
    """
    ref = reference_of(log, against)
    if ref is None:
        return None
    masks = phase_masks(log, ref.t_ns, static_window=static_window) if phases else None
    window = scored_window_of(log.metadata) if scored else None
    sw = None
    if window is not None:
        m = window.mask(ref.t_ns)
        sw = (m, window.name, window.how) if m.any() else None
    return ScoringReference(stream=ref, phases=masks, latency=LatencyReference(ref), scored=sw)


def evaluate(
    estimate: AttitudeEstimate,
    log: FlightLog,
    *,
    against: Against = "auto",
    static_window: StaticWindow | None = None,
    compensate_latency: bool = False,
    max_lag_s: float = 0.5,
    phases: bool = True,
    align_yaw: bool | None = None,
    yaw_align_s: float = 1.0,
    scored: bool = True,
) -> AttitudeEvaluation | None:
    """Score ``estimate`` against the log's reference (or truth); None when the log has neither.

    Heading without a magnetometer: an estimator then has no absolute heading and starts yaw at an
    arbitrary value (0), so the raw yaw error is dominated by the unobservable initial offset. With
    ``align_yaw`` (default: when the log has no magnetometer) the circular mean of the yaw error over
    the first ``yaw_align_s`` seconds of overlap is removed before scoring yaw -- what remains is
    drift -- and the offset is reported (``yaw_offset_removed_rad``).
    """
    reference = prepare_reference(log, against, static_window=static_window, phases=phases, scored=scored)
    if reference is None:
        return None
    return evaluate_prepared(
        estimate,
        log,
        reference,
        compensate_latency=compensate_latency,
        max_lag_s=max_lag_s,
        phases=phases,
        align_yaw=align_yaw,
        yaw_align_s=yaw_align_s,
    )[0]


def evaluate_prepared(
    estimate: AttitudeEstimate,
    log: FlightLog,
    reference: ScoringReference,
    *,
    compensate_latency: bool = False,
    max_lag_s: float = 0.5,
    phases: bool = True,
    align_yaw: bool | None = None,
    yaw_align_s: float = 1.0,
) -> tuple[AttitudeEvaluation, NDArray[np.float64]]:
    """Score ``estimate`` against a prepared reference (see :func:`evaluate` for the options).

    Returns the evaluation and the wrapped errors ``wrap(estimate - reference)`` (n_ref, 3) on the
    reference's timestamps as associated (after latency compensation when asked, before the yaw
    offset is removed). Per-phase errors need ``reference.phases`` (and ``phases``).
    """
    from qtrhlog.evaluate import score_kernel as kern

    ref = reference.stream
    notes: list[str] = list(estimate.notes)
    latency = estimate_latency(estimate.attitude, ref, max_lag_s=max_lag_s, prepared=reference.latency)
    shift_ns = 0
    if compensate_latency and latency.latency_s is not None:
        if latency.significant is False:  # a lag indistinguishable from 0 is noise: shifting adds error
            notes.append(
                f"latency of {latency.latency_s:.4f} s not compensated: not significantly different "
                "from 0 at 95 %"
            )
        else:
            shift_ns = int(round(latency.latency_s * NS_PER_S))
            latency = dataclasses.replace(latency, compensated=True)
            untested = "" if latency.significant else " (its significance could not be tested)"
            lag = f"{latency.latency_s:.4f} s"
            notes.append(f"errors computed after compensating a latency of {lag}{untested}")
    # One compiled pass: the estimate interpolated onto the reference times (as
    # estimate_on_reference) and the wrapped errors (as angle_errors_rad), written once.
    err = np.empty((len(ref), len(EULER_NAMES)))
    kern.errors_on_reference(
        kern.ro(ref.t_ns, np.int64),
        shift_ns,
        kern.ro(ref.euler_rad),
        kern.ro(estimate.attitude.t_ns, np.int64),
        kern.ro(estimate.attitude.euler_rad),
        err,
    )
    yaw_offset = None
    finite_yaw = np.isfinite(err[:, 2])
    if (log.mag is None if align_yaw is None else align_yaw) and finite_yaw.any():
        k0 = int(np.argmax(finite_yaw))
        t_first = ref.t_ns[k0]
        k1 = int(np.searchsorted(ref.t_ns, t_first + int(yaw_align_s * NS_PER_S), side="right"))
        head = k0 + np.flatnonzero(finite_yaw[k0:k1])  # the finite samples up to t_first + yaw_align_s
        yaw_offset = float(np.angle(np.mean(np.exp(1j * err[head, 2]))))
        notes.append(
            f"yaw: no magnetometer, so no absolute heading; the initial offset {yaw_offset:+.4f} rad "
            f"(mean over the first {yaw_align_s:g} s) was removed before scoring"
        )
    del finite_yaw
    # Yaw is scored as wrap(error - offset) when an offset was removed; err keeps the raw error.
    offsets = [None, None, yaw_offset]
    # The estimate on the reference times (mod 2 pi), the yaw offset taken out: inclination and heading.
    est_on_ref = ref.euler_rad + err
    if yaw_offset is not None:
        est_on_ref[:, 2] -= yaw_offset
    angle_err = {
        "inclination": inclination_error_rad(est_on_ref, ref.euler_rad),
        "heading": heading_error_rad(est_on_ref, ref.euler_rad),
    }
    del est_on_ref
    buf = np.empty(len(ref))  # scratch of the per-axis statistics, reused

    def scores(
        sel: NDArray[np.bool_] | None,
    ) -> tuple[dict[str, AxisMetrics | None], dict[str, AxisMetrics | None]]:
        axes_ = {
            name: column_metrics(err, i, buf, mask=sel, offset_rad=offsets[i])
            for i, name in enumerate(EULER_NAMES)
        }
        angles_ = {k: axis_metrics(v if sel is None else v[sel]) for k, v in angle_err.items()}
        return axes_, angles_

    used = np.isfinite(err).any(axis=1)
    window = reference.scored
    head_sel = None if window is None else window[0] & used
    if head_sel is not None and not head_sel.any():
        notes.append(
            f"no scored sample inside the log's scored window {window[1]!r}: scored the whole overlap"
        )
        window, head_sel = None, None
    axes, angles = scores(head_sel)
    for name, m in axes.items():
        if m is None:
            notes.append(f"{name}: no reference (not measured) - reported absent")
    phase_list: list[PhaseMetrics] = []
    if window is not None:
        whole_axes, whole_angles = scores(None)
        phase_list.append(
            PhaseMetrics(
                name="whole_log",
                how=f"the whole overlap with the reference, not only the log's scored window {window[1]!r}",
                n_samples=int(np.count_nonzero(used)),
                axes=whole_axes,
                angles=whole_angles,
            )
        )
    if phases and reference.phases is not None:
        for pname, (mask, how) in reference.phases.items():
            sel = mask & used
            if not np.any(sel):
                continue
            p_axes, p_angles = scores(sel)
            phase_list.append(
                PhaseMetrics(
                    name=pname, how=how, n_samples=int(np.count_nonzero(sel)), axes=p_axes, angles=p_angles
                )
            )
    if head_sel is not None:
        used = head_sel
    n_used = int(np.count_nonzero(used))
    first_used = int(np.argmax(used))
    last_used = len(used) - 1 - int(np.argmax(used[::-1]))
    evaluation = AttitudeEvaluation(
        estimator=estimate.estimator,
        params=dict(estimate.params),
        reference_source=ref.source,
        n_samples=n_used,
        t_start_s=float(ref.t_ns[first_used]) / NS_PER_S if n_used else float("nan"),
        t_end_s=float(ref.t_ns[last_used]) / NS_PER_S if n_used else float("nan"),
        axes=axes,
        phases=tuple(phase_list),
        latency=latency,
        bias_error=bias_error(estimate, log),
        nees=nees(estimate, log),
        notes=tuple(notes),
        yaw_offset_removed_rad=yaw_offset,
        angles=angles,
        scored_window=None if window is None else (window[1], window[2]),
    )
    return evaluation, err
