"""Eq. 5.13 (corrected) makes L̇ = eq. 5.14 ≤ 0; the printed u4 (no Iz factor) does not."""

from __future__ import annotations

import numpy as np

from qtrhlog.control import lyapunov


def test_corrected_law_decreases_L_and_regulates():
    r = lyapunov.simulate(lyapunov.LyapunovSetup(omega_r_rad_s=30.0), duration_s=8.0, n=801)
    scale = float(r.L[0])
    assert r.max_L_dot <= 1e-9 * scale
    np.testing.assert_allclose(r.L_dot, r.L_dot_eq5_14, atol=1e-9 * scale)
    assert np.all(np.diff(r.L) <= 1e-9 * scale)
    assert np.abs(r.state[-1]).max() < 1e-3


def test_printed_u4_makes_L_dot_sign_indefinite():
    # L̇ gains k5 ζ5 ζ6 (1 − 1/Iz), which is positive on part of the trajectory when ζ5 ζ6 < 0
    r = lyapunov.simulate(lyapunov.LyapunovSetup(printed_u4=True), duration_s=4.0, n=401)
    assert r.max_L_dot > 1e-3 * float(r.L[0])
