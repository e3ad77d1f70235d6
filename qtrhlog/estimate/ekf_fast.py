"""Fast engine of ``ekf7`` / ``ekf9``: the whole log in one compiled loop (numba, cached).

Per valid sample (gyro finite; ``dt`` from the last valid sample):

1. predict: ``x = f(x, omega_g, dt)``, ``P = F P F^T + Q`` (section 2.3; models in :mod:`.ekf_model`);
2. update with the rows measured this step (``H`` selects states, eq. 4.26 corrected; ``R``
   diagonal), in the Joseph form ``P = (I - K H) P (I - K H)^T + K R K^T`` (keeps ``P`` symmetric
   positive definite in floating point, unlike ``(I - K H) P``). filterpy's
   ``ExtendedKalmanFilter.update`` does this as one batch with ``inv(S)``; here the rows are
   processed sequentially (identical in exact arithmetic for diagonal ``R``; the engines agree to
   1e-9, tested), which needs no inverse;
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


def _make_update(nx: int) -> Any:
    """Kalman update specialised to ``nx`` states (a compile-time constant inside the closure, so
    every loop has a known trip count and is unrolled/vectorised: measured ~2.5x faster on a 7x7
    product than loops over ``P.shape[0]``).

    ``H`` selects states and ``R`` is diagonal, so the ``m`` rows are processed one at a time
    (sequential processing: with uncorrelated measurement noise this equals the batch update in
    exact arithmetic, and it needs no matrix inverse). Each scalar row ``j`` (state ``s``, noise
    ``r``) is a Joseph-form update, ``k = P e_s / (P_ss + r)``,
    ``P = (I - k e_s^T) P (I - k e_s^T)^T + r k k^T``, evaluated in that factored form.
    """

    @nb.njit(**NJIT)
    def update_selected(
        x: np.ndarray,
        P: np.ndarray,
        sel: np.ndarray,
        m: int,
        z: np.ndarray,
        rdiag: np.ndarray,
        k: np.ndarray,
        T: np.ndarray,
    ) -> bool:
        """Update ``x``, ``P`` in place with rows ``sel[:m]`` measured as ``z[:m]`` (variances
        ``rdiag[:m]``). ``k`` (>=nx) and ``T`` (nx, nx) are scratch. False if an innovation
        variance is not positive (the caller treats that as divergence)."""
        for j in range(m):
            st = sel[j]
            r = rdiag[j]
            S = P[st, st] + r
            if not S > 0.0:
                return False
            y = z[j] - x[st]
            for i in range(nx):
                k[i] = P[i, st] / S
            for i in range(nx):
                x[i] += k[i] * y
            for i in range(nx):  # T = (I - k e_s^T) P
                ki = k[i]
                for c in range(nx):
                    T[i, c] = P[i, c] - ki * P[st, c]
            for i in range(nx):  # P = T (I - k e_s^T)^T + r k k^T
                a = T[i, st]
                b = r * k[i]
                for c in range(nx):
                    P[i, c] = T[i, c] + (b - a) * k[c]
        for i in range(nx):
            for c in range(i + 1, nx):
                v = 0.5 * (P[i, c] + P[c, i])
                P[i, c] = v
                P[c, i] = v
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
_update7, _update9 = _make_update(7), _make_update(9)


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
    kv = np.empty(nx)
    W = np.empty((6, 3))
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
                ok = _update7(x, P, sel, m, z, rd, kv, T)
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
    kv = np.empty(nx)
    W = np.empty((6, 3))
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
                ok = _update9(x, P, sel, m, z, rd, kv, T)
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
