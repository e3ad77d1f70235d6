"""Rotor geometry, defined once (ERRATA "Structure and dynamics"), and the thrust allocation.

Body frame FLU, z up. Rotor numbering (the thesis's numbering is not self-consistent; this is the
one layout that reproduces eqs. 3.1, 3.14 and 3.15 with positive pitch accelerating +x):

====== ============ ======== ==============================================
rotor  position     spin s_i  thrust axis p_i (tilted toward the centre by β)
====== ============ ======== ==============================================
1      ``+l·x``       −1      ``(−sinβ, 0, cosβ)``
2      ``−l·y``       +1      ``(0, +sinβ, cosβ)``
3      ``−l·x``       −1      ``(+sinβ, 0, cosβ)``
4      ``+l·y``       +1      ``(0, −sinβ, cosβ)``
====== ============ ======== ==============================================

``s_i = +1`` spins counter-clockwise seen from above (angular velocity along ``+p_i``), so
``Ω_r = Σ s_i Ω_i = Ω2 + Ω4 − Ω1 − Ω3`` as in eq. 3.1. Every force and torque is the vector sum

* thrust torque ``Σ r_i × (T_i p_i)`` -> ``τ_x = cosβ·l·(T4 − T2)``, ``τ_y = cosβ·l·(T3 − T1)`` (eq. 3.14),
* drag reaction ``−Σ s_i Q_i p_i`` with ``Q_i = d·Ω_i²`` -> ``τ_z = cosβ·d·(Ω1² − Ω2² + Ω3² − Ω4²)``
  (eq. 3.15; its x/y parts ``sinβ·d·(Ω3² − Ω1²)`` and ``sinβ·d·(Ω4² − Ω2²)`` fall on the axes of the
  rotors that are tilted along them, which eq. 3.15's labels swap),
* gyroscopic ``−ω × Σ J s_i Ω_i p_i`` (eq. 3.1's ``∓J·Ω_r`` terms, eq. 3.16 for the tilted frame),
* force ``Σ T_i p_i``, whose horizontal part ``sinβ·(T3 − T1, T2 − T4, 0)`` eq. 3.32 drops.

Eq. 3.6 defines ``u4`` with the opposite sign to the physical drag reaction for this spin
assignment; here the yaw input is always the physical body torque ``τ_z``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

N_ROTORS = 4


@dataclass(frozen=True, eq=False)
class RotorGeometry:
    """Positions ``r_i`` [m], thrust axes ``p_i`` (unit), spins ``s_i`` (±1), all in the body frame."""

    positions_B_m: NDArray[np.float64]
    axes_B: NDArray[np.float64]
    spins: NDArray[np.float64]

    def allocation(self, drag_to_thrust_m: float) -> NDArray[np.float64]:
        """``A`` with ``[F_z, τ_x, τ_y, τ_z] = A @ T`` for rotor thrusts ``T`` (no motion terms).

        Column i: body-z thrust component ``p_iz`` and the torque per newton of thrust,
        ``r_i × p_i − s_i·(d/b)·p_i``.
        """
        a = np.empty((4, N_ROTORS))
        for i in range(N_ROTORS):
            p = self.axes_B[i]
            tau = np.cross(self.positions_B_m[i], p) - self.spins[i] * drag_to_thrust_m * p
            a[0, i] = p[2]
            a[1:, i] = tau
        return a


def rotor_geometry(arm_m: float, beta_rad: float) -> RotorGeometry:
    """The layout in the module docstring; ``beta_rad = 0`` is the classic quadrotor."""
    directions = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    positions = arm_m * directions
    # section 3.3 normals, tilted toward the centre: p_i = cosβ·z − sinβ·r̂_i
    axes = math.cos(beta_rad) * np.array([0.0, 0.0, 1.0]) - math.sin(beta_rad) * directions
    spins = np.array([-1.0, 1.0, -1.0, 1.0])
    for a in (positions, axes, spins):
        a.flags.writeable = False
    return RotorGeometry(positions_B_m=positions, axes_B=axes, spins=spins)
