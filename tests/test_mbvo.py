"""MBVO (softrice.obscurance.mbvo) and msm.canonical_representation.

References used here: moments of explicitly constructed discrete distributions (float64),
the known three-point distribution a representation must recover, brute-force sphere volume
fractions, brute-force box means of the moment channels, the smoothness of
``softrice.reference.exhaustive_obscurance``, and analytic facts (camera-facing plane = 0.5,
depth step sides).
"""

from __future__ import annotations

import doctest

import numba
import numpy as np
import pytest
from obscurance_cases import brute_box_mean, linear_depth_ramp, roughness
from obscurance_cases import floor_case as tilted_floor
from peer_msm import texel_set

from softrice import msm
from softrice.obscurance import area_sampling as AS
from softrice.obscurance import mbvo as M
from softrice.obscurance._common import focal_pixels, pixel_radius

FOV = 60.0
DTYPES = (np.float32, np.float64)
FOOTPRINTS = AS.FOOTPRINTS


def moments_of(z, w):
    z, w = np.asarray(z, float), np.asarray(w, float)
    return np.array([(w * z**j).sum() for j in range(1, 5)])


# --------------------------------------------------------------------------- canonical rep.


def test_recovers_a_known_three_point_distribution():
    z = np.array([0.2, 0.45, 0.8])
    w = np.array([0.3, 0.5, 0.2])
    b = moments_of(z, w)
    for k in range(3):
        zs, ws = msm.canonical_representation(b, z[k], alpha=0.0, dtype=np.float64)
        order = np.argsort(zs)
        # a regular 3x3 solve in float64 with condition ~1e3: 1e-10 absolute
        np.testing.assert_allclose(zs[order], z, atol=1e-10)
        np.testing.assert_allclose(ws[order], w, atol=1e-10)
        assert zs[0] == z[k]  # the pinned point comes first


@pytest.mark.parametrize("alpha", [0.0, 3e-5])
def test_weights_reproduce_all_five_moments(alpha):
    rng = np.random.default_rng(0)
    n = 200
    pts = rng.uniform(0.05, 0.95, size=(n, 6))
    wts = rng.dirichlet(np.ones(6), size=n)
    b = np.stack([moments_of(p, q) for p, q in zip(pts, wts, strict=True)])
    pin = rng.uniform(0.0, 1.0, size=n)
    zs, ws = msm.canonical_representation(b, pin, alpha=alpha, dtype=np.float64)
    biased = (1 - alpha) * b + alpha * 0.5
    assert np.all(ws >= 0)
    np.testing.assert_allclose(ws.sum(-1), 1.0, atol=1e-9)
    for j in range(1, 5):
        # six-point distributions are well inside the moment space; Hankel condition
        # numbers up to ~1e8 leave ~1e-8 of float64's 1e-16
        np.testing.assert_allclose((ws * zs**j).sum(-1), biased[:, j - 1], atol=1e-7)
    np.testing.assert_array_equal(zs[:, 0], pin)


def test_singular_moments():
    # a single point: one support with weight 1
    zs, ws = msm.canonical_representation(msm.moments(0.3, np.float64), 0.6, alpha=0.0)
    np.testing.assert_allclose(zs[1:], 0.3)
    np.testing.assert_allclose(ws, [0.0, 1.0, 0.0])
    # two points: the two nodes, pinned point unused
    b = moments_of([0.2, 0.7], [0.25, 0.75])
    zs, ws = msm.canonical_representation(b, 0.4, alpha=0.0, dtype=np.float64)
    np.testing.assert_allclose(zs[1:], [0.2, 0.7], atol=1e-7)  # sqrt of a ~eps discriminant
    np.testing.assert_allclose(ws, [0.0, 0.25, 0.75], atol=1e-7)
    # NaN moments: NaN out, no exception
    zs, ws = msm.canonical_representation(np.full(4, np.nan), 0.5)
    assert np.isnan(zs).all() and np.isnan(ws).all()


