"""Closed loops of section 5.1 against hand-derived characteristic polynomials.

Hand derivations used below:
* PD with acceleration feedback (eq. 5.7): ``Ix τ s³ + (Ix + l Kdd) s² + l Kd s + l Kp``. Choosing
  ``Ix = 1, l = 1, τ = 1/6, Kdd = 0`` makes it ``(s³ + 6 s² + 6 Kd s + 6 Kp)/6``; ``Kd = 11/6``,
  ``Kp = 1`` give ``(s + 1)(s + 2)(s + 3)``. The same cubic with ``Kdd = 0.5`` needs
  ``Ix = 0.5, τ = 1/3`` (``a3 = 1/6``, ``a2 = 0.5 + 0.5 = 1``).
* Routh-Hurwitz on the cubic: stable iff ``a2 a1 > a3 a0`` → ``Kp < Kd (Ix + l Kdd)/(Ix τ)``.
* The lowest dominant real part: the roots sum to ``−a2/a3``, so ``max Re ≥ −a2/(3 a3)``, reached by
  the triple root ``(s + p)³``, ``p = a2/(3 a3)``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from qtrhlog.control import linear


def test_pd_poles_equal_the_hand_derived_cubic():
    m = linear.AxisModel(inertia_kg_m2=1.0, arm_m=1.0, tau_s=1.0 / 6.0)
    p = linear.poles(m, kp=1.0, kd=11.0 / 6.0)
    np.testing.assert_allclose(np.sort(p.real), [-3.0, -2.0, -1.0], atol=1e-9)
    np.testing.assert_allclose(p.imag, 0.0, atol=1e-9)


def test_acceleration_feedback_adds_l_kdd_to_the_s2_coefficient():
    m = linear.AxisModel(inertia_kg_m2=0.5, arm_m=1.0, tau_s=1.0 / 3.0)
    p = linear.poles(m, kp=1.0, kd=11.0 / 6.0, kdd=0.5)
    np.testing.assert_allclose(np.sort(p.real), [-3.0, -2.0, -1.0], atol=1e-9)


def test_closed_loop_tf_has_the_same_poles_and_unit_dc_gain():
    m = linear.AxisModel()
    tf = linear.closed_loop_tf(m, 1.0, 0.5, 0.1)
    np.testing.assert_allclose(np.sort_complex(tf.poles), np.sort_complex(linear.poles(m, 1.0, 0.5, 0.1)))
    _, y = linear.step_response(m, 1.0, 0.5, 0.1, t_end_s=20.0)
    assert abs(y[-1] - 1.0) < 1e-3  # l Kp / l Kp at s = 0; every pole has Re < -0.5 here
    assert isinstance(linear.plant_tf(m), signal.TransferFunction)


def test_proportional_only_always_leaves_a_pole_in_the_right_half_plane():
    m = linear.AxisModel()
    gains = np.geomspace(1e-4, 1e3, 60)
    loc = linear.root_locus(m, gains)
    assert loc.shape == (60, 3)
    assert np.all(loc.real.max(axis=1) > 0)
    # branches are continuous: consecutive points of a branch are closer than to another branch
    steps = np.abs(np.diff(loc, axis=0)).max()
    assert steps < 0.5 * np.abs(loc[-1, 0] - loc[-1, 1])


@pytest.mark.parametrize(
    ("ix", "ll", "tau", "kd", "kdd"), [(0.0324, 0.3, 0.1, 0.3, 0.0), (0.05, 0.2, 0.05, 1.0, 0.1)]
)
def test_stability_limit_equals_routh_hurwitz(ix, ll, tau, kd, kdd):
    m = linear.AxisModel(ix, ll, tau)
    routh = kd * (ix + ll * kdd) / (ix * tau)
    assert linear.stability_limit_kp(m, kd, kdd) == pytest.approx(routh, rel=1e-9)


@pytest.mark.parametrize("kdd", [0.0, 0.1])
def test_optimiser_reaches_the_closed_form_bound(kdd):
    m = linear.AxisModel()
    tr = linear.triple_root_gains(m, kdd)
    p = (m.inertia_kg_m2 + m.arm_m * kdd) / (3 * m.inertia_kg_m2 * m.tau_s)
    assert tr.sigma == pytest.approx(-p)
    # a triple root is resolved by numpy.roots only to ~eps^(1/3) relative
    np.testing.assert_allclose(tr.poles, -p, atol=1e-4 * p)
    best = linear.best_dominant_pole(m, kdd)
    assert best.sigma == pytest.approx(-p, abs=1e-8)
    assert linear.dominant_real(m, best.kp, best.kd, kdd) == pytest.approx(best.sigma, abs=1e-12)


def test_surface_minimum_equals_the_optimiser_within_grid_resolution():
    """The grid cannot beat the optimum; and it comes within the first-order error of its spacing.

    On the optimum set (three equal real parts r = −a2/(3 a3), complex part ω) Kd fixes
    ω² = l Kd/a3 − 3 r² and Kp(Kd) = −r (r² + ω²) a3/l. At a grid Kd on that set, the nearest grid Kp
    is within h_p/2, and a change ΔKp moves root s_i by −l ΔKp / P'(s_i) (P = the cubic): the grid's
    best value is at most σ* + (h_p/2) l max_i 1/|P'(s_i)|, doubled for the second-order terms.
    """
    m = linear.AxisModel()
    kp = np.linspace(0.05, 5.0, 41)
    kd = np.linspace(0.02, 3.0, 41)
    s = linear.dominant_surface(m, kp, kd)
    best = linear.best_dominant_pole(m)
    smin, _, _ = s.minimum()
    assert smin >= best.sigma - 1e-9
    a3 = m.inertia_kg_m2 * m.tau_s
    r = best.sigma
    bounds = []
    for kdj in kd:
        w2 = m.arm_m * kdj / a3 - 3 * r * r
        kpj = -r * (r * r + w2) * a3 / m.arm_m
        if w2 <= 1.0 or not kp[0] <= kpj <= kp[-1]:  # away from the triple root, inside the grid
            continue
        roots = linear.poles(m, kpj, kdj)
        dP = np.polyval(np.polyder(linear.char_poly(m, kpj, kdj)), roots)
        hp = kp[1] - kp[0]
        bounds.append(2 * (hp / 2) * m.arm_m * float(np.max(1 / np.abs(dP))))
    assert bounds, "the optimum set must cross the grid"
    assert smin - best.sigma <= min(bounds)


def test_vectorised_surface_equals_pointwise_roots():
    m = linear.AxisModel()
    s = linear.dominant_surface(m, [0.5, 2.0], [0.1, 1.0], kdd=0.1)
    for i, kdv in enumerate(s.kd):
        for j, kpv in enumerate(s.kp):
            assert s.sigma[i, j] == pytest.approx(linear.dominant_real(m, kpv, kdv, 0.1), abs=1e-9)


def test_equal_real_curve_has_equal_real_parts_above_the_triple_root_kd():
    m = linear.AxisModel()
    tr = linear.triple_root_gains(m)
    c = linear.equal_real_curve(m, [0.5 * tr.kd, 2 * tr.kd, 5 * tr.kd])
    assert c.spread[0] > 0.1  # below Kd* the real parts cannot be equalised
    np.testing.assert_allclose(c.poles[1:].real, tr.sigma, atol=1e-4)


def test_settling_estimate():
    assert linear.settling_time_2pct(np.array([-2.0 + 1j, -2.0 - 1j])) == pytest.approx(2.0)
    assert math.isinf(linear.settling_time_2pct(np.array([0.1, -1.0])))


def test_without_derivative_gain_no_kp_is_stable():
    assert linear.stability_limit_kp(linear.AxisModel(), 0.0) == 0.0
