"""The offline smoother ``ekf7-rts``: RTS backward over the ekf7 forward pass, bounded memory,
consistency, and the pseudo-reference it provides."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from _synth import Motion, synth

from qtrhlog.errors import UsageError
from qtrhlog.estimate import run_estimator
from qtrhlog.estimate.smoother import RtsParams, pseudo_reference
from qtrhlog.records.scoring import PSEUDO_REFERENCE_LABEL

DATASETS = Path(__file__).resolve().parents[2] / "datasets"


def _noisy(rng: np.random.Generator, n: int = 6000):
    """250 Hz, 24 s, tilt swinging 0.2/0.15 rad, a gyro bias and accelerometer noise 0.5 m/s^2
    per sample: the filter's tilt lags and is noisy, which the future can correct."""
    return synth(
        n,
        0.004,
        Motion(),
        rng=rng,
        gyro_noise=0.003,
        acc_noise=0.5,
        mag_noise=1e-7,
        bias=(0.01, -0.02, 0.005),
    )


def _tilt_rms(euler: np.ndarray, truth: np.ndarray, k0: int) -> float:
    return float(np.sqrt(np.mean((euler[k0:, :2] - truth[k0:, :2]) ** 2)))


def test_smoother_beats_its_filter_and_ends_on_it(rng: np.random.Generator) -> None:
    """RTS: the smoothed tilt error is well below the filtered one over the run (measured ratio
    ~0.4 here; asserted < 0.7, a margin for the noise draw), and at the last sample the smoothed
    state *is* the filtered one (the recursion starts there: x_n^s = x_n^+), to rounding."""
    s = _noisy(rng)
    f = run_estimator("ekf7", s.inputs())
    sm = run_estimator("ekf7-rts", s.inputs())
    assert sm.diverged_at_s is None and f.diverged_at_s is None
    e_f, e_s = _tilt_rms(f.euler_rad, s.euler_true, 500), _tilt_rms(sm.euler_rad, s.euler_true, 500)
    assert e_s < 0.7 * e_f, (e_s, e_f)
    np.testing.assert_allclose(sm.euler_rad[-1, :2], f.euler_rad[-1, :2], atol=1e-9)
    np.testing.assert_allclose(sm.gyro_bias_rad_s[-1], f.gyro_bias_rad_s[-1], atol=1e-12)
    # the smoothed covariance is never larger than the filtered one (P^s <= P^+): diagonal, with
    # a relative rounding margin
    assert np.all(sm.state_cov_diag <= f.state_cov_diag * (1 + 1e-9) + 1e-18)
    assert np.any(sm.state_cov_diag[:-1] < 0.9 * f.state_cov_diag[:-1])


def test_block_size_does_not_change_the_result(rng: np.random.Generator) -> None:
    """The backward pass re-runs each block from its checkpoint: the same floats as one block
    over the whole log (a block of 97 samples: boundaries everywhere, one not a divisor of n)."""
    s = _noisy(rng, 3000)
    a = run_estimator("ekf7-rts", s.inputs(), {"block_samples": 97})
    b = run_estimator("ekf7-rts", s.inputs(), {"block_samples": 10_000})
    np.testing.assert_allclose(a.euler_rad, b.euler_rad, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.state_cov_diag, b.state_cov_diag, rtol=1e-12, atol=0)


def test_invalid_gyro_samples_carry_the_smoothed_state(rng: np.random.Generator) -> None:
    """A sample whose gyro is not finite is skipped by the filter (state held); the smoother holds
    the smoothed state likewise (C = I): the skipped samples equal the last valid one before them,
    whose state the next step propagates, and the run goes on."""
    s = _noisy(rng, 3000)
    gyro = s.gyro.copy()
    gyro[1500:1503] = np.nan
    s2 = dataclasses.replace(s, gyro=gyro)
    sm = run_estimator("ekf7-rts", s2.inputs())
    assert np.all(np.isfinite(sm.euler_rad[50:]))
    np.testing.assert_array_equal(sm.euler_rad[1500:1503], np.repeat(sm.euler_rad[1499:1500], 3, axis=0))
    assert not np.array_equal(sm.euler_rad[1503], sm.euler_rad[1499])
    assert any("non-finite gyro" in n for n in sm.notes)


def test_fatal_divergence_stops_the_smoother_there(rng: np.random.Generator) -> None:
    """A trace bound below the initial covariance's makes the filter stop at its first step; the
    smoother reports it the same way and outputs NaN from there."""
    s = _noisy(rng, 1000)
    sm = run_estimator("ekf7-rts", s.inputs(), {"max_cov_trace": 1e-6})
    f = run_estimator("ekf7", s.inputs(), {"max_cov_trace": 1e-6})
    assert sm.diverged_at_s == f.diverged_at_s is not None
    assert np.all(np.isnan(sm.euler_rad[-10:]))


def test_smoother_params() -> None:
    with pytest.raises(UsageError):
        RtsParams(block_samples=0)
    with pytest.raises(UsageError):
        run_estimator("ekf7-rts", synth(200, 0.004).inputs(), engine="reference")


