"""Tests of softrice.rasterize against exact references, analytic cases and invariants."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reference_raster import reference_coverage
from soups import triangle_soup

import softrice as sr
from softrice import raster, transforms
from softrice.raster import coverage_count, rasterize


def window_to_clip(xy, width, height, z=0.0, w=1.0):
    """Clip coordinates of window positions (x right, y down), optionally scaled by w."""
    xy = np.asarray(xy, dtype=np.float64)
    ndc_x = 2.0 * xy[:, 0] / width - 1.0
    ndc_y = 1.0 - 2.0 * xy[:, 1] / height
    z = np.broadcast_to(np.asarray(z, dtype=np.float64), ndc_x.shape)
    return np.stack([ndc_x, ndc_y, z, np.ones_like(ndc_x)], axis=1) * w


def covered_set(count):
    s = count if count.ndim == 3 else count[None]
    return {tuple(int(v) for v in idx) for idx in np.argwhere(s > 0)}


def jittered_grid(n, lo, hi, rng, jitter=0.2):
    """A random triangulation: a jittered (n+1)^2 grid with random diagonals."""
    t = np.linspace(lo, hi, n + 1)
    step = (hi - lo) / n
    x, y = np.meshgrid(t, t)
    inner = np.zeros_like(x, dtype=bool)
    inner[1:-1, 1:-1] = True
    x = x + inner * rng.uniform(-jitter, jitter, x.shape) * step
    y = y + inner * rng.uniform(-jitter, jitter, y.shape) * step
    faces = []
    for i in range(n):
        for j in range(n):
            a, b = i * (n + 1) + j, i * (n + 1) + j + 1
            c, d = a + n + 1, b + n + 1
            if rng.random() < 0.5:
                faces += [(a, b, d), (a, d, c)]
            else:
                faces += [(a, b, c), (b, d, c)]
    xy, faces = np.stack([x.ravel(), y.ravel()], 1), np.array(faces)
    e1, e2 = xy[faces[:, 1]] - xy[faces[:, 0]], xy[faces[:, 2]] - xy[faces[:, 0]]
    assert np.all(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] > 0)  # no folded triangle
    return xy, faces


# -- exact fill rule ------------------------------------------------------------------


def test_square_on_pixel_centres_follows_top_left_rule():
    # Square with corners on pixel centres (2.5, 2.5)-(6.5, 6.5): the left column and top
    # row of centres lie on left/top edges (drawn), the right column and bottom row on
    # right/bottom edges (not drawn); the diagonal runs through centres and is shared.
    xy = [(2.5, 2.5), (6.5, 2.5), (6.5, 6.5), (2.5, 6.5)]
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    count = coverage_count(window_to_clip(xy, 10, 10), faces, 10, 10)
    expected = np.zeros((10, 10), np.int32)
    expected[2:6, 2:6] = 1
    np.testing.assert_array_equal(count, expected)


def test_fill_rule_fixtures():
    w = h = 8
    # a right triangle with its hypotenuse through pixel centres
    xy = [(0.5, 0.5), (4.5, 0.5), (0.5, 4.5)]
    count = coverage_count(window_to_clip(xy, w, h), np.array([[0, 1, 2]]), w, h)
    expected = np.zeros((h, w), np.int32)
    for row in range(4):
        expected[row, : 4 - row] = 1  # centres on the top and left edges are in,
    np.testing.assert_array_equal(count, expected)  # those on the hypotenuse (right) out
    # the same triangle flipped horizontally: the hypotenuse is now a left edge
    xy = [(4.5, 0.5), (0.5, 0.5), (4.5, 4.5)]
    count = coverage_count(window_to_clip(xy, w, h), np.array([[0, 1, 2]]), w, h)
    expected = np.zeros((h, w), np.int32)
    for row in range(4):
        expected[row, row:4] = 1  # right edge x = 4.5 out, hypotenuse (left edge) in
    np.testing.assert_array_equal(count, expected)


def test_zero_area_triangles_draw_nothing():
    xy = [(1.5, 1.5), (5.5, 5.5), (3.5, 3.5)]  # collinear through pixel centres
    faces = np.array([[0, 1, 2], [0, 0, 1], [2, 2, 2]])
    count = coverage_count(window_to_clip(xy, 8, 8), faces, 8, 8)
    assert count.sum() == 0


@pytest.mark.parametrize("samples", [1, 2, 4, 8])
def test_matches_exact_reference_on_random_triangles(samples):
    rng = np.random.default_rng(samples)
    w = h = 12
    for _ in range(25 if samples == 1 else 8):
        # vertices on a 1/4-pixel lattice (often exactly on sample positions and edges
        # through them), plus a few anywhere
        xy = rng.integers(-8, 4 * w + 8, size=(3, 2)) / 4.0
        if rng.random() < 0.3:
            xy = rng.uniform(-2, w + 2, size=(3, 2))
        count = coverage_count(window_to_clip(xy, w, h), np.array([[0, 1, 2]]), w, h, samples)
        assert covered_set(count) == reference_coverage(xy, w, h, samples)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.integers(-40, 100), st.integers(-40, 100)), min_size=3, max_size=3))
def test_matches_exact_reference_hypothesis(points):
    xy = np.array(points, dtype=np.float64) / 8.0  # 1/8-pixel lattice in a 10x10 target
    count = coverage_count(window_to_clip(xy, 10, 10), np.array([[0, 1, 2]]), 10, 10)
    assert covered_set(count) == reference_coverage(xy, 10, 10)


def test_coverage_invariant_to_vertex_order_and_winding():
    rng = np.random.default_rng(7)
    w = h = 32
    for _ in range(30):
        xy = rng.integers(0, 4 * w, size=(3, 2)) / 4.0
        clip = window_to_clip(xy, w, h)
        base = coverage_count(clip, np.array([[0, 1, 2]]), w, h)
        for order in ([1, 2, 0], [2, 0, 1], [0, 2, 1], [2, 1, 0], [1, 0, 2]):
            np.testing.assert_array_equal(coverage_count(clip, np.array([order]), w, h), base)


def test_pixel_count_close_to_analytic_area():
    rng = np.random.default_rng(3)
    w = h = 256
    errors = []
    for _ in range(40):
        xy = rng.uniform(0, w, size=(3, 2))
        (ux, uy), (vx, vy) = xy[1] - xy[0], xy[2] - xy[0]
        area = 0.5 * abs(ux * vy - uy * vx)
        perimeter = sum(np.linalg.norm(xy[i] - xy[i - 1]) for i in range(3))
        n = coverage_count(window_to_clip(xy, w, h), np.array([[0, 1, 2]]), w, h).sum()
        assert abs(n - area) <= perimeter / 2 + 2  # only boundary pixels can differ
        errors.append((n - area) / max(perimeter, 1.0))
    assert abs(np.mean(errors)) < 0.05  # no systematic bias


# -- watertightness -----------------------------------------------------------------


@pytest.mark.parametrize("samples", [1, 4, 8])
def test_random_triangulation_covers_every_pixel_once(samples):
    rng = np.random.default_rng(11 + samples)
    w, h = 48, 40
    for _ in range(12):
        xy, faces = jittered_grid(9, -3.0, 51.0, rng)
        xy = xy + rng.uniform(-1, 1, size=2)  # random sub-pixel offset
        count = coverage_count(window_to_clip(xy, w, h), faces, w, h, samples)
        assert count.min() == 1 and count.max() == 1


def test_fan_covers_every_pixel_once():
    rng = np.random.default_rng(5)
    w = h = 40
    for _ in range(20):
        centre = rng.uniform(10, 30, size=2)
        angles = np.sort(rng.uniform(0, 2 * np.pi, 23))
        ring = np.stack([np.cos(angles), np.sin(angles)], 1) * 90 + centre
        xy = np.vstack([centre, ring])
        faces = np.array([[0, 1 + i, 1 + (i + 1) % len(ring)] for i in range(len(ring))])
        # the fan may have gaps between its outer edges and the screen when the angles
        # leave a gap > 180 degrees; only test fans that surround the screen
        if np.max(np.diff(np.r_[angles, angles[0] + 2 * np.pi])) > np.pi / 3:
            continue
        count = coverage_count(window_to_clip(xy, w, h), faces, w, h)
        assert count.min() == 1 and count.max() == 1


def _sphere_clip(subdivisions, eye, width, height, rng=None):
    import trimesh

    ico = trimesh.creation.icosphere(subdivisions=subdivisions)
    verts = ico.vertices
    if rng is not None:  # random rotation: edges at arbitrary sub-pixel positions
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        verts = verts @ q.T
    view = transforms.look_at(eye, (0, 0, 0), (0, 1, 0))
    proj = transforms.perspective(40.0, width / height, 0.1, 100.0)
    return transforms.to_clip(verts, proj @ view), np.asarray(ico.faces)


def test_closed_sphere_is_covered_zero_or_two_times():
    rng = np.random.default_rng(2)
    w, h = 96, 80
    for _ in range(4):
        clip, faces = _sphere_clip(3, (0.1, 0.2, 3.2), w, h, rng)
        all_ = coverage_count(clip, faces, w, h)
        back = coverage_count(clip, faces, w, h, cull="back")
        front = coverage_count(clip, faces, w, h, cull="front")
        assert set(np.unique(all_)) <= {0, 2}
        assert back.max() == 1 and front.max() == 1
        np.testing.assert_array_equal(back, front)
        np.testing.assert_array_equal(back + front, all_)


def test_near_plane_clipping_keeps_a_ground_plane_watertight():
    rng = np.random.default_rng(9)
    w, h = 64, 48
    xy, faces = jittered_grid(24, -60.0, 60.0, rng, jitter=0.3)
    ground = np.stack([xy[:, 0], np.zeros(len(xy)), xy[:, 1]], 1)
    view = transforms.look_at((0.3, 0.5, 0.2), (0, 0.1, -5), (0, 1, 0))
    proj = transforms.perspective(70.0, w / h, 0.5, 1000.0)
    clip = transforms.to_clip(ground, proj @ view)
    res = rasterize(clip, faces, w, h)
    assert res.stats["clipped"] > 0  # the camera stands on the plane: many cross the near plane
    count = coverage_count(clip, faces, w, h)
    assert count.max() == 1
    assert np.all(count[h // 2 + 2 :] == 1)  # everything below the horizon is ground


# -- depth and attributes -----------------------------------------------------------


def test_depth_is_the_screen_space_plane_through_the_snapped_vertices():
    w = h = 64
    xy = np.array([[3.3, 5.1], [60.2, 12.7], [20.9, 61.4]])
    z_ndc = np.array([-0.8, 0.1, 0.9])
    res = rasterize(window_to_clip(xy, w, h, z=z_ndc), np.array([[0, 1, 2]]), w, h)
    sx, sy = np.floor(xy * 256 + 0.5).T / 256  # snapped vertices
    d = (z_ndc + 1) / 2
    # plane d = p x + q y + r through the three snapped vertices (float64 solve)
    p, q, r = np.linalg.solve(np.stack([sx, sy, np.ones(3)], 1), d)
    rows, cols = np.nonzero(res.triangle == 0)
    assert len(rows) > 1000
    expected = p * (cols + 0.5) + q * (rows + 0.5) + r
    np.testing.assert_allclose(res.depth[rows, cols], expected, atol=2e-7)
    assert np.all(res.depth[res.triangle < 0] == 1.0)


def test_depth_test_keeps_the_nearer_triangle():
    w = h = 16
    xy = np.array([[0, 0], [16, 0], [0, 16]] * 2, dtype=float)
    clip = window_to_clip(xy, w, h, z=[0.5, 0.5, 0.5, -0.5, -0.5, -0.5])
    for faces, winner in (([[0, 1, 2], [3, 4, 5]], 1), ([[3, 4, 5], [0, 1, 2]], 0)):
        res = rasterize(clip, np.array(faces), w, h)
        assert set(np.unique(res.triangle[res.triangle >= 0])) == {winner}
        np.testing.assert_allclose(res.depth[res.triangle >= 0], 0.25)
    # equal depth: the first triangle wins (less-than test)
    res = rasterize(clip[:3], np.array([[0, 1, 2], [0, 1, 2]]), w, h)
    assert set(np.unique(res.triangle[res.triangle >= 0])) == {0}


def _ray_plane_points(inv_vp, w, h, rows, cols, normal, offset):
    """World points where the rays through pixel centres meet the plane n.x = offset."""
    x_ndc = 2 * (cols + 0.5) / w - 1
    y_ndc = 1 - 2 * (rows + 0.5) / h
    near = np.stack([x_ndc, y_ndc, -np.ones_like(x_ndc), np.ones_like(x_ndc)], 1) @ inv_vp.T
    far = np.stack([x_ndc, y_ndc, np.ones_like(x_ndc), np.ones_like(x_ndc)], 1) @ inv_vp.T
    near, far = near[:, :3] / near[:, 3:], far[:, :3] / far[:, 3:]
    d = far - near
    t = (offset - near @ normal) / (d @ normal)
    return near + t[:, None] * d


@pytest.mark.parametrize("eye", [(0.5, 2.0, 4.0), (0.0, 0.3, 0.6), (3.0, 0.8, -0.5)])
def test_barycentrics_are_perspective_correct_on_an_analytic_plane(eye):
    w, h = 80, 60
    # a tilted quad in the plane n.x = c, large enough to cross the near plane for some eyes
    n = np.array([0.1, 1.0, 0.2])
    n /= np.linalg.norm(n)
    u = np.cross(n, [0, 0, 1.0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    c = -0.2
    quad = np.array([c * n + a * u + b * v for a, b in ((-8, -8), (8, -8), (8, 8), (-8, 8))])
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    view = transforms.look_at(eye, (0, 0, 0), (0, 1, 0))
    proj = transforms.perspective(60.0, w / h, 0.1, 50.0)
    res = rasterize(transforms.to_clip(quad, proj @ view), faces, w, h)
    rows, cols = np.nonzero(res.triangle >= 0)
    assert len(rows) > 200
    b = res.bary[rows, cols].astype(np.float64)
    np.testing.assert_allclose(b.sum(1), 1.0, atol=1e-5)
    assert b.min() > -1e-4
    interpolated = np.einsum("pk,pkc->pc", b, quad[faces[res.triangle[rows, cols]]])
    expected = _ray_plane_points(np.linalg.inv(proj @ view), w, h, rows, cols, n, c)
    # Screen-space barycentrics would be off by up to the size of the quad; snapping the
    # vertices to 1/256 pixel moves points by a tiny fraction of their distance to the eye.
    error = np.linalg.norm(interpolated - expected, axis=1)
    distance = np.linalg.norm(expected - np.asarray(eye), axis=1)
    assert np.max(error / distance) < 5e-4
    assert np.all(np.isnan(res.bary[res.triangle < 0]))


# -- near-plane clipping ------------------------------------------------------------


def _ray_triangle_coverage(tri_view, w, h, fov_y, near, far):
    """Pixels whose centre ray (view space) hits the triangle between near and far."""
    f = 1 / np.tan(np.radians(fov_y) / 2)
    rows, cols = np.mgrid[0:h, 0:w]
    x_ndc = 2 * (cols + 0.5) / w - 1
    y_ndc = 1 - 2 * (rows + 0.5) / h
    d = np.stack([x_ndc * (w / h) / f, y_ndc / f, -np.ones_like(x_ndc)], -1)  # z = -1
    a, b, c = tri_view
    e1, e2 = b - a, c - a
    pvec = np.cross(d, e2)
    det = pvec @ e1
    inv = 1 / det
    s = -a
    u = (pvec @ s) * inv
    qvec = np.cross(s, e1)
    v = (d @ qvec) * inv
    t = (qvec @ e2) * inv  # distance along d; d has unit z so t is the view depth
    return (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= near) & (t <= far)


@pytest.mark.parametrize("behind", [0, 1, 2])
def test_near_plane_clipping_matches_ray_casting(behind):
    rng = np.random.default_rng(100 + behind)
    w, h, fov, near, far = 64, 48, 70.0, 1.0, 100.0
    proj = transforms.perspective(fov, w / h, near, far)
    checked = 0
    for _ in range(40):
        z = -rng.uniform(1.2, 8.0, 3)
        z[:behind] = -rng.uniform(-3.0, 0.9, behind)  # behind the near plane (z > -1)
        xy = rng.uniform(-0.8, 0.8, (3, 2)) * np.maximum(-z[:, None], 0.5)
        tri = np.column_stack([xy, z])
        clip = np.column_stack([tri, np.ones(3)]) @ proj.T
        res = rasterize(clip, np.array([[0, 1, 2]]), w, h)
        got = res.triangle >= 0
        expected = _ray_triangle_coverage(tri, w, h, fov, near, far)
        if expected.sum() < 20:
            continue
        checked += 1
        # snapping moves edges by at most 1/512 pixel: allow a few pixels on the boundary
        assert np.count_nonzero(got != expected) <= 3
        if behind:
            assert res.stats["clipped"] == 1
    assert checked >= 10


def test_triangle_entirely_behind_the_camera_draws_nothing():
    proj = transforms.perspective(60.0, 1.0, 0.1, 10.0)
    tri = np.array([[-1, -1, 2.0, 1], [1, -1, 2.0, 1], [0, 1, 0.05, 1]])  # z > -near
    res = rasterize(tri @ proj.T, np.array([[0, 1, 2]]), 16, 16)
    assert np.all(res.triangle == -1) and np.all(res.depth == 1.0)
    assert res.stats["dropped"] == 1


def test_huge_coordinates_and_far_outside_triangles():
    w = h = 32
    # a screen-covering quad with corners a million viewports away, and w far from 1
    big = np.array([[-1e7, -1e7, 0, 1], [1e7, -1e7, 0, 1], [1e7, 1e7, 0, 1], [-1e7, 1e7, 0, 1]])
    for scale in (1.0, 1e-6, 1e9):
        count = coverage_count(big * scale, np.array([[0, 1, 2], [0, 2, 3]]), w, h)
        assert count.min() == 1 and count.max() == 1
    far_away = np.array([[50.0, 50, 0, 1], [60, 50, 0, 1], [50, 60, 0, 1], [1e12, 1e12, 0, 1]])
    res = rasterize(far_away, np.array([[0, 1, 2], [0, 1, 3]]), w, h)
    assert np.all(res.triangle == -1)


def test_depth_is_clipped_to_the_far_plane():
    w = h = 16
    xy = np.array([[0, 0], [16, 0], [0, 16]], dtype=float)
    clip = window_to_clip(xy, w, h, z=[0.0, 0.0, 3.0])  # one vertex beyond the far plane
    res = rasterize(clip, np.array([[0, 1, 2]]), w, h)
    assert res.stats["clipped"] == 1
    drawn = res.triangle >= 0
    assert 0 < drawn.sum() < 8 * 16
    assert res.depth[drawn].max() <= 1.0


# -- MSAA ---------------------------------------------------------------------------


@pytest.mark.parametrize("samples", [2, 4, 8])
def test_msaa_shapes_and_sample_zero_barycentrics(samples):
    w = h = 20
    xy = np.array([[1.3, 2.2], [18.7, 4.1], [6.6, 17.9]])
    res = rasterize(window_to_clip(xy, w, h, z=[0, 0.5, -0.5]), np.array([[0, 1, 2]]), w, h,
                    samples=samples)  # fmt: skip
    assert res.depth.shape == (samples, h, w) and res.triangle.shape == (samples, h, w)
    assert res.bary.shape == (h, w, 3)
    np.testing.assert_array_equal(np.isnan(res.bary[..., 0]), res.triangle[0] < 0)
    # partially covered pixels exist along the edges
    frac = (res.triangle >= 0).mean(axis=0)
    assert np.any((frac > 0) & (frac < 1))


# -- determinism and errors -----------------------------------------------------------


def test_identical_output_for_one_and_two_threads():
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs at least 2 Numba threads")
    rng = np.random.default_rng(0)
    w, h = 300, 200
    clip, faces = _sphere_clip(4, (0.3, 0.4, 2.5), w, h, rng)
    # overlapping copies at equal depth make ties: the order of the draw must decide them
    clip = np.vstack([clip, clip])
    faces = np.vstack([faces, faces + faces.max() + 1])
    a = rasterize(clip, faces, w, h, samples=4, threads=1)
    b = rasterize(clip, faces, w, h, samples=4, threads=2)
    assert a.depth.tobytes() == b.depth.tobytes()
    assert a.triangle.tobytes() == b.triangle.tobytes()
    assert a.bary.tobytes() == b.bary.tobytes()


@pytest.mark.parametrize("bary", [True, False])
@pytest.mark.parametrize("order", ["first tiles first", "last tiles first"])
def test_a_row_of_tiles_is_resolved_once_its_last_tile_is_drawn(bary, order):
    """The tiles' kernel called on part of the tiles (a row and a part of the next, or the
    reverse): the finished row is resolved, the unfinished one is not touched; once the
    other tiles are drawn too, everything equals one call's visibility buffer."""
    w, h, samples = 333, 71, 2  # 6 x 2 tiles, the last column and row partial
    clip, faces = triangle_soup(3, 300)
    whole = rasterize(clip, faces, w, h, samples=samples, bary=bary)
    st = raster._prepare(clip, faces, w, h, samples, "none")
    assert st.stats["clipped"] > 0
    depth, sub_id, triangle, bary_buf = raster._targets(None, w, h, samples, bary, True, True)
    triangle[:], bary_buf[:] = -7, 7.0  # sentinels: what the resolve has not written
    tiles_x, n_tiles = -(-w // raster.TILE), len(st.start) - 1
    k = tiles_x + 2  # row 0 and two tiles of row 1
    done = np.zeros(2, np.int64)

    def draw(first, last):
        queue = np.array([first, 1], np.int64)
        raster._raster_tiles(queue, st.start[: last + 1], st.items, st.tri_xy, st.tri_z,
                             st.bbox, st.ox, st.oy, tiles_x, w, h, depth, sub_id,
                             np.zeros((0, 0, 0), np.int32), done, st.faces, st.clip_v,
                             st.clip_orig, st.fx, st.fy, st.fq, st.vb, triangle,
                             bary_buf)  # fmt: skip

    rows = slice(0, raster.TILE) if order == "first tiles first" else slice(raster.TILE, h)
    later = slice(raster.TILE, h) if order == "first tiles first" else slice(0, raster.TILE)
    if order == "first tiles first":
        draw(0, k)
        np.testing.assert_array_equal(done, [tiles_x, 2])
    else:
        draw(tiles_x - 2, n_tiles)  # two tiles of row 0 and row 1
        np.testing.assert_array_equal(done, [2, tiles_x])
    np.testing.assert_array_equal(triangle[:, rows], whole.triangle[:, rows])
    assert np.all(triangle[:, later] == -7)
    if bary:
        np.testing.assert_array_equal(bary_buf[rows], whole.bary[rows])
        assert np.all(bary_buf[later] == 7.0)
    if order == "first tiles first":
        draw(k, n_tiles)
    else:
        draw(0, tiles_x - 2)
    np.testing.assert_array_equal(done, [tiles_x, tiles_x])
    np.testing.assert_array_equal(triangle, whole.triangle)
    if bary:
        np.testing.assert_array_equal(bary_buf, whole.bary)


def test_read_only_inputs_draw_alike_and_compile_nothing_new():
    clip, faces = triangle_soup(4, 50)
    first = rasterize(clip, faces, 37, 29)
    kernels = {n: getattr(raster, n) for n in dir(raster)}
    kernels = {n: k for n, k in kernels.items() if hasattr(k, "signatures")}
    before = {n: len(k.signatures) for n, k in kernels.items()}
    clip.flags.writeable = False
    faces.flags.writeable = False
    again = rasterize(clip, faces, 37, 29)
    assert {n: len(k.signatures) for n, k in kernels.items()} == before
    np.testing.assert_array_equal(again.triangle, first.triangle)
    np.testing.assert_array_equal(again.bary, first.bary)


@pytest.mark.parametrize(
    ("clip", "faces", "match"),
    [
        (np.full((3, 4), np.nan), [[0, 1, 2]], "clip must be finite"),
        (np.full((3, 4), np.nan), [[0.0, 1.0, 2.0]], "clip must be finite"),  # named first
        (np.array([[0, 0, 0, 1], [1, 0, 0, 1], [0, np.inf, 0, 1]]), [[0, 1, 2]], "finite"),
        (np.zeros((3, 3)), [[0, 1, 2]], r"clip must be an \(N, 4\)"),
        (np.zeros((3, 4)), [[0, 1, 3]], "faces must index"),
        (np.zeros((3, 4)), [[0, 1, -1]], "faces must index"),
        (np.zeros((3, 4)), [[0, 1]], r"faces must be an \(M, 3\)"),
        (np.zeros((3, 4)), np.array([[0.0, 1.0, 2.0]]), "integer"),
        (np.array([["a"] * 4] * 3), [[0, 1, 2]], "real"),
    ],
)
def test_bad_geometry_raises(clip, faces, match):
    with pytest.raises(ValueError, match=match):
        rasterize(clip, np.asarray(faces), 8, 8)


@pytest.mark.parametrize("dtype", [np.int32, np.int64, np.uint16, ">i4"])
def test_face_index_types_are_checked_and_draw_alike(dtype):
    # int32 and int64 faces are checked (and int64 converted) in one pass of a kernel, other
    # integer types by NumPy: same checks, same drawing. 2**32 + 1 would wrap to the valid
    # index 1 in int32: it must be refused before any conversion
    clip = window_to_clip([[1.0, 1.0], [7.0, 2.0], [2.0, 7.0], [6.5, 6.5]], 8, 8)
    faces = np.array([[0, 1, 2], [1, 3, 2]])
    expected = rasterize(clip, faces.astype(np.int32), 8, 8)
    got = rasterize(clip, faces.astype(dtype), 8, 8)
    assert got.triangle.tobytes() == expected.triangle.tobytes()
    assert got.depth.tobytes() == expected.depth.tobytes()
    with pytest.raises(ValueError, match="got indices from 0 to 4"):
        rasterize(clip, np.array([[0, 1, 4]], dtype), 8, 8)
    with pytest.raises(ValueError, match="finite"):
        rasterize(np.where(np.arange(4)[:, None] == 3, np.nan, clip), faces.astype(dtype), 8, 8)
    if np.dtype(dtype) == np.int64:
        with pytest.raises(ValueError, match="faces must index"):
            rasterize(clip, np.array([[0, 2**32 + 1, 2]], dtype), 8, 8)
    if np.dtype(dtype).kind == "i":
        with pytest.raises(ValueError, match="got indices from -1 to 2"):
            rasterize(clip, np.array([[0, -1, 2]], dtype), 8, 8)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"width": 0}, "width"),
        ({"height": -3}, "height"),
        ({"width": 2.5}, "width must be a whole number"),
        ({"width": True}, "width"),
        ({"width": 10**6}, "width must be a whole number from 1 to"),
        ({"width": 30000, "height": 30000, "samples": 8}, "GiB"),
        ({"samples": 3}, "samples"),
        ({"cull": "sideways"}, "cull"),
    ],
)
def test_bad_options_raise(kwargs, match):
    args = {"width": 8, "height": 8} | kwargs
    tri = np.array([[0, 0, 0, 1], [1, 0, 0, 1], [0, 1, 0, 1.0]])
    with pytest.raises(ValueError, match=match):
        rasterize(tri, np.array([[0, 1, 2]]), **args)


