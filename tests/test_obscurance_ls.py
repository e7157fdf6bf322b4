"""Line-sampled volumetric obscurance (softrice.obscurance.line_sampling) and its exhaustive
reference (softrice.reference.exhaustive_obscurance): analytic cases (flat plane, empty
background, a lone pixel, a depth step, a tilted plane), float64 NumPy brute force of both
definitions, the reference's convergence in k, line sampling's 1 / sqrt(N) convergence to it,
determinism and input checks."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

import softrice as sr
from softrice.obscurance import default_radius
from softrice.obscurance.line_sampling import (
    PATTERNS,
    disk_samples,
    line_sampling,
    pattern_index,
    rotation_angle,
)
from softrice.reference import exhaustive_obscurance

FOV = 90.0  # focal length in pixels = H / 2: easy numbers


def focal(height: int) -> float:
    return 0.5 * height / math.tan(math.radians(FOV) / 2)


def quadrature_bound(steps: float, kept: float = 1.0) -> float:
    """Worst-case error of the reference's O for a pixel whose integrand v f is smooth inside
    grid-cell-aligned regions (f piecewise constant there: texel edges are cell edges), with
    h = 1 / steps the grid step in unit-disk coordinates and ``kept`` the kept share of the
    disk's volume.

    Rim: only cells within h / sqrt(2) (half a diagonal) of the unit circle can be wrongly in
    or out; that band has area <= 2 pi * 2 h / sqrt(2) and on it v <= sqrt(sqrt(2) h), so its
    error in int v dA is <= 2 sqrt(2) pi 2^(1/4) h^1.5 = 10.6 h^1.5. Inside, the midpoint
    rule errs by <= h^4 / 24 |Laplacian| per cell, |Laplacian v| <= 2 (1 - rho^2)^(-3/2):
    integrated up to h / sqrt(2) from the rim, <= 0.44 h^1.5. So numerator N (0 <= f <= 1)
    and denominator D each err by <= E = 11.1 h^1.5, and |dO| <= E (1 + O) / (D - E) with
    D = kept * 2 pi / 3.
    """
    e = 11.1 * (1.0 / steps) ** 1.5
    return e * 2.0 / (kept * 2.0 * math.pi / 3.0 - e)


# ---------------------------------------------------------------- independent brute force


def brute_reference(depth, big_r, k):
    """The midpoint rule of the reference's definition, one pixel at a time, in NumPy."""
    h, w = depth.shape
    out = np.full((h, w), np.nan)
    for i in range(h):
        for j in range(w):
            d = depth[i, j]
            if np.isnan(d):
                continue
            r = big_r * focal(h) / d
            n = int(np.ceil(r * k))
            a, b = np.meshgrid(np.arange(-n, n + 1), np.arange(-n, n + 1))
            inside = (a * a + b * b) < (r * k) ** 2
            x, y = j + 0.5 + a[inside] / k, i + 0.5 + b[inside] / k
            col, row = np.floor(x).astype(int), np.floor(y).astype(int)
            keep = (col >= 0) & (col < w) & (row >= 0) & (row < h)
            rho2 = (a[inside] ** 2 + b[inside] ** 2)[keep] / (r * k) ** 2
            out[i, j] = chord_average(d, depth[row[keep], col[keep]], np.sqrt(1 - rho2), big_r)
    return out


def chord_average(d, z, v, big_r, normalization="ratio"):
    """sum v f / sum v (or / (2/3 per chord): "expected"), f the occupied fraction of each
    chord (empty texel: 0)."""
    with np.errstate(invalid="ignore"):
        f = np.clip((d + v * big_r - z) / (2 * v * big_r), 0.0, 1.0)
    f = np.where(np.isnan(z), 0.0, f)
    weight = np.sum(v) if normalization == "ratio" else 2 / 3 * len(v)
    return float(np.sum(v * f) / weight) if weight > 0 else 0.5


