"""Moment shadow mapping (softrice.shadows.msm) against an independent float64 implementation of the
paper's three solves, the lower-bound property, numerical extremes and quantization."""

from __future__ import annotations

import doctest

import numba
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from peer_msm import peer_hamburger, peer_hausdorff, texel_set

from softrice import msm

METHODS = ("numba", "numpy")


# ------------------------------------------------------------------ independent reference


def ref_hamburger(b, z_f):
    """Peters and Klein 2015, literally: three dense solves in float64 (biased b given)."""
    b1, b2, b3, b4 = (float(x) for x in b)
    hankel = np.array([[1, b1, b2], [b1, b2, b3], [b2, b3, b4]])
    c = np.linalg.solve(hankel, [1.0, z_f, z_f * z_f])
    roots = np.roots([c[2], c[1], c[0]])
    assert np.all(np.abs(roots.imag) < 1e-9 * (1 + np.abs(roots.real)))
    z2, z3 = np.sort(roots.real)
    vander = np.array([[1, 1, 1], [z_f, z2, z3], [z_f**2, z2**2, z3**2]])
    w = np.linalg.solve(vander, [1.0, b1, b2])
    s = w[1] * (z2 < z_f) + w[2] * (z3 < z_f)
    return float(s), (z2, z3)


def ref_hausdorff(b, z_f):
    """Hausdorff bound, independently: if the Hamburger support leaves [0, 1], find the free
    node t of the four-point distribution on {0, t, z_f, 1} by scanning t for a zero of the
    fourth-moment residual (dense 4x4 Vandermonde solves), then bisecting."""
    s_ham, (z2, z3) = ref_hamburger(b, z_f)
    if 0 <= z2 and z3 <= 1:
        return s_ham, None
    b = np.asarray(b, dtype=np.float64)

    def weights(t):
        nodes = np.array([0.0, t, z_f, 1.0])
        v = nodes[None, :] ** np.arange(4)[:, None]
        return nodes, np.linalg.solve(v, np.r_[1.0, b[:3]])

    def residual(t):
        nodes, w = weights(t)
        return w @ nodes**4 - b[3]

    grid = np.linspace(0, 1, 4001)[1:-1]
    grid = grid[np.abs(grid - z_f) > 1e-6]
    r = np.array([residual(t) for t in grid])
    sign = np.nonzero(
        (np.sign(r[:-1]) != np.sign(r[1:])) & (np.abs(r[:-1]) < 1) & (np.abs(r[1:]) < 1)
    )[0]
    sign = [i for i in sign if not (grid[i] < z_f < grid[i + 1])]
    # A free node on (or next to) a support point of the distribution is a double root: the
    # residual touches zero there and rounding makes two adjacent sign changes of one node.
    assert sign and sign[-1] - sign[0] == len(sign) - 1, "expected one free node"
    lo, hi = grid[sign[0]], grid[sign[-1] + 1]
    if len(sign) % 2 == 1:  # a simple root: bisect
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if np.sign(residual(mid)) == np.sign(residual(lo)):
                lo = mid
            else:
                hi = mid
    else:  # a double root: minimise |residual| (ternary search)
        for _ in range(100):
            a, b_ = lo + (hi - lo) / 3, hi - (hi - lo) / 3
            lo, hi = (lo, b_) if abs(residual(a)) < abs(residual(b_)) else (a, hi)
    nodes, w = weights(0.5 * (lo + hi))
    return float(w[nodes < z_f].sum()), (nodes, w)


def biased(b, alpha):
    return (1 - alpha) * np.asarray(b, dtype=np.float64) + alpha * 0.5


# ------------------------------------------------------------------ strategies


@st.composite
def distributions(draw, grid=100, min_points=3, max_points=8):
    """A discrete depth distribution with >= min_points distinct depths on a 1/grid lattice."""
    ks = draw(st.lists(st.integers(0, grid), min_size=min_points, max_size=max_points, unique=True))
    w = np.array(draw(st.lists(st.integers(1, 20), min_size=len(ks), max_size=len(ks))), float)
    return np.array(ks, float) / grid, w / w.sum()