def test_empty_input_gives_an_empty_buffer():
    res = rasterize(np.zeros((0, 4)), np.zeros((0, 3), np.int64), 8, 6)
    assert res.depth.shape == (6, 8) and np.all(res.depth == 1.0)
    assert np.all(res.triangle == -1)


def test_public_name():
    assert sr.rasterize is rasterize


def test_depth_only_matches_the_full_visibility_buffer():
    rng = np.random.default_rng(4)
    clip, faces = _sphere_clip(3, (0.2, 0.5, 2.8), 90, 70, rng)
    for samples in (1, 4):
        full = rasterize(clip, faces, 90, 70, samples=samples)
        depth_only = rasterize(clip, faces, 90, 70, samples=samples, bary=False, ids=False)
        assert depth_only.triangle is None and depth_only.bary is None
        assert depth_only.depth.tobytes() == full.depth.tobytes()
    with pytest.raises(ValueError, match="ids"):
        rasterize(clip, faces, 8, 8, ids=False)


@settings(max_examples=30, deadline=None)
@given(
    st.lists(st.tuples(st.integers(-8, 88), st.integers(-8, 88)), min_size=3, max_size=3),
    st.sampled_from([1, 4]),
)
def test_wide_triangles_match_exact_reference(points, samples):
    # half-pixel lattice in a 40x40 target: edges often cross rows exactly at samples,
    # which is where the walk of a row's span (floor(e / |s|) and its remainder) must be exact
    xy = np.array(points, dtype=np.float64) / 2.0
    count = coverage_count(window_to_clip(xy, 40, 40), np.array([[0, 1, 2]]), 40, 40, samples)
    assert covered_set(count) == reference_coverage(xy, 40, 40, samples)


