"""geotri: exact, fast triangulation of geospatial layers.

>>> import geotri
>>> tri = geotri.delaunay([[0, 0], [2, 0], [1, 2], [1, 0.5]])
>>> tri.triangles.shape
(3, 3)

``import geotri`` is quick: the submodules ``polygon``, ``predicates``,
``testing`` and ``tin`` are imported when first used, and the compiled
kernels (numba) when a function first needs one; ``geotri.warmup()``
compiles them all ahead (into numba's cache, for later processes too).
"""
import importlib

from .delaunay import DegenerateInputWarning, ZConflictWarning, delaunay
from .errors import (DegenerateInputError, GeotriError, GeotriWarning, InputError,
                     ValidationError)
from .triangulation import Triangulation
from .constrained import triangulate, triangulate_each
from .refine import RefinementWarning, refine

__version__ = "0.1.0"

__all__ = [
    "DegenerateInputError", "DegenerateInputWarning", "GeotriError", "GeotriWarning",
    "InputError", "RefinementWarning", "Triangulation", "ValidationError", "delaunay",
    "polygon", "predicates", "refine", "testing", "tin", "triangulate", "triangulate_each",
    "warmup", "ZConflictWarning",
]

_SUBMODULES = ("polygon", "predicates", "testing", "tin")


def __getattr__(name):
    # PEP 562: called only for names not yet in the module, so each submodule
    # is imported once (importing it also binds it here).
    if name in _SUBMODULES:
        return importlib.import_module(f"{__name__}.{name}")
    if name == "warmup":
        return importlib.import_module(f"{__name__}._warmup").warmup
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
