"""geotri: exact, fast triangulation of geospatial layers.

>>> import geotri
>>> tri = geotri.delaunay([[0, 0], [2, 0], [1, 2], [1, 0.5]])
>>> tri.triangles.shape
(3, 3)
"""
from . import predicates
from .delaunay import DegenerateInputWarning, ZConflictWarning, delaunay
from .errors import (DegenerateInputError, GeotriError, GeotriWarning, InputError,
                     ValidationError)
from .triangulation import Triangulation
from .constrained import triangulate
from .refine import RefinementWarning, refine
from . import testing
from . import polygon
from . import tin

__version__ = "0.1.0"

__all__ = [
    "DegenerateInputError", "DegenerateInputWarning", "GeotriError", "GeotriWarning",
    "InputError", "RefinementWarning", "Triangulation", "ValidationError", "delaunay",
    "polygon", "predicates", "refine", "testing", "tin", "triangulate", "ZConflictWarning",
]
