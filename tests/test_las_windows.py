"""Window reads of LAS/LAZ files through their chunk index (geotri.io.las.chunk_index)."""
import numpy as np
import pytest

from geotri.errors import InputError
from geotri.io.las import chunk_index, read_las_arrays

# More than 50,000 points (LAZ's chunk): four chunks, three full.
N = 160_000


def sorted_cloud(point_format, version, path, seed=3):
    """A cloud sorted by x (so each chunk is a strip of x), with classes, returns
    and some withheld points."""
    import laspy

    rng = np.random.default_rng(seed)
    xyz = rng.random((N, 3)) * [1000, 1000, 50] + [600_000, 5_000_000, 100]
    xyz = xyz[np.argsort(xyz[:, 0], kind="stable")]
    header = laspy.LasHeader(point_format=point_format, version=version)
    header.scales = [0.01, 0.01, 0.01]
    header.offsets = np.floor(xyz.min(axis=0))
    las = laspy.LasData(header)
    las.x, las.y, las.z = xyz.T
    las.classification = rng.choice([1, 2, 6], N)
    las.number_of_returns = rng.integers(1, 4, N)
    las.return_number = np.minimum(rng.integers(1, 4, N), las.number_of_returns)
    las.withheld = rng.random(N) < 0.01
    las.write(str(path))
    return str(path)


CLOUDS = [(3, "1.2", "laz"), (6, "1.4", "laz"), (3, "1.2", "las")]


@pytest.mark.parametrize("point_format, version, suffix", CLOUDS)
@pytest.mark.parametrize("classes, returns", [(None, None), ([2], None), ([1, 6], "last"),
                                              (None, [2])])
def test_a_window_through_the_index_reads_the_points_of_the_full_read(
        tmp_path, point_format, version, suffix, classes, returns):
    path = sorted_cloud(point_format, version, tmp_path / f"c.{suffix}")
    index = chunk_index(path)
    assert index.counts.tolist() == [50_000, 50_000, 50_000, 10_000]
    assert index.starts.tolist() == [0, 50_000, 100_000, 150_000]
    # A window across the boundary of chunks 1 and 2 (x is sorted), not at its edge.
    x_edge = index.boxes[1, 2]
    box = (x_edge - 40.0, 5_000_300.0, x_edge + 30.0, 5_000_700.0)
    assert index.runs_meeting(box) == [(50_000, 100_000)]
    full = read_las_arrays(path, classes=classes, returns=returns, bounds=box,
                           with_crs=False, attributes=False)
    windowed = read_las_arrays(path, classes=classes, returns=returns, bounds=box,
                               with_crs=False, attributes=False, index=index)
    assert len(full[2]) > 100 and full[2].min() < 100_000 <= full[2].max()
    for a, b in zip(full[:3], windowed[:3]):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("point_format, version", [(3, "1.2"), (6, "1.4")])
def test_a_window_decompresses_only_the_chunks_that_meet_it(tmp_path, point_format, version):
    """Chunk 2 of a copy is overwritten: the full read of the copy fails (or reads
    other points), the window in chunk 0 reads the original's points."""
    import laspy

    path = sorted_cloud(point_format, version, tmp_path / "c.laz")
    index = chunk_index(path)
    box = (600_000.0, 5_000_000.0, index.boxes[0, 2] - 10, 5_001_000.0)
    assert index.runs_meeting(box) == [(0, 50_000)]
    expected = read_las_arrays(path, bounds=box, with_crs=False, attributes=False)
    with laspy.open(path) as reader:
        reader.seek(100_000)                        # chunk 2's first point ...
        start = reader.point_source.source.tell()   # ... its bytes begin here
    raw = bytearray(open(path, "rb").read())
    raw[start + 200:start + 20_000] = b"\xa5" * 19_800
    damaged = tmp_path / "damaged.laz"
    damaged.write_bytes(bytes(raw))
    try:
        whole = read_las_arrays(damaged, with_crs=False, attributes=False)
        assert not np.array_equal(whole[0], read_las_arrays(path, with_crs=False,
                                                            attributes=False)[0])
    except InputError:
        pass
    windowed = read_las_arrays(damaged, bounds=box, with_crs=False, attributes=False,
                               index=index)
    for a, b in zip(expected[:3], windowed[:3]):
        np.testing.assert_array_equal(a, b)


