"""The plant simulator: classic and tilted-rotor (QTRH) quadrotors, the thesis's controllers,
realistic sensors, and scenarios that return a :class:`~qtrhlog.records.FlightLog` with truth.

Public API::

    simulate(scenario, *, seed=0, duration_s=None, imu_rate_hz=1000.0, frame=None, beta_deg=None,
             dl=None, vibration=True, absorber=False, controller=None, pos_kp=None, pos_kd=None,
             inner_gains=None, x0=None, y0=None, feedback=None, overrides=None,
             progress=None) -> FlightLog

Modules: :mod:`.params` (frozen parameter dataclasses, TOML presets), :mod:`.geometry` (rotor
layout and allocation), :mod:`.core` (the compiled plant, controllers and RK4 loop), :mod:`.loop`
(driver), :mod:`.trajectories` (reference motions), :mod:`.scenarios` (scenarios and
:func:`simulate`), :mod:`.sensors` (IMU, magnetometer, potentiometers, thermopile).
``simulate`` never writes files; ``qtrhlog simulate`` writes the log with :func:`qtrhlog.io.write_log`.
"""

from qtrhlog.sim.params import (
    AttitudeController,
    AttitudeModel,
    ControlParams,
    Feedback,
    Frame,
    GainUnits,
    LiftCoupling,
    OnboardImuParams,
    Scenario,
    VehicleParams,
    thesis_ch6_preset,
)

_SCENARIO_NAMES = ("ScenarioParams", "SimConfig", "build_config", "run_config", "simulate")


def __getattr__(name: str):  # noqa: ANN202 - lazy import keeps numba out of `import qtrhlog.sim.sensors`
    if name in _SCENARIO_NAMES:
        from qtrhlog.sim import scenarios

        return getattr(scenarios, name)
    raise AttributeError(f"module 'qtrhlog.sim' has no attribute {name!r}")


__all__ = [
    "AttitudeController",
    "AttitudeModel",
    "ControlParams",
    "Feedback",
    "Frame",
    "GainUnits",
    "LiftCoupling",
    "OnboardImuParams",
    "Scenario",
    "ScenarioParams",
    "SimConfig",
    "VehicleParams",
    "build_config",
    "run_config",
    "simulate",
    "thesis_ch6_preset",
]
