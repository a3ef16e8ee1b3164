"""GeoParquet output (#15.4): every vector writer and command writes `.parquet`
as GeoParquet 1.1 (WKB geometry, `geo` metadata with the CRS as PROJJSON, a
bbox covering column), read back with pyarrow, shapely, geopandas and DuckDB."""
import json
import os

import fiona
import numpy as np
import pyproj
import pytest
import shapely

import geotri
from geotri.cli import main
from geotri.errors import GeotriError, InputError
from geotri.io import (tin_layer_paths, write_contours, write_points, write_tin,
                       write_triangles)
from geotri.tin import Contours, Layer, build_tin

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

UTM = pyproj.CRS("EPSG:32632")
ORIGIN = np.array([400_000.0, 5_600_000.0])
BBOX_FIELDS = ["xmin", "ymin", "xmax", "ymax"]


def run(*argv):
    return main([str(a) for a in argv])


def site_points(n=400, seed=0):
    rng = np.random.default_rng(seed)
    xy = ORIGIN + rng.random((n, 2)) * 1000
    return np.column_stack([xy, 100 + rng.random(n) * 20])


@pytest.fixture(scope="module")
def tin():
    """Points, a hard breakline and a boundary: every edge kind but soft, named layers."""
    road = shapely.LineString([(ORIGIN[0] + 50, ORIGIN[1] + 500, 130.0),
                               (ORIGIN[0] + 950, ORIGIN[1] + 520, 130.0)])
    boundary = shapely.Point(*(ORIGIN + 500)).buffer(450, 16)
    made = build_tin(Layer(shapely.points(site_points()), name="spots"),
                     breaklines=[Layer([road], name="roads")],
                     boundary=Layer([boundary], name="site")).validate()
    made.crs = UTM
    return made


@pytest.fixture
def small_chunks(monkeypatch):
    """Chunks (row groups) of 97 features: every layer spans several."""
    import geotri.io.write as write_module
    monkeypatch.setattr(write_module, "_CHUNK", 97)


def geo(path):
    return json.loads(pq.ParquetFile(path).metadata.metadata[b"geo"])


def geometries(table):
    return shapely.from_wkb(table["geometry"].to_numpy(zero_copy_only=False))


def edge_ends(tin):
    half = np.asarray(tin.halfedges)
    once = np.flatnonzero(half < np.arange(half.size))
    tri = np.asarray(tin.triangles).ravel()
    return once, np.stack([tri[once], tri[once - once % 3 + (once % 3 + 1) % 3]], axis=1)


# --- the format ---------------------------------------------------------------------

@pytest.mark.parametrize("layer, geometry_type", [("triangles", "Polygon Z"),
                                                  ("edges", "LineString Z"),
                                                  ("nodes", "Point Z")])
def test_tin_layers_carry_geoparquet_1_1_metadata(tin, tmp_path, small_chunks, layer,
                                                  geometry_type):
    (path,) = write_tin(tmp_path / "tin.parquet", tin, layers=(layer,))
    assert os.path.basename(path) == f"tin_{layer}.parquet"
    meta = geo(path)
    assert meta["version"] == "1.1.0" and meta["primary_column"] == "geometry"
    column = meta["columns"]["geometry"]
    assert column["encoding"] == "WKB" and column["geometry_types"] == [geometry_type]
    assert pyproj.CRS.from_json_dict(column["crs"]) == UTM
    assert column["crs"] == UTM.to_json_dict()                      # PROJJSON, not WKT
    assert column["covering"] == {"bbox": {k: ["bbox", k] for k in BBOX_FIELDS}}
    table = pq.read_table(path)
    geoms = geometries(table)
    assert list(column["bbox"]) == list(shapely.total_bounds(geoms))
    assert table.schema.field("geometry").type == pa.binary()
    assert table.schema.field("bbox").type == pa.struct([(k, pa.float64()) for k in BBOX_FIELDS])
    bbox = np.column_stack([table["bbox"].combine_chunks().field(k).to_numpy()
                            for k in BBOX_FIELDS])
    assert np.array_equal(bbox, shapely.bounds(geoms))
    # ISO WKB with Z (type 1000 + n), as the spec asks; GEOS writes the same bytes.
    wkb = table["geometry"].to_pylist()
    assert wkb == shapely.to_wkb(geoms, flavor="iso", output_dimension=3).tolist()


