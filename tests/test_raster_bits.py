"""The rasterizer's exact output bits, pinned: depth, triangle ids and barycentrics.

The other raster tests check the rules against references; these pin the bits themselves,
so that a change to the kernels (fusing, splitting, serial or parallel loops, SIMD paths)
that should not change the output provably does not. They are regression pins, recorded
from softrice's rasterizer at commit f45ef90, not references: the independent references
of the rules (exact coverage, depths, barycentrics, clipping) are in tests/test_raster.py.
Each pin is checked with 1 and 2 threads. The inputs are
dyadic numbers drawn from NumPy's PCG64 stream (integers, exact in float64 and stable across
NumPy versions), so no BLAS or libm rounding enters them.
"""

from __future__ import annotations

import hashlib

import numba
import numpy as np
import pytest
from soups import triangle_soup

from softrice import parallel, raster
from softrice.raster import coverage_count, rasterize


def digest(*arrays: np.ndarray | None) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(b"none" if a is None else np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


CASES = {  # (seed, triangles, width, height, samples, cull) -> hash of depth, ids, bary
    (1, 301, 97, 61, 1, "none"): "f97a1ac8348df64c",
    (2, 151, 131, 203, 4, "back"): "33d1b1b3fdb7524c",
    (3, 77, 257, 129, 1, "front"): "6f902b146847d8db",
    (4, 509, 333, 71, 2, "none"): "b7c67c6d0e99bd05",
}


def _threads() -> list[int]:
    return [1, 2] if numba.config.NUMBA_NUM_THREADS >= 2 else [1]


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("threads", _threads())
def test_visibility_buffer_bits_are_pinned(case, threads):
    seed, n, w, h, samples, cull = case
    clip, faces = triangle_soup(seed, n)
    r = rasterize(clip, faces, w, h, samples=samples, cull=cull, threads=threads)
    assert r.stats["clipped"] > 0 and r.stats["drawn"] > n // 4  # the case exercises both
    assert digest(r.depth, r.triangle, r.bary) == CASES[case]


DEPTH_ONLY = {  # the same cases: depth alone, ids without barycentrics, coverage counts
    (1, 301, 97, 61, 1, "none"): "d31b61e7486e5508",
    (2, 151, 131, 203, 4, "back"): "25e998132152f539",
    (3, 77, 257, 129, 1, "front"): "d210595680a779e0",
    (4, 509, 333, 71, 2, "none"): "3780cd48f596a282",
}


@pytest.mark.parametrize("case", list(DEPTH_ONLY))
@pytest.mark.parametrize("threads", _threads())
def test_depth_only_ids_only_and_coverage_bits_are_pinned(case, threads):
    seed, n, w, h, samples, cull = case
    clip, faces = triangle_soup(seed, n)
    kw = {"samples": samples, "cull": cull, "threads": threads}
    depth = rasterize(clip, faces, w, h, bary=False, ids=False, **kw)
    ids = rasterize(clip, faces, w, h, bary=False, **kw)
    count = coverage_count(clip, faces, w, h, **kw)
    assert depth.triangle is None and depth.bary is None and ids.bary is None
    got = digest(depth.depth, ids.depth, ids.triangle, count)
    assert got == DEPTH_ONLY[case]


@pytest.mark.parametrize("threads", _threads())
def test_bits_are_pinned_over_many_blocks_of_every_stage(threads, monkeypatch):
    """A soup large enough that every parallel stage runs on all threads, in several blocks
    (vertices and triangles past ``PARALLEL_ITEMS``, 24 tiles of a 331 x 197 target, its
    four rows of tiles each resolved by the thread that draws its last tile), with 2x MSAA;
    every pool thread takes its job before the caller starts (``parallel.START_TOGETHER``).
    Pinned from main at commit 760c2b9 (its prange loops); each thread count must give these
    bits."""
    monkeypatch.setattr(parallel, "START_TOGETHER", True)
    clip, faces = triangle_soup(5, 27001)
    assert min(len(clip), len(faces)) >= raster.PARALLEL_ITEMS
    kw = {"samples": 2, "threads": threads}
    r = rasterize(clip, faces, 331, 197, **kw)
    depth = rasterize(clip, faces, 331, 197, bary=False, ids=False, **kw)
    count = coverage_count(clip, faces, 331, 197, **kw)
    assert r.stats["clipped"] > 0 and r.stats["drawn"] > len(faces) // 2
    assert digest(r.depth, r.triangle, r.bary) == "0b7eb57333d89d18"
    assert digest(count, depth.depth) == "a46895f939ff0bab"
