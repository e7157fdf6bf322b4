"""Reductions against brute-force NumPy: pyramids level by level, partition AABBs."""

from __future__ import annotations

import math
import warnings

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from softrice.shadows.reduce import depth_bounds, mean_pyramid, minmax_pyramid, partition_bounds

SHAPES = [(1, 1), (1, 7), (7, 1), (13, 5), (127, 65), (720, 1280)]


def _buffer(shape, seed, dtype=np.float32, holes=0.3):
    """Random depths with random NaN holes and a fully empty 9 x 9 corner (empty blocks)."""
    rng = np.random.default_rng(seed)
    a = rng.uniform(0.1, 100.0, shape).astype(dtype)
    a[rng.random(shape) < holes] = np.nan
    a[:9, :9] = np.nan
    return a


def _blocks(a, b):
    """(h, w, b*b) blocks of side b of a, NaN-padded at the bottom and right."""
    h, w = -(-a.shape[0] // b), -(-a.shape[1] // b)
    padded = np.full((h * b, w * b), np.nan, a.dtype)
    padded[: a.shape[0], : a.shape[1]] = a
    return padded.reshape(h, b, w, b).swapaxes(1, 2).reshape(h, w, b * b)


def _reference(a, b, reduce):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN blocks
        return reduce(_blocks(a, b), axis=-1)


def _assert_levels_match(a, factor):
    levels = minmax_pyramid(a, factor)
    for k, level in enumerate(levels):
        b = factor**k
        np.testing.assert_array_equal(level.min, _reference(a, b, np.nanmin), f"min {k}")
        np.testing.assert_array_equal(level.max, _reference(a, b, np.nanmax), f"max {k}")
        assert level.min.dtype == a.dtype and level.max.dtype == a.dtype
    assert levels[-1].shape == (1, 1)
    return levels


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_minmax_levels_equal_blockwise_nanmin_nanmax(shape, dtype):
    a = _buffer(shape, seed=shape[0] * 7 + shape[1], dtype=dtype)
    levels = _assert_levels_match(a, 2)
    assert len(levels) == math.ceil(math.log2(max(shape))) + 1
    if np.isnan(a).all():
        assert np.isnan(levels[-1].min[0, 0]) and np.isnan(levels[-1].max[0, 0])
    else:
        assert levels[-1].min[0, 0] == np.nanmin(a) and levels[-1].max[0, 0] == np.nanmax(a)


@pytest.mark.parametrize("shape", [(1, 1), (13, 5), (127, 65), (720, 1280)])
def test_factor_4_levels(shape):
    a = _buffer(shape, seed=4)
    levels = _assert_levels_match(a, 4)
    n = max(shape)
    assert len(levels) == 1 + next(k for k in range(20) if 4**k >= n)


@settings(max_examples=40, deadline=None)
@given(
    height=st.integers(1, 40),
    width=st.integers(1, 40),
    factor=st.integers(2, 5),
    holes=st.sampled_from([0.0, 0.5, 0.95, 1.0]),
    seed=st.integers(0, 2**32 - 1),
)
def test_minmax_random_buffers(height, width, factor, holes, seed):
    rng = np.random.default_rng(seed)
    a = rng.normal(0.0, 10.0, (height, width)).astype(np.float32)
    a[rng.random(a.shape) < holes] = np.nan
    _assert_levels_match(a, factor)


def test_all_empty_buffer_stays_nan():
    a = np.full((13, 5), np.nan, np.float32)
    for level in minmax_pyramid(a):
        assert np.isnan(level.min).all() and np.isnan(level.max).all()
    assert all(np.isnan(level).all() for level in mean_pyramid(a))
    z_min, z_max = depth_bounds(a)
    assert math.isnan(z_min) and math.isnan(z_max)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("shape", [(1, 1), (7, 3), (127, 65), (187, 333)])
def test_depth_bounds_is_the_top_of_the_pyramid_and_the_brute_force_extremes(shape, dtype):
    a = _buffer(shape, seed=sum(shape)).astype(dtype)
    valid = [float(x) for x in a.ravel() if not math.isnan(x)]  # the plain Python reference
    top = minmax_pyramid(a)[-1]
    expected = (min(valid), max(valid)) if valid else None
    if expected is None:
        assert all(math.isnan(z) for z in depth_bounds(a))
        return
    assert depth_bounds(a) == expected == (float(top.min[0, 0]), float(top.max[0, 0]))


def test_depth_bounds_and_mask():
    a = _buffer((127, 65), seed=1)
    assert depth_bounds(a) == (float(np.nanmin(a)), float(np.nanmax(a)))
    mask = np.random.default_rng(2).random(a.shape) < 0.5
    masked = np.where(mask, a, np.nan)
    assert depth_bounds(a, mask=mask) == (float(np.nanmin(masked)), float(np.nanmax(masked)))
    for got, want in zip(minmax_pyramid(a, mask=mask), minmax_pyramid(masked), strict=True):
        np.testing.assert_array_equal(got.min, want.min)
        np.testing.assert_array_equal(got.max, want.max)


def test_infinities_are_values_not_holes():
    a = np.array([[np.inf, np.nan, 1.0], [np.nan, np.nan, -np.inf]], np.float64)
    top = minmax_pyramid(a)[-1]
    assert top.min[0, 0] == -np.inf and top.max[0, 0] == np.inf
    level1 = minmax_pyramid(np.array([[np.inf, np.nan]]))[1]
    assert level1.min[0, 0] == np.inf and level1.max[0, 0] == np.inf


def test_input_is_not_modified_and_level0_is_a_copy():
    a = _buffer((13, 5), seed=3)
    before = a.copy()
    levels = minmax_pyramid(a, mask=np.ones(a.shape, bool))
    np.testing.assert_array_equal(a, before)
    assert not np.shares_memory(levels[0].min, a) and not np.shares_memory(levels[0].max, a)
    assert not np.shares_memory(mean_pyramid(a)[0], a)


@pytest.mark.parametrize("shape", [(1, 1), (1, 7), (13, 5), (127, 65), (720, 1280)])
@pytest.mark.parametrize("factor", [2, 3])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_mean_levels_equal_blockwise_nanmean(shape, factor, dtype):
    a = _buffer(shape, seed=5, dtype=dtype)
    levels = mean_pyramid(a, factor)
    assert len(levels) == len(minmax_pyramid(a, factor))
    rtol = 1e-6 if dtype == np.float32 else 1e-12
    for k, level in enumerate(levels):
        want = _reference(a.astype(np.float64), factor**k, np.nanmean)
        assert level.dtype == a.dtype
        np.testing.assert_array_equal(np.isnan(level), np.isnan(want), f"empty {k}")
        np.testing.assert_allclose(level, want, rtol=rtol, err_msg=f"mean {k}")


def test_mean_weights_texels_not_blocks():
    # 3 valid texels in one half, 1 in the other: the mean of the 4, not of the 2 halves
    a = np.array([[1.0, 1.0, 5.0, np.nan], [1.0, np.nan, np.nan, np.nan]])
    assert mean_pyramid(a)[-1][0, 0] == 2.0


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: minmax_pyramid(np.zeros((2, 3, 4), np.float32)), "values"),
        (lambda: minmax_pyramid(np.zeros((0, 3), np.float32)), "values"),
        (lambda: minmax_pyramid(np.zeros((2, 3), np.int32)), "values"),
        (lambda: minmax_pyramid(np.zeros((2, 3), np.float16)), "values"),
        (lambda: minmax_pyramid(np.zeros((2, 3)), factor=1), "factor"),
        (lambda: minmax_pyramid(np.zeros((2, 3)), factor=2.0), "factor"),
        (lambda: minmax_pyramid(np.zeros((2, 3)), mask=np.ones((3, 2), bool)), "mask"),
        (lambda: mean_pyramid(np.zeros((2, 3)), mask=np.ones((2, 3))), "mask"),
        (lambda: depth_bounds(np.zeros(5)), "values"),
        (lambda: partition_bounds(np.zeros((2, 3, 2)), np.zeros((2, 3), np.int8), 1), "points"),
        (lambda: partition_bounds(np.zeros((2, 3, 3)), np.zeros((3, 2), np.int8), 1), "partit"),
        (lambda: partition_bounds(np.zeros((2, 3, 3)), np.zeros((2, 3)), 1), "partition"),
        (lambda: partition_bounds(np.zeros((2, 3, 3)), np.full((2, 3), 2, np.int8), 2), "values"),
        (lambda: partition_bounds(np.zeros((2, 3, 3)), np.full((2, 3), -2, np.int8), 2), "values"),
        (lambda: partition_bounds(np.zeros((2, 3, 3)), np.zeros((2, 3), np.int8), 0), "n_part"),
        (lambda: partition_bounds(np.zeros((2, 3, 3)), np.zeros((2, 3), np.int8), 1, tile=0), "t"),
    ],
)
def test_bad_input_raises_value_error_naming_the_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()