def test_float32_representation_and_shapes():
    b = moments_of([0.2, 0.45, 0.8], [0.3, 0.5, 0.2]).astype(np.float32)
    zs, ws = msm.canonical_representation(np.broadcast_to(b, (2, 3, 4)), np.float32(0.45))
    assert zs.shape == ws.shape == (2, 3, 3) and zs.dtype == ws.dtype == np.float32
    # float32 (eps 6e-8) with Hankel condition ~1e3 and bias 3e-5: 1e-3 absolute
    np.testing.assert_allclose(np.sort(zs[0, 0]), [0.2, 0.45, 0.8], atol=1e-3)
    with pytest.raises(ValueError):
        msm.canonical_representation(np.ones(3), 0.5)
    with pytest.raises(ValueError):
        msm.canonical_representation(b, 0.5, alpha=2.0)


@pytest.mark.parametrize("alpha", [3e-5, 3e-6])
def test_float32_representation_matches_float64_on_filtered_texels(alpha):
    """MBVO's float32 path: on 20,001 filtered texels (mixtures of 1-4 depth clusters, seed
    5) the expectation of a ramp through the pinned support, sum_i w_i f(z_i), differs from
    float64 arithmetic on the same float32 moments by > 0.01 on at most 0.1 % of them; the
    weights are finite, in [0, 1] and sum to 1."""
    b, z, _ = texel_set(20_001, seed=5)
    b32, z32 = b.astype(np.float32), z.astype(np.float32)
    zs, ws = msm.canonical_representation(b32, z32, alpha=alpha)
    assert zs.dtype == ws.dtype == np.float32
    assert np.all(np.isfinite(zs)) and np.all((ws >= 0) & (ws <= 1))
    np.testing.assert_array_equal(zs[:, 0], z32)
    assert np.max(np.abs(ws.sum(-1, dtype=np.float64) - 1)) < 1e-4
    z64, w64 = msm.canonical_representation(b32, z32, alpha=alpha, dtype=np.float64)
    half_width = 10.0 ** np.random.default_rng(1).uniform(-4, -2, z.shape)

    def ramp(zs, ws):  # 1 below z_p - h, 0 above z_p + h, linear between
        f = np.clip((z[:, None] + half_width[:, None] - zs) / (2 * half_width[:, None]), 0, 1)
        return np.sum(ws * f, axis=-1)

    assert np.mean(np.abs(ramp(zs.astype(float), ws.astype(float)) - ramp(z64, w64)) > 0.01) <= 1e-3


# --------------------------------------------------------------------------- occupancy


def test_occupancy_ramps():
    d, r = 3.0, 0.2
    z = np.array([2.0, 2.8, 2.9, 3.0, 3.1, 3.2, 4.0])
    np.testing.assert_allclose(M.occupancy(z, d, r, "continuous"), [1, 1, 0.75, 0.5, 0.25, 0, 0])
    # the slide's f jumps at both ends: 1 -> 0 at z_a, 1 -> 0 at z_b
    np.testing.assert_allclose(M.occupancy(z, d, r, "slide"), [1, 0, 0.25, 0.5, 0.75, 1, 0])


def test_sphere_occupancy_is_the_volume_fraction_behind_z():
    rng = np.random.default_rng(1)
    p = rng.uniform(-1, 1, size=(400000, 3))
    p = p[(p * p).sum(1) < 1]
    d, r = 3.0, 0.5
    for t in (-0.7, -0.2, 0.0, 0.4, 0.9):
        z = d + t * r
        frac = np.mean(d + r * p[:, 2] > z)
        # Monte Carlo with ~2e5 points: standard error <= 1.2e-3, 5 sigma
        assert float(M.occupancy(z, d, r, "sphere")) == pytest.approx(frac, abs=6e-3)


# --------------------------------------------------------------------------- mbvo


