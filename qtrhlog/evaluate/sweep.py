"""Score a many-alpha complementary-filter sweep against a reference (thesis figs. 7.4-7.5).

The sweep gives roll and pitch for ``m`` alphas on one time base (``t_ns``). Interpolation onto
the reference timestamps is linear in the values, so its indices and weights are computed once and
applied to all alphas as array operations (no per-alpha ``np.interp``); angles are unwrapped along
time first only when some |angle| comes within 0.5 rad of pi (roll or pitch near +-180 deg), which
a tilt estimate on a rig or in a hover never does. Errors are wrapped and scored by RMS per
alpha; the best alpha minimises the combined tilt RMS ``sqrt((roll^2 + pitch^2)/2)`` (an axis whose
reference is absent is left out). Phases (e.g. ``vibration`` / ``no_vibration``) are scored the
same way on their masks, each with its own best alpha. Alphas are processed in chunks so that
memory stays bounded (about ``_CHUNK_VALUES`` error values at once) however many alphas are swept.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from qtrhlog.conventions import wrap_angle_rad
from qtrhlog.errors import UsageError
from qtrhlog.records.evaluation import AlphaSweepResult
from qtrhlog.records.flightlog import AttitudeStream

#: error values held in memory at once (alphas are processed in chunks of this many values)
_CHUNK_VALUES = 4_000_000


def _interp_weights(
    t_target: NDArray[np.int64], t_src: NDArray[np.int64]
) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.bool_]]:
    inside = (t_target >= t_src[0]) & (t_target <= t_src[-1])
    tt = t_target[inside]
    i = np.clip(np.searchsorted(t_src, tt, side="right") - 1, 0, t_src.size - 2)
    span = (t_src[i + 1] - t_src[i]).astype(np.float64)
    w = (tt - t_src[i]).astype(np.float64) / span
    return i, w, inside


def _on_reference(v: NDArray[np.float64], i: NDArray[np.intp], w: NDArray[np.float64]) -> NDArray[np.float64]:
    if np.nanmax(np.abs(v)) > np.pi - 0.5:
        v = np.unwrap(v, axis=1)
    return v[:, i] * (1.0 - w) + v[:, i + 1] * w


def _sums(
    err: NDArray[np.float64], mask: NDArray[np.bool_] | None
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Per-alpha sum of squared finite errors and their count (restricted to ``mask``)."""
    if mask is not None:
        err = err[:, mask]
    ok = np.isfinite(err)
    return np.where(ok, err * err, 0.0).sum(axis=1), ok.sum(axis=1)


def _rms(ss: NDArray[np.float64], n: NDArray[np.int64]) -> NDArray[np.float64]:
    out = np.full(ss.shape, np.nan)
    good = n > 0
    out[good] = np.sqrt(ss[good] / n[good])
    return out


def _best(
    alphas: NDArray[np.float64], roll: NDArray[np.float64], pitch: NDArray[np.float64]
) -> tuple[NDArray[np.float64], int]:
    parts = [x for x in (roll, pitch) if np.any(np.isfinite(x))]
    if not parts:
        return np.full(alphas.shape, np.nan), -1
    comb = np.sqrt(sum(x * x for x in parts) / len(parts))
    return comb, int(np.nanargmin(comb)) if np.any(np.isfinite(comb)) else -1


def evaluate_alpha_sweep(
    alphas: Sequence[float] | NDArray[np.float64],
    t_ns: NDArray[np.int64],
    roll_rad: NDArray[np.float64],
    pitch_rad: NDArray[np.float64],
    reference: AttitudeStream,
    *,
    phases: Mapping[str, tuple[NDArray[np.bool_], str]] | None = None,
) -> AlphaSweepResult:
    """RMS roll/pitch error per alpha and the best alpha, overall and per phase.

    ``roll_rad``/``pitch_rad`` are (m, n) on ``t_ns`` (n,); ``phases`` are masks on the reference
    timestamps with how each was found (e.g. from :func:`qtrhlog.evaluate.phases.phase_masks`).
    """
    a = np.asarray(alphas, dtype=np.float64)
    roll = np.atleast_2d(np.asarray(roll_rad, dtype=np.float64))
    pitch = np.atleast_2d(np.asarray(pitch_rad, dtype=np.float64))
    t_ns = np.asarray(t_ns, dtype=np.int64)
    if roll.shape != (a.size, t_ns.size) or pitch.shape != roll.shape:
        raise UsageError(f"sweep arrays must be ({a.size}, {t_ns.size}), got {roll.shape} and {pitch.shape}")
    if t_ns.size < 2:
        raise UsageError("the sweep needs at least 2 samples")
    i, w, inside = _interp_weights(reference.t_ns, t_ns)
    ref_r = reference.roll_rad[inside][None, :]
    ref_p = reference.pitch_rad[inside][None, :]
    masks = {name: (np.asarray(m, dtype=bool)[inside], how) for name, (m, how) in (phases or {}).items()}
    masks = {k: v for k, v in masks.items() if np.any(v[0])}
    keys = [None, *masks]
    acc = {
        k: [
            np.zeros(a.size),
            np.zeros(a.size, dtype=np.int64),
            np.zeros(a.size),
            np.zeros(a.size, dtype=np.int64),
        ]
        for k in keys
    }
    # bounded memory: a few million error values at a time, whatever the number of alphas
    step = max(1, int(_CHUNK_VALUES // max(1, int(np.count_nonzero(inside)))))
    for c0 in range(0, a.size, step):
        sl = slice(c0, min(a.size, c0 + step))
        err_r = wrap_angle_rad(_on_reference(roll[sl], i, w) - ref_r)
        err_p = wrap_angle_rad(_on_reference(pitch[sl], i, w) - ref_p)
        for k in keys:
            m = None if k is None else masks[k][0]
            sr, nr = _sums(err_r, m)
            sp, np_ = _sums(err_p, m)
            acc[k][0][sl], acc[k][1][sl], acc[k][2][sl], acc[k][3][sl] = sr, nr, sp, np_
    r_rms, p_rms = _rms(acc[None][0], acc[None][1]), _rms(acc[None][2], acc[None][3])
    comb, k = _best(a, r_rms, p_rms)
    if k < 0:
        raise UsageError("the reference has neither roll nor pitch where the estimate exists")
    out_phases: dict[str, dict[str, object]] = {}
    for name, (m, how) in masks.items():
        pr, pp = _rms(acc[name][0], acc[name][1]), _rms(acc[name][2], acc[name][3])
        pc, pk = _best(a, pr, pp)
        out_phases[name] = {
            "how": how,
            "n_samples": int(np.count_nonzero(m)),
            "roll_rms_rad": pr.tolist(),
            "pitch_rms_rad": pp.tolist(),
            "combined_rms_rad": pc.tolist(),
            "best_alpha": float(a[pk]) if pk >= 0 else None,
        }
    return AlphaSweepResult(
        alphas=a.tolist(),
        roll_rms_rad=r_rms.tolist(),
        pitch_rms_rad=p_rms.tolist(),
        combined_rms_rad=comb.tolist(),
        best_alpha=float(a[k]),
        best_index=k,
        reference_source=reference.source,
        phases=out_phases,
    )
