"""``qtrhlog tune``: a known optimum recovered, leave-one-log-out cross-validation, the edge warning,
and the parameter file read back by ``estimate --params``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from qtrhlog.cli.app import main
from qtrhlog.conventions import G_M_S2
from qtrhlog.records import AttitudeStream, FlightLog, ImuStream
from qtrhlog.tune import prepare_log, tune

RATE_HZ = 200.0
#: white-noise densities of the static logs: tau* = SIGMA_A / (g SIGMA_G) = 2 s (derivation below)
SIGMA_G_RAD_S_RTHZ = 0.002
SIGMA_A_M_S2_RTHZ = 0.004 * G_M_S2
TAU_STAR_S = SIGMA_A_M_S2_RTHZ / (G_M_S2 * SIGMA_G_RAD_S_RTHZ)


def static_log(rng: np.random.Generator, duration_s: float, sigma_g: float, sigma_a: float) -> FlightLog:
    """A level, motionless IMU with white gyro and accelerometer noise of the given densities (per
    sample sigma / sqrt(dt)) and a perfect reference (zero attitude)."""
    n = int(duration_s * RATE_HZ)
    dt = 1.0 / RATE_HZ
    t_ns = (1_000_000_000 + np.arange(n) * (1e9 * dt)).astype(np.int64)
    gyro = sigma_g / math.sqrt(dt) * rng.standard_normal((n, 3))
    acc = np.array([0.0, 0.0, G_M_S2]) + sigma_a / math.sqrt(dt) * rng.standard_normal((n, 3))
    ref = AttitudeStream(t_ns=t_ns, euler_rad=np.zeros((n, 3)), source="test truth")
    return FlightLog(imu=ImuStream(t_ns=t_ns, gyro_rad_s=gyro, accel_m_s2=acc), reference=ref)


def test_cf_time_constant_of_white_noise_is_recovered_with_cross_validation():
    # A first-order complementary filter on one tilt angle, theta' = w + (theta_acc - theta)/tau, with
    # gyro white noise of density s_g [rad/s/sqrt(Hz)] and accelerometer tilt noise of density
    # s_a/g [rad/sqrt(Hz)], has the error e' = -e/tau + n_g + n_a/tau, whose stationary variance is
    # (s_g^2 + (s_a/g)^2/tau^2) tau/2 = s_g^2 tau/2 + (s_a/g)^2/(2 tau): least at tau* = s_a/(g s_g)
    # (eq. 4.13's corrected form with alpha = tau/(tau + dt), dt << tau). The inclination's mean
    # square is the sum of roll's and pitch's, so the same tau* minimises it.
    # Tolerance: the argmin of the empirical curve is sqrt(B^/A^) for the two terms' time averages
    # A^, B^, each with relative standard error ~ sqrt(tau/T) for an OU process of correlation time
    # tau averaged over T; with 2 axes x 3 logs x 150 s (T = 900 s), sqrt(2/900) = 0.047 each, so
    # tau^/tau* = 1 + (e_B - e_A)/2 has a standard error ~ 0.047 / sqrt(2) = 0.033 (cross terms add
    # about as much): 25 % is ~5 standard errors on all logs, and still > 4 on a fold's two logs
    # (sqrt(3/2) larger). The optimiser's own tolerance is 2.3 %.
    rng = np.random.default_rng(20261222)
    logs = [
        prepare_log(
            static_log(rng, 150.0, SIGMA_G_RAD_S_RTHZ, SIGMA_A_M_S2_RTHZ), f"log{k}", calibration="none"
        )
        for k in range(3)
    ]
    # the thesis's first-order fusion, on which the closed form holds: without the inertial
    # accelerometer low-pass and the rest-bias update that the robust default adds (estimate.cf)
    first_order = {"accel_lp_tau_s": 0.0, "rest_bias": False}
    r = tune(logs, "cf", base=first_order)
    assert r.tuned == ("tau_s",)
    assert r.params["tau_s"] == pytest.approx(TAU_STAR_S, rel=0.25)
    assert [x.name for x in r.logs] == ["log0", "log1", "log2"]
    for x in r.logs:
        assert x.cv_deg is not None and x.cv_params["tau_s"] == pytest.approx(TAU_STAR_S, rel=0.25)
        # the optimum's RMS: sqrt(2 axes x (s_g^2 tau*/2 + (s_a/g)^2/(2 tau*))) = sqrt(2 s_g s_a/g)
        # (0.229 deg); a log's time average within ~4 x its standard error (~10 %), so 40 %
        expect_deg = math.degrees(math.sqrt(2 * SIGMA_G_RAD_S_RTHZ * SIGMA_A_M_S2_RTHZ / G_M_S2))
        assert x.in_sample_deg == pytest.approx(expect_deg, rel=0.4)
        assert x.cv_deg == pytest.approx(x.in_sample_deg, rel=0.1)  # identical noise: it generalises
        assert x.default_deg > 0 and x.n_scored == 30000
    assert r.warnings == ()
    assert r.n_runs < 3 * 7 * 30  # a bounded scalar search, not a grid


def test_optimum_at_the_edge_is_warned():
    # tau* = s_a / (g s_g) = 0.001 / 0.2 = 5 ms, below the search range's 0.05 s
    rng = np.random.default_rng(7)
    logs = [prepare_log(static_log(rng, 30.0, 0.2, 0.001 * G_M_S2), "noisy-gyro", calibration="none")]
    r = tune(logs, "cf", cross_validate=False)
    assert r.params["tau_s"] < 0.06
    assert len(r.warnings) == 1 and "lower edge of the search range [0.05, 100]" in r.warnings[0]


def test_tune_writes_a_file_estimate_reads(capsys, tmp_path):
    import qtrhlog.io as io

    rng = np.random.default_rng(3)
    paths = []
    for k in range(2):
        p = tmp_path / f"s{k}.mcap"
        io.write_log(static_log(rng, 40.0, SIGMA_G_RAD_S_RTHZ, SIGMA_A_M_S2_RTHZ), p)
        paths.append(p)
    out = tmp_path / "cf.toml"
    rc = main(
        [
            "tune",
            *map(str, paths),
            "-e",
            "cf",
            "--calibration",
            "none",
            "-o",
            str(out),
            "--json",
            "--workers",
            "1",
        ]
    )
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    d = json.loads(cap.out)
    assert d["workers"] == 1
    assert [x["name"] for x in d["logs"]] == ["s0.mcap", "s1.mcap"] and all(x["cv_deg"] for x in d["logs"])
    text = out.read_text()
    assert text.startswith("# qtrhlog tune: cf") and "[cf]\ntau_s = " in text
    rc = main(
        ["estimate", str(paths[0]), "-e", "cf", "--calibration", "none", "--params", str(out), "--json"]
    )
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    e = json.loads(cap.out)
    assert e["params"]["tau_s"] == pytest.approx(d["params"]["tau_s"], rel=1e-12)
    # the same estimator, log and evaluate stage: the figures agree to rounding
    rms_deg = math.degrees(e["metrics"]["inclination"]["rms_rad"])
    assert rms_deg == pytest.approx(d["logs"][0]["in_sample_deg"], rel=1e-6)


@pytest.mark.parametrize("estimator", ["ekf7", "ekf7-rts"])
def test_the_result_is_the_same_for_any_number_of_workers(estimator):
    """The logs of each parameter vector run in this process (``workers=1``) or in a pool of two
    processes: the optimiser gets the per-log errors in the logs' order either way, so the search
    path, the parameters, every error and the run count are identical, bit for bit (``==`` on
    floats). ekf7: Nelder-Mead on two parameters; ekf7-rts: Brent, and the smoother's kernels."""
    rng = np.random.default_rng(29)
    logs = [
        prepare_log(static_log(rng, 8.0, SIGMA_G_RAD_S_RTHZ, SIGMA_A_M_S2_RTHZ), f"w{k}", calibration="none")
        for k in range(2)
    ]
    one, two = tune(logs, estimator, workers=1), tune(logs, estimator, workers=2)
    assert (one.workers, two.workers) == (1, 2)
    assert tune(logs[:1], estimator, workers=4, cross_validate=False).workers == 1  # one per log at most
    d1, d2 = one.to_dict(), two.to_dict()
    for d in (d1, d2):
        del d["wall_s"], d["cpu_s"], d["workers"]
    assert d1 == d2
    assert two.cpu_s > 0.0  # the workers' CPU time is counted


