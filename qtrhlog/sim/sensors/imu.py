"""The simulated IMU: gyro (eq. 4.12) and accelerometer (eq. 4.1, corrected) over a whole trajectory.

See :func:`measure_imu` for the measurement equations and :mod:`.noise` for the noise-density
convention.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtrhlog.conventions import G_M_S2, specific_force_B
from qtrhlog.errors import UsageError
from qtrhlog.sim.sensors.noise import quantise, random_walk, sample_interval_s, saturate, spawn, white_noise
from qtrhlog.sim.sensors.params import ImuParams
from qtrhlog.sim.sensors.vibration import rotor_vibration, vibrator_vibration


def _ro(a: NDArray[np.float64]) -> NDArray[np.float64]:
    a = np.ascontiguousarray(a)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class ImuMeasurement:
    """What :func:`measure_imu` returns; arrays are ``(n, 3)`` in the sensor's axes and read-only.

    ``gyro_rad_s`` and ``accel_m_s2`` are the sensor outputs (what a log holds). The rest is
    simulation truth for tests and the truth streams: ``gyro_bias_rad_s`` is ``b(t)`` of eq. 4.12
    (the ``/truth/gyro_bias`` stream), ``accel_bias_m_s2`` the accelerometer bias, the
    ``*_vibration_*`` arrays the vibration reaching the sensor (body axes, after the mount, before
    misalignment and scale), and ``*_clip_count`` the per-axis number of saturated samples.
    """

    gyro_rad_s: NDArray[np.float64]
    accel_m_s2: NDArray[np.float64]
    gyro_bias_rad_s: NDArray[np.float64]
    accel_bias_m_s2: NDArray[np.float64] | None = None
    accel_vibration_m_s2: NDArray[np.float64] | None = None
    gyro_vibration_rad_s: NDArray[np.float64] | None = None
    accel_clip_count: tuple[int, int, int] = (0, 0, 0)
    gyro_clip_count: tuple[int, int, int] = (0, 0, 0)


def _check(a: ArrayLike, shape: tuple[int, ...], name: str) -> NDArray[np.float64]:
    x = np.asarray(a, dtype=np.float64)
    if x.shape != shape:
        raise UsageError(f"measure_imu: {name} must have shape {shape}, got {x.shape}")
    return x


def measure_imu(
    t_s: ArrayLike,
    R_WB: ArrayLike,
    accel_W_m_s2: ArrayLike,
    omega_B_rad_s: ArrayLike,
    rotor_speed_rad_s: ArrayLike | None,
    params: ImuParams,
    rng: np.random.Generator,
    g_m_s2: float = G_M_S2,
) -> ImuMeasurement:
    """Simulate the IMU for a whole uniformly sampled trajectory (vectorised, no per-sample Python).

    Inputs: times ``t_s`` (n,), attitude ``R_WB`` (n, 3, 3), the body's *kinematic* acceleration
    in W ``accel_W_m_s2`` (n, 3), the body rate ``omega_B_rad_s`` (n, 3), rotor speeds
    ``rotor_speed_rad_s`` (n, k) or None (no rotors: rig, or motors not simulated).

    Gyro (eq. 4.12, ``ω_g = ω + b(t) + n``, extended)::

        gyro = sat(q((1 + s_g) ⊙ (M_g·ω_B + v_g) + b_g(t) + n_g))

    Accelerometer (eq. 4.1 corrected per ERRATA: specific force ``f_B = R_WBᵀ(a_W − g_W)``,
    :func:`qtrhlog.conventions.specific_force_B`; eq. 7.1 misalignment)::

        accel = sat(q((1 + s_a) ⊙ (R_mis·(f_B + v_a)) + b_a(t) + n_a))

    * ``R_mis = ImuParams.R_mis`` rotates body axes into the sensor's axes, so at rest with no
      other error ``accel = R_mis @ (g·[r31, r32, r33])`` and eq. 7.1's correction
      ``acc_corrected = R_correction·acc`` is recovered with ``R_correction = R_misᵀ``
      (``ImuParams.R_correction``); with scale and bias errors the full inverse is
      ``R_misᵀ·((acc − b_a) ⊘ (1 + s_a))``. ``M_g = R_mis`` if ``misalign_gyro`` else ``I``.
    * ``b_g(t)``, ``b_a(t)``: turn-on bias (fixed part + Gaussian part) plus a random walk;
      ``n_g``, ``n_a``: white noise. Convention: density ``N`` → per-sample ``σ = N·√f_s``; walk
      density ``K`` → per-sample step ``σ = K/√f_s`` (:mod:`.noise`).
    * ``v_a``, ``v_g``: rotor vibration at each rotor's frequency and harmonics with phase
      ``∫Ω dt`` and amplitude ``∝ Ω²``, plus the vibrator, filtered by the absorber mount if any
      (:mod:`.vibration`, :mod:`.mount`). Exactly zero with rotors at rest and the vibrator off.
    * ``q``: rounding to the LSB; ``sat``: clipping at ± range (counts in the result).

    Randomness: ``rng`` is advanced by one fixed draw that seeds independent child generators for
    the gyro turn-on bias, gyro walk, gyro noise, accelerometer bias, accelerometer noise, rotor
    vibration and vibrator (:func:`.noise.spawn`), so e.g. ``--no-vibration`` keeps the same noise
    for the same seed.
    """
    t = np.asarray(t_s, dtype=np.float64)
    dt = sample_interval_s(t)
    n = t.size
    R = _check(R_WB, (n, 3, 3), "R_WB")
    a_W = _check(accel_W_m_s2, (n, 3), "accel_W_m_s2")
    w_B = _check(omega_B_rad_s, (n, 3), "omega_B_rad_s")
    omega_r = None
    if rotor_speed_rad_s is not None:
        omega_r = np.asarray(rotor_speed_rad_s, dtype=np.float64)
        if omega_r.ndim != 2 or omega_r.shape[0] != n:
            raise UsageError(f"measure_imu: rotor_speed_rad_s must have shape ({n}, k), got {omega_r.shape}")
    p = params
    r_gb, r_gw, r_gn, r_ab, r_an, r_rv, r_vb = spawn(rng, 7)

    # vibration at the sensor (body axes)
    vib_a = np.zeros((n, 3))
    vib_g = np.zeros((n, 3))
    if omega_r is not None:
        va, vg = rotor_vibration(t, omega_r, p, r_rv)
        vib_a += va
        vib_g += vg
    if p.vibrator_on_s is not None:
        va, vg = vibrator_vibration(t, p, r_vb)
        vib_a += va
        vib_g += vg

    R_mis = p.R_mis

    # gyro, eq. 4.12
    b_g0 = np.asarray(p.gyro_bias_rad_s) + p.gyro_bias_sigma_rad_s * r_gb.standard_normal(3)
    b_g = random_walk(r_gw, n, b_g0, p.gyro_bias_random_walk_rad_s2_sqrt_hz, dt)
    w_S = w_B @ R_mis.T if p.misalign_gyro else w_B
    gyro = (1.0 + np.asarray(p.gyro_scale_error)) * (w_S + vib_g) + b_g
    gyro += white_noise(r_gn, (n, 3), p.gyro_noise_density_rad_s_sqrt_hz, dt)
    gyro, gyro_clip = saturate(quantise(gyro, p.gyro_lsb_rad_s), p.gyro_range_rad_s)

    # accelerometer, eq. 4.1 corrected + eq. 7.1 misalignment
    f_B = specific_force_B(R, a_W, g_m_s2)
    b_a0 = np.asarray(p.accel_bias_m_s2) + p.accel_bias_sigma_m_s2 * r_ab.standard_normal(3)
    b_a = random_walk(r_ab, n, b_a0, p.accel_bias_random_walk_m_s3_sqrt_hz, dt)
    acc = (1.0 + np.asarray(p.accel_scale_error)) * ((f_B + vib_a) @ R_mis.T) + b_a
    acc += white_noise(r_an, (n, 3), p.accel_noise_density_m_s2_sqrt_hz, dt)
    acc, acc_clip = saturate(quantise(acc, p.accel_lsb_m_s2), p.accel_range_m_s2)

    return ImuMeasurement(
        gyro_rad_s=_ro(gyro),
        accel_m_s2=_ro(acc),
        gyro_bias_rad_s=_ro(b_g),
        accel_bias_m_s2=_ro(b_a),
        accel_vibration_m_s2=_ro(vib_a),
        gyro_vibration_rad_s=_ro(vib_g),
        accel_clip_count=tuple(int(c) for c in acc_clip),  # type: ignore[arg-type]
        gyro_clip_count=tuple(int(c) for c in gyro_clip),  # type: ignore[arg-type]
    )
