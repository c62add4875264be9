"""aeroharvest: arrays of flutter-based piezoelectric energy harvesters, coupled through a 2D
free-wake unsteady vortex-lattice method (after Roccia et al. 2020).

>>> import aeroharvest as ah
>>> h = ah.Harvester.erturk2010()
>>> layout = ah.vertical(h, n=2, spacing=h.b)     # d/b = 1
"""

from __future__ import annotations

from . import _core as _core  # loaded first: a missing or stale build fails at import
from ._version import __version__
from .checkpoint import CheckpointError
from .flutter import FlutterResult, flutter_speed
from .harvester import Harvester
from .kernels import induced_velocity, self_induced_velocity
from .layout import Layout, single, staggered, tandem, vertical
from .results import Result, ResultFileError
from .simulate import (
    AtRestWarning,
    RunTerminated,
    SimulationError,
    resume,
    simulate,
    simulate_motion,
)

__all__ = [
    "AtRestWarning",
    "CheckpointError",
    "FlutterResult",
    "Harvester",
    "Layout",
    "Result",
    "ResultFileError",
    "RunTerminated",
    "SimulationError",
    "__version__",
    "analysis",
    "flutter_speed",
    "induced_velocity",
    "plotting",
    "resume",
    "self_induced_velocity",
    "simulate",
    "simulate_motion",
    "single",
    "staggered",
    "tandem",
    "vertical",
]


_LAZY_MODULES = ("analysis", "plotting")  # scipy.signal and matplotlib cost ~1 s to import


def __getattr__(name: str):
    """Import ``aeroharvest.analysis`` and ``aeroharvest.plotting`` on first use."""
    if name in _LAZY_MODULES:
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    """The public names, the lazily imported modules among them (for tab completion)."""
    return sorted(set(globals()) | set(__all__))