@pytest.mark.parametrize("samples", [1, 4])
def test_drawn_ids_match_exact_reference(samples):
    # rasterize() draws with the depth test, whose loops differ from coverage_count's: boxes
    # under NARROW (16) columns one group of lanes per row, each lane testing the edges;
    # wider ones in spans.
    # Triangles 4-22 pixels wide on a half-pixel lattice (edges through samples), 39 columns
    # so that rows end mid-tile; ids and depth-only drawing both checked.
    rng = np.random.default_rng(7 + samples)
    for k in range(30 if samples == 1 else 12):
        corner = rng.integers(-4, 40, size=2)
        xy = (corner + rng.integers(0, 45, size=(3, 2))) / 2.0
        expected = reference_coverage(xy, 39, 40, samples)
        clip = window_to_clip(xy, 39, 40)
        res = rasterize(clip, np.array([[0, 1, 2]]), 39, 40, samples, bary=False)
        assert covered_set((res.triangle == 0).astype(np.int32)) == expected, k
        res = rasterize(clip, np.array([[0, 1, 2]]), 39, 40, samples, bary=False, ids=False)
        assert covered_set((res.depth < 1.0).astype(np.int32)) == expected, k


@pytest.mark.parametrize("width", [70, 71, 72, 75])
def test_rows_into_a_narrow_last_tile_match_exact_reference(width):
    # rows are drawn in groups of lanes kept inside the tile: wide boxes' groups end shifted
    # left at x = 64, narrow boxes' groups are cut to the last tile, width - 64 columns wide
    # (6, 7, 8, 11); coverage of ids and depth-only drawing checked
    rng = np.random.default_rng(width)
    for k in range(12):
        x = rng.integers(2 * 20, 2 * width + 6, size=3)
        y = rng.integers(-4, 2 * 30, size=3)
        xy = np.stack([x, y], 1) / 2.0
        expected = reference_coverage(xy, width, 30, 4)
        clip, face = window_to_clip(xy, width, 30), np.array([[0, 1, 2]])
        res = rasterize(clip, face, width, 30, 4, bary=False)
        assert covered_set((res.triangle == 0).astype(np.int32)) == expected, k
        alone = rasterize(clip, face, width, 30, 4, bary=False, ids=False)
        assert alone.depth.tobytes() == res.depth.tobytes(), k


