"""Test inputs shared by the rasterizer's tests: seeded triangle soups.

The numbers are dyadic, drawn from NumPy's PCG64 stream (integers, exact in float64 and
stable across NumPy versions), so no BLAS or libm rounding enters them.
"""

from __future__ import annotations

import numpy as np


def triangle_soup(seed: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """n triangles of sizes from a fraction of a pixel to wider than the target, some
    crossing the near plane or behind the eye, duplicated so that equal depths tie."""
    rng = np.random.default_rng(seed)
    centre = rng.integers(-1300, 1300, (n, 1, 2)) / 1024.0  # NDC, a bit beyond the screen
    size = 2.0 ** rng.integers(-9, 1, (n, 1, 1))  # NDC half-widths 1/512 .. 1
    xy = centre + size * rng.integers(-1024, 1025, (n, 3, 2)) / 1024.0
    z = rng.integers(-1100, 1100, (n, 3, 1)) / 1024.0
    w = rng.integers(256, 2048, (n, 3, 1)) / 1024.0
    w[:8, 0] = -w[:8, 0]  # one corner behind the eye: clipped by w > 0 and the near plane
    clip = np.concatenate([xy * w, z * w, w], axis=2).reshape(-1, 4)
    faces = np.arange(3 * n, dtype=np.int32).reshape(n, 3)
    clip = np.vstack([clip, clip[: 3 * (n // 4)]])  # a quarter drawn twice: ties
    faces = np.vstack([faces, faces[: n // 4] + 3 * n])
    return clip, faces
