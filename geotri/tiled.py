"""Tiled TINs on Dask whose triangles are exactly those of the single run.

The points' bounding box ``B`` is cut into square tiles on a global grid of
``tile_size`` (tile ``(i, j)`` owns the half-open rectangle ``R``; the
border tiles' rectangles reach to infinity outward, so they partition the
plane).  Each tile is one Dask task that reads the points of its rectangle
grown by a halo (the closed *window* ``Q``), builds their TIN with
:func:`geotri.tin.build_tin` (the single run's own code) and keeps the
triangles it *owns* once it has proved them *final*:

* **Final.**  A local triangle whose closed circumdisk meets no part of
  ``B`` outside ``Q`` (the points seen) has no unseen point in or on its circle (outside ``B``
  there are no points), so it is a triangle of the global Delaunay
  triangulation.  A local hull edge is final when no part of ``B`` outside
  ``Q`` lies on its outer side or on its line (the closed outer half-plane):
  then it is an edge of the global hull.  The circle tests run in floating
  point with a bound of their rounding error added to the radius (so a
  triangle is declared final only when it surely is); the half-plane tests
  use the exact ``orient2d``.
* **Star.**  If every local triangle and hull edge at a vertex ``v`` is
  final, the local triangles around ``v`` are its global star: they cover a
  full turn around ``v`` (or the angle between its two hull edges, which are
  global hull edges) with global triangles, which cannot overlap the others.
* **Owned.**  A triangle belongs to the tile whose rectangle holds its
  lexicographically smallest vertex (by x, then y; exact, unlike a
  centroid).  So each triangle has exactly one owner, and the owner holds the
  global star of that vertex once the stars of all its vertices in ``R``
  are final.  Until then the tile reads more: boxes covering the
  circumdisks (and outer half-planes) of what is not final, within ``B``.
  A compact need widens the first window; a long thin one (the lens of a
  hull triangle's huge circle, the wedge beyond a hull edge) is read as a
  box of its own, so a corner tile does not read a whole strip of ``B``.
  ``Q`` is then the union of the boxes read; once it holds ``B``
  everything is final.  Each new triangulation is counted as a retry.  A
  tile on a side of ``B`` reads a thin strip along that side with its first
  window, where those lenses lie, so it usually triangulates once.  The
  tests run as kernels over the window's triangles
  (:mod:`geotri._kernels.finality`).

Identity: a triangle is reported as three *source ids*: the row of each
vertex's first point in the input (an array), or ``file * 2**40 + row`` for
files (``row``: the point's index in its LAS file, or its position in the
vector layer as read).  Exact duplicate points become one vertex as in the
single run: all copies of an xy fall in the same windows, and each window's
points are handed to ``build_tin`` in source-id order, so the first row and
the ``merge_z`` value (summed in that order) are the single run's.

Breaklines: the client prepares them once (:func:`geotri.tin.line_rows`:
rows as the single run makes them, crossings found from the lines alone as
the single run finds them) and each window triangulates its points with the
lines whose segments' boxes meet it, whole: their vertices and pieces,
which cross nothing, so no tile makes a vertex of its own.  Finality holds for the constrained
triangulation too: a local triangle whose closed circumdisk lies in the
seen area has no unseen vertex in its circle, and every segment that could
hide a vertex inside the disk from it meets the disk and so is local.  A
soft vertex takes z from the surface of the hard data; a tile keeps it only
once that surface's triangle around the vertex (and its neighbours) is
final as well.  Breakline row ``r`` has the source id ``LINE_ID_BASE + r``,
crossing ``c`` ``CROSSING_ID_BASE + c`` (see :func:`source_ids`).

Cocircular points (grids) have several Delaunay triangulations; tiles agree
with each other and with the single run because the kernels break such
ties by one rule that depends on the coordinates alone, not on the input
order or subset (:func:`geotri.predicates.incircle_sos`).

The DEM (``raster=``): each tile rasterises the triangles it owns on one
global grid, the single run's, into a GeoTIFF; a VRT mosaics them.  Every
cell comes from exactly one tile (see "the DEM" below).  Contours
(``contours=``): each tile's pieces, joined across the seams by the client.

Dask stays at the edge: :func:`tile_triangles` is a plain function on arrays
that tests call without a cluster; :func:`build_tin` maps it over the tiles.
``import geotri`` does not import dask.
"""
from __future__ import annotations

import collections
import contextlib
import functools
import glob
import math
import os
import shutil
import threading
import time
import uuid
import warnings
from dataclasses import dataclass, field

import numpy as np

from ._kernels import deferred
from .errors import DegenerateInputError, GeotriError, InputError

__all__ = ["TileGrid", "TileResult", "TiledTin", "build_tin", "tile_triangles",
           "read_triangles", "read_triangulation", "array_reader", "source_ids",
           "tile_size_for_memory",
           "FILE_ID_SHIFT", "LINE_ID_BASE", "CROSSING_ID_BASE"]

#: Source ids of file inputs: ``file * 2**FILE_ID_SHIFT + row``.
FILE_ID_SHIFT = 40
#: Source id of breakline row ``r`` (see :func:`source_ids`): ``LINE_ID_BASE + r``.
LINE_ID_BASE = 1 << 62
#: Source id of the crossing ``c`` of the breaklines: ``CROSSING_ID_BASE + c``.
CROSSING_ID_BASE = 3 << 61
_EPS = np.finfo(np.float64).eps
_finality = deferred("finality")
# Windows grown before a tile falls back to the whole bounding box.
_MAX_ATTEMPTS = 12
# Beyond B, a read window reaches this far (points there are an error).
_FAR = 1e300


# --- the grid ----------------------------------------------------------------

@dataclass(frozen=True)
class TileGrid:
    """Square tiles of ``size`` on the global grid ``origin + k * size``.

    ``bounds`` is ``B``, a closed rectangle holding every point.  Tile
    ``(i, j)`` owns ``[xs[i], xs[i+1]) x [ys[j], ys[j+1])``; the first and
    last tiles of a row or column reach to infinity outward.

    Examples
    --------
    >>> grid = TileGrid.covering((10.0, 0.0, 25.0, 5.0), 10.0)
    >>> grid.shape, grid.owner_of(np.array([[12.0, 1.0], [20.0, 4.9]])).tolist()
    ((2, 1), [0, 1])
    """

    bounds: tuple
    size: float
    xs: tuple
    ys: tuple

    @classmethod
    def covering(cls, bounds, size):
        """The grid of ``size`` covering ``bounds`` (xmin, ymin, xmax, ymax)."""
        size = float(size)
        if not (math.isfinite(size) and size > 0):
            raise InputError(f"tile_size: expected a number > 0, got {size!r}")
        x0, y0, x1, y1 = (float(b) for b in bounds)
        xs = _grid_lines(x0, x1, size)
        ys = _grid_lines(y0, y1, size)
        return cls((x0, y0, x1, y1), size, xs, ys)

    @property
    def shape(self):
        """``(columns, rows)`` of tiles."""
        return len(self.xs) - 1, len(self.ys) - 1

    def __len__(self):
        nx, ny = self.shape
        return nx * ny

    def tile_ij(self, tile):
        return tile % self.shape[0], tile // self.shape[0]

    def owned(self, tile):
        """``(x0, y0, x1, y1)`` of the half-open rectangle of ``tile`` (with infinities)."""
        i, j = self.tile_ij(tile)
        nx, ny = self.shape
        return (-np.inf if i == 0 else self.xs[i], -np.inf if j == 0 else self.ys[j],
                np.inf if i == nx - 1 else self.xs[i + 1],
                np.inf if j == ny - 1 else self.ys[j + 1])

    def core(self, tile):
        """The tile's rectangle clipped to ``B`` (closed)."""
        return _clip(self.owned(tile), self.bounds)

    def window(self, tile, halo):
        """The tile's rectangle grown by ``halo``, clipped to ``B``."""
        x0, y0, x1, y1 = self.core(tile)
        return _clip((x0 - halo, y0 - halo, x1 + halo, y1 + halo), self.bounds)

    def owner_of(self, xy):
        """The tile owning each point (flat index ``i + j * columns``)."""
        nx, ny = self.shape
        i = np.clip(np.searchsorted(self.xs, xy[:, 0], side="right") - 1, 0, nx - 1)
        j = np.clip(np.searchsorted(self.ys, xy[:, 1], side="right") - 1, 0, ny - 1)
        return i + j * nx

    def inside_owned(self, tile, xy):
        x0, y0, x1, y1 = self.owned(tile)
        return (xy[:, 0] >= x0) & (xy[:, 0] < x1) & (xy[:, 1] >= y0) & (xy[:, 1] < y1)


def _grid_lines(lo, hi, size):
    """Grid lines ``k * size`` from the one at or below ``lo`` past ``hi``."""
    first = math.floor(lo / size)
    count = max(1, math.floor(hi / size) - first + 1)
    return tuple(float(v) for v in (first + np.arange(count + 1)) * size)


def _clip(box, bounds):
    return (max(box[0], bounds[0]), max(box[1], bounds[1]),
            min(box[2], bounds[2]), min(box[3], bounds[3]))


def _covers(outer, inner):
    return (outer[0] <= inner[0] and outer[1] <= inner[1] and outer[2] >= inner[2]
            and outer[3] >= inner[3])


def _union(a, b):
    return (min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3]))


def _area(box):
    return max(box[2] - box[0], 0.0) * max(box[3] - box[1], 0.0)


def _subtract(rects, box):
    """Closed rectangles covering ``rects`` minus the interior of ``box``."""
    out = []
    for r in rects:
        if box[0] >= r[2] or box[2] <= r[0] or box[1] >= r[3] or box[3] <= r[1]:
            out.append(r)
            continue
        if box[0] > r[0]:
            out.append((r[0], r[1], box[0], r[3]))
        if box[2] < r[2]:
            out.append((box[2], r[1], r[2], r[3]))
        x0, x1 = max(r[0], box[0]), min(r[2], box[2])
        if box[1] > r[1]:
            out.append((x0, r[1], x1, box[1]))
        if box[3] < r[3]:
            out.append((x0, box[3], x1, r[3]))
    return out


def _unseen_pieces(seen, bounds):
    """Closed rectangles covering ``B`` minus the seen boxes."""
    pieces = [tuple(bounds)]
    for box in seen:
        pieces = _subtract(pieces, box)
    return pieces


# --- one tile: final triangles of a window ----------------------------------

