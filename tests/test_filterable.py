"""Filterable shadow maps in the pipeline: VSM, MSM and MSM16 against ray-cast truth."""

from __future__ import annotations

import numpy as np
import pytest

import softrice as sr
from softrice.reference import light_leak, ray_traced_visibility, visibility_disagreement
from softrice.scenes import primitives


def _translate(mesh, x=0.0, y=0.0, z=0.0):
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return mesh.transformed(m)


def overlapping_casters() -> sr.Scene:
    """The classic light-bleeding set-up: a low table top over the ground and a small slab
    high above it, under a vertical sun, seen from under the table. The ground under the
    table is all in shadow, but filtering the shadow map across the outline of the high
    slab mixes two occluder depths, and Chebyshev's bound (VSM) lets light through there."""
    ground = primitives.plane(size=10.0, subdivisions=2)
    table = _translate(primitives.box((3.0, 0.05, 3.0)), y=0.6)
    high = _translate(primitives.box((1.2, 0.1, 1.2)), y=2.0)
    camera = sr.Camera.look_at((0.0, 0.3, 2.2), (0.0, 0.0, -1.0), near=0.05, far=30.0)
    light = sr.DirectionalLight((0.0, -1.0, 0.0))
    return sr.Scene([ground, table, high], camera, light, name="overlapping casters")


@pytest.fixture(scope="module")
def truth():
    scene = overlapping_casters()
    frame = sr.render(scene, 200, 120, shadow_filter=None)
    return scene, ray_traced_visibility(scene, frame.gbuffer)


@pytest.mark.parametrize("technique", ["vsm", "msm", "msm16", "evsm2", "evsm4"])
@pytest.mark.parametrize("msaa", [1, 4])
def test_moment_shadows_follow_ground_truth(truth, technique, msaa):
    scene, ref = truth
    frame = sr.render(scene, 200, 120, cascades=1, shadow_size=512, shadow_filter=technique,
                      shadow_msaa=msaa, shadow_blur=1.0)  # fmt: skip
    vis, mask = frame.visibility, frame.gbuffer.mask
    assert np.all(np.isfinite(vis[mask])) and np.all(np.isnan(vis[~mask]))
    assert np.all((vis[mask] >= 0) & (vis[mask] <= 1))
    assert visibility_disagreement(vis, ref) < 0.06
    assert "shadow_filter" in frame.timings


def test_msm_leaks_less_light_than_vsm_at_the_same_filter_width(truth):
    from softrice.reference import shadow_edge_mask

    scene, ref = truth
    deep = (ref == 0) & ~shadow_edge_mask(ref, 3)  # truly shadowed, away from edges
    leak, light = {}, {}
    for technique in ("vsm", "msm"):
        frame = sr.render(scene, 200, 120, cascades=1, shadow_size=256,
                          shadow_filter=technique, shadow_blur=3.0)  # fmt: skip
        leak[technique] = light_leak(frame.visibility, ref, threshold=0.2, edge_radius=3)
        light[technique] = float(np.mean(frame.visibility[deep]))
    print(
        f"leaking away from shadow edges: VSM {leak['vsm']:.2%} of pixels lit, mean light "
        f"{light['vsm']:.3f}; MSM {leak['msm']:.2%}, {light['msm']:.3f}"
    )
    assert leak["vsm"] > 0.001  # VSM bleeds along the high caster's outline
    assert leak["msm"] < leak["vsm"]
    assert light["msm"] < light["vsm"]


def test_bad_moment_options_raise():
    scene = sr.builtin_scene("plane")
    with pytest.raises(ValueError, match="shadow_msaa"):
        sr.render(scene, 16, 16, shadow_filter="msm", shadow_msaa=3)
    with pytest.raises(ValueError, match="shadow_msaa"):
        sr.render(scene, 16, 16, shadow_filter="pcf", shadow_msaa=4)
    with pytest.raises(ValueError, match="shadow_blur"):
        sr.render(scene, 16, 16, shadow_filter="vsm", shadow_blur=-1.0)
    with pytest.raises(ValueError, match=r"^evsm_exponent must be a number in \(0, 42\]"):
        sr.render(scene, 16, 16, shadow_filter="evsm2", evsm_exponent=50.0)
    with pytest.raises(ValueError, match="msm_bound must be one of 'hamburger', 'hausdorff'"):
        sr.render(scene, 16, 16, shadow_filter="msm", msm_bound="stieltjes")
    with pytest.raises(ValueError, match="msm_bleeding"):
        sr.render(scene, 16, 16, shadow_filter="msm", msm_bleeding=1.0)