@pytest.mark.parametrize("samples", [1, 4])
def test_large_triangles_across_tiles_match_exact_reference(samples):
    # corners up to ~3000 pixels outside a 70 x 45 target (inside the guard band: drawn
    # unclipped), on a quarter-pixel lattice: edge values far from zero, spans walked across
    # several tiles and into the 6-column last tile, edges through samples
    rng = np.random.default_rng(30 + samples)
    for k in range(8):
        xy = rng.integers(-4 * 3000, 4 * 3070, size=(3, 2)) / 4.0
        xy[rng.integers(3)] = rng.integers(0, 4 * 45, size=2) / 4.0  # one corner on screen
        expected = reference_coverage(xy, 70, 45, samples)
        clip, face = window_to_clip(xy, 70, 45), np.array([[0, 1, 2]])
        res = rasterize(clip, face, 70, 45, samples, bary=False)
        assert covered_set((res.triangle == 0).astype(np.int32)) == expected, k
        assert covered_set(coverage_count(clip, face, 70, 45, samples)) == expected, k


@pytest.mark.parametrize("first, last", [(0, 63), (64, 70), (128, 133)])
def test_row_groups_stay_inside_their_tile(first, last):
    # _draw_lanes reads and writes whole groups of LANES columns (masked to the span): they
    # must stay inside the tile's columns first..last, which no other thread writes. Columns
    # outside hold NaN, which any write would turn into a number (min(inf, NaN) is inf)
    for ids in (np.full(150, -7, np.int32), np.zeros(0, np.int32)):
        for lo in range(first, last + 1):
            for hi in range(lo, last + 1):
                row = np.full(150, np.nan, np.float32)
                row[first : last + 1] = 1.0
                id_row = ids.copy()
                raster._draw_lanes(3, lo, hi, (first, last), 0.25, 0.0, 0, row, id_row)
                inside = np.zeros(150, bool)
                inside[lo : hi + 1] = True
                tile = np.zeros(150, bool)
                tile[first : last + 1] = True
                assert np.isnan(row[~tile]).all(), (lo, hi)
                assert (row[inside] == 0.25).all() and (row[tile & ~inside] == 1.0).all()
                if id_row.size:
                    assert (id_row[inside] == 3).all() and (id_row[~inside] == -7).all()