def dist_moments(depths, weights):
    return weights @ msm.moments(depths, np.float64)


# ------------------------------------------------------------------ basics


def test_moments_and_bias_vector():
    z = np.array([[0.0, 0.5], [1.0, 0.25]])
    b = msm.moments(z, np.float64)
    assert b.shape == (2, 2, 4) and b.dtype == np.float64
    np.testing.assert_array_equal(b[0, 1], [0.5, 0.25, 0.125, 0.0625])
    assert msm.moments(z).dtype == np.float32
    # (0.5, 0.5, 0.5, 0.5) is the moment vector of (delta_0 + delta_1) / 2
    np.testing.assert_array_equal(msm.BIAS_VECTOR, msm.moments([0.0, 1.0], np.float64).mean(0))
    # bias = moments of the mixture (1 - alpha) texel + alpha (delta_0 + delta_1) / 2
    d, w, a = np.array([0.2, 0.7]), np.array([0.3, 0.7]), 0.1
    mix = dist_moments(np.r_[d, 0.0, 1.0], np.r_[(1 - a) * w, a / 2, a / 2])
    np.testing.assert_allclose(msm.bias_moments(dist_moments(d, w), a), mix, rtol=1e-14)
    assert msm.bias_moments(np.zeros(4, np.float32), 1e-3).dtype == np.float32


@pytest.mark.parametrize("method", METHODS)
@settings(max_examples=150, deadline=None)
@given(dist=distributions(), zk=st.integers(-50, 1050), alpha=st.sampled_from([0.0, 3e-5]))
def test_hamburger_matches_reference(method, dist, zk, alpha):
    depths, w = dist
    z_f = zk / 1000 + 1e-4  # never on a lattice depth
    b = dist_moments(depths, w)
    s_ref, roots = ref_hamburger(biased(b, alpha), z_f)
    assume(min(abs(r - z_f) for r in roots) > 1e-4)  # away from the jump at a support point
    s = msm.hamburger(b, z_f, alpha=alpha, dtype=np.float64, method=method)
    assert s.shape == () and s.dtype == np.float64
    assert s == pytest.approx(np.clip(s_ref, 0, 1), abs=1e-7)


@pytest.mark.parametrize("method", METHODS)
@settings(max_examples=150, deadline=None)
@given(dist=distributions(grid=1000), zk=st.integers(-100, 1100))
def test_lower_bound(method, dist, zk):
    """alpha = 0, >= 3 distinct depths: Hamburger <= Hausdorff <= true fraction below z_f."""
    depths, w = dist
    z_f = zk / 1000
    b = dist_moments(depths, w)
    true = w[depths < z_f].sum()
    s_ham = msm.hamburger(b, z_f, alpha=0.0, dtype=np.float64, method=method)
    s_hau = msm.hausdorff(b, z_f, alpha=0.0, dtype=np.float64, method=method)
    assert 0 <= s_ham <= true + 1e-9
    assert s_ham - 1e-9 <= s_hau <= true + 1e-9


@pytest.mark.parametrize("method", METHODS)
@settings(max_examples=60, deadline=None)
@given(dist=distributions(), zk=st.integers(1, 999), alpha=st.sampled_from([0.0, 3e-5]))
def test_hausdorff_matches_reference(method, dist, zk, alpha):
    depths, w = dist
    z_f = zk / 1000 + 1e-4
    bb = biased(dist_moments(depths, w), alpha)
    _, roots = ref_hamburger(bb, z_f)
    assume(min(abs(r - z_f) for r in roots) > 1e-4)
    s_ref, four = ref_hausdorff(bb, z_f)
    if four is not None:
        nodes, wts = four
        assume(np.min(np.abs(nodes[1] - np.array([0.0, z_f, 1.0]))) > 1e-3)
        assert np.all(wts >= -1e-9), "the four-point solution is a distribution on [0, 1]"
    s = msm.hausdorff(dist_moments(depths, w), z_f, alpha=alpha, dtype=np.float64, method=method)
    assert s == pytest.approx(np.clip(s_ref, 0, 1), abs=1e-6)