def test_workers_must_be_at_least_one():
    from qtrhlog.errors import UsageError

    rng = np.random.default_rng(2)
    logs = [prepare_log(static_log(rng, 2.0, 0.002, 0.04), "w", calibration="none")]
    with pytest.raises(UsageError, match="--workers must be a whole number >= 1"):
        tune(logs, "cf", workers=0)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["-e", "accel"], "declares no tunable parameters"),
        (["-e", "ekf7", "--params-to-tune", "init_row_std"], "init_row_std cannot be tuned"),
        (["-e", "cf", "--criterion", "yaw"], "--criterion must be one of tilt, heading"),
        (["-e", "cf", "--set", "cf.tau_s=soon"], "cf: parameter tau_s takes float | None"),
    ],
)
def test_tune_usage_errors_are_exit_2(capsys, tmp_path, args, needle):
    rc = main(["tune", str(tmp_path / "missing.mcap"), *args])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err, err


def test_heading_needs_a_magnetometer():
    rng = np.random.default_rng(1)
    logs = [prepare_log(static_log(rng, 5.0, 0.002, 0.04), "nomag", calibration="none")]
    from qtrhlog.errors import UsageError

    with pytest.raises(UsageError, match="needs a magnetometer in every log.*nomag"):
        tune(logs, "cf", criterion="heading")


