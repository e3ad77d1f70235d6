"""Reference engine of ``ekf7`` / ``ekf9`` on filterpy's ``ExtendedKalmanFilter``.

The only module that imports filterpy (importing ``filterpy.kalman`` costs ~0.8 s; the registry
imports this module only when ``engine="reference"`` is asked for). It runs the same models
(:mod:`.ekf_model`) as the fast engine, one Python call per step, as filterpy 2.0.0 needs it:

* ``predict()`` is linear in filterpy (``x = F x``): :class:`_RowsEKF` overrides ``predict_x`` to
  apply the nonlinear model and sets ``F`` (the Jacobian at the prior state) there; ``Q`` is set
  before each ``predict()``;
* ``update()`` is called separately, with ``z`` shaped ``(dim_z, 1)`` like ``x`` -- a 1-D ``z``
  broadcasts against ``Hx`` and silently turns ``x`` into a matrix -- and with ``H``/``R`` for the
  rows measured this step (filterpy's update is the Joseph form);
* the rows are renormalised after the update, as in the fast engine.

It exists to test the fast engine against (within 1e-9 over >= 10,000 steps) and is ~100x slower.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter
from numpy.typing import NDArray

from qtrhlog.estimate._rows import accel_ok, finite3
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


class _RowsEKF(ExtendedKalmanFilter):  # type: ignore[misc]
    """filterpy's EKF with the nonlinear prediction in ``predict_x`` (which also sets ``F``)."""

    def __init__(
        self,
        dim_x: int,
        model: Callable[[NDArray[np.float64], Any, NDArray[np.float64]], None],
        jac: Callable[[NDArray[np.float64], Any, NDArray[np.float64]], None],
    ) -> None:
        super().__init__(dim_x=dim_x, dim_z=1)
        self._model = model
        self._jac = jac

    def predict_x(self, u: Any = 0) -> None:
        x = np.ascontiguousarray(self.x[:, 0])
        F = np.empty((self.dim_x, self.dim_x))
        self._jac(x, u, F)
        xn = np.empty(self.dim_x)
        self._model(x, u, xn)
        self.F = F
        self.x = xn.reshape(-1, 1)


def _update(
    ekf: _RowsEKF, sel: NDArray[np.int64], m: int, z: NDArray[np.float64], rd: NDArray[np.float64]
) -> bool:
    """filterpy's update; False when it cannot run (non-finite or singular ``S``: divergence)."""
    if not (np.all(np.isfinite(ekf.P)) and np.all(np.isfinite(ekf.x))):
        return False
    H = np.zeros((m, ekf.dim_x))
    H[np.arange(m), sel[:m]] = 1.0
    try:
        ekf.update(z[:m].reshape(m, 1).copy(), HJacobian=lambda _x: H, Hx=lambda x: H @ x, R=np.diag(rd[:m]))
    except np.linalg.LinAlgError:
        return False
    return True


def _healthy(x: NDArray[np.float64], P: NDArray[np.float64], max_trace: float) -> bool:
    return bool(np.all(np.isfinite(x)) and np.all(np.isfinite(P)) and np.trace(P) <= max_trace)


def _quiet(fn: Callable[..., int]) -> Callable[..., int]:
    """Run with floating-point warnings off: overflow/NaN is what divergence detection looks for."""

    def run(*args: Any) -> int:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            return fn(*args)

    run.__doc__ = fn.__doc__
    return run