def test_pseudo_reference_is_labelled_and_its_sigma_covers_the_error(rng: np.random.Generator) -> None:
    """The pseudo-reference says what it is and carries the smoothed tilt sigma; on the synthetic
    run the tilt error against truth lies within 3 sigma in >= 95 % of the samples (a consistent
    Gaussian: 98.9 % for the 2-dof tilt; the margin for the filter's linearisation)."""
    s = _noisy(rng)
    ref = pseudo_reference(s.inputs())
    assert ref.label == PSEUDO_REFERENCE_LABEL and "pseudo-reference" in ref.attitude.source
    sig = ref.tilt_sigma_rad[500:]
    assert np.all(np.isfinite(sig)) and np.all(sig > 0)
    err = np.hypot(*(ref.attitude.euler_rad[500:, :2] - s.euler_true[500:, :2]).T)
    assert np.mean(err <= 3 * sig) >= 0.95
    assert 0 < ref.median_tilt_sigma_deg() < 5


#: mean NEES of the smoother on the bundled simulations, measured (see the test)
RTS_NEES = {"sim-hover": 1.30, "sim-rig": 28.1}


@pytest.mark.parametrize("dataset", list(RTS_NEES))
def test_smoother_consistency_on_the_simulated_logs(dataset: str) -> None:
    """NEES against truth (diagonal, 7 dof: r21, r31..r33, bias; the filters' test is in
    test_rate_independence / test_noise_params). Parameters from the sensor's noise: the flight
    (sim-hover) with :func:`consistent_ekf_params` (R from the in-motion accelerometer), the rig
    with the static noise floor. Measured: hover 1.30 (below chi2(7)'s lower per-step bound 1.69:
    under-confident -- the white-equivalent of narrow-band rotor vibration overstates what a
    seconds-long smoother sees), rig 28.1 (above 16.0: over-confident -- the smoother's tilt
    sigma, 0.015 deg, is below the ~2.3 ms the IMU's low-pass and averaging delay it behind truth,
    which the model does not have; the filter is at 14.7 there). Pinned at 10 % so a change shows."""
    from qtrhlog.calibrate import resolve_calibration
    from qtrhlog.estimate.ekf_params import ekf_params_from_calibration
    from qtrhlog.estimate.noise_params import consistent_ekf_params
    from qtrhlog.evaluate.consistency import nees
    from qtrhlog.io import read_log

    path = DATASETS / f"{dataset}.mcap"
    if not path.exists():
        pytest.skip("bundled dataset absent")
    r = resolve_calibration(read_log(path), "auto")
    assert r.calibration is not None
    dt = float(np.median(np.diff(r.log.imu.t_ns))) / 1e9
    if dataset == "sim-hover":
        p = consistent_ekf_params(r.calibration, r.log.imu.accel_m_s2, dt)
    else:
        p = ekf_params_from_calibration(r.calibration, dt)
    est = run_estimator("ekf7-rts", r.log, RtsParams(**dataclasses.asdict(p)))
    res = nees(est, r.log)
    assert res is not None and res.dof == 7
    assert res.mean_nees == pytest.approx(RTS_NEES[dataset], rel=0.1)
    assert est.diverged_at_s is None


def test_memory_beyond_the_filter_is_one_block_and_the_sigma(rng: np.random.Generator) -> None:
    """Bounded memory: what the smoother allocates beyond its filter (traced peaks, covariance off)
    is its block buffers -- ``B (2 nx + 3 nx^2 + ...)`` doubles, 6.8 MB at B = 4096 for ekf7 -- plus
    per sample the tilt sigma (8 B) and ~1 B of checkpoints (the filter state and its monitor's
    window, ~4.5 kB, every 4096 samples). Asserted at two lengths (1 kHz, 60 s and 240 s): the extra
    grows by <= 12 B per sample, and stays under 8 MB + 12 B per sample."""
    import tracemalloc

    extra = {}
    run_estimator("ekf7-rts", synth(2000, 0.001).inputs())  # compile / load outside the tracing
    for n in (60_000, 240_000):
        s = synth(n, 0.001, Motion(), rng=rng, gyro_noise=0.003, acc_noise=0.3, mag_noise=1e-7)
        inp = s.inputs()
        peaks = {}
        for name in ("ekf7", "ekf7-rts"):
            tracemalloc.start()
            est = run_estimator(name, inp, covariance=False)
            peaks[name] = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
            del est
        extra[n] = peaks["ekf7-rts"] - peaks["ekf7"]
        assert extra[n] <= 8e6 + 12 * n, (n, extra[n])
    assert (extra[240_000] - extra[60_000]) / 180_000 <= 12.0, extra


def test_pseudo_reference_without_a_magnetometer_has_no_heading(rng: np.random.Generator) -> None:
    """No magnetometer: the smoother's yaw is the gyro's integral, so the pseudo-reference leaves
    it NaN and says so (``heading`` False); the tilt is kept."""
    s = _noisy(rng)
    bare = pseudo_reference(dataclasses.replace(s.inputs(), mag_T=None))
    assert bare.heading is False and np.isnan(bare.attitude.euler_rad[:, 2]).all()
    assert np.isfinite(bare.attitude.euler_rad[500:, :2]).all()
    with_mag = pseudo_reference(s.inputs())
    assert with_mag.heading is True and np.isfinite(with_mag.attitude.euler_rad[500:, 2]).all()
    spread = with_mag.tilt_sigma_spread_deg()
    assert spread is not None and spread["median"] == with_mag.median_tilt_sigma_deg() <= spread["p95"]
