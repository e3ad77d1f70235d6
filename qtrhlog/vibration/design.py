"""Design the three-axis absorber mount of section 4.5 on a log's spectra, and predict its effect.

Per body axis (each absorber tuned on its own axis's spectrum, section 4.5):

* target frequency: the axis's dominant accelerometer frequency (Welch PSD peak above ``f_min_hz``),
  or a frequency given by the user;
* :attr:`~qtrhlog.models.absorber.TuningMethod.NOTCH`: ``k2/m2 = w^2`` at the target (section 2.5),
  the pad at a third of the target (isolation starts at sqrt(2) times the pad frequency);
  :attr:`~qtrhlog.models.absorber.TuningMethod.DEN_HARTOG`: the absorber takes Den Hartog's optimum
  tuning and damping for the chassis-on-pad resonance (it flattens that resonance, which the
  spool-up and any broadband excitation pass through), while the pad isolates above it;
* absorber damping: given, or ``auto`` -- the damping ratio in [0, 0.3] that minimises the
  predicted RMS over the log's spectrum (a tuned absorber helps only near its frequency; damping
  trades notch depth for width, and the best trade depends on how much the rotor speed wanders).

Baseline. The prediction is relative to the log as recorded (the IMU as it was mounted then, taken
as rigid on the frame): the mount is put in series with whatever produced the log.

Predicted attenuation (RMS amplitude ratio mounted / as logged, vibration above ``f_min_hz``):

* ``spectral``: ``sqrt(sum PSD(f) |T(f)|^2 / sum PSD(f))`` over the whole-log Welch PSD;
* ``tracked``: ``sqrt(sum_k P_k |T(f_k)|^2 / sum_k P_k)`` over the spectrogram frames, with ``f_k``
  each frame's dominant frequency and ``P_k`` its band power -- the attenuation that survives over
  the spread of rotor speeds actually seen in the log.

Chassis mass. Without one the mount is designed for a 1 kg chassis and only ratios mean anything
(``k2/m2``, ``m2/m1``, ``k1/m1``); all masses, stiffnesses and damping coefficients scale with the
real chassis mass.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize_scalar

from qtrhlog.conventions import AXES
from qtrhlog.errors import UsageError
from qtrhlog.models.absorber import (
    AbsorberParams,
    ThreeAxisAbsorber,
    TuningMethod,
    three_axis,
    transmissibility_base,
)
from qtrhlog.records.vibration import AbsorberDesign, AxisDesign, VibrationReport

DEFAULT_MASS_RATIO = 0.1
DEFAULT_PAD_ZETA = 0.1
MAX_AUTO_ZETA = 0.3
#: Auto targets are kept below this fraction of Nyquist (the bilinear pre-warp needs f < fs/2).
MAX_TARGET_NYQUIST = 0.95


def _ratio(weights: NDArray[np.float64], t_abs: NDArray[np.float64]) -> float:
    tot = float(np.sum(weights))
    if not tot > 0:
        return float("nan")
    return math.sqrt(float(np.sum(weights * t_abs**2)) / tot)


def predicted_ratios(report: VibrationReport, p: AbsorberParams, axis: int) -> tuple[float, float]:
    """``(spectral, tracked)`` RMS ratios of one axis's mount over the log (module docstring)."""
    f = report.psd.f_hz
    m = f >= report.dominant.f_min_hz
    spec = _ratio(report.psd.accel[m, axis], np.abs(transmissibility_base(p, f[m])))
    fk = report.dominant.frame_peak_hz[:, axis]
    pk = report.dominant.frame_power[:, axis]
    tracked = _ratio(pk, np.abs(transmissibility_base(p, fk)))
    return spec, tracked


def _with_zeta(p: AbsorberParams, zeta: float) -> AbsorberParams:
    c2 = 2.0 * zeta * math.sqrt(p.k2_N_m * p.m2_kg)
    return AbsorberParams(p.m1_kg, p.k1_N_m, p.c1_N_s_m, p.m2_kg, p.k2_N_m, c2)


