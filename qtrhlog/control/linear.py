"""The linear single-axis attitude model with actuator lag and its closed loops (thesis section 5.1).

Plant (eqs. 3.10-3.11): ``Φ/U_ref = (l/Ix) · 1/(τ s + 1) · 1/s²`` -- a double integrator behind the
first-order actuator lag of eq. 3.9. ``l`` is the arm (``u2`` is a force, eq. 3.10); for yaw use
``l = 1``.

Closed loops (characteristic polynomials, highest power first):

* proportional only, ``U = K(Φ_ref − Φ)``: ``Ix τ s³ + Ix s² + l K`` (fig. 5.1; never stable for
  ``K > 0``: the ``s`` coefficient is 0, so Routh-Hurwitz fails);
* PD, eq. 5.1 → transfer function eq. 5.3: ``Ix τ s³ + Ix s² + l Kd s + l Kp``;
* PD plus angular-acceleration feedback, eq. 5.4 → eq. 5.7:
  ``Ix τ s³ + (Ix + l Kdd) s² + l Kd s + l Kp``.

Stability of the cubic ``a3 s³ + a2 s² + a1 s + a0`` (all ``a_i > 0``) needs ``a2 a1 > a3 a0``
(Routh-Hurwitz), so with Kd fixed PD is stable for ``Kp < Kd (Ix + l Kdd) / (Ix τ)`` -- ``Kd/τ``
without Kdd (fig. 5.3's limit).

Dominant pole: the pole with the largest real part; its real part ``σ_d(Kp, Kd)`` sets the settling
time (figs. 5.4, 5.7). Its lowest value over all gains is reached when the three poles coincide:
for a monic cubic with fixed ``s²`` coefficient ``c2 = a2/a3`` the roots sum to ``−c2``, so the largest
real part is at least ``−c2/3``, with equality exactly when all three poles share the real part
``−c2/3``: the triple root ``(s + c2/3)³`` (``Kd = 3p² Ix τ/l``, ``Kp = p³ Ix τ/l``, ``p = c2/3``) and,
for every larger Kd, a real pole plus a complex pair with that real part -- the minimum of figs.
5.4/5.7 is a curve, which is the Kp(Kd) curve of figs. 5.5/5.8 above the triple root. The optimiser
(:func:`best_dominant_pole`) finds the bound numerically without being told; tests compare it to
this closed form.

Poles are computed with :func:`numpy.roots` of the characteristic polynomial; the transfer functions
are :class:`scipy.signal.TransferFunction` objects for the step responses.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import optimize, signal


@dataclass(frozen=True)
class AxisModel:
    """One attitude axis of eq. 3.11: inertia [kg·m²], arm [m] (1 for yaw), actuator lag τ [s].

    Defaults: the roll axis of section 5.1 / 6.1 as printed (``Ix = 0.036·0.9``, ``l = 0.3``,
    ``τ = 0.1``).
    """

    inertia_kg_m2: float = 0.036 * 0.9
    arm_m: float = 0.3
    tau_s: float = 0.1


def plant_tf(m: AxisModel) -> signal.TransferFunction:
    """Eq. 3.11: ``(l/I) / (τ s³ + s²)``."""
    return signal.TransferFunction([m.arm_m / m.inertia_kg_m2], [m.tau_s, 1.0, 0.0, 0.0])


def char_poly(m: AxisModel, kp: float, kd: float = 0.0, kdd: float = 0.0) -> NDArray[np.float64]:
    """Characteristic polynomial of eq. 5.7 (eq. 5.3 for ``kdd = 0``; fig. 5.1 for ``kd = kdd = 0``)."""
    i, ll, tau = m.inertia_kg_m2, m.arm_m, m.tau_s
    return np.array([i * tau, i + ll * kdd, ll * kd, ll * kp], dtype=np.float64)


def closed_loop_tf(m: AxisModel, kp: float, kd: float = 0.0, kdd: float = 0.0) -> signal.TransferFunction:
    """``Φ/Φ_ref`` of eq. 5.3 (``kdd = 0``) or eq. 5.7: ``l Kp / char_poly``."""
    return signal.TransferFunction([m.arm_m * kp], char_poly(m, kp, kd, kdd))


def poles(m: AxisModel, kp: float, kd: float = 0.0, kdd: float = 0.0) -> NDArray[np.complex128]:
    """The three closed-loop poles, sorted by real part (largest first)."""
    r = np.roots(char_poly(m, kp, kd, kdd)).astype(np.complex128)
    return r[np.argsort(-r.real, kind="stable")]


def dominant_real(m: AxisModel, kp: float, kd: float, kdd: float = 0.0) -> float:
    """Real part of the dominant (right-most) pole [1/s]."""
    return float(np.roots(char_poly(m, kp, kd, kdd)).real.max())


def root_locus(m: AxisModel, gains: Sequence[float] | NDArray[np.float64]) -> NDArray[np.complex128]:
    """Fig. 5.1: poles of proportional-only feedback for each gain, shape ``(n_gains, 3)``.

    Branches are kept continuous by matching each gain's roots to the previous gain's (nearest
    neighbour assignment), so a plot can draw each branch as one line.
    """
    gains = np.asarray(gains, dtype=np.float64)
    out = np.empty((gains.size, 3), dtype=np.complex128)
    prev: NDArray[np.complex128] | None = None
    for k, g in enumerate(gains):
        r = np.roots(char_poly(m, float(g))).astype(np.complex128)
        if r.size < 3:  # K = 0: the open-loop poles 0, 0, −1/τ
            r = np.array([0.0, 0.0, -1.0 / m.tau_s], dtype=np.complex128)
        if prev is not None:
            r = _match(prev, r)
        out[k] = r
        prev = r
    return out


def _match(prev: NDArray[np.complex128], r: NDArray[np.complex128]) -> NDArray[np.complex128]:
    from itertools import permutations

    best = min(permutations(range(r.size)), key=lambda p: float(np.abs(r[list(p)] - prev).sum()))
    return r[list(best)]


def pole_map(
    m: AxisModel, kd: float, kps: Sequence[float] | NDArray[np.float64], kdd: float = 0.0
) -> NDArray[np.complex128]:
    """Fig. 5.3: the poles for each ``Kp`` at fixed ``Kd``, shape ``(n, 3)``."""
    return np.array([poles(m, float(kp), kd, kdd) for kp in kps])


def stability_limit_kp(m: AxisModel, kd: float, kdd: float = 0.0, kp_max: float = 1e3) -> float:
    """The ``Kp`` where the complex pair reaches the imaginary axis at fixed ``Kd`` (fig. 5.3).

    Found numerically (bracketing root of the dominant real part, :func:`scipy.optimize.brentq`);
    Routh-Hurwitz gives ``Kd (Ix + l Kdd) / (Ix τ)`` in closed form (the tests compare the two).
    """
    f = lambda kp: dominant_real(m, kp, kd, kdd)  # noqa: E731
    lo = 1e-9
    if f(lo) >= 0.0:  # unstable for every Kp > 0 (e.g. Kd = 0: fig. 5.1)
        return 0.0
    hi = 1.0
    while f(hi) < 0.0:
        hi *= 2.0
        if hi > kp_max:
            return math.inf
    return float(optimize.brentq(f, lo, hi, xtol=1e-12, rtol=1e-12))


@dataclass(frozen=True)
class Surface:
    """The dominant pole's real part over a (Kp, Kd) grid (figs. 5.4, 5.7): ``sigma[i_kd, i_kp]``."""

    kp: NDArray[np.float64]
    kd: NDArray[np.float64]
    kdd: float
    sigma: NDArray[np.float64]

    def minimum(self) -> tuple[float, float, float]:
        """(σ_min, Kp, Kd) at the grid's lowest point."""
        i, j = np.unravel_index(int(np.argmin(self.sigma)), self.sigma.shape)
        return float(self.sigma[i, j]), float(self.kp[j]), float(self.kd[i])


