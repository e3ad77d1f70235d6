"""Absorber design on a log's spectrum and the offline what-if against the model's prediction."""

from __future__ import annotations

import json

import numpy as np
import pytest

from qtrhlog.models.absorber import TuningMethod, den_hartog, transmissibility_base
from qtrhlog.vibration import analyse_vibration, compare, design_absorber, predict_mounted_log


def test_design_tunes_each_axis_on_its_dominant_frequency(rng, synthetic_log):
    log = synthetic_log(rng, rotor_hz=lambda t: 75.0 + 0 * t, duration_s=10.0)
    rep = analyse_vibration(log)
    d = design_absorber(rep, mass_ratio=0.1, chassis_kg=0.05)
    for i, p in enumerate(d.mount.axes()):
        assert p.absorber_f_hz == pytest.approx(rep.dominant.peak_hz[i], rel=1e-9)
        assert p.k2_N_m / p.m2_kg == pytest.approx((2 * np.pi * rep.dominant.peak_hz[i]) ** 2, rel=1e-9)
        assert p.m2_kg == pytest.approx(0.005)
    # a steady tone: the best damping is small (a deep notch; the broadband noise, which no notch
    # removes, lets a little damping win), and the notch beats the pad alone (|T_pad(3 f_n)| = 0.125)
    assert d.damping == "auto"
    for p in d.mount.axes():
        assert p.absorber_zeta < 0.01
    for a in "xyz":
        ax = d.axes[a]
        assert ax.ratio_spectral < ax.ratio_spectral_pad_only
        assert ax.ratio_at_target < 0.05
    js = json.loads(json.dumps(d.to_dict(arrays=True), allow_nan=False))
    assert set(js["axes"]) == {"x", "y", "z"} and "k2_N_m" in js["axes"]["z"]


def test_design_without_chassis_mass_gives_ratios_only(rng, synthetic_log):
    rep = analyse_vibration(synthetic_log(rng, duration_s=5.0))
    d = design_absorber(rep, freq_hz=60.0, damping=0.02)
    js = d.to_dict()
    assert js["chassis_kg"] is None and "k2_N_m" not in js["axes"]["x"]
    assert js["axes"]["x"]["k2_over_m2_rad2_s2"] == pytest.approx((2 * np.pi * 60.0) ** 2)
    assert d.mount.x.absorber_zeta == pytest.approx(0.02)


def test_den_hartog_design_tunes_to_pad_resonance(rng, synthetic_log):
    rep = analyse_vibration(synthetic_log(rng, duration_s=5.0))
    mu = 0.1
    d = design_absorber(rep, mass_ratio=mu, method=TuningMethod.DEN_HARTOG)
    for p in d.mount.axes():
        fr, _ = den_hartog(p.mass_ratio)
        assert p.absorber_f_hz == pytest.approx(fr * p.pad_f_hz, rel=1e-9)


def test_whatif_attenuates_by_the_predicted_factor(rng, synthetic_log):
    """A steady tone at f through the mount: the predicted RMS above 5 Hz is the tone times |T(f)|
    plus the noise through |T|; the what-if (time-domain filter) must agree with the spectral
    prediction. Both use the same PSD estimator, so they agree to the estimator's leakage and the
    filter's start-up (the mount starts from steady state for the first sample, which is not the
    steady state of the tone: a transient decaying at the pad's zeta*w_n ~ 13 1/s, 0.2 s of 20 s):
    10 % of the (small) mounted RMS is asserted."""
    log = synthetic_log(rng, rotor_hz=lambda t: 90.0 + 0 * t, duration_s=20.0, noise_m_s2=0.05)
    rep = analyse_vibration(log)
    d = design_absorber(rep, mass_ratio=0.1, damping=0.05, chassis_kg=0.04)
    mounted = predict_mounted_log(log, d)
    assert "absorber_whatif" in mounted.metadata
    assert any("what-if" in w for w in mounted.warnings)
    np.testing.assert_array_equal(mounted.imu.t_ns, log.imu.t_ns)
    rep2 = analyse_vibration(mounted)
    w = compare(rep, rep2)
    predicted = rep.rms_accel_m_s2 * np.array([d.axes[a].ratio_spectral for a in "xyz"])
    np.testing.assert_allclose(w.rms_accel_after_m_s2, predicted, rtol=0.1)
    assert np.all(w.rms_accel_after_m_s2 < 0.2 * w.rms_accel_before_m_s2)
    # gravity (DC) is kept: mean z specific force unchanged
    assert np.mean(mounted.imu.accel_m_s2[:, 2]) == pytest.approx(np.mean(log.imu.accel_m_s2[:, 2]), abs=1e-3)
    # the tone itself is attenuated by |T(f)| of the z axis
    tz = abs(complex(transmissibility_base(d.mount.z, rep.dominant.peak_hz[2])))
    assert d.axes["z"].ratio_at_target == pytest.approx(tz)
    assert w.vibe_after_m_s2 < w.vibe_before_m_s2


def test_whatif_on_jittered_log_with_nan_keeps_timestamps_and_gaps(rng):
    """Jittered clock (+-0.3 period) and a few NaN samples: the what-if resamples, filters and
    interpolates back; timestamps are the input's, NaN rows stay NaN, and a 100 Hz tone is
    attenuated by |T(100 Hz)| of the mount times the loss of the two linear interpolations: each
    costs at most sinc^2(f/fs) in amplitude (offsets spread over a whole period), so the ratio to
    |T| lies in [sinc(0.1)^4, 1] = [0.936, 1], up to 1 % of estimation scatter."""
    from qtrhlog.models.absorber import three_axis
    from qtrhlog.records import FlightLog, ImuStream

    fs, f0, n = 1000.0, 100.0, 20000
    t = (np.arange(n) + rng.uniform(-0.3, 0.3, n)) / fs
    t_ns = np.rint(t * 1e9).astype(np.int64)
    tone = 3.0 * np.sin(2 * np.pi * f0 * t)
    acc = np.stack([tone, tone, 9.81 + tone], axis=1)
    acc[500:503] = np.nan
    log = FlightLog(imu=ImuStream(t_ns, np.zeros((n, 3)), acc))
    mount = three_axis(0.05, [100.0, 100.0, 100.0], 0.1, absorber_zeta=0.05)
    out = predict_mounted_log(log, mount)
    np.testing.assert_array_equal(out.imu.t_ns, t_ns)
    assert np.all(np.isnan(out.imu.accel_m_s2[500:503])) and np.isfinite(out.imu.accel_m_s2[600:]).all()
    tail = slice(n // 2, n)
    amp = np.std(out.imu.accel_m_s2[tail, 0]) * np.sqrt(2)
    expected = 3.0 * abs(complex(transmissibility_base(mount.x, f0)))
    assert np.sinc(f0 / fs) ** 4 - 0.01 <= amp / expected <= 1.01
    assert np.mean(out.imu.accel_m_s2[tail, 2]) == pytest.approx(9.81, abs=0.01)