@dataclass
class TileResult:
    """What one tile made: its owned triangles and how it got them.

    ``triangles`` are source ids (k, 3), counter-clockwise; ``xyz`` their
    vertices' coordinates (k, 3, 3) with the single run's z (``vertices``
    (n, 3) of the last window's TIN at the rows ``corners`` (k, 3));
    ``windows`` every box read (the first is the tile grown by the halo);
    ``attempts`` the triangulations it took; ``seconds`` the wall time spent
    reading, triangulating and on the finality test (and, in a Dask job,
    writing the part, the DEM and contours).
    """

    tile: int
    triangles: np.ndarray
    vertices: np.ndarray
    corners: np.ndarray
    windows: list = field(default_factory=list)
    points_read: int = 0
    attempts: int = 0
    edge_kind: np.ndarray = None      # (k, 3) with breaklines: see _write_part
    seconds: dict = field(default_factory=dict)
    # The last local TIN, the rows of the owned triangles in it, the boxes
    # seen and whether they hold B: what the DEM of the tile is made from.
    local: tuple = field(default=None, repr=False)

    @property
    def retries(self):
        return max(self.attempts - 1, 0)

    @property
    def xyz(self):
        return self.vertices[self.corners]


def tile_triangles(read_window, grid, tile, halo, *, merge_z="mean", lines=None,
                   crossing_z="min", z_tolerance=0.0):
    """The final triangles owned by ``tile``, reading more until all are.

    The points seen are those of a few boxes: the tile grown by ``halo``
    (and, on a side of ``B``, a strip along it: see :func:`_first_boxes`),
    then boxes covering what was not final (a compact need widens the first
    box; a long thin one, such as the circle of a triangle on the convex
    hull, is read as a box of its own).

    Parameters
    ----------
    read_window : callable(box) -> (xy (n, 2), z (n,), source ids (n,))
        The points inside the closed ``box`` (xmin, ymin, xmax, ymax).
    grid : TileGrid
    tile : int
        Flat tile index.
    halo : float
        The first window's margin around the tile.
    merge_z : str
        As :func:`geotri.tin.build_tin`.
    lines : geotri.tin.LineRows, optional
        The breaklines, prepared once for all tiles
        (:func:`geotri.tin.line_rows`); a window triangulates those whose
        segments' boxes meet it, whole.
    crossing_z, z_tolerance
        As :func:`geotri.tin.build_tin`.

    Returns
    -------
    TileResult

    Examples
    --------
    >>> pts = np.random.default_rng(1).random((400, 3))
    >>> grid = TileGrid.covering((pts[:, 0].min(), pts[:, 1].min(),
    ...                           pts[:, 0].max(), pts[:, 1].max()), 0.5)
    >>> reader = array_reader(pts)
    >>> parts = [tile_triangles(reader, grid, t, 0.1) for t in range(len(grid))]
    >>> import geotri
    >>> sum(len(p.triangles) for p in parts) == len(geotri.tin.build_tin(pts))
    True
    """
    seen = _first_boxes(grid, tile, halo)
    result = TileResult(tile, np.zeros((0, 3), np.int64), np.zeros((0, 3)),
                        np.zeros((0, 3), np.int64))
    result.windows.extend(seen)
    with _timed(result.seconds, "read"):
        parts = [read_window(box) for box in seen]
        xy, z, ids = parts[0] if len(parts) == 1 else _distinct_points(parts)
    rules = {"merge_z": merge_z, "crossing_z": crossing_z, "z_tolerance": z_tolerance}
    owns_line_vertex = lines is not None and grid.inside_owned(tile, lines.vertex_xy).any()
    while True:
        result.attempts += 1
        result.points_read = len(ids)
        if not (owns_line_vertex or grid.inside_owned(tile, xy).any()):
            return result                              # no vertex of its own
        more = _try_window(result, xy, z, ids, grid, tile, seen, rules, lines)
        if more is None:
            return result
        more = [b for b in more if not any(_covers(s, b) for s in seen)]
        if not more or result.attempts >= _MAX_ATTEMPTS:
            more = [grid.bounds]                       # no progress: take everything
        result.windows.extend(more)
        with _timed(result.seconds, "read"):
            parts = [(xy, z, ids)] + [read_window(box) for box in more]
        seen = [b for b in seen if not any(_covers(m, b) for m in more)] + more
        core = grid.core(tile)
        seen.sort(key=lambda box: not _covers(box, core))      # the window first
        xy, z, ids = _distinct_points(parts)


def _first_boxes(grid, tile, halo):
    """What a tile reads first: its rectangle grown by ``halo`` and, where it
    lies on a side of ``B``, a strip of ``B`` along that side, ``halo / 4``
    deep.  The triangles along the hull have huge circles whose lenses in
    ``B`` run along its sides; without the strips nearly every tile on the
    border of ``B`` would read them after a first triangulation, and
    triangulate again."""
    window = grid.window(tile, halo)
    bx0, by0, bx1, by1 = grid.bounds
    depth = halo / 4
    strips = [(bx0, by0, bx1, min(by0 + depth, by1)) if window[1] == by0 else None,
              (bx0, max(by1 - depth, by0), bx1, by1) if window[3] == by1 else None,
              (bx0, by0, min(bx0 + depth, bx1), by1) if window[0] == bx0 else None,
              (max(bx1 - depth, bx0), by0, bx1, by1) if window[2] == bx1 else None]
    return [window] + [s for s in strips if s is not None and not _covers(window, s)]


@contextlib.contextmanager
def _timed(seconds, step):
    """Add the wall time of the block to ``seconds[step]``."""
    started = time.perf_counter()
    try:
        yield
    finally:
        seconds[step] = seconds.get(step, 0.0) + time.perf_counter() - started


def _distinct_points(parts):
    """The points of several reads, each source id once."""
    ids = np.concatenate([p[2] for p in parts])
    ids, first = np.unique(ids, return_index=True)
    xy = np.concatenate([p[0] for p in parts])[first]
    z = np.concatenate([p[1] for p in parts])[first]
    return xy, z, ids


def _try_window(result, xy, z, ids, grid, tile, seen, rules, lines):
    """Fill ``result`` and return None if the stars of the tile's vertices are
    final given the ``seen`` boxes; else return boxes covering what is not."""
    from .delaunay import DegenerateInputWarning
    from .tin import HARD, ExtrapolatedZWarning

    everything = any(_covers(box, grid.bounds) for box in seen)
    if not (ids[1:] > ids[:-1]).all():                # first rows by source id
        order = np.argsort(ids, kind="stable")
        xy, z, ids = xy[order], z[order], ids[order]
    near = None if lines is None else _lines_near(lines, seen)
    if near is not None and len(ids) == 0 and not everything and \
            not (near[0].kind == HARD).any():
        return [_grown(grid, tile, seen[0], 2.0)]     # soft lines alone: no z to give them
    try:
        with warnings.catch_warnings(), _timed(result.seconds, "triangulate"):
            # A window of too few points is no news: it grows (or, at B, raises).
            warnings.simplefilter("ignore", DegenerateInputWarning)
            # Nor are soft vertices beyond the window's points: it grows.
            warnings.simplefilter("ignore", ExtrapolatedZWarning)
            local = _local_tin(np.column_stack([xy, z]), None if near is None else near[0],
                               rules)
    except DegenerateInputError:
        if everything:
            raise
        return [_grown(grid, tile, seen[0], 2.0)]
    with _timed(result.seconds, "finality"):
        return _final_part(result, local, ids, grid, tile, seen, everything, lines, near)


def _final_part(result, local, ids, grid, tile, seen, everything, lines, near):
    """The rest of :func:`_try_window`: the finality test of ``local``."""
    points, tris = _as_points(local.points), _as_tris(local.triangles)
    mine = grid.inside_owned(tile, points)
    star = _finality.star_rows(tris, mine)
    if not everything:
        more = _open_needs(points, tris, local.halfedges, mine, star, grid.bounds, seen)
        if lines is not None and not more:
            more = _soft_needs(local, np.unique(tris[star]), grid.bounds, seen)
        if more:
            return more
    owned = _finality.owned_rows(points, tris, star, mine)
    t = tris[owned]
    result.triangles = _vertex_ids(local, ids, near)[t]
    result.vertices = np.column_stack([points, local.z])
    result.corners = t
    if lines is not None:
        result.edge_kind = np.asarray(local.edge_kind).reshape(-1, 3)[owned]
    result.local = (local, owned, tuple(seen), everything)
    return None


def _local_tin(points, lines, rules):
    """The TIN of a window's points (n, 3) and, if any, all the breaklines."""
    from . import tin as tin_module

    if lines is None:
        return tin_module.build_tin(points, merge_z=rules["merge_z"])
    return tin_module._tile_tin(points, lines, **rules)


def _vertex_ids(local, ids, near=None):
    """The source id of each vertex of a window's TIN: its point's (``ids``
    of the window's rows), or the breakline row's or crossing's (``near``:
    the lines' part in the window and the global numbers of its rows and
    crossings, from :func:`_lines_near`)."""
    source = local.source_index
    n = len(ids)
    point = ids[np.clip(source, 0, max(n - 1, 0))] if n else np.zeros(len(source), np.int64)
    if near is None:
        return point.astype(np.int64)
    _, rows, crossings = near
    row = rows[np.clip(source - n, 0, max(len(rows) - 1, 0))] if len(rows) else point
    crossing = crossings[np.maximum(local.crossing_index, 0)] if len(crossings) else point
    return np.where(source < 0, CROSSING_ID_BASE + crossing,
                    np.where(source < n, point, LINE_ID_BASE + row)).astype(np.int64)


def _lines_near(lines, seen):
    """The part of the breaklines a window needs: every segment whose box
    meets a seen box, whole (its rows, its prepared pieces and their ends),
    and the rows inside a seen box; with the global numbers of its rows and
    crossings.  Every segment that meets the seen area, every line vertex
    and crossing in it is there, which is all the finality argument asks."""
    from .tin import LineRows, PreparedLines

    xy, seg, prepared = lines.xy, lines.seg, lines.prepared
    a, b = xy[seg[:, 0]], xy[seg[:, 1]]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    hit = np.zeros(len(seg), bool)
    needed = np.zeros(len(xy), bool)
    for x0, y0, x1, y1 in seen:
        hit |= (lo[:, 0] <= x1) & (hi[:, 0] >= x0) & (lo[:, 1] <= y1) & (hi[:, 1] >= y0)
        needed |= (xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)
    n_rows = prepared.n_rows
    piece_hit = hit[prepared.piece_segment]
    pieces = prepared.pieces[piece_hit]
    needed[seg[hit].ravel()] = True
    needed[pieces[pieces < n_rows]] = True
    crossings = np.unique(pieces[pieces >= n_rows] - n_rows)
    rows = np.flatnonzero(needed)
    row_at = np.full(len(xy), -1, np.int64)
    row_at[rows] = np.arange(len(rows))
    crossing_at = np.full(len(prepared.crossing_xy), -1, np.int64)
    crossing_at[crossings] = np.arange(len(crossings))
    local_pieces = row_at[np.minimum(pieces, n_rows - 1)]
    if len(crossing_at):
        local_pieces = np.where(pieces < n_rows, local_pieces,
                                len(rows) + crossing_at[np.maximum(pieces - n_rows, 0)])
    seg_at = np.full(len(seg), -1, np.int64)
    seg_at[hit] = np.arange(int(hit.sum()))
    part = PreparedLines(len(rows), prepared.crossing_xy[crossings], local_pieces,
                         seg_at[prepared.piece_segment[piece_hit]])
    near = LineRows(lines.names, xy[rows], lines.z[rows], lines.kind[rows], lines.layer[rows],
                    lines.fid[rows], row_at[seg[hit]].reshape(-1, 2), lines.seg_kind[hit], part)
    return near, rows, crossings


