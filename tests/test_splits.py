"""Tests of softrice.shadows.splits: PSSM (uniform, log, practical) and SDSM split schemes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from softrice.shadows.splits import (
    MAX_CASCADES,
    MAX_ITERATIONS,
    kmeans_cost,
    log_splits,
    partition_index,
    practical_splits,
    sdsm_adaptive_splits,
    sdsm_kmeans_splits,
    sdsm_log_splits,
    uniform_splits,
)

PSSM = [uniform_splits, log_splits, practical_splits, sdsm_log_splits]


def ulps_above(x: float, k: int) -> float:
    for _ in range(k):
        x = float(np.nextafter(x, np.inf))
    return x


def assert_valid_splits(c: np.ndarray, near: float, far: float, m: int) -> None:
    assert c.dtype == np.float64 and c.shape == (m + 1,)
    assert np.all(np.isfinite(c))
    assert np.all(np.diff(c) > 0.0)
    assert c[0] == near and c[-1] == far  # exact endpoints


# ---------------------------------------------------------------------------------------------
# known values


def test_practical_known_values_by_hand():
    # n=1, f=100, m=2, lam=0.5: C_1 = 0.5 * 10 + 0.5 * 50.5 = 30.25
    np.testing.assert_allclose(practical_splits(1.0, 100.0, 2, 0.5), [1.0, 30.25, 100.0])
    # n=1, f=16, m=4: log 1 2 4 8 16, uniform 1 4.75 8.5 12.25 16
    np.testing.assert_allclose(
        practical_splits(1.0, 16.0, 4, 0.5), [1.0, 3.375, 6.25, 10.125, 16.0], rtol=1e-15
    )
    # lam = 0.25: C_1 = 0.25 * 2 + 0.75 * 4.75
    assert practical_splits(1.0, 16.0, 4, 0.25)[1] == pytest.approx(4.0625, rel=1e-15)


def test_uniform_and_log_known_values():
    np.testing.assert_array_equal(uniform_splits(1.0, 5.0, 4), [1.0, 2.0, 3.0, 4.0, 5.0])
    np.testing.assert_allclose(log_splits(1.0, 1e4, 4), [1.0, 10.0, 100.0, 1e3, 1e4], rtol=1e-14)
    np.testing.assert_allclose(sdsm_log_splits(2.0, 32.0, 4), [2, 4, 8, 16, 32], rtol=1e-15)
    np.testing.assert_array_equal(log_splits(0.5, 8.0, 1), [0.5, 8.0])


def test_practical_endpoints_of_lam_are_exactly_the_pure_schemes():
    for near, far, m in [(0.1, 100.0, 4), (1e-4, 1e7, 8), (3.0, 7.0, 16)]:
        np.testing.assert_array_equal(
            practical_splits(near, far, m, 0.0), uniform_splits(near, far, m)
        )
        np.testing.assert_array_equal(practical_splits(near, far, m, 1.0), log_splits(near, far, m))


# ---------------------------------------------------------------------------------------------
# extremes and monotonicity


@pytest.mark.parametrize("scheme", PSSM, ids=lambda f: f.__name__)
@pytest.mark.parametrize("far", [1e3, 1e5, 1e7])
@pytest.mark.parametrize("m", range(1, 9))
def test_extremes_are_finite_and_strictly_increasing(scheme, far, m):
    assert_valid_splits(scheme(1e-4, far, m), 1e-4, far, m)


@pytest.mark.parametrize("scheme", PSSM, ids=lambda f: f.__name__)
def test_sixteen_cascades_and_huge_ratios(scheme):
    for near, far in [(1e-4, 1e7), (1e-300, 1e300), (1.0, 1.0 + 1e-12)]:
        assert_valid_splits(scheme(near, far, MAX_CASCADES), near, far, MAX_CASCADES)


def test_log_splits_keep_a_constant_ratio_at_extremes():
    c = log_splits(1e-4, 1e7, 8)
    np.testing.assert_allclose(c[1:] / c[:-1], 1e11 ** (1 / 8), rtol=1e-13)
    c = log_splits(1e-300, 1e300, 16)  # far / near overflows float64: computed in log space
    np.testing.assert_allclose(np.log10(c), np.linspace(-300.0, 300.0, 17), rtol=1e-13)


def test_a_range_a_few_floats_wide_is_nudged_apart_or_refused():
    far = ulps_above(1.0, 8)
    for scheme in PSSM:
        c = scheme(1.0, far, 8)
        assert_valid_splits(c, 1.0, far, 8)
        np.testing.assert_array_equal(c, [ulps_above(1.0, k) for k in range(9)])
    # across a binade (float spacing doubles at 1.0) rounding makes neighbours collide
    eps = 2.0**-53
    near, far = 1.0 - 4 * eps, 1.0 + 8 * eps
    every_float = [near, *(ulps_above(near, k) for k in range(1, 8)), far]
    for scheme in PSSM:
        np.testing.assert_array_equal(scheme(near, far, 8), every_float)
    with pytest.raises(ValueError, match="too small to hold 8 cascades"):
        uniform_splits(1.0, ulps_above(1.0, 7), 8)


@settings(max_examples=200, deadline=None)
@given(
    near=st.floats(1e-6, 1e3),
    ratio_exp=st.floats(1e-6, 9.0),
    m=st.integers(1, MAX_CASCADES),
    lam=st.floats(0.0, 1.0),
    lam2=st.floats(0.0, 1.0),
)
def test_practical_lies_between_log_and_uniform(near, ratio_exp, m, lam, lam2):
    far = near * 10.0**ratio_exp
    if far <= near:
        return
    c, lo, hi = (
        practical_splits(near, far, m, lam),
        log_splits(near, far, m),
        uniform_splits(near, far, m),
    )
    assert_valid_splits(c, near, far, m)
    tol = 1e-12 * far
    assert np.all(lo <= c + tol) and np.all(c <= hi + tol)  # log <= uniform (convexity)
    # more lam means smaller interior splits
    a, b = sorted((lam, lam2))
    assert np.all(practical_splits(near, far, m, b) <= practical_splits(near, far, m, a) + tol)


# ---------------------------------------------------------------------------------------------
# bad input


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((0.0, 10.0, 4), "near"),
        ((-1.0, 10.0, 4), "near"),
        ((math.nan, 10.0, 4), "near"),
        ((math.inf, 10.0, 4), "near"),
        ((1.0, 1.0, 4), "far"),
        ((1.0, 0.5, 4), "far"),
        ((1.0, math.nan, 4), "far"),
        ((1.0, math.inf, 4), "far"),
        ((1.0, 10.0, 0), "m"),
        ((1.0, 10.0, MAX_CASCADES + 1), "m"),
        ((1.0, 10.0, 2.5), "m"),
        ((1.0, 10.0, True), "m"),
        (("1", 10.0, 4), "near"),
    ],
)
def test_bad_input_names_the_argument(args, match):
    for scheme in (uniform_splits, log_splits, practical_splits):
        with pytest.raises(ValueError, match=match):
            scheme(*args)


@pytest.mark.parametrize("lam", [-0.1, 1.1, math.nan, math.inf])
def test_practical_rejects_lam_outside_unit_interval(lam):
    with pytest.raises(ValueError, match="lam"):
        practical_splits(1.0, 10.0, 4, lam)


def test_sdsm_log_names_z_min_and_z_max():
    with pytest.raises(ValueError, match="z_min"):
        sdsm_log_splits(0.0, 10.0, 4)
    with pytest.raises(ValueError, match="z_max"):
        sdsm_log_splits(5.0, 5.0, 4)
    assert sdsm_log_splits(np.float32(1.0), np.float64(4.0), np.int64(2))[1] == pytest.approx(2.0)


# ---------------------------------------------------------------------------------------------
# SDSM adaptive


def gap_samples(rng: np.random.Generator) -> np.ndarray:
    """View depths in [1, 2] and [500, 1000] only, as a float32 buffer with empty pixels."""
    z = np.concatenate([rng.uniform(1.0, 2.0, 30_000), rng.uniform(500.0, 1000.0, 10_000)])
    z = rng.permutation(z).astype(np.float32)
    z[::9] = np.nan
    return z.reshape(200, 200)


def assert_counts_match(result, depths) -> None:
    idx = partition_index(depths, result.splits)
    k = result.cascades
    assert np.all(result.counts > 0)
    np.testing.assert_array_equal(np.bincount(idx[idx >= 0], minlength=k), result.counts)
    valid = np.isfinite(depths) & (depths > 0)
    assert np.all(idx[valid] >= 0) and np.all(idx[~valid] == -1)


@pytest.mark.parametrize("balance", ["depth", "samples"])
@pytest.mark.parametrize("m", [1, 2, 4, 8])
def test_adaptive_puts_no_cascade_into_an_empty_gap(balance, m):
    depths = gap_samples(np.random.default_rng(0))
    result = sdsm_adaptive_splits(depths, m, balance=balance)
    s = result.splits
    assert result.cascades == m and np.all(np.diff(s) > 0.0)
    for a, b in zip(s[:-1], s[1:], strict=True):
        assert not (a > 2.0 and b < 500.0)  # no interval lies inside the gap (2, 500)
    # every split but the last is a sample: cascades start at their own nearest sample
    assert set(s[:-1].tolist()) <= set(depths[np.isfinite(depths)].astype(np.float64).tolist())
    assert s[0] == np.nanmin(depths) and s[-1] == np.nanmax(depths)
    assert_counts_match(result, depths)
    if m >= 2 and balance == "depth":  # both clusters get cascades
        assert np.any(s[:-1] >= 500.0)


def test_adaptive_depth_balance_shares_occupied_log_depth():
    # both clusters span a log-depth ratio of 2, so with 4 cascades each gets two
    depths = gap_samples(np.random.default_rng(1))
    s = sdsm_adaptive_splits(depths, 4).splits
    assert np.sum(s[:-1] < 2.0) == 2 and np.sum(s[:-1] >= 500.0) == 2


def test_adaptive_samples_balance_shares_samples():
    depths = gap_samples(np.random.default_rng(2))
    result = sdsm_adaptive_splits(depths, 4, bins=1024, balance="samples")
    share = result.counts / result.counts.sum()
    np.testing.assert_allclose(share, 0.25, atol=0.01)


@pytest.mark.parametrize("balance", ["depth", "samples"])
def test_adaptive_on_uniform_log_depth_matches_log_splits(balance):
    rng = np.random.default_rng(4)
    z = np.exp(rng.uniform(math.log(0.1), math.log(1000.0), 100_000))
    bins = 256
    for m in (1, 2, 4, 8):
        adaptive = sdsm_adaptive_splits(z, m, bins, balance=balance).splits
        reference = sdsm_log_splits(z.min(), z.max(), m)
        assert adaptive.shape == reference.shape
        bin_width = math.log(z.max() / z.min()) / bins
        np.testing.assert_allclose(np.log(adaptive), np.log(reference), atol=1.5 * bin_width)


def test_fewer_populated_bins_than_cascades_gives_fewer_cascades():
    depths = np.repeat([2.0, 5.0, 40.0], [100, 7, 30])
    result = sdsm_adaptive_splits(depths, 8)
    np.testing.assert_array_equal(result.splits[:-1], [2.0, 5.0, 40.0])
    assert result.splits[-1] == np.nextafter(40.0, np.inf)  # last cascade of one depth
    np.testing.assert_array_equal(result.counts, [100, 7, 30])
    assert_counts_match(result, depths)


def test_samples_balance_merges_quantiles_that_share_a_bin():
    rng = np.random.default_rng(6)
    depths = np.concatenate([np.full(9_000, 10.0), rng.uniform(1.0, 100.0, 1_000)])
    result = sdsm_adaptive_splits(depths, 8, balance="samples")
    # every quantile from 1/8 to 7/8 lies on the wall: two cascades, the second from its bin
    assert result.cascades == 2
    assert result.splits[1] <= 10.0 < result.splits[2]
    assert_counts_match(result, depths)
    # the depth balance is not fooled by the wall: all eight cascades, log-spaced
    assert sdsm_adaptive_splits(depths, 8).cascades == 8


def test_depths_whose_logs_coincide_make_one_cascade():
    z = np.array([1e300, np.nextafter(1e300, np.inf)])
    assert np.log(z[0]) == np.log(z[1])
    result = sdsm_adaptive_splits(z, 4)
    np.testing.assert_array_equal(result.splits, z)
    assert_counts_match(result, z)


def test_single_depth_is_one_cascade():
    result = sdsm_adaptive_splits(np.array([[3.0, np.nan], [3.0, -1.0]]), 4)
    np.testing.assert_array_equal(result.splits, [3.0, np.nextafter(3.0, np.inf)])
    np.testing.assert_array_equal(result.counts, [2])
    assert result.cascades == 1


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    m=st.integers(1, MAX_CASCADES),
    bins=st.integers(1, 512),
    clusters=st.integers(1, 5),
    balance=st.sampled_from(["depth", "samples"]),
)
def test_adaptive_invariants_on_random_clusters(seed, m, bins, clusters, balance):
    rng = np.random.default_rng(seed)
    centres = np.exp(rng.uniform(math.log(1e-4), math.log(1e7), clusters))
    widths = rng.uniform(0.0, 0.5, clusters)
    sizes = rng.integers(1, 400, clusters)
    z = np.concatenate(
        [c * np.exp(rng.uniform(-w, w, n)) for c, w, n in zip(centres, widths, sizes, strict=True)]
    )
    result = sdsm_adaptive_splits(z, m, bins, balance=balance)
    assert 1 <= result.cascades <= m
    assert np.all(np.isfinite(result.splits)) and np.all(np.diff(result.splits) > 0.0)
    assert result.splits[0] == z.min() and result.splits[-1] >= z.max()
    assert result.counts.sum() == z.size
    assert_counts_match(result, z)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"sample_depths": [np.nan, -1.0, 0.0]}, "no finite, positive"),
        ({"sample_depths": []}, "no finite, positive"),
        ({"sample_depths": [1.0, 2.0], "m": 0}, "m"),
        ({"sample_depths": [1.0, 2.0], "m": 17}, "m"),
        ({"sample_depths": [1.0, 2.0], "bins": 0}, "bins"),
        ({"sample_depths": [1.0, 2.0], "bins": 2.0}, "bins"),
        ({"sample_depths": [1.0, 2.0], "balance": "kmeans"}, "balance"),
        ({"sample_depths": "deep"}, "sample_depths"),
    ],
)
def test_adaptive_rejects_bad_input(kwargs, match):
    kwargs = {"m": 4} | kwargs
    with pytest.raises(ValueError, match=match):
        sdsm_adaptive_splits(**kwargs)


# ---------------------------------------------------------------------------------------------
# partition_index


def test_partition_index_known_values():
    splits = [1.0, 2.0, 4.0, 8.0]
    d = np.array([[1.0, 1.999, 2.0, 7.99], [8.0, 8.001, 0.5, np.nan], [np.inf, -np.inf, 4.0, 3.0]])
    idx = partition_index(d.astype(np.float32), splits)
    assert idx.dtype == np.int8 and idx.shape == d.shape
    np.testing.assert_array_equal(idx, [[0, 0, 1, 2], [2, -1, -1, -1], [-1, -1, 2, 1]])


@settings(max_examples=100, deadline=None)
@given(
    m=st.integers(1, MAX_CASCADES),
    lam=st.floats(0.0, 1.0),
    t=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=50),
)
def test_partition_index_agrees_with_the_intervals(m, lam, t):
    splits = practical_splits(0.1, 500.0, m, lam)
    d = 0.1 + np.array(t) * (500.0 - 0.1)
    idx = partition_index(d, splits).astype(np.int64)
    assert np.all((idx >= 0) & (idx < m))
    assert np.all(splits[idx] <= d)
    upper = splits[idx + 1]
    assert np.all((d < upper) | ((idx == m - 1) & (d == upper)))


@pytest.mark.parametrize("splits", [[1.0], [2.0, 1.0], [1.0, 1.0], [1.0, np.nan], [[1.0, 2.0]]])
def test_partition_index_rejects_bad_splits(splits):
    with pytest.raises(ValueError, match="splits"):
        partition_index(np.ones(3), splits)


# ---------------------------------------------------------------------------------------------
# SDSM k-means: against the exact 1-D optimum (dynamic programme over the sorted samples)


def optimal_kmeans_cost(x: np.ndarray, k: int) -> float:
    """The least sum of squared deviations of ``x`` split into at most ``k`` clusters.

    Optimal 1-D clusters are runs of the sorted values, so ``best[j][i]`` (the first ``i``
    sorted values in ``j`` runs) = min over the last run's start ``a`` of
    ``best[j - 1][a] + cost(a, i)``, each run's cost summed exactly with math.fsum.
    """
    v = sorted(float(t) for t in x)
    n = len(v)

    def cost(a: int, b: int) -> float:
        mean = math.fsum(v[a:b]) / (b - a)
        return math.fsum((t - mean) ** 2 for t in v[a:b])

    best = [[math.inf] * (n + 1) for _ in range(k + 1)]
    best[0][0] = 0.0
    for j in range(1, k + 1):
        for i in range(1, n + 1):
            best[j][i] = min(best[j - 1][a] + cost(a, i) for a in range(i))
    return min(best[j][n] for j in range(1, k + 1))


def brute_force_kmeans_cost(x: np.ndarray, k: int) -> float:
    """The same optimum by trying every assignment of the values to k labels (tiny n)."""
    import itertools

    best = math.inf
    for labels in itertools.product(range(k), repeat=len(x)):
        total = 0.0
        for c in set(labels):
            members = [float(t) for t, lab in zip(x, labels, strict=True) if lab == c]
            mean = math.fsum(members) / len(members)
            total += math.fsum((t - mean) ** 2 for t in members)
        best = min(best, total)
    return best


def kmeans_labels(z: np.ndarray, splits: np.ndarray) -> np.ndarray:
    return partition_index(z, splits).astype(np.int64)


def test_the_dynamic_programme_is_the_brute_force_optimum():
    rng = np.random.default_rng(3)
    for n, k in [(1, 1), (3, 2), (5, 3), (6, 2), (7, 3)]:
        x = rng.normal(size=n)
        assert optimal_kmeans_cost(x, k) == pytest.approx(brute_force_kmeans_cost(x, k),
                                                          rel=1e-12, abs=1e-12)  # fmt: skip


def test_kmeans_by_hand_two_clusters_of_log_depth():
    # log depths 0, 1 and 10, 11: the clusters {0, 1} and {10, 11}, cut at e^10
    z = np.exp([0.0, 1.0, 10.0, 11.0])
    s = sdsm_kmeans_splits(z, 2)
    assert s.splits.tolist() == [z[0], z[2], z[3]] and s.counts.tolist() == [2, 2]
    assert kmeans_cost(np.log(z), kmeans_labels(z, s.splits)) == pytest.approx(1.0)


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 13),
    m=st.integers(1, 5),
    spread=st.sampled_from([0.1, 1.0, 4.0]),
)
def test_kmeans_lies_between_the_optimum_and_its_start(seed, n, m, spread):
    rng = np.random.default_rng(seed)
    z = np.exp(rng.normal(scale=spread, size=n)) * 3.0
    x = np.log(z)
    s = sdsm_kmeans_splits(z, m)
    labels = kmeans_labels(z, s.splits)
    assert np.all(labels >= 0) and np.array_equal(np.bincount(labels), s.counts)
    assert np.all(np.diff(s.splits) > 0) and s.splits[0] == z.min() and s.cascades <= m
    cost = kmeans_cost(x, labels)
    start = sdsm_kmeans_splits(z, m, iterations=0).splits
    assert cost >= optimal_kmeans_cost(x, m) * (1 - 1e-9) - 1e-12
    assert cost <= kmeans_cost(x, kmeans_labels(z, start)) * (1 + 1e-9) + 1e-12


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(2, 5), sizes=st.integers(1, 7))
def test_kmeans_finds_the_optimum_of_separated_groups(seed, m, sizes):
    # m groups of odd sizes, each 0.2 wide in log depth, 6 apart: the optimum is the groups
    rng = np.random.default_rng(seed)
    counts = 2 * rng.integers(0, sizes, size=m) + 1
    groups = [6.0 * g + rng.uniform(0, 0.2, size=c) for g, c in enumerate(counts)]
    x = np.concatenate(groups)
    z = np.exp(rng.permutation(x))
    s = sdsm_kmeans_splits(z, m)
    assert s.counts.tolist() == counts.tolist()
    assert s.splits[:-1].tolist() == [float(np.exp(g).min()) for g in groups]
    cost = kmeans_cost(np.log(z), kmeans_labels(z, s.splits))
    assert cost == pytest.approx(optimal_kmeans_cost(np.log(z), m), rel=1e-9, abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 301), m=st.integers(1, 8))
def test_converged_kmeans_is_a_lloyd_fixed_point(seed, n, m):
    # every sample is nearest (in log depth) to its own cluster's mean
    rng = np.random.default_rng(seed)
    z = np.exp(np.concatenate([rng.normal(0, 0.3, n // 2), rng.normal(2, 0.8, n - n // 2)]))
    s = sdsm_kmeans_splits(z, m, iterations=MAX_ITERATIONS)
    x, labels = np.log(z), kmeans_labels(z, s.splits)
    means = np.array([x[labels == c].mean() for c in range(s.cascades)])
    distance = np.abs(x[:, None] - means[None, :])
    own = distance[np.arange(x.size), labels]
    assert np.all(own <= distance.min(axis=1) + 1e-12)


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 13), m=st.integers(1, 5))
def test_the_histogram_start_is_the_optimum_when_every_sample_has_its_own_bin(seed, n, m):
    rng = np.random.default_rng(seed)
    x = np.sort(rng.uniform(0.0, 3.0, size=n))
    bins = 1024
    bin_of = np.floor((x - x[0]) * bins / max(x[-1] - x[0], 1e-300))
    assume(np.unique(np.minimum(bin_of, bins - 1)).size == n)
    z = np.exp(x)
    s = sdsm_kmeans_splits(z, m, iterations=0, bins=bins)
    cost = kmeans_cost(np.log(z), kmeans_labels(z, s.splits))
    assert cost == pytest.approx(optimal_kmeans_cost(np.log(z), m), rel=1e-9, abs=1e-12)
    assert s.cascades == min(m, n)


def lloyd_from_log_splits(z: np.ndarray, m: int, iterations: int = 100) -> np.ndarray:
    """Plain Lloyd from the log splits' clusters (empty clusters stay empty): the labels."""
    x = np.log(z)
    edges = np.linspace(x.min(), x.max(), m + 1)
    labels = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, m - 1)
    for _ in range(iterations):
        centres = np.array([x[labels == c].mean() for c in np.unique(labels)])
        labels = np.argmin(np.abs(x[:, None] - centres[None, :]), axis=1)
    return labels


