"""One module per algorithm; ALGORITHMS lists the classes the provider adds."""
from .build_tin import BuildTinAlgorithm
from .constrained_delaunay import ConstrainedDelaunayAlgorithm
from .cut_fill import CutFillAlgorithm
from .delaunay import DelaunayAlgorithm
from .drape import DrapeAlgorithm
from .surface_information import SurfaceInformationAlgorithm
from .tin_interpolation import TinInterpolationAlgorithm
from .triangulate_polygons import TriangulatePolygonsAlgorithm

ALGORITHMS = [DelaunayAlgorithm, ConstrainedDelaunayAlgorithm, BuildTinAlgorithm,
              TinInterpolationAlgorithm, TriangulatePolygonsAlgorithm, DrapeAlgorithm,
              SurfaceInformationAlgorithm, CutFillAlgorithm]
