"""qtrhlog: offline multirotor flight-log analysis and attitude-estimator evaluation.

Implements the system of the thesis "Quadrotor Hovercraft Structure, State Estimation and Control"
(classic and tilted-rotor quadrotors), with the corrections listed in the project's errata.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("qtrhlog")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0+unknown"

__all__ = ["__version__"]
