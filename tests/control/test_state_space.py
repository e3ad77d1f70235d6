"""Eqs. 5.24 and 5.38 against hand-derived characteristic polynomials; the d_l interval against
Routh-Hurwitz.

Eq. 5.24 with Ω_r ≠ 0: eliminating φ = φ̇/s and θ = θ̇/s from the roll and pitch rows gives
``P_r(s) P_p(s) + (J Ω_r)² s² / (Ix Iy) = 0`` with ``P_a = s² + (Kd_a/I_a) s + Kp_a/I_a``; yaw is
``P_y(s) = 0`` on its own. Eq. 5.38: ``s⁴ + (Kdr/Iy) s³ + (Kpr/Iy) s² + (g d_l/Iy) s + g Kpx'/Iy``.
"""

from __future__ import annotations

import numpy as np
import pytest

from qtrhlog.control import state_space as ss


def _p(kp, kd, inertia):
    return np.array([1.0, kd / inertia, kp / inertia])


def test_eq_5_24_without_rotor_speed_is_three_second_order_blocks():
    Ix, Iy, Iz = 0.0324, 0.036, 0.0576
    ev = ss.eigenvalues(ss.eq5_24_matrix(Ix, Iy, Iz, kp=(2.0, 3.0, 4.0), kd=(1.0, 0.5, 0.25)))
    expected = np.concatenate(
        [np.roots(_p(2.0, 1.0, Ix)), np.roots(_p(3.0, 0.5, Iy)), np.roots(_p(4.0, 0.25, Iz))]
    )
    np.testing.assert_allclose(np.sort_complex(ev), np.sort_complex(expected), rtol=1e-9)


def test_eq_5_24_gyroscopic_coupling_matches_the_hand_derived_polynomial():
    Ix, Iy, Iz, J, Om = 0.03, 0.04, 0.06, 0.01, 50.0
    A = ss.eq5_24_matrix(Ix, Iy, Iz, J=J, omega_r=Om, kp=(1.0, 2.0, 1.0), kd=(0.5, 0.3, 1.0))
    rp = np.polymul(_p(1.0, 0.5, Ix), _p(2.0, 0.3, Iy))
    rp = np.polyadd(rp, [0.0, 0.0, (J * Om) ** 2 / (Ix * Iy), 0.0, 0.0])
    expected = np.polymul(rp, _p(1.0, 1.0, Iz))
    np.testing.assert_allclose(np.poly(np.linalg.eigvals(A)), expected, rtol=1e-8)


@pytest.mark.parametrize("g", [9.81, 10.0])
def test_eq_5_38_characteristic_polynomial(g):
    A = ss.eq5_38_matrix(1.5, 0.7, 10.0, 8.0, 1.0, g)
    np.testing.assert_allclose(
        np.poly(np.linalg.eigvals(A)), ss.eq5_38_char_poly(1.5, 0.7, 10.0, 8.0, 1.0, g)
    )


@pytest.mark.parametrize(("Iy", "kpr", "kdr", "kpx"), [(1.0, 10.0, 8.0, 1.0), (0.036, 7.0, 5.0, 0.07)])
def test_dl_interval_numerical_equals_routh_hurwitz(Iy, kpr, kdr, kpx):
    num = ss.dl_stable_interval(Iy, kpr, kdr, kpx, 9.81)
    cf = ss.dl_interval_closed_form(Iy, kpr, kdr, kpx, 9.81)
    assert num is not None
    assert num.low == pytest.approx(cf.low, rel=1e-9)
    assert num.high == pytest.approx(cf.high, rel=1e-9)
    mid = 0.5 * (num.low + num.high)
    assert np.linalg.eigvals(ss.eq5_38_matrix(Iy, mid, kpr, kdr, kpx, 9.81)).real.max() < 0
    out = 0.5 * num.low
    assert np.linalg.eigvals(ss.eq5_38_matrix(Iy, out, kpr, kdr, kpx, 9.81)).real.max() > 0


def test_position_loop_polynomial_reduces_to_eq_5_38_structure_without_lag():
    # τ = 0, Kdx = 0: Iy s⁴ + kd s³ + kp s² + g d_l s + g kp Kpx (eq. 5.38 with Kpx' = kp Kpx)
    c = ss.position_loop_poly(2.0, 7.0, 5.0, 0.1, 0.0, 0.3, 9.81, 0.0)
    np.testing.assert_allclose(c[1:], 2.0 * ss.eq5_38_char_poly(2.0, 0.3, 7.0, 5.0, 0.7, 9.81))


def test_position_loop_matrix_without_tilt_terms_is_the_polynomial():
    args = (0.036, 7.0, 5.0, 0.01, 0.005, 0.2, 9.81, 0.1)
    A = ss.position_loop_matrix(args[0], 0.5, *args[1:])
    poly = ss.position_loop_poly(*args)
    np.testing.assert_allclose(np.poly(np.linalg.eigvals(A)), poly / poly[0], rtol=1e-9, atol=1e-12)


def test_position_loop_drag_term_damps_the_double_integrator():
    # with no attitude coupling (kp = kd = 0, g = 0) the X block is s (s + c/m): a pole at −c/m
    A = ss.position_loop_matrix(1.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, drag_N_s_m=0.2)
    assert np.any(np.isclose(np.linalg.eigvals(A), -0.4))
