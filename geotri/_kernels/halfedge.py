"""Half-edge arithmetic on flat triangle arrays.

Triangle ``t`` owns half-edges ``3t``, ``3t + 1`` and ``3t + 2``; half-edge
``e`` runs from vertex ``triangles[e]`` to ``triangles[next_edge(e)]``, and
``halfedges[e]`` is its twin in the neighbouring triangle (-1 on the hull).
"""
from .jit import noalloc


@noalloc
def next_edge(e):
    return e - 2 if e % 3 == 2 else e + 1


@noalloc
def prev_edge(e):
    return e + 2 if e % 3 == 0 else e - 1


@noalloc
def tri_of(e):
    return e // 3