def brute_line_sampling(depth, big_r, samples, seed, rotate, normalization="ratio"):
    h, w = depth.shape
    out = np.full((h, w), np.nan)
    for i in range(h):
        for j in range(w):
            d = depth[i, j]
            if np.isnan(d):
                continue
            m = pattern_index(seed, i, j) if rotate else 0
            p = disk_samples(samples, seed * PATTERNS + m)
            v = np.sqrt(1 - np.sum(p * p, axis=1))
            t = rotation_angle(seed, i, j) if rotate else 0.0
            q = p @ np.array([[math.cos(t), math.sin(t)], [-math.sin(t), math.cos(t)]])
            r = big_r * focal(h) / d
            col = np.floor(j + 0.5 + r * q[:, 0]).astype(int)
            row = np.floor(i + 0.5 + r * q[:, 1]).astype(int)
            keep = (col >= 0) & (col < w) & (row >= 0) & (row < h)
            z = depth[row[keep], col[keep]]
            out[i, j] = chord_average(d, z, v[keep], big_r, normalization)
    return out


def heightfield(h, w, seed, lo=2.0, hi=3.0, empty=0.1):
    """Random depths in [lo, hi] with a few empty pixels."""
    rng = np.random.default_rng(seed)
    d = rng.uniform(lo, hi, (h, w))
    d[rng.random((h, w)) < empty] = np.nan
    return d


# ---------------------------------------------------------------- analytic cases


def test_constant_plane_is_one_half_everywhere():
    d = np.full((40, 48), 2.0, np.float32)
    # Every chord is centred on the surface: f = vR / (2 vR) = 1/2 at every point and sample
    # (off-screen ones are dropped, which leaves 1/2), so the only error is rounding.
    ref = exhaustive_obscurance(d, 0.5, FOV)
    assert np.max(np.abs(ref - 0.5)) <= 1e-12
    ls = line_sampling(d, 0.5, FOV, samples=64)
    assert ls.dtype == np.float32 and ls.shape == d.shape
    np.testing.assert_array_equal(ls, 0.5)  # 0.5 (1 + 1e-16) rounds to 0.5 in float32


def test_empty_pixels_are_nan_and_a_lone_pixel_sees_mostly_open_space():
    d = np.full((41, 41), np.nan)
    d[20, 20] = 2.0
    big_r = 0.5  # r_px = 0.5 * 20.5 / 2 = 5.125
    r = big_r * focal(41) / 2.0
    ref = exhaustive_obscurance(d, big_r, FOV, steps_per_radius=600)
    ls = line_sampling(d, big_r, FOV, samples=2000, rotate=False)
    for o in (ref, ls):
        assert np.isnan(o).sum() == d.size - 1
    # Only the pixel's own texel is occupied (f = 1/2 there), the rest is open:
    # O = 0.5 int_texel v dA / int_disk v dA, int_disk v dA = 2 pi r^2 / 3.
    x = (np.arange(2000) + 0.5) / 2000 - 0.5  # a fine midpoint rule on the smooth square
    xx, yy = np.meshgrid(x, x)
    texel = np.mean(np.sqrt(1 - (xx**2 + yy**2) / r**2))
    expected = 0.5 * texel / (2 * math.pi * r**2 / 3)
    assert abs(ref[20, 20] - expected) <= quadrature_bound(600) * expected
    p = disk_samples(2000, 0 * PATTERNS)  # rotate=False: pattern 0 of seed 0
    v = np.sqrt(1 - np.sum(p * p, axis=1))
    own = np.all((r * p >= -0.5) & (r * p < 0.5), axis=1)  # floor(j + 0.5 + r p) == j
    np.testing.assert_allclose(ls[20, 20], 0.5 * v[own].sum() / v.sum(), rtol=1e-6)


def cap(t):
    """Volume fraction of the unit sphere beyond a plane at distance t from its centre."""
    return (1 - t) ** 2 * (2 + t) / 4