def test_row_groups_carry_bbox_statistics_for_spatial_filtering(tin, tmp_path, small_chunks):
    (path,) = write_tin(tmp_path / "tin.parquet", tin, layers=("triangles",))
    meta = pq.ParquetFile(path).metadata
    assert meta.num_row_groups == -(-len(tin) // 97) > 2
    table = pq.read_table(path)
    start = 0
    for k in range(meta.num_row_groups):
        group = meta.row_group(k)
        stats = {group.column(c).path_in_schema: group.column(c).statistics
                 for c in range(group.num_columns)}
        rows = table.slice(start, group.num_rows)
        bounds = shapely.bounds(geometries(rows))
        assert stats["bbox.xmin"].min == bounds[:, 0].min()
        assert stats["bbox.ymax"].max == bounds[:, 3].max()
        assert stats["geometry"] is None or not stats["geometry"].has_min_max
        start += group.num_rows


def test_data_without_a_crs_says_so_with_json_null(tmp_path):
    """A missing "crs" key would mean OGC:CRS84 (longitude/latitude): it must be null."""
    tri = geotri.delaunay(site_points(50)[:, :2])
    tri.validate()
    path = write_triangles(tmp_path / "local.parquet", tri, None)
    column = geo(path)["columns"]["geometry"]
    assert "crs" in column and column["crs"] is None
    assert column["geometry_types"] == ["Polygon"]


def test_empty_layer_is_a_valid_file_without_bbox(tmp_path):
    none = Contours(np.array([], dtype=object), np.array([], dtype=float))
    path = write_contours(tmp_path / "none.parquet", none, UTM)
    assert pq.read_table(path).num_rows == 0
    column = geo(path)["columns"]["geometry"]
    assert "bbox" not in column and column["geometry_types"] == ["LineString Z"]


# --- round trips ----------------------------------------------------------------------

def test_triangles_round_trip_geometry_and_attributes(tin, tmp_path, small_chunks):
    (path,) = write_tin(tmp_path / "tin.parquet", tin, layers=("triangles",))
    table = pq.read_table(path)
    rings = shapely.get_coordinates(geometries(table), include_z=True).reshape(-1, 4, 3)
    corners = np.column_stack([tin.points, tin.z])[tin.triangles]
    assert np.array_equal(rings[:, :3], corners) and np.array_equal(rings[:, 3], corners[:, 0])
    measures = tin.measures()
    assert table["id"].to_pylist() == list(range(len(tin)))
    for name in ("area", "slope", "aspect", "min_angle"):
        assert np.array_equal(table[name].to_numpy(), getattr(measures, name), equal_nan=True)
    assert np.array_equal(table["region"].to_numpy(), tin.region)


def test_edges_and_nodes_round_trip(tin, tmp_path, small_chunks):
    paths = write_tin(tmp_path / "tin.parquet", tin, layers=("edges", "nodes"))
    edges, nodes = (pq.read_table(p) for p in paths)
    once, ends = edge_ends(tin)
    xyz = np.column_stack([tin.points, tin.z])
    lines = shapely.get_coordinates(geometries(edges), include_z=True).reshape(-1, 2, 3)
    assert np.array_equal(lines, xyz[ends])
    kind = np.asarray(tin.edge_kind)[once]
    names = ["", "breakline", "soft breakline", "boundary"]
    assert edges["kind"].to_pylist() == [names[max(k, 0)] for k in kind]
    assert edges["breakline"].to_pylist() == [int(k in (1, 2)) for k in kind]
    layer = np.asarray(tin.edge_layer)[once]
    assert edges["layer"].to_pylist() == [tin.layers[k] if k >= 0 else "" for k in layer]
    assert set(edges["layer"].to_pylist()) == {"", "roads", "site"}
    assert np.array_equal(shapely.get_coordinates(geometries(nodes), include_z=True), xyz)
    assert nodes["src_row"].to_pylist() == np.asarray(tin.source_index).tolist()
    assert nodes["src_fid"].to_pylist() == np.asarray(tin.vertex_fid).tolist()
    assert nodes["layer"].to_pylist() == [tin.layers[k] if k >= 0 else ""
                                          for k in tin.vertex_layer]


def test_triangles_and_points_of_a_triangulation_match_the_geopackage(tmp_path, small_chunks):
    """write_triangles / write_points give the same features in both formats."""
    tri = geotri.delaunay(site_points(300))
    tri.validate()
    for writer in (write_triangles, write_points):
        parquet = pq.read_table(writer(tmp_path / f"{writer.__name__}.parquet", tri, UTM))
        with fiona.open(writer(tmp_path / f"{writer.__name__}.gpkg", tri, UTM)) as src:
            features = list(src)
        assert parquet.num_rows == len(features)
        for name in features[0].properties:
            assert parquet[name].to_pylist() == [f.properties[name] for f in features]
        ours = geometries(parquet)
        assert all(shapely.equals_exact(ours, [shapely.geometry.shape(f.geometry)
                                               for f in features], 0.0))


def test_contours_round_trip(tin, tmp_path):
    lines = tin.contours(interval=2)
    path = write_contours(tmp_path / "contours.parquet", lines, UTM)
    table = pq.read_table(path)
    assert table["level"].to_pylist() == lines.levels.tolist()
    assert all(shapely.equals_exact(geometries(table), lines.lines, 0.0))
    assert geo(path)["columns"]["geometry"]["geometry_types"] == ["LineString Z"]


def test_output_crs_is_the_files_crs_and_coordinates_move(tin, tmp_path):
    wgs84 = pyproj.CRS("EPSG:4326")
    (path,) = write_tin(tmp_path / "tin.parquet", tin, layers=("nodes",), output_crs=wgs84)
    column = geo(path)["columns"]["geometry"]
    assert pyproj.CRS.from_json_dict(column["crs"]) == wgs84
    lon, lat = pyproj.Transformer.from_crs(UTM, wgs84, always_xy=True).transform(
        tin.points[:, 0], tin.points[:, 1])
    coords = shapely.get_coordinates(geometries(pq.read_table(path)), include_z=True)
    assert np.array_equal(coords, np.column_stack([lon, lat, tin.z]))
    assert column["bbox"] == [lon.min(), lat.min(), lon.max(), lat.max()]


# --- other readers --------------------------------------------------------------------

def test_geopandas_reads_the_layers(tin, tmp_path):
    geopandas = pytest.importorskip("geopandas")
    paths = write_tin(tmp_path / "tin.parquet", tin)
    for path, expected in zip(paths, ("Polygon", "LineString", "Point")):
        frame = geopandas.read_parquet(path)
        assert frame.crs == UTM
        assert set(frame.geom_type) == {expected} and frame.has_z.all()
    nodes = geopandas.read_parquet(paths[2])
    assert np.array_equal(shapely.get_coordinates(nodes.geometry.values, include_z=True),
                          np.column_stack([tin.points, tin.z]))
    window = (ORIGIN[0] + 400, ORIGIN[1] + 400, ORIGIN[0] + 600, ORIGIN[1] + 600)
    inside = geopandas.read_parquet(paths[0], bbox=window)           # through the covering
    boxes = shapely.bounds(geopandas.read_parquet(paths[0]).geometry.values)
    overlaps = ((boxes[:, 0] <= window[2]) & (boxes[:, 2] >= window[0])
                & (boxes[:, 1] <= window[3]) & (boxes[:, 3] >= window[1]))
    assert 0 < len(inside) == overlaps.sum()


def test_duckdb_reads_the_layers(tin, tmp_path):
    duckdb = pytest.importorskip("duckdb")
    (path,) = write_tin(tmp_path / "tin.parquet", tin, layers=("triangles",))
    con = duckdb.connect()
    count, total_area = con.execute(
        f"select count(*), sum(area) from read_parquet('{path}')").fetchone()
    assert count == len(tin) and total_area == pytest.approx(tin.measures().area.sum())
    x = ORIGIN[0] + 500
    (east,) = con.execute(f"select count(*) from read_parquet('{path}') "
                          f"where bbox.xmin > {x}").fetchone()
    assert east == int((tin.points[tin.triangles][:, :, 0].min(axis=1) > x).sum())
    (key,) = con.execute(f"select value from parquet_kv_metadata('{path}') "
                         "where key = 'geo'").fetchone()
    assert json.loads(key)["version"] == "1.1.0"


def test_gdal_reads_the_layers_where_it_has_the_parquet_driver(tin, tmp_path):
    """GDAL reads GeoParquet only when built with Arrow: neither the pyogrio
    wheel here nor Debian 12's GDAL 3.6 (QGIS 3.22) is."""
    pyogrio = pytest.importorskip("pyogrio")
    if "Parquet" not in pyogrio.list_drivers():
        pytest.skip("this GDAL has no Parquet driver")
    (path,) = write_tin(tmp_path / "tin.parquet", tin, layers=("nodes",))
    frame = pyogrio.read_dataframe(path)
    assert pyproj.CRS(frame.crs) == UTM and len(frame) == len(tin.points)


# --- atomic writing -------------------------------------------------------------------

def test_a_failure_part_way_leaves_nothing_and_keeps_the_old_file(tin, tmp_path,
                                                                  small_chunks, monkeypatch):
    paths = write_tin(tmp_path / "tin.parquet", tin, layers=("triangles", "nodes"))
    before = {name: (tmp_path / name).read_bytes() for name in os.listdir(tmp_path)}
    real = pq.ParquetWriter.write_batch
    calls = []

    def fail_on_the_third_triangles(self, batch, *args, **kwargs):
        if "area" in batch.schema.names:          # the triangles (the nodes go beside)
            calls.append(batch.num_rows)
            if len(calls) == 3:
                raise OSError(28, "No space left on device")
        return real(self, batch, *args, **kwargs)

    monkeypatch.setattr(pq.ParquetWriter, "write_batch", fail_on_the_third_triangles)
    with pytest.raises(GeotriError, match=r"cannot write .*tin_triangles\.parquet: the disk "
                                          r"is full"):
        write_tin(tmp_path / "tin.parquet", tin, layers=("triangles", "nodes"),
                  overwrite=True)
    assert len(calls) == 3
    assert {name: (tmp_path / name).read_bytes() for name in os.listdir(tmp_path)} == before
    assert sorted(map(os.path.basename, paths)) == sorted(before)


def test_a_full_disk_is_a_clear_error_and_leaves_nothing(tiny_disk):
    big = build_tin(site_points(20_000, seed=3)).validate()
    with pytest.raises(GeotriError, match=r"cannot write .*tin_triangles\.parquet: the disk "
                                          r"is full"):
        write_tin(tiny_disk / "tin.parquet", big, UTM)
    assert os.listdir(tiny_disk) == []


def test_a_read_only_folder_is_refused_before_writing(tin, read_only_folder):
    with pytest.raises(GeotriError):
        write_tin(read_only_folder / "tin.parquet", tin)
    assert os.listdir(read_only_folder) == []


def test_existing_output_needs_overwrite(tin, tmp_path):
    path = write_triangles(tmp_path / "t.parquet", tin, UTM)
    before = (tmp_path / "t.parquet").read_bytes()
    with pytest.raises(InputError, match="already exists"):
        write_triangles(path, tin, UTM)
    assert (tmp_path / "t.parquet").read_bytes() == before


def test_tin_layer_paths_name_one_file_per_layer():
    assert tin_layer_paths("out/tin.parquet", ("triangles", "nodes")) == \
        ["out/tin_triangles.parquet", "out/tin_nodes.parquet"]


# --- the commands ---------------------------------------------------------------------

@pytest.fixture
def points_file(tmp_path):
    path = tmp_path / "points.gpkg"
    schema = {"geometry": "3D Point", "properties": {}}
    with fiona.open(path, "w", driver="GPKG", schema=schema, crs="EPSG:32632") as dst:
        dst.writerecords({"geometry": {"type": "Point", "coordinates": p}, "properties": {}}
                         for p in site_points().tolist())
    return path


def test_every_vector_command_writes_geoparquet(points_file, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    assert run("delaunay", points_file, "-o", out / "d.parquet") == 0
    assert run("tin", points_file, "-o", out / "tin.parquet", "--edges", "--quiet",
               "--contours", out / "c1.parquet", "--interval", 5) == 0
    assert run("contours", points_file, "-o", out / "c2.parquet", "--interval", 5) == 0
    boundary = shapely.Point(*(ORIGIN + 500)).buffer(300, 8)
    area = tmp_path / "area.gpkg"
    with fiona.open(area, "w", driver="GPKG", crs="EPSG:32632",
                    schema={"geometry": "Polygon", "properties": {}}) as dst:
        dst.write({"geometry": shapely.geometry.mapping(boundary), "properties": {}})
    assert run("triangulate", area, "-o", out / "cdt.parquet") == 0, capsys.readouterr().err
    assert sorted(os.listdir(out)) == ["c1.parquet", "c2.parquet", "cdt.parquet", "d.parquet",
                                       "tin_edges.parquet", "tin_nodes.parquet",
                                       "tin_triangles.parquet"]
    tin = build_tin(site_points()).validate()
    assert pq.read_table(out / "tin_triangles.parquet").num_rows == len(tin)
    assert pq.read_table(out / "d.parquet").num_rows == len(tin)
    assert pq.read_table(out / "c1.parquet").equals(pq.read_table(out / "c2.parquet"))
    for name in os.listdir(out):
        assert pyproj.CRS.from_json_dict(geo(out / name)["columns"]["geometry"]["crs"]) == UTM
    cdt = geometries(pq.read_table(out / "cdt.parquet"))
    assert shapely.union_all(cdt).area == pytest.approx(boundary.area)