def dominant_surface(
    m: AxisModel,
    kp: Sequence[float] | NDArray[np.float64],
    kd: Sequence[float] | NDArray[np.float64],
    kdd: float = 0.0,
) -> Surface:
    """Evaluate :func:`dominant_real` on the grid (vectorised through the companion matrices)."""
    kp = np.asarray(kp, dtype=np.float64)
    kd = np.asarray(kd, dtype=np.float64)
    KP, KD = np.meshgrid(kp, kd)
    i, ll, tau = m.inertia_kg_m2, m.arm_m, m.tau_s
    a3 = i * tau
    c2 = (i + ll * kdd) / a3
    c1 = ll * KD / a3
    c0 = ll * KP / a3
    comp = np.zeros(KP.shape + (3, 3))
    comp[..., 0, 0] = -c2
    comp[..., 0, 1] = -c1
    comp[..., 0, 2] = -c0
    comp[..., 1, 0] = 1.0
    comp[..., 2, 1] = 1.0
    sigma = np.linalg.eigvals(comp).real.max(axis=-1)
    return Surface(kp=kp, kd=kd, kdd=float(kdd), sigma=sigma)


@dataclass(frozen=True)
class BestPole:
    """Result of :func:`best_dominant_pole`: lowest dominant real part and the gains reaching it."""

    sigma: float
    kp: float
    kd: float
    kdd: float
    poles: NDArray[np.complex128]