def test_hausdorff_tighter_somewhere():
    """The Hausdorff variant is strictly tighter on a case whose support leaves [0, 1]."""
    depths, w = np.array([0.05, 0.5, 0.95]), np.array([0.45, 0.1, 0.45])
    b = dist_moments(depths, w)
    z_f = np.linspace(0.06, 0.94, 89)
    ham = msm.hamburger(b, z_f, alpha=0.0, dtype=np.float64)
    hau = msm.hausdorff(b, z_f, alpha=0.0, dtype=np.float64)
    assert np.all(hau >= ham - 1e-12) and np.max(hau - ham) > 1e-2


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("fn", [msm.hamburger, msm.hausdorff])
def test_numba_equals_numpy(dtype, fn):
    rng = np.random.default_rng(1)
    n = rng.integers(1, 6, size=4000)
    depths = rng.random((4000, 5))
    depths[n < 3, 2:] = depths[n < 3, :1]  # include one- and two-point texels
    depths[::7] = np.round(depths[::7])  # and depths of exactly 0 or 1
    b = msm.moments(depths, np.float64).mean(1).astype(dtype)
    z_f = rng.uniform(-0.2, 1.2, 4000).astype(dtype)
    for alpha in (0.0, 3e-5):
        a = fn(b, z_f, alpha=alpha, method="numba")
        c = fn(b, z_f, alpha=alpha, method="numpy")
        assert a.dtype == c.dtype == dtype
        np.testing.assert_array_equal(a, c)  # the same IEEE operations in the same order
        assert np.all(np.isfinite(a)) and np.all((a >= 0) & (a <= 1))


def test_the_kernels_are_the_same_for_any_thread_count_and_block(at_threads):
    """The kernels claim blocks of ``_BLOCK`` texels (``softrice.parallel``): on three blocks
    and a partial one the numba path equals the NumPy steps at every thread count, and the
    canonical representation of the whole equals that of its pieces computed one by one."""
    n = 3 * msm._BLOCK + 5
    b, z_f, _ = texel_set(n, seed=3)
    b[::97] = np.nan  # empty texels too
    for threads in range(1, numba.config.NUMBA_NUM_THREADS + 1):
        for fn in (msm.hamburger, msm.hausdorff):
            got = at_threads(threads, fn, b, z_f, alpha=3e-5, method="numba")
            np.testing.assert_array_equal(got, fn(b, z_f, alpha=3e-5, method="numpy"))
        z, w = at_threads(threads, msm.canonical_representation, b, z_f, alpha=3e-5)
        cuts = [0, 1, 4095, 4097, 9000, n]  # pieces across the blocks' boundaries
        for lo, hi in zip(cuts[:-1], cuts[1:], strict=True):
            z_piece, w_piece = msm.canonical_representation(b[lo:hi], z_f[lo:hi], alpha=3e-5)
            np.testing.assert_array_equal(z[lo:hi], z_piece)
            np.testing.assert_array_equal(w[lo:hi], w_piece)
        assert np.isnan(w[::97]).all() and np.isfinite(w[1::97]).all()


# ------------------------------------------------------------------ float32 against float64

TEXELS = texel_set(20_001, seed=11)  # odd size; mixtures of 1-4 filtered depth clusters


def fraction_off(s, truth, mask=slice(None)):
    """Fraction of texels whose shadow intensity is more than 0.01 from the truth."""
    return float(np.mean(np.abs(s.astype(np.float64) - truth)[mask] > 0.01))


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize(
    "fn,alpha,limit",
    [(msm.hamburger, 3e-5, 1e-3), (msm.hamburger, 3e-6, 3e-3), (msm.hausdorff, 3e-5, 3e-3)],
    ids=["hamburger-3e-5", "hamburger-3e-6", "hausdorff-3e-5"],
)
def test_float32_matches_float64_on_filtered_texels(method, fn, alpha, limit):
    """float32 arithmetic against float64 arithmetic on the same float32 moments: at most
    ``limit`` of the texels off by > 0.01 (the published float32 shader: 0.5 % at alpha
    3e-5, benchmarks/msm_precision.py), none NaN or outside [0, 1]."""
    b, z, info = TEXELS
    b32, z32 = b.astype(np.float32), z.astype(np.float32)
    s32 = fn(b32, z32, alpha, dtype=np.float32, method=method)
    assert s32.dtype == np.float32
    assert np.all(np.isfinite(s32)) and np.all((s32 >= 0) & (s32 <= 1))
    same_inputs = fn(b32, z32, alpha, dtype=np.float64, method=method)
    assert fraction_off(s32, same_inputs) <= limit
    # against the float64 moments: no worse than storing them in float32 costs anyway, and
    # for fragments away from every cluster as good as the limit above
    truth = fn(b, z, alpha, dtype=np.float64, method=method)
    storage = fraction_off(same_inputs, truth)
    assert fraction_off(s32, truth) <= storage + 1e-3
    assert fraction_off(s32, truth, info["where"] == 2) <= 1e-3


