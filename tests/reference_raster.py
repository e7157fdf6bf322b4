"""An exact, slow reference rasterizer in pure Python (fractions.Fraction).

Written from the rules, not from softrice's kernel: vertices snapped to 1/256 pixel
(round half up), a sample is covered when it lies strictly inside the triangle, or exactly on
an edge that is a *top* edge (horizontal, the third vertex below it, y pointing down) or a
*left* edge (the third vertex to its right). The edge classification here is geometric, so it
does not share the sign conventions of the kernel it checks.
"""

from __future__ import annotations

from fractions import Fraction
from math import floor

SAMPLE_POSITIONS_16 = {
    1: ((0, 0),),
    2: ((4, 4), (-4, -4)),
    4: ((-2, -6), (6, -2), (-6, 2), (2, 6)),
    8: ((1, -3), (-1, 3), (5, 1), (-3, -5), (-5, 5), (-7, -1), (3, 7), (7, -7)),
}


def snap(v: float) -> Fraction:
    return Fraction(floor(Fraction(v) * 256 + Fraction(1, 2)), 256)


def _side(a, b, p) -> Fraction:
    return (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])


def _is_top_or_left(a, b, c) -> bool:
    if a[1] == b[1]:  # horizontal: a top edge when the triangle lies below it
        return c[1] > a[1]
    x_on_edge = a[0] + (c[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
    return c[0] > x_on_edge  # the triangle lies to the right of a left edge


def covers(tri, p) -> bool:
    """tri: three snapped (x, y) Fractions in window space; p: a sample position."""
    a, b, c = tri
    if _side(a, b, c) == 0:
        return False
    for u, v, w in ((a, b, c), (b, c, a), (c, a, b)):
        s_p, s_w = _side(u, v, p), _side(u, v, w)
        if s_p == 0:
            if not _is_top_or_left(u, v, w):
                return False
        elif (s_p > 0) != (s_w > 0):
            return False
    return True


def reference_coverage(window_xy, width: int, height: int, samples: int = 1):
    """Covered (sample, row, col) triples of one triangle given in window coordinates."""
    tri = [(snap(x), snap(y)) for x, y in window_xy]
    # only pixels near the triangle can be covered (samples are within half a pixel)
    xs, ys = [v[0] for v in tri], [v[1] for v in tri]
    cols = range(max(0, floor(min(xs)) - 1), min(width, floor(max(xs)) + 2))
    rows = range(max(0, floor(min(ys)) - 1), min(height, floor(max(ys)) + 2))
    out = set()
    for j, (ox, oy) in enumerate(SAMPLE_POSITIONS_16[samples]):
        for row in rows:
            for col in cols:
                p = (
                    Fraction(2 * col + 1, 2) + Fraction(ox, 16),
                    Fraction(2 * row + 1, 2) + Fraction(oy, 16),
                )
                if covers(tri, p):
                    out.add((j, row, col))
    return out