def test_depth_step_matches_the_sphere_cap_formula():
    h, w = 41, 60
    d = np.full((h, w), 1.0)
    d[:, 30:] = 2.5  # far side 1.5 m behind: more than R = 0.5 behind the near side
    big_r, steps = 0.5, 200  # bound 3.8e-3; the area-segment formula would be off by 0.04
    ref = exhaustive_obscurance(d, big_r, FOV, steps_per_radius=steps)
    ls = line_sampling(d, big_r, FOV, samples=4096)
    i = 20  # disks stay on screen: r_px = 10.25 (near), 4.1 (far)
    tol = quadrature_bound(steps)  # f is 0, 1/2 or 1 on half planes whose edge is a cell edge
    for j in range(18, 36):
        r = big_r * focal(h) / d[i, j]
        t = abs(30 - (j + 0.5)) / r
        c = cap(min(t, 1.0))
        expected = 0.5 * (1 - c) if j < 30 else 0.5 * (1 - c) + c
        assert abs(ref[i, j] - expected) <= tol, (j, ref[i, j], expected)
        # line sampling, 4096 samples: f in [0, 1] so the ratio estimator's standard deviation
        # is <= sqrt(E v^2 / 4) / E v / sqrt(N) = 0.53 / 64; allow 5 of them.
        assert abs(ls[i, j] - expected) <= tol + 5 * 0.53 / 64, (j, ls[i, j], expected)


def tilted_plane(h, w, alpha_deg, c):
    """View depth of the plane n . X = c, n = (sin a, 0, cos a), seen by the FOV camera:
    the ray through window (x, y) is ((x - w/2) / f, (h/2 - y) / f, 1) per unit depth."""
    a = math.radians(alpha_deg)
    x = np.arange(w) + 0.5
    z = c / (math.sin(a) * (x - w / 2) / focal(h) + math.cos(a))
    return np.repeat(z[None, :], h, axis=0), a


def tilt_bound(d, g, r, big_r):
    """Upper bound on 0.5 - O for a tilted plane (O never exceeds 0.5 there).

    1 / z is affine on the screen: z(u) = d / (1 + g u), u the offset in pixels. Its linear
    part d (1 - g u) gives exactly 1/2 (the texel grid and the disk are point-symmetric about
    the pixel centre and f(u) + f(-u) = 1). The rest, e = d (g u)^2 / (1 + g u) >= 0, pushes
    every chord back: f drops by <= e / (2 v R), v f by <= e / (2 R). Texel centres are within
    c = 1 / sqrt(2) of the point they serve, so int e dA <= d g^2 int (|u| + c)^2 dA / (1 - |g|
    (r + c)); divided by int v dA = 2 pi r^2 / 3 this is 3 (r^2/4 + 2 c r/3 + c^2/2).
    """
    c = math.sqrt(0.5)
    spread = 3 * (r * r / 4 + 2 * c * r / 3 + c * c / 2)
    return d * g * g / (2 * big_r) * spread / (1 - abs(g) * (r + c))


def test_tilted_plane_is_one_half_to_second_order():
    h, w = 48, 64
    d, a = tilted_plane(h, w, 30.0, 3.0)  # depths 3.0 .. 15
    big_r, steps = 0.3, 200
    ref = exhaustive_obscurance(d, big_r, FOV, steps_per_radius=steps)
    ls = line_sampling(d, big_r, FOV, samples=8192)
    i = h // 2
    for j in range(8, w - 8):  # disks (r_px < 3.3) stay on screen
        r = big_r * focal(h) / d[i, j]
        g = d[i, j] * math.sin(a) / (3.0 * focal(h))  # d * d(1/z)/dx
        bound = tilt_bound(d[i, j], g, r, big_r)
        q = quadrature_bound(steps)  # texel edges are cell edges; f is smooth inside a texel
        assert -q <= 0.5 - ref[i, j] <= bound + q, (j, ref[i, j], bound)
        noise = 5 * 0.53 / math.sqrt(8192)  # see test_depth_step_...
        assert -noise <= 0.5 - ls[i, j] <= bound + noise, (j, ls[i, j], bound)
    assert np.max(np.abs(ref[i, 8:-8] - 0.5)) > 1e-4  # the second-order effect is there


# ---------------------------------------------------------------- the reference's accuracy


