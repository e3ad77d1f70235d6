"""Linearised state-space systems of section 5.2-5.3: eq. 5.24 and the QTRH one-axis regulator eq. 5.38.

Eq. 5.24 (PD eq. 5.21 on eq. 5.9, linearised at ζ = 0), state ``ζ = [φ, φ̇, θ, θ̇, ψ, ψ̇]``:

    [0        1        0        0          0        0       ]
    [−Kpr/Ix −Kdr/Ix   0       −JΩr/Ix     0        0       ]
    [0        0        0        1          0        0       ]
    [0        JΩr/Iy  −Kpp/Iy  −Kdp/Iy     0        0       ]
    [0        0        0        0          0        1       ]
    [0        0        0        0         −Kpy/Iz  −Kdy/Iz  ]

With ``Ω_r = 0`` it is block diagonal, each block ``s² + (Kd/I) s + Kp/I``.

Eq. 5.38 (eq. 5.36 with eq. 5.37's control, no velocity feedback), ``ζ = [θ, θ̇, X, Ẋ]``:

    [0        1        0         0      ]
    [−Kpr/Iy −Kdr/Iy  −Kpx'/Iy  −d_l/Iy ]
    [0        0        0         1      ]
    [g        0        0         0      ]

Its characteristic polynomial (expanding along the structure, derived by hand and checked in the
tests) is ``Iy s⁴ + Kdr s³ + Kpr s² + g d_l s + g Kpx'`` (divided by Iy). Routh-Hurwitz for
``a4 s⁴ + a3 s³ + a2 s² + a1 s + a0`` needs all ``a_i > 0``, ``a3 a2 > a4 a1`` and
``a1 (a3 a2 − a4 a1) > a3² a0``, which in ``d_l`` is a quadratic inequality; :func:`dl_stable_interval`
solves it numerically (roots of the boundary) and the tests hold it to the closed form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import optimize


def eq5_24_matrix(
    Ix: float,
    Iy: float,
    Iz: float,
    *,
    J: float = 0.0,
    omega_r: float = 0.0,
    kp: tuple[float, float, float] = (1.0, 1.0, 1.0),
    kd: tuple[float, float, float] = (1.0, 1.0, 1.0),
) -> NDArray[np.float64]:
    """The matrix of eq. 5.24 (gains per axis roll, pitch, yaw)."""
    A = np.zeros((6, 6))
    A[0, 1] = A[2, 3] = A[4, 5] = 1.0
    A[1, 0], A[1, 1], A[1, 3] = -kp[0] / Ix, -kd[0] / Ix, -J * omega_r / Ix
    A[3, 1], A[3, 2], A[3, 3] = J * omega_r / Iy, -kp[1] / Iy, -kd[1] / Iy
    A[5, 4], A[5, 5] = -kp[2] / Iz, -kd[2] / Iz
    return A


def eigenvalues(A: NDArray[np.float64]) -> NDArray[np.complex128]:
    """Eigenvalues sorted by real part (largest first), then imaginary part."""
    ev = np.linalg.eigvals(A).astype(np.complex128)
    return ev[np.lexsort((ev.imag, -ev.real))]


def eq5_38_matrix(Iy: float, dl: float, kpr: float, kdr: float, kpx: float, g: float) -> NDArray[np.float64]:
    """The matrix of eq. 5.38 (``kpx`` is the combined gain ``Kpx' = Kpr·Kpx``)."""
    return np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-kpr / Iy, -kdr / Iy, -kpx / Iy, -dl / Iy],
            [0.0, 0.0, 0.0, 1.0],
            [g, 0.0, 0.0, 0.0],
        ]
    )


def eq5_38_char_poly(
    Iy: float, dl: float, kpr: float, kdr: float, kpx: float, g: float
) -> NDArray[np.float64]:
    """Hand-derived characteristic polynomial of eq. 5.38 (module docstring), monic."""
    return np.array([1.0, kdr / Iy, kpr / Iy, g * dl / Iy, g * kpx / Iy])


@dataclass(frozen=True)
class DlInterval:
    """The stable ``d_l`` interval ``(low, high)`` of eq. 5.38 for fixed gains."""

    low: float
    high: float


def _max_real(Iy: float, dl: float, kpr: float, kdr: float, kpx: float, g: float) -> float:
    return float(np.linalg.eigvals(eq5_38_matrix(Iy, dl, kpr, kdr, kpx, g)).real.max())


