"""Volumetric obscurance by line sampling (Loos and Sloan, I3D 2010; docs/techniques.md).

The obscurance of a pixel is the fraction of a sphere of radius ``R`` around its surface point
that lies behind the depth buffer. Line sampling estimates it with ``N`` lines parallel to the
view axis through the sphere's projected disk (radius ``r_px`` pixels, ``_common.py``):

* the base pattern ``p_k`` (``disk_samples``) is area-uniform in the unit disk,
  ``|p| = sqrt(u1)``, angle ``2 pi u2`` (the seed's pseudo-code);
* with ``rotate=True`` each pixel takes one of ``PATTERNS`` independent base patterns
  (``sample_patterns``; index ``pattern_index(seed, i, j)``) and turns it by its own angle
  ``theta_ij`` (``rotation_angle``), both hashes of ``(seed, i, j)``: the same pattern
  everywhere would repeat the same error in neighbouring pixels (banding); rotation turns it
  into noise, and the pool of patterns keeps the radii from being the same in every pixel
  too (with rotation alone, one seed's error is shared by all pixels and the image's error
  is not even monotone in ``N``). ``rotate=False`` uses pattern 0 everywhere, unturned;
* sample ``k`` lies at window position ``(j + 0.5, i + 0.5) + r_px Rot(theta_ij) p_k``, reads
  the texel under it (nearest; off-screen samples are dropped) and its depth ``z_s``;
* its line crosses the sphere on the chord ``[d - v_k R, d + v_k R]``,
  ``v_k = sqrt(1 - |p_k|^2)``; the part behind the surface is
  ``f_k = clamp((d + v_k R - z_s) / (2 v_k R), 0, 1)`` (0 for an empty texel);
* the obscurance is the volume-weighted mean ``sum_k v_k f_k / sum_k v_k`` (0.5 when no
  sample is kept): ``normalization="ratio"``, the default and the seed's pseudo-code
  (``sum += v_i SamplePoint(p, depth); vol += v_i; return sum / vol``).

The ratio estimator is biased for small ``N``: with one sample it returns that sample's
``f``, whose mean over an area-uniform point is the disk's *area* mean of ``f``, not the
``v``-weighted integral ``int v f dA / int v dA``; the bias falls like ``1 / N``. In a pit the
rim (small ``v``, ``f`` near 1) then weighs too much and the estimate comes out too high.
``normalization="expected"`` divides by the known expectation of the weight instead,
``E[v] = 2/3`` per kept sample (``EXPECTED_WEIGHT``): ``sum_k v_k f_k / (2/3 N)`` is unbiased
for every ``N`` when the disk lies on the screen (with off-screen samples dropped it divides
by the kept count). It pays in noise: a flat surface, exactly 1/2 for the ratio with any
samples, becomes ``(3/4) mean(v)``, and the ratio's RMSE is lower at every N measured
(``benchmarks/world_obscurance.py``, ``benchmarks/RESULTS.md``), so the ratio stays the
default.

The estimate converges like ``1 / sqrt(N)`` to the integral that
``softrice.reference.exhaustive_obscurance`` computes; lesson 13 shows 1, 10, 100 and 1000
samples, the error maps and the rotation's effect.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from numpy.typing import ArrayLike

from softrice import validation
from softrice.obscurance._common import check_fov, check_radius, check_view_depth, focal_pixels

MAX_SAMPLES = 100_000
PATTERNS = 16  # independent base patterns per seed (rotate=True)
_MASK64 = (1 << 64) - 1
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_CHUNKS = 64  # interleaved row chunks: rows of every part of the image in each thread's share
NORMALIZATIONS = ("ratio", "expected")
EXPECTED_WEIGHT = 2.0 / 3.0  # E[v] = int_disk sqrt(1 - |p|^2) dA / pi for area-uniform p


def disk_samples(n: int, seed: int) -> np.ndarray:
    """(n, 2) float64 points, area-uniform in the unit disk: ``r = sqrt(u1)``, ``a = 2 pi u2``
    with ``(u1, u2)`` drawn pair by pair from ``numpy.random.default_rng(seed)``."""
    u = np.random.default_rng(validation.integer(seed, "seed", 0)).random(
        (validation.integer(n, "n", 1, MAX_SAMPLES), 2)
    )
    r, a = np.sqrt(u[:, 0]), 2.0 * math.pi * u[:, 1]
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


def sample_patterns(n: int, seed: int, count: int = PATTERNS) -> np.ndarray:
    """(count, n, 2) float64: base pattern ``m`` is ``disk_samples(n, seed * PATTERNS + m)``."""
    seed = validation.integer(seed, "seed", 0)
    return np.stack([disk_samples(n, seed * PATTERNS + m) for m in range(count)])


@njit(cache=True)
def _splitmix64(x):
    z = x + _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@njit(cache=True)
def rotation_angle(seed, i, j):
    """The per-pixel angle ``theta_ij`` in [0, 2 pi): splitmix64 of the seed, then of the
    pixel's (row, column) key, its top 53 bits as a fraction of a turn."""
    key = (np.uint64(i) << np.uint64(32)) | np.uint64(j)
    h = _splitmix64(_splitmix64(np.uint64(seed)) ^ key)
    return float(h >> np.uint64(11)) * (2.0 * math.pi / 9007199254740992.0)


