"""QTRH quantities from blade and frame parameters: eq. 5.33 (corrected) and the cost of tilting.

Eq. 5.33, corrected (ERRATA: ``Ω`` is the rotor speed, not ``Ω̇``):
``d_l = ½ · l · c · Mcl · Ad · Ω · Rb² · sin β`` -- per blade, as printed (eq. 3.24 integrates one blade
chord ``c`` along ``r``), with ``l`` the arm, ``c`` the chord, ``Mcl = dC_l/dα``, ``Ad`` the air density,
``Rb`` the blade length. ``n_blades`` multiplies it for a multi-blade propeller (the thesis is silent).

Tilt cost (section 3.2 / eq. 3.32: the vertical thrust is ``cos β`` of the rotor thrust): to hover
each rotor must give ``T = m g / (4 cos β)``, i.e. ``1/cos β`` more thrust (a thrust "loss" of
``1 − cos β``); by momentum theory the ideal induced power of a rotor is
``P = T^{3/2} / sqrt(2 ρ A)``, so hover power grows by ``cos β^{−3/2}``.
"""

from __future__ import annotations

import math


def dl_eq5_33(
    arm_m: float,
    chord_m: float,
    lift_slope_per_rad: float,
    air_density_kg_m3: float,
    rotor_speed_rad_s: float,
    blade_length_m: float,
    beta_rad: float,
    n_blades: int = 1,
) -> float:
    """Eq. 5.33 corrected [N·s]."""
    return (
        0.5
        * arm_m
        * chord_m
        * lift_slope_per_rad
        * air_density_kg_m3
        * rotor_speed_rad_s
        * blade_length_m**2
        * math.sin(beta_rad)
        * n_blades
    )


def hover_induced_power_W(thrust_N: float, air_density_kg_m3: float, radius_m: float) -> float:
    """Ideal (momentum-theory) induced power of one rotor, ``T^{3/2}/sqrt(2 ρ π R²)``."""
    return thrust_N**1.5 / math.sqrt(2.0 * air_density_kg_m3 * math.pi * radius_m**2)
