"""The Lyapunov attitude law of eq. 5.13 (corrected) simulated on the model of eq. 5.9.

Model (eq. 5.9, yaw coupling ``ζ2 ζ4`` per ERRATA), ``ζ = [φ, φ̇, θ, θ̇, ψ, ψ̇]``:

    ζ̇2 = (ζ4 ζ6 (Iy − Iz) + u2 − J ζ4 Ω_r) / Ix
    ζ̇4 = (ζ2 ζ6 (Iz − Ix) + u3 + J ζ2 Ω_r) / Iy
    ζ̇6 = (ζ2 ζ4 (Ix − Iy) + u4) / Iz

Candidate (eq. 5.10): ``L = ½ Σ k_i ζ_i²``. Law (eq. 5.13, **corrected**: ``u3`` does not contain
``u3`` on its right side, and ``u4`` has the ``Iz`` factor on ``(k5/k6) ζ5``)::

    u2 = −((k1/k2) Ix ζ1 + ζ4 ζ6 (Iy − Iz) − J ζ4 Ω_r) − ζ2
    u3 = −((k3/k4) Iy ζ3 + ζ2 ζ6 (Iz − Ix) + J ζ2 Ω_r) − ζ4
    u4 = −((k5/k6) Iz ζ5 + ζ2 ζ4 (Ix − Iy)) − ζ6

giving eq. 5.14, ``L̇ = −(k2/Ix) ζ2² − (k4/Iy) ζ4² − (k6/Iz) ζ6² ≤ 0``. The simulation here has no
actuator lag (the derivation assumes the torques act instantly); the simulator's compiled law
(``qtrhlog.sim``, controller ``lyapunov``) adds the rotor lag, under which ``L̇ ≤ 0`` is not
guaranteed, so the check is made here on the model the proof is about. ``L̇`` is evaluated two
ways along the trajectory: from the state derivative (``Σ k_i ζ_i ζ̇_i``, eq. 5.11) and by eq. 5.14.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp


@dataclass(frozen=True)
class LyapunovSetup:
    """Inertias [kg·m²] (section 6.1 printed values), rotor inertia J, Ω_r, and the k_i of eq. 5.10."""

    Ix: float = 0.036 * 0.9
    Iy: float = 0.036
    Iz: float = 0.036 * 2 * 0.8
    J: float = 0.1 * 0.005
    omega_r_rad_s: float = 0.0
    k: tuple[float, float, float, float, float, float] = (50.0, 1.0, 50.0, 1.0, 50.0, 1.0)
    #: use eq. 5.13's u4 as printed (no Iz on (k5/k6) ζ5): then L̇ is sign-indefinite (for tests)
    printed_u4: bool = False


def control(s: LyapunovSetup, z: NDArray[np.float64]) -> NDArray[np.float64]:
    """``[u2, u3, u4]`` of eq. 5.13, corrected."""
    k1, k2, k3, k4, k5, k6 = s.k
    Jw = s.J * s.omega_r_rad_s
    u2 = -((k1 / k2) * s.Ix * z[0] + z[3] * z[5] * (s.Iy - s.Iz) - Jw * z[3]) - z[1]
    u3 = -((k3 / k4) * s.Iy * z[2] + z[1] * z[5] * (s.Iz - s.Ix) + Jw * z[1]) - z[3]
    iz = 1.0 if s.printed_u4 else s.Iz
    u4 = -((k5 / k6) * iz * z[4] + z[1] * z[3] * (s.Ix - s.Iy)) - z[5]
    return np.array([u2, u3, u4])


def deriv(s: LyapunovSetup, z: NDArray[np.float64]) -> NDArray[np.float64]:
    """Eq. 5.9 closed with :func:`control`."""
    u2, u3, u4 = control(s, z)
    Jw = s.J * s.omega_r_rad_s
    return np.array(
        [
            z[1],
            (z[3] * z[5] * (s.Iy - s.Iz) + u2 - Jw * z[3]) / s.Ix,
            z[3],
            (z[1] * z[5] * (s.Iz - s.Ix) + u3 + Jw * z[1]) / s.Iy,
            z[5],
            (z[1] * z[3] * (s.Ix - s.Iy) + u4) / s.Iz,
        ]
    )


@dataclass(frozen=True)
class LyapunovRun:
    t_s: NDArray[np.float64]
    state: NDArray[np.float64]  #: (n, 6)
    L: NDArray[np.float64]
    L_dot: NDArray[np.float64]  #: Σ k_i ζ_i ζ̇_i (eq. 5.11) from the simulated derivative
    L_dot_eq5_14: NDArray[np.float64]

    @property
    def max_L_dot(self) -> float:
        return float(self.L_dot.max())


def simulate(
    s: LyapunovSetup,
    z0: tuple[float, float, float, float, float, float] = (1.0, 0.0, 0.9, 0.0, -1.0, 0.0),
    duration_s: float = 10.0,
    n: int = 2001,
) -> LyapunovRun:
    """Integrate (RK45, rtol 1e-10) from ``z0`` (fig. 6.2's initial angles by default)."""
    t = np.linspace(0.0, duration_s, n)
    sol = solve_ivp(
        lambda _t, z: deriv(s, z), (0.0, duration_s), np.asarray(z0, float), t_eval=t, rtol=1e-10, atol=1e-12
    )
    Z = sol.y.T
    k = np.asarray(s.k)
    L = 0.5 * (k * Z**2).sum(axis=1)
    dZ = np.array([deriv(s, z) for z in Z])
    L_dot = (k * Z * dZ).sum(axis=1)
    L_dot_514 = -(k[1] / s.Ix) * Z[:, 1] ** 2 - (k[3] / s.Iy) * Z[:, 3] ** 2 - (k[5] / s.Iz) * Z[:, 5] ** 2
    return LyapunovRun(t_s=sol.t, state=Z, L=L, L_dot=L_dot, L_dot_eq5_14=L_dot_514)
