"""Each convention of qtrhlog.conventions pinned by a physical fact or an independent construction."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from qtrhlog import conventions as cv

G = cv.G_M_S2


def random_euler(rng, n: int = 200) -> np.ndarray:
    """Roll, yaw in [-pi, pi), pitch away from gimbal lock (|pitch| < 85 deg)."""
    return np.column_stack(
        [rng.uniform(-np.pi, np.pi, n), rng.uniform(-1.48, 1.48, n), rng.uniform(-np.pi, np.pi, n)]
    )


def test_level_at_rest_reads_plus_g_on_body_z() -> None:
    # eq. 4.1 (corrected sign): specific force f = R^T (a - g_W) with a = 0, g_W = (0, 0, -g)
    np.testing.assert_allclose(cv.specific_force_B(np.eye(3), np.zeros(3)), [0.0, 0.0, G])


def test_px4_gravity_at_rest_becomes_plus_g_on_flu_z(rng) -> None:
    # In NED/FRD a resting accelerometer reads f_FRD = R_ned_frd^T (0, 0, -g) (gravity is +z down).
    # Converting the vector to FLU must give qtrhlog's specific force for the converted attitude.
    for roll, pitch, yaw in random_euler(rng, 50):
        R_ned_frd = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()
        f_frd = R_ned_frd.T @ np.array([0.0, 0.0, -G])
        f_flu = cv.vec_flu_from_frd(f_frd)
        R_WB = cv.R_WB_from_ned_frd(R_ned_frd)
        np.testing.assert_allclose(f_flu, cv.specific_force_B(R_WB, np.zeros(3)), atol=1e-12)
    # level: PX4 reads (0, 0, -g), qtrhlog (0, 0, +g)
    np.testing.assert_allclose(cv.vec_flu_from_frd([0.0, 0.0, -G]), [0.0, 0.0, G])


def test_positive_pitch_accelerates_along_plus_x() -> None:
    # eq. 5.30: thrust T along body +z; with positive pitch its world x component is T sin(pitch) > 0
    th = np.radians(10.0)
    thrust_W = cv.R_WB_from_euler(0.0, th, 0.0) @ np.array([0.0, 0.0, 1.0])
    assert thrust_W[0] == pytest.approx(np.sin(th))
    # ... and positive roll accelerates along -y (right-hand rotation about x tilts z toward -y)
    assert (cv.R_WB_from_euler(th, 0.0, 0.0) @ np.array([0.0, 0.0, 1.0]))[1] == pytest.approx(-np.sin(th))


def test_euler_round_trip_and_agreement_with_scipy(rng) -> None:
    e = random_euler(rng)
    R = cv.R_WB_from_euler(e[:, 0], e[:, 1], e[:, 2])
    np.testing.assert_allclose(cv.euler_from_R_WB(R), e, atol=1e-12)
    # scipy's intrinsic ZYX gives (yaw, pitch, roll) of the same matrix (eq. 2.8)
    np.testing.assert_allclose(Rotation.from_matrix(R).as_euler("ZYX")[:, ::-1], e, atol=1e-12)
    # quaternion path (scalar-last) agrees too
    np.testing.assert_allclose(cv.euler_from_quat_xyzw(cv.quat_xyzw_from_euler(*e.T)), e, atol=1e-12)
    # eq. 2.9 element formulas on one matrix: pitch = asin(-r31), roll = atan2(r32, r33)
    r = R[0]
    assert e[0, 1] == pytest.approx(np.arcsin(-r[2, 0]))
    assert e[0, 0] == pytest.approx(np.arctan2(r[2, 1], r[2, 2]))


def test_euler_from_ned_frd_euler_equals_the_matrix_form(rng) -> None:
    e = random_euler(rng)
    R_ned_frd = Rotation.from_euler("ZYX", e[:, ::-1]).as_matrix()
    via_matrix = cv.euler_from_R_WB(cv.R_WB_from_ned_frd(R_ned_frd))
    closed = cv.euler_from_ned_frd_euler(e[:, 0], e[:, 1], e[:, 2])
    diff = cv.wrap_angle_rad(closed - via_matrix)
    np.testing.assert_allclose(diff, 0.0, atol=1e-12)


def test_heading_north_is_yaw_plus_90_deg_and_nose_points_north() -> None:
    # PX4 yaw 0 = nose north. In ENU the nose direction R_WB e_x is north = +y, and yaw = pi/2.
    q_wxyz = np.array([1.0, 0.0, 0.0, 0.0])
    q = cv.quat_xyzw_from_ned_frd_wxyz(q_wxyz)
    np.testing.assert_allclose(Rotation.from_quat(q).apply([1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(cv.euler_from_quat_xyzw(q), [0.0, 0.0, np.pi / 2], atol=1e-15)


def test_px4_quaternion_conversion_matches_matrix_conversion(rng) -> None:
    q_wxyz = Rotation.random(100, random_state=np.random.default_rng(3)).as_quat()[:, [3, 0, 1, 2]]
    R_ned_frd = Rotation.from_quat(q_wxyz[:, [1, 2, 3, 0]]).as_matrix()
    R_a = Rotation.from_quat(cv.quat_xyzw_from_ned_frd_wxyz(q_wxyz)).as_matrix()
    np.testing.assert_allclose(R_a, cv.R_WB_from_ned_frd(R_ned_frd), atol=1e-12)


def test_ned_enu_vector_swap() -> None:
    # north-east-down (1, 2, 3) is east 2, north 1, up -3
    np.testing.assert_allclose(cv.vec_enu_from_ned([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])


def test_time_conversion_keeps_nanoseconds_at_large_epochs() -> None:
    t = np.array([1_700_000_000_000_000_001, 1_700_000_000_500_000_000], dtype=np.int64)
    s = cv.seconds_from_ns(t, t0_ns=int(t[0]))
    np.testing.assert_array_equal(s, [0.0, 0.499999999])
    np.testing.assert_array_equal(cv.ns_from_seconds([0.25, 1e-9]), [250_000_000, 1])


def test_wrap_angle_interval() -> None:
    w = cv.wrap_angle_rad(np.array([np.pi, -np.pi, 3 * np.pi, 0.1]))
    assert np.all((w >= -np.pi) & (w < np.pi))
    assert w[0] == pytest.approx(-np.pi) and w[3] == pytest.approx(0.1)


def test_wrap_angle_equals_the_remainder_formula_bit_for_bit(rng) -> None:
    # The fast path skips the remainder for angles already in range; it must give the formula's floats
    # everywhere: in range, on the interval's edges, far outside, negative zero, NaN and infinities.
    two_pi = 2.0 * np.pi
    edges = np.array([np.pi, -np.pi, np.nextafter(np.pi, 0), np.nextafter(-np.pi, 0), 0.0, -0.0,
                      two_pi, -two_pi, 1e300, -1e300, np.nan, np.inf, -np.inf])  # fmt: skip
    a = np.concatenate([rng.uniform(-np.pi, np.pi, 5000), rng.uniform(-50.0, 50.0, 5000), edges])
    with np.errstate(invalid="ignore"):
        formula = (a + np.pi) % two_pi - np.pi
        fast = cv.wrap_angle_rad(a)
    np.testing.assert_array_equal(fast, formula)
    assert np.array_equal(np.signbit(fast), np.signbit(formula))
    assert cv.wrap_angle_rad(3 * np.pi) == pytest.approx(-np.pi)  # scalars too
