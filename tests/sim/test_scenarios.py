"""Scenarios and the public simulate() API: streams, metadata, reproducibility, scenario physics."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from qtrhlog.errors import UsageError
from qtrhlog.sim import Scenario, build_config, simulate
from qtrhlog.sim.params import Frame

# short runs at a low IMU rate keep the suite fast; the physics rate stays 1 kHz
FAST = {"imu_rate_hz": 100.0}


def test_every_scenario_returns_its_streams_and_metadata():
    expected = {
        Scenario.RIG: {"imu", "truth", "reference", "motors"},
        Scenario.HOVER: {"imu", "truth", "reference", "motors", "mag", "thermopile"},
        Scenario.ATTITUDE: {"imu", "truth", "reference", "motors", "mag"},
        Scenario.POSITION: {"imu", "truth", "reference", "motors", "mag"},
        Scenario.TURN: {"imu", "truth", "reference", "motors", "mag"},
    }
    for sc, streams in expected.items():
        dur = 40.0 if sc is Scenario.HOVER else 3.0
        log = simulate(sc, seed=5, duration_s=dur, **FAST)
        assert set(log.streams()) == streams, sc
        assert log.truth.gyro_bias_rad_s is not None
        meta = log.metadata["qtrhlog.sim"]
        assert meta["scenario"] == sc.value and meta["seed"] == "5"
        cfg = json.loads(meta["config_json"])
        assert cfg["seed"] == 5 and cfg["imu_rate_hz"] == 100.0 and "vehicle_derived" in cfg
        truth = log.metadata["qtrhlog.sim.truth"]
        R_mis = np.array(json.loads(truth["accel_R_mis_body_to_sensor"]))
        assert np.allclose(R_mis @ R_mis.T, np.eye(3), atol=1e-12)
        assert np.allclose(json.loads(truth["gyro_bias_initial_rad_s"]), log.truth.gyro_bias_rad_s[0])


def test_same_seed_same_log_other_seed_other_noise():
    a = simulate("position", seed=1, duration_s=2.0, **FAST)
    b = simulate("position", seed=1, duration_s=2.0, **FAST)
    c = simulate("position", seed=2, duration_s=2.0, **FAST)
    assert np.array_equal(a.imu.accel_m_s2, b.imu.accel_m_s2)
    assert np.array_equal(a.imu.gyro_rad_s, b.imu.gyro_rad_s)
    assert a.metadata == b.metadata
    assert not np.array_equal(a.imu.accel_m_s2, c.imu.accel_m_s2)
    assert np.array_equal(a.truth.position_W_m, c.truth.position_W_m)  # truth-feedback plant: no noise


def test_hover_phases_ground_spinup_flight_landing():
    log = simulate("hover", seed=3, duration_s=45.0, **FAST)
    phases = json.loads(log.metadata["qtrhlog.sim"]["phases_json"])
    t = log.truth.t_s
    z = log.truth.position_W_m[:, 2]
    rotor = log.motors.rotor_speed_rad_s
    ground = t < phases["ground_s"]
    assert np.all(rotor[ground] == 0.0) and np.all(z[ground] == 0.0)  # >= 20 s on the ground, motors off
    assert phases["ground_s"] >= 20.0
    flying = (t > phases["takeoff_end_s"]) & (t < phases["manoeuvre_end_s"])
    assert np.all(z[flying] > 0.5)
    # "relatively aggressive" straight-line moves: tilts of 10-35 degrees
    tilt = np.degrees(np.abs(log.reference.euler_rad[:, :2])).max()
    assert 10.0 < tilt <= 36.0
    after = t >= phases["motors_off_s"]
    assert np.all(z[after] == 0.0) and np.all(log.motors.effort[after] == 0.0)
    # the rotors run down through the actuator lag (eq. 3.9): thrust ~ exp(-t/0.1 s)
    assert np.all(rotor[t > phases["motors_off_s"] + 1.0] < 1e-2 * rotor[flying].mean())
    # the accelerometer misalignment of section 7.2 is injected and recorded
    rpy = json.loads(log.metadata["qtrhlog.sim.truth"]["accel_misalignment_rpy_rad"])
    assert np.allclose(np.degrees(rpy), (2.0, -1.5, 1.0))


def test_turn_is_level_and_coordinated():
    log = simulate("turn", seed=0, duration_s=10.0, vibration=False, **FAST)
    meta = log.metadata["qtrhlog.sim"]
    bank = float(meta["turn_bank_rad"])
    eul = log.reference.euler_rad
    # constant bank (counter-clockwise); the loop starts on the circle and settles within ~1 deg
    assert np.abs(eul[:, 0] + bank).max() < math.radians(2.0)
    assert np.abs(log.truth.position_W_m[:, 2]).max() < 0.05  # level
    # eq. 4.32: body-frame specific force ~ [0, 0, g / cos(bank)]; mean over the turn (noise averages)
    acc = log.imu.accel_m_s2.mean(axis=0)
    assert acc == pytest.approx([0.0, 0.0, 9.81 / math.cos(bank)], abs=0.15)


def test_rig_reference_is_potentiometers_with_yaw_not_measured():
    log = simulate("rig", seed=0, duration_s=20.0, **FAST)
    ref = log.reference
    assert "potentiometer" in ref.source
    assert np.all(np.isnan(ref.euler_rad[:, 2]))
    truth = log.truth.euler_rad()
    assert np.abs(ref.euler_rad[:, :2] - truth[:, :2]).max() < math.radians(0.3)  # ADC step + noise
    assert np.all(log.truth.position_W_m == 0.0)
    on = float(json.loads(log.metadata["qtrhlog.sim"]["config_json"])["imu"]["vibrator_on_s"])
    assert on == pytest.approx(10.0)
    assert np.all(log.motors.rotor_speed_rad_s[log.motors.t_s < on] == 0.0)
    assert np.all(log.motors.rotor_speed_rad_s[log.motors.t_s >= on] > 0.0)


def test_options_and_overrides_reach_the_configuration():
    cfg = build_config(
        "position",
        frame="qtrh",
        pos_kd=0.0,
        inner_gains="acceleration",
        overrides={
            "vehicle.mass_kg": "0.6",
            "imu.accel_misalignment_rpy_rad": "[0.01, 0, 0]",
            "control.feedback": "estimate",
            "scenario.x0_m": "2",
        },
    )
    assert cfg.vehicle.frame is Frame.QTRH and cfg.vehicle.dl_N_s == 0.2 and cfg.vehicle.mass_kg == 0.6
    assert cfg.control.pos_kd_deg_s_m == 0.0 and cfg.control.gain_units.value == "acceleration"
    assert cfg.imu.accel_misalignment_rpy_rad == (0.01, 0.0, 0.0)
    assert cfg.scenario_params.x0_m == 2.0 and cfg.control.feedback.value == "estimate"
    with pytest.raises(UsageError):
        build_config("position", overrides={"vehicle.nope": "1"})
    with pytest.raises(UsageError):
        build_config("position", overrides={"vehicle.mass_kg": "heavy"})
    with pytest.raises(UsageError):
        build_config("nope")
    with pytest.raises(UsageError):
        build_config("hover", duration_s=10.0)


def test_estimate_feedback_flies_on_the_onboard_filter_and_noise_can_destabilise_it():
    calm = simulate("position", seed=0, duration_s=20.0, feedback="estimate", vibration=False, **FAST)
    assert np.abs(calm.truth.euler_rad()[:, :2]).max() < math.radians(5.0)
    # a very noisy in-loop gyro with a fast-trusting filter breaks the attitude loop
    wild = simulate(
        "position",
        seed=0,
        duration_s=20.0,
        feedback="estimate",
        overrides={
            "onboard.gyro_noise_rad_s_rthz": "0.5",
            "onboard.accel_vibration_m_s2": "30",
            "control.cf_alpha": "0.5",
        },
        **FAST,
    )
    assert np.abs(wild.truth.euler_rad()[:, :2]).max() > 3 * np.abs(calm.truth.euler_rad()[:, :2]).max()


@pytest.mark.parametrize("scenario", ["rig", "turn"])
def test_truth_body_rate_is_the_rate_of_the_truth_attitude(scenario):
    """Ṙ = R·ω̂ (eq. 4.11): the central difference Rᵀ(R[k+1] − R[k−1])/(2dt) is ω̂ up to O(dt²·|ω̈|)."""
    from scipy.spatial.transform import Rotation

    log = simulate(scenario, seed=2, duration_s=12.0, imu_rate_hz=1000.0, vibration=False)
    R = Rotation.from_quat(log.truth.quat_WB_xyzw).as_matrix()
    dt = 1e-3
    W = np.einsum("nji,njk->nik", R[1:-1], R[2:] - R[:-2]) / (2 * dt)
    w_fd = np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], axis=1)
    w = log.truth.angular_velocity_B_rad_s[1:-1]
    assert np.abs(w).max() > 0.3  # it really rotates
    assert np.abs(w_fd - w).max() < 1e-3


def test_progress_is_monotone_and_ends_at_one_and_absorber_reaches_the_imu_model():
    seen: list[float] = []
    simulate("attitude", duration_s=1.0, imu_rate_hz=100.0, progress=seen.append)
    assert seen[-1] == 1.0 and all(b >= a for a, b in zip(seen, seen[1:], strict=False)) and len(seen) > 5
    cfg = build_config("hover", absorber=True)
    assert cfg.imu.absorber is not None  # the section 4.5 mount, tuned by the sensor model
    assert build_config("hover").imu.absorber is None
