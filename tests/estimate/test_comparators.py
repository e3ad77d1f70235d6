"""Optional comparators (imufusion, ahrs Madgwick/Mahony) agree with ours on a gentle trajectory.

Skipped when the packages are not installed (extra ``qtrhlog[compare]``).

Bound: on noise-free data all of these filters are exact up to discretisation and their gains'
transients, so after they settle (imufusion ramps its gain down for 3 s) each tracks truth well
inside 0.01 rad (0.6 deg) on a 0.2 rad, 0.3 Hz motion (rates <= 0.4 rad/s, dt = 1 ms: the
per-step discretisation error (omega dt)^2 ~ 1e-7 and the accelerometer pull is zero at the true
attitude). The point of the test is the frame and unit conversion: a wrong sign or unit at the
boundary shows up as errors of the order of the motion itself (0.1-0.4 rad), 10-40x the bound.
"""

from __future__ import annotations

import numpy as np
import pytest
from _synth import Motion, synth

from qtrhlog.conventions import wrap_angle_rad
from qtrhlog.estimate import run_estimator

BOUND_RAD = 0.01


@pytest.mark.parametrize(
    "name, module", [("imufusion", "imufusion"), ("madgwick", "ahrs"), ("mahony", "ahrs")]
)
def test_comparator_agrees_with_cf(name, module):
    pytest.importorskip(module)
    s = synth(8000, motion=Motion(amp=(0.2, 0.15, 0.5)), with_mag=True)
    log = s.log()
    theirs = run_estimator(name, log).euler_rad
    ours = run_estimator("cf", log).euler_rad
    settled = slice(5000, None)
    for est in (theirs, ours):
        err = wrap_angle_rad(est[settled, :2] - s.euler_true[settled, :2])
        assert np.max(np.abs(err)) < BOUND_RAD
    d = wrap_angle_rad(theirs[settled, :2] - ours[settled, :2])
    assert np.max(np.abs(d)) < 2 * BOUND_RAD
    if name == "imufusion":  # with the magnetometer in ENU, yaw agrees too
        dy = wrap_angle_rad(theirs[settled, 2] - s.euler_true[settled, 2])
        assert np.max(np.abs(dy)) < 5 * BOUND_RAD


def test_missing_comparator_message(monkeypatch):
    import importlib.util

    from qtrhlog.errors import UsageError
    from qtrhlog.estimate import get_estimator

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda n, *a: None if n == "ahrs" else real(n, *a))
    with pytest.raises(UsageError, match="compare"):
        get_estimator("madgwick")
