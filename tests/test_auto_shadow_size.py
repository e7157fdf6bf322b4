"""shadow_size="auto": the smallest map giving every cascade's median pixel one texel."""

from __future__ import annotations

import json

import numpy as np
import pytest

import softrice as sr
from softrice import cascades as C
from softrice.scenes import primitives
from softrice.settings import TABLE


@pytest.fixture(scope="module")
def sushi():
    scene = sr.builtin_scene("sushi-bar")
    sizes = [(64, 36), (97, 55), (320, 180), (641, 361)]
    gbuffers = {s: sr.render(scene, *s, shadow_filter=None).gbuffer for s in sizes}
    return scene, gbuffers


def _auto(scene, g, **kw):
    aspect = g.shape[1] / g.shape[0]
    shadows = C.build_cascades(scene, g, aspect, "sdsm", 3, "auto", **kw)
    sizes = {c.size for c in shadows.cascades}
    assert len(sizes) == 1  # the maps share one size
    return shadows, sizes.pop()


@pytest.mark.parametrize(("density", "edge"), [(1.0, 192), (4.0, 320), (16.0, 640)])
def test_top_down_plane_gets_its_texels_per_pixel_plus_the_padding(density, edge):
    # camera and light look straight down: a pixel is (2 d tan(fov / 2) / W) metres on a
    # side, the samples span W - 1 = 150 pixels, k texels per pixel need sqrt(k) 150 texels
    # across, the padding adds 2 x 3: 156, 306, 606, rounded up to multiples of 64
    ground = primitives.plane(size=20.0, subdivisions=2)
    camera = sr.Camera.look_at((0.0, 10.0, 0.0), (0.0, 0.0, 0.0), up=(0, 0, -1), fov_y=30.0,
                               near=1.0, far=30.0)  # fmt: skip
    scene = sr.Scene([ground], camera, sr.DirectionalLight((0.0, -1.0, 0.0)))
    frame = sr.render(scene, 151, 151, cascades=1, shadow_size="auto", shadow_filter="hard",
                      shadow_density=density)  # fmt: skip
    assert frame.shadows.cascades[0].size == edge
    texels = C.texel_density(frame.gbuffer, frame.shadows)
    assert np.nanmedian(texels) == pytest.approx(((edge - 6) / 150) ** 2, rel=0.02)


@pytest.mark.parametrize(("size", "density"), [((97, 55), 1.0), ((320, 180), 1.0),
                                               ((97, 55), 16.0)])  # fmt: skip
def test_the_chosen_size_is_the_smallest_reaching_the_density(sushi, size, density):
    scene, gbuffers = sushi
    g = gbuffers[size]
    shadows, edge = _auto(scene, g, shadow_size_max=8192, shadow_density=density)
    medians = _median_density(g, shadows)
    assert min(medians) >= 0.97 * density  # the median's own pixel pairs: within rounding
    smaller = C.build_cascades(scene, g, size[0] / size[1], "sdsm", 3, edge - 64)
    assert min(_median_density(g, smaller)) < density


def _median_density(g, shadows) -> list[float]:
    density = C.texel_density(g, shadows)
    return [float(np.nanmedian(density[shadows.index == c.index])) for c in shadows.cascades
            if not c.skipped]  # fmt: skip


def _auto_size_by_the_formula(light, index, boxes, most, k, pad=3.0, step=64):
    """auto_shadow_size written out pixel by pixel (square texels): the reference."""
    height, width = index.shape
    need = float(step)
    for i, (lo, hi) in enumerate(boxes):
        areas = []
        for r in range(height - 1):
            for c in range(width - 1):
                if not index[r, c] == index[r, c + 1] == index[r + 1, c] == i:
                    continue
                (ax, ay), (bx, by) = (
                    light[r, c + 1, :2] - light[r, c, :2],
                    light[r + 1, c, :2] - light[r, c, :2],
                )
                a = abs(ax * by - ay * bx)
                if np.isfinite(a) and a > 0:
                    areas.append(a)
        if areas:
            e = max(hi[0] - lo[0], hi[1] - lo[1], 1e-12)
            need = max(need, 2 * pad + np.sqrt(k * e * e / np.median(areas)))
    return int(min(most, max(step, step * np.ceil(need / step))))


@pytest.mark.parametrize("density", [0.25, 4.0, 16.0])
@pytest.mark.parametrize("most", [128, 1024, 8192])
def test_auto_size_matches_the_formula_pixel_by_pixel(sushi, density, most):
    scene, gbuffers = sushi
    g = gbuffers[(97, 55)]
    shadows, _ = _auto(scene, g)
    light = C._apply(shadows.light_view, g.position.astype(np.float64).reshape(-1, 3))
    light = light.reshape(g.position.shape)
    boxes = [(c.lo, c.hi) for c in shadows.cascades]
    got = C.auto_shadow_size(light, shadows.index, boxes, most, density)
    assert got == _auto_size_by_the_formula(light, shadows.index, boxes, most, density)


def test_smaller_images_get_smaller_maps_never_above_the_cap(sushi):
    scene, gbuffers = sushi
    for cap, density in [(256, 16.0), (2048, 16.0), (8192, 1.0)]:
        edges = [_auto(scene, g, shadow_size_max=cap, shadow_density=density)[1]
                 for g in gbuffers.values()]  # fmt: skip
        assert edges == sorted(edges)
        assert all(64 <= e <= cap and e % 64 == 0 for e in edges), edges
    free = [_auto(scene, g, shadow_size_max=8192, shadow_density=1.0)[1]
            for g in gbuffers.values()]  # fmt: skip
    assert free[0] < free[-1]  # 64x36 and 641x361 really differ


def test_frame_json_records_auto_and_each_cascades_size(tmp_path):
    scene = sr.builtin_scene("box-on-plane")
    frame = sr.render(scene, 33, 19, cascades=2, shadow_size="auto", shadow_filter="hard")
    frame.save(tmp_path)
    saved = json.loads((tmp_path / "frame.json").read_text())
    assert saved["settings"]["shadow_size"] == "auto"
    assert saved["settings"]["shadow_size_max"] == 2048
    assert saved["settings"]["shadow_density"] == 16.0
    assert [c["size"] for c in saved["cascades"]] == [c.size for c in frame.shadows.cascades]
    assert frame.shadows.cascades[0].depth.shape == (frame.shadows.cascades[0].size,) * 2
    fixed = sr.render(scene, 33, 19, cascades=2, shadow_size=80, shadow_filter="hard")
    assert [c.size for c in fixed.shadows.cascades] == [80, 80]


def test_auto_on_the_command_line_and_bad_values_in_one_line():
    assert TABLE["shadow_size"].parse("auto") is None
    scene = sr.builtin_scene("box-on-plane")
    bad = [({"shadow_size": "big"}, "shadow_size"), ({"shadow_size": 8}, "shadow_size"),
           ({"shadow_size": "auto", "shadow_size_max": 32}, "shadow_size_max"),
           ({"shadow_size": "auto", "shadow_density": 0}, "shadow_density")]  # fmt: skip
    for kwargs, name in bad:
        with pytest.raises(ValueError, match=f"^{name} must be") as e:
            sr.render(scene, 16, 9, **kwargs)
        assert "\n" not in str(e.value)
