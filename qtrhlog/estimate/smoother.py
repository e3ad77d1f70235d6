"""Offline smoother ``ekf7-rts`` / ``ekf9-rts``: the thesis's EKF forward, Rauch-Tung-Striebel
backward (equations and memory scheme in :mod:`.rts_kernel`).

An offline tool can use the future: every sample's attitude is estimated from the whole log, so a
tilt error the filter only corrects seconds later (a bias that is learnt late, a burst of linear
acceleration it absorbed) is corrected at the sample itself. Same parameters, robustness (rest
bias, magnetic-disturbance rejection: :mod:`.robust`), monitor and divergence policy as the
filter: the forward pass *is* the filter. The smoothed covariance gives each sample's tilt
uncertainty (``extras['tilt_sigma_rad']``), which makes the smoother the pseudo-reference of a log
that has no reference (:func:`pseudo_reference`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from qtrhlog.errors import UsageError
from qtrhlog.estimate.ekf_params import EkfParams
from qtrhlog.estimate.inputs import EstimatorInputs
from qtrhlog.records import AttitudeEstimate, AttitudeStream, FlightLog
from qtrhlog.records.scoring import PseudoReference

#: default samples per block of the backward pass (see :mod:`.rts_kernel`, "Memory")
RTS_BLOCK = 4096


@dataclass(frozen=True)
class RtsParams(EkfParams):
    """:class:`.ekf_params.EkfParams` of the forward filter, and the smoother's own:

    block_samples: samples per re-run block of the backward pass [4096; memory ~1.5 kB per sample
        of a block for ekf7, the result does not depend on it].
    acc_lowpass_s: time constant of the accelerometer's zero-phase low-pass in the almost-inertial
        frame (:mod:`.acc_lowpass`) [s] [0 = off]. When > 0 the smoother runs twice: once on the
        raw accelerometer for a bias estimate, then on the accelerometer low-passed with the gyro
        minus that bias. Measured (``python bench/accuracy.py``, bench/RESULTS.md) at 2 s on
        BROAD's six trials: ekf9-rts's inclination RMSE falls 13-28 % on the four trials with
        translation, shocks or a magnet (trial 31: 1.29 -> 0.93 deg; 15, fast translation: 0.67
        -> 0.56), is within 1 % elsewhere, and is within 1.3 % of offline VQF on every trial;
        trial 31's heading rises 3.0 -> 4.0 deg. On the bundled simulations sim-hover falls
        0.38 -> 0.13 deg and sim-position-qtrh rises 0.05 -> 0.21 (its 100 Hz accelerometer carries
        3-4 m/s^2 of aliased rotor vibration; not analysed further). Mixed, so an option, not the
        default. The covariance does not know the low-pass: the smoothed NEES is then far below
        its band (sim-hover 0.04 against 0.29 without), its tilt sigma conservative.
    """

    block_samples: int = RTS_BLOCK
    acc_lowpass_s: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.block_samples < 1:
            raise UsageError("block_samples must be >= 1")
        if not self.acc_lowpass_s >= 0.0:
            raise UsageError("acc_lowpass_s must be >= 0 s (0 = off)")


def ekf_params_of(p: RtsParams) -> EkfParams:
    """The forward filter's parameters (``p`` without the smoother's own)."""
    kw = {f.name: getattr(p, f.name) for f in dataclasses.fields(EkfParams)}
    return EkfParams(**kw)


def lowpassed_inputs(nx: int, inp: EstimatorInputs, p: RtsParams) -> tuple[EstimatorInputs, str]:
    """``inp`` with its accelerometer low-passed in the almost-inertial frame (``p.acc_lowpass_s``,
    :mod:`.acc_lowpass`), the gyro carrying it corrected by a first smoother pass's bias estimate;
    and the note that says so. A first pass that diverged leaves ``inp`` as it is (said in the
    note): its bias would bend the low-pass."""
    from qtrhlog.estimate.acc_lowpass import inertial_lowpass

    first = run_rts(nx, inp, dataclasses.replace(p, acc_lowpass_s=0.0), covariance=False)
    if first.diverged_at_s is not None or first.gyro_bias_rad_s is None:
        at = "" if first.diverged_at_s is None else f" at t = {first.diverged_at_s:.3f} s"
        return inp, (
            f"accelerometer low-pass (acc_lowpass_s = {p.acc_lowpass_s:g} s) not applied: the first "
            f"pass diverged{at}, its bias estimate cannot carry it"
        )
    acc = inertial_lowpass(inp.t_s, inp.gyro_rad_s - first.gyro_bias_rad_s, inp.accel_m_s2, p.acc_lowpass_s)
    note = (
        f"accelerometer low-passed forward and backward in the almost-inertial frame (tau = "
        f"{p.acc_lowpass_s:g} s, carried by the gyro minus a first pass's bias estimate); the "
        "smoother then ran on it"
    )
    return dataclasses.replace(inp, accel_m_s2=acc), note


def run_rts(
    nx: int,
    inp: EstimatorInputs,
    p: RtsParams,
    engine: Any = None,
    diagnostics: bool = False,
    covariance: bool = True,
) -> AttitudeEstimate:
    """The smoother over ``inp`` (``nx`` 7 or 9): forward pass with checkpoints, then the blocks
    backward, each re-run from its checkpoint and smoothed (:mod:`.rts_kernel`). ``engine`` must
    be the fast one (there is no reference engine of the smoother); ``diagnostics`` adds nothing;
    ``covariance=False`` leaves the smoothed covariance diagonal out (``extras['tilt_sigma_rad']``
    stays: it is the smoother's uncertainty)."""
    from qtrhlog.estimate import ekf_monitor
    from qtrhlog.estimate import rts_kernel as rk
    from qtrhlog.estimate.ekf_params import (
        EKF7_STATE_NAMES,
        EKF9_STATE_NAMES,
        ekf7_initial,
        ekf9_initial,
        initial_noise_var,
        nis_monitor_setup,
    )
    from qtrhlog.estimate.engine import Engine
    from qtrhlog.estimate.inputs import initial_rows
    from qtrhlog.estimate.rest_check import note_rest_divergence
    from qtrhlog.estimate.robust import robust_inputs, robust_notes, settings_of
    from qtrhlog.estimate.row_angles import angle_planes_from_rows, euler_from_planes_into
    from qtrhlog.estimate.runners_ekf import EKF_MAX_ALARMS, ekf_notes
    from qtrhlog.estimate.wrap import wrap_estimate

    if engine is not None and Engine(engine) is not Engine.FAST:
        raise UsageError(f"ekf{nx}-rts has only the fast engine")
    lp_note = None
    acc_raw = inp.accel_m_s2  # what the rest check compares with (the low-pass replaces it)
    if p.acc_lowpass_s > 0.0:
        inp, lp_note = lowpassed_inputs(nx, inp, p)
    ep = ekf_params_of(p)
    rho2, rho3, k0 = initial_rows(inp, ep.init_samples)
    prm = ep.kernel_params()
    n = inp.n
    rs = settings_of(ep)
    rob = robust_inputs(inp.t_s, inp.gyro_rad_s, inp.accel_m_s2, inp.mag_T, rs, ep.g_m_s2)
    mag = np.ascontiguousarray(rob.mag_T if rob.mag_T is not None else inp.mag_or_nan(), dtype=np.float64)
    gyro = np.ascontiguousarray(rob.gyro_rad_s, dtype=np.float64)
    acc = np.ascontiguousarray(inp.accel_m_s2, dtype=np.float64)
    t_s = np.ascontiguousarray(inp.t_s, dtype=np.float64)
    dt = float(np.median(np.diff(t_s[: min(n, 100_001)]))) if n > 1 else 1.0
    nis_prm, n_win = nis_monitor_setup(ep, dt, 1 if nx == 7 else 3)
    x0, P0 = (ekf7_initial if nx == 7 else ekf9_initial)(ep, rho2, rho3)
    ring, mon = ekf_monitor.new_monitor(n_win, initial_noise_var(ep, inp.accel_m_s2, dt))
    events = np.full((EKF_MAX_ALARMS, 2), -1, dtype=np.int64)
    x, P, r2, clock = x0.copy(), P0.copy(), rho2.copy(), np.zeros(1)

    B = max(1, min(n, int(p.block_samples)))
    starts = list(range(0, n, B))
    e1 = np.empty(0, dtype=np.int8)
    z2, z3 = np.empty((0, 0)), np.empty((0, 0, 0))
    # forward: the filter over the log, a checkpoint of its state at every block start
    checkpoints = []
    div = -1
    for a in starts:
        b = min(n, a + B)
        checkpoints.append((x.copy(), P.copy(), r2.copy(), clock.copy(), ring.copy(), mon.copy()))
        d = rk.forward_block(
            t_s, gyro, acc, mag, prm, nis_prm, x, P, r2, clock, P0, k0, ring, mon, events,
            a, b, div >= 0, False, e1, z2, z3, z2, z3, z3, z2,
        )  # fmt: skip
        if d >= 0 and div < 0:
            div = int(d)
    n_alarms = ekf_monitor.alarms_raised(mon)
    events_final = events.copy()

    # backward: each block re-run from its checkpoint into the buffers, then smoothed
    kind = np.empty(B, dtype=np.int8)
    xpost, xprior, r2f = np.empty((B, nx)), np.empty((B, nx)), np.empty((B, 3))
    Ppost, Pprior, F = np.empty((B, nx, nx)), np.empty((B, nx, nx)), np.empty((B, nx, nx))
    out_x, out_pd, out_p3 = np.empty((B, nx)), np.empty((B, nx)), np.empty((B, 9))
    rows_b, bias_b, pd_b, tv_b = np.empty((B, 6)), np.empty((B, 3)), np.empty((B, nx)), np.empty(B)
    planes = np.empty((5, B))
    carry_kind = np.array([rk.NO_STATE], dtype=np.int8)
    xs, Ps = np.zeros(nx), np.zeros((nx, nx))
    xm_next, Pm_next, F_next = np.zeros(nx), np.zeros((nx, nx)), np.zeros((nx, nx))
    euler, bias = np.empty((n, 3)), np.empty((n, 3))
    pdiag = np.empty((n, nx)) if covariance else None
    tilt_sigma = np.empty(n)
    n_bad, smax, skipped = 0, 0.0, 0
    for bi in range(len(starts) - 1, -1, -1):
        a = starts[bi]
        b = min(n, a + B)
        m = b - a
        cx, cP, cr2, cclock, cring, cmon = (c.copy() for c in checkpoints[bi])
        rk.forward_block(
            t_s, gyro, acc, mag, prm, nis_prm, cx, cP, cr2, cclock, P0, k0, cring, cmon, events,
            a, b, 0 <= div < a, True, kind, xpost, Ppost, xprior, Pprior, F, r2f,
        )  # fmt: skip
        n_bad += rk.backward_block(
            kind, xpost, Ppost, xprior, Pprior, F, m, carry_kind, xs, Ps, xm_next, Pm_next, F_next,
            out_x, out_pd, out_p3,
        )  # fmt: skip
        rk.smoothed_rows(nx, out_x, out_pd, out_p3, r2f, m, rows_b, bias_b, pd_b, tv_b)
        sm, bad = angle_planes_from_rows(rows_b[:m], gyro[a:b], planes)
        euler_from_planes_into(planes, euler[a:b])
        smax = max(smax, sm)
        skipped += bad
        bias[a:b] = bias_b[:m]
        if pdiag is not None:
            pdiag[a:b] = pd_b[:m]
        np.sqrt(np.maximum(tv_b[:m], 0.0), out=tilt_sigma[a:b])
        checkpoints[bi] = None  # type: ignore[call-overload]

    what = {1: "accelerometer", 2: "magnetometer", 3: "bias"}
    alarms = [(float(inp.t_s[k]), what[int(kd)]) for k, kd in events_final[: min(n_alarms, EKF_MAX_ALARMS)]]
    notes, at = ekf_notes(ep, inp, div, alarms, n_alarms)
    notes.insert(
        0,
        f"offline smoother: ekf{nx} forward, Rauch-Tung-Striebel backward (acausal: every sample "
        "uses the whole log)",
    )
    if n_bad:
        notes.append(
            f"smoother: prior covariance not positive definite at {n_bad} sample(s); the filtered "
            "estimate is used there"
        )
    at = note_rest_divergence(inp.t_s, euler, acc_raw, rob.at_rest, notes, at)
    notes += robust_notes(rob, rs)
    if lp_note is not None:
        notes.append(lp_note)
    if rs.rest_bias:  # the filter saw omega - b_rest: its bias is the state's plus the rest's
        bias += rob.bias_rad_s
    return wrap_estimate(
        f"ekf{nx}-rts",
        inp,
        p,
        euler,
        notes,
        n_skipped=skipped,
        max_abs_sin_pitch=smax,
        gyro_bias_rad_s=bias,
        state_cov_diag=pdiag,
        state_names=EKF7_STATE_NAMES if nx == 7 else EKF9_STATE_NAMES,
        diverged_at_s=at,
        inconsistent_at_s=tuple(t for t, _ in alarms),
        params_record=dataclasses.asdict(p) | dataclasses.asdict(rs),
        extras={"tilt_sigma_rad": tilt_sigma},
    )


def pseudo_reference(
    log: FlightLog | EstimatorInputs, params: RtsParams | None = None, nx: int = 7
) -> PseudoReference:
    """The smoother's attitude as the pseudo-reference of a log without a reference, with each
    sample's 1-sigma tilt uncertainty from the smoothed covariance; without a magnetometer its yaw
    is NaN (``heading`` False).

    What the pipeline should call for a log that has neither reference nor truth:
    ``pseudo_reference(calibrated_log)``, then score the filters against ``.attitude`` and report
    ``.label`` and ``.tilt_sigma_rad`` beside the figures (an estimator's error against it is at
    best resolved to about that sigma).
    """
    from qtrhlog.estimate.inputs import inputs_from_log

    inp = log if isinstance(log, EstimatorInputs) else inputs_from_log(log)
    est = run_rts(nx, inp, params or RtsParams(), covariance=False)
    sigma: NDArray[np.float64] = np.asarray(est.extras["tilt_sigma_rad"])
    euler = est.euler_rad
    if not inp.has_mag:  # the yaw is the gyro's integral, like every estimator's: no heading
        euler = np.array(euler, dtype=np.float64)
        euler[:, 2] = np.nan
    att = AttitudeStream(t_ns=est.t_ns, euler_rad=euler, source=f"pseudo-reference (ekf{nx}-rts)")
    return PseudoReference(
        attitude=att, tilt_sigma_rad=sigma, estimator=est.estimator, notes=est.notes, heading=inp.has_mag
    )