def test_reference_equals_a_numpy_brute_force():
    d = heightfield(9, 11, seed=3)
    for k in (1, 3, 5):
        ref = exhaustive_obscurance(d, 0.6, FOV, subdivisions=k)
        # same points, different summation order: float64 rounding only
        np.testing.assert_allclose(ref, brute_reference(d, 0.6, k), rtol=0, atol=1e-12)
    # the default: per pixel the smallest odd k with r_px k >= 16
    r = 0.6 * focal(9) / d
    k = np.ceil(16 / r)
    k += 1 - k % 2
    ref = exhaustive_obscurance(d.astype(np.float32), 0.6, FOV)
    expect = brute_reference(d.astype(np.float32).astype(np.float64), 0.6, int(np.nanmax(k)))
    mask = ~np.isnan(d) & (k == np.nanmax(k))
    np.testing.assert_allclose(ref[mask], expect[mask], rtol=0, atol=1e-12)


def test_reference_converges_in_k():
    d = heightfield(20, 24, seed=5)  # r_px 3.3 .. 5, every texel within R of its neighbours
    o = [exhaustive_obscurance(d, 1.0, FOV, subdivisions=k) for k in (5, 15, 45)]
    default = exhaustive_obscurance(d, 1.0, FOV)  # r_px k >= 16
    fine = exhaustive_obscurance(d, 1.0, FOV, steps_per_radius=48)
    interior = np.zeros(d.shape, bool)
    interior[6:-6, 6:-6] = ~np.isnan(d[6:-6, 6:-6])  # whole disks on screen
    d1 = np.abs(o[0] - o[1])[interior]
    d2 = np.abs(o[1] - o[2])[interior]
    # quadrature_bound's worst case (0.2 at k = 5) assumes every rim cell errs the same way;
    # they alternate, and the observed error falls about 9x per factor 3 in k (order 2).
    # Assert at least first order (3x) and small absolute bounds: r_px k >= 16 (the default)
    # is good to ~1e-3 (observed 9.4e-4 on this rough heightfield, border pixels included),
    # five times below the RMSE of 1000 line samples (~1e-2) the lessons compare with it.
    assert np.sqrt(np.mean(d1**2)) >= 3 * np.sqrt(np.mean(d2**2))
    assert np.max(d1) <= 1e-3 and np.max(d2) <= 1e-4
    assert np.nanmax(np.abs(default - fine)) <= 2e-3


# ---------------------------------------------------------------- line sampling


def test_line_sampling_equals_a_numpy_brute_force():
    d = heightfield(12, 14, seed=7)
    for rotate in (False, True):
        for n in (1, 10, 100):
            for norm in ("ratio", "expected"):
                ls = line_sampling(d, 0.6, FOV, samples=n, seed=11, rotate=rotate,
                                   normalization=norm)  # fmt: skip
                expect = brute_line_sampling(d, 0.6, n, 11, rotate, norm)
                # float64 inside, float32 result: half a float32 ulp at 1 is 6e-8
                np.testing.assert_allclose(ls, expect, rtol=0, atol=1e-7)


def test_float32_depths_give_the_bits_of_the_same_depths_in_float64():
    # the kernel gathers from float32 depths as stored and widens each one exactly
    d = heightfield(13, 17, seed=3).astype(np.float32)
    d[4, 5] = np.nan
    for norm in ("ratio", "expected"):
        narrow = line_sampling(d, 0.6, FOV, samples=33, seed=5, normalization=norm)
        wide = line_sampling(d.astype(np.float64), 0.6, FOV, samples=33, seed=5,
                             normalization=norm)  # fmt: skip
        assert narrow.tobytes() == wide.tobytes()
        assert np.isnan(narrow[4, 5]) and np.isfinite(narrow).sum() > 100


def pits(n=5, spacing=9, depth=0.3):
    """A plane at 2 m with n x n pits of 3 x 3 texels, ``depth`` deep, ``spacing`` apart."""
    size = n * spacing
    d = np.full((size, size), 2.0)
    centres = np.arange(n) * spacing + spacing // 2
    for c in centres:
        for e in centres:
            d[c - 1 : c + 2, e - 1 : e + 2] += depth
    return d, [(c, e) for c in centres for e in centres]


