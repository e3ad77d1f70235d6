"""Every estimator is exact on noise-free data at constant attitude (the measurement equations
at rest, eqs. 4.2-4.3 and 4.6 corrected, are then satisfied exactly, and zero rate keeps every
prediction fixed). Tolerance 1e-9 rad: only rounding remains (~1e-15 per step)."""

from __future__ import annotations

import numpy as np
import pytest
from _synth import Motion, synth

from qtrhlog.conventions import wrap_angle_rad
from qtrhlog.estimate import run_estimator
from qtrhlog.records import ThermopileStream

ATT = Motion(amp=(0, 0, 0), offset=(0.3, -0.2, 1.0))
HAS_YAW_WITH_MAG = {"accel", "gyro", "cf", "ekf7", "ekf9", "cf-thermopile"}


@pytest.mark.parametrize(
    "name", ["accel", "gyro", "cf", "cf-literal", "kf1d", "ekf7", "ekf9", "cf-thermopile"]
)
@pytest.mark.parametrize("with_mag", [True, False])
def test_exact_at_constant_attitude(name, with_mag):
    s = synth(3000, motion=ATT, with_mag=with_mag)
    log = s.log()
    if name == "cf-thermopile":
        t = log.imu.t_ns[::20]
        e = np.tile([0.3, -0.2, np.nan], (t.size, 1))
        log = log.replace(thermopile=ThermopileStream(t_ns=t, euler_rad=e))
    est = run_estimator(name, log)
    err = wrap_angle_rad(est.euler_rad - s.euler_true)
    assert np.max(np.abs(err[:, :2])) < 1e-9
    if with_mag and name in HAS_YAW_WITH_MAG:
        assert np.max(np.abs(err[:, 2])) < 1e-9
    if est.gyro_bias_rad_s is not None:
        b = est.gyro_bias_rad_s
        assert np.nanmax(np.abs(b)) < 1e-9
