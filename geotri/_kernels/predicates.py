"""Geometric predicates (placeholder until the exact versions land).

orient2d(ax, ay, bx, by, cx, cy): > 0 if a, b, c turn counter-clockwise,
< 0 if clockwise, 0 if collinear.
incircle(ax, ay, bx, by, cx, cy, dx, dy): > 0 if d lies inside the circle
through a, b, c (given counter-clockwise), < 0 outside, 0 on it.
"""
from numba import njit


@njit(cache=True)
def orient2d(ax, ay, bx, by, cx, cy):
    return (ax - cx) * (by - cy) - (ay - cy) * (bx - cx)


@njit(cache=True)
def incircle(ax, ay, bx, by, cx, cy, dx, dy):
    adx = ax - dx
    ady = ay - dy
    bdx = bx - dx
    bdy = by - dy
    cdx = cx - dx
    cdy = cy - dy
    alift = adx * adx + ady * ady
    blift = bdx * bdx + bdy * bdy
    clift = cdx * cdx + cdy * cdy
    return (alift * (bdx * cdy - bdy * cdx)
            + blift * (cdx * ady - cdy * adx)
            + clift * (adx * bdy - ady * bdx))
