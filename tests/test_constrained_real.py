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


def test_quality_mesh_of_the_real_layers(helsinki):
    """Ruppert refinement at 30 degrees on OSM areas (holes) crossed by roads."""
    areas, roads, _ = helsinki
    base = geotri.triangulate(areas + roads)
    mesh = geotri.refine(base, min_angle=30).validate()
    assert mesh.refinement_complete and mesh.steiner_count > 0
    # Independent angle check: only triangles protected by small input angles
    # (OSM roads meet areas at any angle) stay below the bound.
    c = mesh.points[mesh.triangles]
    sides = [c[:, (j + 2) % 3] - c[:, (j + 1) % 3] for j in range(3)]
    length = [np.hypot(*s.T) for s in sides]
    cos_a = (length[1] ** 2 + length[2] ** 2 - length[0] ** 2) / (2 * length[1] * length[2])
    cos_b = (length[0] ** 2 + length[2] ** 2 - length[1] ** 2) / (2 * length[0] * length[2])
    cos_c = (length[0] ** 2 + length[1] ** 2 - length[2] ** 2) / (2 * length[0] * length[1])
    smallest = np.degrees(np.arccos(np.clip(np.maximum.reduce([cos_a, cos_b, cos_c]), -1, 1)))
    low = set(np.flatnonzero(smallest < 30 - 1e-7))
    assert low <= set(mesh.unrefined)
    reasons = dict(zip(*np.unique(mesh.unrefined_reason, return_counts=True)))
    assert set(reasons) <= {"small input angle", "resolution"}
    # Those too small for float64 are a handful; all are rare.
    assert reasons.get("resolution", 0) < 1e-3 * len(mesh)
    # OSM roads meet areas at small angles everywhere: about 6 % are protected.
    assert len(low) < 0.08 * len(mesh)
    # Regions survive refinement: every triangle lies in the polygon it names.
    centroids = shapely.points(c.mean(axis=1))
    owners = np.array(areas + roads, dtype=object)[mesh.region]
    assert shapely.covers(shapely.buffer(owners, 1e-6), centroids).all()
    # The same domain area as before refinement.
    assert abs(mesh.areas.sum() - base.areas.sum()) <= 1e-9 * base.areas.sum()
