"""Robustness to real motion, shared by ``cf``, ``ekf7`` and ``ekf9``: rest detection with a gyro-bias
update at rest, and magnetic-disturbance rejection. Both are causal (sample ``k`` uses samples
``<= k`` only: the filters stay online) and depend on the sensor streams alone, never on a filter's
state, so they run as one compiled pass before a filter's kernel (the kernels' own loops are not
slowed) and mean the same thing for every filter.

Rest detection and bias at rest (after D. Laidig, T. Seel, "VQF: Highly accurate IMU orientation
estimation with bias estimation and magnetic disturbance rejection", Information Fusion 91:187-204,
2023, section 3.3 "rest detection"; read, not copied). Both the gyro and the accelerometer are
low-passed with a first-order filter of time constant ``rest_filter_s`` (backward Euler,
``y += dt/(tau + dt) (u - y)``, the form of :class:`.cf.CfParams`). A sample is *still* when

    |omega - omega_lp| < rest_gyro_rad_s,  |omega_lp,i| < rest_bias_clip_rad_s (each axis),
    |a - a_lp| < rest_accel_m_s2                                            (Laidig & Seel, eq. 26-27)

and the sensor is *at rest* once it has been still for ``rest_min_s``. While at rest the gyro bias
is the mean of the gyro over the still run so far (the least-squares estimate of a constant bias
under white noise, its variance ``sigma_w^2 / N``), a moving mean over the last
``REST_BIAS_MEMORY_S`` in a longer run; when the rest ends the estimate from 1-2 s before
(:data:`SNAP_S`) is held through the motion. The
filters integrate ``omega - b_rest``. The per-axis bound on ``omega_lp`` is VQF's ``biasClip``: a
slow constant rotation faster than it is not mistaken for a bias. The defaults are VQF's (2 deg/s,
2 deg/s, 0.5 m/s^2, 1.5 s, 0.5 s).

Magnetic disturbance (VQF section 3.4, simplified to what is attitude-independent). While at rest
during the first rest of the log, the field norm ``|m|`` and the dip angle ``delta = asin(-m.a /
(|m| |a|))`` (the angle of the field below the horizontal; ``a`` points up at rest) are averaged
into the reference (once ``REF_MIN_SAMPLES`` are in, later samples are judged before they
are averaged, so a magnet brought close during that rest is rejected, not learned; later rests
do not move the reference). A magnetometer sample is *disturbed* when

    | |m| / |m|_ref - 1 | > mag_norm_frac   or   | delta - delta_ref | > mag_dip_rad

(the dip is only tested while ``| |a| - g | < rest_accel_m_s2``, where ``a`` is a fair measure of
the vertical); a disturbed sample is replaced by NaN, which every filter treats as "no
magnetometer this step": yaw from the gyro only (the cf's heading row is predicted, ekf's
magnetometer rows are not fused). Before a reference exists nothing is rejected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from qtrhlog.errors import UsageError
from qtrhlog.estimate._rows import NJIT
from qtrhlog.kernels.jit import jit

#: defaults (VQF's, see module docstring): still thresholds, minimum rest, low-pass time constant
REST_GYRO_RAD_S = math.radians(2.0)
REST_ACCEL_M_S2 = 0.5
REST_MIN_S = 1.5
#: bound on each axis of the low-passed gyro for a still sample [rad/s] (VQF's biasClip, 2 deg/s)
REST_BIAS_CLIP_RAD_S = math.radians(2.0)
REST_FILTER_S = 0.5
#: the bias at rest is the mean over the still run, a moving mean over the last this many seconds
#: in a longer one (so a bias that drifts during a long rest is followed)
REST_BIAS_MEMORY_S = 10.0
#: the bias is snapshotted every SNAP_S at rest; when the rest ends the estimate falls back to the
#: snapshot before the last (1-2 s old), so a motion that starts slower than the thresholds does not
#: enter it (measured: on the simulated rig it had put 1e-3 rad/s into the bias, 0.2 deg of tilt)
SNAP_S = 1.0
#: magnetometer samples averaged into the reference before any sample is judged against it
REF_MIN_SAMPLES = 50
#: magnetic disturbance: relative norm and dip-angle tolerances (VQF's magNormTh 0.1, magDipTh 10 deg)
MAG_NORM_FRAC = 0.1
MAG_DIP_RAD = math.radians(10.0)


@dataclass(frozen=True)
class RobustSettings:
    """The shared mechanisms' settings (see module docstring); ``rest_bias`` / ``mag_reject`` off
    disable them."""

    rest_bias: bool = True
    rest_gyro_rad_s: float = REST_GYRO_RAD_S
    rest_bias_clip_rad_s: float = REST_BIAS_CLIP_RAD_S
    rest_accel_m_s2: float = REST_ACCEL_M_S2
    rest_min_s: float = REST_MIN_S
    rest_filter_s: float = REST_FILTER_S
    mag_reject: bool = True
    mag_norm_frac: float = MAG_NORM_FRAC
    mag_dip_rad: float = MAG_DIP_RAD

    def __post_init__(self) -> None:
        for name in (
            "rest_gyro_rad_s",
            "rest_bias_clip_rad_s",
            "rest_accel_m_s2",
            "rest_filter_s",
            "mag_norm_frac",
            "mag_dip_rad",
        ):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise UsageError(f"{name} must be > 0, got {v}")
        if not (self.rest_min_s >= 0 and math.isfinite(self.rest_min_s)):
            raise UsageError(f"rest_min_s must be >= 0, got {self.rest_min_s}")


@dataclass(frozen=True, eq=False)
class RobustInputs:
    """What :func:`robust_inputs` hands the filter: the bias-corrected gyro, the magnetometer with
    disturbed samples NaN, the rest bias per sample, and counts for the notes."""

    gyro_rad_s: NDArray[np.float64]
    mag_T: NDArray[np.float64] | None
    bias_rad_s: NDArray[np.float64]
    n_rest_periods: int
    rest_s: float
    n_mag_rejected: int
    first_mag_rejected_s: float
    mag_ref_norm_T: float
    mag_ref_dip_rad: float
    #: (n,) whether each sample is at rest (the periods counted in ``n_rest_periods``)
    at_rest: NDArray[np.bool_]


@jit(**NJIT)
def rest_mag_kernel(
    t_s: np.ndarray,
    gyro: np.ndarray,
    acc: np.ndarray,
    mag: np.ndarray,
    use_rest: bool,
    use_mag: bool,
    th_g: float,
    clip: float,
    th_a: float,
    min_s: float,
    tau_s: float,
    g: float,
    norm_frac: float,
    dip_rad: float,
    memory_s: float,
    bias_out: np.ndarray,
    mag_out: np.ndarray,
    info: np.ndarray,
    rest_out: np.ndarray,
) -> None:
    """One causal pass (module docstring). ``bias_out`` (n, 3): the rest bias per sample; ``mag_out``
    (n, 3): ``mag`` with disturbed samples NaN (ignored unless ``use_mag``). ``info``: rest periods,
    seconds at rest, rejected magnetometer samples, time of the first, reference norm and dip.
    ``rest_out`` (n,): whether each sample is at rest (a still run of ``min_s`` or longer)."""
    n = t_s.shape[0]
    glp = np.zeros(3)
    alp = np.zeros(3)
    b = np.zeros(3)
    gsum = np.zeros(3)
    nsum = 0
    still_since = np.nan
    started = False
    t_last = 0.0
    dt = 0.0
    at_rest = False
    n_rest = 0
    rest_s = 0.0
    ref_n = 0.0
    ref_d = 0.0
    ref_w = 0.0
    ref_locked = False
    n_rej = 0
    first_rej = np.nan
    snap0 = np.zeros(3)
    snap1 = np.zeros(3)
    t_snap = 0.0
    n_snap = 0
    for k in range(n):
        w0, w1, w2 = gyro[k, 0], gyro[k, 1], gyro[k, 2]
        a0, a1, a2 = acc[k, 0], acc[k, 1], acc[k, 2]
        ok = (
            math.isfinite(w0) and math.isfinite(w1) and math.isfinite(w2)
            and math.isfinite(a0) and math.isfinite(a1) and math.isfinite(a2)
        )  # fmt: skip
        if ok:
            if not started:
                glp[0], glp[1], glp[2] = w0, w1, w2
                alp[0], alp[1], alp[2] = a0, a1, a2
                started = True
                still_since = t_s[k]
            else:
                dt = t_s[k] - t_last
                c = dt / (tau_s + dt)
                glp[0] += c * (w0 - glp[0])
                glp[1] += c * (w1 - glp[1])
                glp[2] += c * (w2 - glp[2])
                alp[0] += c * (a0 - alp[0])
                alp[1] += c * (a1 - alp[1])
                alp[2] += c * (a2 - alp[2])
            t_last = t_s[k]
            dg = (w0 - glp[0]) ** 2 + (w1 - glp[1]) ** 2 + (w2 - glp[2]) ** 2
            da = (a0 - alp[0]) ** 2 + (a1 - alp[1]) ** 2 + (a2 - alp[2]) ** 2
            still = (
                dg < th_g * th_g and da < th_a * th_a
                and abs(glp[0]) < clip and abs(glp[1]) < clip and abs(glp[2]) < clip
            )  # fmt: skip
            if not still:
                still_since = np.nan
                if at_rest:
                    at_rest = False
                    if ref_w > 0.0:
                        ref_locked = True
                    if use_rest and n_snap >= 2:  # drop the last 1-2 s: motion starting slowly
                        b[0], b[1], b[2] = snap0[0], snap0[1], snap0[2]
                gsum[:] = 0.0
                nsum = 0
            else:
                if still_since != still_since:
                    still_since = t_s[k]
                nsum += 1  # running mean over the still run, a moving one after memory_s
                c = 1.0 / min(nsum, max(1.0, memory_s / dt)) if nsum > 1 else 1.0
                gsum[0] += c * (w0 - gsum[0])
                gsum[1] += c * (w1 - gsum[1])
                gsum[2] += c * (w2 - gsum[2])
                if t_s[k] - still_since >= min_s:
                    if not at_rest:
                        at_rest = True
                        n_rest += 1
                        n_snap = 0
                    if nsum > 1:
                        rest_s += dt
                    if use_rest:
                        b[0] = gsum[0]
                        b[1] = gsum[1]
                        b[2] = gsum[2]
                        if n_snap == 0 or t_s[k] - t_snap >= SNAP_S:
                            snap0[:] = snap1
                            snap1[:] = b
                            t_snap = t_s[k]
                            n_snap += 1
        bias_out[k, 0] = b[0]
        bias_out[k, 1] = b[1]
        bias_out[k, 2] = b[2]
        rest_out[k] = ok and at_rest
        if not use_mag:
            continue
        m0, m1, m2 = mag[k, 0], mag[k, 1], mag[k, 2]
        mag_out[k, 0], mag_out[k, 1], mag_out[k, 2] = m0, m1, m2
        if not (math.isfinite(m0) and math.isfinite(m1) and math.isfinite(m2)) or not ok:
            continue
        nm = math.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
        na = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        if not (nm > 0.0 and na > 0.0):
            continue
        s = -(m0 * a0 + m1 * a1 + m2 * a2) / (nm * na)
        dip = math.asin(min(1.0, max(-1.0, s)))
        bad = False
        if ref_w >= REF_MIN_SAMPLES:
            bad = abs(nm / ref_n - 1.0) > norm_frac
            if not bad and abs(na - g) < th_a:
                bad = abs(dip - ref_d) > dip_rad
        if not bad and at_rest and not ref_locked:  # learn the reference at the first rest
            ref_w += 1.0
            ref_n += (nm - ref_n) / ref_w
            ref_d += (dip - ref_d) / ref_w
        if bad:
            mag_out[k, 0] = np.nan
            mag_out[k, 1] = np.nan
            mag_out[k, 2] = np.nan
            if n_rej == 0:
                first_rej = t_s[k]
            n_rej += 1
    info[0] = n_rest
    info[1] = rest_s
    info[2] = n_rej
    info[3] = first_rej
    info[4] = ref_n if ref_w > 0.0 else np.nan
    info[5] = ref_d if ref_w > 0.0 else np.nan


def settings_of(p: object, on: bool = True) -> RobustSettings:
    """The :class:`RobustSettings` of a filter's parameters record ``p`` (its fields of the same
    names; ``rest_bias`` / ``mag_reject`` None there = ``on``)."""
    kw = {f: getattr(p, f) for f in RobustSettings.__dataclass_fields__}
    for f in ("rest_bias", "mag_reject"):
        if kw[f] is None:
            kw[f] = on
    return RobustSettings(**kw)


def robust_inputs(
    t_s: NDArray[np.float64],
    gyro_rad_s: NDArray[np.float64],
    accel_m_s2: NDArray[np.float64],
    mag_T: NDArray[np.float64] | None,
    s: RobustSettings,
    g_m_s2: float,
) -> RobustInputs:
    """:func:`rest_mag_kernel` over a log; the gyro with the rest bias removed (read-only arrays,
    like every kernel input)."""
    n = t_s.shape[0]
    bias = np.empty((n, 3))
    use_mag = mag_T is not None and s.mag_reject
    mag_in = mag_T if mag_T is not None else np.full((1, 3), np.nan)
    mag_out = np.empty((n, 3)) if use_mag else np.empty((1, 3))
    info = np.zeros(6)
    at_rest = np.zeros(n, dtype=np.bool_)
    rest_mag_kernel(
        t_s, gyro_rad_s, accel_m_s2, mag_in, s.rest_bias, use_mag,
        s.rest_gyro_rad_s, s.rest_bias_clip_rad_s, s.rest_accel_m_s2, s.rest_min_s, s.rest_filter_s,
        g_m_s2, s.mag_norm_frac, s.mag_dip_rad, REST_BIAS_MEMORY_S, bias, mag_out, info, at_rest,
    )  # fmt: skip
    gyro = np.ascontiguousarray(gyro_rad_s - bias) if s.rest_bias else gyro_rad_s
    mag = mag_out if use_mag else mag_T
    for a in (gyro, mag, bias, at_rest):
        if a is not None and a.flags.writeable:
            a.flags.writeable = False
    return RobustInputs(
        gyro_rad_s=gyro,
        mag_T=mag,
        bias_rad_s=bias,
        n_rest_periods=int(info[0]),
        rest_s=float(info[1]),
        n_mag_rejected=int(info[2]),
        first_mag_rejected_s=float(info[3]),
        mag_ref_norm_T=float(info[4]),
        mag_ref_dip_rad=float(info[5]),
        at_rest=at_rest,
    )


def robust_notes(r: RobustInputs, s: RobustSettings) -> list[str]:
    """The estimate's notes on what the shared mechanisms did (provenance)."""
    notes = []
    if s.rest_bias:
        notes.append(
            f"rest detection (Laidig & Seel 2023): {r.n_rest_periods} rest period(s), {r.rest_s:.1f} s at "
            "rest; gyro bias re-estimated at rest (mean over the rest) and held in motion"
        )
    if s.mag_reject and r.mag_T is not None:
        if not math.isfinite(r.mag_ref_norm_T):
            notes.append("magnetic disturbance rejection: no rest to learn the field from, nothing rejected")
        elif r.n_mag_rejected:
            notes.append(
                f"magnetic disturbance: {r.n_mag_rejected} magnetometer sample(s) rejected (field norm or "
                f"dip off the rest's {r.mag_ref_norm_T * 1e6:.1f} uT, {math.degrees(r.mag_ref_dip_rad):.1f} "
                f"deg), first at t = {r.first_mag_rejected_s:.3f} s; yaw from the gyro only there"
            )
    return notes