def _soft_needs(local, vertices, bounds, seen):
    """Boxes covering what may change the z of the soft vertices among
    ``vertices``: the circumdisks of the triangles of the hard data's
    surface around each (the one it lies in and its neighbours) that may
    hold an unseen point; all of ``B`` where one lies beyond that surface."""
    soft, surface, where = getattr(local, "_soft_surface", ((), None, None))
    if len(soft) == 0:
        return []
    asked = np.isin(soft, vertices)
    where = where[asked]
    if (where < 0).any():
        return [tuple(bounds)]                 # beyond the window's hard data
    if len(where) == 0:
        return []
    around = np.unique(np.concatenate([where, surface.neighbors[where].ravel()]))
    around = around[around >= 0]
    tris = surface.triangles[around]
    centre, radius, error = _circumcircles(surface.points, tris)
    pieces = _unseen_pieces(seen, bounds)
    open_tris = ~_disks_clear(centre, radius + error, pieces)
    edges = _open_hull_edges_under(surface, where, local.points[soft[asked]], pieces)
    if not open_tris.any() and len(edges) == 0:
        return []
    return _coalesced(seen[0], _disk_boxes(surface.points, tris[open_tris], bounds)
                      + _half_plane_boxes(surface.points, edges, bounds))


def _open_hull_edges_under(surface, where, query, pieces):
    """The surface's hull edges (interior on the left) that a query lies on,
    of its triangle ``where``, whose closed outer half-plane may hold unseen
    points: there the surface may go on, and the edge's owner change."""
    from .predicates import orient2d

    tris = surface.triangles[where]
    edges = []
    for j in range(3):
        a, b = tris[:, (j + 1) % 3], tris[:, (j + 2) % 3]
        on = (surface.neighbors[where, j] < 0) & \
            (orient2d(surface.points[a], surface.points[b], query) == 0)
        edges.append(np.column_stack([a[on], b[on]]))
    edges = np.unique(np.concatenate(edges), axis=0)
    if len(edges) == 0 or not pieces:
        return np.zeros((0, 2), np.int64)
    clear = np.ones(len(edges), bool)
    p, q = surface.points[edges[:, 0]], surface.points[edges[:, 1]]
    for x0, y0, x1, y1 in pieces:
        for corner in ((x0, y0), (x1, y0), (x1, y1), (x0, y1)):
            clear &= orient2d(p, q, np.array(corner, dtype=np.float64)) > 0
    return edges[~clear]


def _open_needs(points, tris, halfedges, mine, star, bounds, seen):
    """Boxes covering the circumdisks and outer half-planes (within ``B``) of
    the ``star``'s triangles (rows of ``tris``) and hull edges that may hold
    an unseen point."""
    pieces = _unseen_pieces(seen, bounds)
    open_tris = _finality.open_rows(points, tris, star, _as_pieces(pieces))
    open_edges = _open_hull_edges(points, tris, halfedges, mine, pieces)
    if len(open_tris) == 0 and len(open_edges) == 0:
        return []
    needs = _disk_boxes(points, tris[open_tris], bounds) + \
        _half_plane_boxes(points, open_edges, bounds)
    return _coalesced(seen[0], needs)


def _coalesced(first, needs):
    """The needed boxes as few boxes: each merged into the first box, or into
    another, where the merged box is not much larger than the two."""
    merged = first
    others = []
    for box in sorted(needs, key=_area, reverse=True):
        joined = _union(merged, box)
        if _area(joined) <= 1.5 * (_area(merged) + _area(box)):
            merged = joined
        else:
            others.append(box)
    boxes = []
    for box in others:
        for k, other in enumerate(boxes):
            joined = _union(other, box)
            if _area(joined) <= 1.5 * (_area(other) + _area(box)):
                boxes[k] = joined
                break
        else:
            boxes.append(box)
        if len(boxes) > 32:                   # a ragged need: one box over all of it
            boxes = [functools.reduce(_union, boxes)]
    return ([merged] if merged != first else []) + boxes


def _grown(grid, tile, window, factor):
    """A window ``factor`` times as far around the tile as ``window`` reaches."""
    core = grid.core(tile)
    reach = max(core[0] - window[0], core[1] - window[1], window[2] - core[2],
                window[3] - core[3], grid.size / 8)
    return grid.window(tile, reach * factor)


def _circumcircles(points, tris):
    """Centres (m, 2), radii (m,) and a bound (m,) of their rounding error
    (inf for a degenerate triangle); see :mod:`geotri._kernels.finality`."""
    return _finality.circumcircles(_as_points(points), _as_tris(tris))


def _disks_clear(centre, reach, pieces):
    """Whether each closed disk (centre, radius ``reach``) misses every piece."""
    return _finality.disks_clear(np.ascontiguousarray(centre, np.float64),
                                 np.ascontiguousarray(reach, np.float64), _as_pieces(pieces))


def _as_points(points):
    return np.ascontiguousarray(points, np.float64)


def _as_tris(tris):
    return np.ascontiguousarray(tris, np.int64).reshape(-1, 3)


def _as_pieces(pieces):
    return np.array(pieces, np.float64).reshape(-1, 4)


def _disk_boxes(points, tris, bounds):
    """The box of each triangle's circumdisk (widened beyond its error bound)
    within ``bounds``."""
    if len(tris) == 0:
        return []
    centre, radius, error = _circumcircles(points, tris)
    reach = radius + 4 * error + 4 * _EPS * (np.abs(centre).max(axis=1) + radius)
    if not np.isfinite(reach).all():
        return [tuple(bounds)]
    bx0, by0, bx1, by1 = bounds
    cx, cy = centre[:, 0], centre[:, 1]
    # The widest chord of a disk inside a horizontal band is at the row of
    # the band nearest its centre (and likewise for columns).
    dy = np.maximum(np.maximum(by0 - cy, cy - by1), 0.0)
    dx = np.maximum(np.maximum(bx0 - cx, cx - bx1), 0.0)
    meets = (dy <= reach) & (dx <= reach)
    half_w = np.sqrt(np.maximum(reach * reach - dy * dy, 0.0))[meets]
    half_h = np.sqrt(np.maximum(reach * reach - dx * dx, 0.0))[meets]
    cx, cy = cx[meets], cy[meets]
    boxes = np.column_stack([np.maximum(bx0, cx - half_w), np.maximum(by0, cy - half_h),
                             np.minimum(bx1, cx + half_w), np.minimum(by1, cy + half_h)])
    return [tuple(b) for b in boxes.tolist()]


def _hull_edges(tris, halfedges):
    """``(start, end)`` vertices of the hull half-edges (interior on the left)."""
    e = np.flatnonzero(np.asarray(halfedges) < 0)
    flat = tris.reshape(-1)
    following = e - e % 3 + (e % 3 + 1) % 3
    return flat[e], flat[following]


def _open_hull_edges(points, tris, halfedges, mine, pieces):
    """Hull edges at a vertex of the tile whose closed outer half-plane may
    hold unseen points (exact ``orient2d`` on the pieces' corners)."""
    from .predicates import orient2d

    start, end = _hull_edges(tris, halfedges)
    at_mine = mine[start] | mine[end]
    start, end = start[at_mine], end[at_mine]
    if len(start) == 0 or not pieces:
        return np.zeros((0, 2), np.int64)
    a, b = points[start], points[end]
    clear = np.ones(len(start), bool)
    for x0, y0, x1, y1 in pieces:
        for corner in ((x0, y0), (x1, y0), (x1, y1), (x0, y1)):
            clear &= orient2d(a, b, np.array(corner, dtype=np.float64)) > 0
    return np.column_stack([start, end])[~clear]


def _half_plane_boxes(points, edges, bounds):
    """The box of ``bounds`` cut by each edge's closed outer half-plane."""
    if len(edges) == 0:
        return []
    from .predicates import orient2d

    bx0, by0, bx1, by1 = bounds
    corners = np.array([(bx0, by0), (bx1, by0), (bx1, by1), (bx0, by1)], dtype=np.float64)
    slack = 16 * _EPS * max(abs(v) for v in bounds) + 1e-9 * max(bx1 - bx0, by1 - by0)
    boxes = []
    for s, e in edges:
        side = orient2d(points[s], points[e], corners)
        kept = [corners[k] for k in range(4) if side[k] <= 0]
        for k in range(4):
            p, q, sp, sq = corners[k], corners[(k + 1) % 4], side[k], side[(k + 1) % 4]
            if (sp < 0 < sq) or (sq < 0 < sp):
                kept.append(p + (sp / (sp - sq)) * (q - p))
        if kept:
            kept = np.array(kept)
            lo, hi = kept.min(axis=0) - slack, kept.max(axis=0) + slack
            boxes.append(_clip((lo[0], lo[1], hi[0], hi[1]), bounds))
    return boxes


# --- reading windows -----------------------------------------------------------

def array_reader(points):
    """A ``read_window`` over an in-memory (n, 3) array (source id = row).

    Examples
    --------
    >>> xy, z, ids = array_reader(np.array([[0, 0, 1], [2, 2, 3.0]]))((0, 0, 1, 1))
    >>> ids.tolist(), z.tolist()
    ([0], [1.0])
    """
    points = np.asarray(points, dtype=np.float64)

    def read(box):
        x0, y0, x1, y1 = box
        x, y = points[:, 0], points[:, 1]
        rows = np.flatnonzero((x >= x0) & (x <= x1) & (y >= y0) & (y <= y1))
        return points[rows, :2], points[rows, 2], rows.astype(np.int64)

    return read


@dataclass(frozen=True)
class _FileInput:
    """One input file as the client scanned it (header only)."""

    index: int
    path: str
    bounds: tuple          # of its points, per its header (a little widened)
    las: bool
    layer: str | None = None
    z_field: str | None = None


