"""Parameter records: the chapter 6 preset, TOML loading, and --set value parsing."""

from __future__ import annotations

import math

import pytest

from qtrhlog.errors import UsageError
from qtrhlog.sim.geometry import rotor_geometry
from qtrhlog.sim.params import (
    AttitudeController,
    ControlParams,
    Frame,
    VehicleParams,
    replace_from_mapping,
    thesis_ch6_preset,
    vehicle_from_toml,
)


def test_toml_preset_is_the_printed_section_6_1_values_and_the_defaults():
    v, c = thesis_ch6_preset()
    assert v == VehicleParams() and c == ControlParams()
    assert (v.mass_kg, v.arm_m, v.tau_d_s, v.hover_rpm) == (0.5, 0.3, 0.1, 4000.0)
    assert v.Ixx_kg_m2 == pytest.approx(0.036 * 0.9) and v.Izz_kg_m2 == pytest.approx(0.036 * 2 * 0.8)
    assert v.J_rotor_kg_m2 == pytest.approx(0.1 * 0.005)
    assert v.d_used_N_m_s2 == v.b_N_s2  # "d ... the same value as b"
    assert (c.att_kp, c.att_kd, c.pos_kp_deg_m, c.pos_kd_deg_s_m) == (3.0, 3.0, 0.6, 2.7)
    assert c.pos_kp_rad_m == pytest.approx(math.radians(0.6))


def test_toml_file_and_string_overrides(tmp_path):
    p = tmp_path / "v.toml"
    p.write_text('[vehicle]\nframe = "qtrh"\nbeta_deg = 10.0\ndl_N_s = 0.1\n')
    v = vehicle_from_toml(p)
    assert v.frame is Frame.QTRH and v.beta_rad == pytest.approx(math.radians(10.0))
    assert v.dl_effective_N_s() == pytest.approx(0.1, rel=1e-12)  # "direct": d_l as given at hover
    c = replace_from_mapping(ControlParams(), {"attitude": "lyapunov", "yaw_kp": "none", "att_kp": "2.5"})
    assert c.attitude is AttitudeController.LYAPUNOV and c.yaw_kp is None and c.att_kp == 2.5
    with pytest.raises(UsageError, match="unknown parameter"):
        replace_from_mapping(ControlParams(), {"kp": "1"})
    with pytest.raises(UsageError):
        VehicleParams(frame="hexa")  # type: ignore[arg-type]


def test_qtrh_hover_speed_is_higher_by_one_over_sqrt_cos_beta():
    c, q = VehicleParams(), VehicleParams(frame=Frame.QTRH, beta_deg=15.0)
    assert q.hover_rotor_speed_rad_s / c.hover_rotor_speed_rad_s == pytest.approx(
        1.0 / math.sqrt(math.cos(math.radians(15.0))), rel=1e-12
    )
    assert c.hover_rotor_speed_rad_s == pytest.approx(4000 * 2 * math.pi / 60, rel=1e-12)


def test_allocation_reproduces_eqs_3_14_and_3_15():
    beta, arm, k = math.radians(15.0), 0.3, 0.02  # k = d/b [m]
    A = rotor_geometry(arm, beta).allocation(k)
    T = [1.1, 0.9, 1.3, 0.7]
    Fz, tx, ty, tz = A @ T
    cb, sb = math.cos(beta), math.sin(beta)
    assert Fz == pytest.approx(cb * sum(T))  # eq. 3.32 vertical part
    # eq. 3.14 (thrust lever arms) plus the tilted drag-reaction parts (eq. 3.15, axes as derived)
    assert tx == pytest.approx(cb * arm * (T[3] - T[1]) + sb * k * (T[2] - T[0]))
    assert ty == pytest.approx(cb * arm * (T[2] - T[0]) + sb * k * (T[3] - T[1]))
    assert tz == pytest.approx(cb * k * (T[0] - T[1] + T[2] - T[3]))  # eq. 3.15 yaw
