"""Reductions over the camera's samples: min/max and mean pyramids, per-partition bounds.

Sample Distribution Shadow Maps (Lauritzen, Salvi and Lefohn, "Sample Distribution Shadow
Maps", I3D 2011; docs/techniques.md) fit the shadow cascades to the samples the camera really
sees, found by two parallel reductions over the G-buffer:

1. **Depth bounds.** A min/max reduction of the view-depth buffer gives the tight range
   ``[z_min, z_max]`` of the visible samples, which replaces the camera's near and far
   planes before the depth range is split into partitions (``splits.py``). A GPU does it as a
   compute-shader pyramid: each level takes the min and the max of ``factor x factor`` blocks
   of the level below, until one texel is left. ``minmax_pyramid`` keeps every level, so a
   lesson can show them one after another (the talk's "Reduction 1-4").
2. **Partition bounds.** Once every sample has a partition, the light-space AABB of each
   partition's samples gives a shadow-map frustum that is tight around the geometry (the
   paper's "tight partition frusta"). ``partition_bounds`` computes it as a reduction: each
   tile of the screen reduces its samples to one partial AABB per partition (a GPU's work
   group per tile), and the partial AABBs are then combined in tile order.

Empty pixels (no geometry; NaN in the G-buffer) take part in no reduction. A block or a
partition without a sample is empty: NaN in the result. Minimum and maximum select one of the
inputs, so the bounds are exact (bit-equal to ``np.nanmin`` / ``np.nanmax``); the tile grid
and the combination order do not depend on the number of threads, so neither do the results.

``mean_pyramid`` is the third pyramid of the design: texel ``(i, j)`` of level ``k`` is the
mean of the valid level-0 texels in its ``factor**k`` footprint (what area sampling in
``obscurance/`` reads from depth mipmaps).

Lesson 06 (``lessons/06_sdsm_reduction.py``) builds level 1 by hand and shows the minimum and
maximum of levels 1-4 (the talk's "Reduction 1-4"), then the partition bounds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from softrice import validation

__all__ = ["MinMaxLevel", "depth_bounds", "mean_pyramid", "minmax_pyramid", "partition_bounds"]

_FLOATS = (np.float32, np.float64)


@dataclass(frozen=True)
class MinMaxLevel:
    """One level of a min/max pyramid: (h, w) arrays, NaN where the block has no sample.

    ``min[i, j]`` and ``max[i, j]`` are the smallest and largest valid level-0 values in the
    footprint of texel ``(i, j)``: rows ``i f**k ... (i + 1) f**k - 1`` and the same for the
    columns, clipped to the image (``f`` the factor, ``k`` the level).

    Attributes
    ----------
    min, max : numpy.ndarray
        (h, w) arrays of the level, in the input's dtype.

    Examples
    --------
    >>> MinMaxLevel(np.zeros((2, 3)), np.ones((2, 3))).shape
    (2, 3)
    """

    min: np.ndarray
    max: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        """(h, w): the level's size in texels."""
        return self.min.shape


# --- input checks ----------------------------------------------------------------------------


def _level0(values, mask, name: str = "values") -> np.ndarray:
    """A contiguous copy of ``values`` (2-D float) with NaN where ``mask`` is False."""
    a = np.asarray(values)
    if a.ndim != 2 or a.size == 0:
        raise ValueError(f"{name} must be a non-empty 2-D (H, W) array, got shape {a.shape}")
    validation.float_dtype(a, name)
    a = np.array(a, order="C", copy=True)
    if mask is not None:
        m = np.asarray(mask)
        if m.dtype != np.bool_ or m.shape != a.shape:
            raise ValueError(
                f"mask must be a bool array of shape {a.shape} (True = sample), "
                f"got {m.dtype} {m.shape}"
            )
        a[~m] = np.nan
    return a