def _files_reader(files, bounds, classes, returns, indexes=None):
    """A ``read_window`` over input files: each reads its part of the box itself
    (a LAS/LAZ file through its chunk index: ``indexes[f.index]``, else the one
    this process builds)."""
    indexes = indexes or {}

    def read(box):
        # Beyond B the window reaches far out: a point there (a header that
        # lies about its bounds) is found and refused, not silently dropped.
        wide = tuple(_FAR * (-1 if k < 2 else 1) if box[k] == bounds[k] else box[k]
                     for k in range(4))
        parts = [_read_file_window(f, wide, classes, returns, indexes.get(f.index))
                 for f in files if _overlaps(f.bounds, wide)]
        parts = [p for p in parts if p is not None]
        if not parts:
            return np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64)
        xy = np.concatenate([p[0] for p in parts])
        z = np.concatenate([p[1] for p in parts])
        ids = np.concatenate([p[2] for p in parts])
        return xy, z, ids

    return read


def _overlaps(a, b):
    return a[0] <= b[2] and b[0] <= a[2] and a[1] <= b[3] and b[1] <= a[3]


def _read_file_window(f, box, classes, returns, index=None):
    from .io.las import read_las
    from .io.read import read_points

    try:
        if f.las:
            # Through the file's chunk index: only the LAZ chunks that meet
            # the box are decompressed, not the whole file for every window.
            layer = read_las(f.path, classes=classes, returns=returns, bounds=box,
                             with_crs=False, attributes=False,
                             index=_chunk_index(f.path) if index is None else index)
            rows = layer.fid
        else:
            layer = read_points(f.path, f.layer, f.z_field)
            rows = np.arange(len(layer), dtype=np.int64)
    except InputError as exc:
        # An empty window is no error here (read_las says so in these words).
        if "is left by the filter" in str(exc):
            return None
        raise
    xy, z = layer.xy, layer.z
    if z is None:
        raise InputError(f"{layer.where}: the points have no z")
    outside = ~((xy[:, 0] >= f.bounds[0]) & (xy[:, 0] <= f.bounds[2])
                & (xy[:, 1] >= f.bounds[1]) & (xy[:, 1] <= f.bounds[3]))
    if outside.any():
        k = int(np.flatnonzero(outside)[0])
        raise InputError(f"{f.path}: point {int(rows[k])} at ({xy[k, 0]:.6g}, {xy[k, 1]:.6g}) "
                         f"lies outside the bounds its header declares {f.bounds}")
    x0, y0, x1, y1 = box
    keep = (xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)
    if not f.las:
        xy, z, rows = xy[keep], z[keep], rows[keep]
    return xy, z, (np.int64(f.index) << FILE_ID_SHIFT) + rows


# The chunk indexes this process built, by (path, mtime, size).  A job
# indexes each file once, in a task of its own (_index_tasks); a tile reads a
# file its first boxes did not meet through the index built here (a
# restarted worker starts empty and rebuilds what it reads).
_CHUNK_INDEXES = collections.OrderedDict()
_CHUNK_INDEXES_LOCK = threading.Lock()
_CHUNK_INDEXES_KEPT = 4096        # files; an index is ~50 bytes per 50,000 points


def _chunk_index(path):
    from .io.las import chunk_index

    try:
        stat = os.stat(path)
    except OSError:
        return None            # read_las names the problem
    key = (path, stat.st_mtime_ns, stat.st_size)
    with _CHUNK_INDEXES_LOCK:
        index = _CHUNK_INDEXES.get(key)
        if index is not None:
            _CHUNK_INDEXES.move_to_end(key)
            return index
    index = chunk_index(path)  # outside the lock: threads index other files meanwhile
    with _CHUNK_INDEXES_LOCK:
        _CHUNK_INDEXES[key] = index
        while len(_CHUNK_INDEXES) > _CHUNK_INDEXES_KEPT:
            _CHUNK_INDEXES.popitem(last=False)
    return index


def _index_tasks(client, source, grid, tiles, halo):
    """For a source of files, a task per LAS/LAZ file building its chunk index
    (in parallel, before the tiles), and the source each tile is given: with
    the indexes (futures) of the files its first boxes meet."""
    if source[0] != "files":
        return {t: source for t in tiles}
    las = [f for f in source[1] if f.las]
    job = uuid.uuid4().hex
    indexes = [client.submit(_chunk_index, f.path, key=f"geotri-index-{job}-{f.index}",
                             pure=False) for f in las]
    fb = np.array([f.bounds for f in las], dtype=np.float64).reshape(-1, 4)
    sources = {}
    for t in tiles:
        meets = np.zeros(len(las), dtype=bool)
        for x0, y0, x1, y1 in _first_boxes(grid, t, halo):     # as _overlaps, per file
            meets |= (fb[:, 0] <= x1) & (x0 <= fb[:, 2]) & (fb[:, 1] <= y1) & (y0 <= fb[:, 3])
        sources[t] = (*source, {las[k].index: indexes[k] for k in np.flatnonzero(meets)})
    return sources


def _scan_files(paths, classes, returns):
    """``(files, crs, bounds, count)`` from the files' headers (no points read)."""
    from .io.las import crs_text, is_las_path

    files, crs_seen, lo, hi, count = [], None, [np.inf, np.inf], [-np.inf, -np.inf], 0
    for index, path in enumerate(paths):
        path = os.fspath(path)
        if is_las_path(path):
            text = crs_text(path)                      # checks the header first
            bounds, n = _las_header_bounds(path)
            files.append(_FileInput(index, path, bounds, True))
        else:
            if classes is not None or returns is not None:
                raise InputError(f"{path}: classes/returns apply to LAS/LAZ point clouds only")
            text, bounds, n = _vector_header(path)
            files.append(_FileInput(index, path, bounds, False))
        crs_seen = _same_crs(crs_seen, text, path)
        lo = [min(lo[0], bounds[0]), min(lo[1], bounds[1])]
        hi = [max(hi[0], bounds[2]), max(hi[1], bounds[3])]
        count += n
    if not files:
        raise InputError("no input files")
    crs = crs_seen[1] if crs_seen else None
    if crs is not None:
        import pyproj

        parsed = pyproj.CRS.from_user_input(crs)
        if not parsed.is_projected:
            raise InputError(f"{files[0].path}: CRS {parsed.name} is not projected; the tiled "
                             "TIN does not reproject (reproject the files first)")
        crs = parsed
    return files, crs, (lo[0], lo[1], hi[0], hi[1]), count


def _las_header_bounds(path):
    import laspy

    with laspy.open(path) as reader:
        h = reader.header
        pad = float(np.max(h.scales))                 # one unit of the stored integers
        return ((float(h.mins[0]) - pad, float(h.mins[1]) - pad,
                 float(h.maxs[0]) + pad, float(h.maxs[1]) + pad), int(h.point_count))


def _vector_header(path):
    import fiona

    from .io.read import layer_info

    info = layer_info(path)
    info = info[0] if isinstance(info, list) else info
    with fiona.open(path) as src:
        x0, y0, x1, y1 = src.bounds
    pad = 1e-9 * max(x1 - x0, y1 - y0, 1.0)
    crs = None if info.crs is None else info.crs.to_wkt()
    return crs, (x0 - pad, y0 - pad, x1 + pad, y1 + pad), info.count


def _same_crs(seen, text, path):
    """``(first path, CRS text)``; an InputError when ``path``'s CRS differs."""
    if seen is None:
        return (path, text)
    first, first_text = seen
    if text == first_text:
        return seen
    if text is not None and first_text is not None:
        import pyproj

        if pyproj.CRS.from_user_input(text) == pyproj.CRS.from_user_input(first_text):
            return seen
    name = (lambda t: "none" if t is None else t.split('"')[1] if '"' in t else t)
    raise InputError(f"{path}: its CRS ({name(text)}) differs from that of {first} "
                     f"({name(first_text)}); a tiled TIN needs one CRS for all files")


# --- the DEM: each tile rasterises the triangles it owns ---------------------
#
# A cell takes the z of the one global triangle that owns its centre (its
# inside, its hull edges, and its top and left edges: ``rasterize_window``),
# computed from the triangle's corners alone.  So the tile owning that
# triangle can compute the cell exactly as the single run does, and only
# that tile writes it: every cell comes once, whichever tile's rectangle
# holds its centre.  The exception is a centre exactly at a vertex, which
# two triangles may own (with the same z, the vertex's): the tile holding
# the vertex writes it.  What a tile needs beyond its triangles is which of
# their edges lie on the global hull; the global grid must be the single
# run's, the centres computed from the same west and north edges.

@dataclass(frozen=True)
class _DemPlan:
    """The global grid of cells the tiles rasterise on, and the folder of their GeoTIFFs.

    ``x0, y0``: west and north edges; the grid is the one
    :meth:`geotri.tin.Tin.to_raster` lays over the points' bounds (edges on
    multiples of ``cell``).
    """

    x0: float
    y0: float
    cell: float
    rows: int
    cols: int
    folder: str

    @classmethod
    def over(cls, bounds, cell, folder):
        from .tin import raster_layout

        x0, y0, rows, cols = raster_layout(bounds, cell, snap=True)
        return cls(x0, y0, float(cell), rows, cols, folder)

    def offset_of(self, other):
        """``(rows, cols)`` from this grid's corner to ``other``'s (same cell size)."""
        return round((self.y0 - other.y0) / self.cell), round((other.x0 - self.x0) / self.cell)

    def same_centres(self, other):
        """Whether every cell centre of ``other`` is, to the bit, the centre of a
        cell of this grid (the kernels compute ``x0 + (c + 0.5) * cell``)."""
        dr, dc = self.offset_of(other)
        if dr < 0 or dc < 0 or dr + other.rows > self.rows or dc + other.cols > self.cols:
            return False
        c, r = np.arange(other.cols) + 0.5, np.arange(other.rows) + 0.5
        return (np.array_equal(other.x0 + c * other.cell, self.x0 + (c + dc) * self.cell)
                and np.array_equal(other.y0 - r * other.cell, self.y0 - (r + dr) * self.cell))


_raster_kernels = deferred("tin")
# Cells per side of a GeoTIFF tile, and of the kernels' blocks of cells: the same,
# so a block of the grid without cells of the tile is a tile never written.
_DEM_BLOCK = 512