def test_kmeans_reaches_the_optimum_where_lloyd_from_log_splits_keeps_an_empty_cluster():
    # one sample at log depth 0 and 201 in [5, 6]: the log splits 2 and 4 leave the middle
    # cluster empty, so plain Lloyd ends with 2 clusters; the optimum splits the far group
    x = np.concatenate([[0.0], np.linspace(5.0, 6.0, 201)])
    z = np.exp(x)
    optimum = optimal_kmeans_cost(x, 3)
    plain = kmeans_cost(x, lloyd_from_log_splits(z, 3))
    ours = kmeans_cost(x, kmeans_labels(z, sdsm_kmeans_splits(z, 3).splits))
    assert plain > 2.0 * optimum
    assert ours == pytest.approx(optimum, rel=1e-9)


def test_kmeans_moves_splits_toward_the_clusters_of_the_samples():
    # a lone far sample: the adaptive start shares its cascade, k-means gives it its own
    z = np.array([2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 1000.0])
    assert sdsm_adaptive_splits(z, 3).counts.tolist() == [3, 3, 2]
    assert sdsm_kmeans_splits(z, 3).counts.tolist() == [3, 4, 1]


@pytest.mark.parametrize("n", [3, 8, 101])
def test_kmeans_seeds_the_clusters_a_one_bin_start_lacks(n):
    # one histogram bin: the start is one cluster; Lloyd seeds the other two at the samples
    # farthest from its mean, so three distinct depths or more give three cascades
    x = np.random.default_rng(n).normal(size=n)
    z = np.exp(x)
    s = sdsm_kmeans_splits(z, 3, bins=1)
    assert s.cascades == 3 and s.counts.sum() == n
    cost = kmeans_cost(x, kmeans_labels(z, s.splits))
    assert optimal_kmeans_cost(x, 3) * (1 - 1e-9) <= cost < kmeans_cost(x, np.zeros(n, int))


def test_kmeans_single_depth_and_nan_pixels():
    s = sdsm_kmeans_splits([np.nan, 4.0, 4.0, -1.0], 3)
    assert s.cascades == 1 and s.counts.tolist() == [2] and s.splits[0] == 4.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"m": 0}, "m \\(the number of cascades\\)"),
        ({"iterations": -1}, "iterations"),
        ({"iterations": 2.5}, "iterations"),
        ({"bins": 0}, "bins"),
    ],
)
def test_kmeans_rejects_bad_input(kwargs, match):
    args = {"sample_depths": [1.0, 2.0], "m": 2, **kwargs}
    with pytest.raises(ValueError, match=match):
        sdsm_kmeans_splits(**args)


def test_kmeans_rejects_an_empty_frame():
    with pytest.raises(ValueError, match="sample_depths"):
        sdsm_kmeans_splits([np.nan], 2)
