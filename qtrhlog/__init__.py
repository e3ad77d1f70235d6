"""qtrhlog: offline multirotor flight-log analysis and attitude-estimator evaluation.

Implements the system of the thesis "Quadrotor Hovercraft Structure, State Estimation and Control"
(classic and tilted-rotor quadrotors), with the corrections listed in the project's errata.

``__version__`` is looked up on first use (``importlib.metadata`` costs ~50 ms to import, which
every command would pay at start-up otherwise).
"""

from __future__ import annotations

__all__ = ["__version__"]


def __getattr__(name: str) -> str:
    if name != "__version__":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from importlib.metadata import PackageNotFoundError, version

    try:
        value = version("qtrhlog")
    except PackageNotFoundError:  # running from a source tree that was not installed
        value = "0+unknown"
    globals()["__version__"] = value  # found once; later lookups are plain attribute reads
    return value