def plane(h=54, w=96, depth=3.0):
    return np.full((h, w), depth)


@pytest.mark.parametrize("footprint", FOOTPRINTS)
@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("ramp", M.RAMPS)
@pytest.mark.parametrize("warp", M.WARPS)
@pytest.mark.parametrize("pin", M.PINS)
def test_camera_facing_plane_gives_one_half(dtype, ramp, warp, pin, footprint):
    o = M.mbvo(plane(), 0.3, FOV, ramp=ramp, warp=warp, pin=pin, footprint=footprint, dtype=dtype)
    assert o.dtype == np.float32
    # one depth at u = 1/2 plus the bias's alpha/2 at u = 0 and 1 (f = 1 and 0): exactly 0.5
    # in float64. float32 rounds the biased variance alpha/4 ~ 7.5e-7 to a few %, and its
    # near-singular fit moves the node at d by ~4e-5 in u: 1e-5 of O for the depth and log
    # warps. The reciprocal warp (dz/du = 20 m at the plane) also moves 2e-3 of mass to a node
    # behind the chord (measured 2.2e-3 for the slide ramp): 3e-3 there.
    if dtype == np.float64:
        tol = 1e-9
    else:
        tol = 3e-3 if warp == "reciprocal" else 1e-4
    np.testing.assert_allclose(o[8:-8, 8:-8], 0.5, atol=tol)


@pytest.mark.parametrize("footprint", FOOTPRINTS)
@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("radius", [1e-7, 0.05, 0.3, 1e3, 1e7])
@pytest.mark.parametrize("ramp", M.RAMPS)
def test_range_and_no_nan_on_hard_input(dtype, radius, ramp, footprint):
    rng = np.random.default_rng(5)
    blocks = rng.uniform(0.05, 200.0, size=(6, 12))
    z = np.kron(blocks, np.ones((9, 8)))  # depth discontinuities everywhere
    z[:, :4] = 2.0  # flat strip: one-point footprints
    o = M.mbvo(z, radius, FOV, ramp=ramp, footprint=footprint, dtype=dtype)
    assert not np.isnan(o).any()
    assert o.min() >= 0.0 and o.max() <= 1.0


@pytest.mark.parametrize("footprint", FOOTPRINTS)
def test_subpixel_radius_gives_the_step_function_of_the_pixel(footprint):
    z = np.random.default_rng(6).uniform(1.0, 5.0, size=(20, 30))
    o = M.mbvo(z, 1e-6, FOV, footprint=footprint)
    # the footprint is the pixel itself: one depth d, f(d) = 0.5 (up to the 1e-9 bias)
    np.testing.assert_allclose(o, 0.5, atol=1e-6)


@pytest.mark.parametrize("footprint", FOOTPRINTS)
def test_empty_background_is_nan_only_at_empty_pixels(footprint):
    z = plane()
    z[:, 48:] = 5.0
    z[:10] = np.nan
    z[30:35, 60:70] = np.nan
    o = M.mbvo(z, 0.2, FOV, footprint=footprint)
    np.testing.assert_array_equal(np.isnan(o), np.isnan(z))
    assert o[10, 20] < 0.45  # open space next to the empty band


@pytest.mark.parametrize("footprint", FOOTPRINTS)
@pytest.mark.parametrize("ramp", M.RAMPS)
@pytest.mark.parametrize("dtype", DTYPES)
def test_depth_step_sides(ramp, dtype, footprint):
    near, far, r = 2.0, 3.0, 0.1
    z = plane(54, 96, near)
    z[:, 48:] = far
    o = M.mbvo(z, r, FOV, ramp=ramp, footprint=footprint, dtype=dtype)
    r_px = r * focal_pixels(54, FOV) / near
    row = o[27]
    near_side = row[int(48 - r_px) : 48]
    far_side = row[48 : int(48 + r_px / 2)]
    # exact: 0.5 (1 - c) on the near side (in [0, 0.5]), 0.5 (1 - c') + c' on the far side;
    # 1e-4 allows float32's near-singular fits
    assert near_side.max() <= 0.5 + 1e-4 and near_side.min() < 0.45
    assert far_side.min() >= 0.5 - 1e-4 and far_side.max() > 0.55


