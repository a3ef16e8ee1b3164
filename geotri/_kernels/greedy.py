"""Greedy triangulation: shortest compatible edge first; and its parallel rounds.

The greedy triangulation (Duppe & Gottschalk 1970; analysed by Levcopoulos
& Lingas, and by Dickerson, Drysdale, McElfresh & Welzl 1997) takes the
candidate edges -- valid diagonals of a polygon, or all point pairs of a
point set -- in order of length and keeps each one that conflicts with no
edge kept before.  Two edges conflict when they share a point other than a
common endpoint (exact: ``polygon_common.segments_cross_inside``).  Ties
in length are broken by the pair (i, j), so the result is unique.

``generations`` measures the parallel version: in each round every
remaining candidate that is shorter than all remaining candidates it
conflicts with is selected, and the candidates conflicting with a selected
edge are dropped.  The selected edges are exactly the greedy ones (an edge
shorter than everything crossing it is greedy).  One pass in length order
gives each greedy edge its round without simulating the rounds:

* a dropped candidate c leaves after round elim(c) = min round of the
  shorter greedy edges crossing it (a longer greedy edge cannot be selected
  while c remains);
* a greedy edge e is selected in round 1 + max elim(c) over the shorter
  candidates c crossing it (0 if none).

Cost: O(K log K) sorting of the K candidates plus conflict scans, O(K g)
for g greedy edges (bounding-box filtered); fine up to a few thousand
points.
"""
import numpy as np

from .jit import kernel
from .polygon_common import segments_cross_inside
from .predicates import orient2d

ADJACENCY_WIDTH = 16    # neighbours kept per point for the quick rejection


@kernel
def _conflict(x, y, a, b, c, d):
    return segments_cross_inside(x[a], y[a], x[b], y[b], x[c], y[c], x[d], y[d])


@kernel
def sort_pairs(x, y, pairs):
    """Pairs (k, 2) in order of squared length, ties by (i, j) (pairs come sorted)."""
    d = (x[pairs[:, 1]] - x[pairs[:, 0]]) ** 2 + (y[pairs[:, 1]] - y[pairs[:, 0]]) ** 2
    order = np.argsort(d, kind="mergesort")
    return pairs[order].copy()


