"""Runners of the extended Kalman filters (``ekf7``, ``ekf9``, either engine) and their offline
smoothers, with the EKF's divergence and innovation-alarm notes."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from qtrhlog.estimate.ekf_params import (
    EKF7_STATE_NAMES,
    EKF9_STATE_NAMES,
    EkfParams,
    ekf7_initial,
    ekf9_initial,
)
from qtrhlog.estimate.engine import Engine
from qtrhlog.estimate.inputs import EstimatorInputs, initial_rows
from qtrhlog.estimate.param_coercion import params_record
from qtrhlog.estimate.rest_check import note_rest_divergence
from qtrhlog.estimate.robust import robust_inputs, robust_notes, settings_of
from qtrhlog.estimate.row_angles import angle_planes_from_rows, euler_from_planes_into
from qtrhlog.estimate.wrap import MAG_YAW, NO_MAG_YAW_GYRO, wrap_estimate
from qtrhlog.records import AttitudeEstimate

#: the EKFs' per-sample NIS series (extras), returned with ``run_estimator(..., diagnostics=True)``
EKF_NIS_EXTRAS = ("nis_accel", "nis_mag", "nis_accel_monitor")

#: alarms recorded per run in ``inconsistent_at_s``, and written out as notes (more are counted)
EKF_MAX_ALARMS, EKF_NOTED_ALARMS = 64, 3


def ekf_notes(
    p: EkfParams, inp: EstimatorInputs, diverged: int, alarms: list[tuple[float, str]], n_alarms: int
) -> tuple[list[str], float | None]:
    """The EKF's notes and ``diverged_at_s``: the first of a fatal stop (``diverged`` >= 0) and
    the alarms (an innovation window far outside its chi-square band, or a bias estimate beyond
    any physical gyro bias), each of which re-initialised the covariance."""
    notes = [MAG_YAW if inp.has_mag else NO_MAG_YAW_GYRO]
    if p.accel_gate_m_s2 > 0:
        notes.append(f"acceleration rejection: | |acc| - g | > {p.accel_gate_m_s2:g} m/s^2 not fused")
    if p.accel_gate_quantile > 0:
        notes.append(
            f"innovation gate: accelerometer updates with NIS above the chi-square "
            f"{100 * p.accel_gate_quantile:g} % bound (3 dof) not fused, unless none was for "
            f"{p.accel_gate_timeout_s:g} s"
        )
    for t, what in alarms[:EKF_NOTED_ALARMS]:
        if what == "bias":
            notes.append(
                f"diverged at t = {t:.3f} s: gyro-bias estimate beyond {p.max_bias_rad_s:g} rad/s "
                "(no physical gyro bias); bias reset to 0, covariance re-initialised, estimate continued"
            )
            continue
        notes.append(
            f"diverged at t = {t:.3f} s: innovations inconsistent, {what} NIS above its chi-square "
            f"{100 * p.nis_quantile:g} % bound in >= {100 * p.nis_alarm_fraction:g} % of the updates "
            f"of {p.nis_window_s:g} s; covariance re-initialised, estimate continued"
        )
    if n_alarms > EKF_NOTED_ALARMS:
        more = n_alarms - EKF_NOTED_ALARMS
        notes.append(f"{more} further alarm(s) (inconsistent_at_s lists up to {EKF_MAX_ALARMS})")
    at = alarms[0][0] if alarms else None
    if diverged >= 0:
        t_div = float(inp.t_s[diverged])
        at = t_div if at is None else min(at, t_div)
        notes.append(
            f"diverged at t = {t_div:.3f} s (non-finite state, covariance not positive definite or "
            f"trace(P) > {p.max_cov_trace:g}); estimate stopped there (NaN after)"
        )
    return notes, at


def initial_rows_head(inp: EstimatorInputs, init_samples: int) -> tuple[Any, Any, int]:
    """:func:`initial_rows` looking only at the head of the log when that holds enough valid
    samples (the result is then identical; scanning a 10-minute log for validity costs ~40 ns per
    sample, a quarter of the EKF's whole budget)."""
    m = max(4 * int(init_samples), 10_000)
    if m < inp.n:
        sl = slice(0, m)
        head = dataclasses.replace(
            inp,
            t_ns=inp.t_ns[sl],
            t_s=inp.t_s[sl],
            gyro_rad_s=inp.gyro_rad_s[sl],
            accel_m_s2=inp.accel_m_s2[sl],
            mag_T=None if inp.mag_T is None else inp.mag_T[sl],
            thermopile_rad=None,
        )
        if np.count_nonzero(head.imu_valid()) >= max(1, int(init_samples)):
            return initial_rows(head, init_samples)
    return initial_rows(inp, init_samples)


#: samples per engine call in :func:`run_ekf`: the block's rows and angle temporaries stay in
#: cache (no full-length temporaries; a call costs a few microseconds)
EKF_CHUNK = 8192


def run_ekf(
    nx: int,
    inp: EstimatorInputs,
    p: EkfParams,
    engine: Engine,
    diagnostics: bool = False,
    covariance: bool = True,
) -> AttitudeEstimate:
    """Runs the engine's kernel block by block (:data:`EKF_CHUNK` samples; the kernels carry
    their state in the arrays passed, so this equals one call over the log), and after each block
    turns its rows into angles (:func:`angle_planes_from_rows` then :func:`euler_from_planes_into`,
    identical to :func:`euler_from_rows`) and counts the non-finite gyro samples and
    ``max |sin(pitch)|`` for the notes while the block is in cache.

    The NIS series (extras ``nis_accel``, ``nis_mag``, ``nis_accel_monitor``; 3 columns of the
    log's length) are returned only with ``diagnostics``: no stage reads them (the innovation
    monitor runs inside the kernel either way, so alarms, notes and every other output are the
    same); without, the kernel writes them into one block's scratch. Likewise the covariance
    diagonal (``state_cov_diag``, 7 or 9 columns) without ``covariance``.
    """
    from qtrhlog.estimate.ekf_params import initial_noise_var, nis_monitor_setup

    rho2, rho3, k0 = initial_rows_head(inp, p.init_samples)
    prm = p.kernel_params()
    n = inp.n
    chunk = max(1, min(n, EKF_CHUNK))
    euler, bias = np.empty((n, 3)), np.empty((n, 3))
    pdiag = np.empty((n, nx)) if covariance else None
    nis = np.empty((n, 3)) if diagnostics else None
    nis_block, pdiag_block = np.empty((chunk, 3)), np.empty((chunk, nx))
    rs = settings_of(p)
    rob = robust_inputs(inp.t_s, inp.gyro_rad_s, inp.accel_m_s2, inp.mag_T, rs, p.g_m_s2)
    mag = rob.mag_T if rob.mag_T is not None else inp.mag_or_nan()
    dt = float(np.median(np.diff(inp.t_s[: min(n, 100_001)]))) if n > 1 else 1.0
    nis_prm, n_win = nis_monitor_setup(p, dt, 1 if nx == 7 else 3)
    x0, P0 = (ekf7_initial if nx == 7 else ekf9_initial)(p, rho2, rho3)
    from qtrhlog.estimate import ekf_fast, ekf_reference

    engine_module = ekf_reference if engine is Engine.REFERENCE else ekf_fast
    run = engine_module.ekf7_kernel if nx == 7 else engine_module.ekf9_kernel
    from qtrhlog.estimate.ekf_monitor import alarms_raised, new_monitor

    ring, mon = new_monitor(n_win, initial_noise_var(p, inp.accel_m_s2, dt))
    events = np.full((EKF_MAX_ALARMS, 2), -1, dtype=np.int64)
    x, P, r2, clock, no_stats = x0.copy(), P0.copy(), rho2.copy(), np.zeros(1), ekf_fast.NO_STATS
    rows, planes = np.empty((chunk, 6)), np.empty((5, chunk))
    t_s, gyro, acc = inp.t_s, rob.gyro_rad_s, inp.accel_m_s2
    div, skipped, smax = -1, 0, 0.0
    for a in range(0, n, chunk):
        b = min(n, a + chunk)
        rb = rows[: b - a]
        nb = nis_block[: b - a] if nis is None else nis[a:b]
        pb = pdiag_block[: b - a] if pdiag is None else pdiag[a:b]
        if b <= k0 or div >= 0:  # before the first valid sample, or after divergence: NaN
            rb[:] = np.nan
            bias[a:b] = pb[:] = nb[:] = np.nan
        else:
            d = run(
                t_s[a:b], gyro[a:b], acc[a:b], mag[a:b], prm, nis_prm,
                x, P, r2, clock, P0, k0 - a if k0 >= a else -1,
                ring, mon, events, a, rb, bias[a:b], pb, nb, no_stats,
            )  # fmt: skip
            if d >= 0:
                div = a + int(d)
        sm, bad = angle_planes_from_rows(rb, gyro[a:b], planes)
        euler_from_planes_into(planes, euler[a:b])
        smax = max(smax, sm)
        skipped += bad
    names = EKF7_STATE_NAMES if nx == 7 else EKF9_STATE_NAMES
    n_alarms = alarms_raised(mon)
    what = {1: "accelerometer", 2: "magnetometer", 3: "bias"}
    alarms = [(float(inp.t_s[k]), what[int(kind)]) for k, kind in events[: min(n_alarms, EKF_MAX_ALARMS)]]
    notes, at = ekf_notes(p, inp, div, alarms, n_alarms)
    notes.insert(0, f"engine: {engine.value}")
    at = note_rest_divergence(inp.t_s, euler, inp.accel_m_s2, rob.at_rest, notes, at)
    notes += robust_notes(rob, rs)
    if rs.rest_bias:  # the filter saw omega - b_rest: its bias is the state's plus the rest's
        bias += rob.bias_rad_s
    extras = {}
    if nis is not None:
        extras = {"nis_accel": nis[:, 0], "nis_mag": nis[:, 1], "nis_accel_monitor": nis[:, 2]}
    return wrap_estimate(
        f"ekf{nx}",
        inp,
        p,
        euler,
        notes,
        n_skipped=skipped,
        max_abs_sin_pitch=smax,
        gyro_bias_rad_s=bias,
        state_cov_diag=pdiag,
        state_names=names,
        diverged_at_s=at,
        inconsistent_at_s=tuple(t for t, _ in alarms),
        params_record=params_record(p) | dataclasses.asdict(rs),
        extras=extras,
    )


def run_ekf7(inp: EstimatorInputs, p: EkfParams, engine: Engine, **lean: bool) -> AttitudeEstimate:
    """The 7-state EKF (:func:`run_ekf`)."""
    return run_ekf(7, inp, p, engine, **lean)


def run_ekf9(inp: EstimatorInputs, p: EkfParams, engine: Engine, **lean: bool) -> AttitudeEstimate:
    """The 9-state EKF (:func:`run_ekf`)."""
    return run_ekf(9, inp, p, engine, **lean)


def run_ekf7_rts(inp: EstimatorInputs, p: Any, engine: Engine, **lean: bool) -> AttitudeEstimate:
    """ekf7 forward, then the RTS smoother backward (imported only when run)."""
    from qtrhlog.estimate.smoother import run_rts

    return run_rts(7, inp, p, engine, **lean)


def run_ekf9_rts(inp: EstimatorInputs, p: Any, engine: Engine, **lean: bool) -> AttitudeEstimate:
    """ekf9 forward, then the RTS smoother backward (imported only when run)."""
    from qtrhlog.estimate.smoother import run_rts

    return run_rts(9, inp, p, engine, **lean)
