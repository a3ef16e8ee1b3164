"""Driver of the constrained Delaunay kernel: arrays in, a CDT of the hull out.

The public ``geotri.triangulate`` (``constrained.py``) turns geometries into
vertices and segments, calls :func:`constrained_mesh`, then cuts the domain
and assigns regions.
"""
from typing import NamedTuple

import numpy as np

from ._kernels import deferred
from ._pslg import merge_vertices
from .errors import GeotriError

cdt = deferred("cdt")
sweep = deferred("delaunay_sweep")

BUDGET = 20_000  # segments per kernel call, between progress reports


class CdtMesh(NamedTuple):
    """A constrained Delaunay triangulation of the convex hull of ``points``."""
    points: np.ndarray           # (n2, 2): the input points, then the created ones
    triangles: np.ndarray        # (3m,) vertex of each half-edge, CCW triangles
    halfedges: np.ndarray        # (3m,) twin half-edge, -1 on the hull
    edge_constraint: np.ndarray  # (3m,) segment id along each half-edge, -1 none
    created_from: np.ndarray     # (n2 - n, 2) ids of the two segments crossing there
    snap: float                  # crossings this close to a vertex were moved onto it


def distinct_delaunay(xy, tolerance, n_segments=0, progress=None):
    """The distinct vertices of the rows ``xy`` and their Delaunay triangulation.

    Returns ``(vertex_of_row, first_row, dt)``: as
    :func:`geotri._pslg.merge_vertices`, and ``dt = (triangles, halfedges,
    count)`` over the vertices ``xy[first_row]`` (the first ``3 * count``
    entries; the arrays have the room :func:`constrained_mesh` needs for
    ``n_segments`` constraints), or None if they are fewer than 3 or all
    collinear.  Without a tolerance, the sweep itself finds the exact
    duplicates, in its own sort (cheaper than sorting the rows first).  ``progress`` is
    called between chunks of the sweep.
    """
    spare = 2 * vertex_room(n_segments)
    if tolerance > 0:
        vertex_of_row, first_row = merge_vertices(xy, tolerance)
        tri, half, count, _, _, status = _sweep(xy[first_row], spare, progress)
    else:
        tri, half, count, vertex_of_row, first_row, status = _sweep(xy, spare, progress)
        if vertex_of_row is None:
            vertex_of_row = first_row = np.arange(len(xy), dtype=np.int64)
    if status == 3:
        raise GeotriError("constrained triangulation: internal error (a point fell outside "
                          "the hull during the sweep); please report this input")
    return vertex_of_row, first_row, (tri, half, count) if status == 0 else None


