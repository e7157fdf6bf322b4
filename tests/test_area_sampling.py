"""Area sampling (softrice.obscurance.area_sampling): footprint statistics and the V_c term.

References used here, independent of the code under test: a float64 brute-force box mipmap
and bilinear lookup written out with loops, a brute-force float64 mean over a square with
each texel weighted by its covered area (for the summed-area tables), numerical integration
of the chord, the seed's literal V_c formula, ``softrice.reference.exhaustive_obscurance``
(the smoothness of the exact integral), and analytic facts (a camera-facing plane gives 0.5,
a depth step moves the near side below 0.5 and the far side above it).
"""

from __future__ import annotations

import doctest
import math
from fractions import Fraction

import numba
import numpy as np
import pytest
from obscurance_cases import (
    brute_box_mean,
    brute_centres,
    brute_mip_lookup,
    brute_pyramid,
    linear_depth_ramp,
    roughness,
)
from obscurance_cases import floor_case as tilted_floor

from softrice.obscurance import area_sampling as AS
from softrice.obscurance._common import focal_pixels, pixel_radius
from softrice.shadows.filtering import generate_mipmaps

FOV = 60.0
DTYPES = (np.float32, np.float64)
FOOTPRINTS = AS.FOOTPRINTS


def plane(h=54, w=96, depth=3.0):
    return np.full((h, w), depth)