def test_heading_criterion_on_logs_with_a_magnetometer():
    from qtrhlog.records import MagStream

    rng = np.random.default_rng(11)
    logs = []
    for k in range(2):
        log = static_log(rng, 20.0, SIGMA_G_RAD_S_RTHZ, SIGMA_A_M_S2_RTHZ)
        n = len(log.imu.t_ns)
        field_t = np.array([0.0, 20e-6, -40e-6]) + 0.5e-6 * rng.standard_normal((n, 3))  # north along world Y
        logs.append(
            prepare_log(
                log.replace(mag=MagStream(t_ns=log.imu.t_ns, mag_T=field_t)), f"m{k}", calibration="none"
            )
        )
    r = tune(logs, "cf", criterion="heading")
    assert r.criterion == "heading" and all(x.cv_deg is not None and math.isfinite(x.cv_deg) for x in r.logs)
    # the search minimised the mean heading RMS: it is no worse than the default's (2 s), up to the
    # optimiser's tolerance and the nearest-sample pairing (rates equal: none)
    assert r.mean("in_sample_deg") <= r.mean("default_deg") * 1.02


def test_on_broad_the_tuned_mean_is_no_worse_than_the_default(shared_data):
    from qtrhlog.io import read_log

    paths = sorted((shared_data / "broad").glob("*.hdf5"))[:2]
    if len(paths) < 2:
        pytest.skip("needs two BROAD trials")
    logs = [prepare_log(read_log(p), p.stem) for p in paths]
    r = tune(logs, "cf")
    tau = r.params["tau_s"]
    assert 0.05 < tau < 100.0
    # the objective is the mean of the per-trial inclination RMS, the quantity compared here (up to
    # the nearest-sample pairing inside the optimiser: BROAD's IMU and optical samples share one
    # clock, so the pairing is exact and 1 % covers rounding and the optimiser's tolerance)
    assert r.mean("in_sample_deg") <= r.mean("default_deg") * 1.01
    assert all(x.cv_deg is not None and x.cv_deg >= 0.0 for x in r.logs)