# --- the blend band between cascades ---------------------------------------------------------


def _wall_strip():
    """A long wall on the ground under a slanted sun, and a G-buffer of ground points by hand:
    rows run away from the camera (2 to 28 m), columns cross the wall's shadow edge at
    x = 0.7 m, plus two columns far out at x = 0.7 -+ depth / 2 that widen the SDSM boxes as a
    camera's frustum would (so the far cascade's texels are coarser across the edge too)."""
    from softrice.gbuffer import GBuffer

    ground = primitives.plane(size=80.0, subdivisions=2)
    wall = _translate(primitives.box((0.4, 1.0, 40.0)), y=0.5)
    camera = sr.Camera.look_at((0.7, 0.5, 0.0), (0.7, 0.5, -1.0), near=0.5, far=60.0)
    light = sr.DirectionalLight((0.5, -1.0, 0.0))  # the wall's shadow ends at x = 0.2 + 0.5
    scene = sr.Scene([ground, wall], camera, light, name="wall strip")
    depth = np.linspace(2.0, 28.0, 1601)
    offsets = np.linspace(-0.15, 0.15, 31)
    x = 0.7 + np.concatenate([[-1.0], offsets, [1.0]])[None, :] * np.ones((depth.size, 1))
    x[:, 0], x[:, -1] = 0.7 - depth / 2, 0.7 + depth / 2
    z = -np.broadcast_to(depth[:, None], x.shape)
    position = np.stack([x, np.zeros_like(x), z], axis=-1).astype(np.float32)
    normal = np.broadcast_to(np.float32([0, 1, 0]), position.shape).copy()
    view_depth = np.broadcast_to(depth[:, None], x.shape).astype(np.float32).copy()
    ids = np.zeros(x.shape, np.int32)
    g = GBuffer(position, normal, normal.copy(), view_depth, np.full(x.shape, 0.5, np.float32),
                triangle=ids, mesh=ids)  # fmt: skip
    return scene, g


@pytest.mark.parametrize("technique", ["msm", "evsm4"])
def test_moment_lookup_blends_across_the_cascade_seam(technique):
    from softrice.shadows.cascades import _blend_band, build_cascades, cascade_visibility
    from softrice.shadows.filterable import moment_visibility, render_moment_maps

    scene, g = _wall_strip()
    blend = 0.3
    shadows = build_cascades(scene, g, 1.0, "sdsm", 2, 127, blend=blend)
    render_moment_maps(shadows, technique, 1.0)
    light = scene.light.direction
    plain = moment_visibility(g, shadows, light, technique)
    blended = moment_visibility(g, shadows, light, technique, blend=blend)
    band = _blend_band(g.view_depth, shadows.index, shadows.splits, blend) >= 0
    assert band.any() and not band.all()
    # outside the band: the cascade's own lookup, to the bit
    np.testing.assert_array_equal(blended[~band], plain[~band])
    # the same band as the depth comparisons blend in
    hard = cascade_visibility(g, shadows, light, "hard")
    hard_blended = cascade_visibility(g, shadows, light, "hard", blend=blend)
    assert not np.any((hard_blended != hard) & ~band)
    # continuous across the seam: without the band the visibility jumps where the cascade
    # changes (the far map's coarser texels blur the edge wider); with it, every step from
    # one row to the next is small (the band is ~100 rows wide)
    edge = slice(1, -1)  # the columns crossing the shadow edge
    seam = np.flatnonzero(np.diff(shadows.index[:, 1]))
    assert seam.size == 1
    jumps_plain = np.abs(np.diff(plain[:, edge], axis=0))
    jumps_blended = np.abs(np.diff(blended[:, edge], axis=0))
    assert jumps_plain[seam[0]].max() > 0.15
    assert jumps_blended.max() < 0.25 * jumps_plain[seam[0]].max()