def test_an_index_of_another_file_is_refused(tmp_path):
    path = sorted_cloud(3, "1.2", tmp_path / "c.laz")
    index = chunk_index(path)
    shorter = index.__class__(index.starts[:3], index.counts[:3], index.boxes[:3])
    with pytest.raises(InputError, match=r"c\.laz: its chunk index counts 150,000 points"):
        read_las_arrays(path, bounds=(0, 0, 1e7, 1e7), index=shorter)


def test_indexing_a_truncated_laz_names_it(tmp_path):
    path = sorted_cloud(3, "1.2", tmp_path / "c.laz")
    raw = open(path, "rb").read()
    cut = tmp_path / "cut.laz"
    cut.write_bytes(raw[:len(raw) // 2])
    with pytest.raises(InputError, match=r"cut\.laz: (not a readable LAS/LAZ file|truncated)"):
        chunk_index(cut)


def test_the_tiled_reader_reads_each_window_as_the_full_read(tmp_path):
    """Two spatially sorted LAZ of four chunks each, read through geotri.tiled's
    file reader (and its per-process index cache) box by box."""
    from geotri import tiled

    paths = [sorted_cloud(3, "1.2", tmp_path / "a.laz", seed=4),
             sorted_cloud(6, "1.4", tmp_path / "b.laz", seed=5)]
    files, _, bounds, count = tiled._scan_files(paths, [2], None)
    assert count == 2 * N
    read = tiled._files_reader(files, bounds, [2], None)
    full = [read_las_arrays(p, classes=[2], with_crs=False, attributes=False) for p in paths]
    for box in [(600_100.0, 5_000_100.0, 600_300.0, 5_000_900.0),
                (600_690.0, 5_000_000.0, 600_820.0, 5_000_400.0), bounds]:
        xy, z, ids = read(box)
        x0, y0, x1, y1 = box
        expected = [np.concatenate(c) for c in zip(*[
            (f_xy[k], f_z[k], (np.int64(i) << tiled.FILE_ID_SHIFT) + f_fid[k])
            for i, (f_xy, f_z, f_fid, _, _) in enumerate(full)
            for k in [(f_xy[:, 0] >= x0) & (f_xy[:, 0] <= x1) & (f_xy[:, 1] >= y0)
                      & (f_xy[:, 1] <= y1)]])]
        assert len(ids) > 1000
        for a, b in zip(expected, (xy, z, ids)):
            np.testing.assert_array_equal(a, b)
    assert all(tiled._chunk_index(p).counts.tolist() == [50_000] * 3 + [10_000]
               for p in paths)


@pytest.mark.parametrize("point_format, version", [(3, "1.2"), (6, "1.4")])
def test_blocks_that_are_not_the_laz_chunks_read_the_same_points(tmp_path, point_format,
                                                                   version):
    """As for COPC, whose chunks vary: blocks of 7,000 points start inside LAZ
    chunks, and the reader seeks there."""
    from geotri.io.las import ChunkIndex

    path = sorted_cloud(point_format, version, tmp_path / "c.laz")
    xy, z, fid, _, _ = read_las_arrays(path, with_crs=False, attributes=False, withheld=True)
    starts = np.arange(0, N, 7_000)
    counts = np.diff(np.append(starts, N))
    boxes = np.array([[*xy[s:s + c].min(axis=0), *xy[s:s + c].max(axis=0)]
                      for s, c in zip(starts, counts)])
    index = ChunkIndex(starts, counts, boxes)
    box = (boxes[9, 0], 5_000_000.0, boxes[12, 2] - 1.0, 5_000_500.0)
    assert index.runs_meeting(box)[0][0] == 63_000
    full = read_las_arrays(path, classes=[2], bounds=box, with_crs=False, attributes=False)
    windowed = read_las_arrays(path, classes=[2], bounds=box, with_crs=False,
                               attributes=False, index=index)
    for a, b in zip(full[:3], windowed[:3]):
        np.testing.assert_array_equal(a, b)
