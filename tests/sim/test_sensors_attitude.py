"""Magnetometer (eq. 4.4, field along Y per ERRATA), potentiometer rig (section 7.1) and thermopile
mechanism (section 4.1)."""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from qtrhlog.conventions import R_WB_from_euler
from qtrhlog.sim.sensors import (
    MagParams,
    PotentiometerParams,
    ThermopileParams,
    measure_mag,
    measure_potentiometers,
    measure_thermopile,
)

FS_HZ = 1000.0


def random_attitudes(rng, n):
    e = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-1.2, 1.2, n), rng.uniform(-np.pi, np.pi, n)])
    return e, R_WB_from_euler(e[:, 0], e[:, 1], e[:, 2])


def test_mag_is_rotated_field_along_world_y(rng):
    n = 200
    _, R = random_attitudes(rng, n)
    t = np.arange(n) / FS_HZ
    dip = 1.1
    p = MagParams(dip_rad=dip, noise_std_T=0.0, hard_iron_T=(1e-6, -2e-6, 0.5e-6))
    m_W = 50e-6 * np.array([0.0, math.cos(dip), -math.sin(dip)])
    mag = measure_mag(t, R, p, rng)
    np.testing.assert_allclose(mag, np.einsum("nji,j->ni", R, m_W) + p.hard_iron_T, atol=1e-18)
    # thesis form with a horizontal field: mag / |m| is the second row of R (eq. 4.6 corrected)
    flat = measure_mag(t, R, MagParams(noise_std_T=0.0), rng)
    np.testing.assert_allclose(flat / 50e-6, R[:, 1, :], atol=1e-12)
    # a level vehicle facing east (yaw 0) sees the field on its +y (left) axis
    level = measure_mag(t[:1], np.eye(3)[None], MagParams(noise_std_T=0.0), rng)
    np.testing.assert_allclose(level[0], [0.0, 50e-6, 0.0], atol=1e-18)


def test_mag_noise_sigma(rng):
    # n * 3 residuals / sigma^2 ~ chi^2(3n) (known zero mean); two-sided 1e-6 bound.
    n = 20_000
    R = np.broadcast_to(np.eye(3), (n, 3, 3))
    p = MagParams(noise_std_T=0.3e-6)
    e = measure_mag(np.arange(n) / FS_HZ, R, p, rng) - R[0].T @ p.field_W_T
    dof = e.size
    ratio = (e**2).mean() / p.noise_std_T**2
    assert stats.chi2.ppf(5e-7, dof) / dof < ratio < stats.chi2.isf(5e-7, dof) / dof


def test_potentiometer_quantisation_step(rng):
    # Noise-free slow ramp: every reading is a whole code, within half a code of the truth, and
    # consecutive distinct readings differ by exactly one code (lsb = span / 2^bits).
    p = PotentiometerParams(adc_bits=10, noise_std_rad=0.0)
    n = 20_000
    t = np.arange(n) / FS_HZ
    e = np.column_stack([np.linspace(-0.3, 0.3, n), np.linspace(0.2, -0.1, n), np.zeros(n)])
    out = measure_potentiometers(t, e, p, rng)
    assert np.all(np.isnan(out[:, 2]))
    lsb = p.lsb_rad
    np.testing.assert_allclose(lsb, (math.pi / 2) / 1024)
    codes = out[:, :2] / lsb
    np.testing.assert_allclose(codes, np.rint(codes), atol=1e-9)
    assert np.all(np.abs(out[:, :2] - e[:, :2]) <= lsb / 2 + 1e-15)
    for col in range(2):
        steps = np.diff(np.unique(out[:, col]))
        np.testing.assert_allclose(steps, lsb, rtol=1e-9)
    # outside the span the ADC sits at its end codes
    big = measure_potentiometers(t[:2], np.array([[1.0, -1.0, 0.0], [0.0, 0.0, 0.0]]), p, rng)
    np.testing.assert_allclose(big[0, :2], [511 * lsb, -512 * lsb])


def test_thermopile_lag_reaches_63_percent_at_its_time_constant(rng):
    # ZOH-exact first-order lag: a step at sample k0 gives 1 - exp(-m dt / tau) at sample k0 + m,
    # so exactly 1 - 1/e = 63.2 % at t = tau (tau a whole number of samples here).
    tau = 0.05
    p = ThermopileParams(time_constant_s=tau, noise_std_rad=0.0)
    n = 3000
    t = np.arange(n) / FS_HZ
    step = np.where(t >= 1.0, 1.0, 0.0)
    e = np.column_stack([0.2 * step, -0.1 * step, np.zeros(n)])
    out = measure_thermopile(t, e, p, rng)
    assert np.all(np.isnan(out[:, 2]))
    k0 = int(round(1.0 * FS_HZ))
    m = int(round(tau * FS_HZ))
    np.testing.assert_allclose(
        out[k0 + m, :2], [0.2 * (1 - math.exp(-1)), -0.1 * (1 - math.exp(-1))], rtol=1e-12
    )
    np.testing.assert_allclose(out[: k0 + 1, :2], 0.0, atol=1e-15)
    np.testing.assert_allclose(out[-1, :2], [0.2, -0.1], rtol=1e-12)  # settled after 40 tau


def test_thermopile_starts_settled_and_adds_noise(rng):
    # Constant attitude: the lag starts settled (no start-up transient); the residual is the
    # read-out noise, chi^2(2n) bound on its variance.
    p = ThermopileParams()
    n = 20_000
    e = np.tile([0.3, -0.2, 1.0], (n, 1))
    out = measure_thermopile(np.arange(n) / FS_HZ, e, p, rng)
    r = out[:, :2] - e[:, :2]
    dof = r.size
    ratio = (r**2).mean() / p.noise_std_rad**2
    assert stats.chi2.ppf(5e-7, dof) / dof < ratio < stats.chi2.isf(5e-7, dof) / dof