def test_msm_light_bleeding_reduction_and_the_hausdorff_bound_in_render(truth):
    """msm_bleeding maps MSM's visibility v to clamp((v - a) / (1 - a)): 0 stays 0, 1 stays 1,
    the order of pixels is kept; msm_bound="hausdorff" is never lighter than Hamburger
    (a larger lower bound on the shadow)."""
    scene, ref = truth
    kw = {"cascades": 1, "shadow_size": 256, "shadow_filter": "msm", "shadow_blur": 2.0}
    plain = sr.render(scene, 200, 120, **kw).visibility
    mask = np.isfinite(plain)
    for a in (0.1, 0.4):
        reduced = sr.render(scene, 200, 120, msm_bleeding=a, **kw).visibility
        v, r = plain[mask].astype(np.float64), reduced[mask].astype(np.float64)
        assert np.all(r[v == 0] == 0) and np.all(r[v == 1] == 1)
        order = np.argsort(v, kind="stable")
        # monotone, to the float32 rounding of both images (pixels whose float32 v ties can
        # differ in float64, 2 ulps of 1 apart after the rescale)
        assert np.all(np.diff(r[order]) >= -2.5e-7)
        np.testing.assert_allclose(r, np.clip((v - a) / (1 - a), 0, 1), atol=1e-6)
        assert np.mean(r) < np.mean(v)
    frame = sr.render(scene, 200, 120, msm_bound="hausdorff", **kw)
    assert frame.settings["msm_bound"] == "hausdorff"
    hausdorff = frame.visibility[mask]
    # (on this scene the two differ by at most 3e-4: the tighter bound matters near depth 0)
    assert np.all(hausdorff <= plain[mask] + 1e-6) and np.any(hausdorff < plain[mask] - 1e-4)
    assert visibility_disagreement(frame.visibility, ref) < 0.06


# --- empty texels ----------------------------------------------------------------------------


def _filled_by_hand(depth: np.ndarray, texels: int) -> np.ndarray:
    """Brute force: each empty texel whose nearest surface texel is k <= texels away
    (Chebyshev distance) takes the largest surface depth at exactly that distance."""
    from itertools import product

    h, w = depth.shape
    surface = [(i, j) for i, j in product(range(h), range(w)) if depth[i, j] < 1.0]
    out = depth.copy()
    for i, j in product(range(h), range(w)):
        if depth[i, j] < 1.0 or not surface:
            continue
        dist = {s: max(abs(s[0] - i), abs(s[1] - j)) for s in surface}
        k = min(dist.values())
        if k <= texels:
            out[i, j] = max(depth[s] for s, d in dist.items() if d == k)
    return out


@pytest.mark.parametrize("texels", [1, 2, 5])
@pytest.mark.parametrize("shape", [(13, 17), (2, 9, 11)])
def test_fill_empty_texels_takes_the_farthest_of_the_nearest_surface(shape, texels):
    """Against the brute force above, on seeded maps at odd sizes (MSAA: each sample's map on
    its own) with clusters of surface texels in an empty map."""
    from softrice.shadows.filterable import fill_empty_texels

    rng = np.random.default_rng(texels)
    depth = np.ones(shape, np.float32)
    hit = rng.random(shape) < 0.08
    depth[hit] = rng.uniform(0.05, 0.95, hit.sum()).astype(np.float32)
    filled = fill_empty_texels(depth, texels)
    assert filled.dtype == np.float32
    maps = depth.reshape(-1, *shape[-2:])
    expected = np.stack([_filled_by_hand(m, texels) for m in maps]).reshape(shape)
    np.testing.assert_array_equal(filled, expected)
    np.testing.assert_array_equal(fill_empty_texels(depth, 0), depth)
    nan_row = np.array([[np.nan, 1.0, 0.4]])  # a NaN texel stays and is never copied
    np.testing.assert_array_equal(fill_empty_texels(nan_row, 1), [[np.nan, 0.4, 0.4]])