def step_image(h=54, w=96, near=2.0, far=3.0):
    d = np.full((h, w), near)
    d[:, w // 2 :] = far
    return d


# --------------------------------------------------------------------------- footprint


def r_px_for_level(level: float) -> float:
    """The disk radius whose biased mip level is ``level``."""
    return 2.0 ** (level - AS.LEVEL_BIAS) / 2.0


def n_levels(h: int, w: int) -> int:
    return 1 + int(math.floor(math.log2(max(h, w))))


# odd and even sizes, each axis folding at a different level (720 = 45 * 16, 97 and 61 odd),
# at levels up to the last one with two texels along the short axis
RAMP_CASES = [
    (h, w, level)
    for h, w, levels in [
        (720, 1280, (0.6, 2.5, 5.3, 7.75)),
        (135, 240, (0.6, 2.5, 4.0, 5.3)),
        (61, 97, (0.6, 2.5, 3.5)),
        (64, 64, (0.6, 2.5, 4.0)),
    ]
    for level in levels
]


@pytest.mark.parametrize("h, w, level", RAMP_CASES)
def test_mip_lookup_reproduces_a_linear_ramp(h, w, level):
    """The trilinear lookup of a linear ramp is the ramp at the pixel centre wherever the
    pixel lies between the first and last texel centres of both levels read (beyond them
    clamp-to-edge holds the border texel). The expected value is the box mean of the ramp
    over a square around the pixel (brute force, no mip texel mapping), which for a ramp
    is its value at the centre. The centres come from fold matrices (obscurance_cases), so
    the inside region does not use the code under test either."""
    y, x = np.mgrid[0:h, 0:w] + 0.5
    ramp = np.stack([np.ones((h, w)), 3.0 * x - 1.7 * y + 40.0], axis=-1)
    got, _ = AS.footprint_means(ramp, np.full((h, w), r_px_for_level(level)), footprint="mip")
    k = int(level)
    cy = brute_centres(h, n_levels(h, w))
    cx = brute_centres(w, n_levels(h, w))
    rows = (y[:, 0] >= cy[k + 1][0]) & (y[:, 0] <= min(cy[k][-1], cy[k + 1][-1]))
    cols = (x[0] >= cx[k + 1][0]) & (x[0] <= min(cx[k][-1], cx[k + 1][-1]))
    inside = rows[:, None] & cols[None, :]
    assert inside.mean() > 0.2  # the test covers much of the screen at these levels
    # float64 means of values <= ~4e3 summed over <= 2^16 texels: rounding ~1e-11
    err = np.abs(got[..., 1] - ramp[..., 1])[inside]
    assert err.max() < 1e-9, (h, w, level, err.max())
    np.testing.assert_allclose(got[..., 0], 1.0, rtol=1e-14)
    ii, jj = np.nonzero(inside)
    for i, j in list(zip(ii, jj, strict=True))[:: max(1, ii.size // 5)]:
        box = brute_box_mean(ramp, int(i), int(j), 0.5)  # inside the screen at any half-width
        assert got[i, j, 1] == pytest.approx(box[1], abs=1e-9)


@pytest.mark.parametrize("h, w", [(23, 37), (61, 97), (32, 64), (45, 16)])
@pytest.mark.parametrize("level", [0.0, 1.25, 2.5, 3.9])
def test_footprint_means_match_brute_force_mip_lookup(h, w, level):
    rng = np.random.default_rng(1)
    z = rng.uniform(1.0, 3.0, size=(h, w))
    chans = np.stack([z, z * z], axis=-1)
    r_px = np.full(z.shape, r_px_for_level(level))
    means, lv = AS.footprint_means(chans, r_px, np.float64, footprint="mip")
    assert np.allclose(lv, level, atol=1e-12)
    pyramid = brute_pyramid(chans, n_levels(h, w))
    for i, j in [(0, 0), (5, 13), (h // 2, w // 2), (h - 1, w - 1), (h - 2, 3), (1, w - 3)]:
        expected = brute_mip_lookup(pyramid, level, i, j)
        # float64 sums of <= 2^12 terms in a different order: agreement to ~1e-14 relative
        np.testing.assert_allclose(means[i, j], expected, rtol=1e-12)


def test_mip_texel_centres_are_the_brute_force_centres():
    for n in (1, 2, 3, 7, 45, 97, 720):
        got = AS.mip_texel_centres(n, n_levels(n, 2 * n))
        want = brute_centres(n, n_levels(n, 2 * n))
        for g, e in zip(got, want, strict=True):
            np.testing.assert_allclose(g, e, rtol=1e-14)
        # and they are the pyramid of the pixel coordinate: texels average their pixels
        # with the weights generate_mipmaps uses
        pyramid = generate_mipmaps((np.arange(n) + 0.5)[None, :])
        for g, lv in zip(got, pyramid, strict=False):
            np.testing.assert_allclose(g, lv[0], rtol=1e-14)
    with pytest.raises(ValueError, match="n must"):
        AS.mip_texel_centres(0, 3)
    with pytest.raises(ValueError, match="n_levels"):
        AS.mip_texel_centres(64, 3)


def test_docstring_examples():
    assert doctest.testmod(AS, raise_on_error=False).failed == 0


def test_footprint_stats_mean_and_sigma_against_brute_force():
    rng = np.random.default_rng(2)
    z = rng.uniform(2.0, 4.0, size=(45, 57))
    # radius such that pixels of depth d read level log2(2 r_px) + bias: compare per pixel
    st = AS.footprint_stats(z, 0.5, FOV, footprint="mip")
    chans = np.stack([np.ones_like(z), z, z * z], axis=-1)
    pyramid = brute_pyramid(chans, n_levels(*z.shape))
    for i, j in [(3, 4), (20, 40), (31, 0), (44, 56)]:
        m = brute_mip_lookup(pyramid, st.size[i, j], i, j)
        mu = m[1] / m[0]
        sigma = math.sqrt(m[2] / m[0] - mu * mu)
        # float64 throughout; the variance cancels ~2 digits (sigma/mu ~ 0.1), so 1e-9
        assert st.mu[i, j] == pytest.approx(mu, rel=1e-12)
        assert st.sigma[i, j] == pytest.approx(sigma, rel=1e-9)
        assert st.coverage[i, j] == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("footprint", FOOTPRINTS)
@pytest.mark.parametrize("dtype", DTYPES)
def test_subpixel_radius_reads_the_pixel_itself(dtype, footprint):
    rng = np.random.default_rng(3)
    z = rng.uniform(1.0, 5.0, size=(20, 30))
    st = AS.footprint_stats(z, 1e-6, FOV, footprint=footprint, dtype=dtype)
    if footprint == "mip":
        assert np.all(st.size == 0.0)
    else:
        assert np.all(st.size <= 0.5)  # the square stays inside the pixel's texel
    np.testing.assert_array_equal(st.mu, z.astype(dtype))
    np.testing.assert_array_equal(st.sigma, 0.0)


def test_huge_radius_clamps_to_top_level():
    z = np.random.default_rng(4).uniform(1.0, 5.0, size=(16, 32))
    st = AS.footprint_stats(z, 1e6, FOV, footprint="mip")
    assert np.all(st.size == 5.0)  # 1 + floor(log2(32)) = 6 levels: top = 5
    # the top level of a power-of-two image is the image mean, wherever it is read
    np.testing.assert_allclose(st.mu, z.mean(), rtol=1e-12)


def test_huge_radius_sat_square_is_the_whole_screen():
    z = np.random.default_rng(4).uniform(1.0, 5.0, size=(15, 37))  # any size, not 2^k
    st = AS.footprint_stats(z, 1e6, FOV, footprint="sat")
    # the clipped square is the screen: mean and (two-pass) sigma of the image, float64
    # sums of 555 terms in another order: 1e-12 relative
    np.testing.assert_allclose(st.mu, z.mean(), rtol=1e-12)
    np.testing.assert_allclose(st.sigma, z.std(), rtol=1e-10)  # E z^2 - mu^2 cancels ~1 digit
    np.testing.assert_array_equal(st.coverage, 1.0)


@pytest.mark.parametrize("footprint", FOOTPRINTS)
def test_empty_texels_lower_coverage_not_depth(footprint):
    z = plane(32, 64, 2.0)
    z[:, :32] = np.nan
    st = AS.footprint_stats(z, 0.3, FOV, footprint=footprint)
    covered = ~np.isnan(z)
    # covered texels all at depth 2: their mean is exactly 2 and sigma 0 (up to rounding)
    np.testing.assert_allclose(st.mu[covered], 2.0, rtol=1e-12)
    np.testing.assert_allclose(st.sigma[covered], 0.0, atol=1e-6)
    assert st.coverage[covered].min() < 0.9  # next to the empty half the footprint is partly open
    assert np.isnan(st.mu[~covered]).all()


# --------------------------------------------------------------------------- summed-area tables


def test_sat_box_means_match_brute_force():
    rng = np.random.default_rng(11)
    h, w = 23, 37
    chans = np.stack([rng.uniform(0, 1, (h, w)), rng.normal(1000.0, 100.0, (h, w))], axis=-1)
    # random half-widths: inside one texel, a few texels, past the borders, past the screen
    a = rng.choice([0.3, 0.5, 0.5001, 1.0, 2.7, 6.25, 15.0, 60.0], size=(h, w))
    a = a * rng.uniform(0.9, 1.1, size=(h, w))
    a[3, 4] = np.nan
    got = AS.box_means(chans, a)
    assert np.isnan(got[3, 4]).all()
    scale = np.abs(chans).max(axis=(0, 1))
    for i in range(h):
        for j in range(w):
            if (i, j) == (3, 4):
                continue
            # float64 sums of <= 851 terms in another order, values <= ~1.4e3: rounding
            # <= ~1e-15 of the largest value (measured 1.3e-15); 1e-13 of it still catches a
            # misplaced texel (an error of order 1e-3 of the value or more)
            err = np.abs(got[i, j] - brute_box_mean(chans, i, j, a[i, j]))
            assert np.all(err <= 1e-13 * scale), (i, j, a[i, j], err)


def test_sat_footprint_uses_the_derived_half_width():
    # equal per-axis variance: square a^2 / 3 = chord-weighted disk 0.2 r^2 (module docstring)
    assert AS.SAT_HALF_WIDTH**2 / 3 == pytest.approx(0.2, rel=1e-15)
    rng = np.random.default_rng(12)
    z = rng.uniform(1.0, 3.0, size=(20, 30))
    chans = np.stack([z, z * z], axis=-1)
    r_px = rng.uniform(0.1, 12.0, size=z.shape)
    means, half = AS.footprint_means(chans, r_px, np.float64, footprint="sat")
    np.testing.assert_array_equal(half, AS.SAT_HALF_WIDTH * r_px)
    for i, j in [(0, 0), (7, 13), (19, 29), (10, 2)]:
        # as above: float64 rounding, values <= 9
        np.testing.assert_allclose(means[i, j], brute_box_mean(chans, i, j, half[i, j]),
                                   rtol=0, atol=1e-13 * 9)  # fmt: skip


def test_sat_stats_keep_a_small_sigma_far_away():
    """Depths ~100 m, sphere radius 0.05 m, depth bumps of 1e-4 m: the table sums of z^2
    reach ~3e9 while the footprint's variance is ~1e-8 (compare with a float64 two-pass
    sigma)."""
    h, w = 64, 96
    rng = np.random.default_rng(13)
    z = 100.0 + 1e-4 * rng.standard_normal((h, w))
    z[:, :40] = 1000.0  # a far wall: large totals in the tables, outside the tested footprints
    fov = 2 * math.degrees(math.atan(32 / 12000.0))  # 12000 px per metre at depth 1: r_px ~ 6
    st = AS.footprint_stats(z, 0.05, fov, footprint="sat", dtype=np.float64)
    half = AS.SAT_HALF_WIDTH * pixel_radius(z, 0.05, fov)
    for i, j in [(20, 60), (32, 70), (40, 85), (10, 50)]:
        assert 4.0 < half[i, j] < 5.5 and j - half[i, j] > 40  # inside the bumpy part
        mu = brute_box_mean(z[..., None], i, j, half[i, j])[0]
        var = brute_box_mean((z[..., None] - mu) ** 2, i, j, half[i, j])[0]  # two-pass
        # E z^2 - mu^2 in float64 loses eps * mu^2 = 2.2e-12 m^2 of a ~1e-8 m^2 variance:
        # ~1e-4 of sigma (measured <= 7e-5). Measured on these pixels, a plain float64 table
        # is off by up to 1.4e-1, and one of values minus a global offset (the channel's
        # mid-range) by up to 3.2e-2: 1e-3 separates them from the double-double table.
        assert st.sigma[i, j] == pytest.approx(math.sqrt(var), rel=1e-3)
        assert st.mu[i, j] == pytest.approx(mu, rel=1e-14)


@pytest.fixture(scope="module")
def floor_case():
    return tilted_floor()


# The exact integral over nearest texels is itself slightly rough (disk edges cross texel
# boundaries: max |second difference| 1.2e-3). "No banding" = no rougher than 4 times that.
# Measured (python tests/obscurance_cases.py): the square's edges crossing texels leave sat
# at 0.4x (this technique) and 1.9x / 2.4x (MBVO in float64 / float32, whose pinned weight
# follows the discrete shape), while the mip lookup's periodic between-block variance gives
# 10x (here) and 27x (MBVO). The floor is 128 rows: the bands are the bilinear
# interpolation's, not a misplaced texel's.
BANDING = 4.0


@pytest.mark.parametrize("dtype", DTYPES)
def test_sat_tilted_plane_has_no_banding(floor_case, dtype):
    z, r, rows, ref_rough = floor_case
    o = AS.area_sampling(z, r, FOV, footprint="sat", dtype=dtype)
    assert roughness(o, rows) < BANDING * ref_rough


def test_mip_tilted_plane_bands(floor_case):
    """Documents the mip lookup's artefact: the same check fails for footprint='mip'."""
    z, r, rows, ref_rough = floor_case
    o = AS.area_sampling(z, r, FOV, footprint="mip")
    assert roughness(o, rows) > BANDING * ref_rough


def test_sat_is_the_same_for_any_thread_count():
    rng = np.random.default_rng(14)
    z = np.kron(rng.uniform(1.0, 9.0, (6, 9)), np.ones((7, 7)))
    n = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = AS.area_sampling(z, 0.3, FOV, footprint="sat")
    finally:
        numba.set_num_threads(n)
    np.testing.assert_array_equal(AS.area_sampling(z, 0.3, FOV, footprint="sat"), one)


def test_summed_area_tables_equal_exact_prefix_sums_at_any_thread_count(at_threads):
    """The tables' passes claim rows, then blocks of ``_SAT_BLOCK`` columns
    (``softrice.parallel``): at an odd width of three blocks and a partial one, the int64
    table is NumPy's cumulative sums of the fixed-point values and the double-double
    table's leading part is each prefix sum correctly rounded (``math.fsum``), at every
    thread count."""
    h, w = 9, 3 * AS._SAT_BLOCK + 7
    rng = np.random.default_rng(21)
    chans = np.stack([rng.uniform(size=(h, w)), rng.normal(size=(h, w)) * 1e3], axis=-1)
    scale = AS.fixed_point_scales(chans)
    y = chans * scale
    fixed = np.floor(y) + (y - np.floor(y) >= 0.5)  # round half up, as _to_fixed
    exact = np.zeros((h + 1, w + 1, 2), np.int64)
    exact[1:, 1:] = np.cumsum(np.cumsum(fixed.astype(np.int64), axis=0), axis=1)
    correctly_rounded = np.zeros((h + 1, w + 1, 2))
    for i in range(1, h + 1):
        for j in range(1, w + 1):
            for c in range(2):
                correctly_rounded[i, j, c] = math.fsum(chans[:i, :j, c].ravel())
    for n in range(1, numba.config.NUMBA_NUM_THREADS + 1):
        table = np.zeros((h + 1, w + 1, 2), np.int64)
        at_threads(n, AS._fixed_sat, chans, scale, table)
        np.testing.assert_array_equal(table, exact)
        hi, lo = np.zeros((h + 1, w + 1, 2)), np.zeros((h + 1, w + 1, 2))
        at_threads(n, AS._sat, chans, hi, lo)
        np.testing.assert_array_equal(hi, correctly_rounded)


@pytest.mark.parametrize("sums", AS.SUMS)
def test_box_means_are_the_same_for_any_thread_count(at_threads, sums):
    h, w = 13, 3 * AS._SAT_BLOCK + 7
    rng = np.random.default_rng(22)
    chans = odd_channels(rng, h, w)
    a = rng.choice([0.25, 1.0, 2.75, 40.0, np.nan], size=(h, w))
    one = at_threads(1, AS.box_means, chans, a, sums)
    assert np.isnan(one).any() and np.isfinite(one).any()
    for n in range(2, numba.config.NUMBA_NUM_THREADS + 1):
        np.testing.assert_array_equal(at_threads(n, AS.box_means, chans, a, sums), one)


def test_box_means_rejects_bad_input():
    with pytest.raises(ValueError, match="half_width"):
        AS.box_means(np.ones((4, 4, 1)), -np.ones((4, 4)))
    with pytest.raises(ValueError, match="finite"):
        AS.box_means(np.full((4, 4, 1), np.inf), np.ones((4, 4)))
    with pytest.raises(ValueError, match="channels"):
        AS.box_means(np.ones((4, 4)), np.ones((4, 4)))


# --------------------------------------------------------------------------- the V_c term


def chord_integral(d, r, lo, hi, n=200001):
    """(1 / 2R) int over the chord of P(Z < z), Z uniform on [lo, hi]: midpoint rule."""
    z = d - r + (np.arange(n) + 0.5) / n * 2 * r
    if hi == lo:
        p = (z > lo).astype(float)
    else:
        p = np.clip((z - lo) / (hi - lo), 0.0, 1.0)
    return p.mean()


@pytest.mark.parametrize(
    "mu, h",
    [(3.0, 0.05), (3.0, 0.5), (3.2, 0.05), (2.7, 0.2), (3.5, 0.01), (2.0, 3.0), (3.05, 0.3)],
)
def test_uniform_ramp_mean_is_the_chord_integral(mu, h):
    d, r = 3.0, 0.1
    got = float(AS.uniform_ramp_mean(np.float64(d), r, mu - h, mu + h))
    # midpoint rule with 2e5 points on a piecewise linear integrand with two kinks: < 1e-8
    assert got == pytest.approx(chord_integral(d, r, mu - h, mu + h), abs=1e-8)


def test_matches_the_seed_v_c_formula_in_gl_view_z():
    """Inside the ramp, O = V_c(z0, z1, a, b) / (2R) with GL view z = -depth and the slide's
    a = -1/(2 sigma), b = -a (mu + sigma) (spread 1)."""
    d, r, mu, sigma = 3.0, 0.1, 3.02, 0.4  # chord [2.9, 3.1] inside [2.62, 3.42]
    mu_gl = -mu
    a = -1.0 / (2 * sigma)
    b = -a * (mu_gl + sigma)

    def v_c(z0, z1):
        return a * (z1 * z1 - z0 * z0) / 2 + b * (z1 - z0)

    seed = v_c(-(d + r), -(d - r)) / (2 * r)
    got = float(AS.uniform_ramp_mean(np.float64(d), r, mu - sigma, mu + sigma))
    assert got == pytest.approx(seed, abs=1e-12)


@pytest.mark.parametrize("mu", [2.95, 3.0, 3.08, 3.3, 2.5])
def test_sigma_to_zero_limit(mu):
    d, r = 3.0, 0.1
    step = min(max((d + r - mu) / (2 * r), 0.0), 1.0)
    exact = float(AS.uniform_ramp_mean(np.float64(d), r, np.float64(mu), np.float64(mu)))
    assert exact == pytest.approx(step, abs=1e-14)  # the same number up to float64 rounding
    for h in (1e-6, 1e-9, 1e-12):
        tiny = float(AS.uniform_ramp_mean(np.float64(d), r, mu - h, mu + h))
        # the ramp has slope 1/(2R) = 5: moving mu by h changes O by at most 5 h
        assert tiny == pytest.approx(step, abs=5 * h + 1e-15)


# --------------------------------------------------------------------------- area_sampling


@pytest.mark.parametrize("footprint", FOOTPRINTS)
@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("spread", [AS.SPREAD_SLIDE, AS.SPREAD_MATCHED])
def test_camera_facing_plane_gives_one_half(dtype, spread, footprint):
    o = AS.area_sampling(plane(), 0.3, FOV, spread=spread, footprint=footprint, dtype=dtype)
    assert o.dtype == np.float32
    # sigma = 0 exactly (all texels equal) and mu = d, so O = (d - mu) / 2R + 1/2 = 0.5 exactly
    # (also at the border: clamp-to-edge and clipping both see the same depth)
    np.testing.assert_array_equal(o, 0.5)


@pytest.mark.parametrize("footprint", FOOTPRINTS)
@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("radius", [1e-7, 0.05, 0.3, 1e3, 1e7])
def test_range_and_no_nan_on_hard_input(dtype, radius, footprint):
    rng = np.random.default_rng(5)
    blocks = rng.uniform(0.5, 50.0, size=(6, 12))
    z = np.kron(blocks, np.ones((9, 8)))  # depth discontinuities everywhere
    z[:, :4] = 2.0  # a flat strip: sigma = 0 in it
    o = AS.area_sampling(z, radius, FOV, footprint=footprint, dtype=dtype)
    assert not np.isnan(o).any()
    assert o.min() >= 0.0 and o.max() <= 1.0


@pytest.mark.parametrize("footprint", FOOTPRINTS)
def test_empty_background_is_nan_only_at_empty_pixels(footprint):
    z = step_image()
    z[:10] = np.nan
    z[30:35, 60:70] = np.nan
    o = AS.area_sampling(z, 0.2, FOV, footprint=footprint)
    np.testing.assert_array_equal(np.isnan(o), np.isnan(z))
    # open space next to the empty band lowers the obscurance below the plane's 0.5
    assert o[10, 20] < 0.45


@pytest.mark.parametrize("footprint", FOOTPRINTS)
def test_depth_step_sides(footprint):
    near, far, r = 2.0, 3.0, 0.1  # far side 10 R behind the near side
    z = step_image(54, 96, near, far)
    o = AS.area_sampling(z, r, FOV, footprint=footprint)
    r_px = r * focal_pixels(54, FOV) / near
    row = o[27]
    near_side = row[int(48 - r_px) : 48]
    far_side = row[48 : int(48 + r_px / 2)]
    # exact: 0.5 (1 - c) on the near side, 0.5 (1 - c') + c' on the far side, c, c' in [0, 1]
    assert near_side.max() <= 0.5 + 1e-6 and near_side.min() < 0.45
    assert far_side.min() >= 0.5 - 1e-6 and far_side.max() > 0.55
    assert np.all((row >= 0) & (row <= 1))


@pytest.mark.parametrize("radius", [0.2, 0.5])  # mip levels 0.3 .. 2.2 and 1.6 .. 3.5
@pytest.mark.parametrize("footprint", FOOTPRINTS)
def test_float32_and_float64_agree_on_a_tilted_plane(footprint, radius):
    z = linear_depth_ramp()
    o64 = AS.area_sampling(z, radius, FOV, footprint=footprint, dtype=np.float64)
    o32 = AS.area_sampling(z, radius, FOV, footprint=footprint, dtype=np.float32)
    # sigma / mu >= ~1e-2 here: float32's E z^2 - mu^2 keeps ~3 digits of the variance,
    # so O (slope <= 1/sigma in mu) agrees to ~1e-3; 5e-3 leaves room, 0.05 would be a bug
    assert np.abs(o64 - o32).max() < 5e-3
    # and a linear depth ramp under a footprint whose mean is the pixel has mu = d: O = 0.5
    # up to rounding, with both footprints (away from the border, where the sat square is
    # clipped and the mip lookup clamps). Texels placed uniformly at this odd size put mu
    # off d by a fraction of a coarse texel: O off by ~0.09.
    np.testing.assert_allclose(o64[10:-10, 10:-10], 0.5, atol=1e-6)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"view_depth": np.ones(5)},
        {"view_depth": np.ones((4, 4), dtype=np.int32)},
        {"view_depth": -np.ones((4, 4))},
        {"radius": 0.0},
        {"radius": np.nan},
        {"fov_y": 0.0},
        {"spread": -1.0},
        {"dtype": np.int64},
        {"level_bias": np.nan},
        {"footprint": "disk"},
    ],
)
def test_bad_input_raises_value_error(kwargs):
    args = {"view_depth": np.ones((4, 4)), "radius": 0.1, "fov_y": FOV}
    args.update(kwargs)
    with pytest.raises(ValueError):
        AS.area_sampling(args.pop("view_depth"), args.pop("radius"), args.pop("fov_y"), **args)


def test_footprint_means_rejects_mismatched_shapes():
    with pytest.raises(ValueError, match="channels"):
        AS.footprint_means(np.ones((4, 4)), np.ones((4, 4)))


# --------------------------------------------------------------------------- fixed-point tables


def exact_box_mean(img: np.ndarray, i: int, j: int, a: float) -> list[Fraction]:
    """``brute_box_mean`` in exact rationals: every float64 texel value, covered length and
    area is a Fraction, so the result is the true mean of the inputs (no rounding)."""
    h, w, n_ch = img.shape
    if a <= 0.5:
        return [Fraction(float(img[i, j, c])) for c in range(n_ch)]
    x0, x1 = (
        max(Fraction(j) + Fraction(1, 2) - Fraction(a), 0),
        min(Fraction(j) + Fraction(1, 2) + Fraction(a), Fraction(w)),
    )
    y0, y1 = (
        max(Fraction(i) + Fraction(1, 2) - Fraction(a), 0),
        min(Fraction(i) + Fraction(1, 2) + Fraction(a), Fraction(h)),
    )
    wx = {k: min(Fraction(k + 1), x1) - max(Fraction(k), x0) for k in range(w)}
    wy = {k: min(Fraction(k + 1), y1) - max(Fraction(k), y0) for k in range(h)}
    wx = {k: v for k, v in wx.items() if v > 0}
    wy = {k: v for k, v in wy.items() if v > 0}
    area = (x1 - x0) * (y1 - y0)
    sums = [Fraction(0)] * n_ch
    for y, fy in wy.items():
        for x, fx in wx.items():
            for c in range(n_ch):
                sums[c] += fy * fx * Fraction(float(img[y, x, c]))
    return [s / area for s in sums]


def exact_errors(got: np.ndarray, img: np.ndarray, i: int, j: int, a: float) -> np.ndarray:
    """|got[i, j] - exact_box_mean(img, i, j, a)| per channel, rounded to float64 once."""
    exact = exact_box_mean(img, i, j, a)
    return np.array(
        [float(abs(Fraction(float(g)) - e)) for g, e in zip(got[i, j], exact, strict=True)]
    )


def fixed_point_bound(img: np.ndarray) -> np.ndarray:
    """Per channel, for a peak below ``2^e``: half a fixed-point step ``2^(e - F - 1)``
    (each texel's rounding) plus ``25 u 2^e``, ``u = 2^-53``, the float64 rounding: the 9
    weighted deviations ``w d`` (``|d| <= 2 n 2^F`` in steps, ``sum w n = area``) each carry
    3 roundings and their sum 8 more (<= 11 u of ``2 area 2^F``), the division by the area
    1 u of ``2^(F+1)``, the addition of the pixel's value 1 u of ``2^F``."""
    h, w, _ = img.shape
    peak = np.ldexp(1.0, np.frexp(np.abs(img).max(axis=(0, 1)))[1])
    return peak * (2.0 ** -(AS.fixed_point_bits(h, w) + 1) + 25 * 2.0**-53)


def half_step(img: np.ndarray) -> np.ndarray:
    """Per channel: half a fixed-point step, ``2^(e - F - 1)`` for a peak below ``2^e``."""
    h, w, _ = img.shape
    peak = np.ldexp(1.0, np.frexp(np.abs(img).max(axis=(0, 1)))[1])
    return peak * 2.0 ** -(AS.fixed_point_bits(h, w) + 1)


def round_half_up(x: float, scale: float) -> Fraction:
    """The fixed-point value of ``x``, exactly: ``floor(x scale + 1/2) / scale`` in Fractions."""
    return Fraction(math.floor(Fraction(x) * Fraction(scale) + Fraction(1, 2))) / Fraction(scale)


def odd_channels(rng, h, w):
    """Moment-like channels with depths at exactly 0 and 1, one spanning 1e-6 .. 1e6, one
    near 1e290 and one near 1e-300 (too small for a float64 scale)."""
    u = rng.uniform(0.0, 1.0, (h, w))
    u[::3, ::2] = 0.0
    u[1::4, 1::3] = 1.0
    c = (rng.uniform(size=(h, w)) > 0.2).astype(float)
    wide = np.exp(rng.uniform(np.log(1e-6), np.log(1e6), (h, w)))
    # the last channel's peak (~1e-300) is below 2^(F - 1023): no float64 scale reaches it
    tiny = -wide * 1e-306
    return np.stack([c, c * u, c * u**2, c * u**4, -wide, wide * 1e290, tiny], axis=-1)


@pytest.mark.parametrize("h, w", [(7, 11), (13, 5), (1, 9), (17, 23)])
def test_fixed_box_means_match_exact_rationals(h, w):
    rng = np.random.default_rng(h * 100 + w)
    chans = odd_channels(rng, h, w)
    # dyadic half-widths (exact in Fraction): inside a texel, fractional, past the screen
    a = rng.choice([0.25, 0.5, 0.625, 1.0, 1.375, 2.75, 4.5, 40.0], size=(h, w))
    a[0, 0] = np.nan
    got = AS.box_means(chans, a, sums="fixed")
    assert np.isnan(got[0, 0]).all()
    bound = fixed_point_bound(chans)
    for i in range(h):
        for j in range(w):
            if (i, j) == (0, 0):
                continue
            err = exact_errors(got, chans, i, j, a[i, j])
            assert np.all(err <= bound), (i, j, a[i, j], err, bound)


def test_fixed_box_means_at_a_720p_sized_frame():
    # 611 x 1023: F = 61 - 20 = 41 bits, the precision of a 1280 x 720 frame
    h, w = 611, 1023
    assert AS.fixed_point_bits(h, w) == AS.fixed_point_bits(720, 1280) == 41
    rng = np.random.default_rng(5)
    chans = odd_channels(rng, h, w)[..., :4]
    a = np.full((h, w), 9.625)
    a[300, 500] = 0.375
    got = AS.box_means(chans, a, sums="fixed")
    bound = fixed_point_bound(chans)
    for i, j in [(0, 0), (300, 500), (305, 1022), (610, 17), (200, 333)]:
        err = exact_errors(got, chans, i, j, a[i, j])
        assert np.all(err <= bound), (i, j, err, bound)


def test_fixed_box_means_keep_a_flat_footprint_exact():
    # a constant channel: every rectangle's deviation from the pixel is the integer 0, so
    # the mean is the pixel's fixed-point value exactly (a dyadic value: the value itself)
    chans = np.full((9, 14, 2), 0.3125)
    chans[..., 1] = 1.0
    got = AS.box_means(chans, np.full((9, 14), 3.3), sums="fixed")
    assert np.all(got[..., 0] == 0.3125) and np.all(got[..., 1] == 1.0)


def test_fixed_texels_are_rounded_to_within_half_a_step_exactly():
    # a <= 1/2 reads the pixel's own texel: the output is its fixed-point value, with no
    # float sums, so the error is the rounding alone, at most half a step (exact Fractions)
    h, w = 13, 7  # F = 52
    rng = np.random.default_rng(8)
    chans = odd_channels(rng, h, w)[..., :6]
    got = AS.box_means(chans, np.full((h, w), 0.375), sums="fixed")
    bound = half_step(chans)
    scale = AS.fixed_point_scales(chans)
    for i in range(h):
        for j in range(w):
            for c in range(chans.shape[2]):
                x = float(chans[i, j, c])
                assert Fraction(float(got[i, j, c])) == round_half_up(x, scale[c])
                assert abs(Fraction(float(got[i, j, c])) - Fraction(x)) <= Fraction(bound[c])


def test_fixed_rounding_is_exact_at_the_half():
    # x scale = 1/2 - 2^-54 rounds down (floor(y + 1/2) rounded it up), 1/2 rounds up,
    # 1/2 + 2^-53 up; the peak 1.0 sets the scale 2^51 at 3 x 5 (F = 52)
    chans = np.zeros((3, 5, 1))
    chans[0, 0] = 1.0
    chans[1, 1] = (0.5 - 2.0**-54) * 2.0**-51
    chans[1, 2] = 0.5 * 2.0**-51
    chans[1, 3] = (0.5 + 2.0**-53) * 2.0**-51
    chans[2, 0] = (3 - 2.0**-51) * 2.0**-51  # 3 - tiny: down to 3
    chans[2, 1] = -(0.5 - 2.0**-54) * 2.0**-51  # negative: to 0
    chans[2, 2] = -1.5 * 2.0**-51  # -1.5 half up: -1
    assert AS.fixed_point_scales(chans)[0] == 2.0**51
    got = AS.box_means(chans, np.full((3, 5), 0.5), sums="fixed")[..., 0]
    want = np.zeros((3, 5))
    want[0, 0] = 1.0
    want[1, 2:4] = 2.0**-51
    want[2, 0] = 3 * 2.0**-51
    want[2, 2] = -(2.0**-51)
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("h, w", [(9, 14), (5, 3), (611, 1023)])
def test_fixed_box_means_of_a_flat_non_dyadic_channel_are_its_fixed_point_value(h, w):
    # 0.3 is not dyadic: every deviation is the integer 0, so each mean is the texel's
    # rounded value exactly, round_half_up(0.3) (0.7 and 1/3 next to it: one of them rounds
    # up, one down, so floor or truncation instead fails)
    chans = np.empty((h, w, 3))
    chans[..., 0], chans[..., 1], chans[..., 2] = 0.3, 0.7, 1 / 3
    scale = AS.fixed_point_scales(chans)
    got = AS.box_means(chans, np.full((h, w), 3.3), sums="fixed")
    for c in range(3):
        want = round_half_up(float(chans[0, 0, c]), scale[c])
        assert all(Fraction(float(g)) == want for g in np.unique(got[..., c]))
        assert abs(want - Fraction(float(chans[0, 0, c]))) <= Fraction(half_step(chans)[c])


def test_fixed_precision_claim_at_720p_is_two_to_minus_f_of_the_peak():
    # the docstrings' claim: at 1280 x 720 (F = 41) a mean is within half a step, at most
    # 2^-41 of the channel's peak; a peak of exactly 1.0 is below 2^1, so the step is 2^-40
    # and an error of nearly 2^-41 (more than 2^-42) is reached
    h, w = 611, 1023  # F = 41, as at 1280 x 720
    chans = np.full((h, w, 1), 1 / 3)
    chans[0, 0] = 1.0
    chans[5, 5] = (2.0**39 + 0.5 - 2.0**-11) * 2.0**-40  # 2^-11 below half a step
    got = AS.box_means(chans, np.full((h, w), 0.25), sums="fixed")
    errs = [
        abs(Fraction(float(got[i, j, 0])) - Fraction(float(chans[i, j, 0])))
        for i, j in [(5, 5), (7, 9)]
    ]
    assert all(e <= Fraction(2) ** -41 for e in errs)
    assert all(e > Fraction(2) ** -42 for e in errs)  # 1/3: about a third of a step


def test_fixed_box_means_of_tiny_and_subnormal_peaks_match_double_double():
    # peaks below 2^(F - 1023) have no float64 scale: they are summed in double-double
    rng = np.random.default_rng(4)
    chans = np.stack(
        [rng.uniform(size=(5, 7)) * 1e-300, np.full((5, 7), 5e-324), rng.uniform(size=(5, 7))],
        axis=-1,
    )
    chans[0, 0, 1] = 1e-310
    a = np.full((5, 7), 2.0)
    scales = AS.fixed_point_scales(chans)
    assert np.isinf(scales[:2]).all() and np.isfinite(scales[2])
    got = AS.box_means(chans, a, sums="fixed")
    np.testing.assert_array_equal(got[..., :2], AS.box_means(chans[..., :2], a))
    assert (got[..., 0] > 0).all()
    one = AS.box_means(np.array([[[0.3, -1e-300, 5.0]]]), np.array([[3.0]]), sums="fixed")
    assert one[0, 0, 1] == -1e-300 and one[0, 0, 2] == 5.0  # was -0.0 (an inf scale)


@pytest.mark.parametrize(
    "channels",
    [np.ones((3, 4)), np.full((3, 4, 1), np.nan), np.full((3, 4, 1), np.inf), [[["a"]]]],
    ids=["2-D", "NaN", "inf", "strings"],
)
def test_fixed_point_scales_rejects_bad_channels_in_one_line(channels):
    with pytest.raises(ValueError, match="^channels must [^\n]*$"):
        AS.fixed_point_scales(channels)


def test_fixed_point_scales_accepts_lists():
    assert AS.fixed_point_scales([[[1.0, 0.0]]]).tolist() == [2.0**51, 2.0**52]


def test_fixed_point_bits_rejects_frames_too_large_for_int64():
    assert AS.fixed_point_bits(2**30, 2**29) == 1  # H W = 2^59: 60 bits, F = 1
    with pytest.raises(ValueError, match="^height \\* width must be below 2\\^60[^\n]*$"):
        AS.fixed_point_bits(10**10, 10**10)


def test_fixed_point_bits_keep_every_sum_in_int64():
    for h, w in [(1, 1), (720, 1280), (2160, 3840), (8191, 8191)]:
        bits = AS.fixed_point_bits(h, w)
        # |texel| < 2^F, so |deviation| < 2 H W 2^F <= 2^62 and each texel exact in float64
        assert 2 * h * w * 2**bits <= 2**62 and bits <= 52


def test_box_means_rejects_unknown_sums():
    with pytest.raises(ValueError, match="sums"):
        AS.box_means(np.ones((4, 4, 1)), np.ones((4, 4)), sums="int")
