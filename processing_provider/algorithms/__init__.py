"""One module per algorithm; ALGORITHMS lists the classes the provider adds."""
from .build_tin import BuildTinAlgorithm
from .constrained_delaunay import ConstrainedDelaunayAlgorithm
from .delaunay import DelaunayAlgorithm
from .tin_interpolation import TinInterpolationAlgorithm
from .triangulate_polygons import TriangulatePolygonsAlgorithm

ALGORITHMS = [DelaunayAlgorithm, ConstrainedDelaunayAlgorithm, BuildTinAlgorithm,
              TinInterpolationAlgorithm, TriangulatePolygonsAlgorithm]
