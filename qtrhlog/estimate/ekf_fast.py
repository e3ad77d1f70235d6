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
from typing import Any

import numba as nb
import numpy as np

from qtrhlog.estimate._rows import NJIT, accel_ok, finite3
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
def _inv_spd(S: np.ndarray, m: int, Si: np.ndarray, L: np.ndarray, Li: np.ndarray) -> bool:
    """Inverse of the leading m x m block of a symmetric positive-definite ``S`` (Cholesky).

    ``L``, ``Li`` are scratch of at least m x m. False if ``S`` is not positive definite.
    """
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
    # inverse of L (lower triangular), then Si = L^-T L^-1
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


def _make_predict(nx: int) -> Any:
    """``P = F P F^T + Q`` specialised to ``nx`` states (see :func:`_make_update`).

    With ``F = I + E``: ``F P F^T = P + E P + (E P)^T + (E P) E^T``; ``T = E P`` is formed from the
    nonzeros of ``E`` only (ekf7: 16 of 49 entries, ekf9: 30 of 81), ~3x fewer operations than
    the dense product. ``T`` (nx, nx) and ``nz`` (nx*nx, 2) are scratch; the result is symmetric.
    """

    @nb.njit(**NJIT)
    def predict_cov(P: np.ndarray, F: np.ndarray, Q: np.ndarray, T: np.ndarray, nz: np.ndarray) -> None:
        cnt = 0
        for i in range(nx):
            for m in range(nx):
                if i != m and F[i, m] != 0.0:
                    nz[cnt, 0] = i
                    nz[cnt, 1] = m
                    cnt += 1
        for i in range(nx):
            for j in range(nx):
                T[i, j] = 0.0
        for c in range(cnt):
            i = nz[c, 0]
            m = nz[c, 1]
            e = F[i, m]
            for j in range(nx):
                T[i, j] += e * P[m, j]
        for i in range(nx):
            for j in range(nx):
                P[i, j] = P[i, j] + T[i, j] + T[j, i] + Q[i, j]
        for c in range(cnt):
            j = nz[c, 0]
            m = nz[c, 1]
            e = F[j, m]
            for i in range(nx):
                P[i, j] += T[i, m] * e
        for i in range(nx):
            for j in range(i + 1, nx):
                v = 0.5 * (P[i, j] + P[j, i])
                P[i, j] = v
                P[j, i] = v

    return predict_cov


def _make_update(nx: int, m: int) -> Any:
    """Kalman update specialised to ``nx`` states and ``m`` measured rows.

    Both sizes are compile-time constants inside the closure, so every loop has a known trip count
    and the compiler unrolls/vectorises it (measured ~2.5x faster on a 7x7 product than loops over
    ``P.shape[0]``).
    """

    @nb.njit(**NJIT)
    def update_selected(
        x: np.ndarray,
        P: np.ndarray,
        sel: np.ndarray,
        z: np.ndarray,
        rdiag: np.ndarray,
        K: np.ndarray,
        T: np.ndarray,
        work: np.ndarray,
    ) -> bool:
        """Update with ``H`` = rows ``sel[:m]`` of the identity, diagonal ``R``, Joseph form
        ``P = (I - K H) P (I - K H)^T + K R K^T``. ``K`` (nx, >=m), ``T`` (nx, nx), ``work``
        (5, >=m, >=m) are scratch. False if ``S`` is not positive definite (divergence)."""
        S = work[0]
        Si = work[1]
        L = work[2]
        Li = work[3]
        y = work[4, 0]
        for i in range(m):
            for j in range(m):
                S[i, j] = P[sel[i], sel[j]]
            S[i, i] += rdiag[i]
        if not _inv_spd(S, m, Si, L, Li):
            return False
        for i in range(nx):  # K = P H^T S^-1
            for j in range(m):
                s = 0.0
                for k in range(m):
                    s += P[i, sel[k]] * Si[k, j]
                K[i, j] = s
        for j in range(m):
            y[j] = z[j] - x[sel[j]]
        for i in range(nx):
            s = 0.0
            for j in range(m):
                s += K[i, j] * y[j]
            x[i] += s
        for i in range(nx):  # T = (I - K H) P = P - K P[sel, :]
            for j in range(nx):
                s = P[i, j]
                for k in range(m):
                    s -= K[i, k] * P[sel[k], j]
                T[i, j] = s
        for i in range(nx):  # P = T (I - K H)^T + K R K^T = T - T[:, sel] K^T + K R K^T
            for j in range(nx):
                s = T[i, j]
                for k in range(m):
                    s += (K[i, k] * rdiag[k] - T[i, sel[k]]) * K[j, k]
                P[i, j] = s
        for i in range(nx):
            for j in range(i + 1, nx):
                v = 0.5 * (P[i, j] + P[j, i])
                P[i, j] = v
                P[j, i] = v
        return True

    return update_selected


def _make_healthy(nx: int) -> Any:
    @nb.njit(**NJIT)
    def healthy(x: np.ndarray, P: np.ndarray, max_trace: float) -> bool:
        """Finite state and covariance diagonal, ``trace(P) <= max_trace`` (a NaN anywhere in
        ``P`` reaches the diagonal within a step through ``F P F^T``)."""
        tr = 0.0
        for i in range(nx):
            if not (math.isfinite(x[i]) and math.isfinite(P[i, i])):
                return False
            tr += P[i, i]
        return tr <= max_trace

    return healthy


