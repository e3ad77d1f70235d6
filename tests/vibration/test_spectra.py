"""PSD scaling (Parseval), dominant frequency, sampling, rotor-indexed spectra and harmonic bands."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from qtrhlog.records import FlightLog, ImuStream
from qtrhlog.vibration import SpectrumConfig, analyse_vibration, sampling, spectra


def test_psd_of_sinusoid_plus_noise_frequency_and_parseval():
    """A sin(2 pi f0 t) + white noise sigma: the PSD peak is at f0 and the band around it integrates
    to A^2/2 (Parseval), the floor to 2 sigma^2 / fs, the whole PSD to A^2/2 + sigma^2.

    Tolerances. Frequency: with 1 Hz bins the log-parabola through a Hann peak is accurate to a few
    hundredths of a bin; 0.1 bin is asserted. Tone power: the band of +-5 bins holds all but ~1e-4 of
    a Hann-windowed tone (side lobes -31 dB falling 18 dB/octave); what scatters the estimate is the
    tone x noise cross term, relative std ~ 2 sqrt(P_noise,3 bins / P_tone / K) with K ~ 117
    averaged segments: 2 sqrt(1.5e-3 / 2 / 117) = 5e-3; the noise in the band is subtracted, and 5 std
    (2.5 %) is asserted. Floor: 400 bins x 117 segments averaged, std ~ 1/sqrt(400*117/2) = 0.7 %;
    5 % asserted. Total: the variance estimate of 60000 samples, dominated by the tone, within 2 %.
    """
    rng = np.random.default_rng(7)
    fs, dur, f0, amp, sigma = 1000.0, 60.0, 123.4, 2.0, 0.5
    t = np.arange(int(fs * dur)) / fs
    x = amp * np.sin(2 * np.pi * f0 * t) + rng.normal(0, sigma, t.size)
    xyz = np.stack([x, 0.5 * x, np.zeros_like(x)], axis=1)
    psd = spectra.welch_psd(xyz, xyz, fs, SpectrumConfig())
    f, p = psd.f_hz, psd.accel[:, 0]
    df = f[1] - f[0]
    i = int(np.argmax(p))
    assert abs(spectra._parabolic_peak(f, p, i) - f0) < 0.1 * df
    floor = 2 * sigma**2 / fs
    band = np.abs(f - f0) <= 5 * df
    tone = np.sum(p[band]) * df - floor * np.count_nonzero(band) * df
    assert tone == pytest.approx(amp**2 / 2, rel=0.025)
    away = (f > 20) & (np.abs(f - f0) > 20) & (f < 480)
    assert np.mean(p[away]) == pytest.approx(floor, rel=0.05)
    assert np.sum(p) * df == pytest.approx(amp**2 / 2 + sigma**2, rel=0.02)
    # the y axis is x / 2: a quarter of the power (same samples; float32 arithmetic, ~1e-7 relative)
    np.testing.assert_allclose(psd.accel[:, 1], p / 4, rtol=1e-5)


def test_dominant_frequency_per_axis_from_analysis(rng, synthetic_log):
    log = synthetic_log(rng, rotor_hz=lambda t: 87.0 + 0 * t, duration_s=10.0)
    rep = analyse_vibration(log)
    df = rep.psd.f_hz[1] - rep.psd.f_hz[0]
    np.testing.assert_allclose(rep.dominant.peak_hz, 87.0, atol=0.1 * df)
    # RMS above 5 Hz: tone A/sqrt(2) plus the noise above 5 Hz (sigma^2 * 495/500)
    expected = np.sqrt(np.array([2.0, 2.0, 4.0]) ** 2 / 2 + 0.2**2 * 495 / 500)
    np.testing.assert_allclose(rep.rms_accel_m_s2, expected, rtol=0.03)


def test_jittered_timestamps_are_resampled_and_keep_the_frequency(rng, synthetic_log):
    fs, f0 = 500.0, 71.0
    n = 5000
    t = np.arange(n) / fs + rng.uniform(-0.3, 0.3, n) / fs  # +-0.3 period jitter
    t_ns = np.rint(t * 1e9).astype(np.int64)
    x = np.sin(2 * np.pi * f0 * t)
    acc = np.stack([x, x, 9.81 + x], axis=1)
    _, _, info = sampling.uniform(t_ns, acc)
    assert info.resampled
    assert info.fs_hz == pytest.approx(fs, rel=1e-3)
    log = FlightLog(imu=ImuStream(t_ns, np.zeros((n, 3)), acc))
    rep = analyse_vibration(log)
    assert rep.dominant.peak_hz[0] == pytest.approx(f0, abs=0.5)
    assert any("resampled" in s for s in rep.notes)


def test_uniform_stream_is_used_as_is():
    t_ns = np.arange(1000, dtype=np.int64) * 1_000_000 + 5
    v = np.random.default_rng(0).normal(size=(1000, 3))
    t_u, v_u, info = sampling.uniform(t_ns, v)
    assert not info.resampled
    np.testing.assert_array_equal(v_u, v)
    assert info.fs_hz == pytest.approx(1000.0)


def test_rotor_indexed_spectrum_peaks_on_the_rotor_frequency(rng, synthetic_log):
    """Frames are binned by their mean rotor frequency; the tone follows the rotor, so each bin's
    peak lies on its centre within half a spectrogram bin (peak quantisation) plus half an index
    bin (frames anywhere inside the bin) plus the rotor's change within one frame."""
    ramp = lambda t: 40.0 + 50.0 * t / 60.0  # noqa: E731  40 -> 90 Hz in 60 s
    log = synthetic_log(rng, rotor_hz=ramp, duration_s=60.0)
    rep = analyse_vibration(log)
    ri = rep.rotor_indexed
    assert ri is not None and ri.index_kind == "rotor_speed" and ri.index_unit == "Hz"
    df = ri.f_hz[1] - ri.f_hz[0]
    w_bin = ri.index_centres[1] - ri.index_centres[0]
    frame_s = rep.spectrogram.nperseg / rep.sampling.fs_hz
    tol = df / 2 + w_bin / 2 + 50.0 / 60.0 * frame_s
    have = ri.counts > 0
    assert np.count_nonzero(have) >= 25
    for a in range(3):
        err = np.abs(ri.peak_f_hz[have, a] - ri.index_centres[have])
        assert np.max(err) <= tol
    assert rep.rotor_hz_p5_p50_p95[1] == pytest.approx(65.0, abs=1.0)