@njit(cache=True)
def pattern_index(seed, i, j):
    """The per-pixel base pattern in 0 .. PATTERNS - 1: the pixel's hash hashed once more."""
    key = (np.uint64(i) << np.uint64(32)) | np.uint64(j)
    h = _splitmix64(_splitmix64(_splitmix64(np.uint64(seed)) ^ key))
    return np.int64(h % np.uint64(PATTERNS))


@njit(cache=True)
def _pixel(depth, i, j, d, r_px, big_r, p, v, c, s, expected):
    """Line-sampled obscurance of pixel (i, j) at depth d, pattern turned by (cos, sin):
    sum v f over the kept samples divided by their sum of v (ratio) or by 2/3 per kept
    sample (expected)."""
    height, width = depth.shape
    cx, cy = j + 0.5, i + 0.5
    num = 0.0
    den = 0.0
    kept = 0
    for k in range(p.shape[0]):
        x = cx + r_px * (c * p[k, 0] - s * p[k, 1])
        y = cy + r_px * (s * p[k, 0] + c * p[k, 1])
        # compare as floats first: a huge disk puts x, y beyond the range of an integer
        if not (0.0 <= x < width and 0.0 <= y < height) or v[k] <= 0.0:
            continue
        col, row = math.floor(x), math.floor(y)
        den += v[k]
        kept += 1
        z_s = float(depth[row, col])
        if not math.isnan(z_s):
            half = v[k] * big_r
            num += v[k] * min(max((d + half - z_s) / (2.0 * half), 0.0), 1.0)
    if expected:
        return num / (EXPECTED_WEIGHT * kept) if kept > 0 else 0.5
    return num / den if den > 0.0 else 0.5


@njit(cache=True, parallel=True)
def _kernel(depth, big_r, focal, patterns, seed, rotate, expected, out):
    height, width = depth.shape
    v = np.sqrt(np.maximum(1.0 - patterns[:, :, 0] ** 2 - patterns[:, :, 1] ** 2, 0.0))
    for chunk in prange(_CHUNKS):
        for i in range(chunk, height, _CHUNKS):
            for j in range(width):
                d = float(depth[i, j])
                if math.isnan(d):
                    out[i, j] = np.nan
                    continue
                m = pattern_index(seed, i, j) if rotate else np.int64(0)
                theta = rotation_angle(seed, i, j) if rotate else 0.0
                c, s = math.cos(theta), math.sin(theta)
                r_px = big_r * focal / d
                out[i, j] = _pixel(depth, i, j, d, r_px, big_r, patterns[m], v[m], c, s, expected)


def line_sampling(
    view_depth: ArrayLike,
    radius: float,
    fov_y: float,
    *,
    samples: int = 32,
    seed: int = 0,
    rotate: bool = True,
    normalization: str = "ratio",
) -> np.ndarray:
    """(H, W) float32 line-sampled volumetric obscurance in [0, 1], NaN where empty.

    Parameters
    ----------
    view_depth : array_like
        (H, W) float32/64 view depths (``GBuffer.view_depth``; NaN = empty).
    radius : float
        The sphere's radius in metres.
    fov_y : float
        The camera's vertical field of view in degrees.
    samples : int, optional
        Lines per pixel (1 .. 100000).
    seed : int, optional
        Picks the patterns and the rotations (the same seed gives the same bits, whatever
        the number of threads).
    rotate : bool, optional
        A pattern and a turn of it per pixel (noise) or pattern 0 everywhere (banding).
    normalization : {"ratio", "expected"}, optional
        Divide ``sum v f`` by the kept samples' ``sum v`` (the seed's pseudo-code; biased
        for small N, less noisy) or by their expected weight ``2/3`` each (unbiased); see
        the module docstring.

    Returns
    -------
    numpy.ndarray
        (H, W) float32 obscurance; 0.5 on a flat open surface.

    References
    ----------
    Loos and Sloan, "Volumetric Obscurance", I3D 2010 (line sampling, its ratio estimator).

    Examples
    --------
    >>> d = np.full((9, 11), 2.0)  # a flat wall facing the camera
    >>> float(line_sampling(d, 0.5, 60.0, samples=8)[4, 5])
    0.5
    >>> bool(line_sampling(d, 0.5, 60.0, samples=8, normalization="expected")[4, 5] != 0.5)
    True
    """
    depth = check_view_depth(view_depth)
    # float32 depths stay float32 (half the memory the samples gather from; the kernel
    # widens each one to float64 exactly, so the result is the same)
    stored = np.float32 if depth.dtype == np.float32 else np.float64
    depth = np.ascontiguousarray(depth, dtype=stored)
    big_r = check_radius(radius)
    focal = focal_pixels(depth.shape[0], check_fov(fov_y))
    if not isinstance(rotate, (bool, np.bool_)):
        raise ValueError(f"rotate must be True or False, got {rotate!r}")
    if normalization not in NORMALIZATIONS:
        valid = " or ".join(repr(n) for n in NORMALIZATIONS)
        raise ValueError(f"normalization must be {valid}, got {normalization!r}")
    patterns = sample_patterns(
        validation.integer(samples, "samples", 1, MAX_SAMPLES), seed, PATTERNS if rotate else 1
    )
    out = np.empty(depth.shape, np.float64)
    expected = normalization == "expected"
    _kernel(depth, big_r, focal, patterns, np.uint64(seed & _MASK64), bool(rotate), expected, out)
    return out.astype(np.float32)
