"""Receiver-plane depth bias, grazing normal offset, bilinear comparison taps and filter
sizes and biases in metres (softrice/shadows/pcf.py), against analytic and brute-force
references and a port of a published receiver-plane formula."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import softrice as sr
from softrice import pcf
from softrice.scenes import primitives
from softrice.shadows.cascades import build_cascades, cascade_visibility

DOWN = np.array([0.0, 0.0, -1.0])  # the light of the synthetic maps travels down -z


def _lookup(points, maps, matrices, cascade, **kw):
    """shadow_visibility on receivers facing +z, under maps whose clip space is scaled world."""
    points = np.asarray(points, np.float64)
    shape = points.shape[:-1]
    grid = points.reshape(1, -1, 3)  # the lookup takes an image of points
    normal = np.broadcast_to(np.array([0.0, 0.0, 1.0]), grid.shape)
    index = np.broadcast_to(cascade, shape).astype(np.int8).reshape(1, -1)
    sizes = [2.0 / m[0, 0] / maps.shape[1] for m in matrices]  # texel edge of each cascade
    ranges = [2.0 / m[2, 2] for m in matrices]
    kw.setdefault("bias", pcf.Bias(0.0, 0.0, 0.0))
    vis = pcf.shadow_visibility(grid, normal, index, np.stack(matrices), maps, np.array(sizes),
                                np.array(ranges), DOWN, **kw)  # fmt: skip
    return vis.reshape(shape)


def _scaled(half_width: float, half_depth: float = 1.0) -> np.ndarray:
    """World -> clip of an orthographic box |x|, |y| <= half_width, |z| <= half_depth."""
    return np.diag([1.0 / half_width, 1.0 / half_width, 1.0 / half_depth, 1.0])


def _texel_centres(size: int, half_width: float) -> tuple[np.ndarray, np.ndarray]:
    """World x (per column) and y (per row) of the texel centres of a map."""
    c = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    return c * half_width, -c * half_width


# --- bilinear taps ---------------------------------------------------------------------------


def _area_lit(u, v, depth_map, d, n=256):
    """Brute force: the share of the one-texel square around (u, v) whose nearest texel is
    lit (outside the map: lit), by n x n midpoint samples."""
    s = (np.arange(n) + 0.5) / n - 0.5
    uu, vv = np.meshgrid(u + s, v + s)
    i, j = np.floor(vv).astype(int), np.floor(uu).astype(int)
    size = depth_map.shape[0]
    inside = (i >= 0) & (j >= 0) & (i < size) & (j < size)
    stored = depth_map[np.clip(i, 0, size - 1), np.clip(j, 0, size - 1)]
    return float(np.mean(~inside | (d <= stored)))


@pytest.mark.parametrize("filter, kernel", [("hard", "box"), ("pcf", "box")])
def test_bilinear_taps_equal_the_area_weighted_comparison_on_a_step(filter, kernel):
    size = 7  # odd on purpose
    depth_map = np.ones((size, size))
    depth_map[:, :3] = 0.3  # an occluder on the three left columns ...
    depth_map[5:, :] = 0.3  # ... and on the two bottom rows: a step with a corner
    rng = np.random.default_rng(5)
    points = np.column_stack([rng.uniform(-1.2, 1.2, (300, 2)), np.zeros(300)])  # d = 0.5
    vis = _lookup(points, depth_map[None], [np.eye(4)], 0, filter=filter, kernel=kernel,
                  radius=1.0, tap="bilinear", rotate=False)  # fmt: skip
    u, v = (points[:, 0] + 1) / 2 * size, (1 - points[:, 1]) / 2 * size
    offsets = pcf.kernel_offsets(filter, kernel, 1.0)
    brute = [np.mean([_area_lit(a + du, b + dv, depth_map, 0.5) for du, dv in offsets])
             for a, b in zip(u, v, strict=True)]  # fmt: skip
    np.testing.assert_allclose(vis, brute, atol=1.0 / 128)
    assert 0.1 < np.mean((vis > 0) & (vis < 1)) < 0.9  # the points do straddle the step
    point = _lookup(points, depth_map[None], [np.eye(4)], 0, filter=filter, kernel=kernel,
                    radius=1.0, rotate=False)  # fmt: skip
    assert np.abs(point - np.array(brute)).max() > 0.2  # point taps are not this filter


# --- the receiver plane ----------------------------------------------------------------------


def _peer_receiver_plane_bias(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """M. J. Pettineo's ComputeReceiverPlaneDepthBias (the Shadows sample, after Isidoro's
    GDC 2006 talk), ported: screen derivatives of (u, v, depth) in texture coordinates [0, 1]
    -> (d depth / d u, d depth / d v)."""
    bias_u = dy[1] * dx[2] - dx[1] * dy[2]
    bias_v = dx[0] * dy[2] - dy[0] * dx[2]
    return np.array([bias_u, bias_v]) / (dx[0] * dy[1] - dx[1] * dy[0])


def _cascade_matrices():
    """Real light matrices: every cascade of a sheared-SDSM and of an SDSM render."""
    scene = sr.builtin_scene("box-on-plane")
    out = []
    for partition in ("sdsm", "sheared-sdsm"):
        frame = sr.render(scene, 48, 27, shadow_size=96, partition=partition, cascades=2,
                          shadow_filter="hard")  # fmt: skip
        out += [c.matrix for c in frame.shadows.cascades if not c.skipped]
    return out


def test_receiver_plane_gradient_matches_the_peer_formula_and_the_plane_itself():
    rng = np.random.default_rng(11)
    size = 97
    for m in _cascade_matrices():
        for _ in range(20):
            n = rng.normal(size=3)
            n /= np.linalg.norm(n)
            gu, gv = pcf._plane_gradient(m, *n, size, 1e9)
            # the peer's input: screen derivatives, here two random directions in the plane
            e1, e2 = np.cross(n, rng.normal(size=3)), np.cross(n, rng.normal(size=3))
            p0 = rng.normal(size=3)
            t0, t1, t2 = (np.array(pcf._texel(m, *p, size)) for p in (p0, p0 + e1, p0 + e2))
            texture = np.array([1.0 / size, 1.0 / size, 1.0])  # (u, v) in [0, 1] for the peer
            peer = _peer_receiver_plane_bias((t1 - t0) * texture, (t2 - t0) * texture) / size
            np.testing.assert_allclose([gu, gv], peer, rtol=1e-6, atol=1e-12)
            # the plane itself: the depth of another point of it, from the gradient
            p1 = p0 + 0.3 * e1 - 0.7 * e2
            u0, v0, d0 = pcf._texel(m, *p0, size)
            u1, v1, d1 = pcf._texel(m, *p1, size)
            assert d0 + gu * (u1 - u0) + gv * (v1 - v0) == pytest.approx(d1, abs=1e-9)


def _tilted_plane_scene(height: float):
    """A plane tilted 20 degrees about z, a 1 m card floating ``height`` above it and a sun
    80 degrees from the plane's normal. Returns the scene of both, the scene of the plane
    alone (the receivers: the camera sees the ground under the card) and the plane's frame."""
    tilt = np.radians(20.0)
    c, s = np.cos(tilt), np.sin(tilt)
    frame = np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    lift = np.eye(4)
    lift[1, 3] = height
    ground = primitives.plane(8.0, 4).transformed(frame)
    card = primitives.plane(1.0, 1).transformed(frame @ lift)
    a = np.radians(80.0)  # in the plane's frame: down and along +x
    sun = sr.DirectionalLight(frame[:3, :3] @ np.array([np.sin(a), -np.cos(a), 0.0]))
    up = frame[:3, :3] @ np.array([0.0, 1.0, 0.0])
    camera = sr.Camera.look_at(frame[:3, :3] @ np.array([1.2, 1.6, 1.2]), (0.0, 0.0, 0.0), up,
                               near=0.5, far=30.0)  # fmt: skip
    both = sr.Scene([ground, card], camera, sun, name="card over a tilted plane")
    return both, sr.Scene([ground], camera, sun, name="tilted plane"), frame