def best_dominant_pole(m: AxisModel, kdd: float = 0.0, start: tuple[float, float] | None = None) -> BestPole:
    """Minimise the dominant real part over ``Kp, Kd > 0`` (Nelder-Mead on ``log Kp, log Kd``).

    The objective is non-smooth at the optimum (a triple root), which is why a derivative-free
    simplex is used; it is restarted from its own result until it stops improving.
    """
    if start is None:
        start = (1.0, 1.0)
    x = np.log(np.asarray(start, dtype=np.float64))

    def f(z: NDArray[np.float64]) -> float:
        return dominant_real(m, float(np.exp(z[0])), float(np.exp(z[1])), kdd)

    best = f(x)
    for _ in range(20):
        res = optimize.minimize(f, x, method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-12})
        if res.fun >= best - 1e-13:
            if res.fun < best:
                best, x = float(res.fun), res.x
            break
        best, x = float(res.fun), res.x
    kp, kd = float(np.exp(x[0])), float(np.exp(x[1]))
    return BestPole(sigma=best, kp=kp, kd=kd, kdd=float(kdd), poles=poles(m, kp, kd, kdd))


def triple_root_gains(m: AxisModel, kdd: float = 0.0) -> BestPole:
    """Closed form of the optimum (module docstring): the triple root at ``−(Ix + l Kdd)/(3 Ix τ)``."""
    i, ll, tau = m.inertia_kg_m2, m.arm_m, m.tau_s
    p = (i + ll * kdd) / (3.0 * i * tau)
    kd = 3.0 * p**2 * i * tau / ll
    kp = p**3 * i * tau / ll
    return BestPole(sigma=-p, kp=kp, kd=kd, kdd=float(kdd), poles=poles(m, kp, kd, kdd))


@dataclass(frozen=True)
class EqualRealCurve:
    """Figs. 5.5-5.6 / 5.8-5.9: for each Kd the Kp whose three poles' real parts are closest."""

    kd: NDArray[np.float64]
    kp: NDArray[np.float64]
    kdd: float
    poles: NDArray[np.complex128]  #: (n, 3), sorted by real part, largest first
    spread: NDArray[np.float64]  #: max − min of the three real parts [1/s]


def equal_real_curve(
    m: AxisModel, kd: Sequence[float] | NDArray[np.float64], kdd: float = 0.0, kp_max: float = 50.0
) -> EqualRealCurve:
    """Minimise the spread of the real parts over ``Kp ∈ (0, kp_max]`` for each ``Kd`` (bounded
    scalar minimisation after a coarse scan, so the global minimum of the scan's basin is taken)."""
    kd = np.asarray(kd, dtype=np.float64)
    kps = np.empty_like(kd)
    ps = np.empty((kd.size, 3), dtype=np.complex128)
    spread = np.empty_like(kd)

    def spr(kp: float, kdv: float) -> float:
        r = np.roots(char_poly(m, kp, kdv, kdd)).real
        return float(r.max() - r.min())

    scan = np.geomspace(1e-4, kp_max, 200)
    for n, kdv in enumerate(kd):
        vals = [spr(float(k), float(kdv)) for k in scan]
        j = int(np.argmin(vals))
        lo, hi = scan[max(j - 1, 0)], scan[min(j + 1, scan.size - 1)]
        res = optimize.minimize_scalar(
            lambda k, kdv=float(kdv): spr(float(k), kdv),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-10},
        )
        kps[n] = float(res.x)
        ps[n] = poles(m, kps[n], float(kdv), kdd)
        spread[n] = float(res.fun)
    return EqualRealCurve(kd=kd, kp=kps, kdd=float(kdd), poles=ps, spread=spread)


def step_response(
    m: AxisModel, kp: float, kd: float, kdd: float = 0.0, t_end_s: float = 5.0, n: int = 1001
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Unit step response of eq. 5.3 / 5.7 (:func:`scipy.signal.step`)."""
    t = np.linspace(0.0, t_end_s, n)
    t, y = signal.step(closed_loop_tf(m, kp, kd, kdd), T=t)
    return np.asarray(t), np.asarray(y)


def settling_time_2pct(poles_: NDArray[np.complex128]) -> float:
    """The usual dominant-pole estimate ``4/|σ_d|`` of the 2 % settling time [s] (inf if unstable)."""
    s = float(np.max(np.real(poles_)))
    return math.inf if s >= 0 else 4.0 / -s