# --- partition bounds ------------------------------------------------------------------------


def _samples(shape, n_partitions, seed, dtype=np.float32):
    """Light-space points (with NaN holes and signed zeros) and a partition map with -1."""
    rng = np.random.default_rng(seed)
    points = rng.normal(0.0, 20.0, shape + (3,)).astype(dtype)
    points[rng.random(shape) < 0.05] = 0.0
    points[rng.random(shape) < 0.05] = -0.0
    partition = rng.integers(-1, n_partitions, shape).astype(np.int8)
    points[partition < 0] = np.nan
    partition[(partition == n_partitions - 1) & (rng.random(shape) < 0.9)] = -1  # a rare one
    points[rng.random(shape) < 0.01, 1] = np.nan  # NaN samples inside partitions are skipped
    return points, partition


def _assert_tight_bounds(points, partition, n_partitions, lo, hi, count):
    valid = (partition >= 0) & ~np.isnan(points).any(axis=-1)
    for k in range(n_partitions):
        s = points[valid & (partition == k)]
        assert count[k] == len(s)
        if len(s) == 0:
            assert np.isnan(lo[k]).all() and np.isnan(hi[k]).all()
            continue
        assert np.all((lo[k] <= s) & (s <= hi[k])), f"partition {k}: a sample lies outside"
        for a in range(3):  # each of the six faces is touched by a sample
            assert np.any(s[:, a] == lo[k, a]) and np.any(s[:, a] == hi[k, a]), (k, a)
        np.testing.assert_array_equal(lo[k], s.min(axis=0))
        np.testing.assert_array_equal(hi[k], s.max(axis=0))