@pytest.mark.parametrize("first, last", [(0, 63), (64, 70), (128, 133)])
def test_narrow_groups_hold_the_box_inside_their_tile(first, last):
    # _narrow_lanes draws each row of a box narrower than NARROW as one group of lanes: the
    # group must hold the box's columns c0..c1 and stay inside the tile's first..last. With
    # edge functions that are >= 0 everywhere every lane of the group draws; columns outside
    # the tile hold NaN, which any write would turn into a number
    inside_all = (0, 0, 0)
    for sub_id in (np.full((1, 2, 150), -7, np.int32), np.zeros((0, 0, 0), np.int32)):
        for c0 in range(first, last + 1):
            for c1 in range(c0, min(last, c0 + raster.NARROW - 1) + 1):
                depth = np.full((1, 2, 150), np.nan, np.float32)
                depth[:, :, first : last + 1] = 1.0
                ids = sub_id.copy()
                raster._narrow_lanes(3, 0, inside_all, inside_all, inside_all, (0, 0),
                                     (0.25, 0.0, 0.0), (c0, c1, 0, 1), (first, last), depth,
                                     ids)  # fmt: skip
                tile = np.zeros(150, bool)
                tile[first : last + 1] = True
                assert np.isnan(depth[:, :, ~tile]).all(), (c0, c1)
                assert (depth[:, :, c0 : c1 + 1] == 0.25).all(), (c0, c1)
                if ids.size:
                    assert (ids[:, :, c0 : c1 + 1] == 3).all()
                    assert ((ids == 3) == (depth == 0.25)).all()