@pytest.mark.parametrize("footprint", FOOTPRINTS)
def test_two_depth_footprint_is_represented_exactly(footprint):
    """A footprint with exactly two depths is the two-point (singular) case: MBVO's E_S(f)
    is then the exact mean of f over the footprint's depths."""
    near, far, r = 2.0, 2.05, 0.1  # far side *inside* the chord of the near pixels
    z = plane(32, 64, near)
    z[:, 32:] = far
    t = M.mbvo_terms(z, r, FOV, alpha=0.0, footprint=footprint)
    o = M.mbvo(z, r, FOV, alpha=0.0, footprint=footprint)
    i, j = 16, 30
    b = t["b"][i, j]
    wp = t["warp"]
    u_near, u_far = wp.to_u(near), wp.to_u(far)
    w_far = (b[0] - u_near) / (u_far - u_near)  # fraction of the footprint at the far depth
    f = M.occupancy(np.array([near, far]), near, r)
    expected = (1 - w_far) * f[0] + w_far * f[1]
    # float64, two-point guard with nodes from a sqrt of a ~eps-relative discriminant
    assert o[i, j] == pytest.approx(expected, abs=1e-5)


@pytest.mark.parametrize("radius", [0.2, 0.5])  # mip levels 0.3 .. 2.2 and 1.6 .. 3.5
@pytest.mark.parametrize("footprint", FOOTPRINTS)
def test_float32_and_float64_agree_on_a_tilted_plane(footprint, radius):
    z = linear_depth_ramp()  # 61 x 97: the mip levels fold odd rows and columns
    o64 = M.mbvo(z, radius, FOV, footprint=footprint, dtype=np.float64)
    o32 = M.mbvo(z, radius, FOV, footprint=footprint, dtype=np.float32)
    # a linear ramp under a footprint whose mean is the pixel: the depths' mean is d and the
    # footprint's depth range, 10x the chord and more, makes f a step at d: O = 0.5 up to
    # rounding (away from the border). Texels placed uniformly put the mean off d: ~0.09.
    np.testing.assert_allclose(o64[10:-10, 10:-10], 0.5, atol=1e-6)
    # float32 moments of u with sigma_u ~ 1e-2 keep ~3 digits of d33: within 0.02
    assert np.abs(o64 - o32)[10:-10, 10:-10].max() < 0.02


@pytest.mark.parametrize(
    "kwargs",
    [
        {"view_depth": np.ones(5)},
        {"view_depth": np.zeros((4, 4))},
        {"radius": -1.0},
        {"fov_y": 200.0},
        {"ramp": "steep"},
        {"pin": "middle"},
        {"warp": "sqrt"},
        {"alpha": 2.0},
        {"dtype": np.float16},
        {"level_bias": 100.0},
        {"footprint": "gauss"},
    ],
)
def test_bad_input_raises_value_error(kwargs):
    args = {"view_depth": np.ones((4, 4)), "radius": 0.1, "fov_y": FOV}
    args.update(kwargs)
    with pytest.raises(ValueError):
        M.mbvo(args.pop("view_depth"), args.pop("radius"), args.pop("fov_y"), **args)


# --------------------------------------------------------------------------- footprint="sat"


