"""Metrics of the chapter 6 runs against closed forms, and the simulator's growth rate against the
linearised position loop (machinery, not the verdicts)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qtrhlog.control import state_space
from qtrhlog.reproduce import ch6
from qtrhlog.sim.params import Frame, GainUnits


def test_settling_time_of_an_exponential():
    # |e^{-t}| <= 0.02 from t = ln 50 on; on a 1 ms grid the first sample inside is within 1 ms
    t = np.arange(0.0, 10.0, 1e-3)
    ts = ch6.settling_time(t, np.exp(-t))
    assert ts == pytest.approx(math.log(50.0), abs=1e-3)
    assert ch6.settling_time(t, np.exp(0.1 * t)) is None


def test_growth_rate_of_a_growing_oscillation():
    # e^{a t}|sin ω t|: the running peak is a staircase under e^{a t} with steps every π/ω = 1.6 s,
    # so over the 50 s window the fitted slope is within a·(π/ω)/50 of a (3 %)
    t = np.arange(0.0, 100.0, 1e-2)
    a = 0.05
    g = ch6.growth_rate(t, np.exp(a * t) * np.abs(np.sin(2.0 * t)))
    assert g == pytest.approx(a, rel=0.03)


def test_simulated_growth_rate_matches_the_linearised_position_loop():
    """Fig. 6.7's run (classic, KdX = 0.3 deg·s/m, torque reading) grows at the rate of the right-most
    pole of the linearised one-axis loop: tilts stay below 1°, so the plant is linear to ~1e-4, and the
    running-peak estimate has steps every half period (π/0.32 ≈ 10 s) over a 50 s window: 20 %."""
    run = ch6.position_run("t", Frame.CLASSIC, 0.3, GainUnits.TORQUE)
    poly = state_space.position_loop_poly(
        0.036, 7.0, 5.0, math.radians(0.6), math.radians(0.3), 0.0, 9.81, 0.1
    )
    lin = float(np.roots(poly).real.max())
    assert not run.stable
    assert run.growth_rate_1_s == pytest.approx(lin, rel=0.2)


def test_euler_rates_inverse_of_body_rates():
    # a pure yaw rate at zero roll/pitch is ψ̇ = r; a pure roll rate is φ̇ = p
    eul = np.zeros((2, 3))
    w = np.array([[0.0, 0.0, 0.7], [0.3, 0.0, 0.0]])
    np.testing.assert_allclose(ch6.euler_rates(eul, w), [[0.0, 0.0, 0.7], [0.3, 0.0, 0.0]])