def _reduced(n: int, factor: int) -> int:
    """Texels of the next level: the last, partial block is reduced too."""
    return -(-n // factor)


# --- min/max pyramid -------------------------------------------------------------------------


@njit(cache=True, parallel=True)
def _minmax_level(src_min, src_max, factor, dst_min, dst_max):
    height, width = src_min.shape
    for i in prange(dst_min.shape[0]):
        r0, r1 = i * factor, min((i + 1) * factor, height)
        for j in range(dst_min.shape[1]):
            c0, c1 = j * factor, min((j + 1) * factor, width)
            lo, hi, found = np.inf, -np.inf, False
            for r in range(r0, r1):
                for c in range(c0, c1):
                    a = src_min[r, c]
                    if np.isnan(a):  # empty: then src_max is NaN too
                        continue
                    found = True
                    lo = min(lo, a)
                    hi = max(hi, src_max[r, c])
            dst_min[i, j] = lo if found else np.nan
            dst_max[i, j] = hi if found else np.nan


def minmax_pyramid(values, factor: int = 2, *, mask=None) -> list[MinMaxLevel]:
    """Min/max pyramid of a 2-D buffer, every level kept, empty texels ignored.

    ``values``: (H, W) float32 or float64, NaN where empty (for example
    ``GBuffer.view_depth``); ``mask``: optional (H, W) bool, False marks more empty pixels.
    Level 0 is a copy of the input (min and max equal); level ``k + 1`` holds the min and the
    max of the ``factor x factor`` blocks of level ``k`` (sizes rounded up, so odd sizes lose
    nothing), down to 1 x 1. A block without a valid texel is NaN. For factor 2 there are
    ``ceil(log2(max(H, W))) + 1`` levels. The dtype is kept.

    Parameters
    ----------
    values : array_like
        (H, W) float32 or float64 buffer, NaN where empty.
    factor : int, optional
        Texels per block side, ``>= 2``.
    mask : array_like or None, optional
        (H, W) bool, True where a pixel holds a sample.

    Returns
    -------
    list of MinMaxLevel
        Level 0 (H, W) to the last level (1, 1).

    References
    ----------
    .. [1] A. Lauritzen, M. Salvi and A. Lefohn, "Sample distribution shadow maps", I3D 2011
       (the depth-bounds reduction). https://doi.org/10.1145/1944745.1944761

    Examples
    --------
    A 2 x 3 buffer with a hole: the 2 x 2 blocks of level 1 ignore the NaN, and the last,
    partial block (one column) is reduced too.

    >>> levels = minmax_pyramid(np.array([[1.0, 2.0, 3.0], [4.0, np.nan, 6.0]]))
    >>> [level.shape for level in levels]
    [(2, 3), (1, 2), (1, 1)]
    >>> levels[1].min.tolist(), levels[1].max.tolist()
    ([[1.0, 3.0]], [[4.0, 6.0]])
    """
    factor = validation.integer(factor, "factor", 2)
    a = _level0(values, mask)
    levels = [MinMaxLevel(a, a.copy())]
    while levels[-1].shape != (1, 1):
        below = levels[-1]
        h, w = below.shape
        shape = (_reduced(h, factor), _reduced(w, factor))
        lo, hi = np.empty(shape, a.dtype), np.empty(shape, a.dtype)
        _minmax_level(below.min, below.max, factor, lo, hi)
        levels.append(MinMaxLevel(lo, hi))
    return levels


def depth_bounds(view_depth, *, mask=None) -> tuple[float, float]:
    """``(z_min, z_max)`` of the visible samples: the top of the min/max pyramid.

    Minimum and maximum are exact and order-free, so the top equals one NaN-ignoring
    reduction of the whole buffer, which is what the frame computes (the pyramid's levels
    are for looking at: :func:`minmax_pyramid`).

    ``view_depth``: (H, W) float, NaN where empty (``GBuffer.view_depth``). When no pixel
    holds a sample the result is ``(nan, nan)``; the caller chooses a fallback (for example
    the camera's near and far planes), test with ``math.isnan(z_min)``.

    Parameters
    ----------
    view_depth : array_like
        (H, W) float32 or float64 view depths, NaN where empty.
    mask : array_like or None, optional
        As in :func:`minmax_pyramid`.

    Returns
    -------
    tuple of float
        ``(z_min, z_max)``.

    References
    ----------
    .. [1] A. Lauritzen, M. Salvi and A. Lefohn, "Sample distribution shadow maps", I3D 2011
       (the tight depth range of the visible samples). https://doi.org/10.1145/1944745.1944761

    Examples
    --------
    >>> depth_bounds(np.array([[1.0, 2.0, 3.0], [4.0, np.nan, 6.0]]))
    (1.0, 6.0)
    """
    a = _level0(view_depth, mask)
    if np.isnan(a).all():
        return float("nan"), float("nan")
    # min and max pick one of their inputs, so the pyramid's top is the NaN-ignoring min
    # and max of the whole buffer, whatever the order: NumPy's one pass gives it directly
    return float(np.nanmin(a)), float(np.nanmax(a))


# --- mean pyramid ----------------------------------------------------------------------------


@njit(cache=True, parallel=True)
def _sum_level(src_sum, src_count, factor, dst_sum, dst_count):
    height, width = src_sum.shape
    for i in prange(dst_sum.shape[0]):
        r0, r1 = i * factor, min((i + 1) * factor, height)
        for j in range(dst_sum.shape[1]):
            c0, c1 = j * factor, min((j + 1) * factor, width)
            s, n = 0.0, 0
            for r in range(r0, r1):
                for c in range(c0, c1):
                    s += src_sum[r, c]
                    n += src_count[r, c]
            dst_sum[i, j] = s
            dst_count[i, j] = n


def mean_pyramid(values, factor: int = 2, *, mask=None) -> list[np.ndarray]:
    """Mean pyramid of a 2-D buffer, every level kept, empty texels ignored.

    Same input, sizes and levels as ``minmax_pyramid``. Texel ``(i, j)`` of level ``k`` is
    the mean of the valid level-0 texels in its footprint (sums and counts are reduced in
    float64, so holes and partial border blocks do not bias it), NaN when there is none.

    Parameters
    ----------
    values, factor, mask
        As in :func:`minmax_pyramid`.

    Returns
    -------
    list of numpy.ndarray
        Level 0 (H, W) to the last level (1, 1), in the input's dtype.

    Examples
    --------
    The first block's mean is ``(1 + 2 + 4) / 3`` (the hole does not count), the top is the
    mean of the five valid texels, 3.2:

    >>> levels = mean_pyramid(np.array([[1.0, 2.0, 3.0], [4.0, np.nan, 6.0]]))
    >>> levels[1].round(4).tolist(), levels[2].tolist()
    ([[2.3333, 4.5]], [[3.2]])
    """
    factor = validation.integer(factor, "factor", 2)
    a = _level0(values, mask)
    valid = ~np.isnan(a)
    total, count = np.where(valid, a, 0.0).astype(np.float64), valid.astype(np.int64)
    levels = [a]
    while levels[-1].shape != (1, 1):
        h, w = total.shape
        shape = (_reduced(h, factor), _reduced(w, factor))
        next_total, next_count = np.empty(shape, np.float64), np.empty(shape, np.int64)
        _sum_level(total, count, factor, next_total, next_count)
        total, count = next_total, next_count
        with np.errstate(invalid="ignore", divide="ignore"):
            levels.append(np.where(count > 0, total / count, np.nan).astype(a.dtype))
    return levels


# --- per-partition light-space bounds --------------------------------------------------------


@njit(cache=True)
def _tiled_bounds(points, partition, tile, tile_lo, tile_hi, tile_count, lo, hi, count):
    """Partial AABBs per tile (T, P, 3), then combined in tile order into (P, 3).

    A GPU runs one work group per tile and combines their results afterwards; here the
    tiles run one after another (a parallel loop did not pay for its compile time). Min
    and max are exact, so neither the tile size nor the order changes the result."""
    height, width = partition.shape
    tiles_x = (width + tile - 1) // tile
    tile_lo[:] = np.inf
    tile_hi[:] = -np.inf
    tile_count[:] = 0
    for t in range(tile_lo.shape[0]):
        r0, c0 = (t // tiles_x) * tile, (t % tiles_x) * tile
        for r in range(r0, min(r0 + tile, height)):
            for c in range(c0, min(c0 + tile, width)):
                k = partition[r, c]
                if k < 0:
                    continue
                x, y, z = points[r, c, 0], points[r, c, 1], points[r, c, 2]
                if np.isnan(x) or np.isnan(y) or np.isnan(z):
                    continue
                tile_count[t, k] += 1
                tile_lo[t, k, 0] = min(tile_lo[t, k, 0], x)
                tile_lo[t, k, 1] = min(tile_lo[t, k, 1], y)
                tile_lo[t, k, 2] = min(tile_lo[t, k, 2], z)
                tile_hi[t, k, 0] = max(tile_hi[t, k, 0], x)
                tile_hi[t, k, 1] = max(tile_hi[t, k, 1], y)
                tile_hi[t, k, 2] = max(tile_hi[t, k, 2], z)
    for k in range(lo.shape[0]):  # the combination, in tile order
        count[k] = 0
        lo[k] = np.inf
        hi[k] = -np.inf
        for t in range(tile_lo.shape[0]):
            if tile_count[t, k] == 0:
                continue
            count[k] += tile_count[t, k]
            for a in range(3):
                lo[k, a] = min(lo[k, a], tile_lo[t, k, a])
                hi[k, a] = max(hi[k, a], tile_hi[t, k, a])
        if count[k] == 0:
            lo[k] = np.nan
            hi[k] = np.nan


def _check_partition(partition, shape: tuple[int, int], n_partitions) -> np.ndarray:
    validation.integer(n_partitions, "n_partitions", 1)
    k = np.ascontiguousarray(partition)
    if k.shape != shape or not np.issubdtype(k.dtype, np.integer):
        raise ValueError(
            f"partition must be an integer (H, W) = {shape} array (-1 = no sample), "
            f"got {k.dtype} {k.shape}"
        )
    if k.min() < -1 or k.max() >= n_partitions:
        raise ValueError(
            f"partition values must lie in -1 .. {n_partitions - 1} (n_partitions - 1), "
            f"got {k.min()} .. {k.max()}"
        )
    return k


def partition_bounds(
    points_light, partition, n_partitions: int, *, tile: int = 64
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Light-space AABB of each partition's samples, by a tiled reduction.

    ``points_light``: (H, W, 3) float32 or float64 sample positions in light space, NaN where
    empty; ``partition``: (H, W) integer (int8 in the pipeline), the partition of each sample,
    -1 for none; ``n_partitions``: P. Pixels with partition -1 or a NaN coordinate are skipped.
    Returns ``lo`` and ``hi`` (P, 3) in the dtype of the points, the exact min and max of the
    samples of each partition, and ``count`` (P,) int64, the number of samples. A partition
    without samples has NaN bounds and count 0. ``tile``: side of the square screen tiles
    (each reduced to partial AABBs first; changes the speed, not the result).

    Parameters
    ----------
    points_light : array_like
        (H, W, 3) float32 or float64 light-space positions, NaN where empty.
    partition : array_like
        (H, W) integer partition per pixel, -1 for none.
    n_partitions : int
        The number of partitions P, ``>= 1``.
    tile : int, optional
        Side of the screen tiles in pixels, ``>= 1``.

    Returns
    -------
    lo, hi : numpy.ndarray
        (P, 3) corners of each partition's AABB (NaN when empty).
    count : numpy.ndarray
        (P,) int64 samples per partition.

    References
    ----------
    .. [1] A. Lauritzen, M. Salvi and A. Lefohn, "Sample distribution shadow maps", I3D 2011
       (tight partition frusta from the samples' light-space bounds).
       https://doi.org/10.1145/1944745.1944761

    Examples
    --------
    Three samples, two in partition 0, one in partition 1, none in partition 2:

    >>> points = np.array([[[0.0, 0.0, 0.0], [1.0, 2.0, 3.0], [5.0, 5.0, 5.0]]])
    >>> lo, hi, count = partition_bounds(points, np.array([[0, 0, 1]]), 3)
    >>> lo.tolist()
    [[0.0, 0.0, 0.0], [5.0, 5.0, 5.0], [nan, nan, nan]]
    >>> hi[0].tolist(), count.tolist()
    ([1.0, 2.0, 3.0], [2, 1, 0])
    """
    p = np.ascontiguousarray(points_light)
    if p.ndim != 3 or p.shape[2] != 3 or p.size == 0:
        raise ValueError(f"points_light must be a non-empty (H, W, 3) array, got {p.shape}")
    validation.float_dtype(p, "points_light")
    k = _check_partition(partition, p.shape[:2], n_partitions)
    tile = validation.integer(tile, "tile", 1)
    height, width = k.shape
    n_tiles = _reduced(height, tile) * _reduced(width, tile)
    tile_lo = np.empty((n_tiles, n_partitions, 3), p.dtype)
    tile_hi = np.empty_like(tile_lo)
    tile_count = np.empty((n_tiles, n_partitions), np.int64)
    lo, hi = np.empty((n_partitions, 3), p.dtype), np.empty((n_partitions, 3), p.dtype)
    count = np.empty(n_partitions, np.int64)
    _tiled_bounds(p, k, int(tile), tile_lo, tile_hi, tile_count, lo, hi, count)
    return lo, hi, count