def test_sat_moments_are_box_moments():
    rng = np.random.default_rng(7)
    z = rng.uniform(1.0, 9.0, size=(24, 40))
    z[:5, :7] = np.nan  # empty texels: moments of the covered ones, coverage below 1
    b, coverage, wp, half = M.footprint_moments(z, 0.3, FOV, footprint="sat")
    np.testing.assert_array_equal(half, AS.SAT_HALF_WIDTH * pixel_radius(z, 0.3, FOV))
    covered = ~np.isnan(z)
    u = np.where(covered, wp.to_u(np.where(covered, z, 1.0)), 0.0)
    chans = np.stack([covered * u**k for k in range(5)], axis=-1)
    for i, j in [(6, 8), (0, 39), (23, 0), (12, 20), (5, 3)]:
        m = brute_box_mean(chans, i, j, half[i, j])
        # float64, u in [1/16, 15/16]: rounding ~1e-16 per term of <= 960 terms
        np.testing.assert_allclose(b[i, j], m[1:] / m[0], rtol=1e-12)
        assert coverage[i, j] == pytest.approx(m[0], abs=1e-14)
    assert coverage[5, 3] < 0.9  # just below the empty corner


@pytest.fixture(scope="module")
def floor_case():
    return tilted_floor()


# As in test_area_sampling: the exact integral over nearest texels has max |second
# difference| 1.2e-3 here (disk edges crossing texels); "no banding" = at most 4 times that.
# Measured (python tests/obscurance_cases.py): sat 1.9x / 2.4x in float64 / float32 (the
# pinned weight follows the discrete depth histogram as the square's edges cross texels),
# mip 28x / 27x (the periodic between-block variance).
BANDING = 4.0


@pytest.mark.parametrize("dtype", DTYPES)
def test_sat_tilted_plane_has_no_banding(floor_case, dtype):
    z, r, rows, ref_rough = floor_case
    o = M.mbvo(z, r, FOV, footprint="sat", dtype=dtype)
    assert roughness(o, rows) < BANDING * ref_rough


def test_mip_tilted_plane_bands(floor_case):
    """Documents the mip lookup's artefact: the same check fails for footprint='mip'."""
    z, r, rows, ref_rough = floor_case
    assert roughness(M.mbvo(z, r, FOV, footprint="mip"), rows) > BANDING * ref_rough


def test_sat_is_the_same_for_any_thread_count():
    rng = np.random.default_rng(8)
    z = np.kron(rng.uniform(1.0, 9.0, (6, 9)), np.ones((7, 7)))
    n = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = M.mbvo(z, 0.3, FOV, footprint="sat")
    finally:
        numba.set_num_threads(n)
    np.testing.assert_array_equal(M.mbvo(z, 0.3, FOV, footprint="sat"), one)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_16_bit_storage_keeps_a_flat_plane_at_one_half(dtype):
    # A camera-facing plane (constant depth) next to a farther strip. With 16-bit moments
    # (msm.quantize: 1/65535 steps after the optimized transform) the texels of the plane
    # all hold the same rounded moments, which are no longer exactly those of one depth;
    # the alpha = 3e-5 bias and the guards keep O within 1e-5 of 0.5 (measured 5.7e-6,
    # 8e-6 in float32); a sign or decoding error moves it by >= 1e-2.
    z = np.full((40, 60), 2.0)
    z[:, :5] = 3.0
    o = M.mbvo(z, 0.1, FOV, storage="msm16", dtype=dtype)
    assert np.abs(o[5:-5, 20:-5] - 0.5).max() < 1e-5
    with pytest.raises(ValueError, match="storage"):
        M.mbvo(z, 0.1, FOV, storage="half")


def test_docstring_examples():
    assert doctest.testmod(M, raise_on_error=False).failed == 0


# --------------------------------------------------------------------------- fixed-point sums


