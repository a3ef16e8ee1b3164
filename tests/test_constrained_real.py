"""Constrained triangulation of real OpenStreetMap layers (sample_data/helsinki)."""
from pathlib import Path

import fiona
import numpy as np
import pyproj
import pytest
import shapely
from shapely.geometry import shape

import geotri
from geotri import testing as gt

HELSINKI = Path(__file__).resolve().parents[1] / "sample_data" / "helsinki"
TO_UTM35 = pyproj.Transformer.from_crs("EPSG:4326", "EPSG:32635", always_xy=True)


def layer(name):
    """The features of one Helsinki layer, reprojected to UTM 35N (metres)."""
    with fiona.open(HELSINKI / f"{name}.gpkg") as src:
        geoms = [shape(f["geometry"]) for f in src if f["geometry"] is not None]
    return [shapely.transform(g, lambda xy: np.column_stack(TO_UTM35.transform(*xy.T)))
            for g in geoms]


@pytest.fixture(scope="module")
def helsinki():
    return layer("areas"), layer("roads"), layer("water_lines")


def test_roads_cross_areas_and_every_constraint_is_kept(helsinki):
    areas, roads, water = helsinki
    tri = geotri.triangulate(areas + roads + water, exterior="keep").validate()
    # validate() checks that every input segment is a chain of constraint
    # edges; crossings of roads create vertices that come from no input row.
    assert (tri.source_index < 0).sum() > 100
    assert set(np.unique(tri.region)) >= {-1, 0}
    # The convex hull of all vertices is covered exactly.
    hull = shapely.convex_hull(shapely.multipoints(tri.points))
    assert gt.deviation(tri, hull) < 1e-12


def test_areas_clip_the_domain(helsinki):
    areas, roads, _ = helsinki
    tri = geotri.triangulate(areas + roads).validate()
    assert (tri.region >= 0).all()
    # Every kept triangle lies in the polygon its region names.
    centroids = shapely.points(tri.points[tri.triangles].mean(axis=1))
    owners = np.array(areas + roads, dtype=object)[tri.region]
    inside = shapely.covers(owners, centroids)
    assert inside.all(), f"{(~inside).sum()} triangles outside their region"
