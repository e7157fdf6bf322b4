"""Anti-aliasing (softrice/antialias.py): the resolved edge against the analytic pixel
coverage, interiors against the one-sample frame, the pieces against brute force."""

from __future__ import annotations

import numpy as np
import pytest

import softrice as sr
from softrice import antialias
from softrice.scenes import primitives
from softrice.transforms import to_clip

W, H = 97, 61  # odd sizes
EDGE = ((-10.0, -3.0, -5.0), (10.0, 2.0, -5.0))  # the quad's top edge, slope 1/4 in world


def _edge_scene(edge=EDGE) -> sr.Scene:
    """A flat quad facing the camera, filling the screen below a sloped edge."""
    (x0, y0, z), (x1, y1, _) = edge
    positions = np.array([[x0, -20.0, z], [x1, -20.0, z], [x1, y1, z], [x0, y0, z]])
    quad = sr.Mesh(positions, np.array([[0, 1, 2], [0, 2, 3]]), albedo=(0.6, 0.5, 0.4))
    camera = sr.Camera.look_at((0, 0, 0), (0, 0, -1), up=(0, 1, 0), fov_y=60.0, near=0.1,
                               far=100.0)  # fmt: skip
    return sr.Scene(meshes=[quad], camera=camera, light=sr.DirectionalLight((0.0, 0.0, -1.0)))


def _window(scene: sr.Scene, points) -> np.ndarray:
    """Window positions (x right, y down, pixels) of world points, in float64."""
    clip = to_clip(np.asarray(points, float), scene.camera.view_projection(W / H))
    ndc = clip[:, :2] / clip[:, 3:]
    return np.stack([(ndc[:, 0] + 1) / 2 * W, (1 - ndc[:, 1]) / 2 * H], axis=1)


def _half_plane_area(a, b, width, height) -> np.ndarray:
    """Exact area of every pixel square on the right of the directed line a -> b (y down:
    below the edge), by clipping the square (Sutherland-Hodgman, float64)."""

    def side(p):
        return (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])

    area = np.zeros((height, width))
    for row in range(height):
        for col in range(width):
            square = [(col, row), (col + 1, row), (col + 1, row + 1), (col, row + 1)]
            kept = []
            for i, p in enumerate(square):
                q = square[(i + 1) % 4]
                sp, sq = side(p), side(q)
                if sp >= 0:
                    kept.append(p)
                if (sp >= 0) != (sq >= 0):
                    t = sp / (sp - sq)
                    kept.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
            if len(kept) >= 3:
                xs, ys = np.array(kept).T
                area[row, col] = 0.5 * abs(
                    np.dot(xs, np.roll(ys, -1)) - np.dot(ys, np.roll(xs, -1))
                )
    return area


def _render(scene, samples):
    return sr.render(scene, W, H, samples=samples, shadow_filter=None, obscurance=None)