@pytest.mark.parametrize(
    "fn,peer", [(msm.hamburger, peer_hamburger), (msm.hausdorff, peer_hausdorff)]
)
def test_float32_at_least_as_stable_as_the_published_shader(fn, peer):
    """The port of the published float32 shader (tests/peer_msm.py) agrees with softrice in
    float64 (an independent implementation of the same bound), and softrice's float32 path
    is off less often than the port's float32 against float64 on the same moments."""
    b, z, _ = TEXELS
    alpha = 3e-5
    truth = fn(b, z, alpha, dtype=np.float64)
    assert fraction_off(peer(b, z, alpha, np.float64), truth) <= 2e-4
    b32, z32 = b.astype(np.float32), z.astype(np.float32)
    same_inputs = fn(b32, z32, alpha, dtype=np.float64)
    ours = fraction_off(fn(b32, z32, alpha, dtype=np.float32), same_inputs)
    theirs = fraction_off(peer(b32, z32, alpha, np.float32), same_inputs)
    assert theirs > 2e-3 and ours <= theirs / 4


# ------------------------------------------------------------------ extremes


EXTREME_DEPTHS = [
    ("all equal 0.3", [0.3, 0.3, 0.3]),
    ("all 0", [0.0, 0.0]),
    ("all 1", [1.0, 1.0]),
    ("two depths", [0.2, 0.2, 0.6]),
    ("0 and 1", [0.0, 1.0, 1.0]),
    ("float32 close", [0.5, 0.50005, 0.5001]),
    ("float32 close near 1", [0.9999, 0.99995, 1.0]),
]


@pytest.mark.parametrize("name,depths", EXTREME_DEPTHS, ids=[e[0] for e in EXTREME_DEPTHS])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("alpha", [0.0, 3e-6, 3e-5])
@pytest.mark.parametrize("fn", [msm.hamburger, msm.hausdorff])
def test_extremes_finite_in_unit_interval(name, depths, dtype, alpha, fn):
    b = msm.moments(np.array(depths), np.float64).mean(0).astype(dtype)
    z_f = np.linspace(-0.5, 1.5, 2001).astype(dtype)
    for method in METHODS:
        s = fn(b, z_f, alpha=alpha, method=method)
        assert np.all(np.isfinite(s)) and np.all((s >= 0) & (s <= 1)), method
        d = np.array(depths)
        far_below = z_f < d.min() - 0.01
        far_above = z_f > d.max() + 0.1
        # only the bias mass at 0 can shadow; float32 moments cannot resolve it near z_f = 0
        # (Hausdorff divides by z_f z_free: rounding error ~ eps / z_f, 6e-5 at z_f = 1e-3)
        tol = 1e-6 if dtype == np.float64 else 1e-4
        assert np.all(s[far_below] <= alpha + tol)
        # a lower bound, not the truth: near the cluster it leaks light (0.993 at 0.01 from
        # the float32-close cluster with alpha = 3e-6, float64), far beyond it shadows
        assert np.all(s[far_above] >= 0.99)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_degenerate_analytic(method, dtype):
    """Singular Hankel matrices: the unique representing distribution's exact fraction."""
    z_f = np.array([-0.1, 0.1, 0.29, 0.31, 0.5, 0.9, 1.1], dtype)
    # one point at 0.3, alpha = 0
    s = msm.hamburger(msm.moments(np.full_like(z_f, 0.3), dtype), z_f, 0.0, method=method)
    np.testing.assert_array_equal(s, [0, 0, 0, 1, 1, 1, 1])
    # two points {0.2: 0.25, 0.6: 0.75}, alpha = 0
    b = dist_moments(np.array([0.2, 0.6]), np.array([0.25, 0.75])).astype(dtype)
    s = msm.hamburger(b, z_f, 0.0, method=method)
    np.testing.assert_allclose(s, [0, 0, 0.25, 0.25, 0.25, 1, 1], atol=1e-4)
    # depths of 0 and 1 stay singular with the bias: mixture {0: w(1-a) + a/2, 1: rest};
    # w = 0 is a cleared texel (all depths 1), w = 1 one at depth 0
    a = 3e-5
    for w in (0.4, 0.0, 1.0):
        b = dist_moments(np.array([0.0, 1.0]), np.array([w, 1 - w])).astype(dtype)
        w0 = w * (1 - a) + a / 2
        for fn in (msm.hamburger, msm.hausdorff):
            s = fn(b, z_f, a, method=method)
            np.testing.assert_allclose(s, [0, w0, w0, w0, w0, w0, 1], atol=1e-6)