@pytest.mark.parametrize("technique", ["vsm", "evsm2", "evsm4", "msm"])
def test_filled_rim_shadows_the_receiver_behind_it(technique):
    """A receiver at 0.6 behind an occluder at 0.3 that ends the world (empty texels from 3
    texels beyond the fragment on): blurred with sigma 1, the far plane holds the outer tap's
    weight of the footprint, and every bound lets at least that through (EVSM2: all the
    light, its warp makes depth 1 dominate the mean); filled 4 texels far, the footprint
    holds one depth, 0.3, so every bound is a hard test: shadowed."""
    from softrice.shadows import evsm, filtering, msm, vsm
    from softrice.shadows.filterable import moment_map

    depth = np.ones((1, 9, 15), np.float32)
    depth[0, :, :8] = 0.3
    lookup = {
        "vsm": lambda b: vsm.vsm_visibility(b, 0.6, 0.0),
        "evsm2": lambda b: evsm.evsm_visibility(b, 0.6, min_variance=0.0),
        "evsm4": lambda b: evsm.evsm_visibility(b, 0.6, min_variance=0.0),
        "msm": lambda b: 1.0 - msm.hamburger(b[None], np.array([0.6]), 3e-6)[0],
    }[technique]
    plain = float(lookup(moment_map(depth, technique, 1.0)[4, 5].astype(np.float64)))
    filled = float(lookup(moment_map(depth, technique, 1.0, fill_empty=4)[4, 5].astype(np.float64)))
    far_weight = filtering.gaussian_kernel(1.0, None)[-1]  # the tap 3 texels out
    assert plain >= far_weight - 1e-6
    assert plain == 1.0 if technique == "evsm2" else plain < 0.03
    assert filled == pytest.approx(0.0, abs=1e-4 if technique == "msm" else 1e-6)


def test_fill_empty_off_is_the_plain_moment_map_and_bad_values_raise():
    from softrice.shadows.filterable import moment_map, render_moment_maps

    rng = np.random.default_rng(3)
    depth = np.where(rng.random((1, 11, 13)) < 0.5, 1.0, rng.random((1, 11, 13)))
    np.testing.assert_array_equal(
        moment_map(depth, "evsm2", 1.0, fill_empty=0), moment_map(depth, "evsm2", 1.0)
    )
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="fill_empty must be a whole number"):
            moment_map(depth, "vsm", 1.0, fill_empty=bad)
    frame = sr.render(sr.builtin_scene("box-on-plane"), 16, 9, shadow_size=32,
                      shadow_filter="vsm", obscurance=None)  # fmt: skip
    for bad in (-2, "footprint"):
        with pytest.raises(ValueError, match='fill_empty must be a whole number >= 0 or "blur"'):
            render_moment_maps(frame.shadows, "vsm", 1.0, fill_empty=bad)


def test_fill_empty_blur_reaches_each_cascades_footprint():
    """fill_empty="blur" fills each cascade as far as its own blur (one sigma per cascade)
    and the bilinear fetch reach."""
    from softrice.shadows.filterable import footprint_reach, moment_map, render_moment_maps

    frame = sr.render(sr.builtin_scene("sushi-bar"), 48, 27, cascades=2, shadow_size=96,
                      shadow_filter="evsm2", obscurance=None)  # fmt: skip
    sigmas = np.array([0.7, 2.2])
    render_moment_maps(frame.shadows, "evsm2", sigmas, fill_empty="blur")
    for c, s in zip(frame.shadows.cascades, sigmas, strict=True):
        if c.skipped:
            continue
        by_hand = moment_map(c.depth[None], "evsm2", s, fill_empty=footprint_reach(s))
        np.testing.assert_array_equal(c.moments, by_hand)
    assert [footprint_reach(s) for s in sigmas] == [4, 8]


# --- the blur's reach ------------------------------------------------------------------------


