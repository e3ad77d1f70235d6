"""Fast engine of ``ekf7`` / ``ekf9``: the whole log in one compiled loop (numba, cached).

Per valid sample (gyro finite; ``dt`` from the last valid sample):

1. predict: ``x = f(x, omega_g, dt)``, ``P = F P F^T + Q`` (section 2.3; models in :mod:`.ekf_model`);
2. update with the rows measured this step (``H`` selects states, eq. 4.26 corrected):
   ``S = H P H^T + R``, ``K = P H^T S^-1``, ``x += K (z - H x)``, Joseph form
   ``P = (I - K H) P (I - K H)^T + K R K^T`` (keeps ``P`` symmetric positive definite in floating
   point, unlike ``(I - K H) P``), exactly the algebra of filterpy's ``ExtendedKalmanFilter.update``;
3. renormalise the rows of ``R`` in the state (ERRATA).

Divergence (documented policy: stop cleanly): when the state or ``P`` stops being finite or
``trace(P)`` exceeds ``max_cov_trace``, the kernel stops and returns the sample index; the outputs
from there on are NaN and the runner sets ``AttitudeEstimate.diverged_at_s``. Returns -1 otherwise.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from qtrhlog.estimate._rows import NJIT, accel_ok, finite3, yaw_from_rows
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


@nb.njit(**NJIT)
def predict_cov(P: np.ndarray, F: np.ndarray, Q: np.ndarray, T: np.ndarray) -> None:
    """``P = F P F^T + Q`` in place (``T`` is scratch of P's shape); symmetrised."""
    nx = P.shape[0]
    for i in range(nx):
        for j in range(nx):
            s = 0.0
            for m in range(nx):
                s += F[i, m] * P[m, j]
            T[i, j] = s
    for i in range(nx):
        for j in range(i, nx):
            s = 0.0
            for m in range(nx):
                s += T[i, m] * F[j, m]
            v = s + Q[i, j]
            P[i, j] = v
            P[j, i] = v


@nb.njit(**NJIT)
def _inv_spd(S: np.ndarray, m: int, Si: np.ndarray) -> bool:
    """Inverse of the leading m x m block of a symmetric positive-definite ``S`` (Cholesky)."""
    L = np.zeros((m, m))
    for j in range(m):
        d = S[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            return False
        L[j, j] = math.sqrt(d)
        for i in range(j + 1, m):
            s = S[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    # inverse of L (lower), then Si = L^-T L^-1
    Li = np.zeros((m, m))
    for i in range(m):
        Li[i, i] = 1.0 / L[i, i]
        for j in range(i):
            s = 0.0
            for k in range(j, i):
                s -= L[i, k] * Li[k, j]
            Li[i, j] = s / L[i, i]
    for i in range(m):
        for j in range(m):
            s = 0.0
            for k in range(max(i, j), m):
                s += Li[k, i] * Li[k, j]
            Si[i, j] = s
    return True


@nb.njit(**NJIT)
def update_selected(
    x: np.ndarray,
    P: np.ndarray,
    sel: np.ndarray,
    m: int,
    z: np.ndarray,
    rdiag: np.ndarray,
    K: np.ndarray,
    T: np.ndarray,
) -> bool:
    """Kalman update with ``H`` = rows ``sel[:m]`` of the identity and diagonal ``R`` (Joseph form).

    ``K`` (nx, >=m) and ``T`` (nx, nx) are scratch. Returns False if ``S`` is not positive definite.
    """
    nx = x.shape[0]
    S = np.empty((m, m))
    for i in range(m):
        for j in range(m):
            S[i, j] = P[sel[i], sel[j]]
        S[i, i] += rdiag[i]
    Si = np.empty((m, m))
    if not _inv_spd(S, m, Si):
        return False
    # K = P H^T S^-1
    for i in range(nx):
        for j in range(m):
            s = 0.0
            for k in range(m):
                s += P[i, sel[k]] * Si[k, j]
            K[i, j] = s
    y = np.empty(m)
    for j in range(m):
        y[j] = z[j] - x[sel[j]]
    for i in range(nx):
        s = 0.0
        for j in range(m):
            s += K[i, j] * y[j]
        x[i] += s
    # T = (I - K H) P = P - K P[sel, :]
    for i in range(nx):
        for j in range(nx):
            s = P[i, j]
            for k in range(m):
                s -= K[i, k] * P[sel[k], j]
            T[i, j] = s
    # P = T (I - K H)^T + K R K^T = T - T[:, sel] K^T + K R K^T
    for i in range(nx):
        for j in range(i, nx):
            s = T[i, j]
            for k in range(m):
                s += -T[i, sel[k]] * K[j, k] + K[i, k] * rdiag[k] * K[j, k]
            P[i, j] = s
            P[j, i] = s
    return True


@nb.njit(**NJIT)
def _healthy(x: np.ndarray, P: np.ndarray, max_trace: float) -> bool:
    tr = 0.0
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return False
        tr += P[i, i]
        for j in range(x.shape[0]):
            if not math.isfinite(P[i, j]):
                return False
    return tr <= max_trace


@nb.njit(**NJIT)
def ekf7_kernel(
    t_s: np.ndarray,
    gyro: np.ndarray,
    acc: np.ndarray,
    mag: np.ndarray,
    prm: np.ndarray,
    x0: np.ndarray,
    P0: np.ndarray,
    r2_0: np.ndarray,
    k0: int,
    out_euler: np.ndarray,
    out_bias: np.ndarray,
    out_pdiag: np.ndarray,
) -> int:
    n = t_s.shape[0]
    nx = 7
    x = x0.copy()
    xn = np.empty(nx)
    P = P0.copy()
    F = np.empty((nx, nx))
    Q = np.empty((nx, nx))
    T = np.empty((nx, nx))
    K = np.empty((nx, 4))
    sel = np.empty(4, dtype=np.int64)
    z = np.empty(4)
    rd = np.empty(4)
    r2 = r2_0.copy()
    r2n = np.empty(3)
    g = prm[P_G]
    t_last = t_s[k0]
    diverged = -1
    for k in range(n):
        if k < k0 or diverged >= 0:
            for j in range(3):
                out_euler[k, j] = np.nan
                out_bias[k, j] = np.nan
            for j in range(nx):
                out_pdiag[k, j] = np.nan
            continue
        w = gyro[k]
        if k > k0 and finite3(w):
            dt = t_s[k] - t_last
            t_last = t_s[k]
            have_mag = ekf7_r2_source(x, mag[k], r2, r2n)
            r2[0] = r2n[0]
            r2[1] = r2n[1]
            r2[2] = r2n[2]
            ekf7_F(x, w, r2[1], r2[2], dt, F)
            ekf7_Q(x, r2[1], r2[2], dt, prm, Q)
            ekf7_f(x, w, r2[1], r2[2], dt, xn)
            x[:] = xn
            predict_cov(P, F, Q, T)
            use_acc = accel_ok(acc[k], g, prm[P_GATE])
            m = ekf7_measurement(x, r2, have_mag, acc[k], use_acc, g, prm, sel, z, rd)
            ok = True
            if m > 0:
                ok = update_selected(x, P, sel, m, z, rd, K, T)
            ekf7_renormalise(x)
            if not ok or not _healthy(x, P, prm[P_MAXTR]):
                diverged = k
                for j in range(3):
                    out_euler[k, j] = np.nan
                    out_bias[k, j] = np.nan
                for j in range(nx):
                    out_pdiag[k, j] = np.nan
                continue
        rho3 = x[1:4]
        s = min(1.0, max(-1.0, -x[1]))
        out_euler[k, 0] = math.atan2(x[2], x[3])
        out_euler[k, 1] = math.asin(s)
        out_euler[k, 2] = yaw_from_rows(x[0], r2[1], r2[2], rho3)
        for j in range(3):
            out_bias[k, j] = x[4 + j]
        for j in range(nx):
            out_pdiag[k, j] = P[j, j]
    return diverged


@nb.njit(**NJIT)
def ekf9_kernel(
    t_s: np.ndarray,
    gyro: np.ndarray,
    acc: np.ndarray,
    mag: np.ndarray,
    prm: np.ndarray,
    x0: np.ndarray,
    P0: np.ndarray,
    k0: int,
    out_euler: np.ndarray,
    out_bias: np.ndarray,
    out_pdiag: np.ndarray,
) -> int:
    n = t_s.shape[0]
    nx = 9
    x = x0.copy()
    xn = np.empty(nx)
    P = P0.copy()
    F = np.empty((nx, nx))
    Q = np.empty((nx, nx))
    T = np.empty((nx, nx))
    K = np.empty((nx, 6))
    sel = np.empty(6, dtype=np.int64)
    z = np.empty(6)
    rd = np.empty(6)
    g = prm[P_G]
    t_last = t_s[k0]
    diverged = -1
    for k in range(n):
        if k < k0 or diverged >= 0:
            for j in range(3):
                out_euler[k, j] = np.nan
                out_bias[k, j] = np.nan
            for j in range(nx):
                out_pdiag[k, j] = np.nan
            continue
        w = gyro[k]
        if k > k0 and finite3(w):
            dt = t_s[k] - t_last
            t_last = t_s[k]
            ekf9_F(x, w, dt, F)
            ekf9_Q(x, dt, prm, Q)
            ekf9_f(x, w, dt, xn)
            x[:] = xn
            predict_cov(P, F, Q, T)
            use_acc = accel_ok(acc[k], g, prm[P_GATE])
            m = ekf9_measurement(x, mag[k], acc[k], use_acc, g, prm, sel, z, rd)
            ok = True
            if m > 0:
                ok = update_selected(x, P, sel, m, z, rd, K, T)
            ekf9_renormalise(x)
            if not ok or not _healthy(x, P, prm[P_MAXTR]):
                diverged = k
                for j in range(3):
                    out_euler[k, j] = np.nan
                    out_bias[k, j] = np.nan
                for j in range(nx):
                    out_pdiag[k, j] = np.nan
                continue
        s = min(1.0, max(-1.0, -x[3]))
        out_euler[k, 0] = math.atan2(x[4], x[5])
        out_euler[k, 1] = math.asin(s)
        out_euler[k, 2] = yaw_from_rows(x[0], x[1], x[2], x[3:6])
        for j in range(3):
            out_bias[k, j] = x[6 + j]
        for j in range(nx):
            out_pdiag[k, j] = P[j, j]
    return diverged