def _card_truth(g, scene, frame, margin: float):
    """Analytic, on the plane's pixels: those at least ``margin`` (light-space metres) inside
    the card's shadow, and those at least ``margin`` outside it. In light space (looking
    along the light) a pixel is in the shadow where it lies inside the card's outline."""
    to_light = scene.light.to_light
    e1 = np.cross(to_light, [0.0, 0.0, 1.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(to_light, e1)
    corners = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    height = scene.meshes[1].positions @ np.linalg.inv(frame)[1, :3]  # the card's lift
    world = [frame[:3, :3] @ np.array([x, height.mean(), z]) for x, z in corners]
    outline = np.array([[w @ e1, w @ e2] for w in world])
    q = np.stack([g.position @ e1, g.position @ e2], -1).astype(np.float64)
    signed = np.full(g.mask.shape, -np.inf)  # the largest signed distance to an edge line
    (ax, ay), (bx, by) = outline[1] - outline[0], outline[2] - outline[1]
    turn = np.sign(ax * by - ay * bx)
    for k in range(4):
        a, b = outline[k], outline[(k + 1) % 4]
        n = turn * np.array([b[1] - a[1], a[0] - b[0]]) / np.linalg.norm(b - a)  # outward
        signed = np.maximum(signed, (q - a) @ n)
    return g.mask & (signed < -margin), g.mask & (signed > margin)


def test_receiver_plane_removes_acne_where_a_constant_bias_acnes_or_peter_pans():
    # a card 1 mm above a plane lit at 80 degrees: 5.8 mm apart along the light, while the
    # plane's depth changes by tan(80) x 4.9 mm = 2.8 cm across one texel of the map
    both, plane, frame = _tilted_plane_scene(0.001)
    g = sr.render(plane, 201, 121, shadow_filter=None).gbuffer
    shadows = build_cascades(both, g, 201 / 121, "sdsm", 1, 1024)
    texel = shadows.cascades[0].texel_world
    dark, lit = _card_truth(g, both, frame, margin=2.5 * texel)  # PCF r1.5 + a texel
    assert dark.sum() > 1000 and lit.sum() > 5000

    def errors(bias):
        vis = cascade_visibility(g, shadows, both.light.direction, "pcf", radius=1.5,
                                 bias=bias)  # fmt: skip
        return float(np.mean(1.0 - vis[lit])), float(np.mean(vis[dark]))  # acne, leak

    for metres in (0.0005, 0.001, 0.002, 0.004, 0.006, 0.01, 0.02):
        acne, leak = errors(pcf.Bias(metres, 0.0, 0.0, units="metres"))
        assert acne > 0.005 or leak > 0.5, (metres, acne, leak)
    acne, leak = errors(pcf.Bias(0.0, 0.0, 0.0, receiver_plane=True))
    assert acne < 0.001 and leak < 0.001, (acne, leak)


# --- sizes and biases in metres ----------------------------------------------------------------


def _edge_maps(size: int, halves: tuple[float, ...]) -> np.ndarray:
    """Maps of an occluder (depth 0) over world x < 0 and nothing (1) elsewhere."""
    maps = []
    for h in halves:
        x, _ = _texel_centres(size, h)
        maps.append(np.broadcast_to(np.where(x < 0, 0.0, 1.0), (size, size)))
    return np.stack(maps)


def _penumbra_width(x: np.ndarray, vis: np.ndarray, step: float) -> float:
    """Metres: the integral of F (1 - F) over x of the mean visibility F in bins of x."""
    bins = np.floor(x / step).astype(int)
    total = 0.0
    for b in np.unique(bins):
        f = vis[bins == b].mean()
        total += f * (1.0 - f) * step
    return total


def test_a_radius_in_metres_keeps_the_penumbra_width_across_a_cascade_seam():
    size, halves = 65, (1.0, 3.0)  # cascade 1 has texels 3 times as wide
    maps = _edge_maps(size, halves)
    matrices = [_scaled(h) for h in halves]
    x, y = np.meshgrid(np.linspace(-0.5, 0.5, 401), np.linspace(-0.6, 0.6, 121))
    points = np.stack([x, y, np.zeros_like(x)], -1)
    cascade = np.where(y < 0.0, 0, 1)  # the seam at y = 0

    def widths(**kw):
        vis = _lookup(points, maps, matrices, cascade, filter="pcf", **kw)
        return [_penumbra_width(x[cascade == c], vis[cascade == c], 0.01) for c in (0, 1)]

    near, far = widths(radius_m=0.15)  # 4.9 texels in cascade 0, 1.6 in cascade 1
    assert far == pytest.approx(near, rel=0.1)
    # a uniform disk of radius R across a straight edge: the integral of F (1 - F) is
    # 0.2882 R (F: the disk's area beyond a chord); 16 Poisson taps on texels come close
    assert near == pytest.approx(0.2882 * 0.15, rel=0.15)
    near, far = widths(radius=3.0)  # texels: the penumbra jumps at the seam
    assert far / near > 2.0


def test_biases_in_metres_mean_the_same_distance_in_every_cascade():
    size = 33
    halves, depths = (1.0, 2.5), (1.0, 4.0)  # different texels and depth ranges
    matrices = [_scaled(h, z) for h, z in zip(halves, depths, strict=True)]
    occluder = [0.5 - 0.01 / (2 * z) for z in depths]  # a surface 1 cm above the receiver
    maps = np.stack([np.full((size, size), d) for d in occluder])
    points = np.zeros((2, 3))
    for gap, lit in ((0.009, 0.0), (0.011, 1.0)):  # less or more than the 1 cm gap
        bias = pcf.Bias(gap, 0.0, 0.0, units="metres")
        vis = _lookup(points, maps, matrices, np.array([0, 1]), filter="hard", bias=bias)
        np.testing.assert_array_equal(vis, [lit, lit])
    texels = pcf.Bias(0.011, 0.0, 0.0)  # the same number in window depth: 1.1 % of range
    vis = _lookup(points, maps, matrices, np.array([0, 1]), filter="hard", bias=texels)
    assert vis.tolist() == [1.0, 1.0]
    narrow = pcf.Bias(0.004, 0.0, 0.0)  # window depth: 8 mm in cascade 0, 32 mm in 1
    vis = _lookup(points, maps, matrices, np.array([0, 1]), filter="hard", bias=narrow)
    assert vis.tolist() == [0.0, 1.0]


def test_slope_and_normal_biases_in_metres_equal_their_texel_counts():
    scene = sr.builtin_scene("box-on-plane")
    common = dict(shadow_size=96, cascades=1, shadow_filter="pcf", obscurance=None)
    frame = sr.render(scene, 64, 36, **common)
    texel = frame.shadows.cascades[0].texel_world
    metres = pcf.Bias(0.0, 2.0 * texel, 3.0 * texel, units="metres")
    a = sr.render(scene, 64, 36, bias=metres, **common).visibility
    b = sr.render(scene, 64, 36, bias=pcf.Bias(0.0, 2.0, 3.0), **common).visibility
    np.testing.assert_allclose(a, b, atol=1e-6)
    c = sr.render(scene, 64, 36, pcf_radius_m=2.5 * texel, **common).visibility
    d = sr.render(scene, 64, 36, pcf_radius=2.5, **common).visibility
    np.testing.assert_allclose(c, d, atol=1e-6)
    assert not np.allclose(c, frame.visibility, equal_nan=True)  # 2.5 texels is not 1.5


def test_a_moment_blur_in_metres_is_each_cascades_blur_in_texels():
    from softrice.shadows.filterable import moment_visibility, render_moment_maps

    scene = sr.builtin_scene("box-on-plane")
    frame = sr.render(scene, 64, 36, shadow_size=96, cascades=3, shadow_filter="msm",
                      shadow_blur_m=0.04, obscurance=None)  # fmt: skip
    shadows = frame.shadows
    used = [c for c in shadows.cascades if not c.skipped]
    assert len({c.texel_world for c in used}) > 1  # the cascades' texels differ
    got = [c.moments.copy() for c in used]
    for c in used:  # each cascade on its own, its blur in its own texels
        one = dataclasses.replace(shadows, cascades=[c])
        render_moment_maps(one, "msm", 0.04 / c.texel_world)
    for a, c in zip(got, used, strict=True):
        np.testing.assert_array_equal(a, c.moments)
    vis = moment_visibility(frame.gbuffer, shadows, scene.light.direction, "msm")
    np.testing.assert_array_equal(vis, frame.visibility)
    with pytest.raises(ValueError, match="one per cascade"):
        render_moment_maps(shadows, "msm", [1.0])


# --- the grazing normal offset -----------------------------------------------------------------


def test_the_grazing_normal_offset_is_the_offset_times_one_minus_n_dot_l():
    rng = np.random.default_rng(2)
    size = 31
    depth_map = np.where(rng.random((size, size)) < 0.5, 0.2, 1.0)
    for angle in (0.0, 30.0, 70.0):
        a = np.radians(angle)
        normal = np.array([np.sin(a), 0.0, np.cos(a)])  # to the light: +z
        points = np.column_stack([rng.uniform(-1, 1, (400, 2)), np.zeros(400)])
        points = points[None]
        args = (points, np.broadcast_to(normal, points.shape), np.zeros((1, 400), np.int8),
                np.eye(4)[None], depth_map[None], np.array([2.0 / size]), np.ones(1), DOWN,
                "hard")  # fmt: skip
        grazing = pcf.shadow_visibility(*args, bias=pcf.Bias(0.0, 0.0, 4.0, normal_grazing=True))
        scaled = pcf.shadow_visibility(*args, bias=pcf.Bias(0.0, 0.0, 4.0 * (1 - np.cos(a))))
        np.testing.assert_array_equal(grazing, scaled)