# The int64 fixed-point tables round each channel to within 2^-41 of its peak (at 720p;
# finer at these sizes) instead of keeping ~106 bits. Measured on the sushi bar at
# 1280 x 720 (python benchmarks/mbvo_sums.py): float64 MBVO moves by at most 1.6e-4 (99.99 %
# of pixels below 4.5e-5), float32 MBVO not at all. On this test's inputs float64 MBVO moves
# by at most 3.0e-8 (0 in float32); 8 fewer fractional bits move it by 8.9e-7, 15 fewer by
# 9.3e-4, so SUMS_BOUND = 1e-7 fails both.
SUMS_BOUND = 1e-7


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("ramp", M.RAMPS)
def test_fixed_sums_stay_within_the_bound_of_double_double(floor_case, dtype, ramp):
    rng = np.random.default_rng(21)
    # blocks of depths over two decades, a few empty, at an odd size, plus a tilted floor
    z = np.kron(rng.uniform(0.5, 50.0, (9, 14)), np.ones((7, 9)))[:61, :123]
    z[rng.uniform(size=z.shape) < 0.01] = np.nan
    floor, r, _, _ = floor_case
    for depth, radius in ((z, 0.8), (floor, r)):
        fixed = M.mbvo(depth, radius, FOV, ramp=ramp, dtype=dtype, sums="fixed")
        dd = M.mbvo(depth, radius, FOV, ramp=ramp, dtype=dtype, sums="double-double")
        np.testing.assert_array_equal(np.isnan(fixed), np.isnan(depth))
        if dtype == np.float32:  # float32 MBVO does not move at all
            np.testing.assert_array_equal(fixed, dd)
        else:
            assert np.nanmax(np.abs(fixed - dd)) <= SUMS_BOUND


def test_fixed_sums_are_the_default_and_double_double_is_available():
    assert M.SUMS == "fixed"
    with pytest.raises(ValueError, match="sums"):
        M.mbvo(np.full((4, 5), 2.0), 0.3, FOV, sums="float")


@pytest.mark.parametrize("dtype", DTYPES)
def test_moments_kernels_equal_the_public_functions_bit_for_bit(dtype):
    # footprint_moments builds its channels and divides in kernels: the same bits as
    # stacking the channels in NumPy, footprint_means and dividing there
    rng = np.random.default_rng(31)
    z = np.kron(rng.uniform(0.5, 40.0, (7, 11)), np.ones((5, 7)))[:33, :71]
    z[rng.uniform(size=z.shape) < 0.05] = np.nan
    b, coverage, wp, _ = M.footprint_moments(z, 0.6, FOV, dtype=dtype)
    covered = ~np.isnan(z)
    u = np.where(covered, wp.to_u(np.where(covered, z, 1.0)), 0.0).astype(dtype)
    c = covered.astype(dtype)
    u2 = u * u
    chans = np.stack([c, c * u, c * u2, c * u2 * u, c * u2 * u2], axis=-1)
    m, _ = AS.footprint_means(chans, pixel_radius(z, 0.6, FOV), dtype, sums="fixed")
    with np.errstate(divide="ignore", invalid="ignore"):
        want_b = np.where(covered[..., None], m[..., 1:] / m[..., :1], np.nan)
    np.testing.assert_array_equal(b, want_b.astype(dtype))
    np.testing.assert_array_equal(coverage, np.where(covered, m[..., 0], np.nan).astype(dtype))


@pytest.mark.parametrize("ramp", M.RAMPS)
def test_expectation_kernel_equals_occupancy_bit_for_bit(ramp):
    rng = np.random.default_rng(32)
    z = np.kron(rng.uniform(0.5, 40.0, (7, 11)), np.ones((5, 7)))[:33, :71].astype(np.float32)
    z[rng.uniform(size=z.shape) < 0.05] = np.nan
    t = M.mbvo_terms(z, 0.6, FOV)
    f = M.occupancy(t["z"], z[..., None], 0.6, ramp)
    with np.errstate(invalid="ignore"):
        o = np.clip(t["coverage"] * (t["w"].astype(np.float64) * f).sum(axis=-1), 0.0, 1.0)
    want = np.where(np.isnan(z), np.nan, o).astype(np.float32)
    np.testing.assert_array_equal(M.mbvo(z, 0.6, FOV, ramp=ramp), want)
