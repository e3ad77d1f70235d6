"""Vibration analysis and the dynamic vibration absorber (thesis sections 2.5, 4.5; issue 5).

* :func:`analyse_vibration` -- Welch PSD and spectrogram of accel and gyro, rotor-speed-indexed
  spectra and 1x/2x/3x band RMS, ArduPilot VIBE-style levels with a verdict, clipping counts
  (-> :class:`~qtrhlog.records.vibration.VibrationReport`);
* :func:`design_absorber` -- the three-axis absorber mount tuned on the log's spectra, with the
  attenuation predicted over the log's rotor-speed spread
  (-> :class:`~qtrhlog.records.vibration.AbsorberDesign`);
* :func:`predict_mounted_log` -- the offline what-if: the log's IMU as it would have been measured
  on the mount (a :class:`~qtrhlog.records.FlightLog` to re-run estimators on); :func:`compare`.

The physics lives in :mod:`qtrhlog.models.absorber` (shared with the simulator). This stage imports
only records, conventions, errors and models.
"""

from qtrhlog.vibration.analysis import analyse_vibration
from qtrhlog.vibration.design import design_absorber, predicted_ratios
from qtrhlog.vibration.spectra import SpectrumConfig
from qtrhlog.vibration.whatif import compare, predict_mounted_log

__all__ = [
    "SpectrumConfig",
    "analyse_vibration",
    "compare",
    "design_absorber",
    "predict_mounted_log",
    "predicted_ratios",
]