def disk_means(d, big_r, i, j, steps=15):
    """The midpoint rule over pixel (i, j)'s disk (steps odd: no point on a texel edge): the
    area mean of f and the v-weighted mean (the exact obscurance)."""
    r = big_r * focal(d.shape[0]) / d[i, j]
    n = int(np.ceil(r * steps))
    x, y = np.meshgrid(np.arange(-n, n + 1) / steps, np.arange(-n, n + 1) / steps)
    inside = x * x + y * y < r * r
    x, y = x[inside], y[inside]
    z = d[np.floor(i + 0.5 + y).astype(int), np.floor(j + 0.5 + x).astype(int)]
    v = np.sqrt(1 - (x * x + y * y) / (r * r))
    f = np.clip((d[i, j] + v * big_r - z) / (2 * v * big_r), 0.0, 1.0)
    return f.mean(), np.sum(v * f) / np.sum(v)


def test_ratio_is_biased_at_one_sample_expected_is_not():
    # One sample: the ratio sum v f / sum v is that sample's f, whose mean over an
    # area-uniform point is the disk's *area* mean of f, not the v-weighted integral; in a
    # pit the rim (small v, large f) gets too much weight. Dividing by the known E[v] = 2/3
    # instead gives 3/2 v f, whose mean is the v-weighted integral exactly.
    d, centres = pits(10)
    big_r = 0.25 * 22.5 / focal(d.shape[0])  # r_px = 2.45 in a pit: the disk reaches over the rim
    area, exact = np.mean([disk_means(d, big_r, i, j) for i, j in centres], axis=0)
    assert area - exact >= 0.05  # the bias this test is about
    rows, cols = np.array(centres).T
    for norm, target in (("ratio", area), ("expected", exact)):
        o = np.stack([line_sampling(d, big_r, FOV, samples=1, seed=s, normalization=norm)
                      for s in range(100)])[:, rows, cols].astype(np.float64)  # fmt: skip
        # pixels of one seed share its 16 base patterns (one radius each at N = 1), so the
        # seeds, not the pixels, are the independent draws
        se = o.mean(axis=1).std() / math.sqrt(len(o))
        assert abs(o.mean() - target) <= 4 * se + 2e-3, (norm, o.mean(), target, se)


def box_on_plane():
    scene = sr.builtin_scene("box-on-plane")
    frame = sr.render(scene, 64, 48, shadow_filter=None)
    d = frame.gbuffer.view_depth
    return d, default_radius(d), scene.camera.fov_y


def test_line_sampling_converges_like_one_over_sqrt_n():
    d, big_r, fov = box_on_plane()
    ref = exhaustive_obscurance(d, big_r, fov, steps_per_radius=64)  # error ~5e-4, far below
    seeds = range(8)

    def mse(n):
        return np.mean([np.nanmean((line_sampling(d, big_r, fov, samples=n, seed=s) - ref) ** 2)
                        for s in seeds])  # fmt: skip

    ratio = math.sqrt(mse(10) / mse(1000))
    # 1/sqrt(N) predicts 10. Pixels share 16 base patterns per seed, so one seed's errors
    # are still somewhat correlated across pixels; the mean squared error over 8 seeds is
    # within ~15 % of its expectation, so [5, 20] is many sigma wide yet excludes 1/N (100)
    # and 1/N^(1/4) (3.2).
    assert 5 <= ratio <= 20, ratio


def test_same_seed_same_bits_any_threads_other_seed_differs():
    d = heightfield(30, 40, seed=1)
    a = line_sampling(d, 0.6, FOV, samples=50, seed=4)
    np.testing.assert_array_equal(a, line_sampling(d, 0.6, FOV, samples=50, seed=4))
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = line_sampling(d, 0.6, FOV, samples=50, seed=4)
        ref_one = exhaustive_obscurance(d, 0.6, FOV)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        two = line_sampling(d, 0.6, FOV, samples=50, seed=4)
        ref_two = exhaustive_obscurance(d, 0.6, FOV)
    finally:
        numba.set_num_threads(threads)
    np.testing.assert_array_equal(one, two)
    np.testing.assert_array_equal(one, a)
    np.testing.assert_array_equal(ref_one, ref_two)
    b = line_sampling(d, 0.6, FOV, samples=50, seed=5)
    covered = ~np.isnan(d)
    assert np.mean(a[covered] != b[covered]) > 0.9