_predict7, _predict9 = _make_predict(7), _make_predict(9)
_healthy7, _healthy9 = _make_healthy(7), _make_healthy(9)
# measured rows: ekf7 mag only (1), acc only (3), both (4); ekf9 mag or acc (3), both (6)
_upd7_1, _upd7_3, _upd7_4 = _make_update(7, 1), _make_update(7, 3), _make_update(7, 4)
_upd9_3, _upd9_6 = _make_update(9, 3), _make_update(9, 6)


@nb.njit(**NJIT)
def _update7(x, P, sel, m, z, rd, K, T, work):  # type: ignore[no-untyped-def]
    if m == 4:
        return _upd7_4(x, P, sel, z, rd, K, T, work)
    if m == 3:
        return _upd7_3(x, P, sel, z, rd, K, T, work)
    return _upd7_1(x, P, sel, z, rd, K, T, work)


@nb.njit(**NJIT)
def _update9(x, P, sel, m, z, rd, K, T, work):  # type: ignore[no-untyped-def]
    if m == 6:
        return _upd9_6(x, P, sel, z, rd, K, T, work)
    return _upd9_3(x, P, sel, z, rd, K, T, work)


@nb.njit(**NJIT)
def _nan_row(out_rows: np.ndarray, out_bias: np.ndarray, out_pdiag: np.ndarray, k: int) -> None:
    for j in range(6):
        out_rows[k, j] = np.nan
    for j in range(3):
        out_bias[k, j] = np.nan
    for j in range(out_pdiag.shape[1]):
        out_pdiag[k, j] = np.nan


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
    out_rows: np.ndarray,
    out_bias: np.ndarray,
    out_pdiag: np.ndarray,
) -> int:
    """ekf7 over the whole log. Outputs per sample: rows ``[r21, r22, r23, r31, r32, r33]`` (r22, r23
    as used by the step), bias (3), diag(P) (7). Returns the divergence index or -1."""
    n = t_s.shape[0]
    nx = 7
    x = x0.copy()
    xn = np.empty(nx)
    P = P0.copy()
    F = np.empty((nx, nx))
    Q = np.empty((nx, nx))
    T = np.empty((nx, nx))
    nz = np.empty((nx * nx, 2), dtype=np.int64)
    K = np.empty((nx, 6))
    W = np.empty((6, 3))
    work = np.empty((5, 6, 6))
    sel = np.empty(6, dtype=np.int64)
    z = np.empty(6)
    rd = np.empty(6)
    r2 = r2_0.copy()
    r2n = np.empty(3)
    g = prm[P_G]
    t_last = t_s[k0]
    diverged = -1
    for k in range(n):
        if k < k0 or diverged >= 0:
            _nan_row(out_rows, out_bias, out_pdiag, k)
            continue
        w = gyro[k]
        if k > k0 and finite3(w):
            dt = t_s[k] - t_last
            t_last = t_s[k]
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
                ok = _update7(x, P, sel, m, z, rd, K, T, work)
            ekf7_renormalise(x)
            if not ok or not _healthy7(x, P, prm[P_MAXTR]):
                diverged = k
                _nan_row(out_rows, out_bias, out_pdiag, k)
                continue
        out_rows[k, 0] = x[0]
        out_rows[k, 1] = r2[1]
        out_rows[k, 2] = r2[2]
        for j in range(3):
            out_rows[k, 3 + j] = x[1 + j]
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
    out_rows: np.ndarray,
    out_bias: np.ndarray,
    out_pdiag: np.ndarray,
) -> int:
    """ekf9 over the whole log; outputs as :func:`ekf7_kernel` (diag(P) has 9 columns)."""
    n = t_s.shape[0]
    nx = 9
    x = x0.copy()
    xn = np.empty(nx)
    P = P0.copy()
    F = np.empty((nx, nx))
    Q = np.empty((nx, nx))
    T = np.empty((nx, nx))
    nz = np.empty((nx * nx, 2), dtype=np.int64)
    K = np.empty((nx, 6))
    W = np.empty((6, 3))
    work = np.empty((5, 6, 6))
    sel = np.empty(6, dtype=np.int64)
    z = np.empty(6)
    rd = np.empty(6)
    r2 = np.empty(3)
    g = prm[P_G]
    t_last = t_s[k0]
    diverged = -1
    for k in range(n):
        if k < k0 or diverged >= 0:
            _nan_row(out_rows, out_bias, out_pdiag, k)
            continue
        w = gyro[k]
        if k > k0 and finite3(w):
            dt = t_s[k] - t_last
            t_last = t_s[k]
            ekf9_F(x, w, dt, F)
            ekf9_Q(x, dt, prm, Q, W)
            ekf9_f(x, w, dt, xn)
            x[:] = xn
            _predict9(P, F, Q, T, nz)
            use_acc = accel_ok(acc[k], g, prm[P_GATE])
            m = ekf9_measurement(x, mag[k], acc[k], use_acc, g, prm, sel, z, rd, r2)
            ok = True
            if m > 0:
                ok = _update9(x, P, sel, m, z, rd, K, T, work)
            ekf9_renormalise(x)
            if not ok or not _healthy9(x, P, prm[P_MAXTR]):
                diverged = k
                _nan_row(out_rows, out_bias, out_pdiag, k)
                continue
        for j in range(6):
            out_rows[k, j] = x[j]
        for j in range(3):
            out_bias[k, j] = x[6 + j]
        for j in range(nx):
            out_pdiag[k, j] = P[j, j]
    return diverged
