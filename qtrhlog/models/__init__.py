"""Shared physical models used by more than one stage (e.g. the IMU absorber mount).

Modules here are pure physics on numpy/scipy: they import only :mod:`qtrhlog.conventions`,
:mod:`qtrhlog.errors` and :mod:`qtrhlog.records`, never a stage (io, sim, vibration, ...), so
that both the simulator and the vibration analysis can import them without importing each other.
"""
