"""Greedy snapping of input rows to cluster centres within a tolerance.

Used by ``geotri._pslg.merge_vertices``: rows are visited in input order;
each joins the nearest earlier centre within the tolerance, else becomes a
centre.  Centres are looked up on a grid of cells of side ``tol``.
"""
import numpy as np
from numba import types
from numba.typed import Dict

from .jit import kernel

_CELL = types.UniTuple(types.int64, 2)


@kernel
def snap_rows(x, y, cx, cy, centre, tol):
    """Greedy clustering on a grid of cell ``tol``: at most 4 centres per cell.

    (Centres are more than ``tol`` apart; a square of side ``tol`` holds at
    most four such points, one per quarter.)
    """
    slots = Dict.empty(key_type=_CELL, value_type=types.int64)
    table = np.full((x.size, 4), -1, np.int64)
    used = 0
    out = centre.copy()
    tol2 = tol * tol
    for i in range(x.size):
        if centre[i] != i:
            out[i] = out[centre[i]]       # exact duplicate of an earlier row
            continue
        best, best_d = -1, tol2
        for dx in range(-1, 2):
            for dy in range(-1, 2):
                key = (cx[i] + dx, cy[i] + dy)
                if key not in slots:
                    continue
                row = slots[key]
                for j in range(4):
                    c = table[row, j]
                    if c < 0:
                        break
                    d = (x[c] - x[i]) ** 2 + (y[c] - y[i]) ** 2
                    if d <= best_d:
                        best, best_d = c, d
        if best >= 0:
            out[i] = best
            continue
        key = (cx[i], cy[i])
        if key not in slots:
            slots[key] = used
            used += 1
        row = slots[key]
        for j in range(4):
            if table[row, j] < 0:
                table[row, j] = i
                break
    return out