def test_rotation_changes_the_pattern_per_pixel():
    angles = np.array([[rotation_angle(0, i, j) for j in range(64)] for i in range(64)])
    assert np.all((angles >= 0) & (angles < 2 * math.pi))
    # uniform on [0, 2 pi): 4096 angles, mean pi +- 5 sigma (sigma = 2 pi / sqrt(12 * 4096))
    assert abs(angles.mean() - math.pi) <= 5 * 2 * math.pi / math.sqrt(12 * 4096)
    assert len(np.unique(angles)) == angles.size


def test_disk_samples_are_area_uniform():
    n = 100_000
    p = disk_samples(n, 2)
    assert p.shape == (n, 2) and p.dtype == np.float64
    r2 = np.sum(p * p, axis=1)
    assert np.all(r2 < 1.0)
    # area-uniform: P(|p| < 1/sqrt(2)) = 1/2, P(x > 0) = 1/2, P(|p| < 0.3) = 0.09;
    # binomial sigma = sqrt(q (1 - q) / n), allow 5 sigma
    for frac, q in ((np.mean(r2 < 0.5), 0.5), (np.mean(p[:, 0] > 0), 0.5),
                    (np.mean(r2 < 0.09), 0.09)):  # fmt: skip
        assert abs(frac - q) <= 5 * math.sqrt(q * (1 - q) / n), (frac, q)
    np.testing.assert_array_equal(p, disk_samples(n, 2))
    assert not np.array_equal(p[:10], disk_samples(10, 3))


def test_thousand_samples_and_one():
    d = heightfield(16, 16, seed=2)
    for n in (1, 10, 100, 1000):
        o = line_sampling(d, 0.6, FOV, samples=n)
        covered = ~np.isnan(d)
        assert np.all(np.isnan(o) == ~covered)
        assert np.all((o[covered] >= 0) & (o[covered] <= 1))


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"view_depth": np.ones(5)}, "view_depth must be an"),
        ({"view_depth": np.ones((4, 4), np.int32)}, "float32 or float64"),
        ({"view_depth": -np.ones((4, 4))}, "positive finite"),
        ({"radius": -1.0}, "radius must be a positive"),
        ({"radius": "big"}, "radius must be a positive"),
        ({"fov_y": 180.0}, "fov_y must be degrees"),
        ({"samples": 0}, "samples must be a whole number from 1 to 100000"),
        ({"samples": 2.5}, "samples must be a whole number"),
        ({"samples": 100_001}, "samples must be a whole number"),
        ({"seed": -1}, "seed must be a whole number >= 0"),
        ({"rotate": "yes"}, "rotate must be True or False"),
        ({"normalization": "mean"}, "normalization must be 'ratio' or 'expected'"),
    ],
)
def test_line_sampling_rejects_bad_input(kwargs, match):
    args = {"view_depth": np.ones((4, 4)), "radius": 0.5, "fov_y": 60.0} | kwargs
    with pytest.raises(ValueError, match=match):
        line_sampling(**args)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"view_depth": np.ones((2, 3, 4))}, "view_depth must be an"),
        ({"view_depth": np.full((4, 4), np.inf)}, "positive finite"),
        ({"radius": 0.0}, "radius must be a positive"),
        ({"fov_y": 0.0}, "fov_y must be degrees"),
        ({"subdivisions": 4}, "subdivisions must be an odd whole number"),
        ({"subdivisions": 0}, "subdivisions must be an odd whole number"),
        ({"subdivisions": 3.0}, "subdivisions must be an odd whole number"),
        ({"steps_per_radius": 0.5}, "steps_per_radius must be a number from 1 to 4096"),
        ({"steps_per_radius": "many"}, "steps_per_radius must be a number"),
    ],
)
def test_reference_rejects_bad_input(kwargs, match):
    args = {"view_depth": np.ones((4, 4)), "radius": 0.5, "fov_y": 60.0} | kwargs
    with pytest.raises(ValueError, match=match):
        exhaustive_obscurance(**args)


def test_disk_samples_rejects_bad_counts():
    for n in (0, -3, 1.5, True, 200_000):
        with pytest.raises(ValueError, match="n must be a whole number from 1 to 100000"):
            disk_samples(n, 0)
