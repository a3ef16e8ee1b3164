"""geotri.tiled on clusters the user names: a memory budget per worker
(``--worker-memory``) and a scheduler's address (``--scheduler``)."""
import os

import numpy as np
import pytest

from geotri import InputError, tiled
from test_tiled import (check_dataset, las_tiles, single_run,  # noqa: F401 (a fixture)
                        single_run_of_files, assert_equal_to_single, uniform)


def test_a_tile_size_from_the_budget_keeps_each_worker_process_within_it(tmp_path):
    """Fresh worker processes (their peak RSS is theirs alone), tiles chosen
    from a 500 MB budget: the largest RSS any worker reached stays below it."""
    from dask.distributed import Client, LocalCluster

    points = uniform(360_000, seed=21)             # 0.36 points per m²
    size = tiled.tile_size_for_memory(points, "500MB")
    assert size == tiled.tile_size_for_memory(points, 500_000_000)
    assert 300 < size < 1000, "more than one tile, and tiles of many points"
    tin, expected, _ = single_run(points)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        job = tiled.build_tin(points, tile_size=size, output=tmp_path / "m", client=client)
    check_dataset(tmp_path / "m", job, expected, len(tin))
    assert len(job.tiles) >= 4
    assert max(t["points_read"] for t in job.tiles) > 100_000
    assert 0 < max(t["peak_memory"] for t in job.tiles) <= 500_000_000


def test_the_tile_size_grows_with_the_budget_and_shrinks_with_the_density():
    sparse, dense = uniform(10_000), uniform(40_000)
    assert tiled.tile_size_for_memory(sparse, "2GB") > tiled.tile_size_for_memory(sparse, "1GB")
    # Four times the points per m²: tiles of half the side hold as many.
    ratio = tiled.tile_size_for_memory(sparse, "1GB") / tiled.tile_size_for_memory(dense, "1GB")
    assert 1.9 < ratio < 2.1


@pytest.mark.parametrize("budget, said", [
    ("100MB", "worker memory 100MB: a worker needs about 400 MiB before it holds any points"),
    ("lots", "worker memory 'lots': expected a size such as 2GB"),
])
def test_a_budget_too_small_or_unreadable_is_named(budget, said):
    with pytest.raises(InputError) as error:
        tiled.tile_size_for_memory(uniform(100), budget)
    assert str(error.value) == said


def test_tin_command_runs_on_the_scheduler_it_is_given(las_tiles, tmp_path, capsys):
    from dask.distributed import LocalCluster

    from geotri.cli import main

    tin, expected = single_run_of_files(las_tiles, [2])
    pattern = os.path.join(os.path.dirname(las_tiles[0]), "tile*.la[sz]")
    out = tmp_path / "tin_parts"
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
                      dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://")
        assert main(["tin", pattern, "--classes", "2", "--scheduler", address,
                     "--worker-memory", "1GB", "-o", f"{out}/"]) == 0
        ran_there = [k for k in cluster.scheduler.task_prefixes if k.startswith("geotri")]
    captured = capsys.readouterr()
    assert ran_there, "the tiles ran on the scheduler's workers"
    side = tiled.tile_size_for_memory(las_tiles, "1GB")
    assert f"note: tiles of {side:g} CRS units, for --worker-memory 1GB" in captured.err
    assert f"{len(tin):,} triangles from 4 file(s)" in captured.out
    assert_equal_to_single(tiled.read_triangles(out), expected, len(tin))


@pytest.mark.parametrize("options, said", [
    (["--scheduler", "tcp://127.0.0.1:9"], "--scheduler tcp://127.0.0.1:9: cannot connect"),
    (["--tile-size", "300", "--worker-memory", "2GB"],
     "give --tile-size or --worker-memory, not both"),
    (["--scheduler", "tcp://127.0.0.1:9", "--workers", "2"],
     "--workers is for the local cluster; the --scheduler's cluster has its own"),
    (["--worker-memory", "10MB"], "worker memory 10MB: a worker needs about 400 MiB"),
])
def test_tin_command_names_a_bad_cluster_option_and_writes_nothing(las_tiles, tmp_path, capsys,
                                                                     options, said):
    from geotri.cli import main

    out = tmp_path / "t"
    assert main(["tin", las_tiles[0], *options, "-o", str(out)]) == 2
    assert capsys.readouterr().err.startswith(f"geotri: error: {said}")
    assert not out.exists()
    assert np.array_equal(sorted(os.listdir(tmp_path)), sorted(
        os.path.basename(p) for p in las_tiles))