@pytest.mark.parametrize("shape", [(1, 1), (1, 7), (13, 5), (127, 65), (720, 1280)])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_partition_bounds_contain_every_sample_and_are_tight(shape, dtype):
    n_partitions = 5
    points, partition = _samples(shape, n_partitions, seed=shape[1], dtype=dtype)
    partition[partition == 2] = -1  # an empty partition
    lo, hi, count = partition_bounds(points, partition, n_partitions)
    assert lo.shape == hi.shape == (n_partitions, 3) and count.shape == (n_partitions,)
    assert lo.dtype == dtype and hi.dtype == dtype and count.dtype == np.int64
    assert count[2] == 0
    _assert_tight_bounds(points, partition, n_partitions, lo, hi, count)


@settings(max_examples=30, deadline=None)
@given(
    height=st.integers(1, 50),
    width=st.integers(1, 50),
    n_partitions=st.integers(1, 8),
    tile=st.integers(1, 20),
    seed=st.integers(0, 2**32 - 1),
)
def test_partition_bounds_random(height, width, n_partitions, tile, seed):
    points, partition = _samples((height, width), n_partitions, seed)
    lo, hi, count = partition_bounds(points, partition, n_partitions, tile=tile)
    _assert_tight_bounds(points, partition, n_partitions, lo, hi, count)


def test_partition_bounds_accept_other_integer_dtypes():
    points, partition = _samples((13, 5), 3, seed=9)
    want = partition_bounds(points, partition, 3)
    for got, w in zip(partition_bounds(points, partition.astype(np.int64), 3), want, strict=True):
        np.testing.assert_array_equal(got, w)


def _bits(arrays):
    return [a.tobytes() for a in arrays]


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two Numba threads")
def test_results_do_not_depend_on_the_thread_count():
    points, partition = _samples((720, 1280), 4, seed=11)
    rng = np.random.default_rng(13)  # partition 0: ones and rare signed zeros, lo = ±0 by order
    zeros = np.copysign(0.0, rng.uniform(-1.0, 1.0, points.shape)).astype(np.float32)
    points[partition == 0] = np.where(rng.random(points.shape) < 1e-3, zeros, 1.0)[partition == 0]
    depth = _buffer((720, 1280), seed=12)
    depth[:100] = 0.0
    depth[50:100, ::2] = -0.0
    runs = []
    previous = numba.get_num_threads()
    try:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            pyramid = minmax_pyramid(depth)
            runs.append(
                _bits(partition_bounds(points, partition, 4))
                + _bits([level.min for level in pyramid] + [level.max for level in pyramid])
                + _bits(mean_pyramid(depth))
            )
    finally:
        numba.set_num_threads(previous)
    assert runs[0] == runs[1]