def _tile_surface(result, read_window, grid, tile):
    """``(xy, z, tri, half, own)`` of the tile's owned triangles for the raster
    kernels: their vertices and the tile's own ones, the triangles (flat,
    counter-clockwise), per half-edge -1 where it lies on the global hull,
    else 0 (its twin may be in another tile: the kernels only ask whether it
    has one), and whether each vertex is the tile's own (in its rectangle)."""
    local, owned, seen, everything = result.local
    tris = local.triangles[owned]
    hull = np.asarray(local.halfedges).reshape(-1, 3)[owned] < 0
    if hull.any() and not everything:
        rows, k = np.nonzero(hull)
        start, end = tris[rows, k], tris[rows, (k + 1) % 3]
        hull[rows, k] = _on_global_hull(local.points[start], local.points[end], read_window,
                                        seen, grid.bounds)
    mine = grid.inside_owned(tile, local.points)
    used = mine.copy()
    used[tris] = True
    renumbered = np.cumsum(used) - 1               # a vertex's row among the used ones
    return (np.ascontiguousarray(local.points[used], dtype=np.float64),
            np.ascontiguousarray(local.z[used], dtype=np.float64),
            np.ascontiguousarray(renumbered[tris].reshape(-1), dtype=np.int64),
            np.where(hull.reshape(-1), -1, 0).astype(np.int64), mine[used])


def _on_global_hull(a, b, read_window, seen, bounds):
    """Whether each local hull edge ``a -> b`` (its triangle on the left) is an
    edge of the global hull: no input point lies strictly on its right.

    No seen point does (it is a local hull edge).  Edges at the tile's own
    vertices were proven final, and most others are clear of the unseen rest
    of ``B`` by its pieces' corners; where a piece reaches beyond an edge, the
    points there are read and tested (exact ``orient2d`` throughout).
    """
    from .predicates import orient2d

    pieces = _unseen_pieces(seen, bounds)
    beyond = np.zeros((len(a), len(pieces)), bool)
    for p, (x0, y0, x1, y1) in enumerate(pieces):
        for corner in ((x0, y0), (x1, y0), (x1, y1), (x0, y1)):
            beyond[:, p] |= orient2d(a, b, np.array(corner, dtype=np.float64)) < 0
    hull = np.ones(len(a), bool)
    for k in np.flatnonzero(beyond.any(axis=1)):
        cut = _half_plane_boxes(np.array([a[k], b[k]]), [(0, 1)], bounds)
        for p in np.flatnonzero(beyond[k]):
            box = _clip(pieces[p], cut[0]) if cut else pieces[p]
            if box[0] > box[2] or box[1] > box[3]:
                continue
            xy = read_window(box)[0]
            if len(xy) and (orient2d(a[k], b[k], xy) < 0).any():
                hull[k] = False
                break
    return hull