@_quiet
def ekf7_reference(
    t_s: NDArray[np.float64],
    gyro: NDArray[np.float64],
    acc: NDArray[np.float64],
    mag: NDArray[np.float64],
    prm: NDArray[np.float64],
    x0: NDArray[np.float64],
    P0: NDArray[np.float64],
    r2_0: NDArray[np.float64],
    k0: int,
    out_rows: NDArray[np.float64],
    out_bias: NDArray[np.float64],
    out_pdiag: NDArray[np.float64],
) -> int:
    """Same contract as :func:`.ekf_fast.ekf7_kernel`."""
    ekf = _RowsEKF(
        7,
        model=lambda x, u, out: ekf7_f(x, u[0], u[1], u[2], u[3], out),
        jac=lambda x, u, F: ekf7_F(x, u[0], u[1], u[2], u[3], F),
    )
    ekf.x = x0.reshape(-1, 1).copy()
    ekf.P = P0.copy()
    r2 = r2_0.copy()
    r2n = np.empty(3)
    Q = np.empty((7, 7))
    W = np.empty((6, 3))
    sel = np.empty(4, dtype=np.int64)
    z = np.empty(4)
    rd = np.empty(4)
    g = prm[P_G]
    t_last = t_s[k0]
    diverged = -1
    out_rows[:k0] = np.nan
    out_bias[:k0] = np.nan
    out_pdiag[:k0] = np.nan
    for k in range(k0, t_s.shape[0]):
        w = np.ascontiguousarray(gyro[k])
        if k > k0 and finite3(w):
            dt = t_s[k] - t_last
            t_last = t_s[k]
            x = np.ascontiguousarray(ekf.x[:, 0])
            have_mag = ekf7_r2_source(x, np.ascontiguousarray(mag[k]), w, dt, r2, r2n)
            r2[:] = r2n
            ekf7_Q(x, r2[1], r2[2], dt, prm, Q, W)
            ekf.Q = Q.copy()
            ekf.predict(u=(w, r2[1], r2[2], dt))
            a = np.ascontiguousarray(acc[k])
            use_acc = accel_ok(a, g, prm[P_GATE])
            m = ekf7_measurement(
                np.ascontiguousarray(ekf.x[:, 0]), r2, have_mag, a, use_acc, g, prm, sel, z, rd
            )
            ok = _update(ekf, sel, m, z, rd) if m > 0 else True
            x = np.ascontiguousarray(ekf.x[:, 0])
            ekf7_renormalise(x)
            ekf.x = x.reshape(-1, 1)
            if not ok or not _healthy(x, ekf.P, prm[P_MAXTR]):
                diverged = k
                out_rows[k:] = np.nan
                out_bias[k:] = np.nan
                out_pdiag[k:] = np.nan
                break
        x = ekf.x[:, 0]
        out_rows[k] = (x[0], r2[1], r2[2], x[1], x[2], x[3])
        out_bias[k] = x[4:7]
        out_pdiag[k] = np.diag(ekf.P)
    return diverged


@_quiet
def ekf9_reference(
    t_s: NDArray[np.float64],
    gyro: NDArray[np.float64],
    acc: NDArray[np.float64],
    mag: NDArray[np.float64],
    prm: NDArray[np.float64],
    x0: NDArray[np.float64],
    P0: NDArray[np.float64],
    k0: int,
    out_rows: NDArray[np.float64],
    out_bias: NDArray[np.float64],
    out_pdiag: NDArray[np.float64],
) -> int:
    """Same contract as :func:`.ekf_fast.ekf9_kernel`."""
    ekf = _RowsEKF(
        9,
        model=lambda x, u, out: ekf9_f(x, u[0], u[1], out),
        jac=lambda x, u, F: ekf9_F(x, u[0], u[1], F),
    )
    ekf.x = x0.reshape(-1, 1).copy()
    ekf.P = P0.copy()
    Q = np.empty((9, 9))
    W = np.empty((6, 3))
    r2 = np.empty(3)
    sel = np.empty(6, dtype=np.int64)
    z = np.empty(6)
    rd = np.empty(6)
    g = prm[P_G]
    t_last = t_s[k0]
    diverged = -1
    out_rows[:k0] = np.nan
    out_bias[:k0] = np.nan
    out_pdiag[:k0] = np.nan
    for k in range(k0, t_s.shape[0]):
        w = np.ascontiguousarray(gyro[k])
        if k > k0 and finite3(w):
            dt = t_s[k] - t_last
            t_last = t_s[k]
            x = np.ascontiguousarray(ekf.x[:, 0])
            ekf9_Q(x, dt, prm, Q, W)
            ekf.Q = Q.copy()
            ekf.predict(u=(w, dt))
            a = np.ascontiguousarray(acc[k])
            use_acc = accel_ok(a, g, prm[P_GATE])
            xp = np.ascontiguousarray(ekf.x[:, 0])
            m = ekf9_measurement(xp, np.ascontiguousarray(mag[k]), a, use_acc, g, prm, sel, z, rd, r2)
            ok = _update(ekf, sel, m, z, rd) if m > 0 else True
            x = np.ascontiguousarray(ekf.x[:, 0])
            ekf9_renormalise(x)
            ekf.x = x.reshape(-1, 1)
            if not ok or not _healthy(x, ekf.P, prm[P_MAXTR]):
                diverged = k
                out_rows[k:] = np.nan
                out_bias[k:] = np.nan
                out_pdiag[k:] = np.nan
                break
        x = ekf.x[:, 0]
        out_rows[k] = x[0:6]
        out_bias[k] = x[6:9]
        out_pdiag[k] = np.diag(ekf.P)
    return diverged