@pytest.mark.parametrize("samples", [2, 4, 8])
def test_resolved_edge_matches_the_analytic_coverage(samples):
    scene = _edge_scene()
    a, b = _window(scene, EDGE)
    area = _half_plane_area(a, b, W, H)
    one = _render(scene, 1)
    colour = one.image[H - 1, W // 2]  # the flat quad's colour, deep inside
    frame = _render(scene, samples)
    measured = frame.image[..., 1] / colour[1]
    measured = np.nan_to_num(measured)  # no sample covered: coverage 0
    edge = (area > 0) & (area < 1)
    assert edge.sum() > W  # the edge crosses every column
    err = measured - area
    # a straight edge: each pixel within 1/S (plus the 1/256-pixel vertex snapping)
    assert np.abs(err).max() <= 1.0 / samples + 4e-3
    # and not shifted: the errors along the edge average out
    assert abs(err[edge].mean()) < 0.05  # a shift of 1/8 pixel would give about 0.12
    np.testing.assert_allclose(frame.coverage, measured, atol=1e-6)  # the colour is flat
    # one sample is the aliased case this check exists for
    aliased = np.nan_to_num(one.image[..., 1] / colour[1]) - area
    assert np.abs(aliased).max() > 0.4


@pytest.mark.parametrize("samples", [2, 4])
def test_interior_and_buffers_equal_the_one_sample_frame(samples):
    scene = sr.builtin_scene("sushi-bar")
    kw = dict(sr.pipeline.PRESETS["balanced"], shadow_size=256)
    one = sr.render(scene, 83, 47, samples=1, **kw)
    many = sr.render(scene, 83, 47, samples=samples, **kw)
    for name in ("visibility", "obscurance", "cascade"):
        np.testing.assert_array_equal(getattr(many, name), getattr(one, name))
    np.testing.assert_array_equal(many.gbuffer.normal, one.gbuffer.normal)
    interior = np.all(many.raster.triangle == one.gbuffer.triangle[None], axis=0)
    assert 0.5 < interior.mean() < 1.0  # edges exist, interiors dominate
    np.testing.assert_array_equal(many.image[interior], one.image[interior])  # bit for bit
    assert one.coverage is None and np.all(many.coverage[interior & one.gbuffer.mask] == 1)
    assert not np.array_equal(many.image[~interior], one.image[~interior], equal_nan=True)


def test_edge_fragments_against_brute_force():
    rng = np.random.default_rng(3)
    samples, height, width = 4, 5, 7
    ids = rng.integers(-1, 4, size=(samples, height, width))
    centre = rng.integers(-1, 4, size=(height, width))
    f = antialias.edge_fragments(ids, centre)
    ox, oy = sr.raster.sample_offsets(samples)
    expected = []
    for row in range(height):
        for col in range(width):
            for t in range(4):
                hits = [j for j in range(samples) if ids[j, row, col] == t]
                if hits and t != centre[row, col]:
                    j = hits[0]
                    expected.append((row * width + col, t, len(hits), col + 0.5 + ox[j] / 256,
                                     row + 0.5 + oy[j] / 256))  # fmt: skip
    got = list(zip(f.pixel.tolist(), f.triangle.tolist(), f.weight.tolist(), f.x.tolist(),
                   f.y.tolist(), strict=True))  # fmt: skip
    assert got == expected


def test_sample_barycentrics_match_the_rasterizer_at_pixel_centres():
    # a plane running behind the camera: the rasterizer clips it at the near plane
    ground = primitives.plane(size=200.0, subdivisions=2)
    camera = sr.Camera.look_at((0.3, 1.0, 0.2), (0, 0.5, -5), fov_y=60.0, near=0.1, far=300.0)
    geometry = sr.Scene(
        meshes=[ground], camera=camera, light=sr.DirectionalLight((0, -1, 0))
    ).merged()
    clip = to_clip(geometry.positions, camera.view_projection(W / H))
    r = sr.rasterize(clip, geometry.faces, W, H)
    assert r.stats["clipped"] > 0
    row, col = np.nonzero(r.triangle >= 0)
    b, depth = antialias.sample_barycentrics(clip, geometry.faces, r.triangle[row, col],
                                             col + 0.5, row + 0.5, W, H)  # fmt: skip
    np.testing.assert_allclose(b, r.bary[row, col], atol=1e-3)
    np.testing.assert_allclose(depth, r.depth[row, col], atol=1e-5)


def test_display_blends_the_background_by_coverage():
    scene = _edge_scene()
    frame = _render(scene, 4)
    shown = sr.views.display_image(frame)
    bg = np.asarray(sr.images.BACKGROUND, np.float32)
    empty = frame.coverage == 0
    assert empty.any() and np.all(shown[empty] == bg)
    # linear light: shown = surface * coverage + background * (1 - coverage)
    lin = sr.images.srgb_to_linear(shown.astype(np.float64))
    exposure = float(frame.settings["exposure"])
    colour = _render(scene, 1).image[H - 1, W // 2] * exposure
    c = frame.coverage[..., None]
    expected = colour * c + sr.images.srgb_to_linear(bg.astype(np.float64)) * (1 - c)
    np.testing.assert_allclose(lin, expected, atol=2e-3)