def _write_tile_dem(surface, plan, tile, grid, crs_json):
    """The tile's cells as a GeoTIFF in ``plan.folder``: those of the blocks of
    the grid its cells fall in, laid out on the grid's blocks (512 x 512,
    DEFLATE, floating-point predictor, nodata NaN); blocks without a cell of
    the tile are not stored.  Returns what the VRT needs, or None: no cell.

    A tile's cells are those whose centres its triangles own, except at a
    vertex: there the cell is the vertex's z whichever triangle gives it, and
    more than one may (on the hull's east side two do), so the cell is the
    tile's whose rectangle holds the vertex.
    """
    import rasterio
    from rasterio.windows import Window

    from .io.write import _geotiff_profile, _raster_dtype

    xy, z, tri, half, own = surface
    grid_args = (plan.x0, plan.y0, plan.cell, plan.rows, plan.cols, _DEM_BLOCK)
    start, items = _raster_kernels.triangle_blocks(xy, tri, *grid_args)
    across = -(-plan.cols // _DEM_BLOCK)
    at, at_row, at_col = _cells_at_vertices(xy, plan)
    blocks = np.union1d(np.flatnonzero(np.diff(start)),
                        (at_row // _DEM_BLOCK * across + at_col // _DEM_BLOCK)[own[at]])
    if len(blocks) == 0:
        return None
    rows, cols = blocks // across * _DEM_BLOCK, blocks % across * _DEM_BLOCK
    r0, c0 = int(rows.min()), int(cols.min())
    r1 = min(int(rows.max()) + _DEM_BLOCK, plan.rows)
    c1 = min(int(cols.max()) + _DEM_BLOCK, plan.cols)
    i, j = grid.tile_ij(tile)
    name = f"dem-{i:05d}-{j:05d}.tif"
    path = os.path.join(plan.folder, name)
    dtype = _raster_dtype("float32", float(np.abs(z).max(initial=0.0)), path)
    crs = None
    if crs_json is not None:
        import pyproj

        crs = pyproj.CRS.from_json(crs_json)
    corner = _DemPlan(plan.x0 + c0 * plan.cell, plan.y0 - r0 * plan.cell, plan.cell,
                      r1 - r0, c1 - c0, plan.folder)
    profile = _geotiff_profile(_CornerOf(corner), (r1 - r0, c1 - c0), dtype, crs)
    profile.update(SPARSE_OK=True, NUM_THREADS=1)
    tmp = f"{path}.{uuid.uuid4().hex}.tmp"
    dst = None
    try:
        with rasterio.Env(GDAL_CACHEMAX=32):
            for br, bc in zip(rows.tolist(), cols.tolist()):
                window = (br, min(br + _DEM_BLOCK, plan.rows), bc, min(bc + _DEM_BLOCK, plan.cols))
                values = _raster_kernels.rasterize_window(xy, z, tri, half, start, items,
                                                          *grid_args, *window)
                inside = (at_row >= window[0]) & (at_row < window[1]) & \
                    (at_col >= window[2]) & (at_col < window[3])
                values[at_row[inside] - br, at_col[inside] - bc] = \
                    np.where(own[at[inside]], z[at[inside]], np.nan)
                if np.isnan(values).all():
                    continue
                if dst is None:
                    dst = rasterio.open(tmp, "w", **profile)
                dst.write(values.astype(dtype), 1, window=Window(
                    bc - c0, br - r0, window[3] - window[2], window[1] - window[0]))
            if dst is None:
                return None
            dst.close()
        os.replace(tmp, path)
    finally:
        if dst is not None and not dst.closed:
            dst.close()
        if os.path.exists(tmp):
            os.remove(tmp)
    return {"file": name, "row": r0, "col": c0, "rows": r1 - r0, "cols": c1 - c0,
            "dtype": dtype.name}


def _cells_at_vertices(xy, plan):
    """``(vertex, row, col)`` of the cells whose centre is exactly a vertex
    (centres computed as the kernels compute them)."""
    found = []
    guess_col = np.floor((xy[:, 0] - plan.x0) / plan.cell)
    guess_row = np.floor((plan.y0 - xy[:, 1]) / plan.cell)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            col, row = guess_col + dc, guess_row + dr
            hit = (col >= 0) & (col < plan.cols) & (row >= 0) & (row < plan.rows) & \
                (plan.x0 + (col + 0.5) * plan.cell == xy[:, 0]) & \
                (plan.y0 - (row + 0.5) * plan.cell == xy[:, 1])
            found.append(np.column_stack([np.flatnonzero(hit), row[hit], col[hit]]))
    at = np.concatenate(found).astype(np.int64)
    return at[:, 0], at[:, 1], at[:, 2]


class _CornerOf:
    """A plan's corner and cell size under the names the GeoTIFF profile reads."""

    def __init__(self, plan):
        self.x0, self.y0, self.cell_size = plan.x0, plan.y0, plan.cell


def _owned_bounds(result, grid, tile):
    """(xmin, ymin, xmax, ymax) of the tile's own points (None: it has none)."""
    if result.local is None:
        return None
    points = result.local[0].points
    mine = points[grid.inside_owned(tile, points)]
    if len(mine) == 0:
        return None
    return (*(float(v) for v in mine.min(axis=0)), *(float(v) for v in mine.max(axis=0)))


def _points_extent(stats):
    """The bounds of all points: the union of the tiles' own points' bounds."""
    boxes = [s["bounds"] for s in stats if s["bounds"] is not None]
    if not boxes:
        raise DegenerateInputError("no TIN: fewer than 3 distinct points, or all collinear")
    return functools.reduce(_union, boxes)


def _dem_output(raster, cell_size, overwrite):
    """``(vrt, folder)``: the VRT to write and the folder of its tiles next to it."""
    if raster is None:
        if cell_size is not None:
            raise InputError("cell_size: only with raster (the VRT of the DEM)")
        return None
    raster = os.fspath(raster)
    if not raster.lower().endswith(".vrt"):
        raise InputError(f"{raster}: the tiled DEM is a VRT mosaic of GeoTIFF tiles (.vrt)")
    if cell_size is None:
        raise InputError(f"{raster}: a DEM needs cell_size (--cell-size)")
    folder = raster[:-4] + "_tiles"
    _check_output(raster, overwrite)
    _check_output(folder, overwrite)
    return raster, folder


def _contour_output(contours, interval, overwrite):
    """``(path, interval)`` of the contours to write, checked; None: none."""
    if contours is None:
        if interval is not None:
            raise InputError("interval: only with contours")
        return None
    contours = os.fspath(contours)
    if interval is None:
        raise InputError(f"{contours}: contours need an interval (--interval)")
    interval = float(interval)
    if not (math.isfinite(interval) and interval > 0):
        raise InputError(f"contours: interval must be > 0, got {interval!r}")
    _check_output(contours, overwrite)
    return contours, interval


def _write_vrt(path, plan, exact, stats, folder_name, crs):
    """The VRT mosaic of the tile GeoTIFFs on the ``exact`` grid, written next to
    ``path`` under a temporary name (returned).  The tiles' cells do not
    overlap, but their files' extents may: each source's NaN cells are left
    transparent (``NODATA``), so the order of the sources does not matter."""
    from xml.sax.saxutils import escape

    from .io.write import _crs_text

    dr, dc = plan.offset_of(exact)
    tiles = [s["dem"] for s in stats if s["dem"] is not None]
    wide = any(t["dtype"] == "float64" for t in tiles)
    lines = [f'<VRTDataset rasterXSize="{exact.cols}" rasterYSize="{exact.rows}">']
    if crs is not None:
        lines.append(f'  <SRS dataAxisToSRSAxisMapping="1,2">{escape(_crs_text(crs))}</SRS>')
    lines.append(f"  <GeoTransform>{exact.x0!r}, {exact.cell!r}, 0.0, {exact.y0!r}, 0.0, "
                 f"{-exact.cell!r}</GeoTransform>")
    lines.append(f'  <VRTRasterBand dataType="{"Float64" if wide else "Float32"}" band="1">')
    lines.append("    <NoDataValue>nan</NoDataValue>")
    for t in tiles:
        # The tile's window on the exact grid, cut to it.
        row, col = t["row"] - dr, t["col"] - dc
        top, left = max(-row, 0), max(-col, 0)
        height = min(t["rows"], exact.rows - row) - top
        width = min(t["cols"], exact.cols - col) - left
        if height <= 0 or width <= 0:
            continue
        source = escape(f"{folder_name}/{t['file']}")
        lines += ["    <ComplexSource>",
                  f'      <SourceFilename relativeToVRT="1">{source}</SourceFilename>',
                  "      <SourceBand>1</SourceBand>",
                  f'      <SourceProperties RasterXSize="{t["cols"]}" RasterYSize="{t["rows"]}" '
                  f'DataType="{t["dtype"].capitalize()}" BlockXSize="{_DEM_BLOCK}" '
                  f'BlockYSize="{_DEM_BLOCK}"/>',
                  f'      <SrcRect xOff="{left}" yOff="{top}" xSize="{width}" ySize="{height}"/>',
                  f'      <DstRect xOff="{col + left}" yOff="{row + top}" xSize="{width}" '
                  f'ySize="{height}"/>',
                  "      <NODATA>nan</NODATA>",
                  "    </ComplexSource>"]
    lines += ["  </VRTRasterBand>", "</VRTDataset>", ""]
    head, tail = os.path.split(os.path.abspath(path))
    tmp = os.path.join(head, f".{tail}.{uuid.uuid4().hex[:12]}.partial")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write("\n".join(lines))
    return tmp


def _remove_dem_strays(folder, stats):
    """Remove the half-written GeoTIFF of a tile whose worker was killed."""
    keep = {s["dem"]["file"] for s in stats if s["dem"] is not None}
    for name in os.listdir(folder):
        if name not in keep:
            os.remove(os.path.join(folder, name))


# --- contours: each tile's pieces, joined across the seams -------------------
#
# A tile traces the levels through the triangles it owns (the single run's
# kernel, with the twins of its own triangles only).  A piece that leaves
# through an edge whose other triangle belongs to another tile continues
# there, in the piece that enters through that edge: the pieces are joined
# by the edge's two source ids.  The crossing point of an edge is computed
# from its lexicographically lower vertex, so both pieces have it to the bit.


def _tile_contours(surface, ids, interval, base):
    """The tile's contour pieces: ``(level, entry, exit, coordinates)``, with
    ``entry``/``exit`` the source ids of the edge where the piece enters and
    leaves the tile's triangles (None: on the global hull; ``"ring"``: a ring
    within the tile)."""
    from .tin import interval_levels

    xy, z, tri, hull, _ = surface
    if len(tri) == 0:
        return []
    twins = _twins(tri)
    flat_ids = ids.reshape(-1)
    zs = z[tri]
    x, y = np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1])
    pieces = []
    # More levels than the single run allows over its tile's z range alone
    # fail the job, as they fail the single run (an interval in the wrong unit).
    for level in interval_levels(float(zs.min()), float(zs.max()), interval, base):
        px, py, start, edges = _raster_kernels.contour_level(x, y, z, tri, twins, float(level))
        for k in range(len(start) - 1):
            coords = np.column_stack([px[start[k]:start[k + 1]], py[start[k]:start[k + 1]]])
            first, last = edges[k]
            if twins[first] >= 0:
                pieces.append((float(level), "ring", "ring", coords))
                continue
            pieces.append((float(level), _edge_key(first, flat_ids, hull),
                           _edge_key(last, flat_ids, hull), coords))
    return pieces


def _edge_key(e, flat_ids, hull):
    """The source ids of half-edge ``e``'s ends (sorted), or None on the global hull."""
    if hull[e] < 0:
        return None
    a, b = int(flat_ids[e]), int(flat_ids[e - e % 3 + (e % 3 + 1) % 3])
    return (min(a, b), max(a, b))


def _joined_contours(pieces):
    """The tiles' pieces joined into the single run's lines (as
    :meth:`geotri.tin.Tin.contours` makes them: maximal, rings closed)."""
    import shapely

    from .tin import Contours, _drop_repeats

    lines, levels = [], []
    entering = {}
    for k, (level, entry, _, _) in enumerate(pieces):
        if entry not in (None, "ring"):
            entering[(level, entry)] = k
    used = np.zeros(len(pieces), bool)

    def follow(k):
        parts, level = [], pieces[k][0]
        while k is not None and not used[k]:
            used[k] = True
            parts.append(pieces[k][3])
            leaving = pieces[k][2]
            k = None if leaving in (None, "ring") else entering[(level, leaving)]
        return np.concatenate(parts)

    # Open lines from the hull first, then the rings (within a tile or across).
    order = [k for k, p in enumerate(pieces) if p[1] is None] + \
        [k for k, p in enumerate(pieces) if p[1] is not None]
    for k in order:
        if used[k]:
            continue
        level = pieces[k][0]
        coords = _drop_repeats(follow(k))
        if len(coords) >= 2:
            lines.append(np.column_stack([coords, np.full(len(coords), level)]))
            levels.append(level)
    geoms = np.empty(len(lines), dtype=object)
    geoms[:] = [shapely.LineString(c) for c in lines]
    return Contours(geoms, np.array(levels, dtype=np.float64))


# --- the Dask job ------------------------------------------------------------

@dataclass
class TiledTin:
    """What :func:`build_tin` wrote and how it went.

    ``path`` is the GeoParquet dataset (a folder of ``part-*.parquet`` and
    ``_metadata``); ``tiles`` one dict per tile (triangles, retries,
    windows, points read, seconds of wall and CPU time, the wall time of
    each step in ``steps``: read, triangulate, finality, write, dem,
    contours; worker peak memory, its DEM file);
    ``raster`` the DEM's VRT and ``contours`` the contour file, if asked for.
    """

    path: str
    triangles: int
    tiles: list
    retries: int
    seconds: float
    crs: object = None
    dashboard: str | None = None
    raster: str | None = None
    contours: str | None = None

    @property
    def peak_memory(self):
        """The largest resident memory a worker process reached (bytes)."""
        return max((t["peak_memory"] for t in self.tiles), default=0)


def build_tin(points, *, tile_size, output, client=None, workers=None, halo=None,
              merge_z="mean", classes=None, returns=None, overwrite=False, progress=None,
              processes=True, on_dashboard=None, breaklines=(), soft_breaklines=(),
              crossing_z="min", z_tolerance=0.0, raster=None, cell_size=None, contours=None,
              interval=None):
    """Build a TIN tile by tile on Dask; its triangles equal the single run's.

    Parameters
    ----------
    points : array (n, 3), sequence of paths, or a window source
        Elevation points, or LAS/LAZ files (or vector point layers) that the
        workers read themselves, window by window (a LAS/LAZ file through
        an index of its chunks, made once per job); or any picklable object
        with ``bounds`` (a closed box holding every point), ``count``,
        optionally ``crs``, and ``read_window(box) -> (xy, z, source ids)``
        giving the points inside the closed ``box`` (generated points, a
        database, ...).
    tile_size : float
        Side of the square tiles, in CRS units (tiles lie on the global grid
        of multiples of it).
    output : str or os.PathLike
        The GeoParquet dataset folder to write (must not exist unless
        ``overwrite``): one ``part-I-J.parquet`` per tile with triangles
        (``v0, v1, v2``: source ids, see :mod:`geotri.tiled`), ``tile``,
        ``geometry`` (Polygon Z) and ``bbox``; and ``_metadata``.  It is
        written under a temporary name and renamed when complete.
    client : dask.distributed.Client, optional
        Where to run; by default a LocalCluster of ``workers`` processes
        (one per core) started and closed here.
    workers : int, optional
        Workers of the LocalCluster started here.
    halo : float, optional
        The first window's margin around each tile; by default eight times
        the mean point spacing.  Windows grow where that does not suffice.
    merge_z : str
        As :func:`geotri.tin.build_tin`.
    classes, returns : optional
        LAS/LAZ filters, as :func:`geotri.io.read_points`.
    overwrite : bool
    progress : callable(fraction, message), optional
        Called as each tile finishes.
    processes : bool
        For the LocalCluster started here: worker processes (default) or
        threads of this process.
    on_dashboard : callable(str), optional
        Called with the Dask dashboard's address when the job starts, if
        one is served.
    breaklines, soft_breaklines, crossing_z, z_tolerance
        As :func:`geotri.tin.build_tin`.  The lines are read here and
        prepared once (:func:`geotri.tin.line_rows`: their crossings found
        from the lines alone, as the single run finds them); every tile
        triangulates its points with all of them, so both sides of a seam
        have the same crossing vertices, and the triangles are the single
        run's (see :func:`source_ids` for their names).
    raster : str or os.PathLike, optional
        Also write the DEM: a VRT mosaic (``dem.vrt``) of one GeoTIFF per
        tile in the folder next to it (``dem_tiles/dem-I-J.tif``), on the grid
        and with the cells of the single run's
        :meth:`geotri.tin.Tin.to_raster` (``cell_size``) written as GeoTIFF:
        float32, NaN outside the TIN.  Each tile writes the cells whose centres
        its own triangles hold, in 512 x 512 DEFLATE tiles (floating-point
        predictor) laid on the grid's blocks; the files of neighbouring tiles
        may overlap in extent, never in cells, and have no overviews.  Both
        are written under temporary names and renamed when complete.
    cell_size : float, optional
        The DEM's cell size, in CRS units (with ``raster``).
    contours : str or os.PathLike, optional
        Also write contour lines every ``interval`` (a vector file, as
        :func:`geotri.io.write_contours`): the lines of the single run's
        :meth:`geotri.tin.Tin.contours`, traced by each tile through its
        triangles and joined across the seams (on the client, which holds
        them all).
    interval : float, optional
        The contour interval (with ``contours``).

    Returns
    -------
    TiledTin

    Raises
    ------
    InputError
        Unreadable files, mixed CRSs (naming the file), bad arrays; nothing
        is left under ``output``.
    DegenerateInputError
        Fewer than 3 distinct points, or all collinear.

    Examples
    --------
    >>> import geotri
    >>> pts = np.random.default_rng(0).random((2000, 3))
    >>> job = build_tin(pts, tile_size=0.25, output="out/tin_parts", workers=1,
    ...                 processes=False)
    >>> single = geotri.tin.build_tin(pts)
    >>> job.triangles == len(single) == len(read_triangles("out/tin_parts"))
    True
    >>> _ = read_triangulation("out/tin_parts").validate()
    >>> job = build_tin(pts, tile_size=0.25, output="out/tin_parts", workers=1,
    ...                 processes=False, raster="out/dem.vrt", cell_size=0.01, overwrite=True)
    >>> import rasterio
    >>> with rasterio.open("out/dem.vrt") as dem:
    ...     np.array_equal(dem.read(1), single.to_raster(0.01).values.astype("float32"),
    ...                    equal_nan=True)
    True
    """
    started = time.perf_counter()
    output = os.fspath(output)
    _check_output(output, overwrite)
    dem = _dem_output(raster, cell_size, overwrite)
    contour_out = _contour_output(contours, interval, overwrite)
    tracing = None if contour_out is None else (contour_out[1], 0.0)      # (interval, base)
    source, crs, bounds, count = _source(points, classes, returns)
    lines = _prepared_lines(breaklines, soft_breaklines, crossing_z, merge_z, z_tolerance)
    if lines is not None:
        # B holds every vertex: the lines' too.
        bounds = _union(bounds, (*lines.vertex_xy.min(axis=0), *lines.vertex_xy.max(axis=0)))
    grid = TileGrid.covering(bounds, tile_size)
    if halo is None:
        area = max((bounds[2] - bounds[0]) * (bounds[3] - bounds[1]), 0.0)
        spacing = math.sqrt(area / max(count, 1)) if area > 0 else grid.size / 8
        halo = min(8 * spacing, grid.size)
    tiles = _candidate_tiles(grid, source)
    if lines is not None:
        tiles = sorted(set(tiles) | set(np.unique(grid.owner_of(lines.vertex_xy)).tolist()))
    rules = {"merge_z": merge_z, "crossing_z": crossing_z, "z_tolerance": float(z_tolerance)}
    staging = _staging_name(output)
    own_cluster = client is None
    if own_cluster:
        client = _local_client(workers, processes)
    try:
        dashboard = _dashboard(client)
        if dashboard and on_dashboard is not None:
            on_dashboard(dashboard)
        os.makedirs(staging)
        dem_staging = vrt = None
        try:
            plan = None
            if dem is not None:
                dem_staging = _staging_name(dem[1])
                os.makedirs(dem_staging)
                plan = _DemPlan.over(grid.bounds, cell_size, dem_staging)
            stats = _run_tiles(client, source, grid, tiles, float(halo), rules, staging,
                               crs, progress, lines, plan, tracing)
            _write_metadata(staging, stats)
            _remove_strays(staging, stats)
            if plan is not None:
                stats, plan, vrt = _settle_dem(client, source, grid, tiles, float(halo),
                                               rules, staging, crs, progress, plan, stats,
                                               dem, tracing, lines)
            if contour_out is not None:
                from .io import write_contours

                write_contours(contour_out[0], _joined_contours(
                    [p for s in stats for p in s["contours"]]), crs, overwrite=overwrite)
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            if dem_staging is not None:
                shutil.rmtree(dem_staging, ignore_errors=True)
            if vrt is not None and os.path.exists(vrt):
                os.remove(vrt)
            raise
        _commit(staging, output, overwrite)
        if dem is not None:
            _commit(dem_staging, dem[1], overwrite)
            os.replace(vrt, dem[0])
    finally:
        if own_cluster:
            cluster = client.cluster
            client.close()
            cluster.close()
    return TiledTin(output, sum(s["triangles"] for s in stats), stats,
                    sum(s["retries"] for s in stats), time.perf_counter() - started, crs,
                    dashboard, None if dem is None else dem[0],
                    None if contour_out is None else contour_out[0])


def _settle_dem(client, source, grid, tiles, halo, rules, staging, crs, progress, plan,
                stats, dem, contours, lines=None):
    """The DEM's VRT on the single run's grid, made from the tiles' GeoTIFFs;
    returns ``(stats, plan, temporary VRT)``.

    The tiles rasterised on a grid over ``B`` (for files, the headers'
    bounds); the single run's grid lies over the points themselves, known
    only now.  Its cells are a part of the first grid's (both on multiples of
    the cell size), and where the centres come out the same bits, the tiles'
    cells are the single run's; where not, the tiles run again on it.
    """
    exact = _DemPlan.over(_points_extent(stats), plan.cell, plan.folder)
    if not plan.same_centres(exact):
        for name in os.listdir(plan.folder):
            os.remove(os.path.join(plan.folder, name))
        plan = exact
        stats = _run_tiles(client, source, grid, tiles, halo, rules, staging, crs, progress,
                           lines, plan, contours)
        _remove_strays(staging, stats)
    _remove_dem_strays(plan.folder, stats)
    vrt = _write_vrt(dem[0], plan, exact, stats, os.path.basename(dem[1]), crs)
    return stats, plan, vrt


def _prepared_lines(breaklines, soft_breaklines, crossing_z, merge_z, z_tolerance):
    """The breaklines' rows and crossings, made once here for every tile."""
    from . import tin as tin_module

    tin_module._check_rule(crossing_z, "crossing_z")
    tin_module._check_rule(merge_z, "merge_z")
    tin_module._non_negative(z_tolerance, "z_tolerance")
    return tin_module.line_rows(breaklines, soft_breaklines)


def source_ids(tin, n_points, point_ids=None):
    """The source ids the tiled run gives the vertices of a single run's TIN.

    A point's is its row (or ``point_ids[row]``, e.g. the file ids of
    :data:`FILE_ID_SHIFT`); breakline row ``r`` (rows as
    :func:`geotri.tin.build_tin` makes them after the ``n_points`` points:
    the hard layers, then the soft ones, every vertex of every line part in
    order) is ``LINE_ID_BASE + r``; the crossing ``c`` of the breaklines
    (``Tin.crossing_index``) is ``CROSSING_ID_BASE + c``.  Where a line
    vertex or a crossing lies exactly at a point, the vertex is the point.

    Examples
    --------
    >>> import shapely, geotri
    >>> pts = np.random.default_rng(0).random((50, 3))
    >>> cross = [shapely.LineString([(0, 0, 1), (1, 1, 1)]),
    ...          shapely.LineString([(0, 1, 1), (1, 0, 1)])]
    >>> single = geotri.tin.build_tin(pts, breaklines=cross)
    >>> ids = source_ids(single, len(pts))
    >>> int((ids >= CROSSING_ID_BASE).sum()), int((ids >= LINE_ID_BASE).sum())
    (1, 5)
    """
    source = np.asarray(tin.source_index, np.int64)
    point = np.clip(source, 0, max(n_points - 1, 0))
    if point_ids is not None:
        point = np.asarray(point_ids, np.int64)[point]
    return np.where(source < 0, CROSSING_ID_BASE + tin.crossing_index,
                    np.where(source < n_points, point,
                             LINE_ID_BASE + source - n_points)).astype(np.int64)


def _source(points, classes, returns):
    """``(source, crs, bounds, count)``: an array, the files' headers, or a
    window source of the caller's."""
    if hasattr(points, "read_window") and hasattr(points, "bounds"):
        return ("custom", points), getattr(points, "crs", None), tuple(points.bounds), \
            int(getattr(points, "count", 0))
    if isinstance(points, (str, os.PathLike)):
        points = [points]
    if isinstance(points, (list, tuple)) and points and \
            all(isinstance(p, (str, os.PathLike)) for p in points):
        files, crs, bounds, count = _scan_files(points, classes, returns)
        return ("files", files, classes, returns), crs, bounds, count
    from ._validate import as_points

    xy, z = as_points(points)
    if z is None:
        raise InputError("points: expected an (n, 3) array with z")
    array = np.column_stack([xy, z])
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    return ("array", array), None, (float(lo[0]), float(lo[1]), float(hi[0]),
                                    float(hi[1])), len(array)


# A worker's peak memory, measured on benchmarks/tiled.py's ground (tiles of
# 500-2000 m at one point per m²) and on uniform points in LocalCluster
# workers: under 400 MiB of Python, numpy, numba and dask (373 MiB in a
# worker), plus 580-700 bytes per point of the window it triangulates; a
# window holds up to 1.2 times its tile's points (the halo, grown once).
_WORKER_BASE_BYTES = 400 * 2**20
_BYTES_PER_WINDOW_POINT = 700
_WINDOW_OVER_TILE = 1.2


def tile_size_for_memory(points, worker_memory, *, classes=None, returns=None):
    """The tile side whose tasks stay within `worker_memory` per worker.

    The points' density is taken from the files' headers (all points,
    before `classes`/`returns` filters, so that the size errs small) or from
    the array; the side is rounded down to two significant digits.

    Parameters
    ----------
    points
        As :func:`build_tin`.
    worker_memory : int or str
        Bytes, or a size such as ``"2GB"`` or ``"1.5GiB"``.

    Examples
    --------
    >>> pts = np.random.default_rng(0).random((10**6, 3)) * [1000, 1000, 1]
    >>> tile_size_for_memory(pts, "2GB")          # one point per m²
    1300.0
    """
    budget = _bytes(worker_memory)
    _, _, bounds, count = _source(points, classes, returns)
    room = budget - _WORKER_BASE_BYTES
    if room <= 0:
        raise InputError(f"worker memory {worker_memory}: a worker needs about "
                         f"{_WORKER_BASE_BYTES / 2**20:.0f} MiB before it holds any points")
    area = (bounds[2] - bounds[0]) * (bounds[3] - bounds[1])
    if area <= 0 or count == 0:
        return float(max(bounds[2] - bounds[0], bounds[3] - bounds[1], 1.0))
    side = math.sqrt(room / _BYTES_PER_WINDOW_POINT / _WINDOW_OVER_TILE / (count / area))
    digits = 10.0 ** (math.floor(math.log10(side)) - 1)
    return round(math.floor(side / digits) * digits, 12)


def _bytes(size):
    if isinstance(size, str):
        from dask.utils import parse_bytes

        try:
            return parse_bytes(size)
        except ValueError:
            raise InputError(f"worker memory {size!r}: expected a size such as 2GB") from None
    return int(size)


def _candidate_tiles(grid, source):
    """Tiles that may own a point: those with points (arrays), or under a file."""
    if source[0] == "array":
        return np.unique(grid.owner_of(source[1][:, :2])).tolist()
    if source[0] == "custom":
        return list(range(len(grid)))
    tiles = set()
    nx, _ = grid.shape
    for f in source[1]:
        box = _clip(f.bounds, grid.bounds)
        lo = grid.owner_of(np.array([[box[0], box[1]]]))[0]
        hi = grid.owner_of(np.array([[box[2], box[3]]]))[0]
        for j in range(lo // nx, hi // nx + 1):
            tiles.update(range(j * nx + lo % nx, j * nx + hi % nx + 1))
    return sorted(tiles)


def _local_client(workers, processes):
    from dask.distributed import Client, LocalCluster

    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=processes,
                           dashboard_address=":0")
    return Client(cluster)


def _dashboard(client):
    """The dashboard's address, or None where none is served (it needs bokeh)."""
    import importlib.util

    if importlib.util.find_spec("bokeh") is None:
        return None
    try:
        return client.dashboard_link
    except Exception:
        return None


def _run_tiles(client, source, grid, tiles, halo, rules, staging, crs, progress, lines=None,
               dem=None, contours=None):
    from dask.distributed import as_completed

    if source[0] == "array":
        data = client.scatter(source[1], broadcast=True)
        source = ("array", data)
    if lines is not None:
        lines = client.scatter(lines, broadcast=True)
    crs_json = None if crs is None else crs.to_json()
    sources = _index_tasks(client, source, grid, tiles, halo)
    futures = [client.submit(_tile_job, sources[t], grid, t, halo, rules, staging, crs_json, lines,
                             dem, contours, key=f"geotri-tile-{uuid.uuid4().hex}-{t}",
                             pure=False)
               for t in tiles]
    stats = []
    try:
        for done, future in enumerate(as_completed(futures), 1):
            stats.append(future.result())
            if progress is not None:
                progress(done / len(futures), f"tile {done}/{len(futures)}")
    except BaseException:
        client.cancel(futures)
        raise
    return sorted(stats, key=lambda s: s["tile"])


def _tile_job(source, grid, tile, halo, rules, staging, crs_json, lines=None, dem=None,
              contours=None):
    """One Dask task: the tile's final triangles, written as its part file
    (and, given a :class:`_DemPlan`, their cells as its GeoTIFF; given
    ``(interval, base)``, their contour pieces)."""
    from ._memory import lean_pages

    # Every array of a tile is filled once: faulting them in as compacted
    # huge pages cost more than the rest of writing a tile (lean_pages).
    with lean_pages():
        return _tile_job_body(source, grid, tile, halo, rules, staging, crs_json, lines, dem,
                              contours)


def _tile_job_body(source, grid, tile, halo, rules, staging, crs_json, lines, dem, contours):
    started, cpu_started = time.perf_counter(), time.thread_time()
    if source[0] == "array":
        reader = array_reader(source[1])
    elif source[0] == "custom":
        reader = source[1].read_window
    else:
        _, files, classes, returns, *indexes = source
        reader = _files_reader(files, grid.bounds, classes, returns, *indexes)
    result = tile_triangles(reader, grid, tile, halo, lines=lines, **rules)
    path = None
    if len(result.triangles):
        i, j = grid.tile_ij(tile)
        path = os.path.join(staging, f"part-{i:05d}-{j:05d}.parquet")
        with _timed(result.seconds, "write"):
            _write_part(path, result, crs_json)
    cells, pieces = None, []
    if (dem is not None or contours is not None) and result.local is not None:
        with _timed(result.seconds, "dem"):
            surface = _tile_surface(result, reader, grid, tile)
            if dem is not None:
                cells = _write_tile_dem(surface, dem, tile, grid, crs_json)
        if contours is not None:
            with _timed(result.seconds, "contours"):
                pieces = _tile_contours(surface, result.triangles, *contours)
    bounds = _owned_bounds(result, grid, tile)
    result.local = None
    return {"tile": tile, "triangles": len(result.triangles), "retries": result.retries,
            "dem": cells, "bounds": bounds, "contours": pieces,
            "windows": result.windows, "points_read": result.points_read, "path": path,
            "seconds": time.perf_counter() - started, "steps": result.seconds,
            "cpu_seconds": time.thread_time() - cpu_started, "peak_memory": _peak_memory()}


def _peak_memory():
    """This process's peak resident memory, in bytes.

    On Linux, ``ru_maxrss`` keeps the high-water mark of the process that
    started this one across ``exec`` (a worker spawned by a big client
    would report the client's peak); ``VmHWM`` is this process's own.
    """
    import resource
    import sys

    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak if sys.platform == "darwin" else peak * 1024


# Triangles per row group of a part file: the WKB and Arrow columns are made
# a group at a time, so a tile never holds all of them at once (at 2 * 10**6
# triangles a tile, they were a third of a worker's peak memory).
_PART_ROWS = 1 << 18


def _write_part(path, result, crs_json):
    """One tile's triangles as a GeoParquet file (written whole, then renamed)."""
    from .io.parquet import geo_metadata, write_batches

    crs = None
    if crs_json is not None:
        import pyproj

        crs = pyproj.CRS.from_json(crs_json)
    used = np.zeros(len(result.vertices), bool)
    used[result.corners.reshape(-1)] = True
    lo, hi = result.vertices[used, :2].min(axis=0), result.vertices[used, :2].max(axis=0)
    extent = (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))
    tmp = f"{path}.{uuid.uuid4().hex}.tmp"
    try:
        write_batches(tmp, _part_batches(result), geo_metadata("Polygon Z", crs, extent))
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _part_batches(result):
    """The RecordBatches (row groups) of a tile's part file, made one at a time."""
    import pyarrow as pa

    from .io.parquet import bbox_column
    from .io.write import _WKB_POLYGON, _Wkb

    for start in range(0, len(result.triangles), _PART_ROWS):
        rows = slice(start, start + _PART_ROWS)
        wkb = _Wkb(result.vertices, result.corners[rows], _WKB_POLYGON, close_ring=True)
        v = result.triangles[rows]
        batch = pa.record_batch({"v0": pa.array(v[:, 0]), "v1": pa.array(v[:, 1]),
                                 "v2": pa.array(v[:, 2]),
                                 "tile": pa.array(np.full(len(v), result.tile, np.int64)),
                                 "geometry": wkb.to_arrow(pa),
                                 "bbox": bbox_column(pa, *wkb.bounds())})
        if result.edge_kind is not None:
            batch = _with_edge_kinds(pa, batch, result.edge_kind[rows])
        yield batch