@kernel
def all_pairs(n):
    pairs = np.empty((n * (n - 1) // 2, 2), np.int64)
    k = 0
    for i in range(n):
        for j in range(i + 1, n):
            pairs[k, 0], pairs[k, 1] = i, j
            k += 1
    return pairs


@kernel
def valid_pairs(valid):
    n = len(valid)
    count = 0
    for i in range(n):
        for j in range(i + 1, n):
            if valid[i, j]:
                count += 1
    pairs = np.empty((count, 2), np.int64)
    k = 0
    for i in range(n):
        for j in range(i + 1, n):
            if valid[i, j]:
                pairs[k, 0], pairs[k, 1] = i, j
                k += 1
    return pairs


@kernel
def _conflicts_near(x, y, adj, deg, a, b):
    """Quick rejection: whether ab conflicts with an edge between two
    neighbours of a or of b (long candidates usually cross one of those)."""
    for end in (a, b):
        for s in range(deg[end]):
            u = adj[end, s]
            for t in range(min(deg[u], adj.shape[1])):
                w = adj[u, t]
                if _conflict(x, y, a, b, u, w):
                    return True
    return False


@kernel
def greedy_edges(x, y, candidates, target):
    """The greedy edges among sorted candidates, stopping after ``target``.

    Returns (kept (k, 2), kept_index (k,) positions in candidates).
    """
    kept, where, adj, deg, count = greedy_state(len(x), target)
    greedy_steps(x, y, candidates, target, kept, where, adj, deg, count, 1 << 62)
    m = count[0]
    return kept[:m].copy(), where[:m].copy()


@kernel
def greedy_state(n, target):
    """The state ``greedy_steps`` works on: kept edges, their candidate
    positions, a short adjacency list per point (the quick rejection) and
    ``count`` = [edges kept, next candidate]."""
    kept = np.empty((max(target, 0), 2), np.int64)
    where = np.empty(max(target, 0), np.int64)
    adj = np.empty((n, ADJACENCY_WIDTH), np.int64)
    deg = np.zeros(n, np.int64)
    count = np.zeros(2, np.int64)
    return kept, where, adj, deg, count


@kernel
def greedy_steps(x, y, candidates, target, kept, where, adj, deg, count, work):
    """Take the candidates from ``count[1]`` on, until ``target`` edges are
    kept, the candidates end, or about ``work`` conflict tests are spent
    (a bounded call, so the caller can report progress); returns whether
    it is finished."""
    width = adj.shape[1]
    m, c = count[0], count[1]
    spent = 0
    while c < len(candidates) and m < target and spent < work:
        a, b = candidates[c, 0], candidates[c, 1]
        c += 1
        spent += 1
        if deg[a] < width and deg[b] < width:
            spent += deg[a] * width + deg[b] * width
            if _conflicts_near(x, y, adj, deg, a, b):
                continue
        ok = True
        for k in range(m):
            if _conflict(x, y, a, b, kept[k, 0], kept[k, 1]):
                ok = False
                spent += k
                break
        if not ok:
            continue
        spent += m
        kept[m, 0], kept[m, 1] = a, b
        where[m] = c - 1
        m += 1
        for end, other in ((a, b), (b, a)):
            if deg[end] < width:
                adj[end, deg[end]] = other
                deg[end] += 1
            else:
                deg[end] = width + 1      # too many to track: skip the shortcut
    count[0], count[1] = m, c
    return c >= len(candidates) or m >= target


@kernel
def hull_point_count(x, y):
    """Number of points on the convex hull boundary (corners and collinear ones)."""
    n = len(x)
    by_y = np.argsort(y, kind="mergesort")
    order = by_y[np.argsort(x[by_y], kind="mergesort")]
    hull = np.empty(2 * n + 1, np.int64)
    k = 0
    for rep in range(2):
        seq = order if rep == 0 else order[::-1]
        base = k
        for p in seq:
            while k >= base + 2 and orient2d(x[hull[k - 2]], y[hull[k - 2]], x[hull[k - 1]],
                                             y[hull[k - 1]], x[p], y[p]) <= 0:
                k -= 1
            hull[k] = p
            k += 1
        k -= 1                              # the last point starts the other chain
    corners = hull[:k]
    count = 0
    for p in range(n):
        for c in range(k):
            a, b = corners[c], corners[(c + 1) % k]
            if p == a:
                count += 1
                break
            if (p != b and orient2d(x[a], y[a], x[b], y[b], x[p], y[p]) == 0
                    and min(x[a], x[b]) <= x[p] <= max(x[a], x[b])
                    and min(y[a], y[b]) <= y[p] <= max(y[a], y[b])):
                count += 1
                break
    return count


@kernel
def generations(x, y, candidates, greedy_at):
    """Round of selection of each greedy edge (parallel greedy), see module doc.

    ``greedy_at`` are the positions (ascending) of the greedy edges in the
    sorted candidates.
    """
    g = len(greedy_at)
    is_greedy = np.full(len(candidates), -1, np.int64)
    for k in range(g):
        is_greedy[greedy_at[k]] = k
    last = greedy_at[-1] if g else -1
    gen = np.zeros(g, np.int64)
    elim = np.zeros(last + 1, np.int64)
    done = 0                                   # greedy edges seen so far
    for c in range(last + 1):
        a, b = candidates[c, 0], candidates[c, 1]
        k = is_greedy[c]
        if k >= 0:
            r = 0
            for d in range(c):
                if is_greedy[d] < 0 and elim[d] > r:
                    if _conflict(x, y, a, b, candidates[d, 0], candidates[d, 1]):
                        r = elim[d]
            gen[k] = r + 1
            done += 1
        else:
            e = 1 << 62
            for t in range(done):
                if gen[t] < e:
                    p = greedy_at[t]
                    if _conflict(x, y, a, b, candidates[p, 0], candidates[p, 1]):
                        e = gen[t]
            elim[c] = e
    return gen