def vertex_room(n_segments):
    """Room for created vertices that the CDT starts with (it grows on demand)."""
    return max(64, n_segments // 2)


def _sweep(xy, spare, progress):
    return sweep.delaunay_sweep_room(np.ascontiguousarray(xy[:, 0], dtype=np.float64),
                                     np.ascontiguousarray(xy[:, 1], dtype=np.float64), spare,
                                     progress)


def constrained_mesh(xy, segments, segment_ids, dt, progress=None):
    """Constrained Delaunay triangulation of points and segments.

    Parameters
    ----------
    xy : (n, 2) float64
        Distinct, finite points, not all collinear.
    segments : (k, 2) int64
        Vertex index pairs; crossings, overlaps and duplicates are allowed.
    segment_ids : (k,) int64
        The caller's label of each segment (>= 0).
    dt : (triangles, halfedges, count)
        The Delaunay triangulation of ``xy`` (from :func:`distinct_delaunay`):
        the first ``3 * count`` entries, in arrays that may have room beyond.
    progress : callable(fraction, message), optional

    Returns
    -------
    CdtMesh
        Every segment is the union of a chain of constrained edges: a segment
        through a vertex is split there, crossing segments share one new
        vertex (appended to ``points``), overlapping ones share edges.

    Raises
    ------
    GeotriError
        If a crossing cannot be resolved.
    """
    xy = np.ascontiguousarray(xy, dtype=np.float64)
    segments = np.ascontiguousarray(segments, dtype=np.int64).reshape(-1, 2)
    segment_ids = np.ascontiguousarray(segment_ids, dtype=np.int64).ravel()
    n, k = len(xy), len(segments)
    # The queue pops its last row first: the segments are put there in a
    # space-filling-curve order, so that consecutive insertions touch
    # nearby (cached) parts of the mesh.
    state, queue = _State.start(xy, *dt, room=vertex_room(k), segments=segments,
                                segment_ids=segment_ids)
    # Crossings closer than this to a vertex use it (relative to the extent).
    snap = cdt.SNAP * state.extent
    qn = np.array([k], np.int64)
    while True:
        queue, status = cdt.insert_constraints(*state.arrays(), queue, qn, state.created,
                                               n, BUDGET, *state.workspace, state.stamp,
                                               snap * snap)
        if status == cdt.FINISHED:
            break
        if status == cdt.NEED_ROOM:
            state.grow()
        elif status == cdt.BUDGET_SPENT:
            if progress is not None:
                progress(max(0.0, 1.0 - qn[0] / max(k, 1)), "inserting constraints")
        elif status == cdt.CROSSING_OUTSIDE:
            raise GeotriError("constrained triangulation: a crossing point rounds to outside "
                              "the convex hull; snap the input with a tolerance")
        else:
            raise GeotriError("constrained triangulation: internal error (the walk along a "
                              "segment left the mesh); please report this input")
        # Crossings are at most k^2 / 2, each queueing 4 pieces: more work
        # than that means a cascade the snapping did not stop.
        if state.stamp[0] > 4 * k * k + 16 * k + 1000:
            raise GeotriError("constrained triangulation: crossings could not be resolved "
                              "(too many nearly coincident crossings); snap the input")
    return state.result(snap)


class _State:
    """The growable arrays of the kernel (capacity beyond what is in use)."""

    @classmethod
    def start(cls, xy, tri0, half0, count, room, segments, segment_ids):
        """The state and the queue of the segments to insert, in one kernel
        call: the sweep's arrays usually have the room already (no copy
        then), and a dozen numpy calls cost more than the CDT of a small
        polygon."""
        self = cls()
        n = len(xy)
        self.n = n
        self.nv = np.array([n], np.int64)
        self.count = np.array([count], np.int64)
        (self.x, self.y, self.tri, self.half, self.fixed, self.hull_tri, self.vert_edge,
         self.created, self.extent, queue, *self.workspace) = cdt.start_insertion(
            np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1]), tri0, half0,
            count, room, segments, segment_ids)
        self.stamp = np.zeros(1, np.int64)
        return self, queue

    def arrays(self):
        return (self.x, self.y, self.nv, self.tri, self.half, self.fixed, self.hull_tri,
                self.count, self.vert_edge)

    def grow(self):
        nv_cap = 2 * len(self.x)
        self.x = padded(self.x, nv_cap)
        self.y = padded(self.y, nv_cap)
        self.hull_tri = padded(self.hull_tri, nv_cap, fill=-1)
        self.vert_edge = padded(self.vert_edge, nv_cap, fill=-1)
        self.created = padded(self.created, nv_cap - self.n, fill=-1)
        m3 = 3 * int(self.count[0])
        self.tri = extended(self.tri[:m3], 6 * nv_cap)
        self.half = extended(self.half[:m3], 6 * nv_cap)
        self.fixed = padded(self.fixed[:m3], 6 * nv_cap)
        self.workspace = cdt.new_workspace(nv_cap, 2 * nv_cap)

    def result(self, snap):
        nv, m3 = int(self.nv[0]), 3 * int(self.count[0])
        points = np.empty((nv, 2))
        points[:, 0], points[:, 1] = self.x[:nv], self.y[:nv]
        # Views, not copies (the state is done with): the spare capacity
        # is freed with the mesh.
        constraint = self.fixed[:m3]
        constraint -= 1
        return CdtMesh(points, self.tri[:m3], self.half[:m3],
                       constraint, self.created[:nv - self.n].copy(), snap)


def extended(a, size):
    """a copied into a new array of ``size`` rows; the extra rows are left
    uninitialised (the kernels write every slot before they read it)."""
    out = np.empty((size,) + a.shape[1:], a.dtype)
    out[:len(a)] = a
    return out


def padded(a, size, fill=0):
    """a copied into a new array of ``size`` rows (extra rows = fill)."""
    out = np.full((size,) + a.shape[1:], fill, a.dtype)
    out[:len(a)] = a[:size]
    return out
