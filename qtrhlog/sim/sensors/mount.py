"""How the IMU mount filters vibration in the simulator (issue 5, ``simulate --absorber``).

The mount is the three-axis absorber of thesis section 4.5 (:data:`~.params.AbsorberMount`, i.e.
:class:`qtrhlog.models.absorber.ThreeAxisAbsorber`). Physics lives in :mod:`qtrhlog.models.absorber`;
this module only applies it to the simulated vibration.

Why per-sinusoid and not a time-domain filter
    Every vibration source is a sum of sinusoids whose frequency changes slowly (harmonic ``h`` of
    rotor ``i`` has instantaneous frequency ``f = h·|Ω_i(t)|/2π``). A linear mount maps the
    sinusoid ``A·sin(φ(t))`` to ``A·|T(f)|·sin(φ(t) + arg T(f))`` with ``T`` the complex
    base-excitation transmissibility ``X1/Y`` (:func:`qtrhlog.models.absorber.transmissibility_base`;
    acceleration transmissibility equals displacement transmissibility). This is exact for a
    constant frequency in steady state and accurate while the frequency changes little over the
    mount's settling time ``≈ 1/(ζ·2πf)`` (quasi-steady); it costs one complex rational function per
    sample and sinusoid, is independent of the sample rate (no discretisation error, no aliasing of
    the filter) and keeps the analytic phase accumulation of :mod:`.vibration`. Transients of the
    mount at spin-up are not modelled. The rigid-body specific force is *not* filtered: the mount's
    DC gain is 1 and flight motion lies far below the pad resonance (documented approximation: the
    pad's own resonance would slightly amplify any manoeuvre content near it).

Gyro
    The absorbers act on translation. For the gyro's angular vibration the chassis rocks on its pad;
    following :func:`qtrhlog.models.absorber.rotational_params` (the vibration helper's stated
    assumption, used by the offline what-if too, so simulation and what-if agree) the rocking mode is
    the pad alone with the translational pad frequency and damping.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal

from qtrhlog.models.absorber import (
    AbsorberParams,
    ThreeAxisAbsorber,
    TuningMethod,
    lti_base,
    rotational_params,
    three_axis,
    transmissibility_base,
)


@dataclass(frozen=True)
class FastResponse:
    """``T(jω) = num(jω)/den(jω)`` of :func:`qtrhlog.models.absorber.lti_base`, evaluated in real
    arithmetic for large arrays (the simulator evaluates it at every sample of every sinusoid).

    The polynomials come from the model's own state space (:func:`scipy.signal.ss2tf`), so no
    physics is restated here; a test holds this to :func:`transmissibility_base` to 1e-12. With
    ``P(s) = Σ a_k s^k`` and ``s = jω``: ``P(jω) = E(ω²) + jω·O(ω²)``, ``E(x) = Σ a_2m (−1)^m x^m``,
    ``O(x) = Σ a_(2m+1) (−1)^m x^m`` — two short real Horner evaluations per polynomial and one
    complex division, about 4× cheaper than complex arithmetic.
    """

    num_even: tuple[float, ...]
    num_odd: tuple[float, ...]
    den_even: tuple[float, ...]
    den_odd: tuple[float, ...]

    @classmethod
    def of(cls, params: AbsorberParams) -> FastResponse:
        ss = lti_base(params)
        num, den = signal.ss2tf(ss.A, ss.B, ss.C, ss.D)

        def split(c: NDArray[np.float64]) -> tuple[tuple[float, ...], tuple[float, ...]]:
            a = np.asarray(c, dtype=np.float64).ravel()[::-1]  # ascending powers
            even = [a[k] * (-1.0) ** (k // 2) for k in range(0, a.size, 2)]
            odd = [a[k] * (-1.0) ** (k // 2) for k in range(1, a.size, 2)]
            return tuple(even[::-1]), tuple(odd[::-1])  # highest power first, for np.polyval

        ne, no = split(num)
        de, do = split(den)
        return cls(ne, no, de, do)

    def __call__(self, omega_rad_s: ArrayLike) -> NDArray[np.complex128]:
        w = np.asarray(omega_rad_s, dtype=np.float64)
        x = w * w
        a = np.polyval(self.num_even, x) if self.num_even else np.zeros_like(x)
        b = w * np.polyval(self.num_odd, x) if self.num_odd else np.zeros_like(x)
        c = np.polyval(self.den_even, x)
        d = w * np.polyval(self.den_odd, x) if self.den_odd else np.zeros_like(x)
        inv = 1.0 / (c * c + d * d)
        out = np.empty(w.shape, dtype=np.complex128)
        out.real = (a * c + b * d) * inv
        out.imag = (b * c - a * d) * inv
        return out


def axis_responses(mount: ThreeAxisAbsorber, *, gyro: bool) -> list[FastResponse]:
    """The three per-axis responses (accelerometer: the absorber axis; gyro: its rocking stand-in)."""
    ps = [rotational_params(p) if gyro else p for p in mount.axes()]
    return [FastResponse.of(p) for p in ps]


def accel_transmissibility(mount: ThreeAxisAbsorber, axis: int, f_hz: ArrayLike) -> NDArray[np.complex128]:
    """``X1/Y`` of body axis ``axis`` (0, 1, 2 = x, y, z) at ``f_hz`` (any shape)."""
    return transmissibility_base(mount.axes()[axis], f_hz)


def gyro_transmissibility(mount: ThreeAxisAbsorber, axis: int, f_hz: ArrayLike) -> NDArray[np.complex128]:
    """Rocking-mode transmissibility of body axis ``axis`` (pad only; module docstring)."""
    p: AbsorberParams = rotational_params(mount.axes()[axis])
    return transmissibility_base(p, f_hz)


def tuned_mount(
    f_hz: float | ArrayLike,
    *,
    chassis_kg: float = 0.030,
    mass_ratio: float = 0.10,
    pad_f_hz: float | None = None,
    pad_zeta: float = 0.10,
    absorber_zeta: float = 0.05,
    method: TuningMethod = TuningMethod.NOTCH,
) -> ThreeAxisAbsorber:
    """The default ``--absorber`` device: all three absorbers tuned at ``f_hz`` (or one per axis).

    A thin wrapper of :func:`qtrhlog.models.absorber.three_axis` with simulator defaults for a
    hobby-scale device (the thesis gives no numbers): 30 g chassis with the sensor board, 3 g
    absorber weights (``mass_ratio`` 0.1), pad natural frequency a third of the target
    (``pad_f_hz`` None) with damping ratio 0.1, and a lightly damped absorber (ζ₂ = 0.05, so the
    notch is finite and the quasi-steady filtering of this module stays valid; ζ₂ = 0 would give an
    exact zero at ``f_hz``). The scenario tunes it at the dominant rotor frequency, i.e. the hover
    rotor speed ``Ω_hover/2π``.
    """
    f = np.broadcast_to(np.asarray(f_hz, dtype=np.float64), (3,))
    return three_axis(
        chassis_kg,
        f,
        mass_ratio,
        pad_f_hz=pad_f_hz,
        pad_zeta=pad_zeta,
        absorber_zeta=absorber_zeta,
        method=method,
    )