def test_tune_the_smoother(capsys, tmp_path):
    """``tune --estimator ekf7-rts``: the smoother's noise densities searched with leave-one-log-out
    cross-validation like the filter's, the parameter file written under its own section. The
    search minimises the mean per-log RMS, so the in-sample mean is no worse than the default's
    (2 % for the optimiser's tolerance and the nearest-sample pairing; equal rates: none)."""
    import qtrhlog.io as io

    rng = np.random.default_rng(17)
    paths = []
    for k in range(2):
        p = tmp_path / f"r{k}.mcap"
        io.write_log(static_log(rng, 10.0, SIGMA_G_RAD_S_RTHZ, SIGMA_A_M_S2_RTHZ), p)
        paths.append(p)
    out = tmp_path / "rts.toml"
    args = ["tune", *map(str, paths), "-e", "ekf7-rts", "--calibration", "none", "-o", str(out), "--json"]
    rc = main(args)
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    d = json.loads(cap.out)
    assert d["estimator"] == "ekf7-rts"
    assert set(d["params"]) == {"accel_noise_m_s2_rthz"}  # the smoothers' default search
    assert all(x["cv_deg"] is not None and math.isfinite(x["cv_deg"]) for x in d["logs"])
    mean = lambda k: sum(x[k] for x in d["logs"]) / len(d["logs"])  # noqa: E731
    assert mean("in_sample_deg") <= mean("default_deg") * 1.02
    import tomllib

    assert set(tomllib.loads(out.read_text())["ekf7-rts"]) == set(d["params"])


def rest_motion_rest_log(rng: np.random.Generator) -> FlightLog:
    """8 s still, 20 s rolling 0.3 rad at 0.25 Hz with a 0.02 rad/s roll-gyro bias that appears with
    the motion, 10 s still; 200 Hz; the true attitude as the reference."""
    from qtrhlog.conventions import R_WB_from_euler

    dt = 1.0 / RATE_HZ
    t = np.arange(0, 38.0, dt)
    w = 2 * np.pi * 0.25
    moving = (t >= 8.0) & (t < 28.0)
    tm = t - dt / 2
    euler = np.stack([np.where(moving, 0.3 * np.sin(w * (t - 8.0)), 0.0), 0 * t, 0 * t], axis=1)
    rate = np.where((tm >= 8.0) & (tm < 28.0), 0.3 * w * np.cos(w * (tm - 8.0)), 0.0)
    gyro = np.stack([rate + 0.02 * moving, 0 * t, 0 * t], axis=1) + 0.002 * rng.standard_normal((t.size, 3))
    acc = np.einsum("nji,j->ni", R_WB_from_euler(*euler.T), np.array([0.0, 0.0, G_M_S2]))
    acc += 0.02 * rng.standard_normal(acc.shape)
    t_ns = (1_000_000_000 + np.round(t * 1e9)).astype(np.int64)
    ref = AttitudeStream(t_ns=t_ns, euler_rad=euler, source="test truth")
    return FlightLog(imu=ImuStream(t_ns=t_ns, gyro_rad_s=gyro, accel_m_s2=acc), reference=ref)


def test_a_diverged_tuned_run_is_said():
    """With the accelerometer all but ignored (a fixed 50 m/s^2/sqrt(Hz)) no bias random walk lets
    ekf7 follow the bias that appears in motion: every tuned run ends tens of degrees off at the
    last rest, which the rest test reports as a divergence; tune marks the in-sample and the
    cross-validated results as diverged and warns, rather than print a bare error."""
    rng = np.random.default_rng(5)
    logs = [prepare_log(rest_motion_rest_log(rng), f"trial{k}", calibration="none") for k in range(2)]
    base = {"accel_noise_m_s2_rthz": 50.0, "nis_window_s": 0.0}
    r = tune(logs, "ekf7", params_to_tune=["gyro_bias_rw_rad_s_rts"], base=base, workers=1)
    for x in r.logs:
        assert x.in_sample_diverged_at_s is not None and x.cv_diverged_at_s is not None
        assert 28.0 < x.in_sample_diverged_at_s < 32.0  # the last rest (seconds from the first sample)
    said = [w for w in r.warnings if "diverged on" in w]
    assert len(said) == 4 and "on the other logs diverged on trial0" in " ".join(said)
    doc = r.to_dict()["logs"][0]
    assert doc["cv_diverged_at_s"] is not None and doc["in_sample_diverged_at_s"] is not None
