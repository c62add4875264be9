"""aeroharvest: arrays of flutter-based piezoelectric energy harvesters, coupled through a 2D
free-wake unsteady vortex-lattice method (after Roccia et al. 2020).

>>> import aeroharvest as ah
>>> h = ah.Harvester.erturk2010()
>>> layout = ah.vertical(h, n=2, spacing=h.b)     # d/b = 1
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from . import _core
from .harvester import Harvester
from .kernels import induced_velocity, self_induced_velocity
from .layout import Layout, single, staggered, tandem, vertical

try:
    __version__ = version("aeroharvest")
except PackageNotFoundError:  # running from a source tree
    __version__ = _core.__version__

__all__ = [
    "Harvester",
    "Layout",
    "induced_velocity",
    "self_induced_velocity",
    "single",
    "staggered",
    "tandem",
    "vertical",
    "__version__",
]
