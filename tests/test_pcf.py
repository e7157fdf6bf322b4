"""Shadow-map lookups: hard comparison, biases and PCF, against ground truth and analytics."""

from __future__ import annotations

import numba
import numpy as np
import pytest

import softrice as sr
from softrice import pcf
from softrice.reference import ray_traced_visibility, visibility_disagreement
from softrice.scenes import primitives
from softrice.shadows.cascades import build_cascades, cascade_visibility


def _box_scene(light=(0.0, -1.0, 0.0)):
    ground = primitives.plane(size=12.0, subdivisions=4)
    box = primitives.box(1.0).transformed(
        np.array([[1, 0, 0, 0], [0, 1, 0, 1.5], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    )
    camera = sr.Camera.look_at((0.0, 7.0, 4.0), (0.0, 0.0, 0.0), near=0.5, far=30.0)
    return sr.Scene([ground, box], camera, sr.DirectionalLight(light), name="floating box")


@pytest.fixture(scope="module")
def box_frame():
    scene = _box_scene()
    g = sr.render(scene, 160, 120, shadow_filter=None).gbuffer
    shadows = build_cascades(scene, g, 160 / 120, "sdsm", 1, 512)
    return scene, g, shadows, ray_traced_visibility(scene, g)


def test_hard_shadow_matches_the_ray_traced_footprint(box_frame):
    scene, g, shadows, ref = box_frame
    vis = cascade_visibility(g, shadows, scene.light.direction, "hard")
    assert set(np.unique(vis[g.mask])) <= {0.0, 1.0}
    assert visibility_disagreement(vis, ref) < 0.005
    on_ground = g.mask & (g.position[..., 1] < 1e-3)
    under = on_ground & (np.abs(g.position[..., 0]) < 0.4) & (np.abs(g.position[..., 2]) < 0.4)
    assert under.sum() > 20 and np.all(vis[under] == 0)  # analytic: the box's footprint


def test_pcf_softens_only_the_edge(box_frame):
    scene, g, shadows, ref = box_frame
    hard = cascade_visibility(g, shadows, scene.light.direction, "hard")
    for kernel in ("box", "poisson"):
        soft = cascade_visibility(g, shadows, scene.light.direction, "pcf", kernel=kernel,
                                  radius=2.0)  # fmt: skip
        values = soft[g.mask]
        assert np.all((values >= 0) & (values <= 1))
        partial = (values > 0) & (values < 1)
        assert partial.any()  # a penumbra-like band at the edge
        # far from the edge (4 texels of 512 over the box ~ 0.1 m) PCF equals hard
        pos = g.position
        far_from_edge = g.mask & (
            (np.maximum(np.abs(pos[..., 0]), np.abs(pos[..., 2])) < 0.35)
            | (np.maximum(np.abs(pos[..., 0]), np.abs(pos[..., 2])) > 0.75)
        ) & (pos[..., 1] < 1e-3)  # fmt: skip
        np.testing.assert_array_equal(soft[far_from_edge], hard[far_from_edge])


def test_zero_bias_shows_acne_and_the_default_bias_removes_it():
    scene = _box_scene(light=(0.75, -0.25, 0.1))  # a grazing sun
    g = sr.render(scene, 160, 120, shadow_filter=None).gbuffer
    shadows = build_cascades(scene, g, 160 / 120, "sdsm", 1, 256)
    ref = ray_traced_visibility(scene, g)
    lit_ground = g.mask & (ref == 1) & (g.position[..., 1] < 1e-3)
    args = (g, shadows, scene.light.direction, "hard")
    no_bias = cascade_visibility(*args, bias=pcf.Bias(0.0, 0.0, 0.0))
    default = cascade_visibility(*args)
    acne = np.mean(no_bias[lit_ground] == 0)
    assert acne > 0.05  # self-shadowing stripes on a lit plane
    assert np.mean(default[lit_ground] == 0) < 0.1 * acne


def test_surfaces_facing_away_are_dark_and_empty_is_nan(box_frame):
    scene, g, shadows, _ = box_frame
    vis = cascade_visibility(g, shadows, scene.light.direction, "pcf")
    away = g.mask & (g.normal @ scene.light.to_light <= 0)
    assert np.all(vis[away] == 0)
    assert np.all(np.isnan(vis[~g.mask]))


def test_poisson_disk_is_deterministic_and_spread():
    a, b = pcf.poisson_disk(16, seed=3), pcf.poisson_disk(16, seed=3)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, pcf.poisson_disk(16, seed=4))
    assert np.all(np.linalg.norm(a, axis=1) <= 1.0)
    d = np.linalg.norm(a[:, None] - a[None], axis=-1) + np.eye(16) * 9
    assert d.min() > 0.1
    np.testing.assert_array_equal(a[0], [0.0, 0.0])


def test_kernel_offsets():
    np.testing.assert_array_equal(pcf.kernel_offsets("hard"), [[0.0, 0.0]])
    box = pcf.kernel_offsets("pcf", "box", radius=1)
    assert box.shape == (9, 2) and set(map(tuple, box)) == {
        (x, y) for x in (-1.0, 0.0, 1.0) for y in (-1.0, 0.0, 1.0)
    }
    with pytest.raises(ValueError, match="filter"):
        pcf.kernel_offsets("vsm-ish")
    with pytest.raises(ValueError, match="kernel"):
        pcf.kernel_offsets("pcf", "gauss")
    with pytest.raises(ValueError, match="radius"):
        pcf.kernel_offsets("pcf", "box", radius=-1)
    with pytest.raises(ValueError, match="bias"):
        pcf.Bias(constant=np.nan)


def test_slope_bias_uses_the_slope_of_sheared_depth():
    from softrice.shadows.cascades import shear_matrix
    from softrice.shadows.lightspace import light_basis

    basis = light_basis((-0.4, -1.0, -0.3), (0.0, -0.2, -1.0))
    cos_t = basis[2] @ np.array([0.0, 1.0, 0.0])
    no_shear = pcf._depth_slope(basis, np.zeros(2), 0.0, 1.0, 0.0)
    assert no_shear == pytest.approx(np.sqrt(1 - cos_t**2) / cos_t)  # tan(theta)
    s = shear_matrix(basis)
    shear = np.array([s[2, 0], s[2, 1]])
    assert pcf._depth_slope(basis, shear, 0.0, 1.0, 0.0) == pytest.approx(0.0, abs=1e-9)
    wall = pcf._depth_slope(basis, shear, 1.0, 0.0, 0.0)  # a wall facing +x
    assert wall > pcf._depth_slope(basis, np.zeros(2), 1.0, 0.0, 0.0)


def test_pcf_does_not_darken_lit_surfaces_away_from_edges():
    # taps away from the centre sample a sloped receiver deeper: the slope bias must grow
    # with the kernel's reach, or lit ground far from any shadow comes out grey
    from softrice.reference import shadow_edge_mask

    scene = sr.builtin_scene("box-on-plane")
    g = sr.render(scene, 200, 120, shadow_filter=None).gbuffer
    ref = ray_traced_visibility(scene, g)
    shadows = build_cascades(scene, g, 200 / 120, "sdsm", 2, 512)
    lit = (ref == 1) & ~shadow_edge_mask(ref, 6)
    for kernel, radius in (("poisson", 1.5), ("box", 2.0), ("poisson", 3.0)):
        vis = cascade_visibility(g, shadows, scene.light.direction, "pcf", kernel=kernel,
                                 radius=radius)  # fmt: skip
        assert np.mean(vis[lit] < 1.0) < 0.005, (kernel, radius)


def test_the_lookup_is_the_same_for_any_thread_count_and_row_by_row(at_threads):
    """The lookup's rows are blocks claimed by threads (``softrice.parallel``): at an odd
    size every thread count gives the same bits, and each row equals that row looked up
    alone (no row skipped, none written twice)."""
    scene = _box_scene(light=(0.3, -1.0, 0.2))
    g = sr.render(scene, 97, 61, shadow_filter=None).gbuffer
    shadows = build_cascades(scene, g, 97 / 61, "sdsm", 2, 256)
    args = (g.position, g.normal, shadows.index, *shadows.stacked(), scene.light.direction)
    kw = {"filter": "pcf", "radius": 2.0, "tap": "bilinear", "basis": shadows.basis}
    one = at_threads(1, pcf.shadow_visibility, *args, **kw)
    assert 0.0 < np.nanmean(one) < 1.0 and np.any((one > 0) & (one < 1))  # soft edges
    for n in range(2, numba.config.NUMBA_NUM_THREADS + 1):
        np.testing.assert_array_equal(at_threads(n, pcf.shadow_visibility, *args, **kw), one)
    # without the per-pixel rotation (hashed from the pixel's row) a row does not depend on
    # the others
    kw["rotate"] = False
    full = pcf.shadow_visibility(*args, **kw)
    for r in (0, 30, 60):
        rows = (a[r : r + 1] for a in args[:3])
        np.testing.assert_array_equal(
            pcf.shadow_visibility(*rows, *args[3:], **kw), full[r : r + 1]
        )