def _with_edge_kinds(pa, batch, edge_kind):
    """The batch with ``k0, k1, k2``: the breakline along each edge of the
    triangle (``v0-v1``, ``v1-v2``, ``v2-v0``), as ``Tin.edge_kind``: -1
    none, 1 hard, 2 soft breakline."""
    columns = dict(zip(batch.schema.names, batch.columns))
    for k in range(3):
        columns[f"k{k}"] = pa.array(edge_kind[:, k].astype(np.int8))
    return pa.record_batch(columns)


def _write_metadata(staging, stats):
    """The dataset's ``_metadata``: every part's row groups, for readers that plan."""
    import pyarrow.parquet as pq

    parts = [s["path"] for s in stats if s["path"]]
    if not parts:
        raise DegenerateInputError("no TIN: fewer than 3 distinct points, or all collinear")
    collected = []
    for part in parts:
        meta = pq.read_metadata(part)
        meta.set_file_path(os.path.basename(part))
        collected.append(meta)
    schema = pq.read_schema(parts[0])
    pq.write_metadata(schema, os.path.join(staging, "_metadata"),
                      metadata_collector=collected)


def _remove_strays(staging, stats):
    """Remove what is not the dataset: the half-written temporary of a part
    whose worker was killed (its task ran again elsewhere)."""
    keep = {os.path.basename(s["path"]) for s in stats if s["path"]} | {"_metadata"}
    for name in os.listdir(staging):
        if name not in keep:
            os.remove(os.path.join(staging, name))