def _blurred_by_hand(b: np.ndarray, sigma: float, radius: int) -> np.ndarray:
    """The 2-D convolution with the outer product of the truncated, normalised Gaussian
    (clamped edges), one texel at a time in float64."""
    taps = np.exp(-(np.arange(-radius, radius + 1) ** 2) / (2 * sigma**2))
    taps /= taps.sum()
    h, w = b.shape[:2]
    out = np.zeros(b.shape, np.float64)
    for i in range(h):
        for j in range(w):
            for a in range(-radius, radius + 1):
                for c in range(-radius, radius + 1):
                    ii, jj = min(max(i + a, 0), h - 1), min(max(j + c, 0), w - 1)
                    out[i, j] += taps[a + radius] * taps[c + radius] * b[ii, jj]
    return out


@pytest.mark.parametrize(
    ("sigma", "truncate", "radius"), [(1.3, 1.5, 2), (0.8, 2.0, 2), (1.0, 3.0, 3)]
)
def test_blur_truncate_cuts_the_gaussian_at_that_many_sigmas(sigma, truncate, radius):
    """Against a direct convolution at an odd size; the default (3) is the plain blur."""
    from softrice.shadows import vsm
    from softrice.shadows.filterable import blur_radius, moment_map

    rng = np.random.default_rng(7)
    depth = rng.uniform(0.1, 1.0, (1, 11, 13))
    assert blur_radius(sigma, truncate) == radius
    got = moment_map(depth, "vsm", sigma, blur_truncate=truncate)
    expected = _blurred_by_hand(vsm.moments(depth[0], np.float64), sigma, radius)
    np.testing.assert_allclose(got, expected, rtol=3e-6, atol=1e-7)
    default = moment_map(depth, "vsm", sigma)
    assert np.array_equal(got, default) == (truncate == 3.0)


def test_a_depth_beyond_the_cut_leaves_the_texel_alone():
    """EVSM2: a texel 3 texels from a far depth is lit by it through the default blur's
    outer tap (sigma 1: the warp turns a weight of 2e-3 into the whole mean), and not at all
    once the taps stop at 2 sigmas."""
    from softrice.shadows import evsm
    from softrice.shadows.filterable import moment_map

    depth = np.full((1, 9, 9), 0.3)
    depth[0, 4, 7] = 0.95  # 3 texels right of the centre (4, 4)
    for truncate, lit in ((3.0, True), (2.0, False)):
        b = moment_map(depth, "evsm2", 1.0, blur_truncate=truncate)[4, 4].astype(np.float64)
        vis = float(evsm.evsm_visibility(b, 0.6, min_variance=0.0))
        assert (vis == 1.0) if lit else vis < 1e-6
    with pytest.raises(ValueError, match="blur_truncate must be a number > 0"):
        moment_map(depth, "vsm", 1.0, blur_truncate=0.0)


@pytest.mark.parametrize(("fill", "truncate"), [(0, 3.0), (3, 2.0), (None, 2.5)])
def test_render_fills_and_truncates_as_its_options_say(fill, truncate):
    """render's shadow_fill_empty / shadow_blur_truncate reach each cascade's moment map:
    the maps equal moment_map of the cascade's raw depths with those arguments (None: as far
    as the blur reaches), and filling changes the sushi bar's maps (it has empty texels)."""
    from softrice.shadows.filterable import footprint_reach, moment_map

    frame = sr.render(sr.builtin_scene("sushi-bar"), 48, 27, shadow_filter="evsm2",
                      shadow_size=64, cascades=2, shadow_blur=1.5, obscurance=None,
                      shadow_fill_empty=fill, shadow_blur_truncate=truncate)  # fmt: skip
    assert frame.settings["shadow_fill_empty"] == fill
    assert frame.settings["shadow_blur_truncate"] == truncate
    reach = footprint_reach(1.5, truncate) if fill is None else fill
    changed = 0
    for c in frame.shadows.cascades:
        if c.skipped:
            continue
        samples = c.depth if c.depth.ndim == 3 else c.depth[None]
        expected = moment_map(samples, "evsm2", 1.5, (40.0, 5.0), reach, truncate)
        np.testing.assert_array_equal(c.moments, expected)
        unfilled = moment_map(samples, "evsm2", 1.5, (40.0, 5.0), 0, truncate)
        changed += not np.array_equal(c.moments, unfilled)
    assert (changed > 0) == (reach > 0)