class _Recorded(np.ndarray):
    """An array that records the column slices taken of it (the lanes' groups)."""

    taken: list[tuple[int, int]] = []

    def __getitem__(self, key):
        last = key[-1] if isinstance(key, tuple) else key
        if isinstance(last, slice):
            _Recorded.taken.append((last.start, last.stop))
        return np.ndarray.__getitem__(self, key)


def test_every_group_of_lanes_stays_inside_its_tile():
    # the Python bodies of _draw_lanes and _narrow_lanes (same code as the kernels) on arrays
    # that record every slice: each group of lanes, with ids or depth alone, must lie in the
    # tile's columns first..last (tiles 1-20, 33 and 64 columns wide), a narrow box's group
    # must hold the box's columns c0..c1, and the span (every lane inside here) is drawn
    draw, narrow = raster._draw_lanes.py_func, raster._narrow_lanes.py_func
    for first in (0, 64):
        for width in [*range(1, 21), 33, 64]:
            last = first + width - 1
            for with_ids in (True, False):
                for lo in range(first, last + 1):
                    for hi in range(lo, min(last, lo + 40) + 1):
                        row = np.ones(200, np.float32).view(_Recorded)
                        ids = np.full(200 if with_ids else 0, -7, np.int32).view(_Recorded)
                        _Recorded.taken = []
                        draw(3, lo, hi, (first, last), 0.25, 0.0, 0, row, ids)
                        assert all(first <= a and b <= last + 1 for a, b in _Recorded.taken)
                        drawn = np.asarray(row) == 0.25
                        assert drawn[lo : hi + 1].all() and drawn.sum() == hi + 1 - lo
                for c0 in range(first, last + 1):
                    for c1 in range(c0, min(last, c0 + raster.NARROW - 1) + 1):
                        depth = np.ones((1, 1, 200), np.float32).view(_Recorded)
                        ids = np.full((1, 1, 200) if with_ids else (0, 0, 0), -7, np.int32)
                        _Recorded.taken = []
                        box, window, ids = (c0, c1, 0, 0), (first, last), ids.view(_Recorded)
                        narrow(3, 0, (0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0), (0.25, 0.0, 0.0),
                               box, window, depth, ids)  # fmt: skip
                        assert _Recorded.taken
                        for a, b in _Recorded.taken:
                            assert first <= a <= c0 and c1 + 1 <= b <= last + 1, (c0, c1, a, b)