def _check_output(output, overwrite):
    if os.path.lexists(output) and not overwrite:
        raise InputError(f"{output}: already exists (use overwrite=True / --overwrite)")
    parent = os.path.dirname(os.path.abspath(output))
    if not os.path.isdir(parent):
        raise InputError(f"{output}: its folder {parent} does not exist")


def _staging_name(output):
    head, tail = os.path.split(os.path.abspath(output))
    return os.path.join(head, f".{tail}.{uuid.uuid4().hex[:12]}.partial")


def _commit(staging, output, overwrite):
    if os.path.lexists(output):
        if not overwrite:
            raise InputError(f"{output}: appeared while the job ran; the result is left "
                             f"in {staging}")
        old = _staging_name(output) + ".old"
        os.rename(output, old)
        os.rename(staging, output)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.rename(staging, output)


# --- reading the result back -------------------------------------------------

def read_triangles(path):
    """The source ids (m, 3) of every triangle of a tiled dataset.

    Examples
    --------
    >>> read_triangles("tin_parts").shape                      # doctest: +SKIP
    (1996, 3)
    """
    import pyarrow.dataset as ds

    parts = sorted(glob.glob(os.path.join(glob.escape(os.fspath(path)), "part-*.parquet")))
    table = ds.dataset(parts, format="parquet").to_table(columns=["v0", "v1", "v2"])
    return np.column_stack([table.column(k).to_numpy() for k in ("v0", "v1", "v2")])


def read_triangulation(path):
    """The union of a tiled dataset's triangles as a :class:`geotri.Triangulation`.

    Vertices are the distinct source ids (``source_index``), with the z of
    the triangles' geometry; half-edges are matched across tiles, so
    ``validate()`` checks the seams too.  Breakline edges (columns ``k0,
    k1, k2``) are its constrained edges.

    Examples
    --------
    >>> read_triangulation("tin_parts").validate()             # doctest: +SKIP
    """
    import pyarrow.dataset as ds
    import shapely

    from .triangulation import Triangulation

    dataset = ds.dataset(os.fspath(path), format="parquet", ignore_prefixes=["_", "."])
    kinds = ["k0", "k1", "k2"] if "k0" in dataset.schema.names else []
    table = dataset.to_table(columns=["v0", "v1", "v2", "geometry"] + kinds)
    ids = np.column_stack([table.column(k).to_numpy() for k in ("v0", "v1", "v2")])
    fixed = None
    if kinds:           # breakline edges: validate() checks the constrained triangulation
        fixed = np.column_stack([table.column(k).to_numpy() for k in kinds]).ravel() >= 0
    rings = shapely.get_coordinates(
        shapely.from_wkb(table.column("geometry").to_numpy(zero_copy_only=False)),
        include_z=True).reshape(len(ids), 4, 3)[:, :3]
    vertex_ids, first, local = np.unique(ids.reshape(-1), return_index=True,
                                         return_inverse=True)
    xyz = rings.reshape(-1, 3)[first]
    tris = local.reshape(-1).astype(np.int64)
    return Triangulation(np.ascontiguousarray(xyz[:, :2]), tris, _twins(tris),
                         z=np.ascontiguousarray(xyz[:, 2]), source_index=vertex_ids,
                         fixed=fixed)


def _twins(tris):
    """Half-edge twins (-1 on the boundary) of flat counter-clockwise triangles."""
    e = np.arange(len(tris))
    start = tris
    end = tris[e - e % 3 + (e % 3 + 1) % 3]
    n = int(tris.max()) + 1 if len(tris) else 1
    key = start * n + end
    twin_key = end * n + start
    order = np.argsort(key)
    pos = np.searchsorted(key[order], twin_key)
    pos = np.minimum(pos, len(key) - 1)
    found = key[order][pos] == twin_key
    return np.where(found, order[pos], -1).astype(np.int64)