def test_harmonic_band_rms_recovers_tone_amplitude(rng, synthetic_log):
    """1x band RMS = A/sqrt(2). The band +-max(5 %, 1.5 bins) holds >= 98 % of a Hann-windowed
    tone's power wherever it falls between bins, so the RMS reads low by <= 1 %; white noise in the
    band adds sigma^2 * width / (fs/2) ~ 0.3 % of the power. 2x and 3x hold only noise."""
    log = synthetic_log(rng, rotor_hz=lambda t: 50.0 + 10.0 * np.sin(2 * np.pi * t / 20.0), duration_s=40.0)
    rep = analyse_vibration(log)
    h = rep.harmonic_rms_m_s2
    np.testing.assert_allclose(h["1x"], np.array([2.0, 2.0, 4.0]) / math.sqrt(2), rtol=0.02)
    assert np.all(h["2x"] < 0.1) and np.all(h["3x"] < 0.1)


def test_px4_like_commands_only_index_by_effort(rng, synthetic_log):
    log = synthetic_log(rng, rotor_speed_logged=False, rotor_hz=lambda t: 40.0 + t, duration_s=30.0)
    rep = analyse_vibration(log)
    assert rep.rotor_indexed is not None and rep.rotor_indexed.index_kind == "effort"
    assert rep.harmonic_rms_m_s2 is None
    assert any("no rotor speeds" in n for n in rep.notes)


def test_no_motor_stream_is_reported(rng, synthetic_log):
    rep = analyse_vibration(synthetic_log(rng, motors=False, duration_s=5.0))
    assert rep.rotor_indexed is None and rep.harmonic_rms_m_s2 is None
    assert any("no motor stream" in n for n in rep.notes)
    d = rep.to_dict()
    assert d["rotor_indexed"] is None and set(d["dominant"]["peak_hz"]) == {"x", "y", "z"}


def test_report_json_is_strict_with_nan_rotor_speeds(rng, synthetic_log):
    """A PX4-like log (rotor speeds NaN) serialises to strict JSON (no NaN tokens), arrays included."""
    import json

    rep = analyse_vibration(synthetic_log(rng, rotor_speed_logged=False, duration_s=4.0))
    psd = np.array(rep.psd.accel)
    psd[0, 0] = np.nan  # a non-finite value must become null
    rep = dataclasses.replace(rep, psd=dataclasses.replace(rep.psd, accel=psd))
    doc = json.loads(json.dumps(rep.to_dict(arrays=True), allow_nan=False))
    assert doc["arrays"]["psd_accel"][0][0] is None
    assert doc["harmonic_rms_m_s2"] is None and doc["rotor_indexed"]["index_kind"] == "effort"


def test_scaled_input_scales_the_psd_exactly_in_single_precision():
    """PSD is quadratic: x * 1e6 gives 1e12 x the density (power-of-ten scaling moves only the
    float32 rounding, ~1e-7 relative; 1e-5 asserted)."""
    rng = np.random.default_rng(11)
    x = rng.normal(0, 1.0, (4096, 3))
    a = spectra.welch_psd(x, x, 1000.0, SpectrumConfig())
    b = spectra.welch_psd(1e6 * x, 1e6 * x, 1000.0, SpectrumConfig())
    np.testing.assert_allclose(b.accel, 1e12 * a.accel, rtol=1e-5)
    assert np.all(np.isfinite(b.accel))


@pytest.mark.parametrize("big", [1e20, 3.5e38, 1e300])
def test_samples_too_large_for_a_spectrum_are_rejected_not_inf(big):
    """Above the bound of check_single_precision the float32 FFT would return inf (|FFT|^2 of 1e20
    x 1024 samples is 1e46 > 3.4e38; 3.5e38 overflows the cast itself): a clear error instead."""
    x = np.random.default_rng(1).normal(0, 1.0, (4096, 3))
    x[100, 1] = big
    from qtrhlog.errors import InvalidStreamError

    with pytest.raises(InvalidStreamError, match="too large"):
        spectra.welch_psd(x, x, 1000.0, SpectrumConfig())
    with pytest.raises(InvalidStreamError, match="too large"):
        spectra.spectrogram(x, x, 1000.0, SpectrumConfig())
    t_ns = (np.arange(x.shape[0]) * 1_000_000).astype(np.int64)
    log = FlightLog(imu=ImuStream(t_ns=t_ns, gyro_rad_s=x, accel_m_s2=x))
    with pytest.raises(InvalidStreamError, match="too large"):
        analyse_vibration(log)


def test_non_finite_samples_are_rejected_by_the_spectra():
    x = np.zeros((256, 3))
    x[5, 0] = np.inf
    from qtrhlog.errors import InvalidStreamError

    with pytest.raises(InvalidStreamError, match="NaN or infinite"):
        spectra.welch_psd(x, x, 1000.0, SpectrumConfig())
