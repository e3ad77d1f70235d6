"""Eq. 3.13 (corrected) against ``scipy.signal.cont2discrete`` and the continuous step response.

A ZOH discretisation is exact at the sampling instants for a step input (the input is constant
between samples), so the corrected model's step response must equal the continuous one at t = kT
to rounding; the printed C breaks that (it is a different numerator).
"""

from __future__ import annotations

import numpy as np
import pytest

from qtrhlog.control import discrete


@pytest.mark.parametrize(("T", "tau"), [(0.01, 0.1), (0.002, 0.05), (0.05, 0.2)])
def test_corrected_eq_3_13_equals_cont2discrete(T, tau):
    num_th, den_th = discrete.monic(*discrete.zoh_tf(T, tau, 3.7))
    num_sc, den_sc = discrete.scipy_zoh(T, tau, 3.7)
    np.testing.assert_allclose(den_th, den_sc, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(num_th, num_sc, rtol=1e-7, atol=1e-15)


def test_printed_C_differs_from_cont2discrete():
    num_pr, _ = discrete.monic(*discrete.zoh_tf(0.01, 0.1, 1.0, printed=True))
    num_sc, _ = discrete.scipy_zoh(0.01, 0.1, 1.0)
    assert abs(num_pr[2] - num_sc[2]) > 10 * abs(num_sc[2])
    np.testing.assert_allclose(num_pr[:2], num_sc[:2], rtol=1e-7)  # A and B are right


def test_denominator_is_the_double_integrator_and_lag():
    c = discrete.zoh_coefficients(0.01, 0.1)
    p = np.exp(-0.1)
    np.testing.assert_allclose(np.poly([1.0, 1.0, p]), [1.0, -c.D, -c.E, -c.F])


def test_corrected_step_matches_the_continuous_response_at_the_samples():
    s = discrete.compare_step(0.01, 0.1, 9.26, 1.0)
    scale = float(np.abs(s.continuous).max())
    assert s.max_err_corrected < 1e-9 * scale
    assert s.max_err_printed > 0.1 * scale
    # closed form of the continuous step: K (t²/2 − τ t + τ² (1 − e^{−t/τ}))
    t = s.t_s
    closed = 9.26 * (t**2 / 2 - 0.1 * t + 0.01 * (1 - np.exp(-t / 0.1)))
    np.testing.assert_allclose(s.continuous, closed, atol=1e-9 * scale)
