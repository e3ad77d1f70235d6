"""The absorber model (sections 2.5, 4.5) against closed forms, ODE solutions and classical results."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from qtrhlog.errors import UsageError
from qtrhlog.models.absorber import (
    AbsorberParams,
    TuningMethod,
    den_hartog,
    discretise_base,
    filter_base,
    filter_three_axis,
    lti_base,
    response_force,
    three_axis,
    transmissibility_base,
    transmissibility_force,
    tune,
)

W = 2 * math.pi


def test_undamped_matches_printed_closed_form():
    """Section 2.5: x1 = (k2 - w^2 m2) / D * P, D = (k2 - m2 w^2)(k1 + k2 - m1 w^2) - k2^2."""
    m1, k1, m2, k2 = 0.05, 4000.0, 0.004, 2500.0
    p = AbsorberParams(m1, k1, 0.0, m2, k2, 0.0)
    f = np.linspace(1.0, 200.0, 397)
    w = W * f
    d = (k2 - m2 * w**2) * (k1 + k2 - m1 * w**2) - k2**2
    printed = (k2 - w**2 * m2) / d
    x1, _ = response_force(p, f, force_N=1.0)
    np.testing.assert_allclose(x1.real, printed, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(x1.imag, 0.0, atol=1e-18)
    np.testing.assert_allclose(transmissibility_force(p, f).real, k1 * printed, rtol=1e-12, atol=1e-15)


def _ode_steady_amplitude(p: AbsorberParams, f_hz: float, force_N: float) -> tuple[complex, complex]:
    """Integrate the equations of motion of section 2.5 (damped) and fit the last periods.

    The slowest mode decays at least as fast as exp(-zeta_min * w_min * t); the run lasts long enough
    for the transient to fall below 1e-9 of the response (checked by the assertion on its length).
    """
    m1, k1, c1, m2, k2, c2 = (p.m1_kg, p.k1_N_m, p.c1_N_s_m, p.m2_kg, p.k2_N_m, p.c2_N_s_m)
    w = W * f_hz

    def rhs(t, s):
        x1, v1, x2, v2 = s
        a1 = (force_N * math.cos(w * t) - k1 * x1 - c1 * v1 + k2 * (x2 - x1) + c2 * (v2 - v1)) / m1
        a2 = (-k2 * (x2 - x1) - c2 * (v2 - v1)) / m2
        return [v1, a1, v2, a2]

    sigma = min(abs(np.linalg.eigvals(lti_base(p).A).real))  # slowest decay rate [1/s]
    n_per = 20
    t_end = 21.0 / sigma + n_per / f_hz  # the fit window starts after e^-21 < 1e-9 of decay
    assert t_end < 30.0
    t_fit = np.linspace(t_end - n_per / f_hz, t_end, 2000)
    sol = solve_ivp(rhs, (0.0, t_end), [0, 0, 0, 0], t_eval=t_fit, rtol=1e-10, atol=1e-14, method="DOP853")
    basis = np.column_stack([np.cos(w * t_fit), -np.sin(w * t_fit)])  # Re(X e^{jwt}) = Xr cos - Xi sin
    c1_, *_ = np.linalg.lstsq(basis, sol.y[0], rcond=None)
    c2_, *_ = np.linalg.lstsq(basis, sol.y[2], rcond=None)
    return complex(c1_[0], c1_[1]), complex(c2_[0], c2_[1])


@pytest.mark.parametrize("f_hz", [20.0, 48.0, 75.0])
def test_damped_closed_form_matches_ode(f_hz):
    p = AbsorberParams(0.05, 4000.0, 2.0, 0.005, 1000.0, 0.3)
    x1_ode, x2_ode = _ode_steady_amplitude(p, f_hz, force_N=0.7)
    x1, x2 = response_force(p, f_hz, force_N=0.7)
    # ODE tolerances rtol 1e-10 and a transient below 1e-9: agreement to 1e-6 relative is ample.
    assert abs(x1_ode - complex(x1)) <= 1e-6 * abs(complex(x1))
    assert abs(x2_ode - complex(x2)) <= 1e-6 * abs(complex(x2))


def test_zero_response_at_tuned_frequency_without_damping():
    f = 137.0
    p = tune(f, 0.08, 0.03, absorber_zeta=0.0, pad_zeta=0.0)
    assert p.absorber_f_hz == pytest.approx(f, rel=1e-12)
    assert abs(transmissibility_force(p, f)) < 1e-12
    assert abs(transmissibility_base(p, f)) < 1e-12
    # and not zero a little away from it
    assert abs(transmissibility_base(p, 1.05 * f)) > 1e-3


@pytest.mark.parametrize("zeta", [0.0, 0.05, 0.3, 1.0])
def test_single_dof_isolator_unity_at_sqrt2(zeta):
    """|T| = 1 at r = sqrt(2) for any damping: |k1 + jwc1|^2 = |k1 - m w^2 + jwc1|^2 iff m w^2 = 2 k1."""
    m, fn = 0.04, 30.0
    k = m * (W * fn) ** 2
    p = AbsorberParams(m, k, 2 * zeta * math.sqrt(k * m))
    assert abs(transmissibility_base(p, math.sqrt(2) * fn)) == pytest.approx(1.0, abs=1e-12)
    assert abs(transmissibility_base(p, 2.0 * fn)) < 1.0  # isolation above sqrt(2)


def test_base_equals_force_form_when_pad_undamped():
    p = AbsorberParams(0.05, 4000.0, 0.0, 0.005, 1000.0, 0.3)
    f = np.linspace(0.5, 150.0, 300)
    np.testing.assert_allclose(transmissibility_base(p, f), transmissibility_force(p, f), rtol=1e-12)


@pytest.mark.parametrize("absorber", [True, False])
def test_lti_base_frequency_response_equals_transmissibility(absorber):
    p = tune(120.0, 0.1, 0.05, absorber_zeta=0.02)
    if not absorber:
        p = p.pad_only()
    ss = lti_base(p)
    f = np.array([0.0, 3.0, 40.0, 119.0, 120.0, 250.0])
    h = np.array(
        [(ss.C @ np.linalg.solve(1j * W * fi * np.eye(ss.A.shape[0]) - ss.A, ss.B) + ss.D)[0, 0] for fi in f]
    )
    np.testing.assert_allclose(h, transmissibility_base(p, f), rtol=1e-9, atol=1e-12)
    assert h[0] == pytest.approx(1.0, abs=1e-12)  # gravity and slow motion pass unchanged


def _steady_amplitude(x: np.ndarray, f_hz: float, fs_hz: float) -> float:
    t = np.arange(x.size) / fs_hz
    basis = np.column_stack([np.cos(W * f_hz * t), np.sin(W * f_hz * t)])
    c, *_ = np.linalg.lstsq(basis, x, rcond=None)
    return float(np.hypot(*c))


@pytest.mark.parametrize("zeta", [0.01, 0.05])
def test_filtering_tuned_sinusoid_attenuates_by_predicted_factor(zeta):
    """Bilinear with pre-warping at the absorber frequency is exact there: the discrete gain equals
    |T(f)| to rounding. The fit runs on the last 2 s after 8 s of settling; the slowest mode decays
    at >= zeta_min * w (here > 10 1/s), so the transient is below e^-80 at the fit."""
    fs, f = 1000.0, 160.0
    p = tune(f, 0.1, 0.03, absorber_zeta=zeta)
    n = int(10 * fs)
    x = 9.81 + 3.0 * np.sin(W * f * np.arange(n) / fs)
    y = filter_base(p, x, fs)
    tail = slice(n - int(2 * fs), n)
    expected = abs(complex(transmissibility_base(p, f)))
    got = _steady_amplitude(y[tail] - y[tail].mean(), f, fs) / 3.0
    assert got == pytest.approx(expected, rel=1e-6)
    assert expected < 0.1  # it is an attenuation
    assert y[tail].mean() == pytest.approx(9.81, rel=1e-9)  # DC gain 1: gravity kept


def test_filter_three_axis_shapes_and_dc():
    mount = three_axis(0.05, [100.0, 120.0, 200.0], 0.1)
    x = np.tile([0.1, -0.2, 9.81], (500, 1))
    y = filter_three_axis(mount, x, 1000.0)
    np.testing.assert_allclose(y, x, rtol=1e-9)
    yg = filter_three_axis(mount, x, 1000.0, rotational=True)
    np.testing.assert_allclose(yg, x, rtol=1e-9)


def test_three_axis_effective_mass_and_tuning():
    mount = three_axis(0.05, [100.0, 120.0, 200.0], 0.1)
    for p, f in zip(mount.axes(), [100.0, 120.0, 200.0], strict=True):
        assert p.m1_kg == pytest.approx(0.05 + 2 * 0.005)
        assert p.m2_kg == pytest.approx(0.005)
        assert p.absorber_f_hz == pytest.approx(f)
        assert p.pad_f_hz == pytest.approx(f / 3)


@pytest.mark.parametrize("mu", [0.01, 0.05, 0.1])
def test_den_hartog_fixed_points_and_equal_peaks(mu):
    """With f = 1/(1+mu) every damping passes through two fixed points P, Q at
    g^2 = (1 -+ sqrt(mu/(2+mu)))/(1+mu) (g = w/w_n) of height sqrt(1 + 2/mu) (Den Hartog 1956).
    With the optimal damping the two peaks sit (approximately) on them: Den Hartog's damping is the
    mean of the two values that put a peak exactly on P or on Q, and the residual excess is O(mu)
    (1.7e-3 at mu = 0.1 numerically), so 1 % is a loose but failing-capable bound."""
    fr, zeta = den_hartog(mu)
    assert fr == pytest.approx(1 / (1 + mu))
    assert zeta == pytest.approx(math.sqrt(3 * mu / (8 * (1 + mu) ** 3)))
    fn, m1 = 10.0, 1.0
    k1 = m1 * (W * fn) ** 2
    height = math.sqrt(1 + 2 / mu)
    g2 = (1 + np.array([-1, 1]) * math.sqrt(mu / (2 + mu))) / (1 + mu)
    f_pq = fn * np.sqrt(g2)
    for z in (0.0, 0.05, zeta, 0.5, 5.0):
        p = AbsorberParams(m1, k1, 0.0, mu * m1, mu * m1 * (fr * W * fn) ** 2, 2 * z * mu * m1 * W * fn)
        np.testing.assert_allclose(np.abs(transmissibility_force(p, f_pq)), height, rtol=1e-9)
    p = tune(fn, mu, m1, pad_zeta=0.0, method=TuningMethod.DEN_HARTOG)
    f = np.linspace(0.5 * fn, 1.5 * fn, 100001)
    h = np.abs(transmissibility_force(p, f))
    low, high = h[f < fn].max(), h[f >= fn].max()
    assert low == pytest.approx(high, rel=0.01)
    assert max(low, high) == pytest.approx(height, rel=0.01)


def test_validation():
    with pytest.raises(UsageError):
        AbsorberParams(0.0, 1.0, 0.0)
    with pytest.raises(UsageError):
        AbsorberParams(1.0, 1.0, 0.0, 0.0, 5.0, 0.0)
    with pytest.raises(UsageError):
        AbsorberParams(1.0, 1.0, float("nan"))
    with pytest.raises(UsageError):
        den_hartog(0.0)
    with pytest.raises(UsageError):
        discretise_base(tune(600.0, 0.1, 0.05), 1000.0)  # notch above Nyquist
