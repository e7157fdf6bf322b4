"""``rasterize(..., out=earlier_result)``: the lent arrays give the very bits of a fresh call."""

from __future__ import annotations

import numpy as np
import pytest
from soups import triangle_soup

from softrice.raster import rasterize


def _same(a, b) -> bool:
    return (a is None and b is None) or np.array_equal(a, b, equal_nan=a.dtype.kind == "f")


# (seed, triangles, width, height, samples, bary, ids): odd sizes, clipped soups, MSAA
CASES = [
    (1, 301, 97, 61, 1, True, True),
    (2, 151, 131, 203, 4, True, True),
    (3, 77, 257, 129, 2, False, True),
    (4, 509, 333, 71, 1, False, False),
]


@pytest.mark.parametrize("case", CASES)
def test_lent_arrays_give_the_bits_of_a_fresh_call(case):
    seed, n, width, height, samples, bary, ids = case
    kw = dict(samples=samples, bary=bary, ids=ids)
    clip, faces = triangle_soup(seed, n)
    other_clip, other_faces = triangle_soup(seed + 10, n // 2)
    out = rasterize(other_clip, other_faces, width, height, **kw)  # stale contents
    fresh = rasterize(clip, faces, width, height, **kw)
    assert not _same(out.depth, fresh.depth)  # the stale contents differ: a test that can fail
    lent = rasterize(clip, faces, width, height, out=out, **kw)
    for name in ("depth", "triangle", "bary"):
        assert _same(getattr(lent, name), getattr(fresh, name)), name
        assert getattr(lent, name) is getattr(out, name), name  # the very arrays lent


def test_unclipped_ids_are_drawn_into_the_lent_array():
    clip = np.array([[-1, -1, 0.5, 1], [1, -1, 0.5, 1], [-1, 1, 0.5, 1]], float)
    faces = np.array([[0, 1, 2]])
    out = rasterize(clip, faces[:0], 5, 3)
    assert (out.triangle == -1).all() and np.isnan(out.bary).all()
    lent = rasterize(clip, faces, 5, 3, out=out)
    # pixel centres in NDC; the hypotenuse x + y = 0 is a right edge: centres on it are out
    x = (np.arange(5) + 0.5) / 5 * 2 - 1
    y = 1 - (np.arange(3)[:, None] + 0.5) / 3 * 2
    assert lent.triangle is out.triangle
    assert np.array_equal(out.triangle == 0, x + y < 0)
    assert np.array_equal(lent.bary, rasterize(clip, faces, 5, 3).bary, equal_nan=True)


@pytest.mark.parametrize(
    "call, message",
    [
        (
            dict(width=8),
            r"out\.depth must be a float32 array of shape \(4, 8\), got float32 \(4, 6\)",
        ),
        (dict(samples=2), r"out\.depth must be a float32 array of shape \(2, 4, 6\)"),
        (dict(bary=True, ids=True), r"out\.triangle must be a int32 array .* got None"),
    ],
)
def test_an_out_of_another_call_is_refused(call, message):
    clip = np.array([[-1, -1, 0, 1], [1, -1, 0, 1], [-1, 1, 0, 1]], float)
    faces = np.array([[0, 1, 2]])
    out = rasterize(clip, faces, 6, 4, bary=False, ids=False)
    kw = dict(width=6, height=4, bary=False, ids=False) | call
    with pytest.raises(ValueError, match=message):
        rasterize(clip, faces, out=out, **kw)
    with pytest.raises(ValueError, match="out must be a RasterResult or None, got dict"):
        rasterize(clip, faces, 6, 4, out={})
