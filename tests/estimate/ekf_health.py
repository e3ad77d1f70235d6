"""Numerical-health harness for the EKFs, shared by ``test_ekf_health.py`` (1e5 steps, CI) and
``bench/ekf_health.py`` (1e7 steps).

:func:`health7` / :func:`health9` run the same step as :func:`qtrhlog.estimate.ekf_fast.ekf7_kernel`
/ ``ekf9_kernel`` -- the same compiled predict, sequential Joseph update, renormalisation and
divergence test, called in the same order -- and after every step check what the kernels only
expose through ``diag(P)``:

* ``P`` symmetric: ``max |P - P^T| / max |P|``;
* ``P`` positive definite: a Cholesky factorisation succeeds (count and first failing step);
* the rotation rows stay orthonormal: ``| |r3| - 1 |`` and, for ekf9, ``| |r2| - 1 |``, ``|r2 . r3|``;
* ``trace(P)`` (largest seen).

State (``x``, ``P``, ``r2``, ``t_last``) is passed in and updated in place, so a long run is fed
in chunks with bounded memory. ``test_ekf_health.py`` holds the harness equal to the kernels'
outputs, so it cannot drift from what qtrhlog actually runs.

:func:`adversarial_chunk` makes hostile input: dt jitter of ±50 %, gyro spikes at the ±2000 deg/s
range, accelerometer segments saturated at ±16 g, vertical-nose stretches (pitch ±90°), NaN
samples, gaps of 10 s and 120 s, and a magnetometer that drops out.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from qtrhlog.estimate._rows import accel_ok, finite3
from qtrhlog.estimate.ekf_fast import _healthy7, _healthy9, _predict7, _predict9, _update7, _update9
from qtrhlog.estimate.ekf_model import (
    P_G,
    P_GATE,
    P_MAXTR,
    ekf7_F,
    ekf7_f,
    ekf7_measurement,
    ekf7_Q,
    ekf7_r2_source,
    ekf7_renormalise,
    ekf9_F,
    ekf9_f,
    ekf9_measurement,
    ekf9_Q,
    ekf9_renormalise,
)

#: stats vector layout
S_ASYM, S_NOT_PD, S_FIRST_NOT_PD, S_R3, S_R2, S_R2R3, S_TRACE, S_STEPS, S_DIVERGED = range(9)
N_STATS = 9


def new_stats() -> np.ndarray:
    s = np.zeros(N_STATS)
    s[S_FIRST_NOT_PD] = -1.0
    s[S_DIVERGED] = -1.0
    return s


@nb.njit(cache=True)
def _check(P: np.ndarray, L: np.ndarray, stats: np.ndarray, k_global: float) -> None:
    nx = P.shape[0]
    big = 0.0
    asym = 0.0
    tr = 0.0
    for i in range(nx):
        tr += P[i, i]
        for j in range(nx):
            big = max(big, abs(P[i, j]))
            asym = max(asym, abs(P[i, j] - P[j, i]))
    if big > 0.0:
        stats[S_ASYM] = max(stats[S_ASYM], asym / big)
    stats[S_TRACE] = max(stats[S_TRACE], tr)
    # Cholesky: P = L L^T exists iff P is (numerically) positive definite
    pd = True
    for j in range(nx):
        s = P[j, j]
        for m in range(j):
            s -= L[j, m] * L[j, m]
        if not (s > 0.0):
            pd = False
            break
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, nx):
            s = P[i, j]
            for m in range(j):
                s -= L[i, m] * L[j, m]
            L[i, j] = s / L[j, j]
    if not pd:
        stats[S_NOT_PD] += 1.0
        if stats[S_FIRST_NOT_PD] < 0:
            stats[S_FIRST_NOT_PD] = k_global
    stats[S_STEPS] += 1.0


@nb.njit(cache=True)
def health7(t_s, gyro, acc, mag, prm, x, P, r2, t_last, k0, k_offset, out_rows, out_bias, out_pdiag, stats):  # noqa: ANN001, ANN201
    """ekf7 over one chunk (the loop of ``ekf7_kernel``), checking ``P`` and the rows every step.

    ``t_last`` is a 1-element array (in/out); ``k0`` the initialisation sample (-1 for a
    continuation chunk); ``k_offset`` the chunk's first global sample index. Returns the local
    divergence index or -1 (the caller stops feeding chunks after a divergence)."""
    n = t_s.shape[0]
    nx = 7
    xn = np.empty(nx)
    F = np.empty((nx, nx))
    Q = np.empty((nx, nx))
    T = np.empty((nx, nx))
    L = np.zeros((nx, nx))
    nz = np.empty((nx * nx, 2), dtype=np.int64)
    kv = np.empty(nx)
    W = np.empty((6, 3))
    sel = np.empty(6, dtype=np.int64)
    z = np.empty(6)
    rd = np.empty(6)
    r2n = np.empty(3)
    g = prm[P_G]
    if k0 >= 0:
        t_last[0] = t_s[k0]
    for k in range(n):
        if k < k0:
            continue
        w = gyro[k]
        if k > k0 and finite3(w):
            dt = t_s[k] - t_last[0]
            t_last[0] = t_s[k]
            have_mag = ekf7_r2_source(x, mag[k], w, dt, r2, r2n)
            r2[0] = r2n[0]
            r2[1] = r2n[1]
            r2[2] = r2n[2]
            ekf7_F(x, w, r2[1], r2[2], dt, F)
            ekf7_Q(x, r2[1], r2[2], dt, prm, Q, W)
            ekf7_f(x, w, r2[1], r2[2], dt, xn)
            x[:] = xn
            _predict7(P, F, Q, T, nz)
            use_acc = accel_ok(acc[k], g, prm[P_GATE])
            m = ekf7_measurement(x, r2, have_mag, acc[k], use_acc, g, prm, sel, z, rd)
            ok = True
            if m > 0:
                ok = _update7(x, P, sel, m, z, rd, kv, T)
            ekf7_renormalise(x)
            if not ok or not _healthy7(x, P, prm[P_MAXTR]):
                stats[S_DIVERGED] = k_offset + k
                return k
            _check(P, L, stats, k_offset + k)
            r3n = math.sqrt(x[1] * x[1] + x[2] * x[2] + x[3] * x[3])
            stats[S_R3] = max(stats[S_R3], abs(r3n - 1.0))
        out_rows[k, 0] = x[0]
        out_rows[k, 1] = r2[1]
        out_rows[k, 2] = r2[2]
        for j in range(3):
            out_rows[k, 3 + j] = x[1 + j]
            out_bias[k, j] = x[4 + j]
        for j in range(nx):
            out_pdiag[k, j] = P[j, j]
    return -1


@nb.njit(cache=True)
def health9(t_s, gyro, acc, mag, prm, x, P, t_last, k0, k_offset, out_rows, out_bias, out_pdiag, stats):  # noqa: ANN001, ANN201
    """ekf9 over one chunk (the loop of ``ekf9_kernel``); see :func:`health7`."""
    n = t_s.shape[0]
    nx = 9
    xn = np.empty(nx)
    F = np.empty((nx, nx))
    Q = np.empty((nx, nx))
    T = np.empty((nx, nx))
    L = np.zeros((nx, nx))
    nz = np.empty((nx * nx, 2), dtype=np.int64)
    kv = np.empty(nx)
    W = np.empty((6, 3))
    sel = np.empty(6, dtype=np.int64)
    z = np.empty(6)
    rd = np.empty(6)
    r2 = np.empty(3)
    g = prm[P_G]
    if k0 >= 0:
        t_last[0] = t_s[k0]
    for k in range(n):
        if k < k0:
            continue
        w = gyro[k]
        if k > k0 and finite3(w):
            dt = t_s[k] - t_last[0]
            t_last[0] = t_s[k]
            ekf9_F(x, w, dt, F)
            ekf9_Q(x, dt, prm, Q, W)
            ekf9_f(x, w, dt, xn)
            x[:] = xn
            _predict9(P, F, Q, T, nz)
            use_acc = accel_ok(acc[k], g, prm[P_GATE])
            m = ekf9_measurement(x, mag[k], acc[k], use_acc, g, prm, sel, z, rd, r2)
            ok = True
            if m > 0:
                ok = _update9(x, P, sel, m, z, rd, kv, T)
            ekf9_renormalise(x)
            if not ok or not _healthy9(x, P, prm[P_MAXTR]):
                stats[S_DIVERGED] = k_offset + k
                return k
            _check(P, L, stats, k_offset + k)
            n2 = math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
            n3 = math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5])
            stats[S_R2] = max(stats[S_R2], abs(n2 - 1.0))
            stats[S_R3] = max(stats[S_R3], abs(n3 - 1.0))
            stats[S_R2R3] = max(stats[S_R2R3], abs(x[0] * x[3] + x[1] * x[4] + x[2] * x[5]))
        for j in range(6):
            out_rows[k, j] = x[j]
        for j in range(3):
            out_bias[k, j] = x[6 + j]
        for j in range(nx):
            out_pdiag[k, j] = P[j, j]
    return -1


def adversarial_chunk(
    rng: np.random.Generator, n: int, t0_s: float, *, dt_s: float = 0.004, g: float = 9.81
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(t_s, gyro_rad_s, accel_m_s2, mag_T)`` of ``n`` hostile samples starting after ``t0_s``.

    A slowly tumbling vehicle (rates up to ~3 rad/s, attitude integrated so the accelerometer and
    magnetometer are consistent with the gyro between the events), plus the events listed in the
    module docstring.
    """
    from scipy.spatial.transform import Rotation

    dt = dt_s * (1.0 + 0.5 * rng.uniform(-1.0, 1.0, n))  # ±50 % jitter
    for k in rng.choice(n, size=max(1, n // 200_000), replace=False):
        dt[k] = 10.0  # logging pause
    if n >= 100_000:
        dt[rng.integers(n)] = 120.0  # a long gap
    t = t0_s + np.cumsum(dt)
    # smooth body rates: sum of random sinusoids, up to ~3 rad/s
    f = rng.uniform(0.05, 1.5, (3, 3))
    a = rng.uniform(0.2, 1.0, (3, 3))
    ph = rng.uniform(0, 2 * np.pi, (3, 3))
    tt = t - t0_s
    w = np.stack(
        [(a[i] * np.sin(2 * np.pi * f[i] * tt[:, None] + ph[i])).sum(axis=1) for i in range(3)], axis=1
    )
    # attitude by integrating the true rates (first-order quaternion steps, renormalised)
    R = _integrate(w, np.minimum(dt, 0.01), Rotation.from_rotvec(rng.normal(0, 0.5, 3)).as_quat())
    # vertical-nose stretches: R_WB with the body x axis along +-z (pitch -+90 deg)
    for _ in range(max(1, n // 100_000)):
        k = int(rng.integers(0, max(1, n - 2000)))
        sign = rng.choice([-1.0, 1.0])
        R[k : k + 2000] = Rotation.from_euler("ZYX", [0.3, sign * (np.pi / 2 - 1e-7), 0.2]).as_matrix()
        w[k : k + 2000] = 0.0
    acc = g * R[:, 2, :] + rng.normal(0, 0.05, (n, 3))  # specific force at rest-ish: g * r3
    mag_W = np.array([0.0, 2e-5, -4.5e-5])
    mag = np.einsum("nji,j->ni", R, mag_W) + rng.normal(0, 5e-7, (n, 3))
    gyro = w + rng.normal(0, 0.01, (n, 3)) + np.array([0.01, -0.02, 0.005])
    # events
    spikes = rng.choice(n, size=max(1, n // 1000), replace=False)
    gyro[spikes, rng.integers(0, 3, spikes.size)] = rng.choice([-34.9, 34.9], spikes.size)  # ±2000 deg/s
    for _ in range(max(1, n // 20_000)):
        k = int(rng.integers(0, max(1, n - 300)))
        acc[k : k + 300] = np.clip(acc[k : k + 300] * 40.0, -16 * g, 16 * g)  # ±16 g clipped
    bad = rng.choice(n, size=max(1, n // 10_000), replace=False)
    gyro[bad[: bad.size // 2]] = np.nan
    acc[bad[bad.size // 2 :]] = np.nan
    for _ in range(max(1, n // 50_000)):
        k = int(rng.integers(0, max(1, n - 5000)))
        mag[k : k + 5000] = np.nan  # magnetometer drop-out
    return t, np.ascontiguousarray(gyro), np.ascontiguousarray(acc), np.ascontiguousarray(mag)


@nb.njit(cache=True)
def _integrate(w: np.ndarray, dt: np.ndarray, q0_xyzw: np.ndarray) -> np.ndarray:
    """``R_WB`` (n, 3, 3) from body rates: ``q_{k+1} = q_k (x) [w dt / 2, 1]``, normalised."""
    n = w.shape[0]
    R = np.empty((n, 3, 3))
    x, y, z, s = q0_xyzw[0], q0_xyzw[1], q0_xyzw[2], q0_xyzw[3]
    for k in range(n):
        nq = math.sqrt(x * x + y * y + z * z + s * s)
        x, y, z, s = x / nq, y / nq, z / nq, s / nq
        R[k, 0, 0] = 1 - 2 * (y * y + z * z)
        R[k, 0, 1] = 2 * (x * y - z * s)
        R[k, 0, 2] = 2 * (x * z + y * s)
        R[k, 1, 0] = 2 * (x * y + z * s)
        R[k, 1, 1] = 1 - 2 * (x * x + z * z)
        R[k, 1, 2] = 2 * (y * z - x * s)
        R[k, 2, 0] = 2 * (x * z - y * s)
        R[k, 2, 1] = 2 * (y * z + x * s)
        R[k, 2, 2] = 1 - 2 * (x * x + y * y)
        a, b, c = 0.5 * w[k, 0] * dt[k], 0.5 * w[k, 1] * dt[k], 0.5 * w[k, 2] * dt[k]
        x, y, z, s = (
            s * a + x + y * c - z * b,
            s * b - x * c + y + z * a,
            s * c + x * b - y * a + z,
            s - x * a - y * b - z * c,
        )
    return R


def run_health(nx: int, n_steps: int, rng: np.random.Generator, *, chunk: int = 1_000_000, params=None):  # noqa: ANN001, ANN201
    """Run ekf7 (``nx=7``) or ekf9 over ``n_steps`` adversarial samples; returns (stats, t_end_s).

    Initialised as :func:`qtrhlog.estimate.registry._run_ekf` does (``initial_rows``, ``ekf*_initial``).
    """
    from qtrhlog.conventions import ns_from_seconds
    from qtrhlog.estimate import EkfParams, inputs_from_arrays
    from qtrhlog.estimate.ekf_params import ekf7_initial, ekf9_initial
    from qtrhlog.estimate.inputs import initial_rows

    p = params or EkfParams()
    prm = p.vector()
    stats = new_stats()
    t_last = np.zeros(1)
    x = P = r2 = None
    t0 = 0.0
    done = 0
    while done < n_steps:
        m = min(chunk, n_steps - done)
        t, gyro, acc, mag = adversarial_chunk(rng, m, t0)
        k0 = -1
        if x is None:
            inp = inputs_from_arrays(ns_from_seconds(t), gyro, acc, mag)
            rho2, rho3, k0 = initial_rows(inp, p.init_samples)
            x, P = (ekf7_initial if nx == 7 else ekf9_initial)(p, rho2, rho3)
            x, P, r2 = x.copy(), P.copy(), rho2.copy()
        rows, bias, pdiag = np.empty((m, 6)), np.empty((m, 3)), np.empty((m, nx))
        if nx == 7:
            div = health7(t, gyro, acc, mag, prm, x, P, r2, t_last, k0, done, rows, bias, pdiag, stats)
        else:
            div = health9(t, gyro, acc, mag, prm, x, P, t_last, k0, done, rows, bias, pdiag, stats)
        done += m
        t0 = float(t[-1])
        if div >= 0:
            break
    return stats, t0