def design_absorber(
    report: VibrationReport,
    *,
    mass_ratio: float = DEFAULT_MASS_RATIO,
    freq_hz: float | None = None,
    damping: float | None = None,
    chassis_kg: float | None = None,
    method: TuningMethod = TuningMethod.NOTCH,
    pad_f_hz: float | None = None,
    pad_zeta: float = DEFAULT_PAD_ZETA,
) -> AbsorberDesign:
    """Three absorbers, one per body axis, designed on ``report``'s spectra (module docstring).

    ``freq_hz`` None = per-axis dominant frequency; ``damping`` None = auto (NOTCH only; Den Hartog
    fixes its own damping).
    """
    method = TuningMethod(method)
    if not (math.isfinite(mass_ratio) and 0 < mass_ratio <= 1):
        raise UsageError(f"mass ratio must be in (0, 1], got {mass_ratio}")
    if damping is not None and not (math.isfinite(damping) and damping >= 0):
        raise UsageError(f"damping ratio must be >= 0, got {damping}")
    if chassis_kg is not None and not (math.isfinite(chassis_kg) and chassis_kg > 0):
        raise UsageError(f"chassis mass must be > 0 kg, got {chassis_kg}")
    fs = report.sampling.fs_hz
    nyq = fs / 2.0
    notes: list[str] = []
    if freq_hz is None:
        targets = np.array(report.dominant.peak_hz, dtype=np.float64)
        if np.any(targets > MAX_TARGET_NYQUIST * nyq):
            notes.append(
                f"dominant peak(s) near Nyquist ({nyq:.6g} Hz) capped at {MAX_TARGET_NYQUIST:g} of it"
            )
            targets = np.minimum(targets, MAX_TARGET_NYQUIST * nyq)
    else:
        if not (math.isfinite(freq_hz) and 0 < freq_hz < nyq):
            raise UsageError(f"--freq must be in (0, {nyq:.6g}) Hz (below Nyquist), got {freq_hz}")
        targets = np.full(3, float(freq_hz))
    m_chassis = 1.0 if chassis_kg is None else float(chassis_kg)
    if method is TuningMethod.DEN_HARTOG:
        pads = np.full(3, pad_f_hz) if pad_f_hz is not None else targets / 3.0
        mount = three_axis(m_chassis, pads, mass_ratio, pad_f_hz=pads, pad_zeta=pad_zeta, method=method)
        damping_label = "den-hartog"
        if damping is not None:
            notes.append("--damping ignored: Den Hartog's optimum fixes the absorber damping")
        notes.append("den-hartog: absorbers tuned to the chassis-on-pad resonance (pad at target/3)")
    else:
        z0 = 0.0 if damping is None else float(damping)
        mount = three_axis(
            m_chassis,
            targets,
            mass_ratio,
            pad_f_hz=pad_f_hz,
            pad_zeta=pad_zeta,
            absorber_zeta=z0,
            method=method,
        )
        damping_label = "auto" if damping is None else f"{damping:g}"
        if damping is None:
            axes_p = []
            for i, p in enumerate(mount.axes()):
                res = minimize_scalar(
                    lambda z, p=p, i=i: predicted_ratios(report, _with_zeta(p, z), i)[0],
                    bounds=(0.0, MAX_AUTO_ZETA),
                    method="bounded",
                    options={"xatol": 1e-4},
                )
                z_best = float(res.x)
                # the bounded search never evaluates the end point 0 exactly: compare with it
                if predicted_ratios(report, p, i)[0] <= predicted_ratios(report, _with_zeta(p, z_best), i)[0]:
                    z_best = 0.0
                axes_p.append(_with_zeta(p, z_best))
            mount = ThreeAxisAbsorber(*axes_p)
    f = report.psd.f_hz
    t_m = np.stack([np.abs(transmissibility_base(p, f)) for p in mount.axes()], axis=1)
    t_p = np.stack([np.abs(transmissibility_base(p.pad_only(), f)) for p in mount.axes()], axis=1)
    per_axis = {}
    for i, (a, p) in enumerate(zip(AXES, mount.axes(), strict=True)):
        spec_r, trk_r = predicted_ratios(report, p, i)
        spec_p, trk_p = predicted_ratios(report, p.pad_only(), i)
        target = float(targets[i])
        per_axis[a] = AxisDesign(
            target, float(abs(transmissibility_base(p, target))), spec_r, spec_p, trk_r, trk_p
        )
    if chassis_kg is None:
        notes.append("no chassis mass given: designed per kg of chassis; only the ratios are meaningful")
    return AbsorberDesign(
        mount=mount,
        chassis_kg=chassis_kg,
        mass_ratio=mass_ratio,
        method=method.value,
        damping=damping_label,
        axes=per_axis,
        f_hz=f,
        transmissibility=t_m,
        transmissibility_pad_only=t_p,
        notes=tuple(notes),
        psd_accel=report.psd.accel,
        spread_hz=np.stack([report.dominant.p5_hz, report.dominant.p95_hz], axis=1),
    )