@pytest.mark.parametrize("samples", [1, 4])
def test_tall_slivers_match_exact_reference(samples):
    # triangles much taller than wide are drawn column by column: slivers 0-4 pixels wide and
    # 3-30 tall on a half-pixel lattice (edges through samples), in a 37 x 45 target so that
    # columns end mid-tile; coverage counts, ids and depth-only drawing all checked
    rng = np.random.default_rng(21 + samples)
    for k in range(30 if samples == 1 else 12):
        x = rng.integers(-4, 76) + rng.integers(0, 9, size=3)
        y = rng.integers(-6, 90) + np.array([0, *rng.integers(6, 61, size=2)])
        xy = np.stack([x, y], 1) / 2.0
        expected = reference_coverage(xy, 37, 45, samples)
        clip, face = window_to_clip(xy, 37, 45), np.array([[0, 1, 2]])
        assert covered_set(coverage_count(clip, face, 37, 45, samples)) == expected, k
        res = rasterize(clip, face, 37, 45, samples, bary=False)
        assert covered_set((res.triangle == 0).astype(np.int32)) == expected, k
        res = rasterize(clip, face, 37, 45, samples, bary=False, ids=False)
        assert covered_set((res.depth < 1.0).astype(np.int32)) == expected, k


@pytest.mark.parametrize(
    ("xy", "width", "height"),
    [
        ([[3.25, 2.5], [9.75, 40.125], [5.5, 43.0]], 47, 45),  # tall: in columns
        ([[1.5, 3.25], [40.0, 9.5], [30.75, 30.5]], 47, 45),  # wide: walked rows
        ([[3.25, 2.5], [14.75, 6.125], [6.5, 11.0]], 47, 45),  # narrow: one group per row
        ([[122.25, 2.5], [127.75, 7.125], [123.5, 9.0]], 133, 20),  # group shifted left of c0
        ([[100.25, 2.5], [132.75, 9.125], [110.5, 15.0]], 133, 20),  # last group shifted
    ],
)
def test_depth_bits_are_the_plane_sum_in_every_drawing_path(xy, width, height):
    # the depth of every drawn sample, whichever loop draws it, is the plane through the
    # snapped corners (ordered clockwise on screen) at the sample,
    # float32(max((z0 + dzdy dy) + dzdx dx, 0)) with dx, dy the sample's offset from corner 0:
    # evaluated here in NumPy float64 from the vertices on the 1/256 lattice, bit for bit
    xy = np.array(xy)
    z_ndc = np.array([-0.75, 0.3, 0.9])
    clip = window_to_clip(xy, width, height, z=z_ndc)
    res = rasterize(clip, np.array([[0, 1, 2]]), width, height)
    alone = rasterize(clip, np.array([[0, 1, 2]]), width, height, bary=False, ids=False)
    assert alone.depth.tobytes() == res.depth.tobytes()
    (x0, y0), (x1, y1), (x2, y2) = (xy * 256).astype(np.int64)
    z0, z1, z2 = (z_ndc + 1.0) * 0.5
    area = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
    if area < 0:  # clockwise on screen
        x1, y1, z1, x2, y2, z2, area = x2, y2, z2, x1, y1, z1, -area
    f1, f2 = (z1 - z0) / area, (z2 - z0) / area
    dzdx = f1 * (y2 - y0) + f2 * (y0 - y1)
    dzdy = f1 * (x0 - x2) + f2 * (x1 - x0)
    rows, cols = np.nonzero(res.triangle == 0)
    assert len(rows) >= 16
    dx = (cols * 256 + 128 - x0).astype(np.float64)
    dy = (rows * 256 + 128 - y0).astype(np.float64)
    expected = np.maximum((z0 + dzdy * dy) + dzdx * dx, 0.0).astype(np.float32)
    assert res.depth[rows, cols].tobytes() == expected.tobytes()