def dl_stable_interval(
    Iy: float, kpr: float, kdr: float, kpx: float, g: float, dl_max: float = 1e4
) -> DlInterval | None:
    """Numerically: scan ``d_l`` on a log grid for a stable point, then bracket both boundaries
    where the right-most eigenvalue crosses the imaginary axis (:func:`scipy.optimize.brentq`)."""
    grid = np.geomspace(1e-6, dl_max, 4001)
    vals = np.array([_max_real(Iy, float(d), kpr, kdr, kpx, g) for d in grid])
    stable = np.flatnonzero(vals < 0)
    if stable.size == 0:
        return None
    i0, i1 = int(stable[0]), int(stable[-1])
    f = lambda d: _max_real(Iy, d, kpr, kdr, kpx, g)  # noqa: E731
    low = 0.0 if i0 == 0 else float(optimize.brentq(f, grid[i0 - 1], grid[i0], xtol=1e-13, rtol=1e-13))
    high = (
        math.inf
        if i1 == grid.size - 1
        else float(optimize.brentq(f, grid[i1], grid[i1 + 1], xtol=1e-13, rtol=1e-13))
    )
    return DlInterval(low=low, high=high)


def dl_interval_closed_form(Iy: float, kpr: float, kdr: float, kpx: float, g: float) -> DlInterval:
    """Routh-Hurwitz (module docstring) solved for ``d_l``: with ``a = [Iy, kdr, kpr, g d, g kpx]``
    the conditions are ``d > 0``, ``kdr kpr > Iy g d`` and ``g d (kdr kpr − Iy g d) > kdr² g kpx``,
    i.e. ``Iy g d² − kdr kpr d + kdr² kpx < 0`` between its two roots."""
    a, b, c = Iy * g, -kdr * kpr, kdr**2 * kpx
    disc = b * b - 4 * a * c
    if disc <= 0:
        return DlInterval(low=math.nan, high=math.nan)
    r = math.sqrt(disc)
    return DlInterval(low=(-b - r) / (2 * a), high=(-b + r) / (2 * a))


def position_loop_poly(
    Iy: float, kp: float, kd: float, kpx: float, kdx: float, dl: float, g: float, tau: float
) -> NDArray[np.float64]:
    """Linearised one-axis position loop of sections 6.2-6.3 (eqs. 5.26 corrected, 5.28, 5.34, 3.9):
    ``Iy θ̈ = u − d_l Ẋ``, ``Ẍ = g θ``, ``u = (kp (θ_ref − θ) − kd θ̇)/(τ s + 1)``,
    ``θ_ref = −(Kpx X + Kdx Ẋ)`` (torque-unit inner gains). Characteristic polynomial in s:
    ``Iy τ s⁵ + Iy s⁴ + kd s³ + (kp + g d_l τ) s² + g (kp Kdx + d_l) s + g kp Kpx``."""
    return np.array([Iy * tau, Iy, kd, kp + g * dl * tau, g * (kp * kdx + dl), g * kp * kpx])


def position_loop_matrix(
    Iy: float,
    mass_kg: float,
    kp: float,
    kd: float,
    kpx: float,
    kdx: float,
    dl: float,
    g: float,
    tau: float,
    *,
    horizontal_per_torque_1_m: float = 0.0,
    drag_N_s_m: float = 0.0,
) -> NDArray[np.float64]:
    """State matrix of the linearised one-axis position loop, ``x = [θ, θ̇, X, Ẋ, u]`` (u = the lagged
    pitch torque), with two effects of tilted rotors that eq. 6.1 leaves out:

        Iy θ̈ = u − d_l Ẋ                                   (eq. 5.34)
        m Ẍ = m g θ + h·u − c Ẋ                             (eq. 5.31 plus the two terms)
        τ u̇ = −u + kp (θ_ref − θ) − kd θ̇,  θ_ref = −(Kpx X + Kdx Ẋ)   (eqs. 3.9, 5.26 corrected)

    ``h = horizontal_per_torque_1_m``: a pitch torque made by the pair 1-3 of rotors tilted by β,
    ``τ_y = l cos β (T3 − T1)``, comes with the horizontal force ``sin β (T3 − T1) = (tan β / l) τ_y``
    (kept by the vector-sum model, dropped by eq. 3.32 -- ERRATA). ``c = drag_N_s_m``: the lift changes
    ``ΔL_i`` act along the tilted axes and also sum to a horizontal force ``−c Ẋ``; for the same ``ΔL_i``
    that give the torque ``−d_l Ẋ``, ``c = d_l tan β / l``. With ``h = c = 0`` the characteristic
    polynomial is :func:`position_loop_poly` (divided by ``Iy τ``)."""
    A = np.zeros((5, 5))
    A[0, 1] = 1.0
    A[1, 3] = -dl / Iy
    A[1, 4] = 1.0 / Iy
    A[2, 3] = 1.0
    A[3, 0] = g
    A[3, 3] = -drag_N_s_m / mass_kg
    A[3, 4] = horizontal_per_torque_1_m / mass_kg
    A[4, 0] = -kp / tau
    A[4, 1] = -kd / tau
    A[4, 2] = -kp * kpx / tau
    A[4, 3] = -kp * kdx / tau
    A[4, 4] = -1.0 / tau
    return A
