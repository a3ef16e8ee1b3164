"""Rows and segments of geometry input (see ``geotri._pslg``) in one pass."""
import numpy as np

from .jit import kernel


@kernel
def leaf_segments(owner, leaf_is_point, leaf_feature, leaf_part):
    """The segments between consecutive coordinates of each line or ring.

    ``owner[r]`` is the leaf (point, line or ring) of coordinate row r, in
    order.  Returns ``(segments, segment_feature, segment_part,
    row_feature)``: row pairs (r, r + 1) within a leaf that is not a
    point, with their leaf's feature and polygon part (-1: not a ring), and
    each row's feature.
    """
    n = owner.size
    k = 0
    for r in range(n - 1):
        if owner[r] == owner[r + 1] and not leaf_is_point[owner[r]]:
            k += 1
    segments = np.empty((k, 2), np.int64)
    segment_feature = np.empty(k, np.int64)
    segment_part = np.empty(k, np.int64)
    row_feature = np.empty(n, np.int64)
    s = 0
    for r in range(n):
        leaf = owner[r]
        row_feature[r] = leaf_feature[leaf]
        if r + 1 < n and owner[r + 1] == leaf and not leaf_is_point[leaf]:
            segments[s, 0], segments[s, 1] = r, r + 1
            segment_feature[s] = leaf_feature[leaf]
            segment_part[s] = leaf_part[leaf]
            s += 1
    return segments, segment_feature, segment_part, row_feature

