"""The zero-order-hold discrete attitude model of eq. 3.13 (appendix 9.1), corrected per ERRATA.

Eq. 3.13 writes the ZOH equivalent of eq. 3.11 (``G(s) = (l/Ix)/(s²(τ s + 1))``) as

    Φ(z)/U(z) = l/(2 Ix) · (A z² + B z + C) / (−z³ + D z² + E z + F),   p = e^{−T/τ}
    A = −2τ² + 2Tτ − T² + 2τ² p
    B = −4τ² p + 4τ² − 2Tτ p − 2Tτ + T² p − T²
    C = −2τ² + 2τ² p + 2Tτ p + T² p        (corrected; printed: 2Tτ² p)
    D = 2 + p,  E = −1 − 2p,  F = p

The printed C has ``2Tτ²p`` where the partial fractions of eq. 9.3 give ``2Tτp``
(ERRATA "Structure and dynamics"). With the printed C the numerator no longer vanishes
at the right order at z = 1, so the discrete step response drifts away from the continuous one
(it grows like a ramp against the true parabola). :func:`zoh_coefficients` returns either form,
:func:`zoh_tf` the transfer function, and :func:`scipy_zoh` the reference
``scipy.signal.cont2discrete(..., method="zoh")``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import signal


@dataclass(frozen=True)
class ZohCoefficients:
    """Eq. 3.13's A..F (``printed`` tells which C)."""

    A: float
    B: float
    C: float
    D: float
    E: float
    F: float
    printed: bool


def zoh_coefficients(T_s: float, tau_s: float, *, printed: bool = False) -> ZohCoefficients:
    """Eq. 3.13 coefficients; ``printed=True`` uses the printed (wrong) C."""
    T, tau = float(T_s), float(tau_s)
    p = math.exp(-T / tau)
    A = -2 * tau**2 + 2 * T * tau - T**2 + 2 * tau**2 * p
    B = -4 * tau**2 * p + 4 * tau**2 - 2 * T * tau * p - 2 * T * tau + T**2 * p - T**2
    if printed:
        C = -2 * tau**2 + 2 * tau**2 * p + 2 * T * tau**2 * p + T**2 * p  # as printed
    else:
        C = -2 * tau**2 + 2 * tau**2 * p + 2 * T * tau * p + T**2 * p  # corrected (ERRATA)
    return ZohCoefficients(A=A, B=B, C=C, D=2 + p, E=-1 - 2 * p, F=p, printed=printed)


def zoh_tf(
    T_s: float, tau_s: float, gain: float, *, printed: bool = False
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(num, den) in powers of z, highest first, of eq. 3.13 with ``gain = l/Ix``."""
    c = zoh_coefficients(T_s, tau_s, printed=printed)
    num = gain / 2.0 * np.array([c.A, c.B, c.C])
    den = np.array([-1.0, c.D, c.E, c.F])
    return num, den


def scipy_zoh(T_s: float, tau_s: float, gain: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``cont2discrete`` of ``gain/(τ s³ + s²)`` with a ZOH, normalised to a monic denominator."""
    num, den, _ = signal.cont2discrete(([gain], [tau_s, 1.0, 0.0, 0.0]), T_s, method="zoh")
    num = np.atleast_1d(np.squeeze(num))
    den = np.asarray(den, dtype=np.float64)
    num = np.trim_zeros(num / den[0], "f")
    return num, den / den[0]


def monic(
    num: NDArray[np.float64], den: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Scale a transfer function so that its denominator is monic."""
    return np.asarray(num) / den[0], np.asarray(den) / den[0]


def discrete_step(
    num: NDArray[np.float64], den: NDArray[np.float64], T_s: float, n: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Unit-step response at ``t = k T`` (:func:`scipy.signal.dstep`)."""
    t, (y,) = signal.dstep((num, den, T_s), n=n)
    return np.asarray(t), np.asarray(y).ravel()


def continuous_step(tau_s: float, gain: float, t_s: NDArray[np.float64]) -> NDArray[np.float64]:
    """Step response of eq. 3.11 from :func:`scipy.signal.step` of ``gain/(τ s³ + s²)``."""
    _, y = signal.step(signal.lti([gain], [tau_s, 1.0, 0.0, 0.0]), T=np.asarray(t_s, dtype=np.float64))
    return np.asarray(y)


@dataclass(frozen=True)
class StepComparison:
    """Fig. 3.3: the discrete step responses (printed and corrected C) against the continuous one."""

    t_s: NDArray[np.float64]
    continuous: NDArray[np.float64]
    corrected: NDArray[np.float64]
    printed: NDArray[np.float64]

    @property
    def max_err_corrected(self) -> float:
        return float(np.max(np.abs(self.corrected - self.continuous)))

    @property
    def max_err_printed(self) -> float:
        return float(np.max(np.abs(self.printed - self.continuous)))


def compare_step(T_s: float, tau_s: float, gain: float, duration_s: float = 1.0) -> StepComparison:
    """Step responses over ``duration_s`` sampled at ``k T``."""
    n = int(round(duration_s / T_s)) + 1
    t, y_corr = discrete_step(*zoh_tf(T_s, tau_s, gain), T_s, n)
    _, y_pr = discrete_step(*zoh_tf(T_s, tau_s, gain, printed=True), T_s, n)
    y_c = continuous_step(tau_s, gain, t)
    return StepComparison(t_s=t, continuous=y_c, corrected=y_corr, printed=y_pr)