@pytest.mark.parametrize("method", METHODS)
def test_nan_and_broadcast(method):
    b = np.array([[np.nan, 0, 0, 0], [0.5, 0.25, 0.125, 0.0625]], np.float32)
    s = msm.hamburger(b, np.array([0.7, np.nan], np.float32), method=method)
    np.testing.assert_array_equal(s, [0, 0])
    s = msm.hamburger(b[1], np.linspace(0, 1, 5), method=method)  # one texel, many z_f
    assert s.shape == (5,) and s.dtype == np.float32


def test_validation():
    b = np.zeros((2, 4))
    with pytest.raises(ValueError, match="b must have shape"):
        msm.hamburger(np.zeros((2, 3)), 0.5)
    with pytest.raises(ValueError, match="alpha"):
        msm.hamburger(b, 0.5, alpha=-1)
    with pytest.raises(ValueError, match="method"):
        msm.hamburger(b, 0.5, method="cuda")
    with pytest.raises(ValueError, match="dtype"):
        msm.hausdorff(b, 0.5, dtype=np.float16)
    with pytest.raises(ValueError, match="z_f"):
        msm.hamburger(b, np.zeros(3))
    with pytest.raises(ValueError, match="q must"):
        msm.dequantize(np.zeros(4, np.int32))


# ------------------------------------------------------------------ quantization


def test_quantization_round_trip():
    rng = np.random.default_rng(2)
    z = np.r_[0.0, 1.0, rng.random(5000)]
    b = msm.moments(z, np.float64)
    q = msm.quantize(b)
    assert q.dtype == np.uint16
    # unrounded channels already lie in [0, 1] (to 1e-7) for depths in [0, 1]
    bq = b @ msm.QUANT_M + msm.QUANT_OFFSET
    assert bq.min() > -1e-7 and bq.max() < 1 + 1e-7
    # the affine map and its inverse are exact inverses
    np.testing.assert_allclose(msm.dequantize(bq, np.float64), b, atol=1e-12)
    # round trip: half a level per channel, through |M^-1|
    bound = 0.5 / msm.QUANT_LEVELS * np.abs(msm.QUANT_M_INV).sum(0) + 1e-7
    err = np.abs(msm.dequantize(q, np.float64) - b)
    assert np.all(err <= bound)
    assert np.max(err) > 0.2 * bound.max()  # the bound is not vacuous
    # filtered (averaged) moments quantize and shade without NaN
    bf = msm.dequantize(msm.quantize(b[:5001].reshape(-1, 3, 4).mean(1)))
    s = msm.hamburger(bf, 0.5, alpha=3e-5)
    assert np.all(np.isfinite(s)) and np.all((s >= 0) & (s <= 1))


def test_docstring_examples():
    """The Examples sections of softrice.shadows.msm run and print what they show."""
    results = doctest.testmod(msm, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert results.failed == 0 and results.attempted >= 7
